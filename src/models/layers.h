// Owns the building blocks every variant composes: a GRU stack usable both
// over a whole sequence and one step at a time, the Gaussian GRU (prior and
// posterior), the two pose heads, the MS-GCN layer with its multi-scale
// skeleton adjacency, the per-joint linear layer, and the initial-frame MLPs.
#pragma once
#include <vector>

#include <torch/torch.h>

#include "models/dense.h"
#include "skeleton/skeleton.h"

namespace posegen {

// Stacked GRU cells (PyTorch gate order r, z, n, PyTorch's parameter names) usable over a whole
// sequence or one step at a time. On the CPU both run on models/dense (the input gates of a whole
// sequence as one product, each layer's recurrence as one autograd node); elsewhere at::gru and
// at::gru_cell.
struct GRUStackImpl : torch::nn::Module {
  GRUStackImpl(int input_size, int hidden_size, int layers, bool learnable_initial_hidden);
  // Initial state per layer, each (B, H): zeros, or the learned h0 expanded.
  std::vector<torch::Tensor> initial_state(int64_t batch);
  // (B, T, in) -> (B, T, H), from the initial state.
  torch::Tensor sequence(const torch::Tensor& inputs);
  // (B, in) -> (B, H); advances `state` (one (B, H) per layer).
  torch::Tensor step(const torch::Tensor& input, std::vector<torch::Tensor>& state);

  int hidden_size, layers;
  std::vector<torch::Tensor> weights;  // per layer: w_ih, w_hh, b_ih, b_hh
  torch::Tensor initial_hidden;        // (layers, 1, H); a parameter only when learnable
};
TORCH_MODULE(GRUStack);

struct Gaussian {
  torch::Tensor z, mu, logvar;  // each (..., Z); z is undefined when no noise was given
};
// z = mu + exp(logvar / 2) * noise; noise may be undefined (then z is too).
Gaussian reparameterise(torch::Tensor mu, torch::Tensor logvar, const torch::Tensor& noise);

// Action2Motion's GaussianGRU: Linear(in, H) -> GRU cells -> Linear heads for mu and log-variance.
struct GaussianGRUImpl : torch::nn::Module {
  GaussianGRUImpl(int input_size, int hidden_size, int latent_size, int layers, bool learnable_initial_hidden);
  Gaussian sequence(const torch::Tensor& inputs, const torch::Tensor& noise);  // (B, T, in), (B, T, Z)
  // One frame from an input already through `embed` (B, H): the generator computes the parts of
  // embed's product that do not change from frame to frame once per sequence.
  Gaussian step_embedded(const torch::Tensor& embedded, std::vector<torch::Tensor>& state, const torch::Tensor& noise);

  Linear embed{nullptr}, heads{nullptr};  // heads: H -> 2Z (mu, logvar)
  GRUStack gru{nullptr};
};
TORCH_MODULE(GaussianGRU);

// Per-joint linear: joint j has its own (in, out) weights.
struct PerJointLinearImpl : torch::nn::Module {
  PerJointLinearImpl(int joints, int in_features, int out_features);
  torch::Tensor forward(const torch::Tensor& x);  // (..., J, in) -> (..., J, out)
  // The J maps as one block-diagonal (J*in, J*out) matrix, so each call is one dense GEMM rather
  // than an einsum's batched product with its permutes and copies; a decoder running frame by
  // frame builds it once per sequence.
  torch::Tensor block_diagonal();
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& block_diagonal);
  torch::Tensor weight, bias;                            // (J, in, out), (J, out)
};
TORCH_MODULE(PerJointLinear);

// Hop distance between every pair of joints over the undirected bone graph, (J, J).
std::vector<std::vector<int>> hop_distances(const Skeleton& skeleton);
// MS-G3D's disentangled scales: A_k = [hop == k] + I for k = 1..K-1 and A_0 = I,
// each normalised D^-1/2 A D^-1/2. (K, J, J) float32.
torch::Tensor multiscale_adjacency(const Skeleton& skeleton, int scales);

// MS-GCN layer (MS-G3D): aggregate over K adjacency scales plus a learnable
// residual mask, project the K*C channels, normalise, activate.
struct MSGCNImpl : torch::nn::Module {
  MSGCNImpl(const Skeleton& skeleton, int in_channels, int out_channels, int scales);
  // (..., J, C_in) -> (..., J, C_out), by whichever of the two forms below is faster for its size.
  torch::Tensor forward(const torch::Tensor& x);
  // As one dense GEMM with the mixing matrix, which may be computed once for many
  // calls (a per-frame decoder loop).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& mixing);
  // The literal form: aggregate each scale, then project the K*C channels.
  torch::Tensor forward_by_scale(const torch::Tensor& x);
  // Whether the dense GEMM is the faster form for this layer's channel counts.
  bool dense_is_faster() const;
  // The layer's aggregation and projection as one (J*C_in, J*C_out) matrix.
  torch::Tensor joint_mixing_matrix();
  // LayerNorm over the channels, then LeakyReLU(0.2), as one fused pass: (..., J, C_out).
  torch::Tensor normalise_and_activate(const torch::Tensor& projected);
  int scales;
  torch::Tensor adjacency;       // (K, J, J) buffer
  torch::Tensor residual_mask;   // (K, J, J) parameter
  Linear projection{nullptr};
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(MSGCN);

// A2M's head: Linear(H, 3J) -> root translation, and for the rest
// tanh -> Linear -> tanh * pi axis-angles.
struct LiePoseHeadImpl : torch::nn::Module {
  LiePoseHeadImpl(int hidden_size, int joints);
  torch::Tensor forward(const torch::Tensor& hidden);  // (..., H) -> (..., J, 3)
  Linear output{nullptr}, output_lie{nullptr};
};
TORCH_MODULE(LiePoseHead);

// The paper's head: 2 Linear layers into (J, C) features, MS-GCN layers, then a
// per-joint linear to 3 values; the root's are its translation, the others
// tanh * pi axis-angles.
struct GCNPoseHeadImpl : torch::nn::Module {
  GCNPoseHeadImpl(const Skeleton& skeleton, int hidden_size, int projection_hidden, int channels, int scales,
                  int gcn_layers);
  torch::Tensor forward(const torch::Tensor& hidden);  // (..., H) -> (..., J, 3)
  // A decoder running frame by frame computes the MS-GCN layers' mixing matrices, then the
  // output's block-diagonal matrix, once per sequence.
  std::vector<torch::Tensor> mixing_matrices();
  torch::Tensor forward(const torch::Tensor& hidden, const std::vector<torch::Tensor>& mixing);
  int joints, channels;
  Linear to_hidden{nullptr}, to_joints{nullptr};
  torch::nn::ModuleList gcn;
  PerJointLinear output{nullptr};
};
TORCH_MODULE(GCNPoseHead);

// Bounds axis-angles as Action2Motion does: row 0 (root translation) passes
// through, rows 1.. become tanh(x) * pi. (..., J, 3).
torch::Tensor bound_axis_angles(const torch::Tensor& raw_pose);

// Linear(in, hidden) -> LeakyReLU -> Linear(hidden, hidden) -> LeakyReLU -> Linear(hidden, out).
struct MLPImpl : torch::nn::Module {
  MLPImpl(int in_features, int hidden, int out_features);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Sequential layers{nullptr};
};
TORCH_MODULE(MLP);

}  // namespace posegen
