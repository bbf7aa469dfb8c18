// Owns sampling motions from a trained generator: noise from a seed, FK with
// chosen bone lengths, and the files `posegen generate` writes.
#pragma once
#include <string>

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

struct GenerateOptions {
  std::string model_dir;  // empty: default_model_dir(), the bundled model
  std::string action;  // name or index
  int count = 1;
  int frames = 60;
  uint64_t seed = 0;
  std::string output;         // joints (N, T, 3J) float32
  std::string labels_output;  // (N,) int64; default: <output>_labels.npy
  std::string bones_from;     // optional reference clip (frame 0)
  std::string device = "cpu";
  std::vector<uint64_t> interpolate;  // empty, or {SEED_A, SEED_B}
  int steps = 8;
};
std::string default_labels_path(const std::string& output);

struct SampledMotions {
  Skeleton skeleton;
  torch::Tensor joints;  // (N, T, J, 3) metres, frame 0's root at the origin
  torch::Tensor labels;  // (N,) int64
  std::string action;    // the action's name
};
// What `generate` samples, without writing it (render uses it too); options.model_dir and
// options.device are not used by the first form, which samples a generator already loaded.
SampledMotions sample_action_motions(TrainedGenerator& generator, const GenerateOptions& options);
SampledMotions sample_action_motions(const GenerateOptions& options);
// Returns a one-line description of what was written.
std::string generate_motions(const GenerateOptions& options);

}  // namespace posegen
