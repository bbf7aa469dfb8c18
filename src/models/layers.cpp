#include "models/layers.h"

#include <cmath>
#include <deque>

namespace posegen {

GRUStackImpl::GRUStackImpl(int input_size, int hidden_size_, int layers_, bool learnable_initial_hidden)
    : hidden_size(hidden_size_), layers(layers_) {
  // PyTorch's GRU initialisation: every weight and bias uniform in +-1/sqrt(H).
  const double bound = 1.0 / std::sqrt(static_cast<double>(hidden_size));
  for (int l = 0; l < layers; ++l) {
    const int in = l == 0 ? input_size : hidden_size;
    const std::string suffix = "_l" + std::to_string(l);
    weights.push_back(register_parameter("weight_ih" + suffix, torch::empty({3 * hidden_size, in}).uniform_(-bound, bound)));
    weights.push_back(register_parameter("weight_hh" + suffix, torch::empty({3 * hidden_size, hidden_size}).uniform_(-bound, bound)));
    weights.push_back(register_parameter("bias_ih" + suffix, torch::empty({3 * hidden_size}).uniform_(-bound, bound)));
    weights.push_back(register_parameter("bias_hh" + suffix, torch::empty({3 * hidden_size}).uniform_(-bound, bound)));
  }
  auto zeros = torch::zeros({layers, 1, hidden_size});
  initial_hidden = learnable_initial_hidden ? register_parameter("initial_hidden", zeros)
                                            : register_buffer("initial_hidden", zeros);
}

std::vector<torch::Tensor> GRUStackImpl::initial_state(int64_t batch) {
  std::vector<torch::Tensor> state;
  for (int l = 0; l < layers; ++l) state.push_back(initial_hidden[l].expand({batch, hidden_size}));
  return state;
}

torch::Tensor GRUStackImpl::sequence(const torch::Tensor& inputs) {
  const int64_t batch = inputs.size(0);
  if (!dense_route({&inputs, &weights[0]})) {
    auto h0 = initial_hidden.expand({layers, batch, hidden_size}).contiguous();  // (L, B, H)
    auto result = at::gru(inputs, h0, weights, /*has_biases=*/true, layers, /*dropout=*/0.0, is_training(),
                          /*bidirectional=*/false, /*batch_first=*/true);
    return std::get<0>(result);
  }
  // Time-major inside: each frame's slice is then one contiguous (B, .) block for the GEMMs.
  torch::Tensor x = inputs.transpose(0, 1);  // (T, B, in)
  for (int l = 0; l < layers; ++l) {
    auto input_gates = dense_linear(x, weights[4 * l], weights[4 * l + 2]);  // (T, B, 3H), all frames at once
    x = gru_layer_from_gates(input_gates, initial_hidden[l].expand({batch, hidden_size}), weights[4 * l + 1],
                             weights[4 * l + 3]);  // (T, B, H)
  }
  return x.transpose(0, 1);  // (B, T, H)
}

torch::Tensor GRUStackImpl::step(const torch::Tensor& input, std::vector<torch::Tensor>& state) {
  const bool dense = dense_route({&input, &weights[0]});
  torch::Tensor x = input;
  for (int l = 0; l < layers; ++l) {
    const auto &weight_ih = weights[4 * l], &weight_hh = weights[4 * l + 1];
    const auto &bias_ih = weights[4 * l + 2], &bias_hh = weights[4 * l + 3];
    state[l] = dense ? gru_cell_from_gates(dense_linear(x, weight_ih, bias_ih), state[l], weight_hh, bias_hh)
                     : at::gru_cell(x, state[l], weight_ih, weight_hh, bias_ih, bias_hh);
    x = state[l];
  }
  return x;
}

Gaussian reparameterise(torch::Tensor mu, torch::Tensor logvar, const torch::Tensor& noise) {
  Gaussian g{torch::Tensor(), std::move(mu), std::move(logvar)};
  if (noise.defined()) g.z = g.mu + (0.5 * g.logvar).exp() * noise;
  return g;
}

GaussianGRUImpl::GaussianGRUImpl(int input_size, int hidden_size, int latent_size, int layers,
                                 bool learnable_initial_hidden)
    : embed(register_module("embed", Linear(input_size, hidden_size))),
      heads(register_module("heads", Linear(hidden_size, 2 * latent_size))),
      gru(register_module("gru", GRUStack(hidden_size, hidden_size, layers, learnable_initial_hidden))) {}

Gaussian GaussianGRUImpl::sequence(const torch::Tensor& inputs, const torch::Tensor& noise) {
  auto out = heads(gru->sequence(embed(inputs))).chunk(2, -1);  // (B, T, Z) x 2
  return reparameterise(out[0], out[1], noise);
}

Gaussian GaussianGRUImpl::step_embedded(const torch::Tensor& embedded, std::vector<torch::Tensor>& state,
                                        const torch::Tensor& noise) {
  auto out = heads(gru->step(embedded, state)).chunk(2, -1);  // (B, Z) x 2
  return reparameterise(out[0], out[1], noise);
}

PerJointLinearImpl::PerJointLinearImpl(int joints, int in_features, int out_features) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(in_features));
  weight = register_parameter("weight", torch::empty({joints, in_features, out_features}).uniform_(-bound, bound));
  bias = register_parameter("bias", torch::empty({joints, out_features}).uniform_(-bound, bound));
}

