#include "data/motion_file.h"

#include "data/humanact12.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "util/error.h"

namespace posegen {

MotionArray read_motion_array(const std::string& path, const Skeleton& skeleton) {
  return motion_array_from_tensor(read_npy(path), path, skeleton);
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
  return motion;
}

void write_motion_array(const std::string& path, const torch::Tensor& values, bool flat, bool batched) {
  auto out = values.to(torch::kFloat32);
  if (flat) out = out.flatten(-2);
  if (!batched) out = out.squeeze(0);
  write_npy(path, out);
}

torch::Tensor bone_lengths_from_clip(const std::string& path, const Skeleton& skeleton, int frame) {
  auto clip = read_motion_array(path, skeleton);
  if (frame < 0 || frame >= clip.values.size(1))
    fail(path, "frame " + std::to_string(frame) + " out of range (clip has " + std::to_string(clip.values.size(1)) +
                   " frames)");
  return bone_lengths(skeleton, clip.values[0][frame]);
}

std::string convert_motion_file(const ConvertOptions& options, const Skeleton& skeleton) {
  auto motion = read_motion_array(options.input, skeleton);
  torch::Tensor result;
  if (options.to == "lie") {
    result = inverse_kinematics(skeleton, motion.values);
  } else if (options.to == "joints") {
    torch::Tensor lengths;
    const int sources = !options.bones_from_clip.empty() + !options.bones_mean_data.empty() +
                        !options.bones_per_frame_clip.empty();
    if (sources > 1) fail(options.input, "give one of --bones-from, --bones-mean and --bones-per-frame");
    if (!options.bones_per_frame_clip.empty()) {
      const auto clip = read_motion_array(options.bones_per_frame_clip, skeleton).values;  // (1, T, J, 3)
      if (clip.size(0) != 1 || clip.size(1) != motion.values.size(1))
        fail(options.bones_per_frame_clip, "has " + std::to_string(clip.size(1)) + " frames" +
                                               (clip.size(0) != 1 ? " in " + std::to_string(clip.size(0)) + " clips" : "") +
                                               "; --bones-per-frame needs one clip of the input's " +
                                               std::to_string(motion.values.size(1)) + " frames");
      lengths = bone_lengths(skeleton, clip);  // (1, T, J): broadcast over the input's motions
    } else if (!options.bones_from_clip.empty()) {
      lengths = bone_lengths_from_clip(options.bones_from_clip, skeleton, options.bones_frame);
    } else if (!options.bones_mean_data.empty()) {
      lengths = load_humanact12(options.bones_mean_data).mean_bone_lengths();
    } else {
      fail(options.input, "converting to joints needs bone lengths: give --bones-from CLIP.npy, --bones-per-frame CLIP.npy "
                          "or --bones-mean DIR");
    }
    result = forward_kinematics(skeleton, motion.values, lengths);
  } else if (options.to == "ntu25") {
    if (skeleton.num_joints() != 24) fail("--to ntu25", "converts from the SMPL-24 (humanact12) skeleton only");
    result = smpl24_to_ntu25(motion.values);
  } else {
    fail("--to " + options.to, "unknown target (use lie, joints or ntu25)");
  }
  // Lie parameters are always stored flat (Action2Motion's 72-value layout).
  write_motion_array(options.output, result, options.to == "lie" || motion.flat, motion.batched);
  return "wrote " + options.output + " " + shape_string(read_npy(options.output).sizes()) + " as " + options.to;
}

}  // namespace posegen
