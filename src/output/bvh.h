// Owns motion export: BVH (Blender, MotionBuilder, three.js), and per-frame
// joints as JSON for web viewers.
//
// BVH hierarchy: the skeleton's joints with their own names; a joint with one
// child carries the rotation of the bone to that child. A joint with several
// children (pelvis, spine3) cannot, because the Lie representation rotates
// each bone on its own, so each of its children hangs from a zero-length
// helper joint "<child>_branch" that carries that bone's rotation. Rotations
// are ZXY Euler angles in degrees; offsets are in metres. When bone lengths
// change over the clip (real captures), every non-root joint also gets
// position channels holding its full local offset for that frame (absolute,
// like the OFFSET line), so the export stays exact.
#pragma once
#include <string>

#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

// joints: (T, J, 3) in metres, in posegen's axes (HumanAct12's camera frame, y down). The file is
// written with `up_axis` up (y, -y, z or -z, as a dataset manifest names axes): y is BVH's own
// convention and what Blender's, Maya's and MotionBuilder's importers assume; -y keeps posegen's.
std::string bvh_text(const Skeleton& skeleton, const torch::Tensor& joints, double fps,
                     const std::string& up_axis = "y");
void write_bvh(const std::string& path, const Skeleton& skeleton, const torch::Tensor& joints, double fps,
               const std::string& up_axis = "y");
// {"skeleton": ..., "fps": F, "frames": [[[x, y, z] per joint] per frame]}
void write_joints_json(const std::string& path, const Skeleton& skeleton, const torch::Tensor& joints, double fps);

// R = Rz(z) Rx(x) Ry(y): matrix -> (z, x, y) radians, and back.
std::array<double, 3> euler_zxy(const torch::Tensor& rotation);

}  // namespace posegen
