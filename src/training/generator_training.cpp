#include "training/generator_training.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "training/adam.h"
#include "util/config_json.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {

// Read with util/config_json.h. Checkpoints from before `precision` existed trained in fp32 (the
// resume check and training_for_resume read a missing key so).
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(TrainConfig, batch_size, frames, learning_rate, beta1, beta2, weight_decay,
                                   lambda_kld, lambda_kld_f, feed_predictions_probability, seed, precision,
                                   weight_average_decay, mirror_probability, condition_dropout)

nlohmann::json to_json(const TrainConfig& config) { return nlohmann::json(config); }

TrainConfig train_config_from_json(const nlohmann::json& json, const std::string& source) {
  // The seed is unsigned: read as is, -1 would wrap to 2^64 - 1 without a word.
  if (json.is_object() && json.contains("seed")) {
    const auto& seed = json.at("seed");
    if (!(seed.is_number_unsigned() || (seed.is_number_integer() && seed.get<int64_t>() >= 0)))
      fail(source, "training config key 'seed' must be a whole number at least 0, got " + seed.dump());
  }
  const TrainConfig config = read_config<TrainConfig>(json, source, "training");
  const nlohmann::json values = to_json(config);
  const auto require = [&](bool holds, const char* key, const char* rule) {
    if (!holds) fail(source, std::string("training config key '") + key + "' " + rule + ", got " + values[key].dump());
  };
  const auto in_range = [](double value, double low, double high) { return std::isfinite(value) && value >= low && value <= high; };
  require(config.batch_size >= 1, "batch_size", "must be at least 1");
  require(config.frames >= 2, "frames", "must be at least 2");
  require(std::isfinite(config.learning_rate) && config.learning_rate > 0, "learning_rate", "must be a positive number");
  require(in_range(config.beta1, 0, 1) && config.beta1 < 1, "beta1", "must lie in [0, 1)");
  require(in_range(config.beta2, 0, 1) && config.beta2 < 1, "beta2", "must lie in [0, 1)");
  for (const char* key : {"weight_decay", "lambda_kld", "lambda_kld_f"})
    require(in_range(values[key].get<double>(), 0, HUGE_VAL), key, "must be a number at least 0");
  require(in_range(config.feed_predictions_probability, 0, 1), "feed_predictions_probability", "must lie in [0, 1]");
  require(in_range(config.mirror_probability, 0, 1), "mirror_probability", "must lie in [0, 1]");
  require(in_range(config.condition_dropout, 0, 1), "condition_dropout", "must lie in [0, 1]");
  require(in_range(config.weight_average_decay, 0, 1) && config.weight_average_decay < 1, "weight_average_decay",
          "must lie in [0, 1)");
  // precision is checked where it is used (gemm_precision_from_name), with the CPU's own answer for bf16.
  return config;
}

GeneratorConfigs resolve_generator_configs(const std::string& preset, const std::string& config_file,
                                           const std::vector<std::string>& overrides) {
  if (preset.empty() == config_file.empty()) fail("posegen train", "give exactly one of --preset and --config");
  const std::string source = preset.empty() ? config_file : "preset " + preset;
  nlohmann::json json = preset.empty() ? read_json_file(config_file) : preset_json(preset);
  if (!json.is_object()) fail(source, "a config is a JSON object with \"model\" and \"training\" sections");
  if (json.contains("kind") && json.contains("config")) {
    // A run's own config.json, so a run can be repeated (say with another seed) from its folder.
    // Its skeleton section comes from the data set again when training starts.
    const std::string kind = json["kind"].is_string() ? json["kind"].get<std::string>() : json["kind"].dump();
    if (kind != "generator") fail(source, "is the config of a '" + kind + "' run, not of a generator");
    json = json["config"];
    if (!json.is_object()) fail(source, "the run's \"config\" is not a JSON object");
    json.erase("skeleton");
  }
  // Each section a config may have, with its keys' defaults.
  const nlohmann::json known = {
      {"model", to_json(ModelConfig{})}, {"training", to_json(TrainConfig{})}, {"sampling", to_json(SamplingConfig{})}};
  for (const auto& [key, value] : json.items())
    if (key != "description" && !known.contains(key))
      fail(source, "unknown config section '" + key + "' (use description, model, training and sampling)");
  for (const auto& [section, defaults] : known.items()) json[section] = json.value(section, nlohmann::json::object());
  for (const std::string& item : overrides) {
    const auto equals = item.find('='), dot = item.find('.');
    if (equals == std::string::npos || dot == std::string::npos || dot > equals)
      fail("--set " + item, "expected model.KEY=VALUE, training.KEY=VALUE or sampling.KEY=VALUE");
    const std::string section = item.substr(0, dot), key = item.substr(dot + 1, equals - dot - 1),
                      text = item.substr(equals + 1);
    if (!known.contains(section))
      fail("--set " + item, "unknown config section '" + section + "' (use model, training or sampling)");
    if (!known[section].contains(key)) fail("--set " + item, "unknown " + section + " config key '" + key + "'");
    // A value is JSON (128, 0.01, true, [1, 2]) or else a bare string (bf16).
    json[section][key] = nlohmann::json::accept(text) ? nlohmann::json::parse(text) : nlohmann::json(text);
  }
  const std::string resolved_source = overrides.empty() ? source : source + " with --set";
  GeneratorConfigs configs{model_config_from_json(json["model"], resolved_source),
                           train_config_from_json(json["training"], resolved_source),
                           sampling_config_from_json(json["sampling"], resolved_source)};
  // Guidance samples against the model's motion of no named action, which only condition dropout teaches.
  if (configs.sampling.guidance != 1.0 && configs.training.condition_dropout == 0)
    fail(resolved_source, "sampling.guidance " + json["sampling"]["guidance"].dump() +
                              " needs a model trained with training.condition_dropout above 0");
  return configs;
}

