#include <gtest/gtest.h>

#include "skeleton/kinematics.h"
#include "skeleton/skeleton.h"
#include "util/error.h"

using namespace posegen;

TEST(Skeleton, BuiltInHumanAct12MatchesAction2Motion) {
  const Skeleton& skeleton = humanact12_skeleton();
  EXPECT_EQ(skeleton.num_joints(), 24);
  EXPECT_EQ(skeleton.pose_size(), 72);
  const std::vector<std::vector<int>> chains = {
      {0, 1, 4, 7, 10}, {0, 2, 5, 8, 11}, {0, 3, 6, 9, 12, 15}, {9, 13, 16, 18, 20, 22}, {9, 14, 17, 19, 21, 23}};
  EXPECT_EQ(skeleton.chains, chains);
  EXPECT_EQ(skeleton.bones().size(), 23u);
  for (int j = 1; j < 24; ++j) {
    const auto& d = skeleton.rest_directions[j];
    EXPECT_DOUBLE_EQ(d[0] * d[0] + d[1] * d[1] + d[2] * d[2], 1.0) << "joint " << j;
  }
  // Every chain starts from the identity: the arms do not inherit spine3's rotation.
  const auto rotation_parents = skeleton.rotation_parents();
  EXPECT_EQ(rotation_parents[13], -1);
  EXPECT_EQ(rotation_parents[14], -1);
  EXPECT_EQ(rotation_parents[12], 9);
  EXPECT_EQ(rotation_parents[1], -1);
  EXPECT_EQ(rotation_parents[16], 13);
}

// Rigs from other tools spell sides in many ways; a skeleton made from their BVH files
// (skeleton_from_bvh) takes its chain sides and mirror images from these names.
TEST(Skeleton, SidesAndMirrorNamesAsOtherToolsSpellThem) {
  struct Case {
    std::string name, side, mirrored;
  };
  const std::vector<Case> cases = {
      {"left_hip", "left", "right_hip"},         {"shoulder_right", "right", "shoulder_left"},
      {"LeftUpLeg", "left", "RightUpLeg"},       {"mixamorig:RightHand", "right", "mixamorig:LeftHand"},
      {"LEFT_FOOT", "left", "RIGHT_FOOT"},       {"LHipJoint", "left", "RHipJoint"},
      {"RThumb", "right", "LThumb"},             {"thigh.L", "left", "thigh.R"},
      {"Bip01 R Calf", "right", "Bip01 L Calf"}, {"l_knee", "left", "r_knee"},
      {"upperarm_r", "right", "upperarm_l"},     {"LowerBack", "centre", "LowerBack"},
      {"ROOT", "centre", "ROOT"},                {"Root", "centre", "Root"},
      {"Hips", "centre", "Hips"},                {"Spine1", "centre", "Spine1"},
      {"pelvis", "centre", "pelvis"},            {"Neck_Lower", "centre", "Neck_Lower"},
  };
  for (const auto& c : cases) {
    EXPECT_EQ(side_from_joint_name(c.name), c.side) << c.name;
    EXPECT_EQ(mirrored_joint_name(c.name), c.mirrored) << c.name;
  }
}

TEST(Skeleton, MirrorSwapsLeftAndRightJoints) {
  for (const Skeleton* skeleton : {&humanact12_skeleton(), &ntu25_skeleton()}) {
    const auto mirror = skeleton->mirror_permutation();
    int swapped = 0;
    for (int j = 0; j < skeleton->num_joints(); ++j) {
      EXPECT_EQ(mirror[mirror[j]], j) << skeleton->joint_names[j];  // an involution
      const std::string& name = skeleton->joint_names[j];
      const std::string& image = skeleton->joint_names[mirror[j]];
      if (name.find("left") != std::string::npos) {
        EXPECT_NE(image.find("right"), std::string::npos) << name << " -> " << image;
        ++swapped;
      } else if (name.find("right") == std::string::npos) {
        EXPECT_EQ(mirror[j], j) << name;
      }
    }
    EXPECT_EQ(swapped, skeleton->name == "humanact12" ? 9 : 10) << skeleton->name;
  }
  EXPECT_EQ(humanact12_skeleton().joint_names[humanact12_skeleton().mirror_permutation()[20]], "right_wrist");
}

TEST(Skeleton, JsonRoundTrip) {
  const Skeleton& skeleton = humanact12_skeleton();
  const Skeleton again = skeleton_from_json(skeleton_to_json(skeleton), "round trip");
  EXPECT_EQ(again.joint_names, skeleton.joint_names);
  EXPECT_EQ(again.parents, skeleton.parents);
  EXPECT_EQ(again.chains, skeleton.chains);
  EXPECT_EQ(again.rest_directions, skeleton.rest_directions);
}

TEST(Skeleton, OtherSkeletonWorksFromItsJsonAlone) {
  const Skeleton skeleton = load_skeleton(std::string(POSEGEN_TEST_DATA_DIR) + "/cmu_mocap20.json");
  EXPECT_EQ(skeleton.num_joints(), 20);
  torch::manual_seed(11);
  auto pose = torch::randn({8, 20, 3}, torch::kFloat64);
  auto lengths = torch::rand({8, 20}, torch::kFloat64) * 0.4 + 0.05;
  auto joints = forward_kinematics(skeleton, pose, lengths);
  auto recovered = forward_kinematics(skeleton, inverse_kinematics(skeleton, joints), bone_lengths(skeleton, joints));
  EXPECT_LT((recovered - joints).abs().max().item<double>(), 1e-10);
}

TEST(Skeleton, InconsistentJsonIsAClearError) {
  auto json = skeleton_to_json(humanact12_skeleton());
  json["parents"][4] = 2;  // disagrees with the chain [0, 1, 4, ...]
  try {
    skeleton_from_json(json, "broken.json");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("parent"), std::string::npos);
  }
  auto not_unit = skeleton_to_json(humanact12_skeleton());
  not_unit["rest_directions"][3] = {0, 2, 0};
  EXPECT_THROW(skeleton_from_json(not_unit, "x.json"), Error);
  auto missing = skeleton_to_json(humanact12_skeleton());
  missing.erase("chains");
  EXPECT_THROW(skeleton_from_json(missing, "x.json"), Error);
}
