// Owns reading BVH motion files (Blender, MotionBuilder, mocap libraries, posegen export): the
// joint hierarchy and every frame's world joint positions by the file's own forward kinematics,
// so that a BVH motion comes in as joints like any other motions file.
//
// Conventions, the ones output/bvh writes: a joint's rotation is the product of its rotation
// channels in the order they are listed (CHANNELS ... Zrotation Xrotation Yrotation is
// Rz Rx Ry), in degrees, applied to column vectors; a joint with position channels takes them as
// its translation from its parent in place of its OFFSET (for the root: its position). End Sites
// are not joints.
#pragma once
#include <array>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

struct BvhMotion {
  std::vector<std::string> joint_names;  // every ROOT and JOINT, in file order
  std::vector<int> parents;              // -1 for the root
  std::vector<std::array<double, 3>> offsets;  // each joint's OFFSET from its parent, file axes and units
  torch::Tensor positions;               // (T, J, 3) float64, world positions in the file's units
  double frame_time = 0;                 // seconds
};

// Fails naming `source` (and the line) on anything malformed: an unknown keyword or channel, a
// channel count that does not match, too few or too many frame values, a value that is not a
// finite number.
BvhMotion parse_bvh(const std::string& text, const std::string& source);
BvhMotion read_bvh(const std::string& path);
// Whether `path` names a BVH file (ends in .bvh, any case).
bool is_bvh_path(const std::string& path);

// The skeleton's joints (T, J, 3), each found by its name among the file's joints (or an error
// naming the first joint the file lacks), turned from the file's axes, `up_axis` up (y, BVH's
// convention; -y, z or -z as a dataset manifest names them), to posegen's (HumanAct12's, y down).
torch::Tensor bvh_joints_for_skeleton(const BvhMotion& motion, const Skeleton& skeleton, const std::string& up_axis,
                                      const std::string& source);

// A skeleton made from the file's hierarchy, so a BVH from another tool (CMU's, Mixamo's, a game
// rig) needs no hand-written skeleton JSON:
// - joints keep the file's names and order, so bvh_joints_for_skeleton finds them again;
// - a joint at its parent's place (a zero OFFSET, as CMU's LHipJoint) is left out, and its children
//   hang from the nearest joint kept above it: a zero-length bone has no direction to rotate;
// - rest directions are the OFFSETs' directions as they stand, the convention posegen's BVH writer
//   writes them in (output/bvh), so that exporting on this skeleton writes the file's rest pose back;
// - chains start at the root's children and run down while a joint has one child. At a branch a
//   chain goes on into the child of its own side (side_from_joint_name) with the deepest subtree,
//   and the other children start chains of their own; with no child of its side it ends there.
//   On posegen's own BVH export of HumanAct12 this gives back HumanAct12's five chains.
Skeleton skeleton_from_bvh(const BvhMotion& motion, const std::string& name, const std::string& source);
// skeleton_from_bvh of the file at `path`, named after the file, as skeleton JSON: what `posegen
// convert --to skeleton` writes and Python's skeleton_from_bvh returns. Beside the skeleton's own
// keys, "description" says where it came from and "left_out" lists the file's joints left out.
nlohmann::json bvh_skeleton_json(const std::string& path);

}  // namespace posegen