torch::Tensor reconstruction_loss(const Skeleton& skeleton, const torch::Tensor& predicted_poses,
                                  const torch::Tensor& target_joints, const torch::Tensor& target_bone_lengths) {
  auto predicted_joints = forward_kinematics(skeleton, predicted_poses, target_bone_lengths);  // (B, T, J, 3)
  return (predicted_joints - target_joints).pow(2).mean({0, 2, 3}).sum();
}

namespace {

// A saved run's training precision; runs from before the key existed trained in fp32.
std::string saved_precision(const nlohmann::json& saved_training) {
  return saved_training.value("precision", std::string("fp32"));
}

// bf16 is a CPU route (oneDNN's AVX-512 BF16 GEMM in models/dense); on another device the products
// run in libtorch's own fp32 kernels, so asking for bf16 there would silently train in fp32.
GemmPrecision training_precision(const std::string& name, const torch::Device& device) {
  if (name == "auto" && !device.is_cpu()) return GemmPrecision::fp32;
  if (name == "bf16" && !device.is_cpu())
    fail("--precision bf16", "runs on the CPU only (oneDNN); with --device " + device.str() + " use fp32");
  return gemm_precision_from_name(name, "--precision");
}

// The crop length, refused when no clip is that long: a crop is a clip's frames, padded with its
// last pose only where a clip is shorter, and crops longer than every clip would be mostly padding
// (and take the memory of the whole padded data set).
int checked_crop_length(const MotionDataset& dataset, int frames) {
  int64_t longest = 0;
  for (const auto& clip : dataset.clips) longest = std::max(longest, clip.joints.size(0));
  if (frames > longest)
    fail("training.frames", std::to_string(frames) + " frames is longer than the data set's longest clip (" +
                                std::to_string(longest) + " frames); set the manifest's crop_length or --set " +
                                "training.frames to at most " + std::to_string(longest));
  return frames;
}

}  // namespace

