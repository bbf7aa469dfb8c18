// Owns the action recognizer behind the paper's own metric: a small
// MS-G3D-style network (the generator's MS-GCN layer, reused, interleaved with
// multi-scale temporal convolutions, with residual connections, global average
// pooling and a feature layer before the classifier) over joint sequences.
#pragma once
#include <torch/torch.h>

#include "models/layers.h"
#include "skeleton/skeleton.h"

namespace posegen {

struct RecognizerConfig {
  int num_classes = 12;
  std::vector<int> channels = {16, 32, 64};  // per block
  std::vector<int> strides = {1, 2, 2};      // temporal stride per block
  int scales = 4;                            // MS-GCN adjacency scales
  int feature_size = 64;                     // the feature layer: fid_gcn is computed on it
  // A third input stream, per-frame joint velocity (train-recognizer --velocity-stream).
  // Off by default, which is also what configs saved before it existed describe.
  bool velocity_stream = false;
};
nlohmann::json to_json(const RecognizerConfig& config);
RecognizerConfig recognizer_config_from_json(const nlohmann::json& json, const std::string& source);

// Two parallel temporal convolutions (kernel 5, dilations 1 and 2), concatenated,
// batch-normalised: MS-G3D's multi-scale temporal modelling, at a size that trains on CPUs.
struct MultiScaleTemporalConvImpl : torch::nn::Module {
  MultiScaleTemporalConvImpl(int in_channels, int out_channels, int stride);
  torch::Tensor forward(const torch::Tensor& x);  // (N, C_in, T, J) -> (N, C_out, T / stride, J)
  torch::nn::Conv2d near{nullptr}, far{nullptr};
  torch::nn::BatchNorm2d norm{nullptr};
};
TORCH_MODULE(MultiScaleTemporalConv);

// MS-GCN (spatial) then multi-scale temporal conv, with a residual connection.
struct RecognizerBlockImpl : torch::nn::Module {
  RecognizerBlockImpl(const Skeleton& skeleton, int in_channels, int out_channels, int stride, int scales);
  torch::Tensor forward(const torch::Tensor& x);  // (N, T, J, C_in) -> (N, T', J, C_out)
  MSGCN spatial{nullptr};
  MultiScaleTemporalConv temporal{nullptr};
  torch::nn::Conv2d shortcut{nullptr};  // 1x1 (strided) when the shape changes
};
TORCH_MODULE(RecognizerBlock);

struct ActionRecognizerImpl : torch::nn::Module {
  ActionRecognizerImpl(const RecognizerConfig& config, const Skeleton& skeleton);
  struct Output {
    torch::Tensor features;  // (N, feature_size)
    torch::Tensor logits;    // (N, classes)
  };
  // joints (N, T, J, 3), frame 0's root at the origin.
  Output forward(const torch::Tensor& joints);
  RecognizerConfig config;
  torch::Tensor parents;  // (J,) each joint's parent (the root its own)
  torch::nn::Linear embed{nullptr}, feature{nullptr}, classifier{nullptr};
  torch::nn::ModuleList blocks;
};
TORCH_MODULE(ActionRecognizer);

}  // namespace posegen
