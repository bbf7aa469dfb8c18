#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>

#include "data/humanact12.h"
#include "data/npy.h"
#include "data/torch_legacy.h"
#include "evaluation/classifier.h"
#include "evaluation/evaluate.h"
#include "evaluation/metrics.h"
#include "test_helpers.h"
#include "util/error.h"

using namespace posegen;

namespace {

std::string classifier_path(const std::string& shared, const std::string& suffix = "") {
  return shared + "/models/action2motion/action_recognition_model_humanact12" + suffix + ".tar";
}

std::string golden(const std::string& name) { return std::string(POSEGEN_TEST_DATA_DIR) + "/" + name; }

// Loads `bytes` as a classifier file and returns the error, or "" if it loaded.
std::string classifier_error(const std::string& bytes, const std::string& name) {
  const std::string path = test::temp_path(name);
  std::ofstream(path, std::ios::binary) << bytes;
  try {
    load_action_classifier(path);
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    return message;
  }
  return "";
}

}  // namespace

TEST(Classifier, MatchesThePyTorchGoldens) {
  POSEGEN_REQUIRE_SHARED(shared);
  auto inputs = read_npy(golden("classifier_golden_inputs.npy"));
  auto rng = at::detail::createCPUGenerator(0);
  for (const auto& [name, suffix] : std::vector<std::pair<std::string, std::string>>{{"coarse", ""}, {"fine", "_fineG"}}) {
    const ActionClassifier classifier = load_action_classifier(classifier_path(shared, suffix));
    EXPECT_EQ(classifier.num_classes, name == "coarse" ? 12 : 34);
    auto out = classifier.run(inputs, InitialHidden::zero, rng);
    auto features = read_npy(golden("classifier_golden_" + name + "_features.npy"));
    auto logits = read_npy(golden("classifier_golden_" + name + "_logits.npy"));
    EXPECT_LT((out.features - features).abs().max().item<double>(), 1e-5) << name;
    EXPECT_LT((out.logits - logits).abs().max().item<double>(), 1e-5) << name;
  }
}

TEST(Classifier, MalformedFilesGetClearErrors) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string good = read_file(classifier_path(shared));
  EXPECT_EQ(classifier_error(good, "good.tar"), "");

  EXPECT_NE(classifier_error(good.substr(0, good.size() / 2), "half.tar").find("truncated"), std::string::npos);
  // Cut inside the pickle: the declared storages cannot fit in what is left.
  EXPECT_NE(classifier_error(good.substr(0, 3000), "header_only.tar").find("impossible for this file"), std::string::npos);
  EXPECT_NE(classifier_error(good.substr(0, 200), "cut_pickle.tar"), "");
  EXPECT_NE(classifier_error(good.substr(0, good.size() - 1), "one_short.tar").find("truncated"), std::string::npos);
  EXPECT_NE(classifier_error(good + "extra", "extra.tar").find("unexpected bytes"), std::string::npos);
  EXPECT_NE(classifier_error("", "empty.tar").find("not a torch.save"), std::string::npos);
  EXPECT_NE(classifier_error("PK\x03\x04zipfile", "zip.tar").find("zip-format"), std::string::npos);

  std::string missing = good;
  const size_t key = missing.find("linear1.weight");
  ASSERT_NE(key, std::string::npos);
  missing[key + 6] = '9';  // "linear9.weight"
  EXPECT_NE(classifier_error(missing, "missing_key.tar").find("missing 'linear1.weight'"), std::string::npos);

  // linear1.weight's size tuple (30, 128) is pickled as BININT1 30, BININT1 128, TUPLE2.
  std::string wrong_shape = good;
  const size_t size_tuple = wrong_shape.find(std::string("K\x1eK\x80\x86", 5), key);
  ASSERT_NE(size_tuple, std::string::npos);
  wrong_shape[size_tuple + 1] = 29;
  EXPECT_NE(classifier_error(wrong_shape, "wrong_shape.tar").find("'linear1.weight' has shape (29, 128)"), std::string::npos);

  std::mt19937 random(3);
  for (int trial = 0; trial < 50; ++trial) {
    std::string garbage = good;
    // Garbage bytes in the pickle part (the first 5000 bytes), and a fully random file.
    for (int i = 0; i < 20; ++i) garbage[random() % 5000] = static_cast<char>(random());
    classifier_error(garbage, "garbage.tar");  // must not crash; error or load are both fine
  }
  std::string noise(4096, '\0');
  for (auto& c : noise) c = static_cast<char>(random());
  noise[0] = '\x80';
  EXPECT_NE(classifier_error(noise, "noise.tar"), "");
}

