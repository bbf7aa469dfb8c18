#include <algorithm>
#include <numeric>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "data/bvh_file.h"
#include "data/npy.h"
#include "output/bvh.h"
#include "skeleton/kinematics.h"
#include "skeleton/skeleton.h"
#include "test_helpers.h"
#include "util/files.h"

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

// A rig modelled on cgspeed's BVH conversion of CMU's mocap: hip and lower-back joints at their
// parent's place (OFFSET 0 0 0), a zero-length thumb whose only length is its End Site's, and
// mixed-case side names (LeftUpLeg, LThumb). Unlike CMU's, the left thumb has a length, so that the
// hand branches into a finger chain and a thumb chain. foreign_rig_motion adds a MOTION section.
const char* kForeignRigHierarchy = R"(HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT LHipJoint
  {
    OFFSET 0 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT LeftUpLeg
    {
      OFFSET 1.5 -2 1
      CHANNELS 3 Zrotation Yrotation Xrotation
      JOINT LeftLeg
      {
        OFFSET 0 -7 0
        CHANNELS 3 Zrotation Yrotation Xrotation
        End Site
        {
          OFFSET 0 -7 0
        }
      }
    }
  }
  JOINT RHipJoint
  {
    OFFSET 0 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT RightUpLeg
    {
      OFFSET -1.5 -2 1
      CHANNELS 3 Zrotation Yrotation Xrotation
      JOINT RightLeg
      {
        OFFSET 0 -7 0
        CHANNELS 3 Zrotation Yrotation Xrotation
      }
    }
  }
  JOINT LowerBack
  {
    OFFSET 0 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT Spine
    {
      OFFSET 0 2 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      JOINT Spine1
      {
        OFFSET 0 2 0
        CHANNELS 3 Zrotation Yrotation Xrotation
        JOINT Neck
        {
          OFFSET 0 1.5 0
          CHANNELS 3 Zrotation Yrotation Xrotation
        }
        JOINT LeftShoulder
        {
          OFFSET 1 1 0
          CHANNELS 3 Zrotation Yrotation Xrotation
          JOINT LeftArm
          {
            OFFSET 3 0 0
            CHANNELS 3 Zrotation Yrotation Xrotation
            JOINT LeftHand
            {
              OFFSET 5 0 0
              CHANNELS 3 Zrotation Yrotation Xrotation
              JOINT LThumb
              {
                OFFSET 0.5 0 0.5
                CHANNELS 3 Zrotation Yrotation Xrotation
              }
              JOINT LeftFingerBase
              {
                OFFSET 1 0 0
                CHANNELS 3 Zrotation Yrotation Xrotation
                JOINT LeftHandIndex1
                {
                  OFFSET 0.5 0 0
                  CHANNELS 3 Zrotation Yrotation Xrotation
                }
              }
            }
          }
        }
        JOINT RightShoulder
        {
          OFFSET -1 1 0
          CHANNELS 3 Zrotation Yrotation Xrotation
          JOINT RightArm
          {
            OFFSET -3 0 0
            CHANNELS 3 Zrotation Yrotation Xrotation
            JOINT RThumb
            {
              OFFSET 0 0 0
              CHANNELS 3 Zrotation Yrotation Xrotation
              End Site
              {
                OFFSET -0.5 0 0.5
              }
            }
          }
        }
      }
    }
  }
}
)";

// A rig's hierarchy with `frames` frames of random rotations (degrees): 6 root channels and 3 for
// every other joint.
std::string foreign_rig_motion(int frames, const std::string& hierarchy = kForeignRigHierarchy) {
  int joints = 0;
  for (size_t at = hierarchy.find("CHANNELS 3"); at != std::string::npos; at = hierarchy.find("CHANNELS 3", at + 1)) ++joints;
  std::string text = hierarchy + "MOTION\nFrames: " + std::to_string(frames) + "\nFrame Time: 0.008333\n";
  torch::manual_seed(3);
  const auto values = torch::randn({frames, 6 + 3 * joints}, torch::kFloat64) * 20.0;
  for (int t = 0; t < frames; ++t) {
    for (int c = 0; c < values.size(1); ++c) text += std::to_string(values[t][c].item<double>()) + " ";
    text += "\n";
  }
  return text;
}

