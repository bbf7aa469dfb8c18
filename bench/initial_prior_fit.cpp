// posegen_initial_prior_fit RUN_OR_PACKAGE HUMANACT12_DIR: for a model with initial_prior "class",
// compares each action's learned p(z_f | c) with the Gaussian moment-matched to E_f's aggregate
// posterior over the training distribution of crops (clips uniform, crop start uniform, as
// ClipSampler draws them). Minimising the mean KL(q(z_f | p_1, c) || p(z_f | c)) over a free
// Gaussian per class has that moment-matched Gaussian as its optimum, so a close match says
// training converged there, and that refitting the prior within the Gaussian family would
// change nothing. Used for results/humanact12/README.md (issue #19).
#include <cstdio>

#include <torch/torch.h>

#include "data/dataset.h"
#include "data/humanact12.h"
#include "models/checkpoint.h"
#include "skeleton/kinematics.h"
#include "util/error.h"

using namespace posegen;

int main(int argc, char** argv) try {
  if (argc != 3) fail("posegen_initial_prior_fit", "usage: posegen_initial_prior_fit RUN_OR_PACKAGE HUMANACT12_DIR");
  torch::NoGradGuard no_grad;
  TrainedGenerator trained = load_generator(argv[1], torch::kCPU);
  MotionGenerator& model = trained.model;
  if (!model->initial_prior_mu.defined()) fail(argv[1], "the model has no class prior (initial_prior \"class\")");
  if (model->config.initial_encoder_input != "first_frame")
    fail(argv[1], "only initial_encoder_input \"first_frame\" is supported here");
  model->eval();
  const MotionDataset dataset = load_dataset(humanact12_manifest(argv[2]));
  const int classes = dataset.num_classes(), crop = dataset.crop_length;  // the training crop (training.frames defaults to it)
  // Per class: every crop start's posterior (mu, var) and its weight, 1/starts so each clip counts once.
  std::vector<std::vector<torch::Tensor>> mus(classes), variances(classes), weights(classes);
  for (const Clip& clip : dataset.clips) {
    auto poses = inverse_kinematics(dataset.skeleton, clip.joints).to(torch::kFloat32);  // (T, J, 3)
    const int64_t starts = poses.size(0) > crop ? poses.size(0) - crop + 1 : 1;
    auto first = poses.narrow(0, 0, starts).clone();  // (S, J, 3): each crop's first pose
    first.select(1, 0).zero_();                        // the crop's root re-offset to the origin
    auto conditions = frame_conditions(torch::full({starts}, clip.label, torch::kLong), classes, crop).select(1, 0);
    auto stats = model->initial_encoder->forward(torch::cat({first.reshape({starts, -1}), conditions}, -1)).chunk(2, -1);
    mus[clip.label].push_back(stats[0]);  // (S, Z)
    variances[clip.label].push_back(stats[1].exp());
    weights[clip.label].push_back(torch::full({starts, 1}, 1.0 / starts));
  }
  std::printf("%-20s %5s %12s %24s %8s %8s %8s %6s %13s\n", "action", "clips", "mean_offset", "log_var_ratio mean [min,max]",
              "within", "prior_sd", "agg_sd", "active", "within_active");
  for (int k = 0; k < classes; ++k) {
    auto mu = torch::cat(mus[k]), variance = torch::cat(variances[k]), weight = torch::cat(weights[k]);
    weight = weight / weight.sum();
    auto mean = (weight * mu).sum(0);                                  // (Z,)
    auto within = (weight * variance).sum(0);                         // mean posterior variance
    auto aggregate = within + (weight * (mu - mean).pow(2)).sum(0);  // + variance of the means
    auto prior_mu = model->initial_prior_mu[k], prior_logvar = model->initial_prior_logvar[k];
    // RMS over dimensions of the mean's offset in aggregate standard deviations.
    const double offset = ((prior_mu - mean) / aggregate.sqrt()).pow(2).mean().sqrt().item<double>();
    auto log_ratio = prior_logvar - aggregate.log();
    // Active dimensions: where the mean posterior standard deviation is below half the prior's.
    auto active_mask = within.sqrt() < 0.5 * prior_logvar.mul(0.5).exp();
    const int64_t active = active_mask.sum().item<int64_t>();
    // On those, the posteriors' own share of the aggregate variance: small means the aggregate is
    // tight clusters with room between them, which a single Gaussian fills.
    const double active_within =
        active ? (within.masked_select(active_mask).sum() / aggregate.masked_select(active_mask).sum()).item<double>()
               : 1.0;
    std::printf("%-20s %5zu %12.3f %+8.3f [%+.3f, %+.3f] %8.3f %8.3f %8.3f %3lld/%lld %13.3f\n", dataset.class_names[k].c_str(),
                mus[k].size(), offset, log_ratio.mean().item<double>(), log_ratio.min().item<double>(),
                log_ratio.max().item<double>(), (within.sum() / aggregate.sum()).item<double>(),
                prior_logvar.mul(0.5).exp().mean().item<double>(), aggregate.sqrt().mean().item<double>(),
                static_cast<long long>(active), static_cast<long long>(mean.size(0)), active_within);
  }
  return 0;
} catch (const Error& error) {
  std::fprintf(stderr, "%s\n", error.what());
  return 1;
}