TEST(Classifier, HostilePicklesAreRefusedQuickly) {
  // A container nested a million levels deep, then STOP: must neither overflow the stack nor hang.
  std::string deep = "\x80\x02";
  for (int i = 0; i < 200000; ++i) deep += "]";
  for (int i = 0; i < 199999; ++i) deep += "a";
  deep += ".";
  EXPECT_THROW(parse_torch_legacy(deep, "deep.tar"), Error);
  // A huge declared storage and string length.
  EXPECT_THROW(parse_torch_legacy(std::string("\x80\x02X\xff\xff\xff\x7f", 8), "long_string.tar"), Error);
}

// Inputs the fuzzer (scripts/dev/fuzz.sh) once crashed the reader with, each now a clean error.
TEST(Classifier, FuzzerFindingsAreRefusedWithAnError) {
  // TUPLE3 took items from below a MARK, leaving the mark above the stack (std::length_error).
  const std::string path = golden("fuzz_regressions/tuple3_across_mark.tar");
  try {
    read_torch_legacy(path);
    FAIL() << path << " was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), path + ": malformed pickle: stack underflow");
  }
  // The smallest form of it: two ints, MARK, TUPLE2 (both below the mark), then TUPLE from the mark.
  EXPECT_THROW(parse_torch_legacy(std::string("\x80\x02K\x01K\x02(\x86t.", 10), "tuple_across_mark.tar"), Error);
}

TEST(Metrics, KnownAnswers) {
  torch::manual_seed(1);
  auto a = torch::randn({500, 30}, torch::kFloat64);
  EXPECT_NEAR(fid(a, a), 0.0, 1e-8);
  auto shift = torch::zeros({30}, torch::kFloat64);
  shift[0] = 2.0;
  shift[5] = -1.0;
  EXPECT_NEAR(fid(a, a + shift), 5.0, 1e-8);  // |shift|^2
  // Scaled covariance: N(0, I) vs N(0, 4I) -> D * (1 + 4 - 2 * 2) = D.
  GaussianFit unit{torch::zeros({3}, torch::kFloat64), torch::eye(3, torch::kFloat64)};
  GaussianFit wide{torch::zeros({3}, torch::kFloat64), 4 * torch::eye(3, torch::kFloat64)};
  EXPECT_NEAR(frechet_distance(unit, wide), 3.0, 1e-9);
  // Singular covariances are fine.
  GaussianFit flat{torch::zeros({3}, torch::kFloat64), torch::zeros({3, 3}, torch::kFloat64)};
  EXPECT_NEAR(frechet_distance(flat, unit), 3.0, 1e-9);

  std::mt19937_64 rng(0);
  auto same = torch::ones({50, 30});
  EXPECT_EQ(diversity(same, 200, rng), 0.0);
  EXPECT_EQ(multimodality(same, torch::arange(50, torch::kLong) % 5, 5, 20, rng), 0.0);
  // Two clusters 10 apart: cross pairs are 10 apart, so diversity ~ 5 and multimodality 0.
  auto two = torch::zeros({1000, 2});
  two.narrow(0, 500, 500).select(1, 0).fill_(10.0);
  EXPECT_NEAR(diversity(two, 20000, rng), 5.0, 0.3);
  auto labels = (torch::arange(1000, torch::kLong) >= 500).to(torch::kLong);
  EXPECT_EQ(multimodality(two, labels, 2, 20, rng), 0.0);

  // First-frame diversity: two poses differing by 1 m in every joint: D = 1/(J 4) * 2 * J * 1 = 0.5.
  auto frames = torch::zeros({2, 24, 3}, torch::kFloat64);
  frames[1].select(1, 0).fill_(1.0);
  EXPECT_NEAR(first_frame_diversity(frames), 0.5, 1e-12);
  EXPECT_EQ(first_frame_diversity(torch::ones({7, 24, 3})), 0.0);

  auto confusion = confusion_matrix(torch::tensor({0, 0, 1, 2}), torch::tensor({0, 1, 1, 2}), 3);
  EXPECT_EQ(confusion[0][0].item<int64_t>(), 1);
  EXPECT_EQ(confusion[0][1].item<int64_t>(), 1);
  EXPECT_EQ(confusion.sum().item<int64_t>(), 4);

  auto summary = summarise({1.0, 2.0, 3.0});
  EXPECT_DOUBLE_EQ(summary.mean, 2.0);
  EXPECT_NEAR(summary.ci95, 1.96 * 1.0 / std::sqrt(3.0), 1e-12);
}

