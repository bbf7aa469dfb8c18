// Owns the evaluation protocol of Action2Motion's final_evaluation: real and
// generated motion sets, classifier features, the metrics over replications
// (mean and 95% interval), and the JSON and table of a result.
#pragma once
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "data/dataset.h"
#include "evaluation/classifier.h"
#include "models/checkpoint.h"
#include "models/sampling.h"

namespace posegen {

// How the real and the scored sets are drawn, so that FID compares like with like.
enum class EvaluationProtocol {
  // The default: 3000 real crops (clips drawn with replacement) per replication, and generated
  // motion i takes real crop i's label and body; with --motions, one real crop per given label.
  matched,
  // Action2Motion's paper: generated labels uniform over the classes against real crops in the
  // data set's skewed mix. Kept only to reproduce numbers in that paper's style.
  a2m_uniform,
  // ACTOR's: every clip once per replication, a random 60-frame window, generated motions with
  // exactly those labels.
  actor
};
EvaluationProtocol parse_protocol(const std::string& name);  // matched | a2m-uniform | actor
std::string protocol_name(EvaluationProtocol protocol);

// How the real and scored sets are drawn and scored: everything but where the inputs come from.
struct EvaluationConfig {
  EvaluationProtocol protocol = EvaluationProtocol::matched;
  bool recenter_motions = false;  // given motions: move frame 0's root to the origin before scoring
  int samples = 3000;
  int replications = 20;
  int frames = 0;  // per crop and generated motion; 0: given motions' length, else the dataset's crop length (HumanAct12's 60)
  uint64_t seed = 0;
  InitialHidden initial_hidden = InitialHidden::randn;
  bool mean_bone_lengths = false;  // generated FK: dataset mean instead of a real clip's first frame
  SamplingControls sampling;  // how a model is sampled (models/sampling.h); the defaults: as trained
};

// What is scored and in which features, loaded and checked against each other.
struct EvaluationInputs {
  MotionDataset real;  // the real motions
  // The features every metric is measured in: Action2Motion's classifier, or without one the
  // recognizer's. With both, the recognizer adds fid_gcn and accuracy_gcn.
  std::optional<ActionClassifier> classifier;
  std::optional<TrainedRecognizer> recognizer;
  // What is scored: a generator's samples, given motions, or neither (real against real).
  std::optional<TrainedGenerator> generator;
  torch::Tensor motions;  // (N, T, J, 3) float32 metres, when motions are given
  torch::Tensor labels;   // (N,) int64 in 0..C-1
  // For the result: "model DIR", "motions FILE" or "real", and where the feature networks came from.
  std::string source, classifier_name, recognizer_name;
};

// Where the inputs come from: the paths `posegen evaluate` and the Python module take.
struct EvaluationSources {
  // Exactly one: a model, a motions file, or real-vs-real.
  std::string model_dir;
  std::string motions, labels;
  // Or the motions and labels in memory (the Python module): then `motions` and `labels` only name
  // them in messages. Joints in any shape a motions file may have, labels (N,) integers.
  torch::Tensor motions_array, labels_array;
  bool real = false;
  std::string data_dir;          // HumanAct12, or ...
  std::string dataset_manifest;  // ... any dataset's manifest (data/dataset.h)
  std::string classifier;        // Action2Motion's; without it, the recognizer's features score everything
  std::string recognizer_dir;    // optional beside a classifier: adds fid_gcn and accuracy_gcn (the paper's metric)
  torch::Device device = torch::kCPU;  // the generator's
};
// Loads what `sources` names; a missing, malformed or disagreeing input (classes, joints,
// labels) is an error naming its file.
EvaluationInputs load_evaluation_inputs(const EvaluationSources& sources);

struct MetricSummary {
  std::vector<double> values;  // one per replication
  double mean = 0, ci95 = 0;   // ci95 = 1.96 * std / sqrt(n)
};
MetricSummary summarise(const std::vector<double>& values);

struct EvaluationResult {
  std::string source;  // "model RUN", "motions FILE", "real"
  // fid, accuracy, diversity, multimodality, first_frame_diversity (+ fid_gcn, accuracy_gcn)
  std::map<std::string, MetricSummary> metrics;
  // Per class, in label order: accuracy, first_frame_diversity, and fid (+ fid_gcn) between the
  // two sets' members of that class. A class's FID rests on its few hundred members, so it is
  // biased upward against the whole-set FID; compare it across rows of the same protocol and samples.
  std::vector<std::map<std::string, MetricSummary>> per_class;
  std::vector<std::string> class_names;  // the data set's, in label order
  torch::Tensor confusion;        // (C, C) counts summed over replications
  torch::Tensor predictions;      // (N,) predicted labels of the last replication
  torch::Tensor real_class_counts, scored_class_counts;  // (C,) int64, the last replication's two sets
  nlohmann::json settings;
  double seconds = 0;
};

// The metrics over config.replications (the recognizer's feature cache and the generator's
// state are why the inputs are not const).
EvaluationResult evaluate(EvaluationInputs& inputs, const EvaluationConfig& config);
// load_evaluation_inputs, then evaluate.
EvaluationResult evaluate(const EvaluationSources& sources, const EvaluationConfig& config);
nlohmann::json to_json(const EvaluationResult& result);
// The table `posegen evaluate` prints.
std::string format_table(const EvaluationResult& result);

}  // namespace posegen
