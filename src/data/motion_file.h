// Owns motion files on disk: joints or Lie-parameter arrays in the shapes
// users bring ((N, T, 3J), (T, 3J), (T, J, 3)) or BVH files, and bone lengths
// taken from a reference clip.
#pragma once
#include <string>

#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

// How a BVH file's coordinates become posegen's: its up axis (y, BVH's convention; -y, z or -z)
// and the metres per file unit.
struct BvhUnits {
  std::string up_axis = "y";
  double unit_scale = 1.0;
};
// A BVH file's joints (T, J, 3) float64 in metres and posegen's axes: the skeleton's joints
// found by name (data/bvh_file.h), turned from the file's axes and scaled, then range-checked.
torch::Tensor read_bvh_joints(const std::string& path, const Skeleton& skeleton, const BvhUnits& units);

// Reads a motions file and returns (N, T, J, 3) float64 plus the layout it came in,
// so a conversion can write the same layout back. A .bvh file is one sequence (read_bvh_joints);
// it writes back as (T, J, 3). A unit scale other than 1 is refused for a .npy file (in metres).
struct MotionArray {
  torch::Tensor values;   // (N, T, J, 3)
  bool flat = true;       // stored as (..., 3J) rather than (..., J, 3)
  bool batched = true;    // had a leading N
  double frame_rate = 0;  // frames per second: a BVH file's 1 / Frame Time; 0 for .npy, which stores none
};
MotionArray read_motion_array(const std::string& path, const Skeleton& skeleton, const BvhUnits& bvh_units = {});
// The same checks on an array already in memory (the Python module's); `name` stands for the
// file in messages.
MotionArray motion_array_from_tensor(const torch::Tensor& array, const std::string& name, const Skeleton& skeleton);
// The largest coordinate a motion may hold, in metres. IK, FK and BVH square coordinates, so a
// value near float's range (a corrupt or wrongly scaled file) came out as inf or NaN without an
// error; 1e6 m is far beyond any capture, even one still in millimetres.
constexpr double kMaxCoordinate = 1e6;
// Fails naming `source` and the first value beyond kMaxCoordinate: values (T, J, 3) or (N, T, J, 3).
void check_coordinates_in_range(const torch::Tensor& values, const std::string& source);
// Writes (N, T, J, 3) back in the given layout, as float32.
void write_motion_array(const std::string& path, const torch::Tensor& values, bool flat, bool batched);

// Frames [first, first + count) of a file holding one clip ((T, 3J), (T, J, 3), (1, T, 3J) or a
// BVH) as (count, J, 3) float64; fails naming the file when it holds several sequences or too few
// frames, and `what` (the option that asked) in the latter message.
torch::Tensor read_clip_frames(const std::string& path, const Skeleton& skeleton, const BvhUnits& units,
                               int64_t first, int64_t count, const std::string& what);
// "FILE[:FRAME]": a file and one of its frames (0 if not given). The whole text is the file's
// name when such a file exists, so a name with a colon still works.
struct FrameReference {
  std::string path;
  int64_t frame = 0;
};
FrameReference parse_frame_reference(const std::string& text, const std::string& option);
// "FILE[:FRAME]" -> that frame (1, J, 3), as read_clip_frames reads it; `option` names it in errors.
torch::Tensor read_start_pose(const std::string& reference, const Skeleton& skeleton, const BvhUnits& units,
                              const std::string& option);

// Bone lengths (J,) from one frame of a joints clip ((T, J, 3) or (T, 3J)).
torch::Tensor bone_lengths_from_clip(const std::string& path, const Skeleton& skeleton, int frame = 0);

}  // namespace posegen