TEST(RealData, ClassifierRecognisesTheRealClips) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  const ActionClassifier classifier = load_action_classifier(classifier_path(shared));
  std::vector<torch::Tensor> crops;
  std::vector<int64_t> labels;
  for (const auto& clip : dataset.clips) {
    crops.push_back(crop_clip(clip.joints, 60, 0).to(torch::kFloat32).flatten(1));
    labels.push_back(clip.info.coarse_label);
  }
  auto rng = at::detail::createCPUGenerator(0);
  auto out = classifier.run(torch::stack(crops), InitialHidden::zero, rng);
  const double accuracy = out.logits.argmax(1).eq(torch::tensor(labels)).to(torch::kFloat64).mean().item<double>();
  std::cout << "classifier accuracy on the 1191 clips (zero h0, first 60 frames): " << accuracy << "\n";
  EXPECT_GE(accuracy, 0.99);
}

// Covariances that do not commute, where (S1 S2)^1/2 is not S1^1/2 S2^1/2 and a formula that
// multiplies the two in the wrong place gives another number. For 2 x 2 PSD matrices the trace of
// the square root has a closed form: tr M^1/2 = sqrt(tr M + 2 sqrt(det M)), with M = S1^1/2 S2 S1^1/2,
// tr M = tr(S1 S2) and det M = det S1 det S2: an answer that needs no matrix square root at all.
TEST(Metrics, FrechetDistanceOfNonCommutingCovariancesMatchesTheClosedForm) {
  const double s1[2][2] = {{2.0, 0.9}, {0.9, 1.0}};
  const double s2[2][2] = {{0.5, -0.3}, {-0.3, 3.0}};
  const double mu_gap[2] = {0.7, -1.2};
  const double trace_product = s1[0][0] * s2[0][0] + s1[0][1] * s2[1][0] + s1[1][0] * s2[0][1] + s1[1][1] * s2[1][1];
  const double det1 = s1[0][0] * s1[1][1] - s1[0][1] * s1[1][0], det2 = s2[0][0] * s2[1][1] - s2[0][1] * s2[1][0];
  const double expected = mu_gap[0] * mu_gap[0] + mu_gap[1] * mu_gap[1] + (s1[0][0] + s1[1][1]) + (s2[0][0] + s2[1][1]) -
                          2.0 * std::sqrt(trace_product + 2.0 * std::sqrt(det1 * det2));
  const auto matrix = [](const double (&m)[2][2]) {
    return torch::tensor({m[0][0], m[0][1], m[1][0], m[1][1]}, torch::kFloat64).reshape({2, 2});
  };
  GaussianFit a{torch::zeros({2}, torch::kFloat64), matrix(s1)};
  GaussianFit b{torch::tensor({mu_gap[0], mu_gap[1]}, torch::kFloat64), matrix(s2)};
  ASSERT_FALSE(torch::allclose(torch::matmul(a.covariance, b.covariance), torch::matmul(b.covariance, a.covariance)));
  EXPECT_NEAR(frechet_distance(a, b), expected, 1e-12);
  EXPECT_NEAR(frechet_distance(b, a), expected, 1e-12);  // the distance is symmetric
}

TEST(RealData, RealVersusRealFidIsSmall) {
  POSEGEN_REQUIRE_SHARED(shared);
  EvaluationSources sources;
  sources.real = true;
  sources.data_dir = test::humanact12_dir();
  sources.classifier = classifier_path(shared);
  EvaluationConfig config;
  config.samples = 1500;
  config.replications = 2;
  const EvaluationResult result = evaluate(sources, config);
  std::cout << format_table(result);
  EXPECT_LT(result.metrics.at("fid").mean, 0.3);
  EXPECT_GT(result.metrics.at("accuracy").mean, 0.98);
  EXPECT_NEAR(result.metrics.at("diversity").mean, 6.85, 0.6);
  EXPECT_EQ(result.metrics.at("fid").values.size(), 2u);
}

