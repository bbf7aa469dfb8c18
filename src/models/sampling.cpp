#include "models/sampling.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {

namespace {
torch::Device model_device(TrainedGenerator& generator) {
  auto parameters = generator.model->parameters();
  return parameters.empty() ? torch::Device(torch::kCPU) : parameters.front().device();
}
}  // namespace

torch::Tensor sample_joints_with_noise(TrainedGenerator& generator, const torch::Tensor& labels,
                                       const SampleNoise& noise, const torch::Tensor& bone_lengths, int64_t max_batch) {
  const int64_t count = labels.size(0);
  if (max_batch < 1) fail("sampling", "max_batch must be at least 1");
  if (count > max_batch) {
    torch::Tensor joints;  // (N, T, J, 3), filled slice by slice so that no second copy is made
    for (int64_t start = 0; start < count; start += max_batch) {
      const int64_t rows = std::min(max_batch, count - start);
      auto slice = sample_joints_with_noise(generator, labels.narrow(0, start, rows), noise.rows(start, rows),
                                            bone_lengths, max_batch);
      if (!joints.defined()) {
        std::vector<int64_t> shape = slice.sizes().vec();
        shape[0] = count;
        joints = torch::empty(shape, slice.options());
      }
      joints.narrow(0, start, rows).copy_(slice);
    }
    return joints;
  }
  torch::NoGradGuard no_grad;
  auto poses = generator.model->sample(labels.to(model_device(generator)), noise);  // (N, T, J, 3)
  auto lengths = (bone_lengths.defined() ? bone_lengths : generator.mean_bone_lengths).to(poses.options());
  auto joints = forward_kinematics(generator.skeleton, poses, lengths);
  joints = joints - joints.select(1, 0).select(1, 0).unsqueeze(1).unsqueeze(1);  // frame 0's root at the origin
  return joints.to(torch::kCPU);
}

void check_temperature(const SamplingTemperature& temperature) {
  for (const auto& [value, option] : {std::pair{temperature.frames, "--temperature"},
                                      std::pair{temperature.initial(), "--initial-temperature"}})
    if (!std::isfinite(value) || value < 0 || value > 10) {
      std::ostringstream given;
      given << value;
      fail(option, "must be a number in [0, 10] (1: as trained), got " + given.str());
    }
}

namespace {
// The noise is drawn at unit scale and then scaled, so that one seed's motions at two
// temperatures share their draws (and temperature 1 is bit-identical to no scaling).
SampleNoise scaled(SampleNoise noise, const SamplingTemperature& temperature) {
  check_temperature(temperature);
  if (temperature.initial() != 1.0) noise.initial = noise.initial * temperature.initial();
  if (temperature.frames != 1.0) noise.frames = noise.frames * temperature.frames;
  return noise;
}
}  // namespace

torch::Tensor sample_joints(TrainedGenerator& generator, const torch::Tensor& labels, int frames, uint64_t seed,
                            const torch::Tensor& bone_lengths, const SamplingTemperature& temperature) {
  auto rng = at::detail::createCPUGenerator(seed);
  SampleNoise noise = draw_sample_noise(labels.size(0), frames, generator.model_config.latent_size, rng,
                                        generator.model_config.initial_prior_components);
  return sample_joints_with_noise(generator, labels, scaled(std::move(noise), temperature), bone_lengths);
}

