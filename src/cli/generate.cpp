// `posegen generate`: samples an action from a trained generator and writes joints and labels as .npy.
#include "cli/generate.h"

#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "cli/motion_files.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "models/checkpoint.h"
#include "util/error.h"
#include "util/threads.h"

namespace posegen::cli {
namespace {

std::string default_labels_path(const std::string& output) {
  const std::string stem = output.size() > 4 && output.substr(output.size() - 4) == ".npy"
                               ? output.substr(0, output.size() - 4)
                               : output;
  return stem + "_labels.npy";
}

}  // namespace

SampledMotions sample_motions(const GenerateOptions& options) {
  TrainedGenerator generator = load_generator_or_default(options.model_dir, parse_device(options.device));
  SamplingRequest request = options.request;
  if (request.action.empty() == options.actions.empty())
    fail("posegen generate", "give one of --action ACTION or --actions ACTION:FRAMES,...");
  if (!options.actions.empty()) request.segments = parse_action_segments(options.actions);
  if (!options.bones_from.empty()) request.bone_lengths = bone_lengths_from_clip(options.bones_from, generator.skeleton, 0);
  if (!options.start_pose.empty()) {
    request.prefix = read_start_pose(options.start_pose, generator.skeleton, options.bvh_units, "--start-pose");
    request.prefix_source = "--start-pose " + options.start_pose;
  } else if (!options.prefix.empty()) {
    if (options.prefix_frames < 1) fail("--prefix-frames", "must be at least 1");
    request.prefix = read_clip_frames(options.prefix, generator.skeleton, options.bvh_units, 0, options.prefix_frames,
                                      "--prefix-frames " + std::to_string(options.prefix_frames));
    request.prefix_source = "--prefix " + options.prefix;
  }
  return sample_action_motions(generator, request);
}

void add_motion_control_options(CLI::App* command, GenerateOptions& options) {
  auto* actions = command->add_option("--actions", options.actions,
                                      "several actions in turn, ACTION:FRAMES,... (walk:40,sit:60); instead of --action and --frames");
  actions->excludes(command->get_option("--action"))->excludes(command->get_option("--frames"));
  command->add_option("--transition-frames", options.request.transition_frames,
                      "frames of transition between two --actions segments, labelled -1")
      ->capture_default_str()
      ->needs(actions);
  auto* start_pose = command->add_option("--start-pose", options.start_pose,
                                         "FILE[:FRAME]: start from this pose (a joints .npy clip or BVH, frame 0 by default)");
  auto* prefix = command->add_option("--prefix", options.prefix, "continue this clip (.npy or BVH): its first --prefix-frames frames");
  auto* prefix_frames = command->add_option("--prefix-frames", options.prefix_frames, "frames of --prefix the motion starts with");
  prefix->needs(prefix_frames)->excludes(start_pose);
  prefix_frames->needs(prefix);
  if (auto* bones_from = command->get_option_no_throw("--bones-from"))
    for (auto* given : {start_pose, prefix}) given->excludes(bones_from);
  // render has them already, for its motions file; it hands them on (render.cpp).
  if (!command->get_option_no_throw("--bvh-up-axis"))
    add_bvh_input_options(command, options.bvh_units, "up axis of a BVH --start-pose or --prefix (y, -y, z, -z)");
}

void add_sampling_controls(CLI::App* command, SamplingControls& controls) {
  command->add_option("--temperature", controls.temperature,
                      "scale of the sampling noise (1: as trained; below 1: more typical, less varied motions; "
                      "0: each action's most likely motion)")
      ->capture_default_str();
  command->add_option("--initial-temperature", controls.initial_temperature,
                      "the initial-frame latent z_f's own scale (init, proposed, proposed-plus; default: --temperature)");
  command->add_option("--guidance", controls.guidance,
                      "classifier-free guidance scale (1: none; above 1: motion more typical of its action); "
                      "for a model trained with training.condition_dropout (default: the model's own, 1 unless "
                      "`posegen package --guidance` set one)");
}

void add_generate_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("generate", "Sample motions for an action from a trained model");
  auto options = std::make_shared<GenerateOptions>();
  SamplingRequest& request = options->request;
  command->add_option("--model", options->model_dir, "run directory or checkpoint (default: the bundled model)");
  command->add_option("--action", request.action, "action name or index");
  command->add_option("--count", request.count, "sequences")->capture_default_str();
  command->add_option("--frames", request.frames, "frames per sequence (may exceed 60)")->capture_default_str();
  command->add_option("--seed", request.seed, "noise seed")->capture_default_str();
  add_sampling_controls(command, request.controls);
  command->add_option("--out", options->output, "joints .npy, (N, T, 72) float32 metres")->required();
  command->add_option("--labels-out", options->labels_output, "labels .npy (default: OUT_labels.npy)");
  command->add_option("--bones-from", options->bones_from, "take bone lengths from frame 0 of this joints clip");
  command->add_option("--device", options->device, "cpu or cuda")->capture_default_str();
  auto* interpolate =
      command->add_option("--interpolate", request.interpolate, "SEED_A SEED_B: move z_f linearly between two seeds")
          ->expected(2);
  command->add_option("--steps", request.steps, "sequences along the interpolation")
      ->capture_default_str()
      ->needs(interpolate);
  add_motion_control_options(command, *options);
  command->callback([=, &selected] {
    selected = [=] {
      const SampledMotions sampled = sample_motions(*options);
      auto joints = sampled.joints.flatten(-2).to(torch::kFloat32);  // (N, T, 3J)
      write_npy(options->output, joints);
      const std::string labels_path =
          options->labels_output.empty() ? default_labels_path(options->output) : options->labels_output;
      write_npy(labels_path, sampled.labels);
      std::cout << "wrote " << options->output << " " << shape_string(joints.sizes()) << " (" << sampled.action
                << ") and " << labels_path << "\n";
    };
  });
}

}  // namespace posegen::cli