TEST(CommandLine, EvaluateWritesJsonAndPredictionsAndRejectsBadInput) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string samples = shared + "/data/action2motion-samples/";
  const std::string json = test::temp_path("eval.json"), predictions = test::temp_path("eval_predictions.npy");
  const std::string common = " --data " + test::humanact12_dir() + " --classifier " + classifier_path(shared) +
                             " --samples 500 --replications 2";
  auto ok = test::run_posegen("evaluate --motions " + samples + "joints_motion_joints500000.npy --labels " + samples +
                              "joints_motion_class.npy" + common + " --json " + json + " --predictions " + predictions);
  ASSERT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_NE(ok.output.find("fid"), std::string::npos);
  auto parsed = nlohmann::json::parse(read_file(json));
  for (const char* metric : {"fid", "accuracy", "diversity", "multimodality", "first_frame_diversity"}) {
    EXPECT_TRUE(parsed["metrics"][metric].contains("mean")) << metric;
    EXPECT_TRUE(parsed["metrics"][metric].contains("ci95")) << metric;
  }
  EXPECT_EQ(parsed["settings"]["replications"], 2);
  EXPECT_EQ(read_npy(predictions).sizes(), (std::vector<int64_t>{20}));
  // Action2Motion's own samples are recognised far above chance.
  EXPECT_GT(parsed["metrics"]["accuracy"]["mean"].get<double>(), 0.5);

  const std::string wrong_labels = test::temp_path("wrong_labels.npy");
  write_npy(wrong_labels, torch::zeros({7}, torch::kLong));
  auto mismatch = test::run_posegen("evaluate --motions " + samples + "joints_motion_joints500000.npy --labels " +
                                    wrong_labels + common);
  EXPECT_NE(mismatch.exit_code, 0);
  EXPECT_NE(mismatch.output.find("7 labels for 20 motions"), std::string::npos) << mismatch.output;
  auto bad_classifier = test::run_posegen("evaluate --real --data " + test::humanact12_dir() + " --classifier " +
                                          wrong_labels);
  EXPECT_NE(bad_classifier.exit_code, 0);
  EXPECT_NE(bad_classifier.output.find(wrong_labels), std::string::npos) << bad_classifier.output;
}