GeneratorTrainingTask::GeneratorTrainingTask(const ModelConfig& model_config, const TrainConfig& train_config,
                                             const MotionDataset& dataset, const torch::Device& device,
                                             const SamplingConfig& sampling)
    : model_config_(model_config),
      train_config_(train_config),
      sampling_config_(sampling),
      dataset_(dataset),
      device_(device),
      sampler_(dataset, checked_crop_length(dataset, train_config.frames), train_config.seed),
      precision_(training_precision(train_config.precision, device)),
      noise_(at::detail::createCPUGenerator(train_config.seed + 1)) {
  if (model_config_.num_classes != dataset.num_classes())
    fail("--data", "model has " + std::to_string(model_config_.num_classes) + " classes, data set has " +
                       std::to_string(dataset.num_classes()));
  if (model_config_.num_joints != dataset.skeleton.num_joints())
    fail("--data", "model has " + std::to_string(model_config_.num_joints) + " joints, the data set's skeleton " +
                       std::to_string(dataset.skeleton.num_joints()));
  train_config_.precision = gemm_precision_name(precision_);  // what "auto" picked, for config.json
  torch::manual_seed(train_config.seed);  // parameter initialisation
  model_ = MotionGenerator(model_config_, dataset.skeleton);
  model_->to(device_);
  model_->train();
  if (train_config_.weight_average_decay > 0) {
    average_model_ = MotionGenerator(model_config_, dataset.skeleton);
    average_model_->to(device_);
    torch::NoGradGuard no_grad;
    const auto weights = model_->parameters(), averages = average_model_->parameters();
    for (size_t i = 0; i < weights.size(); ++i) averages[i].copy_(weights[i]).set_requires_grad(false);
  }
  optimizer_ = std::make_unique<FusedAdam>(
      model_->parameters(), torch::optim::AdamOptions(train_config.learning_rate)
                                .betas({train_config.beta1, train_config.beta2})
                                .weight_decay(train_config.weight_decay));
  mean_bone_lengths_ = dataset.mean_bone_lengths().to(torch::kFloat32);
  for (const Clip& clip : dataset.clips) {
    clip_poses_.push_back(inverse_kinematics(dataset.skeleton, clip.joints).to(torch::kFloat32));
    clip_bone_lengths_.push_back(bone_lengths(dataset.skeleton, clip.joints).to(torch::kFloat32));
  }
  if (train_config_.mirror_probability > 0) {
    reflection_ = mirror_reflection(dataset.skeleton, dataset.clips.front().joints);  // as the recognizer's
    mirror_joints_ = torch::tensor(dataset.skeleton.mirror_permutation(), torch::kLong);
    for (const Clip& clip : dataset.clips) {
      const auto mirrored = torch::matmul(clip.joints, reflection_).index_select(1, mirror_joints_);
      mirrored_poses_.push_back(inverse_kinematics(dataset.skeleton, mirrored).to(torch::kFloat32));
      mirrored_bone_lengths_.push_back(bone_lengths(dataset.skeleton, mirrored).to(torch::kFloat32));
    }
  }
}

void GeneratorTrainingTask::join(DataParallel* parallel) {
  if (parallel) check_batch_split(train_config_.batch_size, parallel->world_size());
  parallel_ = parallel;
  if (!parallel) return;
  int64_t size = static_cast<int64_t>(loss_names().size());
  for (const auto& parameter : model_->parameters()) size += parameter.numel();
  averaged_ = torch::zeros({size}, torch::TensorOptions().dtype(torch::kFloat32).device(device_));
  int64_t offset = static_cast<int64_t>(loss_names().size());
  for (auto& parameter : model_->parameters()) {
    parameter.mutable_grad() = averaged_.narrow(0, offset, parameter.numel()).view_as(parameter);
    offset += parameter.numel();
  }
}

GeneratorTrainingTask::PreparedBatch GeneratorTrainingTask::prepare_batch() {
  PreparedBatch prepared;
  // Every worker draws the same global batch and noise, and builds its own rows.
  const int rows = parallel_ ? train_config_.batch_size / parallel_->world_size() : train_config_.batch_size;
  const int first_row = parallel_ ? parallel_->rank() * rows : 0;
  Batch batch = sampler_.next_rows(train_config_.batch_size, first_row, rows);
  prepared.feed_predictions =
      std::bernoulli_distribution(train_config_.feed_predictions_probability)(sampler_.engine());
  auto noise = draw_training_noise(model_config_, train_config_.batch_size, train_config_.frames, noise_);
  prepared.noise = noise.rows(first_row, rows);
  prepared.joints = batch.joints.to(device_);  // (B, T, J, 3)
  prepared.labels = batch.labels.to(device_);
  // Which crops of the global batch are mirrored: drawn for every row on every worker alike, and
  // only when mirroring is on, so that other runs draw their batches as before.
  std::vector<bool> mirrored(train_config_.batch_size, false);
  if (train_config_.mirror_probability > 0) {
    std::bernoulli_distribution mirror(train_config_.mirror_probability);
    for (int row = 0; row < train_config_.batch_size; ++row) mirrored[row] = mirror(sampler_.engine());
  }
  // Which crops train without their action: drawn after the mirror draws, alike on every worker
  // and only when dropout is on.
  if (train_config_.condition_dropout > 0) {
    std::bernoulli_distribution drop(train_config_.condition_dropout);
    std::vector<int64_t> dropped(train_config_.batch_size);
    for (int row = 0; row < train_config_.batch_size; ++row) dropped[row] = drop(sampler_.engine());
    auto condition_labels = batch.labels.clone();
    for (int b = 0; b < rows; ++b)
      if (dropped[first_row + b]) condition_labels[b] = kNoAction;
    prepared.condition_labels = condition_labels.to(device_);
  }
  std::vector<torch::Tensor> pose_crops, length_crops;
  for (int b = 0; b < rows; ++b) {
    const int clip = batch.clip_indices[b];
    const bool mirror = mirrored[first_row + b];
    pose_crops.push_back(crop_frames((mirror ? mirrored_poses_ : clip_poses_)[clip], train_config_.frames, batch.starts[b]));
    length_crops.push_back(
        crop_frames((mirror ? mirrored_bone_lengths_ : clip_bone_lengths_)[clip], train_config_.frames, batch.starts[b]));
    if (mirror)  // the crop's joints, frame 0's root at the origin, which the reflection keeps there
      batch.joints[b].copy_(torch::matmul(batch.joints[b].to(torch::kFloat64), reflection_).index_select(1, mirror_joints_));
  }
  prepared.poses = torch::stack(pose_crops).to(device_);          // (B, T, J, 3), the model's representation
  prepared.poses.select(2, 0).copy_(prepared.joints.select(2, 0));  // the root row: the crop's re-offset root
  prepared.lengths = torch::stack(length_crops).to(device_);      // (B, T, J): the target clip's
  return prepared;
}

