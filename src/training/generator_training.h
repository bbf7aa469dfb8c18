// Owns training the motion generator: the training config, the loss (FK
// reconstruction + KL terms) and teacher forcing. Loading a trained one is models/checkpoint.
#pragma once
#include <memory>
#include <optional>
#include <random>
#include <string>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "data/humanact12.h"
#include "models/checkpoint.h"
#include "models/config.h"
#include "models/dense.h"
#include "models/generator.h"
#include "training/distributed.h"
#include "training/train_loop.h"

namespace posegen {

struct TrainConfig {
  int batch_size = 128;
  int frames = 60;
  double learning_rate = 2e-4;
  double beta1 = 0.9, beta2 = 0.999;
  double weight_decay = 1e-5;
  double lambda_kld = 0.001;    // weight of sum_t KL(q_t || p_t)
  double lambda_kld_f = 0.001;  // weight of the initial-frame KL
  double feed_predictions_probability = 0.6;  // per batch: feed the model's own previous pose
  uint64_t seed = 0;
  // GEMM operands: "fp32", "bf16" (fp32 weights, Adam state, losses, FK and KL; models/dense), or
  // "auto", bf16 where the CPU has AVX-512 BF16 and fp32 elsewhere. A run records which it trained.
  std::string precision = "auto";
  // Above 0: the run also keeps an exponential moving average of its weights, each step
  // average = d * average + (1 - d) * weights with d = min(decay, (1 + n) / (10 + n)) after n
  // steps, and samples, evaluates and ships with it (models/checkpoint). 0: the last weights.
  double weight_average_decay = 0;
  // Per crop of a batch: train on its left-right mirror image instead (the plane of the vertical and
  // the camera's depth axis; left and right joints swapped), its action label kept, so use it only
  // where every action may be done with either side (HumanAct12's: a drink with either hand).
  double mirror_probability = 0;
  // Per crop of a batch: train its per-frame conditions without the action (kNoAction), so the
  // model also learns motion of no named action, which classifier-free guidance (Ho and Salimans,
  // 2021; `generate --guidance`) samples against. z_f's class prior keeps the crop's action.
  double condition_dropout = 0;
};
nlohmann::json to_json(const TrainConfig& config);
TrainConfig train_config_from_json(const nlohmann::json& json, const std::string& source);

struct GeneratorConfigs {
  ModelConfig model;
  TrainConfig training;
  // How the trained run samples by default (a recipe's guidance scale); `posegen package --guidance` overrides it.
  SamplingConfig sampling;
};
// What `posegen train` trains: a built-in preset (configs/NAME.json) or a config FILE of the same
// form (or a run's config.json), then each "model.KEY=VALUE" / "training.KEY=VALUE" /
// "sampling.KEY=VALUE" override in order (VALUE is JSON or a bare string). Exactly one of preset
// and config_file; an unknown section or key is an error naming it, and so is a guidance scale
// other than 1 for a model trained without training.condition_dropout.
GeneratorConfigs resolve_generator_configs(const std::string& preset, const std::string& config_file,
                                           const std::vector<std::string>& overrides);

// The training config with which `--resume` continues the run in `run_dir`: `requested`, except that
// an "auto" precision is the run's own (a run keeps the precision it started with, whatever this
// machine's "auto" would pick).
TrainConfig training_for_resume(TrainConfig requested, const std::string& run_dir);

// The reconstruction loss: sum over frames of the per-frame MSE between
// FK(predicted poses) and the target joints, FK batched over all frames.
torch::Tensor reconstruction_loss(const Skeleton& skeleton, const torch::Tensor& predicted_poses,
                                  const torch::Tensor& target_joints, const torch::Tensor& target_bone_lengths);

class GeneratorTrainingTask : public TrainingTask {
 public:
  // `sampling` is saved in the run's config, so its checkpoints sample with it by default.
  GeneratorTrainingTask(const ModelConfig& model_config, const TrainConfig& train_config,
                        const MotionDataset& dataset, const torch::Device& device,
                        const SamplingConfig& sampling = {});
  std::string kind() const override { return "generator"; }
  std::vector<std::string> loss_names() const override { return {"total", "recon", "kld", "kld_f"}; }
  std::map<std::string, torch::Tensor> compute_losses() override;
  std::map<std::string, double> backward(const std::map<std::string, torch::Tensor>& losses) override;
  void step() override;
  nlohmann::json config_json() const override;
  void check_compatible(const nlohmann::json& saved, const std::string& source) const override;
  void save_state(torch::serialize::OutputArchive& archive) override;
  void load_state(torch::serialize::InputArchive& archive, const std::string& source) override;
  bool writes_outputs() const override { return !parallel_ || parallel_->rank() == 0; }