// The classifier's GRU reads every frame, so given motions are scored against real crops of their
// own length; a --frames that disagrees is refused rather than compared unlike with like. A class
// with no scored motions has no figure (null, "-"), not a 0 that reads as a perfect FID.
TEST(CommandLine, GivenMotionsSetTheCropLengthAndUnscoredClassesHaveNoFigure) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string samples = shared + "/data/action2motion-samples/";
  const std::string common = " --data " + test::humanact12_dir() + " --classifier " + classifier_path(shared) +
                             " --replications 2";
  const torch::Tensor motions = read_npy(samples + "joints_motion_joints500000.npy");  // (20, 60, 72)
  ASSERT_EQ(motions.size(1), 60);
  const std::string short_motions = test::temp_path("short_motions.npy"), walk_labels = test::temp_path("walk_labels.npy");
  write_npy(short_motions, motions.narrow(1, 0, 40).contiguous());
  write_npy(walk_labels, torch::ones({20}, torch::kLong));  // every motion labelled walk
  const std::string json = test::temp_path("short_eval.json");
  auto scored = test::run_posegen("evaluate --motions " + short_motions + " --labels " + walk_labels + common +
                                  " --json " + json);
  ASSERT_EQ(scored.exit_code, 0) << scored.output;
  const auto parsed = nlohmann::json::parse(read_file(json));
  EXPECT_EQ(parsed["settings"]["frames"], 40);
  EXPECT_TRUE(parsed["per_class"]["walk"]["fid"]["mean"].is_number());
  EXPECT_TRUE(parsed["per_class"]["run"]["fid"]["mean"].is_null());
  EXPECT_TRUE(parsed["per_class"]["run"]["accuracy"]["values"].empty());
  // The table's row for run: its name, then "-" in each of the three columns.
  std::istringstream lines(scored.output);
  std::string line, run_row;
  while (std::getline(lines, line))
    if (line.rfind("  run ", 0) == 0) run_row = line;
  std::istringstream columns(run_row);
  std::vector<std::string> cells{std::istream_iterator<std::string>(columns), std::istream_iterator<std::string>()};
  EXPECT_EQ(cells, (std::vector<std::string>{"run", "-", "-", "-"})) << scored.output;

  auto disagreeing = test::run_posegen("evaluate --motions " + short_motions + " --labels " + walk_labels + common +
                                       " --frames 60");
  EXPECT_NE(disagreeing.exit_code, 0);
  EXPECT_NE(disagreeing.output.find("--frames 60: motions " + short_motions + " are 40 frames long"), std::string::npos)
      << disagreeing.output;
  // Millimetres instead of metres, and a file with no motions, are refused naming the file.
  const std::string millimetres = test::temp_path("millimetre_motions.npy"), empty = test::temp_path("no_motions.npy");
  write_npy(millimetres, (motions * 1000).contiguous());
  write_npy(empty, motions.narrow(0, 0, 0).contiguous());
  auto unit = test::run_posegen("evaluate --motions " + millimetres + " --labels " + walk_labels + common);
  EXPECT_NE(unit.exit_code, 0);
  EXPECT_EQ(unit.output.rfind("posegen: error: " + millimetres + ": bones average", 0), 0u) << unit.output;
  EXPECT_NE(unit.output.find("must be in metres"), std::string::npos) << unit.output;
  EXPECT_EQ(std::count(unit.output.begin(), unit.output.end(), '\n'), 1) << unit.output;
  // Motions in another tool's axes: y up (half a turn about x) and z up (a quarter turn).
  const auto joints = motions.view({20, 60, 24, 3});
  const std::vector<std::pair<std::string, torch::Tensor>> turned = {
      {"y_up_motions.npy", joints * torch::tensor({1.0f, -1.0f, -1.0f})},
      {"z_up_motions.npy", torch::stack({joints.select(3, 0), joints.select(3, 2), -joints.select(3, 1)}, 3)}};
  for (const auto& [name, values] : turned) {
    const std::string path = test::temp_path(name);
    write_npy(path, values.reshape({20, 60, 72}).contiguous());
    auto axes = test::run_posegen("evaluate --motions " + path + " --labels " + walk_labels + common);
    EXPECT_NE(axes.exit_code, 0) << name;
    EXPECT_EQ(axes.output.rfind("posegen: error: " + path + ": the root-to-head direction averages (", 0), 0u) << axes.output;
    EXPECT_NE(axes.output.find("joints must be in HumanAct12's camera axes, y down"), std::string::npos) << axes.output;
    EXPECT_EQ(std::count(axes.output.begin(), axes.output.end(), '\n'), 1) << axes.output;
  }
  write_npy(walk_labels, torch::ones({0}, torch::kLong));
  auto none = test::run_posegen("evaluate --motions " + empty + " --labels " + walk_labels + common);
  EXPECT_NE(none.exit_code, 0);
  EXPECT_NE(none.output.find(empty + ": has no motions"), std::string::npos) << none.output;
  for (const char* frames : {"1", "-3"}) {
    auto too_short = test::run_posegen("evaluate --real" + common + " --samples 10 --frames " + frames);
    EXPECT_NE(too_short.exit_code, 0) << frames;
    EXPECT_NE(too_short.output.find("--frames " + std::string(frames) + ": must be at least 2"), std::string::npos)
        << too_short.output;
  }
}