std::map<std::string, torch::Tensor> GeneratorTrainingTask::compute_losses() {
  GemmPrecisionScope precision(precision_);
  PreparedBatch batch = next_batch_ ? std::move(*next_batch_) : prepare_batch();
  next_batch_.reset();
  auto forward =
      model_->forward_train(batch.poses, batch.labels, batch.feed_predictions, batch.noise, batch.condition_labels);
  auto recon = reconstruction_loss(dataset_.skeleton, forward.poses, batch.joints, batch.lengths);
  auto total = recon + train_config_.lambda_kld * forward.kld + train_config_.lambda_kld_f * forward.kld_f;
  return {{"total", total}, {"recon", recon}, {"kld", forward.kld}, {"kld_f", forward.kld_f}};
}

std::map<std::string, double> GeneratorTrainingTask::backward(const std::map<std::string, torch::Tensor>& losses) {
  // No precision scope: each backward node uses the operand precision its forward saved.
  // With workers the gradients are views into one buffer (join), which libtorch's zero_grad
  // refuses to detach: zero the buffer, one pass.
  if (averaged_.defined()) {
    averaged_.zero_();
  } else {
    optimizer_->zero_grad();
  }
  losses.at("total").backward();
  if (!parallel_) return loss_numbers(losses);
  // Each loss is a mean over this worker's equal share of rows, so the group's mean is the
  // global batch's loss; it rides in the gradients' collective (float32, as computed), in the
  // slots before them (join): autograd has accumulated the gradients into the buffer already.
  if (losses.size() != loss_names().size()) fail("training", "a step's losses are not its logged columns");
  int64_t slot = 0;
  for (const auto& [name, value] : losses) averaged_[slot++].copy_(value.detach().reshape({}));
  // The collective takes 5-6 ms here (Gloo's threads and the kernel's loopback copies), so the
  // next batch, which depends on no weight, is drawn meanwhile (faster than after it:
  // docs/performance.md).
  parallel_->start_average(averaged_);
  std::string sampler_state = sampler_.state();
  torch::Tensor noise_state = noise_.get_state();
  next_batch_ = prepare_batch();
  next_batch_->sampler_state = std::move(sampler_state);
  next_batch_->noise_state = std::move(noise_state);
  parallel_->finish_average();
  std::map<std::string, double> values;
  slot = 0;
  for (const auto& [name, value] : losses) values[name] = averaged_[slot++].item<double>();
  return values;
}

void GeneratorTrainingTask::step() {
  optimizer_->step();
  if (!average_model_) return;
  const double decay = std::min(train_config_.weight_average_decay,
                                (1.0 + static_cast<double>(average_updates_)) / (10.0 + static_cast<double>(average_updates_)));
  ++average_updates_;
  torch::NoGradGuard no_grad;
  const auto weights = model_->parameters(), averages = average_model_->parameters();
  for (size_t i = 0; i < weights.size(); ++i) averages[i].mul_(decay).add_(weights[i], 1.0 - decay);
}

