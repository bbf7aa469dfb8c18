// Owns checkpoint files: the archive format every run writes (a kind, the full config as JSON,
// the iteration, then the task's tensors), and restoring trained generators and recognizers
// from them for sampling, evaluation and shipping. Training writes checkpoints through these
// helpers; everything that only reads a trained model needs this unit and nothing above it.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "models/config.h"
#include "models/generator.h"
#include "models/recognizer.h"
#include "skeleton/skeleton.h"

namespace posegen {

// A run directory's checkpoint.pt, or the path itself when it is a file.
std::string checkpoint_path(const std::string& run_dir_or_file);
// RUN_DIR/checkpoint.pt, whether or not RUN_DIR exists yet: a training run's own checkpoint (with
// --workers, rank 0 may create RUN_DIR while another worker looks for the file).
std::string run_checkpoint_path(const std::string& run_dir);
struct CheckpointHeader {
  std::string kind;  // "generator" or "recognizer"
  nlohmann::json config;
  int64_t iteration = 0;
};
// Opens a checkpoint, reads its header; the archive stays open for the rest.
// A non-empty `expected_kind` must match the checkpoint's.
// Fails naming `path` if it is not a posegen checkpoint of `expected_kind`, or if any entry of its
// archive does not match the CRC-32 the archive records (util/zip_archive.h).
CheckpointHeader open_checkpoint(const std::string& path, torch::serialize::InputArchive& archive,
                                 const std::string& expected_kind = "");
// Writes the header open_checkpoint reads.
void write_checkpoint_header(torch::serialize::OutputArchive& archive, const CheckpointHeader& header);

// Tensors and strings in archives, with errors naming the file.
torch::Tensor read_tensor(torch::serialize::InputArchive& archive, const std::string& key, const std::string& source);
std::string read_string(torch::serialize::InputArchive& archive, const std::string& key, const std::string& source);
void write_string(torch::serialize::OutputArchive& archive, const std::string& key, const std::string& value);
// Loads a module's parameters and buffers from sub-archive `key`, failing clearly on any mismatch.
void load_module(torch::nn::Module& module, torch::serialize::InputArchive& archive, const std::string& key,
                 const std::string& source);
void save_module(const torch::nn::Module& module, torch::serialize::OutputArchive& archive, const std::string& key);
void save_optimizer(torch::optim::Optimizer& optimizer, torch::serialize::OutputArchive& archive);
void load_optimizer(torch::optim::Optimizer& optimizer, torch::serialize::InputArchive& archive, const std::string& source);

// A trained generator restored from a run directory (or checkpoint file).
struct TrainedGenerator {
  ModelConfig model_config;
  Skeleton skeleton;
  MotionGenerator model{nullptr};
  torch::Tensor mean_bone_lengths;  // (J,) float32, the training set's mean
  int64_t iteration = 0;
  int64_t training_seed = -1;  // the run's --seed; -1 where the checkpoint's config has none
  // The components of the class prior `posegen fit-prior` put in after training (its config's
  // initial_prior_fit); 0 where the prior is the one trained.
  int64_t initial_prior_refit_components = 0;
  // The weights are a run's moving average (training.weight_average_decay), not its last ones.
  bool weights_averaged = false;
  // training.condition_dropout: the share of crops it trained without their action; guided
  // sampling (MotionGenerator::sample's guidance) needs it above 0.
  double condition_dropout = 0;
  // How it samples unless told otherwise (the checkpoint's "sampling" section, `posegen package --guidance`).
  SamplingConfig sampling;
};
// Fails naming `source` unless `guidance` is 1 or `generator` learned the condition without an
// action that classifier-free guidance needs (condition_dropout > 0).
void check_guidance(double guidance, const TrainedGenerator& generator, const std::string& source);
// Which of a checkpoint's weights to load. A run trained with training.weight_average_decay > 0
// saves its last weights ("model", what --resume continues) and their moving average
// ("average_model"), and samples with the average; every other checkpoint has its last weights only.
enum class GeneratorWeights { sampling, last };
// `expected_variant` empty accepts any; otherwise a checkpoint of another variant is an error.
TrainedGenerator load_generator(const std::string& run_dir, const torch::Device& device,
                                const std::string& expected_variant = "",
                                GeneratorWeights weights = GeneratorWeights::sampling);
// The generator in `model_dir`, or the bundled one (util/files.h default_model_dir) when it is empty.
TrainedGenerator load_generator_or_default(const std::string& model_dir, const torch::Device& device);

// `posegen package`: copies a trained run into out_dir for shipping: a checkpoint
// with the model, its config and mean bone lengths but no optimiser or RNG state
// (a third of the size; it samples but cannot be resumed), plus config.json,
// log.csv and loss.png. Returns a one-line summary. The package holds the run's sampling weights,
// or with GeneratorWeights::last its last ones where those differ (its config then says
// "packaged_weights": "last"). A given `guidance` becomes the package's default scale (its config's
// "sampling" section); it needs a model trained with training.condition_dropout > 0.
std::string package_generator(const std::string& run_dir, const std::string& out_dir,
                              GeneratorWeights weights = GeneratorWeights::sampling,
                              std::optional<double> guidance = std::nullopt);
// The writing half of package_generator, for a generator changed after training: `trained` with
// `header` as its checkpoint, config.json, and log.csv and loss.png copied from `run_dir` where
// present. Returns the checkpoint's path.
std::string write_generator_package(const TrainedGenerator& trained, const CheckpointHeader& header,
                                    const std::string& run_dir, const std::string& out_dir);

// A trained action recognizer (the paper's GCN metric network) restored from its run directory.
struct TrainedRecognizer {
  RecognizerConfig config;
  Skeleton skeleton;
  std::vector<std::string> class_names;
  std::vector<int> holdout_subjects;
  ActionRecognizer model{nullptr};
  int64_t iteration = 0;
  // joints (N, T, J, 3), frame 0's root at the origin -> features and logits, in chunks.
  ActionRecognizerImpl::Output run(const torch::Tensor& joints);
};
TrainedRecognizer load_recognizer(const std::string& run_dir);

}  // namespace posegen