torch::Tensor PerJointLinearImpl::forward(const torch::Tensor& x) { return forward(x, block_diagonal()); }

torch::Tensor PerJointLinearImpl::block_diagonal() {
  const int64_t joints = weight.size(0), in_features = weight.size(1), out_features = weight.size(2);
  auto identity = torch::eye(joints, weight.options());
  // M[(j, i), (k, o)] = [j == k] W[j, i, o]
  return torch::einsum("jk,jio->jiko", {identity, weight}).reshape({joints * in_features, joints * out_features});
}

torch::Tensor PerJointLinearImpl::forward(const torch::Tensor& x, const torch::Tensor& block_diagonal) {
  const int64_t joints = weight.size(0), in_features = weight.size(1), out_features = weight.size(2);
  auto flat = x.reshape({-1, joints * in_features});                                   // (N, J*in)
  auto out = dense_addmm(bias.reshape({joints * out_features}), flat, block_diagonal);  // (N, J*out)
  std::vector<int64_t> shape = x.sizes().vec();
  shape.back() = out_features;
  return out.view(shape);
}

std::vector<std::vector<int>> hop_distances(const Skeleton& skeleton) {
  const int joint_count = skeleton.num_joints();
  std::vector<std::vector<int>> neighbours(joint_count);
  for (const auto& [parent, child] : skeleton.bones()) {
    neighbours[parent].push_back(child);
    neighbours[child].push_back(parent);
  }
  std::vector<std::vector<int>> distance(joint_count, std::vector<int>(joint_count, -1));
  for (int source = 0; source < joint_count; ++source) {
    std::deque<int> queue{source};
    distance[source][source] = 0;
    while (!queue.empty()) {
      const int joint = queue.front();
      queue.pop_front();
      for (int next : neighbours[joint])
        if (distance[source][next] < 0) {
          distance[source][next] = distance[source][joint] + 1;
          queue.push_back(next);
        }
    }
  }
  return distance;
}

torch::Tensor multiscale_adjacency(const Skeleton& skeleton, int scales) {
  const int joint_count = skeleton.num_joints();
  const auto distance = hop_distances(skeleton);
  auto adjacency = torch::zeros({scales, joint_count, joint_count});
  auto accessor = adjacency.accessor<float, 3>();
  for (int k = 0; k < scales; ++k)
    for (int i = 0; i < joint_count; ++i)
      for (int j = 0; j < joint_count; ++j) accessor[k][i][j] = (i == j || distance[i][j] == k) ? 1.0f : 0.0f;
  auto inverse_sqrt_degree = adjacency.sum(-1).pow(-0.5);  // (K, J); degree >= 1 thanks to self-loops
  return inverse_sqrt_degree.unsqueeze(-1) * adjacency * inverse_sqrt_degree.unsqueeze(-2);
}

