#include <algorithm>
#include <string>

#include <gtest/gtest.h>

#include "data/bvh_file.h"
#include "data/npy.h"
#include "skeleton/skeleton.h"
#include "test_helpers.h"

using namespace posegen;

namespace {

// Three frames whose positions are worked out by hand below. The root's position channels stand
// in for its OFFSET; `knee` lists X Y Z and `tail` Z Y X, so a reader that composed channels or
// parents in another order would put `foot` elsewhere.
const char* kHandWorked = R"(HIERARCHY
ROOT hips
{
  OFFSET 5 5 5
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT knee
  {
    OFFSET 0 1 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    JOINT foot
    {
      OFFSET 0 0 1
      CHANNELS 0
      End Site
      {
        OFFSET 0 0 9
      }
    }
  }
  JOINT tail
  {
    OFFSET 2 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 0 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.05
0 0 0 0 0 0   0 0 0    0 0 0
1 2 3 90 0 0  90 0 0   0 0 0
0 0 0 0 0 0   90 90 0  0 0 0
)";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return at == std::string::npos ? text : text.replace(at, from.size(), to);
}

}  // namespace

TEST(BvhFile, ForwardKinematicsOfAHandWorkedFile) {
  const BvhMotion motion = parse_bvh(kHandWorked, "hand.bvh");
  EXPECT_EQ(motion.joint_names, (std::vector<std::string>{"hips", "knee", "foot", "tail"}));
  EXPECT_EQ(motion.parents, (std::vector<int>{-1, 0, 1, 0}));
  EXPECT_DOUBLE_EQ(motion.frame_time, 0.05);
  const auto expected = torch::tensor(
      {// frame 0: offsets only, the root at its position channels (0, 0, 0), not its OFFSET
       0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 2.0, 0.0, 0.0,
       // frame 1: root at (1, 2, 3) turned 90 degrees about z; knee's x turn then root's z turn
       // take foot's (0, 0, 1) to (1, 0, 0)
       1.0, 2.0, 3.0, 0.0, 2.0, 3.0, 1.0, 2.0, 3.0, 1.0, 4.0, 3.0,
       // frame 2: knee Rx(90) Ry(90) takes (0, 0, 1) to (1, 0, 0); Ry(90) Rx(90) would give (0, -1, 0)
       0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 2.0, 0.0, 0.0},
      torch::kFloat64).view({3, 4, 3});
  ASSERT_EQ(motion.positions.sizes(), expected.sizes());
  EXPECT_LT((motion.positions - expected).abs().max().item<double>(), 1e-12) << motion.positions;
}

