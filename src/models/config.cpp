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

#define POSEGEN_MODEL_FIELDS(X)                                                                        \
  X(variant) X(skeleton) X(num_joints) X(num_classes) X(initial_frame_vae) X(learnable_initial_hidden) \
  X(gcn_decoder) X(hidden_size) X(latent_size) X(prior_layers) X(posterior_layers) X(decoder_layers)   \
  X(initial_frame_hidden) X(gcn_channels) X(gcn_scales) X(gcn_layers) X(gcn_projection_hidden)

nlohmann::json to_json(const ModelConfig& config) {
  nlohmann::json json;
#define POSEGEN_WRITE(field) json[#field] = config.field;
  POSEGEN_MODEL_FIELDS(POSEGEN_WRITE)
#undef POSEGEN_WRITE
  return json;
}

ModelConfig model_config_from_json(const nlohmann::json& json, const std::string& source) {
  ModelConfig config;
  try {
#define POSEGEN_READ(field) json.at(#field).get_to(config.field);
    POSEGEN_MODEL_FIELDS(POSEGEN_READ)
#undef POSEGEN_READ
  } catch (const nlohmann::json::exception& e) {
    fail(source, std::string("bad model config: ") + e.what());
  }
  return config;
}

}  // namespace posegen
