#include "evaluation/evaluate.h"

#include <chrono>
#include <cmath>
#include <iomanip>
#include <map>
#include <random>
#include <sstream>

#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "evaluation/metrics.h"
#include "models/checkpoint.h"
#include "models/sampling.h"
#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "util/error.h"
#include "util/files.h"
#include "util/threads.h"

namespace posegen {
namespace {

constexpr int kDiversityPairs = 200;
constexpr int kMultimodalityPairs = 20;

struct MotionSet {
  torch::Tensor joints;         // (N, T, J, 3), frame 0's root at the origin for real crops
  torch::Tensor labels;         // (N,)
  std::vector<size_t> clips;    // real crops only: the clip each crop was cut from
  std::vector<int64_t> starts;  // real crops only: the crop's first frame in its clip
};

MotionSet crops_of(const MotionDataset& dataset, const std::vector<size_t>& clips, const std::vector<int64_t>& starts,
                   int frames) {
  std::vector<torch::Tensor> crops;
  std::vector<int64_t> labels;
  for (size_t i = 0; i < clips.size(); ++i) {
    const Clip& clip = dataset.clips[clips[i]];
    crops.push_back(crop_clip(clip.joints, frames, starts[i]).to(torch::kFloat32));
    labels.push_back(clip.label);
  }
  return {torch::stack(crops), torch::tensor(labels, torch::kLong), clips, starts};
}

// A uniform crop start, as Action2Motion draws it (any start that fits; 0 for a short clip).
int64_t a2m_crop_start(const Clip& clip, int frames, std::mt19937_64& rng) {
  const int64_t length = clip.joints.size(0);
  return length > frames ? std::uniform_int_distribution<int64_t>(0, length - frames)(rng) : 0;
}

// Action2Motion's real-motion protocol: random clips with replacement (so the dataset's
// class mix), a random crop of each.
MotionSet a2m_real_set(const MotionDataset& dataset, int count, int frames, std::mt19937_64& rng) {
  std::uniform_int_distribution<size_t> pick(0, dataset.clips.size() - 1);
  std::vector<size_t> clips;
  std::vector<int64_t> starts;
  for (int i = 0; i < count; ++i) {
    clips.push_back(pick(rng));
    starts.push_back(a2m_crop_start(dataset.clips[clips.back()], frames, rng));
  }
  return crops_of(dataset, clips, starts, frames);
}

// One random crop per wanted label, from a clip of that class drawn with replacement:
// a real set whose class mix is exactly `labels`'.
MotionSet class_matched_real_set(const MotionDataset& dataset, const torch::Tensor& labels, int frames,
                                 std::mt19937_64& rng) {
  std::vector<std::vector<size_t>> by_class(dataset.num_classes());
  for (size_t i = 0; i < dataset.clips.size(); ++i) by_class[dataset.clips[i].label].push_back(i);
  const auto wanted = labels.to(torch::kLong).contiguous();
  const auto label_of = wanted.accessor<int64_t, 1>();
  std::vector<size_t> clips;
  std::vector<int64_t> starts;
  for (int64_t i = 0; i < wanted.size(0); ++i) {
    const auto& members = by_class[label_of[i]];
    if (members.empty())
      fail("evaluation", "the data set has no clip of class " + dataset.class_names[label_of[i]]);
    clips.push_back(members[std::uniform_int_distribution<size_t>(0, members.size() - 1)(rng)]);
    starts.push_back(a2m_crop_start(dataset.clips[clips.back()], frames, rng));
  }
  return crops_of(dataset, clips, starts, frames);
}

// ACTOR's real set: every clip once, a window of `frames` consecutive frames (a short clip
// padded with its last pose). ACTOR draws the start with random.randint(0, max(0, T - frames - 1)),
// so a clip longer than the window never yields its last possible start; that is kept.
MotionSet actor_real_set(const MotionDataset& dataset, int frames, std::mt19937_64& rng) {
  std::vector<size_t> clips(dataset.clips.size());
  std::vector<int64_t> starts;
  for (size_t i = 0; i < clips.size(); ++i) {
    clips[i] = i;
    const int64_t last_start = std::max<int64_t>(0, dataset.clips[i].joints.size(0) - frames - 1);
    starts.push_back(std::uniform_int_distribution<int64_t>(0, last_start)(rng));
  }
  return crops_of(dataset, clips, starts, frames);
}

// The real set a replication scores against, and for --real the second, independent real set.
MotionSet draw_real_set(const MotionDataset& dataset, const EvaluationConfig& config, int count,
                        std::mt19937_64& rng) {
  return config.protocol == EvaluationProtocol::actor ? actor_real_set(dataset, config.frames, rng)
                                                      : a2m_real_set(dataset, count, config.frames, rng);
}

// Generated motions with the given labels. Bone lengths: the dataset mean (--mean-bones), the
// first frame of the paired real crop's clip (`body_clips`, so both sets have the same bodies),
// or, where there is no pairing (a2m-uniform), the first frame of a random real clip.
MotionSet generated_motions(TrainedGenerator& generator, const MotionDataset& dataset, const EvaluationConfig& config,
                            int replication, const torch::Tensor& label_tensor, const std::vector<size_t>& body_clips,
                            std::mt19937_64& rng) {
  const int count = static_cast<int>(label_tensor.size(0));
  torch::Tensor lengths;
  if (!config.mean_bone_lengths) {
    std::uniform_int_distribution<size_t> pick_clip(0, dataset.clips.size() - 1);
    std::vector<torch::Tensor> per_sample;
    for (int i = 0; i < count; ++i) {
      const size_t clip = body_clips.empty() ? pick_clip(rng) : body_clips[i];
      per_sample.push_back(bone_lengths(dataset.skeleton, dataset.clips[clip].joints[0]));
    }
    lengths = torch::stack(per_sample).unsqueeze(1).to(torch::kFloat32);  // (N, 1, J): broadcast over frames
  }
  std::vector<torch::Tensor> chunks;
  const int chunk = 1000;  // bounds memory for large sample counts
  for (int start = 0; start < count; start += chunk) {
    const int size = std::min(chunk, count - start);
    const uint64_t seed = config.seed * 1000003ull + replication * 1009ull + start;
    chunks.push_back(sample_joints(generator, label_tensor.narrow(0, start, size), config.frames, seed,
                                   lengths.defined() ? lengths.narrow(0, start, size) : torch::Tensor(),
                                   config.sampling));
  }
  return {torch::cat(chunks), label_tensor, {}, {}};
}

// Action2Motion's paper draws generated labels uniformly, whatever the real set's class mix.
torch::Tensor uniform_labels(int classes, int count, std::mt19937_64& rng) {
  std::uniform_int_distribution<int64_t> pick_label(0, classes - 1);
  std::vector<int64_t> labels(count);
  for (auto& label : labels) label = pick_label(rng);
  return torch::tensor(labels, torch::kLong);
}

// The recognizer's outputs for motion sets. Its forward pass is deterministic and real crops
// repeat across replications (a clip shorter than the window has a single crop, and 595 of
// HumanAct12's 1191 are), so each distinct real crop (clip, start) is run once and reused; this
// is most of what fid_gcn costs.
class RecognizerFeatures {
 public:
  explicit RecognizerFeatures(TrainedRecognizer& recognizer) : recognizer_(recognizer) {}

