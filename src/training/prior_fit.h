// Owns refitting a trained model's class prior p(z_f | c) after training (`posegen fit-prior`):
// E_f's posteriors at every training crop, a diagonal Gaussian mixture per action fitted to
// them by EM, its number of components chosen on held-out clips, and the refitted model. A
// single Gaussian trained by the KL term already is the moment-matched aggregate posterior
// (results/humanact12/README.md, "Class prior refit"); a mixture can follow that posterior's clusters.
// This is ex-post density estimation (Ghosh et al., ICLR 2020), and uses no evaluator.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "data/dataset.h"
#include "models/checkpoint.h"

namespace posegen {

// E_f's Gaussians q(z_f | p_1, c) for one action's training crops: one row per crop start.
struct FirstFramePosteriors {
  torch::Tensor mu, variance;  // (N, Z)
  torch::Tensor weight;        // (N,): 1 / (the clip's crop starts), so each clip counts once
  torch::Tensor clip;          // (N,) int64: the clip's index among this action's clips
  int64_t clips = 0;
};
// Every crop start of every clip, as ClipSampler draws them (clips uniform, start uniform),
// crops of `crop_length` frames; one entry per action. Needs initial_encoder_input "first_frame".
std::vector<FirstFramePosteriors> first_frame_posteriors(TrainedGenerator& generator, const MotionDataset& dataset,
                                                         int crop_length);

struct GaussianMixture {
  torch::Tensor mu, logvar;  // (M, Z)
  torch::Tensor log_weights; // (M,), normalised
};
// EM for a diagonal mixture over Gaussian observations N(mu_i, variance_i) with weights w_i: the
// E-step scores each observation by its expected log density E_q[log N(z; m, v)], the M-step adds
// the observations' own variance to the spread of their means, so M = 1 is the moment match.
// Seeded k-means++ start. float64 throughout.
GaussianMixture fit_gaussian_mixture(const FirstFramePosteriors& data, int components, uint64_t seed,
                                     int iterations = 200);
// The weighted mean over observations of KL(q_i || p) bounded above through
// log sum_m pi_m exp(E_q[log N_m]) <= E_q[log p]; exact for one component. Comparable with
// training's kld_f.
double mixture_kl_bound(const GaussianMixture& mixture, const FirstFramePosteriors& data);

struct PriorFitOptions {
  int components = 0;  // 0: the candidate with the lowest held-out KL bound
  std::vector<int> candidates = {1, 2, 3, 4, 6, 8, 12, 16};
  uint64_t seed = 1;
  int crop_length = 0;  // the training crop; 0: the dataset's (training.frames's default)
};
struct PriorFit {
  int components = 1;
  // Per candidate: the KL bound on held-out clips (two folds of each action's clips, every other
  // clip, each fitted on the other), the mean over all clips; empty when `components` was given.
  std::vector<std::pair<int, double>> held_out_kl;
  double training_kl = 0;  // the chosen fit's bound on all clips
  std::vector<GaussianMixture> per_action;
  nlohmann::json to_json() const;
};
PriorFit fit_initial_prior(TrainedGenerator& generator, const MotionDataset& dataset, const PriorFitOptions& options);

// Writes `generator` with its class prior replaced by `fit` to `out_dir` as a package (the
// config's initial_prior_components set, the fit recorded under "initial_prior_fit"), copying
// log.csv and loss.png from `model_dir`. Returns a one-line summary.
std::string write_refitted_model(const std::string& model_dir, TrainedGenerator& generator, const PriorFit& fit,
                                 const std::string& out_dir);

}  // namespace posegen
