#include "models/checkpoint.h"

#include <filesystem>
#include <sstream>

#include "data/humanact12.h"
#include "util/error.h"
#include "util/files.h"
#include "util/zip_archive.h"

namespace posegen {
namespace fs = std::filesystem;

std::string checkpoint_path(const std::string& run_dir_or_file) {
  return fs::is_directory(run_dir_or_file) ? (fs::path(run_dir_or_file) / "checkpoint.pt").string()
                                           : run_dir_or_file;
}

std::string run_checkpoint_path(const std::string& run_dir) { return (fs::path(run_dir) / "checkpoint.pt").string(); }

torch::Tensor read_tensor(torch::serialize::InputArchive& archive, const std::string& key, const std::string& source) {
  torch::Tensor tensor;
  if (!archive.try_read(key, tensor)) fail(source, "checkpoint has no '" + key + "'");
  return tensor;
}

std::string read_string(torch::serialize::InputArchive& archive, const std::string& key, const std::string& source) {
  c10::IValue value;
  if (!archive.try_read(key, value) || !value.isString()) fail(source, "checkpoint has no string '" + key + "'");
  return value.toStringRef();
}

void write_string(torch::serialize::OutputArchive& archive, const std::string& key, const std::string& value) {
  archive.write(key, c10::IValue(value));
}

void save_module(const torch::nn::Module& module, torch::serialize::OutputArchive& archive, const std::string& key) {
  torch::serialize::OutputArchive sub;
  module.save(sub);
  archive.write(key, sub);
}

void load_module(torch::nn::Module& module, torch::serialize::InputArchive& archive, const std::string& key,
                 const std::string& source) {
  torch::serialize::InputArchive sub;
  if (!archive.try_read(key, sub)) fail(source, "checkpoint has no '" + key + "'");
  torch::NoGradGuard no_grad;
  try {
    module.load(sub);
  } catch (const c10::Error& e) {
    std::string message = e.what_without_backtrace();
    message = message.substr(0, message.find('\n'));
    fail(source, "checkpoint does not fit this model (" + message + ")");
  }
}

void save_optimizer(torch::optim::Optimizer& optimizer, torch::serialize::OutputArchive& archive) {
  torch::serialize::OutputArchive sub;
  optimizer.save(sub);
  archive.write("optimizer", sub);
}

void load_optimizer(torch::optim::Optimizer& optimizer, torch::serialize::InputArchive& archive, const std::string& source) {
  torch::serialize::InputArchive sub;
  if (!archive.try_read("optimizer", sub)) fail(source, "checkpoint has no optimizer state");
  try {
    optimizer.load(sub);
  } catch (const c10::Error&) {
    fail(source, "optimizer state does not fit this model");
  }
}

CheckpointHeader open_checkpoint(const std::string& path, torch::serialize::InputArchive& archive,
                                 const std::string& expected_kind) {
  if (!fs::is_regular_file(path)) fail(path, "no checkpoint found");
  check_zip_archive(read_file(path), path);
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    fail(path, "not a posegen checkpoint (unreadable archive)");
  }
  CheckpointHeader header;
  header.kind = read_string(archive, "kind", path);
  try {
    header.config = nlohmann::json::parse(read_string(archive, "config", path));
  } catch (const nlohmann::json::parse_error&) {
    fail(path, "checkpoint config is not valid JSON");
  }
  header.iteration = read_tensor(archive, "iteration", path).item<int64_t>();
  if (!expected_kind.empty() && header.kind != expected_kind)
    fail(path, "is a '" + header.kind + "' checkpoint, not a '" + expected_kind + "' one");
  return header;
}

void write_checkpoint_header(torch::serialize::OutputArchive& archive, const CheckpointHeader& header) {
  write_string(archive, "kind", header.kind);
  write_string(archive, "config", header.config.dump());
  archive.write("iteration", torch::tensor(header.iteration, torch::kLong));
}

namespace {

// Whether a checkpoint holds a weight average beside its last weights (a training run's, trained
// with training.weight_average_decay > 0).
bool has_weight_average(torch::serialize::InputArchive& archive) {
  torch::serialize::InputArchive average;
  return archive.try_read("average_model", average);
}

}  // namespace