MSGCNImpl::MSGCNImpl(const Skeleton& skeleton, int in_channels, int out_channels, int scales_)
    : scales(scales_),
      projection(register_module("projection", Linear(scales_ * in_channels, out_channels))),
      norm(register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({out_channels})))) {
  adjacency = register_buffer("adjacency", multiscale_adjacency(skeleton, scales));
  // MS-G3D starts the residual mask near zero, so training begins from the fixed graph.
  residual_mask = register_parameter("residual_mask", torch::empty_like(adjacency).uniform_(-1e-6, 1e-6));
}

torch::Tensor MSGCNImpl::joint_mixing_matrix() {
  const int64_t joints = adjacency.size(1);
  const int64_t in_channels = projection->weight.size(1) / scales, out_channels = projection->weight.size(0);
  auto graph = adjacency + residual_mask;                                               // (K, J, J)
  auto weight = projection->weight.view({out_channels, scales, in_channels}).permute({1, 2, 0});  // (K, C_in, C_out)
  // M[(u, c), (v, d)] = sum_k A_k[v, u] W[d, k, c]
  return torch::einsum("kvu,kcd->ucvd", {graph, weight}).reshape({joints * in_channels, joints * out_channels});
}

bool MSGCNImpl::dense_is_faster() const {
  const double joints = adjacency.size(1), out_channels = projection->weight.size(0);
  const double in_channels = projection->weight.size(1) / scales;
  const double dense = joints * in_channels * joints * out_channels;
  const double by_scale = scales * joints * joints * in_channels + joints * scales * in_channels * out_channels;
  // Measured (1 thread, batch 128, 60 frames forward and backward): at 16 -> 16 channels the
  // dense GEMM does 2.4x the multiply-adds yet runs in 110 ms against 170 ms (fewer, larger
  // calls); at 64 -> 64 it does 4.4x and takes 2.8 s against 0.53 s.
  return dense <= 3 * by_scale;
}

torch::Tensor MSGCNImpl::normalise_and_activate(const torch::Tensor& projected) {
  return layer_norm_leaky_relu(projected, norm->weight, norm->bias, norm->options.eps(), 0.2);
}

torch::Tensor MSGCNImpl::forward(const torch::Tensor& x) {
  return dense_is_faster() ? forward(x, joint_mixing_matrix()) : forward_by_scale(x);
}

torch::Tensor MSGCNImpl::forward(const torch::Tensor& x, const torch::Tensor& mixing) {
  // Aggregating over K scales and then projecting the K*C channels is one
  // linear map of the whole (J*C) feature vector, so it can run as a single dense GEMM.
  const int64_t joints = x.size(-2), in_channels = x.size(-1);
  const int64_t out_channels = projection->weight.size(0);
  auto flat = x.reshape({-1, joints * in_channels});                                         // (N, J*C_in)
  auto mixed = dense_addmm(projection->bias.repeat({joints}), flat, mixing);  // (N, J*C_out)
  std::vector<int64_t> shape = x.sizes().vec();
  shape.back() = out_channels;
  return normalise_and_activate(mixed.view(shape));                                          // (..., J, C_out)
}

torch::Tensor MSGCNImpl::forward_by_scale(const torch::Tensor& x) {
  auto graph = adjacency + residual_mask;                     // (K, J, J)
  auto support = torch::einsum("kvu,...uc->...vkc", {graph, x});  // (..., J, K, C_in)
  std::vector<int64_t> shape = x.sizes().vec();
  shape.back() = -1;
  return normalise_and_activate(projection(support.reshape(shape)));  // (..., J, C_out)
}

