#include "evaluation/evaluate.h"

#include <chrono>
#include <cmath>
#include <iomanip>
#include <random>
#include <sstream>

#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "evaluation/metrics.h"
#include "models/sampling.h"
#include "skeleton/kinematics.h"
#include "training/recognizer_training.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {
namespace {

constexpr int kDiversityPairs = 200;
constexpr int kMultimodalityPairs = 20;

struct MotionSet {
  torch::Tensor joints;  // (N, T, J, 3), frame 0's root at the origin
  torch::Tensor labels;  // (N,)
};

// Action2Motion's real-motion protocol: random clips with replacement, a random crop of each.
MotionSet real_motions(const MotionDataset& dataset, int count, int frames, std::mt19937_64& rng) {
  std::uniform_int_distribution<size_t> pick(0, dataset.clips.size() - 1);
  std::vector<torch::Tensor> crops;
  std::vector<int64_t> labels;
  for (int i = 0; i < count; ++i) {
    const Clip& clip = dataset.clips[pick(rng)];
    const int64_t length = clip.joints.size(0);
    const int64_t start = length > frames ? std::uniform_int_distribution<int64_t>(0, length - frames)(rng) : 0;
    crops.push_back(crop_clip(clip.joints, frames, start).to(torch::kFloat32));
    labels.push_back(clip.label(dataset.level));
  }
  return {torch::stack(crops), torch::tensor(labels, torch::kLong)};
}

MotionSet generated_motions(TrainedGenerator& generator, const MotionDataset& dataset, const EvaluationOptions& options,
                            int replication, std::mt19937_64& rng) {
  const int classes = generator.model_config.num_classes;
  std::uniform_int_distribution<int64_t> pick_label(0, classes - 1);
  std::uniform_int_distribution<size_t> pick_clip(0, dataset.clips.size() - 1);
  std::vector<int64_t> labels(options.samples);
  for (auto& label : labels) label = pick_label(rng);
  torch::Tensor lengths;
  if (!options.mean_bone_lengths) {
    std::vector<torch::Tensor> per_sample;
    for (int i = 0; i < options.samples; ++i)
      per_sample.push_back(bone_lengths(dataset.skeleton, dataset.clips[pick_clip(rng)].joints[0]));
    lengths = torch::stack(per_sample).unsqueeze(1).to(torch::kFloat32);  // (N, 1, J): broadcast over frames
  }
  auto label_tensor = torch::tensor(labels, torch::kLong);
  std::vector<torch::Tensor> chunks;
  const int chunk = 1000;  // bounds memory for large sample counts
  for (int start = 0; start < options.samples; start += chunk) {
    const int count = std::min(chunk, options.samples - start);
    const uint64_t seed = options.seed * 1000003ull + replication * 1009ull + start;
    chunks.push_back(sample_joints(generator, label_tensor.narrow(0, start, count), options.frames, seed,
                                   lengths.defined() ? lengths.narrow(0, start, count) : torch::Tensor()));
  }
  return {torch::cat(chunks), label_tensor};
}

struct Classified {
  torch::Tensor features, predictions;
};

Classified classify(const ActionClassifier& classifier, const torch::Tensor& joints, InitialHidden h0,
                    at::Generator& generator) {
  auto flat = joints.flatten(2);  // (N, T, 72)
  std::vector<torch::Tensor> features, predictions;
  for (int64_t start = 0; start < flat.size(0); start += 1000) {
    auto out = classifier.run(flat.narrow(0, start, std::min<int64_t>(1000, flat.size(0) - start)), h0, generator);
    features.push_back(out.features);
    predictions.push_back(out.logits.argmax(1));
  }
  return {torch::cat(features), torch::cat(predictions)};
}

}  // namespace

MetricSummary summarise(const std::vector<double>& values) {
  MetricSummary summary;
  summary.values = values;
  if (values.empty()) return summary;
  double sum = 0;
  for (double v : values) sum += v;
  summary.mean = sum / values.size();
  if (values.size() > 1) {
    double squares = 0;
    for (double v : values) squares += (v - summary.mean) * (v - summary.mean);
    summary.ci95 = 1.96 * std::sqrt(squares / (values.size() - 1)) / std::sqrt(static_cast<double>(values.size()));
  }
  return summary;
}

