#include "evaluation/metrics.h"

namespace posegen {

GaussianFit fit_gaussian(const torch::Tensor& features) {
  auto x = features.to(torch::kFloat64);
  GaussianFit fit;
  fit.mean = x.mean(0);
  auto centred = x - fit.mean;
  fit.covariance = centred.t().matmul(centred) / static_cast<double>(std::max<int64_t>(x.size(0) - 1, 1));
  return fit;
}

namespace {
torch::Tensor symmetric_sqrt(const torch::Tensor& matrix) {
  auto [values, vectors] = torch::linalg_eigh((matrix + matrix.t()) / 2.0, "L");
  return vectors.matmul(torch::diag(values.clamp_min(0).sqrt())).matmul(vectors.t());
}
}  // namespace

double frechet_distance(const GaussianFit& a, const GaussianFit& b) {
  auto root_a = symmetric_sqrt(a.covariance);
  auto middle = root_a.matmul(b.covariance).matmul(root_a);
  auto eigenvalues = torch::linalg_eigvalsh((middle + middle.t()) / 2.0, "L").clamp_min(0);
  const double trace_sqrt = eigenvalues.sqrt().sum().item<double>();
  const double mean_term = (a.mean - b.mean).pow(2).sum().item<double>();
  return mean_term + a.covariance.trace().item<double>() + b.covariance.trace().item<double>() - 2.0 * trace_sqrt;
}

double fid(const torch::Tensor& features_a, const torch::Tensor& features_b) {
  return frechet_distance(fit_gaussian(features_a), fit_gaussian(features_b));
}

double diversity(const torch::Tensor& features, int pairs, std::mt19937_64& rng) {
  const int64_t n = features.size(0);
  std::uniform_int_distribution<int64_t> pick(0, n - 1);
  std::vector<int64_t> first(pairs), second(pairs);
  for (int i = 0; i < pairs; ++i) first[i] = pick(rng), second[i] = pick(rng);
  auto x = features.to(torch::kFloat64);
  auto a = x.index_select(0, torch::tensor(first)), b = x.index_select(0, torch::tensor(second));
  return (a - b).norm(2, 1).mean().item<double>();
}

double multimodality(const torch::Tensor& features, const torch::Tensor& labels, int num_classes, int per_class,
                     std::mt19937_64& rng) {
  auto label_values = labels.to(torch::kLong).contiguous();
  const int64_t* label = label_values.data_ptr<int64_t>();
  std::vector<std::vector<int64_t>> members(num_classes);
  for (int64_t i = 0; i < label_values.numel(); ++i)
    if (label[i] >= 0 && label[i] < num_classes) members[label[i]].push_back(i);
  std::vector<int64_t> first, second;
  for (const auto& indices : members) {
    if (indices.empty()) continue;
    std::uniform_int_distribution<size_t> pick(0, indices.size() - 1);
    for (int k = 0; k < per_class; ++k) first.push_back(indices[pick(rng)]), second.push_back(indices[pick(rng)]);
  }
  if (first.empty()) return 0.0;
  auto x = features.to(torch::kFloat64);
  auto a = x.index_select(0, torch::tensor(first)), b = x.index_select(0, torch::tensor(second));
  return (a - b).norm(2, 1).mean().item<double>();
}

double first_frame_diversity(const torch::Tensor& first_frames) {
  // sum_i sum_j |a_i - a_j|^2 = 2 N sum_i |a_i - mean|^2, per joint.
  auto x = first_frames.to(torch::kFloat64);
  const double n = static_cast<double>(x.size(0)), joints = static_cast<double>(x.size(1));
  auto centred = x - x.mean(0, true);
  return 2.0 * n * centred.pow(2).sum().item<double>() / (joints * n * n);
}

torch::Tensor confusion_matrix(const torch::Tensor& labels, const torch::Tensor& predictions, int num_classes) {
  auto flat = labels.to(torch::kLong) * num_classes + predictions.to(torch::kLong);
  return torch::bincount(flat, {}, num_classes * num_classes).view({num_classes, num_classes});
}

}  // namespace posegen