torch::Tensor bound_axis_angles(const torch::Tensor& raw_pose) {
  auto root = raw_pose.narrow(-2, 0, 1);
  auto rotations = torch::tanh(raw_pose.narrow(-2, 1, raw_pose.size(-2) - 1)) * M_PI;
  return torch::cat({root, rotations}, -2);
}

LiePoseHeadImpl::LiePoseHeadImpl(int hidden_size, int joints)
    : output(register_module("output", Linear(hidden_size, 3 * joints))),
      output_lie(register_module("output_lie", Linear(3 * (joints - 1), 3 * (joints - 1)))) {}

torch::Tensor LiePoseHeadImpl::forward(const torch::Tensor& hidden) {
  auto raw = output(hidden);                                    // (..., 3J)
  const auto rows = raw.reshape({-1, raw.size(-1)});            // (N, 3J): the root, then the rotations
  auto rotations = output_lie(tanh_columns(rows, 3));           // (N, 3J - 3)
  auto flat = keep_then_scaled_tanh(rows, 3, rotations, M_PI);  // (N, 3J)
  std::vector<int64_t> shape = hidden.sizes().vec();
  shape.back() = flat.size(-1) / 3;
  shape.push_back(3);
  return flat.reshape(shape);
}

GCNPoseHeadImpl::GCNPoseHeadImpl(const Skeleton& skeleton, int hidden_size, int projection_hidden, int channels_,
                                 int scales, int gcn_layers)
    : joints(skeleton.num_joints()),
      channels(channels_),
      to_hidden(register_module("to_hidden", Linear(hidden_size, projection_hidden))),
      to_joints(register_module("to_joints", Linear(projection_hidden, skeleton.num_joints() * channels_))),
      gcn(register_module("gcn", torch::nn::ModuleList())),
      output(register_module("output", PerJointLinear(skeleton.num_joints(), channels_, 3))) {
  for (int l = 0; l < gcn_layers; ++l) gcn->push_back(MSGCN(skeleton, channels, channels, scales));
}

std::vector<torch::Tensor> GCNPoseHeadImpl::mixing_matrices() {
  std::vector<torch::Tensor> matrices;
  for (const auto& layer : *gcn) matrices.push_back(layer->as<MSGCNImpl>()->joint_mixing_matrix());
  matrices.push_back(output->block_diagonal());
  return matrices;
}

torch::Tensor GCNPoseHeadImpl::forward(const torch::Tensor& hidden) { return forward(hidden, mixing_matrices()); }

torch::Tensor GCNPoseHeadImpl::forward(const torch::Tensor& hidden, const std::vector<torch::Tensor>& mixing) {
  auto features = to_joints(torch::leaky_relu(to_hidden(hidden), 0.2));  // (..., J*C)
  std::vector<int64_t> shape = hidden.sizes().vec();
  shape.back() = joints;
  shape.push_back(channels);
  features = features.reshape(shape);                                     // (..., J, C)
  for (size_t l = 0; l < gcn->size(); ++l) features = gcn[l]->as<MSGCNImpl>()->forward(features, mixing[l]);
  return bound_axis_angles(output->forward(features, mixing.back()));    // (..., J, 3)
}

MLPImpl::MLPImpl(int in_features, int hidden, int out_features)
    : layers(register_module("layers", torch::nn::Sequential(
                                           Linear(in_features, hidden),
                                           torch::nn::LeakyReLU(torch::nn::LeakyReLUOptions().negative_slope(0.2)),
                                           Linear(hidden, hidden),
                                           torch::nn::LeakyReLU(torch::nn::LeakyReLUOptions().negative_slope(0.2)),
                                           Linear(hidden, out_features)))) {}

torch::Tensor MLPImpl::forward(const torch::Tensor& x) { return layers->forward(x); }

}  // namespace posegen
