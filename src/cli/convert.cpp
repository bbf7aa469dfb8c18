// `posegen convert`: joints files to Lie parameters and back, and BVH files to joints.
#include "cli/convert.h"

#include <filesystem>
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "cli/motion_files.h"
#include "data/bvh_file.h"
#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "skeleton/skeleton.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen::cli {
namespace {

namespace fs = std::filesystem;

// --to skeleton: the skeleton JSON of a BVH file's hierarchy, for --skeleton, a dataset manifest and
// the Python module to read that file (and others from the same rig) by its own joint names.
std::string write_bvh_skeleton(const ConvertOptions& options) {
  if (!is_bvh_path(options.input)) fail(options.input, "--to skeleton reads a BVH file's hierarchy; give a .bvh file");
  if (options.bvh_units.unit_scale != 1.0) fail("--unit-scale", "a skeleton holds bone directions only; it takes no unit scale");
  if (options.bvh_units.up_axis != "y")
    fail("--bvh-up-axis", "a skeleton keeps the file's OFFSET directions as they stand; give the up axis where its joints are read");
  if (fs::path(options.output).extension() != ".json") fail(options.output, "--to skeleton writes a skeleton JSON; name it .json");
  const auto json = bvh_skeleton_json(options.input);
  write_text_atomically(options.output, json.dump(2) + "\n");
  const auto left_out = json.at("left_out").get<std::vector<std::string>>();
  return "wrote " + options.output + ": skeleton '" + json.at("name").get<std::string>() + "' of " +
         std::to_string(json.at("joints").size()) + " joints in " + std::to_string(json.at("chains").size()) +
         " chains from the file's " + std::to_string(json.at("joints").size() + left_out.size()) + " joints" +
         (left_out.empty() ? "" : " (left out, at their parent's place: " + comma_separated(left_out) + ")");
}

}  // namespace

std::string convert_motion_file(const ConvertOptions& options, const Skeleton& skeleton) {
  const int bone_sources = !options.bones_from_clip.empty() + !options.bones_mean_data.empty() +
                           !options.bones_per_frame_clip.empty();
  // Only forward kinematics takes bone lengths; ignoring them silently would hide a wrong --to.
  if (options.to != "joints" && bone_sources > 0)
    fail("--to " + options.to, "uses no bone lengths (--bones-from, --bones-mean and --bones-per-frame are for --to joints)");
  const bool bvh_input = is_bvh_path(options.input);
  if (!bvh_input && options.bvh_units.up_axis != "y") fail("--bvh-up-axis", "is for BVH input");
  if (bvh_input && bone_sources > 0)
    fail(options.input, "a BVH file brings its own bone lengths (--bones-* are for Lie-parameter input)");
  if (options.to == "skeleton") return write_bvh_skeleton(options);
  auto motion = read_motion_array(options.input, skeleton, options.bvh_units);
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
    fail("--to " + options.to, "unknown target (use lie, joints, ntu25 or skeleton)");
  }
  // Lie parameters are always stored flat (Action2Motion's 72-value layout).
  write_motion_array(options.output, result, options.to == "lie" || motion.flat, motion.batched);
  return "wrote " + options.output + " " + shape_string(read_npy(options.output).sizes()) + " as " + options.to;
}


void add_convert_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand(
      "convert", "Convert joints files to Lie parameters and back, BVH files to joints, and a BVH hierarchy to a skeleton JSON");
  auto options = std::make_shared<ConvertOptions>();
  auto skeleton = std::make_shared<std::string>("humanact12");
  command->add_option("input", options->input, "input .npy: (N, T, 72), (T, 72) or (T, 24, 3); or a .bvh file")->required();
  command->add_option("--out", options->output, "output .npy (.json for --to skeleton)")->required();
  command->add_option("--to", options->to, "target representation (skeleton: a BVH file's hierarchy as a skeleton JSON)")
      ->required()
      ->check(CLI::IsMember({"lie", "joints", "ntu25", "skeleton"}));
  command->add_option("--bones-from", options->bones_from_clip, "joints clip whose bone lengths FK uses");
  command->add_option("--bones-frame", options->bones_frame, "frame of --bones-from to measure")->capture_default_str();
  command->add_option("--bones-mean", options->bones_mean_data, "HumanAct12 folder whose mean bone lengths FK uses");
  command->add_option("--bones-per-frame", options->bones_per_frame_clip,
                      "joints clip of as many frames whose every frame's bone lengths FK uses (exact rebuild)");
  command->add_option("--skeleton", *skeleton,
                      "built-in skeleton name or skeleton JSON file (a BVH file's joints are taken by these names)")
      ->capture_default_str();
  add_bvh_input_options(command, options->bvh_units, "BVH input: its up axis (y, -y, z, -z)");
  command->callback([=, &selected] {
    const bool skeleton_given = command->count("--skeleton") > 0;
    selected = [=] {
      if (options->to == "skeleton" && skeleton_given)
        fail("--skeleton", "is the skeleton a file's joints are read by; --to skeleton makes one from the BVH file");
      std::cout << convert_motion_file(*options, skeleton_by_name(*skeleton)) << "\n";
    };
  });
}

}  // namespace posegen::cli
