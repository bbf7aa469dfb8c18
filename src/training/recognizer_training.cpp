#include "training/recognizer_training.h"

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "output/render.h"
#include "skeleton/kinematics.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {
namespace {

class RecognizerTrainingTask : public TrainingTask {
 public:
  RecognizerTrainingTask(const RecognizerConfig& config, const RecognizerTrainOptions& options,
                         const MotionDataset& training)
      : config_(config), options_(options), training_(training), device_(parse_device(options.device)),
        sampler_(training, options.frames, options.seed),
        augmentation_(at::detail::createCPUGenerator(options.seed + 1)) {
    const auto up = infer_up_axis(training.skeleton, training.clips.front().joints);
    up_ = torch::tensor({up[0], up[1], up[2]}, torch::kFloat32);
    torch::manual_seed(options.seed);
    model_ = ActionRecognizer(config_, training.skeleton);
    model_->to(device_);
    model_->train();
    optimizer_ = std::make_unique<torch::optim::Adam>(
        model_->parameters(), torch::optim::AdamOptions(options.learning_rate).weight_decay(1e-4));
  }
  std::string kind() const override { return "recognizer"; }
  std::vector<std::string> loss_names() const override { return {"total", "accuracy"}; }
  std::map<std::string, torch::Tensor> compute_losses() override {
    Batch batch = sampler_.next(options_.batch_size);
    auto labels = batch.labels.to(device_);
    auto out = model_->forward(augment(batch.joints).to(device_));
    auto loss = torch::nn::functional::cross_entropy(out.logits, labels);
    auto accuracy = out.logits.argmax(1).eq(labels).to(torch::kFloat32).mean();
    return {{"total", loss}, {"accuracy", accuracy.detach()}};
  }
  void apply(const torch::Tensor& total) override {
    optimizer_->zero_grad();
    total.backward();
    optimizer_->step();
  }
  nlohmann::json config_json() const override {
    return {{"recognizer", to_json(config_)},
            {"classes", options_.classes},
            {"holdout_subjects", options_.holdout_subjects},
            {"training", {{"batch_size", options_.batch_size}, {"frames", options_.frames},
                          {"learning_rate", options_.learning_rate}, {"seed", options_.seed}}},
            {"skeleton", skeleton_to_json(training_.skeleton)}};
  }
  void check_compatible(const nlohmann::json& saved, const std::string& source) const override {
    if (saved.value("recognizer", nlohmann::json()) != to_json(config_) || saved.value("classes", "") != options_.classes ||
        saved.value("holdout_subjects", std::vector<int>()) != options_.holdout_subjects)
      fail(source, "was trained with another recognizer config, class level or held-out split");
  }
  void save_state(torch::serialize::OutputArchive& archive) override {
    save_module(*model_, archive, "model");
    save_optimizer(*optimizer_, archive);
    write_string(archive, "sampler_state", sampler_.state());
    archive.write("augmentation_state", augmentation_.get_state());
  }
  void load_state(torch::serialize::InputArchive& archive, const std::string& source) override {
    load_module(*model_, archive, "model", source);
    load_optimizer(*optimizer_, archive, source);
    sampler_.set_state(read_string(archive, "sampler_state", source));
    augmentation_.set_state(read_tensor(archive, "augmentation_state", source));
  }

 private:
  // Held-out subjects differ in size and in how they face the camera: train on
  // each crop turned by up to +-45 degrees about the vertical and scaled by 0.85-1.15.
  torch::Tensor augment(const torch::Tensor& joints) {  // (B, T, J, 3)
    const int64_t batch = joints.size(0);
    auto angles = (torch::rand({batch}, augmentation_) * 2 - 1) * (M_PI / 4);
    auto scales = torch::rand({batch, 1, 1, 1}, augmentation_) * 0.3 + 0.85;
    auto rotations = exp_map(angles.unsqueeze(1) * up_);                     // (B, 3, 3)
    return torch::einsum("bij,btkj->btki", {rotations, joints}) * scales;
  }

