#include "evaluation/classifier.h"

#include "data/npy.h"
#include "data/torch_legacy.h"
#include "util/error.h"

namespace posegen {
namespace {

constexpr int kInput = 72, kHidden = 128, kLayers = 2, kFeatures = 30;

torch::Tensor take(const std::map<std::string, torch::Tensor>& state, const std::string& name,
                   std::vector<int64_t> shape, const std::string& source) {
  const auto found = state.find(name);
  if (found == state.end()) fail(source, "classifier is missing '" + name + "'");
  const torch::Tensor& tensor = found->second;
  if (tensor.sizes().vec() != shape)
    fail(source, "'" + name + "' has shape " + shape_string(tensor.sizes()) + ", expected " + shape_string(shape));
  if (!tensor.is_floating_point()) fail(source, "'" + name + "' is not a float tensor");
  auto as_float = tensor.to(torch::kFloat32).contiguous();
  if (!torch::isfinite(as_float).all().item<bool>()) fail(source, "'" + name + "' contains NaN or Inf");
  return as_float;
}

}  // namespace

InitialHidden parse_initial_hidden(const std::string& name) {
  if (name == "randn") return InitialHidden::randn;
  if (name == "zero") return InitialHidden::zero;
  fail("--h0 " + name, "unknown initial hidden state (use randn or zero)");
}

ActionClassifier load_action_classifier(const std::string& path) {
  const LegacyContents contents = read_torch_legacy(path);
  const auto state = contents.state_dict("model", path);
  ActionClassifier classifier;
  classifier.source = path;
  for (int l = 0; l < kLayers; ++l) {
    const std::string suffix = "_l" + std::to_string(l);
    const int64_t in = l == 0 ? kInput : kHidden;
    classifier.gru_weights.push_back(take(state, "recurrent.weight_ih" + suffix, {3 * kHidden, in}, path));
    classifier.gru_weights.push_back(take(state, "recurrent.weight_hh" + suffix, {3 * kHidden, kHidden}, path));
    classifier.gru_weights.push_back(take(state, "recurrent.bias_ih" + suffix, {3 * kHidden}, path));
    classifier.gru_weights.push_back(take(state, "recurrent.bias_hh" + suffix, {3 * kHidden}, path));
  }
  classifier.linear1_weight = take(state, "linear1.weight", {kFeatures, kHidden}, path);
  classifier.linear1_bias = take(state, "linear1.bias", {kFeatures}, path);
  const auto linear2 = state.find("linear2.weight");
  if (linear2 == state.end()) fail(path, "classifier is missing 'linear2.weight'");
  if (linear2->second.dim() != 2 || linear2->second.size(0) < 2)
    fail(path, "'linear2.weight' has shape " + shape_string(linear2->second.sizes()) + ", expected (C, 30)");
  classifier.num_classes = static_cast<int>(linear2->second.size(0));
  classifier.linear2_weight = take(state, "linear2.weight", {classifier.num_classes, kFeatures}, path);
  classifier.linear2_bias = take(state, "linear2.bias", {classifier.num_classes}, path);
  return classifier;
}

ActionClassifier::Output ActionClassifier::run(const torch::Tensor& motions, InitialHidden initial_hidden,
                                               at::Generator& generator) const {
  TORCH_CHECK(motions.dim() == 3 && motions.size(2) == kInput, "classifier expects (B, T, 72)");
  torch::NoGradGuard no_grad;
  const int64_t batch = motions.size(0);
  auto h0 = initial_hidden == InitialHidden::randn ? torch::randn({kLayers, batch, kHidden}, generator, torch::kFloat32)
                                                   : torch::zeros({kLayers, batch, kHidden});
  auto time_major = motions.to(torch::kFloat32).transpose(0, 1).contiguous();  // (T, B, 72)
  auto outputs = std::get<0>(at::gru(time_major, h0, gru_weights, true, kLayers, 0.0, false, false, false));
  Output out;
  out.features = torch::tanh(torch::linear(outputs[-1], linear1_weight, linear1_bias));  // (B, 30)
  out.logits = torch::linear(out.features, linear2_weight, linear2_bias);                // (B, C)
  return out;
}

}  // namespace posegen