namespace {

std::vector<int64_t> as_counts(const torch::Tensor& counts) {
  auto contiguous = counts.to(torch::kLong).contiguous();
  return {contiguous.data_ptr<int64_t>(), contiguous.data_ptr<int64_t>() + contiguous.numel()};
}

std::vector<int64_t> dataset_class_counts(const MotionDataset& dataset) {
  std::vector<int64_t> counts(dataset.num_classes(), 0);
  for (const auto& clip : dataset.clips) ++counts[clip.info.coarse_label];
  return counts;
}

// Real crops relabelled as a uniform-label generator would ask for them: each label uniform,
// then a random crop of a random clip of that class. A perfect generator under uniform labels.
void write_uniform_label_real_crops(const MotionDataset& dataset, int count, uint64_t seed, const std::string& motions,
                                    const std::string& labels) {
  std::mt19937_64 rng(seed);
  std::vector<std::vector<size_t>> by_class(dataset.num_classes());
  for (size_t i = 0; i < dataset.clips.size(); ++i) by_class[dataset.clips[i].info.coarse_label].push_back(i);
  std::vector<torch::Tensor> crops;
  std::vector<int64_t> chosen;
  for (int i = 0; i < count; ++i) {
    const int64_t label = std::uniform_int_distribution<int64_t>(0, dataset.num_classes() - 1)(rng);
    const auto& members = by_class[label];
    const Clip& clip = dataset.clips[members[std::uniform_int_distribution<size_t>(0, members.size() - 1)(rng)]];
    const int64_t length = clip.joints.size(0);
    const int64_t start = length > 60 ? std::uniform_int_distribution<int64_t>(0, length - 60)(rng) : 0;
    crops.push_back(crop_clip(clip.joints, 60, start).to(torch::kFloat32).flatten(1));
    chosen.push_back(label);
  }
  write_npy(motions, torch::stack(crops));
  write_npy(labels, torch::tensor(chosen, torch::kLong));
}

EvaluationSources real_data_sources(const std::string& shared) {
  EvaluationSources sources;
  sources.data_dir = test::humanact12_dir();
  sources.classifier = classifier_path(shared);
  return sources;
}

EvaluationConfig one_replication() {
  EvaluationConfig config;
  config.replications = 1;
  return config;
}

}  // namespace

TEST(Protocols, NamesRoundTripAndUnknownOnesAreRefused) {
  for (auto protocol : {EvaluationProtocol::matched, EvaluationProtocol::a2m_uniform, EvaluationProtocol::actor})
    EXPECT_EQ(parse_protocol(protocol_name(protocol)), protocol);
  try {
    parse_protocol("uniform");
    FAIL() << "an unknown protocol was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "--protocol uniform: unknown evaluation protocol (use matched, a2m-uniform or actor)");
  }
  EXPECT_EQ(EvaluationConfig().protocol, EvaluationProtocol::matched);
}

// The flaw the matched protocol fixes: a perfect generator asked for uniform labels scores
// FID about 2 against real crops in HumanAct12's skewed class mix.
TEST(RealData, UniformLabelRealCropsScoreAsRealOnlyWhenTheRealSetIsLabelMatched) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  const std::string motions = test::temp_path("uniform_real.npy"), labels = test::temp_path("uniform_real_labels.npy");
  write_uniform_label_real_crops(dataset, 3000, 5, motions, labels);
  EvaluationSources sources = real_data_sources(shared);
  sources.motions = motions;
  sources.labels = labels;
  EvaluationConfig config = one_replication();
  config.samples = 3000;

  config.protocol = EvaluationProtocol::matched;
  const EvaluationResult matched = evaluate(sources, config);
  config.protocol = EvaluationProtocol::a2m_uniform;
  const EvaluationResult uniform = evaluate(sources, config);
  std::cout << "uniform-label real crops: FID " << matched.metrics.at("fid").mean << " (matched), "
            << uniform.metrics.at("fid").mean << " (a2m-uniform)\n";
  EXPECT_LT(matched.metrics.at("fid").mean, 0.2);
  EXPECT_GT(uniform.metrics.at("fid").mean, 1.2);
  EXPECT_LT(uniform.metrics.at("fid").mean, 3.0);
  // matched draws one real crop per given label; a2m-uniform keeps the data set's mix.
  EXPECT_EQ(as_counts(matched.real_class_counts), as_counts(matched.scored_class_counts));
  EXPECT_NE(as_counts(uniform.real_class_counts), as_counts(uniform.scored_class_counts));
  EXPECT_EQ(matched.settings["protocol"], "matched");
  EXPECT_EQ(uniform.settings["protocol"], "a2m-uniform");
}

