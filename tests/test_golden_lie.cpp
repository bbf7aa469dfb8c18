// Action2Motion Lie parameters -> joints must match an independent Python
// implementation of Action2Motion's forward kinematics (scripts/make_lie_golden.py).
#include <gtest/gtest.h>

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
  ConvertOptions options;
  options.input = input;
  options.output = test::temp_path("a2m_joints_lie.npy");
  options.to = "lie";
  convert_motion_file(options, skeleton);
  auto joints = read_motion_array(input, skeleton).values;
  auto lie = read_motion_array(options.output, skeleton).values;
  ASSERT_EQ(lie.sizes(), joints.sizes());
  auto back = forward_kinematics(skeleton, lie, bone_lengths(skeleton, joints));
  EXPECT_LT((back - joints).abs().max().item<double>(), 1e-4);
}
