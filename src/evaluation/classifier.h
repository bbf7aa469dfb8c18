// Owns the published Action2Motion action-recognition classifier: loading it
// from its legacy torch.save file, validating every tensor, and computing the
// 30-d FID features and the class logits for joint sequences.
#pragma once
#include <string>

#include <torch/torch.h>

namespace posegen {

enum class InitialHidden { randn, zero };  // randn is the published protocol
InitialHidden parse_initial_hidden(const std::string& name);

struct ActionClassifier {
  std::string source;
  int num_classes = 0;
  std::vector<torch::Tensor> gru_weights;  // per layer: w_ih, w_hh, b_ih, b_hh
  torch::Tensor linear1_weight, linear1_bias, linear2_weight, linear2_bias;

  struct Output {
    torch::Tensor features;  // (B, 30): tanh(linear1(GRU output at the last step))
    torch::Tensor logits;    // (B, C)
  };
  // motions: (B, T, 72) joints, frame 0's root at the origin (the caller's job).
  // `generator` supplies the randn initial hidden state.
  Output run(const torch::Tensor& motions, InitialHidden initial_hidden, at::Generator& generator) const;
};

// Reads e.g. action_recognition_model_humanact12.tar; any problem is a one-line posegen::Error.
ActionClassifier load_action_classifier(const std::string& path);

}  // namespace posegen