// A class's FID sees only that class: real crops whose labels of two classes are swapped raise
// those two classes' FIDs and leave the others at the real level. The whole-set FID cannot see
// the swap: with uniform labels both classes keep about the same count, so the pooled features
// are still distributed as the real set's.
TEST(RealData, PerClassFidSinglesOutTheClassesWhoseMotionsAreWrong) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  const std::string motions = test::temp_path("swapped_real.npy"), labels = test::temp_path("swapped_real_labels.npy");
  write_uniform_label_real_crops(dataset, 3000, 11, motions, labels);
  const int64_t walk = 1, lift_dumbbell = 5;
  torch::Tensor swapped = read_npy(labels).clone();
  const torch::Tensor was_walk = swapped.eq(walk), was_lift = swapped.eq(lift_dumbbell);
  swapped.masked_fill_(was_walk, lift_dumbbell).masked_fill_(was_lift, walk);
  write_npy(labels, swapped);
  EvaluationSources sources = real_data_sources(shared);
  sources.motions = motions;
  sources.labels = labels;
  const EvaluationResult result = evaluate(sources, one_replication());
  std::cout << format_table(result);
  ASSERT_EQ(result.per_class.size(), static_cast<size_t>(dataset.num_classes()));
  double others = 0;
  for (int c = 0; c < dataset.num_classes(); ++c)
    if (c != walk && c != lift_dumbbell) others = std::max(others, result.per_class[c].at("fid").mean);
  EXPECT_GT(result.per_class[walk].at("fid").mean, 10 * others);
  EXPECT_GT(result.per_class[lift_dumbbell].at("fid").mean, 10 * others);
  EXPECT_LT(result.metrics.at("fid").mean, 0.2);
  EXPECT_EQ(result.per_class[walk].at("fid").values.size(), 1u);
  EXPECT_FALSE(result.per_class[walk].count("fid_gcn"));  // no recognizer given
  const auto json = to_json(result);
  EXPECT_DOUBLE_EQ(json["per_class"][dataset.class_names[walk]]["fid"]["mean"].get<double>(),
                   result.per_class[walk].at("fid").mean);
}

TEST(RealData, EachProtocolDrawsTheClassCountsItPromises) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  const std::vector<int64_t> dataset_counts = dataset_class_counts(dataset);
  EvaluationSources sources = real_data_sources(shared);
  sources.model_dir = std::string(POSEGEN_SOURCE_DIR) + "/models/default";
  EvaluationConfig config = one_replication();
  config.samples = 600;

  config.protocol = EvaluationProtocol::matched;
  const EvaluationResult matched = evaluate(sources, config);
  EXPECT_EQ(as_counts(matched.scored_class_counts), as_counts(matched.real_class_counts));
  EXPECT_EQ(matched.real_class_counts.sum().item<int64_t>(), 600);
  // The file says which model it scored, so posegen ablation can tell variants and seeds apart.
  const auto shipped = nlohmann::json::parse(read_file(sources.model_dir + "/config.json"))["config"];
  EXPECT_EQ(matched.settings["model_variant"], shipped["model"]["variant"]);
  EXPECT_EQ(matched.settings["model_seed"], shipped["training"]["seed"]);
  EXPECT_EQ(matched.settings["temperature"], 1.0);

  config.protocol = EvaluationProtocol::actor;
  const EvaluationResult actor = evaluate(sources, config);
  EXPECT_EQ(as_counts(actor.real_class_counts), dataset_counts);  // every clip once
  EXPECT_EQ(as_counts(actor.scored_class_counts), dataset_counts);
  EXPECT_EQ(actor.settings["samples"], 1191);

  config.protocol = EvaluationProtocol::a2m_uniform;
  config.samples = 1200;
  const EvaluationResult uniform = evaluate(sources, config);
  const auto scored = as_counts(uniform.scored_class_counts), real = as_counts(uniform.real_class_counts);
  // Uniform: 100 expected per class, binomial sd about 9.6; the real set follows the data set's mix,
  // where walk has 47 of 1191 clips (about 47 expected) and lift_dumbbell 218 (about 220).
  for (int64_t count : scored) EXPECT_NEAR(count, 100, 40);
  EXPECT_LT(real[1], 80);
  EXPECT_GT(real[5], 160);
}

