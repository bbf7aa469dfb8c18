// `posegen convert`: joints files to Lie parameters and back, and BVH files to joints.
#include "cli/convert.h"

#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "data/bvh_file.h"
#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "skeleton/skeleton.h"
#include "util/error.h"

namespace posegen::cli {

std::string convert_motion_file(const ConvertOptions& options, const Skeleton& skeleton) {
  const int bone_sources = !options.bones_from_clip.empty() + !options.bones_mean_data.empty() +
                           !options.bones_per_frame_clip.empty();
  // Only forward kinematics takes bone lengths; ignoring them silently would hide a wrong --to.
  if (options.to != "joints" && bone_sources > 0)
    fail("--to " + options.to, "uses no bone lengths (--bones-from, --bones-mean and --bones-per-frame are for --to joints)");
  const bool bvh_input = is_bvh_path(options.input);
  require_positive(options.unit_scale, "--unit-scale");
  if (!bvh_input && options.unit_scale != 1.0)
    fail("--unit-scale", "is for BVH input (motions in .npy files are in metres already)");
  if (!bvh_input && options.bvh_up_axis != "y") fail("--bvh-up-axis", "is for BVH input");
  if (bvh_input && bone_sources > 0)
    fail(options.input, "a BVH file brings its own bone lengths (--bones-* are for Lie-parameter input)");
  auto motion = read_motion_array(options.input, skeleton, {options.bvh_up_axis, options.unit_scale});
  torch::Tensor result;
  if (options.to == "lie") {
    result = inverse_kinematics(skeleton, motion.values);
  } else if (options.to == "joints" && bvh_input) {
    result = motion.values;  // the file's own forward kinematics has placed them
  } else if (options.to == "joints") {
    torch::Tensor lengths;
    if (bone_sources > 1) fail(options.input, "give one of --bones-from, --bones-mean and --bones-per-frame");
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


void add_convert_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("convert", "Convert joints files to Lie parameters and back, and BVH files to joints");
  auto options = std::make_shared<ConvertOptions>();
  auto skeleton = std::make_shared<std::string>("humanact12");
  command->add_option("input", options->input, "input .npy: (N, T, 72), (T, 72) or (T, 24, 3); or a .bvh file")->required();
  command->add_option("--out", options->output, "output .npy")->required();
  command->add_option("--to", options->to, "target representation")->required()->check(CLI::IsMember({"lie", "joints", "ntu25"}));
  command->add_option("--bones-from", options->bones_from_clip, "joints clip whose bone lengths FK uses");
  command->add_option("--bones-frame", options->bones_frame, "frame of --bones-from to measure")->capture_default_str();
  command->add_option("--bones-mean", options->bones_mean_data, "HumanAct12 folder whose mean bone lengths FK uses");
  command->add_option("--bones-per-frame", options->bones_per_frame_clip,
                      "joints clip of as many frames whose every frame's bone lengths FK uses (exact rebuild)");
  command->add_option("--skeleton", *skeleton,
                      "built-in skeleton name or skeleton JSON file (a BVH file's joints are taken by these names)")
      ->capture_default_str();
  command->add_option("--unit-scale", options->unit_scale, "BVH input: metres per file unit (0.01 for centimetres)")
      ->capture_default_str();
  command->add_option("--bvh-up-axis", options->bvh_up_axis, "BVH input: its up axis (y, -y, z, -z)")->capture_default_str();
  command->callback([=, &selected] {
    selected = [=] { std::cout << convert_motion_file(*options, skeleton_by_name(*skeleton)) << "\n"; };
  });
}

}  // namespace posegen::cli