  RecognizerConfig config_;
  RecognizerTrainOptions options_;
  const MotionDataset& training_;
  torch::Device device_;
  ClipSampler sampler_;
  ActionRecognizer model_{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer_;
  at::Generator augmentation_;
  torch::Tensor up_;
};

LabelLevel parse_level(const std::string& classes) {
  if (classes == "coarse") return LabelLevel::coarse;
  if (classes == "fine") return LabelLevel::fine;
  fail("--classes " + classes, "use coarse or fine");
}

}  // namespace

std::pair<MotionDataset, MotionDataset> split_by_subject(const MotionDataset& dataset, const std::vector<int>& holdout) {
  MotionDataset training, held_out;
  training.skeleton = held_out.skeleton = dataset.skeleton;
  training.level = held_out.level = dataset.level;
  for (const auto& clip : dataset.clips) {
    const bool hold = std::find(holdout.begin(), holdout.end(), clip.info.subject) != holdout.end();
    (hold ? held_out : training).clips.push_back(clip);
  }
  return {training, held_out};
}

ActionRecognizerImpl::Output TrainedRecognizer::run(const torch::Tensor& joints) {
  torch::NoGradGuard no_grad;
  const auto device = model->parameters().front().device();
  std::vector<torch::Tensor> features, logits;
  for (int64_t start = 0; start < joints.size(0); start += 500) {
    auto out = model->forward(joints.narrow(0, start, std::min<int64_t>(500, joints.size(0) - start)).to(torch::kFloat32).to(device));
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
    trained.level = parse_level(header.config.at("classes").get<std::string>());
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

double recognizer_accuracy(TrainedRecognizer& recognizer, const MotionDataset& clips, int frames) {
  std::vector<torch::Tensor> crops;
  std::vector<int64_t> labels;
  for (const auto& clip : clips.clips) {
    crops.push_back(crop_clip(clip.joints, frames, 0).to(torch::kFloat32));
    labels.push_back(clip.label(clips.level));
  }
  auto out = recognizer.run(torch::stack(crops));
  return out.logits.argmax(1).eq(torch::tensor(labels)).to(torch::kFloat64).mean().item<double>();
}

std::string train_recognizer(const RecognizerTrainOptions& options) {
  const LabelLevel level = parse_level(options.classes);
  const MotionDataset dataset = load_humanact12(options.data_dir, level);
  auto [training, held_out] = split_by_subject(dataset, options.holdout_subjects);
  if (training.clips.empty() || held_out.clips.empty())
    fail("--holdout-subjects", "the split leaves no training or no held-out clips");
  RecognizerConfig config;
  config.num_classes = dataset.num_classes();
  {
    RecognizerTrainingTask task(config, options, training);
    run_training(task, options.loop);
  }
  TrainedRecognizer recognizer = load_recognizer(options.loop.out_dir);
  const double accuracy = recognizer_accuracy(recognizer, held_out);
  const double training_accuracy = recognizer_accuracy(recognizer, training);
  std::vector<std::string> held;
  for (int s : options.holdout_subjects) held.push_back("P" + std::string(s < 10 ? "0" : "") + std::to_string(s));
  nlohmann::json result = {{"heldout_accuracy", accuracy},
                           {"training_accuracy", training_accuracy},
                           {"heldout_subjects", held},
                           {"heldout_clips", held_out.clips.size()},
                           {"training_clips", training.clips.size()},
                           {"classes", options.classes},
                           {"iterations", recognizer.iteration},
                           {"protocol", "first 60 frames of each clip (padded with the last pose), frame 0's root at the origin"}};
  write_text_atomically((std::filesystem::path(options.loop.out_dir) / "heldout.json").string(), result.dump(2) + "\n");
  std::ostringstream out;
  out << "held-out accuracy " << accuracy << " on " << held_out.clips.size() << " clips of subjects";
  for (const auto& s : held) out << " " << s;
  out << " (training clips: " << training_accuracy << ")";
  return out.str();
}

}  // namespace posegen
