// Owns the metric formulas on classifier features and poses: Frechet distance
// (FID), accuracy and confusion, diversity, multimodality, and the paper's
// first-frame diversity. Pure functions; sampling randomness comes in explicitly.
#pragma once
#include <random>
#include <vector>

#include <torch/torch.h>

namespace posegen {

struct GaussianFit {
  torch::Tensor mean;        // (D,) float64
  torch::Tensor covariance;  // (D, D) float64, unbiased (as numpy.cov)
};
GaussianFit fit_gaussian(const torch::Tensor& features);  // (N, D)

// |mu1 - mu2|^2 + tr(S1 + S2 - 2 (S1 S2)^1/2). The trace of the square root
// is taken as tr((S1^1/2 S2 S1^1/2)^1/2), a symmetric PSD form solved by an
// eigendecomposition with negative round-off eigenvalues clamped to 0: stable
// where scipy's sqrtm of the non-symmetric product needs Action2Motion's eps.
double frechet_distance(const GaussianFit& a, const GaussianFit& b);
double fid(const torch::Tensor& features_a, const torch::Tensor& features_b);

// Mean L2 distance over `pairs` random pairs (with replacement).
double diversity(const torch::Tensor& features, int pairs, std::mt19937_64& rng);
// Mean L2 distance over `per_class` random same-label pairs for each class
// present (Action2Motion's quota loop, restricted to classes that occur).
double multimodality(const torch::Tensor& features, const torch::Tensor& labels, int num_classes, int per_class,
                     std::mt19937_64& rng);

// D = 1/(J N^2) sum_i sum_j sum_k |p_ik - p_jk|^2 over first frames (N, J, 3).
double first_frame_diversity(const torch::Tensor& first_frames);

// (C, C) int64 counts, rows = true label, columns = prediction.
torch::Tensor confusion_matrix(const torch::Tensor& labels, const torch::Tensor& predictions, int num_classes);

}  // namespace posegen