  ActionRecognizerImpl::Output run(const MotionSet& set) {
    if (set.clips.empty()) return recognizer_.run(set.joints);
    std::vector<int64_t> rows, new_crops;
    for (size_t i = 0; i < set.clips.size(); ++i) {
      const auto [found, inserted] = row_of_.try_emplace({set.clips[i], set.starts[i]}, stored_ + new_crops.size());
      if (inserted) new_crops.push_back(static_cast<int64_t>(i));
      rows.push_back(found->second);
    }
    if (!new_crops.empty()) {
      const auto out = recognizer_.run(set.joints.index_select(0, torch::tensor(new_crops)));
      features_ = features_.defined() ? torch::cat({features_, out.features}) : out.features;
      logits_ = logits_.defined() ? torch::cat({logits_, out.logits}) : out.logits;
      stored_ += static_cast<int64_t>(new_crops.size());
    }
    const auto index = torch::tensor(rows);
    return {features_.index_select(0, index), logits_.index_select(0, index)};
  }

 private:
  TrainedRecognizer& recognizer_;
  std::map<std::pair<size_t, int64_t>, int64_t> row_of_;  // (clip, start) -> row of features_
  torch::Tensor features_, logits_;                       // (distinct crops so far, F) and (.., C)
  int64_t stored_ = 0;
};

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

EvaluationProtocol parse_protocol(const std::string& name) {
  if (name == "matched") return EvaluationProtocol::matched;
  if (name == "a2m-uniform") return EvaluationProtocol::a2m_uniform;
  if (name == "actor") return EvaluationProtocol::actor;
  fail("--protocol " + name, "unknown evaluation protocol (use matched, a2m-uniform or actor)");
}

std::string protocol_name(EvaluationProtocol protocol) {
  switch (protocol) {
    case EvaluationProtocol::matched: return "matched";
    case EvaluationProtocol::a2m_uniform: return "a2m-uniform";
    case EvaluationProtocol::actor: return "actor";
  }
  return "matched";
}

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

EvaluationInputs load_evaluation_inputs(const EvaluationSources& sources) {
  const int given = !sources.model_dir.empty() + !sources.motions.empty() + sources.real;
  if (given != 1) fail("posegen evaluate", "give exactly one of --model, --motions or --real");
  if (sources.data_dir.empty() && sources.dataset_manifest.empty())
    fail("posegen evaluate", "--data is required (the real motions: a HumanAct12 folder, or --dataset MANIFEST)");
  if (sources.classifier.empty() && sources.recognizer_dir.empty())
    fail("posegen evaluate", "--classifier (Action2Motion's, HumanAct12) or --recognizer (one trained on the data) is required");

  EvaluationInputs inputs;
  LabelLevel level = LabelLevel::coarse;
  if (!sources.classifier.empty()) {
    inputs.classifier = load_action_classifier(sources.classifier);
    inputs.classifier_name = sources.classifier;
    level = inputs.classifier->num_classes == static_cast<int>(fine_action_names().size()) ? LabelLevel::fine
                                                                                            : LabelLevel::coarse;
  }
  inputs.real = load_dataset_from(sources.data_dir, sources.dataset_manifest, level);
  const MotionDataset& dataset = inputs.real;
  const int classes = dataset.num_classes();
  if (inputs.classifier && inputs.classifier->num_classes != classes)
    fail(sources.classifier, "has " + std::to_string(inputs.classifier->num_classes) + " classes; the data set " +
                                 std::to_string(classes));

  if (!sources.model_dir.empty()) {
    inputs.generator = load_generator(sources.model_dir, sources.device);
    if (inputs.generator->model_config.num_classes != classes)
      fail(sources.model_dir, "model has " + std::to_string(inputs.generator->model_config.num_classes) +
                                  " classes, the data set " + std::to_string(classes));
    if (inputs.generator->skeleton.num_joints() != dataset.skeleton.num_joints())
      fail(sources.model_dir, "model has " + std::to_string(inputs.generator->skeleton.num_joints()) +
                                  " joints, the data set's skeleton " + std::to_string(dataset.skeleton.num_joints()));
    inputs.source = "model " + sources.model_dir;
  } else if (!sources.motions.empty()) {
    if (sources.labels.empty()) fail("--motions " + sources.motions, "needs --labels");
    const torch::Tensor joints = sources.motions_array.defined() ? sources.motions_array : read_npy(sources.motions);
    inputs.motions = motion_array_from_tensor(joints, sources.motions, dataset.skeleton).values.to(torch::kFloat32);
    if (inputs.motions.size(0) == 0) fail(sources.motions, "has no motions");
    torch::Tensor labels = sources.labels_array.defined() ? sources.labels_array : read_npy(sources.labels);
    if (labels.scalar_type() != torch::kInt64 && labels.scalar_type() != torch::kInt32)
      fail(sources.labels, "labels must be integers");
    inputs.labels = labels.to(torch::kLong).flatten();
    if (inputs.labels.size(0) != inputs.motions.size(0))
      fail(sources.labels, std::to_string(inputs.labels.size(0)) + " labels for " +
                               std::to_string(inputs.motions.size(0)) + " motions");
    if (inputs.labels.min().item<int64_t>() < 0 || inputs.labels.max().item<int64_t>() >= classes)
      fail(sources.labels, "labels must lie in 0.." + std::to_string(classes - 1));
    if (!torch::isfinite(inputs.motions).all().item<bool>()) fail(sources.motions, "contains NaN or Inf");
    // The classifier reads metres. Joints in centimetres or millimetres (as many mocap and BVH
    // exports are) would otherwise be scored as nonsense without a word.
    const double bone = bone_lengths(dataset.skeleton, inputs.motions.select(1, 0)).mean().item<double>();
    const double real_bone = dataset.mean_bone_lengths().mean().item<double>();
    if (bone > 20 * real_bone) {
      std::ostringstream problem;
      problem << "bones average " << bone << " at frame 0 against the data set's " << real_bone
              << " m: joints must be in metres (from centimetres, divide by 100; millimetres, by 1000)";
      fail(sources.motions, problem.str());
    }
    // The classifier reads HumanAct12's camera axes, y down. Motions from a y-up or z-up tool would
    // be scored upside down or lying down, also without a word. Every real clip's spine is within
    // 52 degrees of -y (cos >= 0.615); a set whose spines point every which way (an untrained
    // model's) tells nothing about its axes and is scored as given.
    const SpineDirection spine = spine_direction(dataset.skeleton, inputs.motions);
    const double spine_norm = std::sqrt(spine.mean[0] * spine.mean[0] + spine.mean[1] * spine.mean[1] +
                                        spine.mean[2] * spine.mean[2]);
    if (spine_norm > 0.5 * spine.mean_length && -spine.mean[1] < 0.5 * spine_norm) {
      std::ostringstream problem;
      problem << std::setprecision(3) << "the root-to-head direction averages (" << spine.mean[0] << ", " << spine.mean[1]
              << ", " << spine.mean[2] << "): joints must be in HumanAct12's camera axes, y down (from y up, negate y "
              << "and z; a BVH file: posegen convert FILE.bvh --bvh-up-axis AXIS --to joints)";
      fail(sources.motions, problem.str());
    }
    inputs.source = "motions " + sources.motions;
  } else {
    inputs.source = "real";
  }

  if (!sources.recognizer_dir.empty()) {
    inputs.recognizer = load_recognizer(sources.recognizer_dir);
    inputs.recognizer_name = sources.recognizer_dir;
    if (inputs.recognizer->config.num_classes != classes)
      fail(sources.recognizer_dir, "recognizer has " + std::to_string(inputs.recognizer->config.num_classes) +
                                       " classes, the data set " + std::to_string(classes));
    if (inputs.recognizer->skeleton.num_joints() != dataset.skeleton.num_joints())
      fail(sources.recognizer_dir, "recognizer has " + std::to_string(inputs.recognizer->skeleton.num_joints()) +
                                       " joints, the data set's skeleton " + std::to_string(dataset.skeleton.num_joints()));
  }
  return inputs;
}

EvaluationResult evaluate(const EvaluationSources& sources, const EvaluationConfig& config) {
  EvaluationInputs inputs = load_evaluation_inputs(sources);
  return evaluate(inputs, config);
}

EvaluationResult evaluate(EvaluationInputs& inputs, const EvaluationConfig& requested) {
  const auto started = std::chrono::steady_clock::now();
  EvaluationConfig config = requested;
  if (config.frames < 0) fail("--frames " + std::to_string(config.frames), "must be at least 2");
  if (inputs.motions.defined()) {
    // The classifier's GRU runs over every frame, so given motions and real crops of different
    // lengths would be scored unlike with like: the crops take the motions' length.
    const int motion_frames = static_cast<int>(inputs.motions.size(1));
    if (motion_frames < 2)
      fail(inputs.source, "have " + std::to_string(motion_frames) + " frame each; scoring needs motions of at least 2 frames");
    if (config.frames == 0) config.frames = motion_frames;
    if (config.frames != motion_frames)
      fail("--frames " + std::to_string(config.frames), inputs.source + " are " + std::to_string(motion_frames) +
                                                            " frames long, and the real crops must match (leave --frames out)");
  }
  if (config.frames == 0) config.frames = inputs.real.crop_length;
  if (config.frames < 2) fail("--frames " + std::to_string(config.frames), "must be at least 2");
  if (config.samples < 2) fail("--samples", "must be at least 2");
  if (config.replications < 1) fail("--replications", "must be at least 1");
  if (!inputs.classifier && !inputs.recognizer) fail("evaluation", "needs a classifier or a recognizer for its features");
  check_sampling_controls(config.sampling, inputs.generator ? &*inputs.generator : nullptr);
  if (!config.sampling.change_nothing() && !inputs.generator)
    fail(config.sampling.guidance.value_or(1.0) != 1.0 ? "--guidance" : "--temperature",
         "changes how a model is sampled; it does not apply to given or real motions");
  const MotionDataset& dataset = inputs.real;
  const int classes = dataset.num_classes();
  const std::optional<ActionClassifier>& classifier = inputs.classifier;
  std::optional<TrainedGenerator>& generator = inputs.generator;
  std::optional<TrainedRecognizer>& recognizer = inputs.recognizer;
  const bool motions_given = inputs.motions.defined();
  MotionSet given;
  if (motions_given) {
    given.joints = inputs.motions;
    given.labels = inputs.labels;
    // Scored as given, as Action2Motion's evaluator scores generated motions; the classifier was
    // trained with frame 0's root at the origin, so --recenter moves it there first.
    if (config.recenter_motions)
      given.joints = given.joints - given.joints.select(1, 0).select(1, 0).unsqueeze(1).unsqueeze(1);
  }
  EvaluationResult result;
  result.source = inputs.source;
  result.class_names = dataset.class_names;
  std::optional<RecognizerFeatures> recognizer_features;
  if (recognizer) recognizer_features.emplace(*recognizer);

  std::mt19937_64 rng(config.seed);
  auto classifier_rng = at::detail::createCPUGenerator(config.seed + 7);
  std::map<std::string, std::vector<double>> values;
  std::vector<std::map<std::string, std::vector<double>>> values_per_class(classes);
  result.confusion = torch::zeros({classes, classes}, torch::kLong);
  const bool actor = config.protocol == EvaluationProtocol::actor;
  for (int replication = 0; replication < config.replications; ++replication) {
    MotionSet reference, candidate;
    if (motions_given && config.protocol == EvaluationProtocol::matched) {
      reference = class_matched_real_set(dataset, given.labels, config.frames, rng);
    } else {
      reference = draw_real_set(dataset, config, config.samples, rng);
    }
    if (generator) {
      // a2m-uniform draws labels (and bodies) independently of the real set; matched and
      // actor give generated motion i real crop i's label and body.
      const bool uniform = config.protocol == EvaluationProtocol::a2m_uniform;
      const torch::Tensor labels = uniform ? uniform_labels(classes, config.samples, rng) : reference.labels;
      candidate = generated_motions(*generator, dataset, config, replication, labels,
                                    uniform ? std::vector<size_t>() : reference.clips, rng);
    } else if (!motions_given) {  // real against real
      candidate = config.protocol == EvaluationProtocol::matched
                      ? class_matched_real_set(dataset, reference.labels, config.frames, rng)
                      : draw_real_set(dataset, config, config.samples, rng);
    } else {
      candidate = given;
    }
    result.real_class_counts = torch::bincount(reference.labels, {}, classes);
    result.scored_class_counts = torch::bincount(candidate.labels, {}, classes);
    const auto features_of = [&](const MotionSet& set) {
      if (classifier) return classify(*classifier, set.joints, config.initial_hidden, classifier_rng);
      const auto recognized = recognizer_features->run(set);
      return Classified{recognized.features, recognized.logits.argmax(1)};
    };
    const Classified real_out = features_of(reference);
    const Classified out = features_of(candidate);
    values["fid"].push_back(fid(real_out.features, out.features));
    values["accuracy"].push_back(out.predictions.eq(candidate.labels).to(torch::kFloat64).mean().item<double>());
    values["diversity"].push_back(diversity(out.features, kDiversityPairs, rng));
    values["multimodality"].push_back(multimodality(out.features, candidate.labels, classes, kMultimodalityPairs, rng));
    // Root-relative, so D measures posture whether or not given motions start at the origin.
    auto first_frames = candidate.joints.select(1, 0) - candidate.joints.select(1, 0).narrow(1, 0, 1);  // (N, J, 3)
    values["first_frame_diversity"].push_back(first_frame_diversity(first_frames));
    // Each class's members in both sets, found once for every per-class figure.
    std::vector<torch::Tensor> real_members(classes), members(classes);
    for (int c = 0; c < classes; ++c) {
      real_members[c] = reference.labels.eq(c).nonzero().flatten();
      members[c] = candidate.labels.eq(c).nonzero().flatten();
    }
    // A class's FID compares the two sets' members of that class; it needs two of each for a covariance.
    const auto add_fid_per_class = [&](const char* name, const torch::Tensor& real_features,
                                       const torch::Tensor& features) {
      for (int c = 0; c < classes; ++c)
        if (real_members[c].numel() >= 2 && members[c].numel() >= 2)
          values_per_class[c][name].push_back(
              fid(real_features.index_select(0, real_members[c]), features.index_select(0, members[c])));
    };
    add_fid_per_class("fid", real_out.features, out.features);
    for (int c = 0; c < classes; ++c) {
      if (members[c].numel() >= 2)
        values_per_class[c]["first_frame_diversity"].push_back(
            first_frame_diversity(first_frames.index_select(0, members[c])));
      if (members[c].numel() >= 1)
        values_per_class[c]["accuracy"].push_back(
            out.predictions.index_select(0, members[c]).eq(c).to(torch::kFloat64).mean().item<double>());
    }
    if (recognizer && classifier) {
      // The paper's distance: d^2 between Gaussians fitted to the recognizer's features.
      const auto real_gcn = recognizer_features->run(reference), candidate_gcn = recognizer_features->run(candidate);
      values["fid_gcn"].push_back(fid(real_gcn.features, candidate_gcn.features));
      values["accuracy_gcn"].push_back(
          candidate_gcn.logits.argmax(1).eq(candidate.labels).to(torch::kFloat64).mean().item<double>());
      add_fid_per_class("fid_gcn", real_gcn.features, candidate_gcn.features);
    }
    result.confusion += confusion_matrix(candidate.labels, out.predictions, classes);
    result.predictions = out.predictions;
  }
  for (const auto& [name, list] : values) result.metrics[name] = summarise(list);
  result.per_class.resize(classes);
  for (int c = 0; c < classes; ++c) {
    for (const char* name : {"accuracy", "first_frame_diversity", "fid"}) values_per_class[c][name];  // present even where a class never occurred
    for (const auto& [name, list] : values_per_class[c]) result.per_class[c][name] = summarise(list);
  }
  const int64_t scored = result.scored_class_counts.sum().item<int64_t>();
  const int64_t real_count = result.real_class_counts.sum().item<int64_t>();
  std::string real_set;
  if (actor)
    real_set = "every clip once (" + std::to_string(real_count) + "), a random " + std::to_string(config.frames) +
               "-frame window of each";
  else if (motions_given && config.protocol == EvaluationProtocol::matched)
    real_set = std::to_string(real_count) + " crops, one per given label (the labels' class mix)";
  else
    real_set = std::to_string(real_count) + " crops of clips drawn with replacement (the data set's class mix)";
  std::string bodies = "given";
  if (generator)
    bodies = config.mean_bone_lengths ? "dataset mean"
             : config.protocol == EvaluationProtocol::a2m_uniform ? "first frame of a random real clip"
                                                                    : "first frame of the paired real crop's clip";
  result.settings = {{"protocol", protocol_name(config.protocol)},
                     {"samples", scored},
                     {"real_samples", real_count},
                     {"real_set", real_set},
                     {"replications", config.replications},
                     {"frames", config.frames},
                     {"seed", config.seed},
                     {"h0", config.initial_hidden == InitialHidden::randn ? "randn" : "zero"},
                     {"bone_lengths", bodies},
                     {"classifier", classifier ? inputs.classifier_name : "none: the recognizer's features"},
                     {"dataset", dataset.name},
                     {"classes", classes},
                     {"interval", "mean +- 1.96 * std / sqrt(replications) (ACTOR reports 1.96 * variance instead)"}};
  if (motions_given) result.settings["recentered"] = config.recenter_motions;
  if (generator) {
    result.settings["model_iteration"] = generator->iteration;
    result.settings["model_variant"] = generator->model_config.variant;
    if (generator->training_seed >= 0) result.settings["model_seed"] = generator->training_seed;
    if (generator->initial_prior_refit_components > 0)
      result.settings["model_initial_prior_refit"] = generator->initial_prior_refit_components;
    if (generator->weights_averaged) result.settings["model_weights"] = "average";
    result.settings["temperature"] = config.sampling.temperature;
    result.settings["initial_temperature"] = config.sampling.initial();
    result.settings["guidance"] = config.sampling.guidance_for(*generator);
  }
  if (recognizer) result.settings["recognizer"] = inputs.recognizer_name;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return result;
}

nlohmann::json to_json(const EvaluationResult& result) {
  nlohmann::json json;
  json["source"] = result.source;
  json["settings"] = result.settings;
  // A class that was never scored has no figure: null, not a 0 that reads as a perfect FID.
  auto summary_json = [](const MetricSummary& s) {
    if (s.values.empty()) return nlohmann::json{{"mean", nullptr}, {"ci95", nullptr}, {"values", nlohmann::json::array()}};
    return nlohmann::json{{"mean", s.mean}, {"ci95", s.ci95}, {"values", s.values}};
  };
  for (const auto& [name, summary] : result.metrics) json["metrics"][name] = summary_json(summary);
  const auto& names = result.class_names;
  for (size_t c = 0; c < result.per_class.size(); ++c)
    for (const auto& [name, summary] : result.per_class[c]) json["per_class"][names[c]][name] = summary_json(summary);
  auto counts = [](const torch::Tensor& tensor) {
    auto contiguous = tensor.to(torch::kLong).contiguous();
    return std::vector<int64_t>(contiguous.data_ptr<int64_t>(), contiguous.data_ptr<int64_t>() + contiguous.numel());
  };
  std::vector<std::vector<int64_t>> rows;
  for (int64_t r = 0; r < result.confusion.size(0); ++r) rows.push_back(counts(result.confusion[r]));
  json["confusion_matrix"] = rows;
  if (result.real_class_counts.defined())
    json["class_counts"] = {{"real", counts(result.real_class_counts)}, {"scored", counts(result.scored_class_counts)},
                            {"replication", "the last"}};
  json["seconds"] = result.seconds;
  return json;
}

std::string format_table(const EvaluationResult& result) {
  std::ostringstream out;
  out << "source: " << result.source << "\n";
  out << "protocol: " << result.settings["protocol"].get<std::string>() << "; real set: "
      << result.settings["real_set"].get<std::string>() << "\n";
  out << "scored: " << result.settings["samples"] << " motions x " << result.settings["replications"].get<int>()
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
  const auto& names = result.class_names;
  out << "per class: accuracy, first-frame diversity, fid (within the class; -: too few of the class scored)\n";
  const auto column = [&](const MetricSummary& summary, int width, int precision) {
    out << std::setw(width);
    if (summary.values.empty())
      out << "-";
    else
      out << std::setprecision(precision) << summary.mean;
  };
  for (size_t c = 0; c < names.size(); ++c) {
    const auto& metrics = result.per_class[c];
    out << "  " << std::left << std::setw(36) << names[c] << std::right;
    column(metrics.at("accuracy"), 7, 3);
    column(metrics.at("first_frame_diversity"), 10, 4);
    column(metrics.at("fid"), 10, 4);
    out << "\n";
  }
  out << std::setprecision(1) << "evaluated in " << result.seconds << " s\n";
  return out.str();
}

}  // namespace posegen