void check_guidance(double guidance, const TrainedGenerator& generator, const std::string& source) {
  if (guidance != 1.0 && !(generator.condition_dropout > 0))
    fail(source, "needs a model trained with the action dropped now and then (training.condition_dropout > 0); "
                 "this one never learned motion without an action");
}

TrainedGenerator load_generator(const std::string& run_dir, const torch::Device& device,
                                const std::string& expected_variant, GeneratorWeights weights) {
  const std::string path = checkpoint_path(run_dir);
  torch::serialize::InputArchive archive;
  CheckpointHeader header = open_checkpoint(path, archive, "generator");
  TrainedGenerator trained;
  try {
    trained.model_config = model_config_from_json(header.config.at("model"), path);
    trained.skeleton = skeleton_from_json(header.config.at("skeleton"), path);
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("checkpoint config incomplete: ") + e.what());
  }
  if (!expected_variant.empty() && trained.model_config.variant != expected_variant)
    fail(path, "is a '" + trained.model_config.variant + "' model, not '" + expected_variant + "'");
  trained.model = MotionGenerator(trained.model_config, trained.skeleton);
  const bool has_average = has_weight_average(archive);
  const bool load_average = has_average && weights == GeneratorWeights::sampling;
  trained.weights_averaged =
      load_average || (!has_average && header.config.value("packaged_weights", std::string()) == "average");
  load_module(*trained.model, archive, load_average ? "average_model" : "model", path);
  trained.model->to(device);
  trained.model->eval();
  trained.mean_bone_lengths = read_tensor(archive, "mean_bone_lengths", path).to(torch::kFloat32);
  if (trained.mean_bone_lengths.dim() != 1 || trained.mean_bone_lengths.size(0) != trained.skeleton.num_joints())
    fail(path, "mean_bone_lengths has the wrong shape");
  trained.iteration = header.iteration;
  // Seeds of one variant are told apart by this (posegen ablation), so a malformed one is an error.
  if (header.config.contains("training") && header.config["training"].contains("seed")) {
    const auto& seed = header.config["training"]["seed"];
    if (!seed.is_number_integer()) fail(path, "training.seed is not an integer");
    trained.training_seed = seed.get<int64_t>();
  }
  // Guided sampling needs a model that learned the condition without an action.
  if (header.config.contains("training") && header.config["training"].contains("condition_dropout")) {
    const auto& dropout = header.config["training"]["condition_dropout"];
    if (!dropout.is_number()) fail(path, "training.condition_dropout is not a number");
    trained.condition_dropout = dropout.get<double>();
  }
  if (header.config.contains("sampling")) {
    trained.sampling = sampling_config_from_json(header.config["sampling"], path);
    check_guidance(trained.sampling.guidance, trained, path + ": sampling.guidance");
  }
  // A refitted prior is another recipe than the trained one (posegen ablation keeps them apart).
  if (header.config.contains("initial_prior_fit")) {
    const auto& fit = header.config["initial_prior_fit"];
    if (!fit.is_object() || !fit.contains("components") || !fit["components"].is_number_integer() ||
        fit["components"].get<int64_t>() < 1)
      fail(path, "initial_prior_fit has no positive integer 'components'");
    trained.initial_prior_refit_components = fit["components"].get<int64_t>();
  }
  return trained;
}

TrainedGenerator load_generator_or_default(const std::string& model_dir, const torch::Device& device) {
  const std::string dir = model_dir.empty() ? default_model_dir() : model_dir;
  if (model_dir.empty() && !fs::exists(checkpoint_path(dir)))
    fail(dir, "no --model given and the default model (POSEGEN_MODEL, else models/default) is missing");
  return load_generator(dir, device);
}

std::string write_generator_package(const TrainedGenerator& trained, const CheckpointHeader& header,
                                    const std::string& run_dir, const std::string& out_dir) {
  torch::serialize::OutputArchive out;
  write_checkpoint_header(out, header);
  save_module(*trained.model, out, "model");
  out.write("mean_bone_lengths", trained.mean_bone_lengths);
  fs::create_directories(out_dir);
  const std::string target = (fs::path(out_dir) / "checkpoint.pt").string();
  write_atomically(target, [&](std::ostream& stream) { out.save_to(stream); });
  write_text_atomically((fs::path(out_dir) / "config.json").string(),
                        nlohmann::json{{"kind", header.kind}, {"config", header.config}, {"iteration", header.iteration}}
                            .dump(2) + "\n");
  for (const char* name : {"log.csv", "loss.png"}) {
    const fs::path from = fs::path(run_dir) / name;
    if (fs::exists(from)) {
      const std::string bytes = read_file(from.string());
      write_atomically((fs::path(out_dir) / name).string(), [&](std::ostream& stream) { stream << bytes; });
    }
  }
  return target;
}

