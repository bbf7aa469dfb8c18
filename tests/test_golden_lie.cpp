// Action2Motion Lie parameters -> joints must match an independent Python
// implementation of Action2Motion's forward kinematics (scripts/dev/make_lie_golden.py).
#include <gtest/gtest.h>

#include "cli/convert.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "test_helpers.h"

using namespace posegen;

TEST(Action2MotionLie, ConvertsToTheGoldenJoints) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string reference_clip = shared + "/data/HumanAct12/P01G01R01F0001T0064A0101.npy";
  const std::string output = test::temp_path("a2m_lie_joints.npy");
  auto result = test::run_posegen("convert " + shared + "/data/action2motion-samples/lie_motion_joints30000.npy --to joints --bones-from " +
                                  reference_clip + " --out " + output);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  auto joints = read_npy(output);
  ASSERT_EQ(joints.sizes(), (std::vector<int64_t>{20, 60, 72}));
  auto golden = read_npy(std::string(POSEGEN_TEST_DATA_DIR) + "/a2m_lie_fk_golden.npy");
  const double error = (joints.narrow(0, 0, golden.size(0)) - golden).abs().max().item<double>();
  EXPECT_LT(error, 1e-5);
}

TEST(Action2MotionLie, GeneratedJointsSurviveLieAndBack) {
  POSEGEN_REQUIRE_SHARED(shared);
  // Another model's output (Action2Motion's joints samples) through IK and FK
  // with its own per-frame bone lengths comes back to within float32 precision.
  const Skeleton& skeleton = humanact12_skeleton();
  const std::string input = shared + "/data/action2motion-samples/joints_motion_joints500000.npy";
  cli::ConvertOptions options;
  options.input = input;
  options.output = test::temp_path("a2m_joints_lie.npy");
  options.to = "lie";
  cli::convert_motion_file(options, skeleton);
  auto joints = read_motion_array(input, skeleton).values;
  auto lie = read_motion_array(options.output, skeleton).values;
  ASSERT_EQ(lie.sizes(), joints.sizes());
  auto back = forward_kinematics(skeleton, lie, bone_lengths(skeleton, joints));
  EXPECT_LT((back - joints).abs().max().item<double>(), 1e-4);
}

TEST(Action2MotionLie, BonesPerFrameRebuildsAClipWhoseBonesChangeLength) {
  POSEGEN_REQUIRE_SHARED(shared);
  // Action2Motion's generated joints have no fixed skeleton (a bone changes length by up to 6 cm
  // over a motion; HumanAct12's own SMPL fits hold theirs to 2e-6 m), so one frame's lengths cannot
  // rebuild such a clip and every frame's own lengths must, to float32 storage precision.
  const Skeleton& skeleton = humanact12_skeleton();
  const auto samples = read_motion_array(shared + "/data/action2motion-samples/joints_motion_joints500000.npy", skeleton);
  const auto original = samples.values[0];  // (T, J, 3)
  const std::string clip = test::temp_path("a2m_clip.npy"), lie = test::temp_path("a2m_clip_lie.npy"),
                    rebuilt = test::temp_path("a2m_clip_rebuilt.npy");
  write_npy(clip, original.to(torch::kFloat32));
  ASSERT_EQ(test::run_posegen("convert " + clip + " --to lie --out " + lie).exit_code, 0);
  auto result = test::run_posegen("convert " + lie + " --to joints --bones-per-frame " + clip + " --out " + rebuilt);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto rebuilt_joints = read_motion_array(rebuilt, skeleton).values[0];
  const double per_frame_error = (rebuilt_joints - original).abs().max().item<double>();
  EXPECT_LT(per_frame_error, 1e-5);
  result = test::run_posegen("convert " + lie + " --to joints --bones-from " + clip + " --out " + rebuilt);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const double one_frame_error = (read_motion_array(rebuilt, skeleton).values[0] - original).abs().max().item<double>();
  EXPECT_GT(one_frame_error, 1e-2);

  const std::string other = shared + "/data/HumanAct12/P01G01R01F0001T0064A0101.npy";  // 64 frames, not 60
  result = test::run_posegen("convert " + lie + " --to joints --bones-per-frame " + other + " --out " + rebuilt);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.output.find(other + ": has 64 frames; --bones-per-frame needs one clip of the input's 60"),
            std::string::npos)
      << result.output;
  result = test::run_posegen("convert " + lie + " --to joints --bones-per-frame " + clip + " --bones-from " + clip +
                             " --out " + rebuilt);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.output.find("give one of"), std::string::npos) << result.output;
}

TEST(ConvertCommand, BoneOptionsAreRefusedWhereNoBoneLengthsAreUsed) {
  const Skeleton& skeleton = humanact12_skeleton();
  const std::string clip = test::temp_path("convert_bone_options.npy");
  const auto lengths = torch::full({skeleton.num_joints()}, 0.2, torch::kFloat64);
  write_npy(clip, forward_kinematics(skeleton, torch::randn({8, skeleton.num_joints(), 3}, torch::kFloat64) * 0.3, lengths)
                      .to(torch::kFloat32));  // (8, 24, 3)
  cli::ConvertOptions options;
  options.input = clip;
  options.output = test::temp_path("convert_bone_options_out.npy");
  for (const std::string target : {"lie", "ntu25"}) {
    options.to = target;
    EXPECT_NO_THROW(cli::convert_motion_file(options, skeleton)) << target;
    options.bones_from_clip = clip;
    EXPECT_ERROR_CONTAINING(cli::convert_motion_file(options, skeleton), "--to " + target + ": uses no bone lengths");
    options.bones_from_clip.clear();
    options.bones_mean_data = "some/folder";
    EXPECT_ERROR_CONTAINING(cli::convert_motion_file(options, skeleton), "--to " + target + ": uses no bone lengths");
    options.bones_mean_data.clear();
  }
}
