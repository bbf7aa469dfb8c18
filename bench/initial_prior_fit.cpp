// posegen_initial_prior_fit RUN_OR_PACKAGE HUMANACT12_DIR: for a model with a one-Gaussian class
// prior (initial_prior "class"), compares each action's learned p(z_f | c) with the Gaussian
// moment-matched to E_f's aggregate posterior over the training crops (training/prior_fit.h).
// Minimising the mean KL(q(z_f | p_1, c) || p(z_f | c)) over a free Gaussian per class has that
// moment-matched Gaussian as its optimum, so a close match says training converged there, and
// that refitting the prior within the Gaussian family would change nothing. Used for
// results/humanact12/README.md ("Class prior refit").
#include <cstdio>

#include <torch/torch.h>

#include "data/humanact12.h"
#include "training/prior_fit.h"
#include "util/error.h"

using namespace posegen;

int main(int argc, char** argv) try {
  if (argc != 3) fail("posegen_initial_prior_fit", "usage: posegen_initial_prior_fit RUN_OR_PACKAGE HUMANACT12_DIR");
  torch::NoGradGuard no_grad;
  TrainedGenerator trained = load_generator(argv[1], torch::kCPU);
  MotionGenerator& model = trained.model;
  if (!model->initial_prior_mu.defined() || trained.model_config.initial_prior_components != 1)
    fail(argv[1], "the model has no one-Gaussian class prior (initial_prior \"class\", one component)");
  const MotionDataset dataset = load_dataset(humanact12_manifest(argv[2]));
  // The training crop (training.frames defaults to the manifest's).
  const auto posteriors = first_frame_posteriors(trained, dataset, dataset.crop_length);
  std::printf("%-20s %5s %12s %24s %8s %8s %8s %6s %13s %21s\n", "action", "clips", "mean_offset",
              "log_var_ratio mean [min,max]", "within", "prior_sd", "agg_sd", "active", "within_active", "log_var_ratio_active");
  for (int k = 0; k < dataset.num_classes(); ++k) {
    const auto& action = posteriors[k];
    const auto moments = fit_gaussian_mixture(action, 1, 1);  // one component: the moment match
    auto weight = (action.weight / action.weight.sum()).unsqueeze(1);
    auto within = (weight * action.variance).sum(0);  // the mean posterior variance, (Z,)
    auto aggregate = moments.logvar[0].exp();         // plus the variance of the means
    auto prior_mu = model->initial_prior_mu[k].to(torch::kFloat64);
    auto prior_logvar = model->initial_prior_logvar[k].to(torch::kFloat64);
    // RMS over dimensions of the mean's offset in aggregate standard deviations.
    const double offset = ((prior_mu - moments.mu[0]) / aggregate.sqrt()).pow(2).mean().sqrt().item<double>();
    auto log_ratio = prior_logvar - aggregate.log();
    // Active dimensions: where the mean posterior standard deviation is below half the prior's.
    auto active_mask = within.sqrt() < 0.5 * prior_logvar.mul(0.5).exp();
    const int64_t active = active_mask.sum().item<int64_t>();
    // On those, the posteriors' own share of the aggregate variance: small means the aggregate is
    // tight clusters with room between them, which a single Gaussian fills.
    // The prior's variance against the refit's on those dimensions, where the first pose is.
    const double active_log_ratio = active ? log_ratio.masked_select(active_mask).mean().item<double>() : 0.0;
    const double active_within =
        active ? (within.masked_select(active_mask).sum() / aggregate.masked_select(active_mask).sum()).item<double>()
               : 1.0;
    std::printf("%-20s %5lld %12.3f %+8.3f [%+.3f, %+.3f] %8.3f %8.3f %8.3f %3lld/%lld %13.3f %+21.3f\n",
                dataset.class_names[k].c_str(), static_cast<long long>(action.clips), offset,
                log_ratio.mean().item<double>(), log_ratio.min().item<double>(), log_ratio.max().item<double>(),
                (within.sum() / aggregate.sum()).item<double>(), prior_logvar.mul(0.5).exp().mean().item<double>(),
                aggregate.sqrt().mean().item<double>(), static_cast<long long>(active),
                static_cast<long long>(within.size(0)), active_within, active_log_ratio);
  }
  return 0;
} catch (const Error& error) {
  std::fprintf(stderr, "%s\n", error.what());
  return 1;
}