std::string package_generator(const std::string& run_dir, const std::string& out_dir, GeneratorWeights weights,
                              std::optional<double> guidance) {
  const std::string source = checkpoint_path(run_dir);
  torch::serialize::InputArchive in;
  CheckpointHeader header = open_checkpoint(source, in, "generator");
  const bool has_average = has_weight_average(in);
  // A package holds one set of weights; where a run had two, its config says which.
  if (has_average) header.config["packaged_weights"] = weights == GeneratorWeights::last ? "last" : "average";
  TrainedGenerator trained = load_generator(run_dir, torch::kCPU, "", weights);
  if (guidance) {
    SamplingConfig sampling = trained.sampling;
    sampling.guidance = *guidance;
    // The same checks as a loaded package's, named after the option.
    sampling = sampling_config_from_json(to_json(sampling), "--guidance");
    check_guidance(sampling.guidance, trained, "--guidance");
    header.config["sampling"] = to_json(sampling);
    trained.sampling = sampling;
  }
  const std::string target = write_generator_package(trained, header, run_dir, out_dir);
  const std::string which =
      has_average ? (weights == GeneratorWeights::last ? " (its last weights)" : " (its weights' moving average)") : "";
  std::ostringstream guided;
  if (trained.sampling.guidance != 1.0) guided << ", sampling with guidance " << trained.sampling.guidance << " by default";
  return "packaged the '" + trained.model_config.variant + "' model" + which + " at iteration " +
         std::to_string(header.iteration) + " into " + out_dir + " (" + std::to_string(fs::file_size(target) / 1024) +
         " KiB)" + guided.str();
}

ActionRecognizerImpl::Output TrainedRecognizer::run(const torch::Tensor& joints) {
  torch::NoGradGuard no_grad;
  const auto device = model->parameters().front().device();
  std::vector<torch::Tensor> features, logits;
  // Small chunks keep each block's activations in cache: measured on evaluation's 3000-crop
  // sets (2 threads), chunks of 128 ran the recognizer about 1.6x faster than chunks of 500,
  // and 1500 about 1.5x slower again.
  constexpr int64_t kChunk = 128;
  for (int64_t start = 0; start < joints.size(0); start += kChunk) {
    auto out = model->forward(joints.narrow(0, start, std::min<int64_t>(kChunk, joints.size(0) - start)).to(torch::kFloat32).to(device));
    features.push_back(out.features.cpu());
    logits.push_back(out.logits.cpu());
  }
  return {torch::cat(features), torch::cat(logits)};
}

TrainedRecognizer load_recognizer(const std::string& run_dir) {
  const std::string path = checkpoint_path(run_dir);
  torch::serialize::InputArchive archive;
  CheckpointHeader header = open_checkpoint(path, archive, "recognizer");
  TrainedRecognizer trained;
  try {
    trained.config = recognizer_config_from_json(header.config.at("recognizer"), path);
    trained.skeleton = skeleton_from_json(header.config.at("skeleton"), path);
    // Checkpoints from before dataset manifests name only HumanAct12's class level.
    if (header.config.contains("class_names"))
      trained.class_names = header.config.at("class_names").get<std::vector<std::string>>();
    else
      trained.class_names =
          header.config.at("classes").get<std::string>() == "fine" ? fine_action_names() : coarse_action_names();
    trained.holdout_subjects = header.config.at("holdout_subjects").get<std::vector<int>>();
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("checkpoint config incomplete: ") + e.what());
  }
  trained.model = ActionRecognizer(trained.config, trained.skeleton);
  load_module(*trained.model, archive, "model", path);
  trained.model->eval();
  trained.iteration = header.iteration;
  return trained;
}

}  // namespace posegen
