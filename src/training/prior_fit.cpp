#include "training/prior_fit.h"

#include <cmath>
#include <limits>
#include <random>

#include "models/generator.h"
#include "skeleton/kinematics.h"
#include "util/error.h"

namespace posegen {

std::vector<FirstFramePosteriors> first_frame_posteriors(TrainedGenerator& generator, const MotionDataset& dataset,
                                                         int crop_length) {
  MotionGenerator& model = generator.model;
  if (!model->initial_encoder)
    fail("fit-prior", "the '" + generator.model_config.variant +
                          "' model has no first-frame encoder E_f (needs initial_frame_vae with initial_encoder_input "
                          "\"first_frame\")");
  torch::NoGradGuard no_grad;
  const int classes = dataset.num_classes();
  const auto device = model->initial_encoder->parameters().front().device();
  std::vector<std::vector<torch::Tensor>> mus(classes), variances(classes), weights(classes), clips(classes);
  std::vector<FirstFramePosteriors> result(classes);
  for (const Clip& clip : dataset.clips) {
    auto poses = inverse_kinematics(dataset.skeleton, clip.joints).to(torch::kFloat32);  // (T, J, 3)
    const int64_t starts = poses.size(0) > crop_length ? poses.size(0) - crop_length + 1 : 1;
    auto first = poses.narrow(0, 0, starts).clone();  // (S, J, 3): each crop's first pose
    first.select(1, 0).zero_();                        // the crop's root, re-offset to the origin
    auto labels = torch::full({starts}, clip.label, torch::kLong);
    auto conditions = frame_conditions(labels, classes, crop_length).select(1, 0);  // (S, C)
    Gaussian q = model->first_frame_posterior(first.reshape({starts, -1}).to(device), conditions.to(device));  // (S, Z)
    FirstFramePosteriors& action = result[clip.label];
    mus[clip.label].push_back(q.mu.cpu().to(torch::kFloat64));
    variances[clip.label].push_back(q.logvar.cpu().to(torch::kFloat64).exp());
    weights[clip.label].push_back(torch::full({starts}, 1.0 / starts, torch::kFloat64));
    clips[clip.label].push_back(torch::full({starts}, action.clips, torch::kLong));
    ++action.clips;
  }
  for (int k = 0; k < classes; ++k) {
    if (mus[k].empty()) fail("fit-prior", "the data has no clip of action '" + dataset.class_names[k] + "'");
    result[k].mu = torch::cat(mus[k]);
    result[k].variance = torch::cat(variances[k]);
    result[k].weight = torch::cat(weights[k]);
    result[k].clip = torch::cat(clips[k]);
  }
  return result;
}

namespace {

// E_q[log N(z; m, v)] for every observation and component: (N, Z) x (M, Z) -> (N, M).
torch::Tensor expected_log_density(const FirstFramePosteriors& data, const torch::Tensor& mu,
                                   const torch::Tensor& logvar) {
  auto difference = data.mu.unsqueeze(1) - mu.unsqueeze(0);                               // (N, M, Z)
  auto spread = (difference.pow(2) + data.variance.unsqueeze(1)) / logvar.exp().unsqueeze(0);
  return -0.5 * (logvar.unsqueeze(0) + spread + std::log(2.0 * M_PI)).sum(-1);
}

// Seeded k-means++ on the posterior means, each observation drawn in proportion to its weight
// times its squared distance to the nearest centre so far.
torch::Tensor kmeans_plus_plus(const FirstFramePosteriors& data, int components, std::mt19937_64& engine) {
  const int64_t count = data.mu.size(0);
  auto weight = data.weight.contiguous();
  std::vector<double> probability(weight.data_ptr<double>(), weight.data_ptr<double>() + count);
  std::vector<torch::Tensor> centres;
  auto nearest = torch::full({count}, std::numeric_limits<double>::infinity(), torch::kFloat64);
  for (int m = 0; m < components; ++m) {
    std::discrete_distribution<int64_t> pick(probability.begin(), probability.end());
    auto centre = data.mu[pick(engine)];
    centres.push_back(centre);
    nearest = torch::minimum(nearest, (data.mu - centre).pow(2).sum(-1));
    auto scores = (weight * nearest).contiguous();
    const double* values = scores.data_ptr<double>();
    probability.assign(values, values + count);
    // Every observation already sits on a centre: the rest start on weighted draws.
    if (scores.sum().item<double>() <= 0) probability.assign(weight.data_ptr<double>(), weight.data_ptr<double>() + count);
  }
  return torch::stack(centres);  // (M, Z)
}

FirstFramePosteriors rows_of_clips(const FirstFramePosteriors& data, int fold, bool keep) {
  auto mask = (data.clip.remainder(2) == fold) == keep;
  FirstFramePosteriors part;
  part.mu = data.mu.index({mask});
  part.variance = data.variance.index({mask});
  part.weight = data.weight.index({mask});
  part.clip = data.clip.index({mask});
  part.clips = std::get<0>(torch::unique_consecutive(part.clip)).size(0);  // clip indices ascend
  return part;
}

}  // namespace

GaussianMixture fit_gaussian_mixture(const FirstFramePosteriors& data, int components, uint64_t seed, int iterations) {
  if (components < 1) fail("--components", "must be at least 1");
  if (data.mu.size(0) == 0) fail("fit-prior", "no observations to fit");
  std::mt19937_64 engine(seed);
  const auto weight = data.weight / data.weight.sum();  // (N,)
  GaussianMixture mixture;
  mixture.mu = kmeans_plus_plus(data, components, engine);
  // Every component starts with the whole aggregate's variance.
  auto mean = (weight.unsqueeze(1) * data.mu).sum(0);
  auto aggregate = (weight.unsqueeze(1) * ((data.mu - mean).pow(2) + data.variance)).sum(0);
  mixture.logvar = aggregate.log().unsqueeze(0).repeat({components, 1});
  mixture.log_weights = torch::full({components}, -std::log(static_cast<double>(components)), torch::kFloat64);
  double previous = -std::numeric_limits<double>::infinity();
  for (int iteration = 0; iteration < iterations; ++iteration) {
    auto scores = mixture.log_weights.unsqueeze(0) + expected_log_density(data, mixture.mu, mixture.logvar);  // (N, M)
    auto log_normaliser = torch::logsumexp(scores, 1);                                                       // (N,)
    const double objective = (weight * log_normaliser).sum().item<double>();
    auto responsibility = (scores - log_normaliser.unsqueeze(1)).exp() * weight.unsqueeze(1);  // (N, M)
    auto mass = responsibility.sum(0);                                                        // (M,)
    // A component that lost all its observations keeps its parameters, with weight near zero.
    auto safe_mass = mass.clamp_min(1e-300).unsqueeze(1);
    auto mu = responsibility.t().mm(data.mu) / safe_mass;  // (M, Z)
    auto spread = (responsibility.unsqueeze(2) * ((data.mu.unsqueeze(1) - mu.unsqueeze(0)).pow(2) +
                                                  data.variance.unsqueeze(1)))
                      .sum(0) /
                  safe_mass;
    auto alive = (mass > 1e-12).unsqueeze(1);
    mixture.mu = torch::where(alive, mu, mixture.mu);
    mixture.logvar = torch::where(alive, spread.log(), mixture.logvar);
    mixture.log_weights = torch::log_softmax(mass.clamp_min(1e-300).log(), 0);
    if (objective - previous < 1e-9 * std::abs(objective)) break;
    previous = objective;
  }
  return mixture;
}

double mixture_kl_bound(const GaussianMixture& mixture, const FirstFramePosteriors& data) {
  const auto weight = data.weight / data.weight.sum();
  auto scores = mixture.log_weights.unsqueeze(0) + expected_log_density(data, mixture.mu, mixture.logvar);
  auto entropy = 0.5 * (data.variance.log() + std::log(2.0 * M_PI) + 1.0).sum(-1);  // H(q_i), (N,)
  return (weight * (-torch::logsumexp(scores, 1) - entropy)).sum().item<double>();
}

nlohmann::json PriorFit::to_json() const {
  nlohmann::json held_out = nlohmann::json::array();
  for (const auto& [candidate, kl] : this->held_out_kl) held_out.push_back({{"components", candidate}, {"kl_bound", kl}});
  return {{"components", components},
          {"held_out_kl_bound", held_out},
          {"training_kl_bound", training_kl},
          {"method", "EM on E_f's posteriors at every training crop start; components by held-out KL bound"}};
}

PriorFit fit_initial_prior(TrainedGenerator& generator, const MotionDataset& dataset, const PriorFitOptions& options) {
  if (generator.model_config.initial_prior != "class")
    fail("fit-prior", "the '" + generator.model_config.variant +
                          "' model has no class prior to refit (needs initial_prior \"class\", e.g. proposed-plus)");
  if (dataset.num_classes() != generator.model_config.num_classes)
    fail("fit-prior", "the data has " + std::to_string(dataset.num_classes()) + " actions, the model " +
                          std::to_string(generator.model_config.num_classes));
  if (options.components < 0) fail("--components", "must be at least 1 (0: choose on held-out clips)");
  const int crop_length = options.crop_length > 0 ? options.crop_length : dataset.crop_length;
  const auto posteriors = first_frame_posteriors(generator, dataset, crop_length);
  PriorFit fit;
  fit.components = options.components;
  if (fit.components == 0) {
    // Both folds of every action, each scored by the fit to the other, weighted by clip counts.
    double best = std::numeric_limits<double>::infinity();
    for (int candidate : options.candidates) {
      double total = 0, clips = 0;
      for (const auto& action : posteriors)
        for (int fold = 0; fold < 2; ++fold) {
          const auto train = rows_of_clips(action, fold, false), held_out = rows_of_clips(action, fold, true);
          if (held_out.clips == 0 || train.clips == 0) continue;
          const auto mixture = fit_gaussian_mixture(train, candidate, options.seed);
          total += mixture_kl_bound(mixture, held_out) * held_out.clips;
          clips += held_out.clips;
        }
      fit.held_out_kl.emplace_back(candidate, total / clips);
      if (total / clips < best) best = total / clips, fit.components = candidate;
    }
  }
  double total = 0, clips = 0;
  for (const auto& action : posteriors) {
    fit.per_action.push_back(fit_gaussian_mixture(action, fit.components, options.seed));
    total += mixture_kl_bound(fit.per_action.back(), action) * action.clips;
    clips += action.clips;
  }
  fit.training_kl = total / clips;
  return fit;
}

std::string write_refitted_model(const std::string& model_dir, TrainedGenerator& generator, const PriorFit& fit,
                                 const std::string& out_dir) {
  const std::string source = checkpoint_path(model_dir);
  torch::serialize::InputArchive archive;
  CheckpointHeader header = open_checkpoint(source, archive, "generator");
  TrainedGenerator refitted = generator;
  refitted.model_config.initial_prior_components = fit.components;
  header.config["model"] = to_json(refitted.model_config);
  header.config["initial_prior_fit"] = fit.to_json();
  header.config["initial_prior_fit"]["from"] = model_dir;
  // The weights kept are the ones load_generator gave (a run's moving average, where it had one).
  if (generator.weights_averaged) header.config["packaged_weights"] = "average";
  refitted.model = MotionGenerator(refitted.model_config, refitted.skeleton);
  torch::NoGradGuard no_grad;
  // Every trained tensor as it was; the prior's from the fit.
  auto trained_parameters = generator.model->named_parameters();
  for (auto& item : refitted.model->named_parameters()) {
    if (item.key().rfind("initial_prior_", 0) == 0) continue;
    item.value().copy_(trained_parameters[item.key()]);
  }
  auto trained_buffers = generator.model->named_buffers();
  for (auto& item : refitted.model->named_buffers()) item.value().copy_(trained_buffers[item.key()]);
  std::vector<torch::Tensor> mus, logvars, log_weights;
  for (const auto& mixture : fit.per_action) {
    mus.push_back(mixture.mu), logvars.push_back(mixture.logvar), log_weights.push_back(mixture.log_weights);
  }
  refitted.model->initial_prior_mu.copy_(torch::cat(mus));
  refitted.model->initial_prior_logvar.copy_(torch::cat(logvars));
  if (fit.components > 1) refitted.model->initial_prior_log_weights.copy_(torch::stack(log_weights));
  write_generator_package(refitted, header, model_dir, out_dir);
  return "refitted the '" + refitted.model_config.variant + "' model's class prior with " +
         std::to_string(fit.components) + " component(s) per action into " + out_dir;
}

}  // namespace posegen