TEST(BvhFile, MalformedFilesAreOneLineNamingTheFileAndLine) {
  struct Case {
    std::string text, expected;
  };
  const std::string good = kHandWorked;
  const std::vector<Case> cases = {
      {"", "x.bvh: line 1: the file ends where 'HIERARCHY' should be"},
      {replaced(good, "HIERARCHY\n", ""), "x.bvh: line 1: expected 'HIERARCHY', found 'ROOT'"},
      {replaced(good, "Zrotation Xrotation Yrotation", "Zrotation Wrotation Yrotation"),
       "x.bvh: line 5: unknown channel 'Wrotation'"},
      {replaced(good, "CHANNELS 3 Xrotation", "CHANNELS 7 Xrotation"), "x.bvh: line 9: CHANNELS must be followed by a count from 0 to 6"},
      {replaced(good, "90 90 0  0 0 0", "90 90 0  0 0"), "Frames: 3 of 12 channels need 36 values, the MOTION section has 35"},
      {replaced(good, "1 2 3 90", "1 2 x 90"), "x.bvh: line 34: expected a channel value (a finite number), found 'x'"},
      {replaced(good, "1 2 3 90", "1 2 nan 90"), "x.bvh: line 34: expected a channel value (a finite number), found 'nan'"},
      {replaced(good, "1 2 3 90", "1 2 1e999 90"), "found '1e999'"},
      {replaced(good, "JOINT tail", "JOINT knee"), "joint name 'knee' appears twice"},
      {replaced(good, "Frames: 3", "Frames: 0"), "Frames: must be a whole number of at least 1, got 0"},
      {replaced(good, "Frame Time: 0.05", "Frame Time: -1"), "Frame Time: must be positive, got -1"},
      {replaced(good, "    OFFSET 2 0 0\n", ""), "joint 'tail' has no OFFSET"},
      {replaced(good, "OFFSET 0 1 0", "OFFSET 0 1"), "expected an OFFSET coordinate (a finite number), found 'CHANNELS'"},
      {good.substr(0, good.find("JOINT foot")), "the file ends where OFFSET, CHANNELS, JOINT, End Site or '}' should be"},
      {replaced(good, "MOTION", "ROOT other\n{\nOFFSET 0 0 0\n}\nMOTION"), "more than one ROOT"},
  };
  for (const auto& c : cases) {
    try {
      parse_bvh(c.text, "x.bvh");
      ADD_FAILURE() << "no error for: " << c.expected;
    } catch (const Error& error) {
      const std::string message = error.what();
      EXPECT_NE(message.find(c.expected), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
  }
}

TEST(BvhFile, JointsAreTakenByTheSkeletonsNames) {
  const BvhMotion motion = parse_bvh(kHandWorked, "hand.bvh");
  Skeleton skeleton;
  skeleton.name = "three";
  skeleton.joint_names = {"hips", "tail", "foot"};
  const auto joints = bvh_joints_for_skeleton(motion, skeleton, "-y", "hand.bvh");  // (T, 3, 3), axes kept
  EXPECT_TRUE(torch::equal(joints.select(1, 1), motion.positions.select(1, 3)));
  EXPECT_TRUE(torch::equal(joints.select(1, 2), motion.positions.select(1, 2)));
  // A y-up file (BVH's convention) is turned half a turn about x into posegen's y-down axes, and
  // a z-up one a quarter turn: the file's up becomes -y.
  const auto from_y_up = bvh_joints_for_skeleton(motion, skeleton, "y", "hand.bvh");
  EXPECT_TRUE(torch::equal(from_y_up, joints * torch::tensor({1.0, -1.0, -1.0}, torch::kFloat64)));
  const auto from_z_up = bvh_joints_for_skeleton(motion, skeleton, "z", "hand.bvh");
  EXPECT_TRUE(torch::allclose(from_z_up.select(2, 1), -joints.select(2, 2)));
  EXPECT_ERROR_CONTAINING(bvh_joints_for_skeleton(motion, skeleton, "w", "hand.bvh"), "--bvh-up-axis: up_axis must be");
  EXPECT_ERROR_CONTAINING(bvh_joints_for_skeleton(motion, humanact12_skeleton(), "y", "hand.bvh"),
                          "hand.bvh: has no joint named 'pelvis' (a joint of the humanact12 skeleton; give --skeleton a "
                          "skeleton JSON whose joint names are the file's: hips, knee, foot, tail)");
  EXPECT_TRUE(is_bvh_path("a/walk.BVH"));
  EXPECT_FALSE(is_bvh_path("a.bvh/walk.npy"));
}

// What an animator does: generated motions out as BVH (`export`), and a BVH back in as joints
// (`convert`), drawn (`render`) or as Lie parameters.
TEST(CommandLine, BvhFilesComeBackInAsJoints) {
  const std::string motions = test::temp_path("bvh_in.npy"), bvh = test::temp_path("bvh_in.bvh");
  ASSERT_EQ(test::run_posegen("generate --action boxing --count 2 --frames 30 --seed 4 --out " + motions).exit_code, 0);
  auto exported = test::run_posegen("export " + motions + " --index 1 --bvh " + bvh);
  ASSERT_EQ(exported.exit_code, 0) << exported.output;
  const auto original = read_npy(motions).view({2, 30, 24, 3})[1].to(torch::kFloat64);

  const std::string joints = test::temp_path("bvh_joints.npy");
  auto converted = test::run_posegen("convert " + bvh + " --to joints --out " + joints);
  ASSERT_EQ(converted.exit_code, 0) << converted.output;
  const auto back = read_npy(joints);
  ASSERT_EQ(back.sizes(), (std::vector<int64_t>{30, 24, 3}));
  EXPECT_LT((back.to(torch::kFloat64) - original).abs().max().item<double>(), 1e-4);

  // The file is y-up, as BVH tools assume (posegen's own axes are HumanAct12's, y down): the head
  // (joint 15) is above the pelvis on the file's y. --bvh-up-axis -y keeps posegen's axes, in
  // both directions.
  const auto head_height = [](const std::string& file) {
    const auto in_file_axes = bvh_joints_for_skeleton(read_bvh(file), humanact12_skeleton(), "-y", file);
    return (in_file_axes.select(1, 15) - in_file_axes.select(1, 0)).select(1, 1).mean().item<double>();
  };
  EXPECT_GT(head_height(bvh), 0.3);
  const std::string kept_axes = test::temp_path("bvh_kept_axes.bvh"), kept_joints = test::temp_path("bvh_kept.npy");
  ASSERT_EQ(test::run_posegen("export " + motions + " --index 1 --bvh-up-axis -y --bvh " + kept_axes).exit_code, 0);
  EXPECT_LT(head_height(kept_axes), -0.3);
  ASSERT_EQ(test::run_posegen("convert " + kept_axes + " --bvh-up-axis -y --to joints --out " + kept_joints).exit_code, 0);
  EXPECT_LT((read_npy(kept_joints).to(torch::kFloat64) - original).abs().max().item<double>(), 1e-4);

  // Centimetres to metres.
  const std::string scaled = test::temp_path("bvh_joints_scaled.npy");
  ASSERT_EQ(test::run_posegen("convert " + bvh + " --to joints --unit-scale 0.01 --out " + scaled).exit_code, 0);
  EXPECT_TRUE(torch::allclose(read_npy(scaled), back * 0.01, 1e-6, 1e-9));
  // Lie parameters straight from the BVH are those of its joints.
  const std::string lie = test::temp_path("bvh_lie.npy"), lie_of_joints = test::temp_path("bvh_lie_of_joints.npy");
  ASSERT_EQ(test::run_posegen("convert " + bvh + " --to lie --out " + lie).exit_code, 0);
  ASSERT_EQ(test::run_posegen("convert " + joints + " --to lie --out " + lie_of_joints).exit_code, 0);
  EXPECT_EQ(read_npy(lie).sizes(), (std::vector<int64_t>{30, 72}));
  EXPECT_TRUE(torch::allclose(read_npy(lie), read_npy(lie_of_joints), 1e-4, 1e-5));
  auto rendered = test::run_posegen("render " + bvh + " --out " + test::temp_path("bvh.png"));
  EXPECT_EQ(rendered.exit_code, 0) << rendered.output;

  struct Case {
    std::string arguments, expected;
  };
  const std::vector<Case> refused = {
      {"convert " + motions + " --to lie --unit-scale 0.01 --out " + lie, "--unit-scale: is for BVH input"},
      {"convert " + bvh + " --to joints --unit-scale 0 --out " + lie, "--unit-scale: must be a positive number"},
      {"convert " + bvh + " --to joints --bones-from " + motions + " --out " + lie, "a BVH file brings its own bone lengths"},
      {"convert " + bvh + " --to joints --skeleton ntu25 --out " + lie, "has no joint named 'spine_base'"},
      {"convert " + bvh + " --to joints --bvh-up-axis x --out " + lie, "--bvh-up-axis: up_axis must be -y, y, z or -z"},
      {"convert " + motions + " --to lie --bvh-up-axis z --out " + lie, "--bvh-up-axis: is for BVH input"},
      {"export " + motions + " --bvh-up-axis up --bvh " + test::temp_path("x.bvh"), "--bvh-up-axis: up_axis must be"},
  };
  for (const auto& c : refused) {
    auto result = test::run_posegen(c.arguments);
    EXPECT_EQ(result.exit_code, 1) << c.arguments;
    EXPECT_NE(result.output.find(c.expected), std::string::npos) << c.arguments << "\n" << result.output;
    EXPECT_EQ(std::count(result.output.begin(), result.output.end(), '\n'), 1) << result.output;
  }
}