EvaluationResult evaluate(const EvaluationOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  const int sources = !options.model_dir.empty() + !options.motions.empty() + options.real;
  if (sources != 1) fail("posegen evaluate", "give exactly one of --model, --motions or --real");
  if (options.samples < 2) fail("--samples", "must be at least 2");
  if (options.replications < 1) fail("--replications", "must be at least 1");
  if (options.data_dir.empty()) fail("posegen evaluate", "--data is required (the real motions)");
  if (options.classifier.empty()) fail("posegen evaluate", "--classifier is required");

  const ActionClassifier classifier = load_action_classifier(options.classifier);
  const LabelLevel level = classifier.num_classes == static_cast<int>(fine_action_names().size()) ? LabelLevel::fine
                                                                                                     : LabelLevel::coarse;
  if (classifier.num_classes != static_cast<int>(action_names(level).size()))
    fail(options.classifier, "has " + std::to_string(classifier.num_classes) + " classes; HumanAct12 has 12 or 34");
  const MotionDataset dataset = load_humanact12(options.data_dir, level);
  const int classes = classifier.num_classes;

  EvaluationResult result;
  std::optional<TrainedGenerator> generator;
  MotionSet given;
  if (!options.model_dir.empty()) {
    generator = load_generator(options.model_dir, parse_device(options.device));
    if (generator->model_config.num_classes != classes)
      fail(options.model_dir, "model has " + std::to_string(generator->model_config.num_classes) +
                                  " classes, the classifier " + std::to_string(classes));
    result.source = "model " + options.model_dir;
  } else if (!options.motions.empty()) {
    if (options.labels.empty()) fail("--motions " + options.motions, "needs --labels");
    given.joints = read_motion_array(options.motions, dataset.skeleton).values.to(torch::kFloat32);
    given.labels = read_npy(options.labels);
    if (given.labels.scalar_type() != torch::kInt64 && given.labels.scalar_type() != torch::kInt32)
      fail(options.labels, "labels must be integers");
    given.labels = given.labels.to(torch::kLong).flatten();
    if (given.labels.size(0) != given.joints.size(0))
      fail(options.labels, std::to_string(given.labels.size(0)) + " labels for " + std::to_string(given.joints.size(0)) +
                               " motions");
    if (given.labels.min().item<int64_t>() < 0 || given.labels.max().item<int64_t>() >= classes)
      fail(options.labels, "labels must lie in 0.." + std::to_string(classes - 1));
    // The classifier expects frame 0's root at the origin.
    given.joints = given.joints - given.joints.select(1, 0).select(1, 0).unsqueeze(1).unsqueeze(1);
    result.source = "motions " + options.motions;
  } else {
    result.source = "real";
  }

  std::optional<TrainedRecognizer> recognizer;
  if (!options.recognizer_dir.empty()) {
    recognizer = load_recognizer(options.recognizer_dir);
    if (recognizer->config.num_classes != classes)
      fail(options.recognizer_dir, "recognizer has " + std::to_string(recognizer->config.num_classes) +
                                       " classes, the classifier " + std::to_string(classes));
  }

  std::mt19937_64 rng(options.seed);
  auto classifier_rng = at::detail::createCPUGenerator(options.seed + 7);
  std::map<std::string, std::vector<double>> values;
  std::vector<std::vector<double>> d_per_class(classes), accuracy_per_class(classes);
  result.confusion = torch::zeros({classes, classes}, torch::kLong);
  for (int replication = 0; replication < options.replications; ++replication) {
    const MotionSet reference = real_motions(dataset, options.samples, options.frames, rng);
    MotionSet candidate = generator ? generated_motions(*generator, dataset, options, replication, rng)
                          : options.real ? real_motions(dataset, options.samples, options.frames, rng)
                                         : given;
    const Classified real_out = classify(classifier, reference.joints, options.initial_hidden, classifier_rng);
    const Classified out = classify(classifier, candidate.joints, options.initial_hidden, classifier_rng);
    values["fid"].push_back(fid(real_out.features, out.features));
    values["accuracy"].push_back(out.predictions.eq(candidate.labels).to(torch::kFloat64).mean().item<double>());
    values["diversity"].push_back(diversity(out.features, kDiversityPairs, rng));
    values["multimodality"].push_back(multimodality(out.features, candidate.labels, classes, kMultimodalityPairs, rng));
    auto first_frames = candidate.joints.select(1, 0);  // (N, J, 3)
    values["first_frame_diversity"].push_back(first_frame_diversity(first_frames));
    for (int c = 0; c < classes; ++c) {
      auto members = candidate.labels.eq(c).nonzero().flatten();
      if (members.numel() >= 2) d_per_class[c].push_back(first_frame_diversity(first_frames.index_select(0, members)));
      if (members.numel() >= 1)
        accuracy_per_class[c].push_back(
            out.predictions.index_select(0, members).eq(c).to(torch::kFloat64).mean().item<double>());
    }
    if (recognizer) {
      // The paper's distance: d^2 between Gaussians fitted to the recognizer's features.
      const auto real_gcn = recognizer->run(reference.joints), candidate_gcn = recognizer->run(candidate.joints);
      values["fid_gcn"].push_back(fid(real_gcn.features, candidate_gcn.features));
      values["accuracy_gcn"].push_back(
          candidate_gcn.logits.argmax(1).eq(candidate.labels).to(torch::kFloat64).mean().item<double>());
    }
    result.confusion += confusion_matrix(candidate.labels, out.predictions, classes);
    result.predictions = out.predictions;
  }
  for (const auto& [name, list] : values) result.metrics[name] = summarise(list);
  for (int c = 0; c < classes; ++c) {
    result.first_frame_diversity_per_class.push_back(summarise(d_per_class[c]));
    result.accuracy_per_class.push_back(summarise(accuracy_per_class[c]));
  }
  result.settings = {{"samples", generator || options.real ? options.samples : given.joints.size(0)},
                     {"real_samples", options.samples},
                     {"replications", options.replications},
                     {"frames", options.frames},
                     {"seed", options.seed},
                     {"h0", options.initial_hidden == InitialHidden::randn ? "randn" : "zero"},
                     {"bone_lengths", options.mean_bone_lengths ? "dataset mean" : "first frame of a random real clip"},
                     {"classifier", options.classifier},
                     {"classes", classes},
                     {"interval", "mean +- 1.96 * std / sqrt(replications) (ACTOR reports 1.96 * variance instead)"}};
  if (generator) result.settings["model_iteration"] = generator->iteration;
  if (recognizer) result.settings["recognizer"] = options.recognizer_dir;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

nlohmann::json to_json(const EvaluationResult& result) {
  nlohmann::json json;
  json["source"] = result.source;
  json["settings"] = result.settings;
  auto summary_json = [](const MetricSummary& s) { return nlohmann::json{{"mean", s.mean}, {"ci95", s.ci95}, {"values", s.values}}; };
  for (const auto& [name, summary] : result.metrics) json["metrics"][name] = summary_json(summary);
  const auto& names = action_names(result.confusion.size(0) == 12 ? LabelLevel::coarse : LabelLevel::fine);
  for (size_t c = 0; c < result.accuracy_per_class.size(); ++c) {
    json["per_class"][names[c]] = {{"accuracy", summary_json(result.accuracy_per_class[c])},
                                   {"first_frame_diversity", summary_json(result.first_frame_diversity_per_class[c])}};
  }
  std::vector<std::vector<int64_t>> rows;
  for (int64_t r = 0; r < result.confusion.size(0); ++r) {
    auto row = result.confusion[r].contiguous();
    rows.emplace_back(row.data_ptr<int64_t>(), row.data_ptr<int64_t>() + row.numel());
  }
  json["confusion_matrix"] = rows;
  json["seconds"] = result.seconds;
  return json;
}

std::string format_table(const EvaluationResult& result) {
  std::ostringstream out;
  out << "source: " << result.source << "\n";
  out << "protocol: " << result.settings["samples"] << " motions x " << result.settings["replications"].get<int>()
      << " replications, " << result.settings["frames"].get<int>() << " frames, h0 "
      << result.settings["h0"].get<std::string>() << ", seed " << result.settings["seed"] << "\n";
  out << "interval: mean +- 1.96*std/sqrt(n) over replications (ACTOR reports 1.96*variance)\n";
  out << std::fixed;
  for (const char* name : {"fid", "accuracy", "diversity", "multimodality", "first_frame_diversity", "fid_gcn", "accuracy_gcn"}) {
    if (!result.metrics.count(name)) continue;
    const auto& s = result.metrics.at(name);
    out << "  " << std::left << std::setw(22) << name << std::right << std::setprecision(4) << std::setw(10) << s.mean
        << " +- " << std::setprecision(4) << s.ci95 << "\n";
  }
  const auto& names = action_names(result.confusion.size(0) == 12 ? LabelLevel::coarse : LabelLevel::fine);
  out << "per class: accuracy, first-frame diversity\n";
  for (size_t c = 0; c < names.size(); ++c)
    out << "  " << std::left << std::setw(36) << names[c] << std::right << std::setprecision(3) << std::setw(7)
        << result.accuracy_per_class[c].mean << std::setprecision(4) << std::setw(10)
        << result.first_frame_diversity_per_class[c].mean << "\n";
  out << std::setprecision(1) << "evaluated in " << result.seconds << " s\n";
  return out.str();
}

std::string run_evaluation(const EvaluationOptions& options) {
  const EvaluationResult result = evaluate(options);
  if (!options.json_output.empty()) write_text_atomically(options.json_output, to_json(result).dump(2) + "\n");
  if (!options.predictions_output.empty()) write_npy(options.predictions_output, result.predictions);
  return format_table(result);
}

}  // namespace posegen
