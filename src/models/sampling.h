// Owns sampling motions from a trained generator: noise from a seed, FK with
// chosen bone lengths, interpolation of the initial-frame latent.
#pragma once
#include <string>
#include <vector>

#include <torch/torch.h>

#include "models/checkpoint.h"
#include "models/generator.h"

namespace posegen {

// Samples joints (N, T, J, 3) in metres for `labels` (N,), frame 0's root at the
// origin. `bone_lengths` (J,) defaults to the training set's mean.
torch::Tensor sample_joints(TrainedGenerator& generator, const torch::Tensor& labels, int frames, uint64_t seed,
                            const torch::Tensor& bone_lengths = torch::Tensor());
// The same from explicit noise (for interpolation).
torch::Tensor sample_joints_with_noise(TrainedGenerator& generator, const torch::Tensor& labels,
                                       const SampleNoise& noise, const torch::Tensor& bone_lengths);

// K sequences whose z_f moves linearly from seed A's to seed B's, with seed A's
// per-frame noise held fixed. Needs the initial-frame VAE (init, proposed).
torch::Tensor interpolate_initial_latent(TrainedGenerator& generator, int label, int frames, uint64_t seed_a,
                                         uint64_t seed_b, int steps, const torch::Tensor& bone_lengths = torch::Tensor());

// What to sample from a generator: one of its actions, how many sequences, how long, from which seed.
struct SamplingRequest {
  std::string action;  // name or index
  int count = 1;
  int frames = 60;     // may exceed the training crop
  uint64_t seed = 0;
  torch::Tensor bone_lengths;         // (J,); undefined: the training set's mean
  std::vector<uint64_t> interpolate;  // empty, or {SEED_A, SEED_B}: z_f moves between two seeds
  int steps = 8;                      // sequences along the interpolation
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