nlohmann::json GeneratorTrainingTask::config_json() const {
  return {{"model", to_json(model_config_)},
          {"training", to_json(train_config_)},
          {"sampling", to_json(sampling_config_)},
          {"skeleton", skeleton_to_json(dataset_.skeleton)}};
}

void GeneratorTrainingTask::check_compatible(const nlohmann::json& saved, const std::string& source) const {
  const ModelConfig other = model_config_from_json(saved.at("model"), source);
  if (other.variant != model_config_.variant)
    fail(source, "is a '" + other.variant + "' model, not '" + model_config_.variant + "'");
  if (to_json(other) != to_json(model_config_))
    fail(source, "model config differs from this run's (" + to_json(other).dump() + ")");
  if (saved.at("skeleton") != skeleton_to_json(dataset_.skeleton))
    fail(source, "was trained on another skeleton ('" + saved.at("skeleton").value("name", "?") + "')");
  // A resumed run goes on as it started: another precision, seed or learning rate would make it a
  // different run under the old one's name (and end bit-for-bit resume).
  const nlohmann::json saved_json = saved.value("training", nlohmann::json::object());
  TrainConfig saved_config = train_config_from_json(saved_json, source);
  saved_config.precision = saved_precision(saved_json);
  const nlohmann::json saved_training = to_json(saved_config), training = to_json(train_config_);
  std::string differences;
  for (const auto& [key, value] : training.items())
    if (saved_training.at(key) != value)
      differences += (differences.empty() ? "" : ", ") + ("training." + key + "=" + saved_training.at(key).dump() +
                                                            ", not " + value.dump());
  if (!differences.empty()) fail(source, "was trained with " + differences + " (resume with the run's own settings)");
}

void GeneratorTrainingTask::save_state(torch::serialize::OutputArchive& archive) {
  save_module(*model_, archive, "model");
  if (average_model_) {
    save_module(*average_model_, archive, "average_model");
    archive.write("average_updates", torch::tensor(average_updates_));
  }
  save_optimizer(*optimizer_, archive);
  // A batch drawn ahead has not been trained on: save the generators as they were before it.
  write_string(archive, "sampler_state", next_batch_ ? next_batch_->sampler_state : sampler_.state());
  archive.write("noise_state", next_batch_ ? next_batch_->noise_state : noise_.get_state());
  archive.write("mean_bone_lengths", mean_bone_lengths_);
}

void GeneratorTrainingTask::load_state(torch::serialize::InputArchive& archive, const std::string& source) {
  load_module(*model_, archive, "model", source);
  if (average_model_) {
    load_module(*average_model_, archive, "average_model", source);
    average_updates_ = read_tensor(archive, "average_updates", source).item<int64_t>();
  }
  load_optimizer(*optimizer_, archive, source);
  sampler_.set_state(read_string(archive, "sampler_state", source));
  noise_.set_state(read_tensor(archive, "noise_state", source));
  next_batch_.reset();
}

TrainConfig training_for_resume(TrainConfig requested, const std::string& run_dir) {
  const std::string config_path = (std::filesystem::path(run_dir) / "config.json").string();
  if (requested.precision != "auto" || !std::filesystem::exists(config_path)) return requested;
  const nlohmann::json run = read_json_file(config_path);
  const nlohmann::json::json_pointer training("/config/training");
  if (run.contains(training) && run.at(training).is_object()) requested.precision = saved_precision(run.at(training));
  return requested;  // a config.json of another shape: the checkpoint's own check names the problem
}

std::vector<std::string> dataset_overrides(const MotionDataset& dataset) {
  std::vector<std::string> overrides;
  const ModelConfig humanact12;
  if (dataset.num_classes() != humanact12.num_classes)
    overrides.push_back("model.num_classes=" + std::to_string(dataset.num_classes()));
  if (dataset.class_names != humanact12.action_names())
    overrides.push_back("model.actions=" + nlohmann::json(dataset.class_names).dump());
  if (dataset.skeleton.name != humanact12.skeleton) overrides.push_back("model.skeleton=" + dataset.skeleton.name);
  if (dataset.skeleton.num_joints() != humanact12.num_joints)
    overrides.push_back("model.num_joints=" + std::to_string(dataset.skeleton.num_joints()));
  if (dataset.crop_length != TrainConfig{}.frames)
    overrides.push_back("training.frames=" + std::to_string(dataset.crop_length));
  return overrides;
}

}  // namespace posegen
