#include "training/recognizer_training.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "evaluation/metrics.h"
#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "training/adam.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {
namespace {

class RecognizerTrainingTask : public TrainingTask {
 public:
  RecognizerTrainingTask(const RecognizerConfig& config, const RecognizerTrainOptions& options,
                         const MotionDataset& training)
      : config_(config), options_(options), training_(training), device_(options.device),
        sampler_(training, options.frames, options.seed),
        augmentation_(at::detail::createCPUGenerator(options.seed + 1)),
        mirror_joints_(torch::tensor(training.skeleton.mirror_permutation(), torch::kLong)) {
    const auto up = infer_up_axis(training.skeleton, training.clips.front().joints);
    up_ = torch::tensor({up[0], up[1], up[2]}, torch::kFloat32);
    // Other vertical mirror planes than mirror_reflection's follow by rotation.
    reflection_ = mirror_reflection(training.skeleton, training.clips.front().joints).to(torch::kFloat32);
    if (config_.normalize_view) config_.view_up = {up[0], up[1], up[2]};
    torch::manual_seed(options.seed);
    model_ = ActionRecognizer(config_, training.skeleton);
    if (config_.canonical_bones) model_->reference_bone_lengths.copy_(training.mean_bone_lengths());
    model_->to(device_);
    model_->train();
    optimizer_ = std::make_unique<FusedAdam>(
        model_->parameters(), torch::optim::AdamOptions(options.learning_rate).weight_decay(options.weight_decay));
  }
  std::string kind() const override { return "recognizer"; }
  std::vector<std::string> loss_names() const override { return {"total", "accuracy"}; }
  std::map<std::string, torch::Tensor> compute_losses() override {
    // Cosine decay: late small steps settle the weights, which helps held-out subjects.
    const double progress = std::min(1.0, static_cast<double>(step_) / std::max(1, options_.schedule_iterations));
    const double rate = options_.learning_rate * (0.01 + 0.99 * 0.5 * (1 + std::cos(M_PI * progress)));
    for (auto& group : optimizer_->param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(rate);
    ++step_;
    Batch batch = sampler_.next(options_.batch_size);
    auto labels = batch.labels.to(device_);
    auto joints = augment(batch.joints);  // (B, T, J, 3)
    auto per_crop_loss = [&](const torch::Tensor& logits, const torch::Tensor& targets) {  // (B,)
      return torch::nn::functional::cross_entropy(logits, targets,
                                                  torch::nn::functional::CrossEntropyFuncOptions()
                                                      .label_smoothing(options_.label_smoothing)
                                                      .reduction(torch::kNone));
    };
    if (options_.mixup_alpha <= 0) {
      auto out = model_->forward(joints.to(device_));
      auto accuracy = out.logits.argmax(1).eq(labels).to(torch::kFloat32).mean();
      return {{"total", per_crop_loss(out.logits, labels).mean()}, {"accuracy", accuracy.detach()}};
    }
    // Beta(a, a) as the ratio of two Gamma(a) draws.
    const int64_t batch_size = joints.size(0);
    auto alpha = torch::full({batch_size}, options_.mixup_alpha, torch::kFloat32);
    auto first = at::_standard_gamma(alpha, augmentation_), second = at::_standard_gamma(alpha, augmentation_);
    auto weight = first / (first + second);  // (B,)
    auto partner = torch::randperm(batch_size, augmentation_);
    auto blended = joints * weight.view({batch_size, 1, 1, 1}) +
                   joints.index_select(0, partner) * (1 - weight.view({batch_size, 1, 1, 1}));
    auto out = model_->forward(blended.to(device_));
    auto partner_labels = labels.index_select(0, partner.to(device_));
    weight = weight.to(device_);
    auto loss = (weight * per_crop_loss(out.logits, labels) + (1 - weight) * per_crop_loss(out.logits, partner_labels)).mean();
    // Accuracy against each crop's dominant label.
    auto dominant = torch::where(weight >= 0.5, labels, partner_labels);
    auto accuracy = out.logits.argmax(1).eq(dominant).to(torch::kFloat32).mean();
    return {{"total", loss}, {"accuracy", accuracy.detach()}};
  }
  std::map<std::string, double> backward(const std::map<std::string, torch::Tensor>& losses) override {
    optimizer_->zero_grad();
    losses.at("total").backward();
    return loss_numbers(losses);
  }
  void step() override { optimizer_->step(); }
  nlohmann::json config_json() const override {
    return {{"recognizer", to_json(config_)},
            {"classes", options_.classes},
            {"class_names", training_.class_names},
            {"holdout_subjects", options_.holdout_subjects},
            {"training", {{"batch_size", options_.batch_size}, {"frames", options_.frames},
                          {"learning_rate", options_.learning_rate}, {"schedule", "cosine to 1%"},
                          {"schedule_iterations", options_.schedule_iterations},
                          {"label_smoothing", options_.label_smoothing}, {"weight_decay", options_.weight_decay},
                          {"mixup_alpha", options_.mixup_alpha}, {"seed", options_.seed}}},
            {"augmentation", {{"max_rotation_degrees", options_.max_rotation_degrees},
                              {"max_scale_change", options_.max_scale_change},
                              {"max_speed_change", options_.max_speed_change}, {"mirror", options_.mirror}}},
            {"skeleton", skeleton_to_json(training_.skeleton)}};
  }
  void check_compatible(const nlohmann::json& saved, const std::string& source) const override {
    if (to_json(recognizer_config_from_json(saved.value("recognizer", nlohmann::json::object()), source)) != to_json(config_) || saved.value("classes", "") != options_.classes ||
        saved.value("holdout_subjects", std::vector<int>()) != options_.holdout_subjects)
      fail(source, "was trained with another recognizer config, class level or held-out split");
  }
  void save_state(torch::serialize::OutputArchive& archive) override {
    save_module(*model_, archive, "model");
    save_optimizer(*optimizer_, archive);
    write_string(archive, "sampler_state", sampler_.state());
    archive.write("augmentation_state", augmentation_.get_state());
    archive.write("step", torch::tensor(step_));
  }
  void load_state(torch::serialize::InputArchive& archive, const std::string& source) override {
    load_module(*model_, archive, "model", source);
    load_optimizer(*optimizer_, archive, source);
    sampler_.set_state(read_string(archive, "sampler_state", source));
    augmentation_.set_state(read_tensor(archive, "augmentation_state", source));
    step_ = read_tensor(archive, "step", source).item<int64_t>();
  }

 private:
  torch::Tensor augment(const torch::Tensor& joints) {  // (B, T, J, 3)
    const int64_t batch = joints.size(0), frames = joints.size(1);
    auto uniform = [&](double half_width, std::vector<int64_t> shape) {  // in [-half_width, half_width]
      return (torch::rand(shape, augmentation_) * 2 - 1) * half_width;
    };
    auto rotations = exp_map(uniform(options_.max_rotation_degrees * M_PI / 180, {batch, 1}) * up_);  // (B, 3, 3)
    auto scales = 1 + uniform(options_.max_scale_change, {batch, 1, 1, 1});
    // Resample each crop at another speed; a faster one that runs past the crop holds its last pose,
    // as the evaluator pads clips shorter than the crop.
    auto speeds = 1 + uniform(options_.max_speed_change, {batch, 1});
    auto times = (torch::arange(frames, torch::kFloat32).unsqueeze(0) * speeds).clamp_max(frames - 1);  // (B, T)
    auto before = times.floor().to(torch::kLong), after = times.ceil().to(torch::kLong);
    auto weight = (times - before).view({batch, frames, 1, 1});
    auto gather = [&](const torch::Tensor& index) {
      return joints.gather(1, index.view({batch, frames, 1, 1}).expand_as(joints));
    };
    auto resampled = gather(before) * (1 - weight) + gather(after) * weight;
    if (options_.mirror) {
      auto flip = torch::rand({batch}, augmentation_) < 0.5;
      auto mirrored = torch::matmul(resampled, reflection_).index_select(2, mirror_joints_);
      resampled = torch::where(flip.view({batch, 1, 1, 1}), mirrored, resampled);
    }
    // Rotation and scaling about the root's first position keep frame 0's root at the origin.
    return torch::einsum("bij,btkj->btki", {rotations, resampled}) * scales;
  }

  RecognizerConfig config_;
  RecognizerTrainOptions options_;
  const MotionDataset& training_;
  torch::Device device_;
  ClipSampler sampler_;
  ActionRecognizer model_{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer_;
  at::Generator augmentation_;
  torch::Tensor mirror_joints_;  // (J,) each joint's mirror image
  torch::Tensor up_, reflection_;  // (3,), (3, 3)
  int64_t step_ = 0;
};

}  // namespace

std::pair<MotionDataset, MotionDataset> split_by_subject(const MotionDataset& dataset, const std::vector<int>& holdout) {
  MotionDataset training = dataset;
  training.clips.clear();
  MotionDataset held_out = training;
  for (const auto& clip : dataset.clips) {
    const bool hold = std::find(holdout.begin(), holdout.end(), clip.info.subject) != holdout.end();
    (hold ? held_out : training).clips.push_back(clip);
  }
  return {training, held_out};
}

RecognizerScores score_recognizer(TrainedRecognizer& recognizer, const MotionDataset& clips, int frames, int stride) {
  std::vector<torch::Tensor> crops;
  std::vector<int64_t> crop_clip_index, crop_labels, labels, first_crops;
  for (size_t c = 0; c < clips.clips.size(); ++c) {
    const Clip& clip = clips.clips[c];
    const int64_t last_start = std::max<int64_t>(0, clip.joints.size(0) - frames);
    first_crops.push_back(static_cast<int64_t>(crops.size()));
    for (int64_t start = 0;; start = std::min(start + stride, last_start)) {
      crops.push_back(crop_clip(clip.joints, frames, start).to(torch::kFloat32));
      crop_clip_index.push_back(static_cast<int64_t>(c));
      crop_labels.push_back(clip.label);
      if (start == last_start) break;
    }
    labels.push_back(clip.label);
  }
  auto logits = recognizer.run(torch::stack(crops)).logits;  // (crops, C)
  auto per_clip = torch::zeros({static_cast<int64_t>(clips.clips.size()), logits.size(1)});
  per_clip.index_add_(0, torch::tensor(crop_clip_index), logits);
  RecognizerScores scores;
  auto label_tensor = torch::tensor(labels);
  scores.confusion = confusion_matrix(label_tensor, per_clip.argmax(1), recognizer.config.num_classes);
  scores.clip_accuracy = per_clip.argmax(1).eq(label_tensor).to(torch::kFloat64).mean().item<double>();
  auto crop_correct = logits.argmax(1).eq(torch::tensor(crop_labels)).to(torch::kFloat64);
  scores.crop_accuracy = crop_correct.mean().item<double>();
  scores.first_crop_accuracy = crop_correct.index_select(0, torch::tensor(first_crops)).mean().item<double>();
  return scores;
}

double recognizer_accuracy(TrainedRecognizer& recognizer, const MotionDataset& clips, int frames) {
  return score_recognizer(recognizer, clips, frames).clip_accuracy;
}

namespace {

// Values no training could use, refused with the option and the value (a batch of 0 would end in
// libtorch's "stack expects a non-empty TensorList", a speed change of 1 or more in an index error).
void check_recognizer_options(const RecognizerTrainOptions& options) {
  check_loop_config(options.loop);
  const auto require = [](bool holds, const char* option, double value, const char* rule) {
    if (holds) return;
    std::ostringstream where;
    where << option << " " << value;
    fail(where.str(), rule);
  };
  const auto finite_at_least_0 = [](double value) { return std::isfinite(value) && value >= 0; };
  require(options.batch_size >= 1, "--batch-size", options.batch_size, "must be at least 1");
  require(options.frames == 0 || options.frames >= 2, "--frames", options.frames, "must be at least 2");
  require(std::isfinite(options.learning_rate) && options.learning_rate > 0, "--lr", options.learning_rate,
          "must be a positive number");
  require(finite_at_least_0(options.weight_decay), "--weight-decay", options.weight_decay, "must be a number at least 0");
  require(finite_at_least_0(options.mixup_alpha), "--mixup", options.mixup_alpha, "must be a number at least 0 (0: off)");
  require(std::isfinite(options.max_rotation_degrees), "--max-rotation", options.max_rotation_degrees, "must be a number");
  require(finite_at_least_0(options.max_speed_change) && options.max_speed_change < 1, "--max-speed-change",
          options.max_speed_change, "must lie in [0, 1)");
  require(finite_at_least_0(options.max_scale_change) && options.max_scale_change < 1, "max_scale_change",
          options.max_scale_change, "must lie in [0, 1)");
  require(finite_at_least_0(options.label_smoothing) && options.label_smoothing < 1, "label_smoothing",
          options.label_smoothing, "must lie in [0, 1)");
  for (const int width : options.channels) require(width >= 1, "--channels", width, "each width must be at least 1");
}

}  // namespace

std::string train_recognizer(const MotionDataset& dataset, const RecognizerTrainOptions& options) {
  auto [training, held_out] = split_by_subject(dataset, options.holdout_subjects);
  if (training.clips.empty() || (held_out.clips.empty() && !options.holdout_subjects.empty()))
    fail("--holdout-subjects", "the split leaves no training or no held-out clips");
  RecognizerConfig config;
  config.num_classes = dataset.num_classes();
  config.velocity_stream = options.velocity_stream;
  config.normalize_view = options.normalize_view;
  config.canonical_bones = options.canonical_bones;
  if (options.channels.size() != config.strides.size())
    fail("--channels", "give " + std::to_string(config.strides.size()) + " widths, one per block");
  check_recognizer_options(options);
  config.channels = options.channels;
  RecognizerTrainOptions effective = options;
  if (effective.frames <= 0) effective.frames = dataset.crop_length;
  effective.classes = dataset.name != "humanact12" ? "manifest " + dataset.name
                      : dataset.level == LabelLevel::coarse ? "coarse" : "fine";
  if (effective.schedule_iterations <= 0) effective.schedule_iterations = options.loop.iterations;
  const std::string checkpoint = run_checkpoint_path(options.loop.out_dir);
  if (options.loop.resume && std::filesystem::exists(checkpoint)) {
    // The learning-rate schedule is part of the run: resuming to a later --iters keeps it.
    torch::serialize::InputArchive archive;
    const CheckpointHeader header = open_checkpoint(checkpoint, archive, "recognizer");
    effective.schedule_iterations =
        header.config.value("training", nlohmann::json::object()).value("schedule_iterations", effective.schedule_iterations);
  }
  {
    RecognizerTrainingTask task(config, effective, training);
    run_training(task, options.loop);
  }
  TrainedRecognizer recognizer = load_recognizer(options.loop.out_dir);
  const RecognizerScores training_scores = score_recognizer(recognizer, training, effective.frames);
  if (held_out.clips.empty()) {
    // Every subject trained on: no held-out figure exists for this run, only for its recipe.
    const nlohmann::json result = {
        {"training_accuracy", training_scores.clip_accuracy},
        {"training_crop_accuracy", training_scores.crop_accuracy},
        {"training_first_crop_accuracy", training_scores.first_crop_accuracy},
        {"training_clips", training.clips.size()},
        {"classes", effective.classes},
        {"iterations", recognizer.iteration},
        {"heldout", "none: every subject is trained on; scripts/recognizer-folds.sh measures the recipe on "
                    "held-out subjects"}};
    write_text_atomically((std::filesystem::path(options.loop.out_dir) / "training_scores.json").string(),
                          result.dump(2) + "\n");
    std::ostringstream out;
    out << "no subjects held out; accuracy on the " << training.clips.size() << " training clips "
        << training_scores.clip_accuracy;
    return out.str();
  }
  const RecognizerScores scores = score_recognizer(recognizer, held_out, effective.frames);
  const auto& confusion = scores.confusion;
  nlohmann::json per_class = nlohmann::json::object(), rows = nlohmann::json::array();
  const auto& names = dataset.class_names;
  for (int64_t c = 0; c < confusion.size(0); ++c) {
    const int64_t clips_of_class = confusion[c].sum().item<int64_t>();
    if (clips_of_class > 0) per_class[names.at(c)] = confusion[c][c].item<double>() / clips_of_class;
    auto row = confusion[c].contiguous();
    rows.push_back(std::vector<int64_t>(row.data_ptr<int64_t>(), row.data_ptr<int64_t>() + row.numel()));
  }
  std::vector<std::string> held;
  for (int s : options.holdout_subjects) held.push_back("P" + std::string(s < 10 ? "0" : "") + std::to_string(s));
  nlohmann::json result = {
      {"heldout_accuracy", scores.clip_accuracy},
      {"heldout_crop_accuracy", scores.crop_accuracy},
      {"heldout_first_crop_accuracy", scores.first_crop_accuracy},
      {"training_accuracy", training_scores.clip_accuracy},
      {"heldout_subjects", held},
      {"heldout_clips", held_out.clips.size()},
      {"training_clips", training.clips.size()},
      {"classes", effective.classes},
      {"heldout_accuracy_per_class", per_class},
      {"heldout_confusion_matrix", rows},
      {"iterations", recognizer.iteration},
      {"protocol",
       std::to_string(effective.frames) +
           "-frame crops (padded with the last pose when a clip is shorter), frame 0's root at the origin, as the "
           "evaluator feeds them; a clip's label is the argmax of the mean logits of its crops at starts 5 frames "
           "apart plus the last (heldout_accuracy); heldout_crop_accuracy scores every crop alone, "
           "heldout_first_crop_accuracy only the first " + std::to_string(effective.frames) + " frames"}};
  write_text_atomically((std::filesystem::path(options.loop.out_dir) / "heldout.json").string(), result.dump(2) + "\n");
  std::ostringstream out;
  out << "held-out accuracy " << scores.clip_accuracy << " on " << held_out.clips.size() << " clips of subjects";
  for (const auto& s : held) out << " " << s;
  out << " (single crops " << scores.crop_accuracy << ", first " << effective.frames << " frames "
      << scores.first_crop_accuracy
      << "; training clips " << training_scores.clip_accuracy << ")";
  return out.str();
}

}  // namespace posegen