// A cooler temperature makes one label's samples more alike: the multimodality (the spread within
// a label) of the shipped model falls step by step as the temperature falls, and the file says which
// temperature scored it. At 0 a mixture class prior (the default's) still draws its component, so
// the spread does not vanish, but it is well below the trained one's. Real motions have no sampling
// noise, so a temperature there is an error, not silently ignored.
TEST(RealData, TemperatureNarrowsAModelsSamplesAndAppliesToModelsOnly) {
  POSEGEN_REQUIRE_SHARED(shared);
  EvaluationSources sources = real_data_sources(shared);
  sources.model_dir = std::string(POSEGEN_SOURCE_DIR) + "/models/default";
  EvaluationConfig config = one_replication();
  config.samples = 1200;
  std::vector<double> multimodality;
  for (double temperature : {1.0, 0.5, 0.25, 0.0}) {
    config.sampling.temperature = temperature;
    const EvaluationResult result = evaluate(sources, config);
    EXPECT_EQ(result.settings["temperature"], temperature);
    EXPECT_EQ(result.settings["initial_temperature"], temperature);  // unset: the same as --temperature
    multimodality.push_back(result.metrics.at("multimodality").mean);
    std::cout << "multimodality " << multimodality.back() << " at temperature " << temperature << "\n";
  }
  for (size_t i = 1; i < multimodality.size(); ++i) EXPECT_LT(multimodality[i], multimodality[i - 1]) << i;
  EXPECT_LT(multimodality.back(), 0.8 * multimodality.front());
  sources.model_dir.clear();
  sources.real = true;
  try {
    evaluate(sources, config);
    ADD_FAILURE() << "a temperature was accepted for real motions";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--temperature"), std::string::npos) << e.what();
  }
}

TEST(RealData, RealVersusRealUnderEveryProtocolIsNearZero) {
  POSEGEN_REQUIRE_SHARED(shared);
  EvaluationSources sources = real_data_sources(shared);
  sources.real = true;
  EvaluationConfig config = one_replication();
  config.samples = 3000;
  for (auto protocol : {EvaluationProtocol::matched, EvaluationProtocol::actor}) {
    config.protocol = protocol;
    const EvaluationResult result = evaluate(sources, config);
    std::cout << protocol_name(protocol) << " real vs real FID " << result.metrics.at("fid").mean << "\n";
    EXPECT_LT(result.metrics.at("fid").mean, protocol == EvaluationProtocol::actor ? 0.3 : 0.15);
    if (protocol == EvaluationProtocol::matched)
      EXPECT_EQ(as_counts(result.real_class_counts), as_counts(result.scored_class_counts));
  }
}

// Action2Motion's evaluator scores generated motions as they are; so does --motions unless
// --recenter is given. Its predictions then equal PyTorch's on the raw file.
TEST(CommandLine, MotionsAreScoredAsGivenLikeActionToMotionsEvaluator) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string samples = shared + "/data/action2motion-samples/";
  const std::string predictions = test::temp_path("raw_predictions.npy"), recentered = test::temp_path("recentered.npy");
  const std::string common = " --data " + test::humanact12_dir() + " --classifier " + classifier_path(shared) +
                             " --replications 1 --h0 zero --motions " + samples + "joints_motion_joints500000.npy --labels " +
                             samples + "joints_motion_class.npy";
  auto raw = test::run_posegen("evaluate" + common + " --predictions " + predictions);
  ASSERT_EQ(raw.exit_code, 0) << raw.output;
  EXPECT_NE(raw.output.find("20 crops, one per given label"), std::string::npos) << raw.output;
  const auto pytorch = read_npy(golden("a2m_samples_raw_zero_h0_predictions.npy"));
  EXPECT_TRUE(torch::equal(read_npy(predictions), pytorch)) << read_npy(predictions) << "\nPyTorch:\n" << pytorch;
  auto moved = test::run_posegen("evaluate" + common + " --recenter --predictions " + recentered);
  ASSERT_EQ(moved.exit_code, 0) << moved.output;
  // These samples start off the origin, so re-centring changes what the classifier sees.
  EXPECT_FALSE(torch::equal(read_npy(recentered), pytorch));

  auto unknown = test::run_posegen("evaluate" + common + " --protocol fair");
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_NE(unknown.output.find("--protocol fair: unknown evaluation protocol"), std::string::npos) << unknown.output;
}