torch::Tensor interpolate_initial_latent(TrainedGenerator& generator, int label, int frames, uint64_t seed_a,
                                         uint64_t seed_b, int steps, const torch::Tensor& bone_lengths,
                                         const SamplingTemperature& temperature) {
  if (!generator.model_config.initial_frame_vae)
    fail("--interpolate", "the '" + generator.model_config.variant +
                              "' model has no initial-frame latent z_f (use init, proposed or proposed-plus, "
                              "e.g. --model models/proposed)");
  if (steps < 2) fail("--steps", "must be at least 2");
  const int latent = generator.model_config.latent_size, components = generator.model_config.initial_prior_components;
  auto rng_a = at::detail::createCPUGenerator(seed_a), rng_b = at::detail::createCPUGenerator(seed_b);
  SampleNoise a = scaled(draw_sample_noise(1, frames, latent, rng_a, components), temperature);
  SampleNoise b = scaled(draw_sample_noise(1, frames, latent, rng_b, components), temperature);
  // z_f itself moves along the line, so the two ends are the two seeds' samples even where they
  // come from different components of a mixture prior.
  torch::NoGradGuard no_grad;
  auto one_label = torch::full({1}, label, torch::TensorOptions().dtype(torch::kLong).device(model_device(generator)));
  auto z_a = generator.model->initial_latent(one_label, a).cpu(), z_b = generator.model->initial_latent(one_label, b).cpu();
  auto weights = torch::linspace(0, 1, steps).unsqueeze(1);  // (K, 1)
  SampleNoise noise;
  noise.initial_latent = (1 - weights) * z_a + weights * z_b;  // (K, Z)
  noise.frames = a.frames.expand({steps, frames, latent}).contiguous();
  auto labels = torch::full({steps}, label, torch::kLong);
  return sample_joints_with_noise(generator, labels, noise, bone_lengths);
}

namespace {
// The motions are held whole, to be written or drawn, and may be copied once on the way to a
// file: a request past half the machine's memory is refused up front, not ended by the kernel's
// out-of-memory kill halfway through.
void check_fits_in_memory(int64_t sequences, int frames, int joints, const std::string& request) {
  const double bytes = static_cast<double>(sequences) * frames * joints * 3 * sizeof(float);
  const double memory = static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  if (memory <= 0 || 2 * bytes <= memory) return;
  std::ostringstream message;
  message << std::fixed;
  message.precision(1);
  message << "the motions would take " << bytes / 1e9 << " GB, more than half of the machine's " << memory / 1e9
          << " GB of memory (ask for fewer sequences or frames, in several runs with different --seed values)";
  fail(request, message.str());
}
}  // namespace

SampledMotions sample_action_motions(TrainedGenerator& generator, const SamplingRequest& request) {
  if (request.count < 1) fail("--count", "must be at least 1");
  if (request.frames < 2) fail("--frames", "must be at least 2");
  const bool interpolating = !request.interpolate.empty();
  check_fits_in_memory(interpolating ? request.steps : request.count, request.frames, generator.skeleton.num_joints(),
                       (interpolating ? "--steps " + std::to_string(request.steps)
                                      : "--count " + std::to_string(request.count)) +
                           " x --frames " + std::to_string(request.frames));
  const std::vector<std::string> actions = generator.model_config.action_names();
  const int label = class_index(request.action, actions);
  if (label >= generator.model_config.num_classes)
    fail("--action " + request.action, "model has only " + std::to_string(generator.model_config.num_classes) + " classes");
  const torch::Tensor& lengths = request.bone_lengths;
  if (lengths.defined() && (lengths.dim() != 1 || lengths.size(0) != generator.skeleton.num_joints()))
    fail("bone lengths", "shape " + shape_string(lengths.sizes()) + ", expected (" +
                             std::to_string(generator.skeleton.num_joints()) + ",) for the model's skeleton");
  SampledMotions sampled;
  if (interpolating) {
    if (request.interpolate.size() != 2) fail("--interpolate", "needs two seeds: SEED_A SEED_B");
    sampled.joints = interpolate_initial_latent(generator, label, request.frames, request.interpolate[0],
                                                request.interpolate[1], request.steps, lengths, request.temperature);
  } else {
    sampled.joints =
        sample_joints(generator, torch::full({request.count}, label, torch::kLong), request.frames, request.seed, lengths,
                      request.temperature);
  }
  sampled.skeleton = generator.skeleton;
  sampled.labels = torch::full({sampled.joints.size(0)}, label, torch::kLong);
  sampled.action = actions[label];
  return sampled;
}

}  // namespace posegen
