#include "models/config.h"

#include "util/error.h"

namespace posegen {

const std::vector<std::string>& model_preset_names() {
  static const std::vector<std::string> names = {"a2m", "init", "gcn", "proposed"};
  return names;
}

ModelConfig model_preset(const std::string& name) {
  ModelConfig config;
  config.variant = name;
  if (name == "a2m") return config;
  if (name == "init" || name == "proposed") {
    config.initial_frame_vae = true;
    config.learnable_initial_hidden = true;
  }
  if (name == "gcn" || name == "proposed") config.gcn_decoder = true;
  if (name == "init" || name == "gcn" || name == "proposed") return config;
  fail("--preset " + name, "unknown preset (use a2m, init, gcn or proposed)");
}

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(ModelConfig, variant, skeleton, num_joints, num_classes, initial_frame_vae,
                                   learnable_initial_hidden, gcn_decoder, hidden_size, latent_size, prior_layers,
                                   posterior_layers, decoder_layers, initial_frame_hidden, gcn_channels, gcn_scales,
                                   gcn_layers, gcn_projection_hidden)

nlohmann::json to_json(const ModelConfig& config) { return nlohmann::json(config); }

ModelConfig model_config_from_json(const nlohmann::json& json, const std::string& source) {
  try {
    return json.get<ModelConfig>();
  } catch (const nlohmann::json::exception& e) {
    fail(source, std::string("bad model config: ") + e.what());
  }
}

}  // namespace posegen
