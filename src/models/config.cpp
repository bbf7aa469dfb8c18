#include "models/config.h"

#include "builtin_presets.h"
#include "data/humanact12.h"
#include "util/config_json.h"
#include "util/error.h"

namespace posegen {

const std::vector<std::string>& model_preset_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> found;
    for (const auto& preset : builtin::kPresets) found.push_back(preset.name);
    return found;
  }();
  return names;
}

nlohmann::json preset_json(const std::string& name) {
  for (const auto& preset : builtin::kPresets)
    if (name == preset.name) return nlohmann::json::parse(preset.json);
  fail("--preset " + name, "unknown preset (use " + comma_separated(model_preset_names()) + ", or --config FILE)");
}

ModelConfig model_preset(const std::string& name) {
  return model_config_from_json(preset_json(name).value("model", nlohmann::json::object()), "preset " + name);
}

std::vector<std::string> ModelConfig::action_names() const {
  if (!actions.empty()) return actions;
  if (num_classes == static_cast<int>(fine_action_names().size())) return fine_action_names();
  return coarse_action_names();
}

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(ModelConfig, variant, skeleton, num_joints, num_classes, actions, initial_frame_vae,
                                   learnable_initial_hidden, gcn_decoder, initial_prior,
                                   initial_prior_components, initial_encoder_input, hidden_size, latent_size, prior_layers,
                                   posterior_layers, decoder_layers, initial_frame_hidden, gcn_channels, gcn_scales,
                                   gcn_layers, gcn_projection_hidden)

nlohmann::json to_json(const ModelConfig& config) { return nlohmann::json(config); }

ModelConfig model_config_from_json(const nlohmann::json& json, const std::string& source) {
  ModelConfig config = read_config<ModelConfig>(json, source, "model");
  // Sizes no model could have (a latent of 0, a layer of 0 units) or that could not fit in memory,
  // refused before anything is built, naming the key.
  const auto in_range = [&](const char* key, int value, int low, int high) {
    if (value < low || value > high)
      fail(source, std::string("model config key '") + key + "' must be in [" + std::to_string(low) + ", " +
                       std::to_string(high) + "], got " + std::to_string(value));
  };
  in_range("num_joints", config.num_joints, 2, 1024);
  in_range("num_classes", config.num_classes, 1, 100000);
  in_range("hidden_size", config.hidden_size, 1, 4096);
  in_range("latent_size", config.latent_size, 1, 1024);
  in_range("prior_layers", config.prior_layers, 1, 16);
  in_range("posterior_layers", config.posterior_layers, 1, 16);
  in_range("decoder_layers", config.decoder_layers, 1, 16);
  in_range("initial_frame_hidden", config.initial_frame_hidden, 1, 4096);
  in_range("gcn_channels", config.gcn_channels, 1, 1024);
  in_range("gcn_scales", config.gcn_scales, 1, 16);
  in_range("gcn_layers", config.gcn_layers, 1, 16);
  in_range("gcn_projection_hidden", config.gcn_projection_hidden, 1, 16384);
  if (config.initial_prior != "standard" && config.initial_prior != "class")
    fail(source, "model config key 'initial_prior' must be \"standard\" or \"class\", got \"" + config.initial_prior + "\"");
  if (config.initial_prior_components < 1 || config.initial_prior_components > 1024)
    fail(source, "model config key 'initial_prior_components' must be in [1, 1024], got " +
                     std::to_string(config.initial_prior_components));
  if (config.initial_prior_components > 1 && config.initial_prior != "class")
    fail(source, "initial_prior_components above 1 needs initial_prior \"class\"");
  if (config.initial_encoder_input != "first_frame" && config.initial_encoder_input != "sequence")
    fail(source, "model config key 'initial_encoder_input' must be \"first_frame\" or \"sequence\", got \"" +
                     config.initial_encoder_input + "\"");
  if (!config.actions.empty() && static_cast<int>(config.actions.size()) != config.num_classes)
    fail(source, "model config names " + std::to_string(config.actions.size()) + " actions for num_classes " +
                     std::to_string(config.num_classes));
  const bool extended = config.initial_prior != "standard" || config.initial_encoder_input != "first_frame";
  if (extended && !config.initial_frame_vae)
    fail(source, "initial_prior and initial_encoder_input need the initial-frame VAE (initial_frame_vae: true)");
  return config;
}

}  // namespace posegen