// A skeleton's chains as (side, joint names...) lists, sorted, so that skeletons whose joints are
// numbered differently compare.
std::vector<std::vector<std::string>> named_chains(const Skeleton& skeleton) {
  std::vector<std::vector<std::string>> chains;
  for (size_t c = 0; c < skeleton.chains.size(); ++c) {
    std::vector<std::string> names = {skeleton.chain_sides.empty() ? "centre" : skeleton.chain_sides[c]};
    for (int joint : skeleton.chains[c]) names.push_back(skeleton.joint_names[joint]);
    chains.push_back(names);
  }
  std::sort(chains.begin(), chains.end());
  return chains;
}

int index_of(const Skeleton& skeleton, const std::string& name) {
  const auto found = std::find(skeleton.joint_names.begin(), skeleton.joint_names.end(), name);
  EXPECT_NE(found, skeleton.joint_names.end()) << name;
  return static_cast<int>(found - skeleton.joint_names.begin());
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
      // A count above the names that follow: the line is short, not the next keyword a channel.
      {replaced(good, "CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"), "x.bvh: line 9: joint 'knee': CHANNELS 4 names only 3 channels"},
      // A binary file: its bytes are escaped, never put on the terminal as they are.
      {std::string("\x7f" "ELF\x02\x01\x01\x00\x00 \x1b[31m \xff\xfe", 16), "expected 'HIERARCHY', found '\\x7fELF\\x02\\x01\\x01"},
  };
  for (const auto& c : cases) {
    try {
      parse_bvh(c.text, "x.bvh");
      ADD_FAILURE() << "no error for: " << c.expected;
    } catch (const Error& error) {
      const std::string message = error.what();
      EXPECT_NE(message.find(c.expected), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
      for (const unsigned char byte : message) EXPECT_TRUE(byte >= 0x20 && byte < 0x7f) << "a raw byte in: " << message;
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
                          "hand.bvh: has no joint named 'pelvis' (a joint of the humanact12 skeleton); its joints are "
                          "hips, knee, foot, tail: `posegen convert hand.bvh --to skeleton --out RIG.json` makes a "
                          "skeleton of them");
  EXPECT_TRUE(is_bvh_path("a/walk.BVH"));
  EXPECT_FALSE(is_bvh_path("a.bvh/walk.npy"));
}

// posegen's own export, read back as a skeleton, is the skeleton it was written from: the same
// names, parents, chains, sides and rest directions (only the joint order is the file's), in either
// up axis. HumanAct12's rig and NTU's (whose wrists branch into hand and thumb) are both checked.
TEST(BvhFile, SkeletonOfPosegensOwnExportIsTheSkeletonItWasWrittenFrom) {
  for (const Skeleton* skeleton : {&humanact12_skeleton(), &ntu25_skeleton()}) {
    torch::manual_seed(5);
    const int joint_count = skeleton->num_joints();
    const auto pose = torch::randn({4, joint_count, 3}, torch::kFloat64) * 0.4;
    const auto joints = forward_kinematics(*skeleton, pose, torch::full({joint_count}, 0.25, torch::kFloat64));
    for (const std::string up_axis : {"y", "z"}) {
      const auto motion = parse_bvh(bvh_text(*skeleton, joints, 20, up_axis), "own.bvh");
      const Skeleton derived = skeleton_from_bvh(motion, "own", "own.bvh");
      const std::string where = skeleton->name + ", up " + up_axis;
      ASSERT_EQ(derived.num_joints(), joint_count) << where;  // the writer's *_branch helpers are left out
      EXPECT_EQ(named_chains(derived), named_chains(*skeleton)) << where;
      const auto read = bvh_joints_for_skeleton(motion, derived, up_axis, "own.bvh");  // (4, J, 3)
      for (int j = 0; j < joint_count; ++j) {
        const int original = index_of(*skeleton, derived.joint_names[j]);
        if (j > 0) EXPECT_EQ(derived.joint_names[derived.parents[j]], skeleton->joint_names[skeleton->parents[original]]);
        for (int k = 0; k < 3; ++k)
          EXPECT_NEAR(derived.rest_directions[j][k], skeleton->rest_directions[original][k], 1e-6) << where << " " << j;
        EXPECT_LT((read.select(1, j) - joints.select(1, original)).abs().max().item<double>(), 1e-5) << where << " " << j;
      }
    }
  }
}

// Another tool's rig: zero-length joints are left out, the hand branches into a finger chain that
// goes on and a thumb chain of its own, sides come from mixed-case names, and the skeleton works:
// IK then FK on it gives the file's joints back, and mirroring swaps LeftX and RightX.
TEST(BvhFile, SkeletonOfAForeignRig) {
  const BvhMotion motion = parse_bvh(foreign_rig_motion(5), "cmu.bvh");
  const Skeleton skeleton = skeleton_from_bvh(motion, "cmu", "cmu.bvh");
  EXPECT_EQ(skeleton.name, "cmu");
  EXPECT_EQ(skeleton.joint_names,
            (std::vector<std::string>{"Hips", "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg", "Spine", "Spine1", "Neck",
                                      "LeftShoulder", "LeftArm", "LeftHand", "LThumb", "LeftFingerBase", "LeftHandIndex1",
                                      "RightShoulder", "RightArm"}));
  EXPECT_EQ(skeleton.parents, (std::vector<int>{-1, 0, 1, 0, 3, 0, 5, 6, 6, 8, 9, 10, 10, 12, 6, 14}));
  EXPECT_EQ(skeleton.chains, (std::vector<std::vector<int>>{
                                 {0, 1, 2}, {0, 3, 4}, {0, 5, 6, 7}, {6, 8, 9, 10, 12, 13}, {6, 14, 15}, {10, 11}}));
  EXPECT_EQ(skeleton.chain_sides, (std::vector<std::string>{"left", "right", "centre", "left", "right", "left"}));
  const double norm = std::sqrt(1.5 * 1.5 + 2 * 2 + 1);
  EXPECT_NEAR(skeleton.rest_directions[1][0], 1.5 / norm, 1e-12);
  EXPECT_NEAR(skeleton.rest_directions[1][1], -2 / norm, 1e-12);
  EXPECT_NEAR(skeleton.rest_directions[1][2], 1 / norm, 1e-12);
  EXPECT_EQ(skeleton.rest_directions[7], (std::array<double, 3>{0, 1, 0}));
  const auto mirror = skeleton.mirror_permutation();
  EXPECT_EQ(mirror[1], 3);
  EXPECT_EQ(mirror[15], 9);
  EXPECT_EQ(mirror[11], 11);  // RThumb, of no length, is left out
  EXPECT_EQ(mirror[7], 7);

  const auto joints = bvh_joints_for_skeleton(motion, skeleton, "y", "cmu.bvh");  // (5, 16, 3)
  for (const std::string name : {"Hips", "LeftLeg", "LThumb", "LeftHandIndex1", "RightArm"})
    EXPECT_TRUE(torch::equal(joints.select(1, index_of(skeleton, name)) * torch::tensor({1.0, -1.0, -1.0}, torch::kFloat64),
                             motion.positions.select(1, std::find(motion.joint_names.begin(), motion.joint_names.end(), name) -
                                                            motion.joint_names.begin())))
        << name;
  const auto rebuilt = forward_kinematics(skeleton, inverse_kinematics(skeleton, joints), bone_lengths(skeleton, joints));
  EXPECT_LT((rebuilt - joints).abs().max().item<double>(), 1e-9);

  // A chest that branches into two shoulders and no neck: the centre chain ends there, and each
  // arm starts a chain of its own.
  const std::string neckless = replaced(kForeignRigHierarchy,
                                        "JOINT Neck\n        {\n          OFFSET 0 1.5 0\n"
                                        "          CHANNELS 3 Zrotation Yrotation Xrotation\n        }\n",
                                        "");
  const Skeleton chest = skeleton_from_bvh(parse_bvh(foreign_rig_motion(2, neckless), "chest.bvh"), "chest", "chest.bvh");
  EXPECT_EQ(chest.chains, (std::vector<std::vector<int>>{
                              {0, 1, 2}, {0, 3, 4}, {0, 5, 6}, {6, 7, 8, 9, 11, 12}, {6, 13, 14}, {9, 10}}));

  const std::string flat = "HIERARCHY\nROOT a\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n"
                           "  JOINT b\n  {\n    OFFSET 0 0 0\n    CHANNELS 0\n  }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n";
  EXPECT_ERROR_CONTAINING(skeleton_from_bvh(parse_bvh(flat, "flat.bvh"), "flat", "flat.bvh"),
                          "flat.bvh: every joint sits at its parent's place (all OFFSETs are zero)");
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
  // export and render read a BVH in its units too: centimetres in, metres out.
  const std::string exported_scaled = test::temp_path("bvh_exported_scaled.npy");
  auto scaled_export = test::run_posegen("export " + bvh + " --unit-scale 0.01 --npy " + exported_scaled);
  ASSERT_EQ(scaled_export.exit_code, 0) << scaled_export.output;
  EXPECT_TRUE(torch::allclose(read_npy(exported_scaled), back * 0.01, 1e-6, 1e-9));
  // Lie parameters straight from the BVH are those of its joints.
  const std::string lie = test::temp_path("bvh_lie.npy"), lie_of_joints = test::temp_path("bvh_lie_of_joints.npy");
  ASSERT_EQ(test::run_posegen("convert " + bvh + " --to lie --out " + lie).exit_code, 0);
  ASSERT_EQ(test::run_posegen("convert " + joints + " --to lie --out " + lie_of_joints).exit_code, 0);
  EXPECT_EQ(read_npy(lie).sizes(), (std::vector<int64_t>{30, 72}));
  EXPECT_TRUE(torch::allclose(read_npy(lie), read_npy(lie_of_joints), 1e-4, 1e-5));
  // A skeleton JSON made from the file's hierarchy reads the same joints, in the file's joint order.
  const std::string rig = test::temp_path("bvh_rig.json"), rig_joints = test::temp_path("bvh_rig_joints.npy");
  auto made = test::run_posegen("convert " + bvh + " --to skeleton --out " + rig);
  ASSERT_EQ(made.exit_code, 0) << made.output;
  EXPECT_NE(made.output.find("of 24 joints in 5 chains from the file's 30 joints (left out, at their parent's place: "
                             "left_hip_branch, right_hip_branch, spine1_branch, neck_branch, left_collar_branch, "
                             "right_collar_branch)"),
            std::string::npos)
      << made.output;
  ASSERT_EQ(test::run_posegen("convert " + bvh + " --skeleton " + rig + " --to joints --out " + rig_joints).exit_code, 0);
  const Skeleton rig_skeleton = load_skeleton(rig);
  std::vector<int64_t> in_file_order;
  for (const auto& name : rig_skeleton.joint_names)
    in_file_order.push_back(std::find(humanact12_skeleton().joint_names.begin(), humanact12_skeleton().joint_names.end(), name) -
                            humanact12_skeleton().joint_names.begin());
  EXPECT_TRUE(torch::equal(read_npy(rig_joints), back.index_select(1, torch::tensor(in_file_order))));
  auto rendered = test::run_posegen("render " + bvh + " --out " + test::temp_path("bvh.png"));
  EXPECT_EQ(rendered.exit_code, 0) << rendered.output;

  struct Case {
    std::string arguments, expected;
  };
  const std::vector<Case> refused = {
      {"convert " + motions + " --to lie --unit-scale 0.01 --out " + lie, "--unit-scale: is for BVH input"},
      {"render " + motions + " --unit-scale 0.01 --out " + test::temp_path("x.png"), "--unit-scale: is for BVH input"},
      {"export " + bvh + " --unit-scale -1 --npy " + test::temp_path("x.npy"), "--unit-scale: must be a positive number"},
      {"convert " + bvh + " --to joints --unit-scale 0 --out " + lie, "--unit-scale: must be a positive number"},
      {"convert " + bvh + " --to joints --bones-from " + motions + " --out " + lie, "a BVH file brings its own bone lengths"},
      {"convert " + bvh + " --to joints --skeleton ntu25 --out " + lie, "has no joint named 'spine_base'"},
      {"convert " + bvh + " --to joints --bvh-up-axis x --out " + lie, "--bvh-up-axis: up_axis must be -y, y, z or -z"},
      {"convert " + motions + " --to lie --bvh-up-axis z --out " + lie, "--bvh-up-axis: is for BVH input"},
      {"export " + motions + " --bvh-up-axis up --bvh " + test::temp_path("x.bvh"), "--bvh-up-axis: up_axis must be"},
      // The range check applies to the scaled joints: a wrong --unit-scale makes kilometres of a body.
      {"convert " + bvh + " --to joints --unit-scale 1e7 --out " + lie, "is beyond 1e+06 in magnitude"},
      {"convert " + motions + " --to skeleton --out " + test::temp_path("s.json"), "--to skeleton reads a BVH file's hierarchy"},
      {"convert " + bvh + " --to skeleton --skeleton ntu25 --out " + test::temp_path("s.json"), "--skeleton: is the skeleton"},
      {"convert " + bvh + " --to skeleton --out " + test::temp_path("s.npy"), "s.npy: --to skeleton writes a skeleton JSON"},
      {"convert " + bvh + " --to skeleton --unit-scale 0.01 --out " + test::temp_path("s.json"), "takes no unit scale"},
      {"convert " + bvh + " --to skeleton --bvh-up-axis z --out " + test::temp_path("s.json"), "--bvh-up-axis: a skeleton keeps"},
  };
  for (const auto& c : refused) {
    auto result = test::run_posegen(c.arguments);
    EXPECT_EQ(result.exit_code, 1) << c.arguments;
    EXPECT_NE(result.output.find(c.expected), std::string::npos) << c.arguments << "\n" << result.output;
    EXPECT_EQ(std::count(result.output.begin(), result.output.end(), '\n'), 1) << result.output;
  }
}

// A BVH file carries its frame rate (Frame Time). What is made from it plays at that rate unless
// --fps says otherwise: a 120 fps capture re-exported at posegen's 20 would play six times slower.
TEST(CommandLine, ABvhFilesFrameRateIsKeptUnlessFpsIsGiven) {
  const std::string motions = test::temp_path("rate_in.npy"), capture = test::temp_path("rate_120.bvh");
  ASSERT_EQ(test::run_posegen("generate --action walk --count 1 --frames 30 --seed 2 --out " + motions).exit_code, 0);
  ASSERT_EQ(test::run_posegen("export " + motions + " --fps 120 --bvh " + capture).exit_code, 0);
  const auto frame_time_line = [](const std::string& file) {
    const std::string text = read_file(file);
    const size_t at = text.find("Frame Time:");
    return at == std::string::npos ? std::string("(none)") : text.substr(at, text.find('\n', at) - at);
  };
  EXPECT_NEAR(read_bvh(capture).frame_time, 1.0 / 120, 1e-9);

  const std::string again = test::temp_path("rate_again.bvh"), json = test::temp_path("rate_again.json");
  auto reexported = test::run_posegen("export " + capture + " --bvh " + again + " --json " + json);
  ASSERT_EQ(reexported.exit_code, 0) << reexported.output;
  EXPECT_EQ(frame_time_line(again), frame_time_line(capture));
  EXPECT_NEAR(nlohmann::json::parse(read_file(json)).at("fps").get<double>(), 120, 1e-6);
  // --fps still wins, and a .npy file, which stores no rate, still gets 20.
  const std::string given = test::temp_path("rate_given.bvh"), from_npy = test::temp_path("rate_npy.bvh");
  ASSERT_EQ(test::run_posegen("export " + capture + " --fps 30 --bvh " + given).exit_code, 0);
  EXPECT_NEAR(read_bvh(given).frame_time, 1.0 / 30, 1e-9);
  ASSERT_EQ(test::run_posegen("export " + motions + " --bvh " + from_npy).exit_code, 0);
  EXPECT_NEAR(read_bvh(from_npy).frame_time, 1.0 / 20, 1e-9);

  // The GIF of a 120 fps file keeps every 3rd frame at 2.5 cs on average, the capture's speed:
  // 30 frames take 25 cs.
  const std::string gif = test::temp_path("rate.gif");
  auto rendered = test::run_posegen("render " + capture + " --gif " + gif);
  ASSERT_EQ(rendered.exit_code, 0) << rendered.output;
  const auto delays = test::read_gif_delays(gif);
  ASSERT_EQ(delays.size(), 10u);
  for (int delay : delays) EXPECT_TRUE(delay == 2 || delay == 3) << delay;
  EXPECT_EQ(std::accumulate(delays.begin(), delays.end(), 0), 25);

  // The report reads a BVH file as the other commands do: its units, its axes and its rate.
  const std::string page = test::temp_path("rate.html");
  auto reported = test::run_posegen("report --motions " + capture + " --unit-scale 0.5 --out " + page);
  ASSERT_EQ(reported.exit_code, 0) << reported.output;
  EXPECT_NE(read_file(page).find("\"fps\":120.0000"), std::string::npos);
  for (const auto& [arguments, expected] : std::vector<std::pair<std::string, std::string>>{
           {"report --motions " + motions + " --unit-scale 0.5 --out " + page, "--unit-scale: is for BVH input"},
           {"report --motions " + motions + " --bvh-up-axis z --out " + page, "--bvh-up-axis: is for BVH input"},
           {"report --motions " + capture + " --bvh-up-axis x --out " + page, "--bvh-up-axis: up_axis must be"},
           {"export " + capture + " --fps 0 --bvh " + again, "--fps: must be a positive number"}}) {
    auto result = test::run_posegen(arguments);
    EXPECT_EQ(result.exit_code, 1) << arguments;
    EXPECT_NE(result.output.find(expected), std::string::npos) << arguments << "\n" << result.output;
  }
}
