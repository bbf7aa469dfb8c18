// `posegen generate`: samples an action from a trained generator and writes joints and labels as .npy.
#include "cli/generate.h"

#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "models/checkpoint.h"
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
  if (!options.bones_from.empty()) request.bone_lengths = bone_lengths_from_clip(options.bones_from, generator.skeleton, 0);
  return sample_action_motions(generator, request);
}

void add_temperature_options(CLI::App* command, SamplingTemperature& temperature) {
  command->add_option("--temperature", temperature.frames,
                      "scale of the sampling noise (1: as trained; below 1: more typical, less varied motions; "
                      "0: each action's most likely motion)")
      ->capture_default_str();
  command->add_option("--initial-temperature", temperature.initial_frame,
                      "the initial-frame latent z_f's own scale (init, proposed, proposed-plus; default: --temperature)");
}

void add_generate_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("generate", "Sample motions for an action from a trained model");
  auto options = std::make_shared<GenerateOptions>();
  SamplingRequest& request = options->request;
  command->add_option("--model", options->model_dir, "run directory or checkpoint (default: the bundled model)");
  command->add_option("--action", request.action, "action name or index")->required();
  command->add_option("--count", request.count, "sequences")->capture_default_str();
  command->add_option("--frames", request.frames, "frames per sequence (may exceed 60)")->capture_default_str();
  command->add_option("--seed", request.seed, "noise seed")->capture_default_str();
  add_temperature_options(command, request.temperature);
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
