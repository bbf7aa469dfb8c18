// Owns sampling motions from a trained generator: noise from a seed, FK with
// chosen bone lengths, interpolation of the initial-frame latent.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "models/checkpoint.h"
#include "models/generator.h"

namespace posegen {

// How far each standard-normal draw goes from the mean: z = mu + temperature * sigma * eps.
// 1 samples the learned distribution as trained; below 1 trades variety for more typical
// motions; 0 gives each label's one most likely motion, whatever the seed.
struct SamplingTemperature {
  double frames = 1.0;                  // the per-frame prior's noise
  std::optional<double> initial_frame;  // z_f's (models with the initial-frame VAE); unset: `frames`
  double initial() const { return initial_frame.value_or(frames); }
  bool is_trained() const { return frames == 1.0 && initial() == 1.0; }
};
// Fails, naming the option, unless each temperature is a number in [0, 10].
void check_temperature(const SamplingTemperature& temperature);

// Samples joints (N, T, J, 3) in metres for `labels` (N,), frame 0's root at the
// origin. `bone_lengths` (J,) defaults to the training set's mean.
torch::Tensor sample_joints(TrainedGenerator& generator, const torch::Tensor& labels, int frames, uint64_t seed,
                            const torch::Tensor& bone_lengths = torch::Tensor(),
                            const SamplingTemperature& temperature = {});
// The same from explicit noise (for interpolation). At most `max_batch` sequences run through the
// model at once: sampling holds every frame's input projections, about 4 KB a sequence and frame,
// so a large request runs in slices; each sequence's draws are its own, whatever the slicing.
constexpr int64_t kSamplingMaxBatch = 4096;
torch::Tensor sample_joints_with_noise(TrainedGenerator& generator, const torch::Tensor& labels,
                                       const SampleNoise& noise, const torch::Tensor& bone_lengths,
                                       int64_t max_batch = kSamplingMaxBatch);

// K sequences whose z_f moves linearly from seed A's to seed B's, with seed A's
// per-frame noise held fixed. Needs the initial-frame VAE (init, proposed).
torch::Tensor interpolate_initial_latent(TrainedGenerator& generator, int label, int frames, uint64_t seed_a,
                                         uint64_t seed_b, int steps, const torch::Tensor& bone_lengths = torch::Tensor(),
                                         const SamplingTemperature& temperature = {});

// What to sample from a generator: one of its actions, how many sequences, how long, from which seed.
struct SamplingRequest {
  std::string action;  // name or index
  int count = 1;
  int frames = 60;     // may exceed the training crop
  uint64_t seed = 0;
  torch::Tensor bone_lengths;         // (J,); undefined: the training set's mean
  std::vector<uint64_t> interpolate;  // empty, or {SEED_A, SEED_B}: z_f moves between two seeds
  int steps = 8;                      // sequences along the interpolation
  SamplingTemperature temperature;
};

struct SampledMotions {
  Skeleton skeleton;
  torch::Tensor joints;  // (N, T, J, 3) metres, frame 0's root at the origin
  torch::Tensor labels;  // (N,) int64
  std::string action;    // the action's name
};
// Samples `request` from `generator`: what `posegen generate` writes, `render --action` draws
// and the Python module returns.
SampledMotions sample_action_motions(TrainedGenerator& generator, const SamplingRequest& request);

}  // namespace posegen
