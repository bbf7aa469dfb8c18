#include "data/motion_file.h"

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "data/bvh_file.h"
#include "data/humanact12.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "util/error.h"

namespace posegen {

namespace {

torch::Tensor joints_of_bvh(const BvhMotion& motion, const std::string& path, const Skeleton& skeleton,
                            const BvhUnits& units) {
  const auto joints = bvh_joints_for_skeleton(motion, skeleton, units.up_axis, path) * units.unit_scale;
  check_coordinates_in_range(joints, path);
  return joints;  // (T, J, 3)
}

}  // namespace

torch::Tensor read_bvh_joints(const std::string& path, const Skeleton& skeleton, const BvhUnits& units) {
  return joints_of_bvh(read_bvh(path), path, skeleton, units);
}

MotionArray read_motion_array(const std::string& path, const Skeleton& skeleton, const BvhUnits& bvh_units) {
  require_positive(bvh_units.unit_scale, "--unit-scale");
  if (!is_bvh_path(path) && bvh_units.unit_scale != 1.0)
    fail("--unit-scale", "is for BVH input (motions in .npy files are in metres already)");
  if (!is_bvh_path(path)) return motion_array_from_tensor(read_npy(path), path, skeleton);
  const BvhMotion bvh = read_bvh(path);
  MotionArray motion;
  motion.values = joints_of_bvh(bvh, path, skeleton, bvh_units).unsqueeze(0);  // (1, T, J, 3)
  motion.flat = false;
  motion.batched = false;
  motion.frame_rate = 1.0 / bvh.frame_time;
  return motion;
}

MotionArray motion_array_from_tensor(const torch::Tensor& array, const std::string& name, const Skeleton& skeleton) {
  const std::string& path = name;
  if (!array.is_floating_point()) fail(path, "expected a float array, got integers");
  const int64_t joints = skeleton.num_joints(), flat_size = skeleton.pose_size();
  MotionArray motion;
  const auto shape = array.sizes();
  if (array.dim() == 3 && shape[2] == flat_size) {
    motion.values = array.reshape({shape[0], shape[1], joints, 3});
  } else if (array.dim() == 2 && shape[1] == flat_size) {
    motion.values = array.reshape({1, shape[0], joints, 3});
    motion.batched = false;
  } else if (array.dim() == 3 && shape[1] == joints && shape[2] == 3) {
    motion.values = array.unsqueeze(0);
    motion.flat = false;
    motion.batched = false;
  } else if (array.dim() == 4 && shape[2] == joints && shape[3] == 3) {
    motion.values = array;
    motion.flat = false;
  } else {
    fail(path, "expected shape (N, T, " + std::to_string(flat_size) + "), (T, " + std::to_string(flat_size) +
                   "), (N, T, " + std::to_string(joints) + ", 3) or (T, " + std::to_string(joints) + ", 3), got " +
                   shape_string(shape));
  }
  if (motion.values.size(1) < 1) fail(path, "has no frames");
  motion.values = motion.values.to(torch::kFloat64);
  check_coordinates_in_range(motion.values, path);
  return motion;
}

void check_coordinates_in_range(const torch::Tensor& values, const std::string& source) {
  const auto beyond = values.abs() > kMaxCoordinate;  // NaN compares false: read_npy refuses it first
  if (!beyond.any().item<bool>()) return;
  const int64_t flat_index = beyond.flatten().nonzero()[0].item<int64_t>();
  const int64_t joints = values.size(-2), frames = values.size(-3);
  const int64_t joint = flat_index / 3 % joints, frame = flat_index / (3 * joints) % frames;
  std::ostringstream where;
  if (values.dim() == 4) where << "sequence " << flat_index / (3 * joints * frames) << ", ";
  where << "frame " << frame << ", joint " << joint << ": value " << values.flatten()[flat_index].item<double>()
        << " is beyond " << kMaxCoordinate << " in magnitude (motions are in metres)";
  fail(source, where.str());
}

void write_motion_array(const std::string& path, const torch::Tensor& values, bool flat, bool batched) {
  auto out = values.to(torch::kFloat32);
  if (flat) out = out.flatten(-2);
  if (!batched) out = out.squeeze(0);
  write_npy(path, out);
}

torch::Tensor read_clip_frames(const std::string& path, const Skeleton& skeleton, const BvhUnits& units,
                               int64_t first, int64_t count, const std::string& what) {
  const MotionArray clip = read_motion_array(path, skeleton, units);
  if (clip.values.size(0) != 1)
    fail(path, "holds " + std::to_string(clip.values.size(0)) + " sequences; " + what +
                   " reads a file of one clip ((T, " + std::to_string(3 * skeleton.num_joints()) + "), (T, " +
                   std::to_string(skeleton.num_joints()) + ", 3) or a BVH file)");
  const int64_t frames = clip.values.size(1);
  if (first < 0 || count < 1 || first + count > frames)
    fail(path, "has " + std::to_string(frames) + " frames, too few for " + what);
  return clip.values[0].narrow(0, first, count);
}

FrameReference parse_frame_reference(const std::string& text, const std::string& option) {
  const auto colon = text.rfind(':');
  if (std::filesystem::exists(text) || colon == std::string::npos) return {text, 0};
  const std::string frame = text.substr(colon + 1);
  if (frame.empty() || frame.size() > 9 || !std::all_of(frame.begin(), frame.end(), ::isdigit))
    fail(option + " " + text, "expected FILE or FILE:FRAME, with FRAME a frame number from 0");
  return {text.substr(0, colon), std::stoll(frame)};
}

torch::Tensor read_start_pose(const std::string& reference, const Skeleton& skeleton, const BvhUnits& units,
                              const std::string& option) {
  const FrameReference pose = parse_frame_reference(reference, option);
  return read_clip_frames(pose.path, skeleton, units, pose.frame, 1, option + " frame " + std::to_string(pose.frame));
}

torch::Tensor bone_lengths_from_clip(const std::string& path, const Skeleton& skeleton, int frame) {
  auto clip = read_motion_array(path, skeleton);
  if (frame < 0 || frame >= clip.values.size(1))
    fail(path, "frame " + std::to_string(frame) + " out of range (clip has " + std::to_string(clip.values.size(1)) +
                   " frames)");
  return bone_lengths(skeleton, clip.values[0][frame]);
}

}  // namespace posegen
