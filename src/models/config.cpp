#include "models/config.h"

#include <algorithm>
#include <cmath>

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

namespace {

// A checkpoint says what it is: `variant` is a preset's name, and then the model has that preset's
// architecture (its two changes and its initial prior), or a name of one's own that starts with
// the preset it derives from and a hyphen (proposed-plus-sequence). A typo or a changed preset
// under the old name is refused rather than trained and saved under a name that misleads.
void check_variant_name(const ModelConfig& config, const std::string& source) {
  const auto& names = model_preset_names();
  if (std::find(names.begin(), names.end(), config.variant) == names.end()) {
    for (const auto& name : names)
      if (config.variant.rfind(name + "-", 0) == 0) return;
    fail(source, "model config key 'variant' is \"" + config.variant + "\": not a preset (" + comma_separated(names) +
                     ") nor a name of one's own that starts with one and a hyphen (proposed-plus-wide)");
  }
  const ModelConfig preset =
      read_config<ModelConfig>(preset_json(config.variant).value("model", nlohmann::json::object()), "preset", "model");
  const auto differs = [&](const char* key, bool ours, bool theirs) {
    if (ours != theirs)
      fail(source, "variant \"" + config.variant + "\" has " + key + " " + (theirs ? "true" : "false") +
                       ", not " + (ours ? "true" : "false") + " (name a changed architecture " + config.variant +
                       "-SOMETHING)");
  };
  differs("initial_frame_vae", config.initial_frame_vae, preset.initial_frame_vae);
  differs("learnable_initial_hidden", config.learnable_initial_hidden, preset.learnable_initial_hidden);
  differs("gcn_decoder", config.gcn_decoder, preset.gcn_decoder);
  if (config.initial_prior != preset.initial_prior)
    fail(source, "variant \"" + config.variant + "\" has initial_prior \"" + preset.initial_prior + "\", not \"" +
                     config.initial_prior + "\" (name a changed architecture " + config.variant + "-SOMETHING)");
}

}  // namespace

ModelConfig model_config_from_json(const nlohmann::json& json, const std::string& source) {
  ModelConfig config = read_config<ModelConfig>(json, source, "model");
  // Sizes no model could have (a latent of 0, a layer of 0 units) or that could not fit in memory,
  // refused before anything is built, naming the key.
  struct SizeRange {
    const char* key;
    int value, low, high;
  };
  for (const SizeRange& size : {SizeRange{"num_joints", config.num_joints, 2, 1024},
                                SizeRange{"num_classes", config.num_classes, 1, 100000},
                                SizeRange{"hidden_size", config.hidden_size, 1, 4096},
                                SizeRange{"latent_size", config.latent_size, 1, 1024},
                                SizeRange{"prior_layers", config.prior_layers, 1, 16},
                                SizeRange{"posterior_layers", config.posterior_layers, 1, 16},
                                SizeRange{"decoder_layers", config.decoder_layers, 1, 16},
                                SizeRange{"initial_frame_hidden", config.initial_frame_hidden, 1, 4096},
                                SizeRange{"gcn_channels", config.gcn_channels, 1, 1024},
                                SizeRange{"gcn_scales", config.gcn_scales, 1, 16},
                                SizeRange{"gcn_layers", config.gcn_layers, 1, 16},
                                SizeRange{"gcn_projection_hidden", config.gcn_projection_hidden, 1, 16384}})
    if (size.value < size.low || size.value > size.high)
      fail(source, std::string("model config key '") + size.key + "' must be in [" + std::to_string(size.low) + ", " +
                       std::to_string(size.high) + "], got " + std::to_string(size.value));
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
  check_variant_name(config, source);
  return config;
}

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(SamplingConfig, guidance)

nlohmann::json to_json(const SamplingConfig& config) { return nlohmann::json(config); }

SamplingConfig sampling_config_from_json(const nlohmann::json& json, const std::string& source) {
  SamplingConfig config = read_config<SamplingConfig>(json, source, "sampling");
  if (!std::isfinite(config.guidance) || config.guidance < 0 || config.guidance > 10)
    fail(source, "sampling config key 'guidance' must be a number in [0, 10] (1: none), got " + json.at("guidance").dump());
  return config;
}

}  // namespace posegen