  // Trains as one worker of `parallel` (not owned): this worker's rows of each global batch,
  // gradients and logged losses averaged over the group. The global batch must split evenly.
  void join(DataParallel* parallel);
  MotionGenerator& model() { return model_; }
  // The weights' moving average (null unless training.weight_average_decay > 0).
  MotionGenerator& average_model() { return average_model_; }

 private:
  ModelConfig model_config_;
  TrainConfig train_config_;
  SamplingConfig sampling_config_;
  const MotionDataset& dataset_;
  torch::Device device_;
  MotionGenerator model_{nullptr};
  MotionGenerator average_model_{nullptr};
  int64_t average_updates_ = 0;
  std::unique_ptr<torch::optim::Adam> optimizer_;
  ClipSampler sampler_;
  GemmPrecision precision_;
  DataParallel* parallel_ = nullptr;
  // With workers: the logged losses' slots (loss_names() order), then every parameter's gradient;
  // each parameter's .grad is a view into it, so the group averages it in place (join).
  torch::Tensor averaged_;
  // IK of every clip, computed once: IK is per frame, so a crop's poses are the crop of its
  // clip's (root row aside, which the crop re-offsets). (T_clip, J, 3) float32 each.
  std::vector<torch::Tensor> clip_poses_;
  // Each clip's bone lengths a frame, (T_clip, J) float32, from its float64 joints, once: a crop's
  // are the crop of its clip's (they do not move with the crop's re-offset root).
  std::vector<torch::Tensor> clip_bone_lengths_;
  // The same of every clip's mirror image, with training.mirror_probability > 0.
  std::vector<torch::Tensor> mirrored_poses_, mirrored_bone_lengths_;
  torch::Tensor mirror_joints_, reflection_;  // (J,) each joint's mirror image; (3, 3) the reflection
  at::Generator noise_;
  torch::Tensor mean_bone_lengths_;

  // One step's rows of a global batch; a batch drawn ahead also keeps the samplers' states from
  // before it, which a checkpoint saved meanwhile stores.
  struct PreparedBatch {
    torch::Tensor joints, labels;  // (B, T, J, 3), (B,)
    torch::Tensor condition_labels;  // (B,): labels, kNoAction where dropped; undefined without condition dropout
    torch::Tensor poses;           // (B, T, J, 3): the model's representation of joints
    torch::Tensor lengths;         // (B, T, J): the target clip's bone lengths
    bool feed_predictions = false;
    TrainingNoise noise;
    std::string sampler_state;
    torch::Tensor noise_state;
  };
  PreparedBatch prepare_batch();
  // A worker of a group draws the next batch while its gradients are averaged (backward).
  std::optional<PreparedBatch> next_batch_;
};

// The config overrides that fit a model to `dataset`: its class count and names, skeleton and
// crop length, each only where it differs from HumanAct12's (so HumanAct12 runs' configs are as
// before). `posegen train` applies them before the user's --set overrides.
std::vector<std::string> dataset_overrides(const MotionDataset& dataset);

}  // namespace posegen
