// Owns the skeleton description: joint names, parents, kinematic chains and
// rest directions, read from JSON. Nothing here knows about a dataset; the
// HumanAct12 SMPL skeleton is just the JSON compiled in.
#pragma once
#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

namespace posegen {

struct Skeleton {
  std::string name;
  std::vector<std::string> joint_names;
  std::vector<int> parents;                          // parents[0] == -1 (the root)
  std::vector<std::vector<int>> chains;              // each starts at an existing joint
  std::vector<std::string> chain_sides;              // "left" | "right" | "centre", for drawing
  std::vector<std::array<double, 3>> rest_directions;  // unit vectors; the root's is zero

  int num_joints() const { return static_cast<int>(joint_names.size()); }
  // Values per frame in the pose layout: root xyz, then one axis-angle per non-root joint.
  int pose_size() const { return 3 * num_joints(); }

  // For each joint j > 0: the joint before it in its chain whose world rotation
  // it inherits, or -1 when j is the second joint of a chain (the chain starts
  // from the identity rotation, as in Action2Motion, also for arms at spine3).
  std::vector<int> rotation_parents() const;
  // Bones as (parent, child) pairs, in chain order.
  std::vector<std::pair<int, int>> bones() const;
  // Side of the chain that ends in joint j ("centre" for the root).
  std::string side_of_joint(int joint) const;
  // For each joint its mirror image, the joint named mirrored_joint_name(name); others map to themselves.
  std::vector<int64_t> mirror_permutation() const;

  // Throws posegen::Error (naming `source`) when the description is inconsistent.
  void validate(const std::string& source) const;
};

// A joint's side read from its name, as skeletons from other tools spell it: "left" or "right" in
// any case ("left_hip", "LeftUpLeg", "shoulder_left"), else a lone L or R ("LHipJoint", "thigh.L",
// "Bip01 R Thigh", "l_knee"); "centre" when the name has neither.
std::string side_from_joint_name(const std::string& name);
// The name with that side swapped, keeping its case ("LeftArm" <-> "RightArm", "thigh.L" <->
// "thigh.R"); a centre name comes back unchanged.
std::string mirrored_joint_name(const std::string& name);

Skeleton skeleton_from_json(const nlohmann::json& json, const std::string& source);
nlohmann::json skeleton_to_json(const Skeleton& skeleton);
Skeleton load_skeleton(const std::string& path);
// The built-in skeleton by name ("humanact12"); a path to a JSON file also works.
Skeleton skeleton_by_name(const std::string& name_or_path);
const Skeleton& humanact12_skeleton();
const Skeleton& ntu25_skeleton();  // NTU RGB+D's Kinect v2 layout

// SMPL-24 (HumanAct12) joints (..., 24, 3) -> NTU-25 joints (..., 25, 3). Joints
// with a counterpart are copied exactly; spine_mid is the midpoint of spine1 and
// spine2; each hand tip continues wrist->hand by 0.9 of its length; each thumb
// sits halfway between wrist and hand (no finger data exists to do better).
torch::Tensor smpl24_to_ntu25(const torch::Tensor& joints);
// NTU joint -> SMPL joint for the joints copied exactly (-1 for interpolated ones).
const std::vector<int>& ntu25_from_smpl24();

}  // namespace posegen
