#include "models/sampling.h"

#include <filesystem>

#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {

torch::Tensor sample_joints_with_noise(TrainedGenerator& generator, const torch::Tensor& labels,
                                       const SampleNoise& noise, const torch::Tensor& bone_lengths) {
  torch::NoGradGuard no_grad;
  auto parameters = generator.model->parameters();
  const auto model_device = parameters.empty() ? torch::Device(torch::kCPU) : parameters.front().device();
  auto poses = generator.model->sample(labels.to(model_device), noise);  // (N, T, J, 3)
  auto lengths = (bone_lengths.defined() ? bone_lengths : generator.mean_bone_lengths).to(poses.options());
  auto joints = forward_kinematics(generator.skeleton, poses, lengths);
  joints = joints - joints.select(1, 0).select(1, 0).unsqueeze(1).unsqueeze(1);  // frame 0's root at the origin
  return joints.to(torch::kCPU);
}

torch::Tensor sample_joints(TrainedGenerator& generator, const torch::Tensor& labels, int frames, uint64_t seed,
                            const torch::Tensor& bone_lengths) {
  auto rng = at::detail::createCPUGenerator(seed);
  SampleNoise noise = draw_sample_noise(labels.size(0), frames, generator.model_config.latent_size, rng);
  return sample_joints_with_noise(generator, labels, noise, bone_lengths);
}

torch::Tensor interpolate_initial_latent(TrainedGenerator& generator, int label, int frames, uint64_t seed_a,
                                         uint64_t seed_b, int steps, const torch::Tensor& bone_lengths) {
  if (!generator.model_config.initial_frame_vae)
    fail("--interpolate", "the '" + generator.model_config.variant + "' model has no initial-frame latent z_f (use init or proposed)");
  if (steps < 2) fail("--steps", "must be at least 2");
  const int latent = generator.model_config.latent_size;
  auto rng_a = at::detail::createCPUGenerator(seed_a), rng_b = at::detail::createCPUGenerator(seed_b);
  SampleNoise a = draw_sample_noise(1, frames, latent, rng_a), b = draw_sample_noise(1, frames, latent, rng_b);
  auto weights = torch::linspace(0, 1, steps).unsqueeze(1);  // (K, 1)
  SampleNoise noise;
  noise.initial = (1 - weights) * a.initial + weights * b.initial;  // (K, Z)
  noise.frames = a.frames.expand({steps, frames, latent}).contiguous();
  auto labels = torch::full({steps}, label, torch::kLong);
  return sample_joints_with_noise(generator, labels, noise, bone_lengths);
}

std::string default_labels_path(const std::string& output) {
  const std::string stem = output.size() > 4 && output.substr(output.size() - 4) == ".npy"
                               ? output.substr(0, output.size() - 4)
                               : output;
  return stem + "_labels.npy";
}

SampledMotions sample_action_motions(const GenerateOptions& options) {
  TrainedGenerator generator = load_generator_or_default(options.model_dir, parse_device(options.device));
  return sample_action_motions(generator, options);
}

SampledMotions sample_action_motions(TrainedGenerator& generator, const GenerateOptions& options) {
  if (options.count < 1) fail("--count", "must be at least 1");
  if (options.frames < 2) fail("--frames", "must be at least 2");
  const std::vector<std::string> actions = generator.model_config.action_names();
  const int label = class_index(options.action, actions);
  if (label >= generator.model_config.num_classes)
    fail("--action " + options.action, "model has only " + std::to_string(generator.model_config.num_classes) + " classes");
  torch::Tensor lengths;
  if (!options.bones_from.empty()) lengths = bone_lengths_from_clip(options.bones_from, generator.skeleton, 0).to(torch::kFloat32);
  SampledMotions sampled;
  if (!options.interpolate.empty()) {
    if (options.interpolate.size() != 2) fail("--interpolate", "needs two seeds: SEED_A SEED_B");
    sampled.joints = interpolate_initial_latent(generator, label, options.frames, options.interpolate[0],
                                                options.interpolate[1], options.steps, lengths);
  } else {
    sampled.joints =
        sample_joints(generator, torch::full({options.count}, label, torch::kLong), options.frames, options.seed, lengths);
  }
  sampled.skeleton = generator.skeleton;
  sampled.labels = torch::full({sampled.joints.size(0)}, label, torch::kLong);
  sampled.action = actions[label];
  return sampled;
}

std::string generate_motions(const GenerateOptions& options) {
  const SampledMotions sampled = sample_action_motions(options);
  auto joints = sampled.joints.flatten(-2).to(torch::kFloat32);  // (N, T, 3J)
  write_npy(options.output, joints);
  const std::string labels_path = options.labels_output.empty() ? default_labels_path(options.output) : options.labels_output;
  write_npy(labels_path, sampled.labels);
  return "wrote " + options.output + " " + shape_string(joints.sizes()) + " (" + sampled.action + ") and " + labels_path;
}

}  // namespace posegen
