// Owns the model configuration: which of the paper's two changes a model has,
// and its sizes. A variant is a preset of this struct, not a separate class;
// the config is saved as JSON beside every checkpoint.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace posegen {

struct ModelConfig {
  std::string variant = "a2m";       // a2m | init | gcn | proposed (informational name)
  std::string skeleton = "humanact12";
  int num_joints = 24;
  int num_classes = 12;
  // The class names in label order, from the training data's manifest; empty means HumanAct12's
  // 12 coarse actions (so the paper's configs, and checkpoints from before manifests, say nothing).
  std::vector<std::string> actions;
  // Change (1): initial-frame VAE (E_f, D_f) and learnable GRU initial states.
  bool initial_frame_vae = false;
  bool learnable_initial_hidden = false;
  // Change (2): GRU -> 2 Linear -> MS-GCN layers -> per-joint linear decoder.
  bool gcn_decoder = false;
  // This project's extensions of change (1), not the paper's; the paper's presets keep
  // the defaults. initial_prior: "standard", z_f ~ N(0, I) as in the paper, or "class", a learned
  // Gaussian per action p(z_f | c), so a sampled first pose belongs to the action asked for.
  std::string initial_prior = "standard";
  // With initial_prior "class": how many diagonal Gaussians make each action's p(z_f | c). 1 is one
  // Gaussian; more make a mixture, whose KL in training is a one-sample estimate. `posegen
  // fit-prior` sets it when it refits a trained model's prior to E_f's aggregate posterior.
  int initial_prior_components = 1;
  // initial_encoder_input: "first_frame", E_f sees [p_1, c_1] (an MLP), or "sequence", E_f(P, c_1)
  // as the paper's formula writes it: a GRU over [p_t, c_1] of the whole crop.
  std::string initial_encoder_input = "first_frame";

  int hidden_size = 128;
  int latent_size = 30;             // dim_z, also dim z_f
  int prior_layers = 1;
  int posterior_layers = 1;
  int decoder_layers = 2;
  int initial_frame_hidden = 128;   // width of the E_f and D_f MLPs
  int gcn_channels = 16;            // C: features per joint
  int gcn_scales = 4;               // K: hop distances 0..K-1
  int gcn_layers = 3;
  int gcn_projection_hidden = 256;  // width of the first of the 2 Linear layers

  int pose_size() const { return 3 * num_joints; }
  int condition_size() const { return num_classes + 1; }  // one-hot + relative time
  // `actions`, or for an empty list HumanAct12's coarse (12) or fine (34) names.
  std::vector<std::string> action_names() const;
};

// The built-in presets, configs/NAME.json compiled in: the paper's four variants "a2m", "init",
// "gcn", "proposed". A preset is {"description", "model": {...}, "training": {...}}, each section
// read onto the struct's defaults (util/config_json.h); model_preset gives its model section.
const std::vector<std::string>& model_preset_names();
nlohmann::json preset_json(const std::string& name);
ModelConfig model_preset(const std::string& name);

nlohmann::json to_json(const ModelConfig& config);
// Throws posegen::Error naming `source` on an unknown or mistyped key; a missing one keeps its default.
ModelConfig model_config_from_json(const nlohmann::json& json, const std::string& source);

// How a trained model samples when the caller says nothing: a checkpoint's "sampling" section,
// which `posegen package --guidance` writes once the scale has been chosen after training
// (SamplingControls, models/sampling.h, overrides it per call).
struct SamplingConfig {
  // Classifier-free guidance's scale; 1 is none. Other values need a model trained with
  // training.condition_dropout > 0 (load_generator checks).
  double guidance = 1.0;
};
nlohmann::json to_json(const SamplingConfig& config);
// As model_config_from_json; a guidance outside [0, 10] is an error too.
SamplingConfig sampling_config_from_json(const nlohmann::json& json, const std::string& source);

}  // namespace posegen
