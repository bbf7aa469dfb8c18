#include <gtest/gtest.h>

#include <filesystem>
#include <functional>

#include "data/humanact12.h"
#include "data/npy.h"
#include "evaluation/metrics.h"
#include "models/recognizer.h"
#include "skeleton/kinematics.h"
#include "test_helpers.h"
#include "training/recognizer_training.h"
#include "util/error.h"

using namespace posegen;

namespace {
// The recognizers trained by `posegen train-recognizer` and committed (models/recognizer/README.md):
// one with P11 and P12 held out, scored on them, and the one fid_gcn uses, trained on every subject.
std::string heldout_recognizer() { return std::string(POSEGEN_SOURCE_DIR) + "/models/recognizer/humanact12_coarse"; }
std::string fid_recognizer() {
  return std::string(POSEGEN_SOURCE_DIR) + "/models/recognizer/humanact12_coarse_all_subjects";
}
}  // namespace

TEST(Ntu25, MappedJointsLandExactlyAndBonesArePlausible) {
  torch::manual_seed(1);
  const Skeleton& smpl = humanact12_skeleton();
  auto joints = forward_kinematics(smpl, torch::randn({4, 10, 24, 3}, torch::kFloat64) * 0.5,
                                   torch::rand({24}, torch::kFloat64) * 0.2 + 0.1);
  auto ntu = smpl24_to_ntu25(joints);
  ASSERT_EQ(ntu.sizes(), (std::vector<int64_t>{4, 10, 25, 3}));
  const auto& mapping = ntu25_from_smpl24();
  int exact = 0;
  for (int n = 0; n < 25; ++n)
    if (mapping[n] >= 0) {
      EXPECT_TRUE(torch::equal(ntu.select(2, n), joints.select(2, mapping[n]))) << ntu25_skeleton().joint_names[n];
      ++exact;
    }
  EXPECT_EQ(exact, 20);  // all but spine_mid, the hand tips and the thumbs
  // On a real clip every NTU bone has a plausible length.
  POSEGEN_REQUIRE_SHARED(shared);
  auto clip = read_npy(shared + "/data/HumanAct12/P01G01R02F0927T1025A0201.npy");
  auto lengths = bone_lengths(ntu25_skeleton(), smpl24_to_ntu25(clip));  // (T, 25)
  for (const auto& [parent, child] : ntu25_skeleton().bones()) {
    const double mean = lengths.select(1, child).mean().item<double>();
    EXPECT_GT(mean, 0.02) << ntu25_skeleton().joint_names[child];
    EXPECT_LT(mean, 0.6) << ntu25_skeleton().joint_names[child];
  }
  // The root-to-head chain keeps its order up the body (y is down in HumanAct12).
  auto frame = smpl24_to_ntu25(clip)[0];
  EXPECT_GT(frame[0][1].item<double>(), frame[1][1].item<double>());   // spine_base below spine_mid
  EXPECT_GT(frame[1][1].item<double>(), frame[20][1].item<double>());  // spine_mid below spine_shoulder
}

// Narrow blocks with a strided shortcut (8 -> 16 channels) once corrupted the heap inside
// oneDNN's convolution backward; their gradients must also match a float64 copy's.
TEST(Recognizer, NarrowStridedBlockGradientsMatchDoublePrecision) {
  torch::manual_seed(3);
  RecognizerBlock block(humanact12_skeleton(), 8, 16, 2, 4);
  RecognizerBlock reference(humanact12_skeleton(), 8, 16, 2, 4);
  {
    torch::NoGradGuard no_grad;
    auto source = block->parameters(), target = reference->parameters();
    for (size_t i = 0; i < source.size(); ++i) target[i].copy_(source[i]);
  }
  reference->to(torch::kFloat64);
  auto input = torch::randn({8, 60, 24, 8});  // (N, T, J, C)
  block->forward(input).square().sum().backward();
  reference->forward(input.to(torch::kFloat64)).square().sum().backward();
  auto named = block->named_parameters(), reference_named = reference->named_parameters();
  // Relative to the block's largest gradient: the temporal convolutions' biases, which batch
  // normalisation cancels, have a true gradient of zero and a float32 one of rounding noise.
  double scale = 0;
  for (const auto& item : reference_named) scale = std::max(scale, item.value().grad().abs().max().item<double>());
  for (const auto& item : named) {
    const auto expected = reference_named[item.key()].grad();
    const double error = (item.value().grad().to(torch::kFloat64) - expected).abs().max().item<double>();
    EXPECT_LT(error, 1e-5 * scale) << item.key();
  }
}

TEST(Recognizer, ShapesAndGradients) {
  for (const bool velocity : {false, true}) {
    torch::manual_seed(2);
    RecognizerConfig config;
    config.velocity_stream = velocity;
    ActionRecognizer model(config, humanact12_skeleton());
    auto out = model->forward(torch::randn({3, 60, 24, 3}));
    EXPECT_EQ(out.features.sizes(), (std::vector<int64_t>{3, 64}));
    EXPECT_EQ(out.logits.sizes(), (std::vector<int64_t>{3, 12}));
    EXPECT_EQ(model->embed->weight.size(1), velocity ? 9 : 6);
    out.logits.sum().backward();
    for (const auto& item : model->named_parameters())
      EXPECT_TRUE(item.value().grad().defined() && item.value().grad().abs().sum().item<double>() > 0) << item.key();
  }
  // A config saved before the velocity stream existed loads as the two-stream model it was.
  auto old = to_json(RecognizerConfig{});
  old.erase("velocity_stream");
  EXPECT_FALSE(recognizer_config_from_json(old, "old config").velocity_stream);
}

TEST(Recognizer, ViewNormalisationIgnoresHowTheSubjectFacesTheCamera) {
  torch::manual_seed(3);
  const Skeleton& smpl = humanact12_skeleton();
  RecognizerConfig config;
  config.normalize_view = true;
  config.view_up = {0, -1, 0};  // HumanAct12's camera frame: y points down
  ActionRecognizer model(config, smpl);
  model->eval();
  auto joints = forward_kinematics(smpl, torch::randn({2, 60, 24, 3}) * 0.3, torch::full({24}, 0.15));
  joints = joints - joints.select(1, 0).select(1, 0).view({2, 1, 1, 3});  // frame 0's root at the origin
  const auto up = torch::tensor({0.f, -1.f, 0.f});
  auto normalized = model->normalize_input(joints);
  // Frame 0's hip line, on the ground plane, points the same way for every clip (along x, for this
  // camera frame, where z is the depth axis).
  auto hips = normalized.select(1, 0).select(1, 1) - normalized.select(1, 0).select(1, 2);  // (N, 3)
  EXPECT_LT(hips.select(1, 2).abs().max().item<float>(), 1e-5);
  EXPECT_GT(hips.select(1, 0).abs().min().item<float>(), 1e-3);
  EXPECT_GT((hips.select(1, 0)[0] * hips.select(1, 0)[1]).item<float>(), 0);
  // Turning the whole clip about the vertical changes nothing the network sees.
  for (const double degrees : {30.0, 135.0, -100.0}) {
    auto turned = torch::einsum("ij,ntkj->ntki", {exp_map(up * (degrees * M_PI / 180)), joints});
    EXPECT_LT((model->normalize_input(turned) - normalized).abs().max().item<float>(), 1e-5) << degrees;
    EXPECT_LT((model->forward(turned).features - model->forward(joints).features).abs().max().item<float>(), 1e-4);
  }
  // Without a vertical the config is refused, naming where it came from.
  auto saved = to_json(config);
  saved.erase("view_up");
  EXPECT_THROW(recognizer_config_from_json(saved, "config.json"), Error);
}

TEST(Recognizer, CanonicalBonesKeepDirectionsAndTheRootPathButNotBodySize) {
  torch::manual_seed(4);
  const Skeleton& smpl = humanact12_skeleton();
  RecognizerConfig config;
  config.canonical_bones = true;
  ActionRecognizer model(config, smpl);
  auto reference = torch::rand({24}) * 0.2f + 0.05f;
  model->reference_bone_lengths.copy_(reference);
  auto pose = torch::randn({2, 30, 24, 3}) * 0.3;
  auto joints = forward_kinematics(smpl, pose, torch::rand({24}) * 0.3f + 0.05f);
  auto normalized = model->normalize_input(joints);
  auto expected = forward_kinematics(smpl, pose, reference);
  EXPECT_LT((normalized - expected).abs().max().item<float>(), 1e-5);
  EXPECT_TRUE(torch::equal(normalized.select(2, 0), joints.select(2, 0)));
  // Another person's proportions doing the same thing look the same.
  auto other = forward_kinematics(smpl, pose, torch::rand({24}) * 0.3f + 0.05f);
  EXPECT_LT((model->normalize_input(other) - normalized).abs().max().item<float>(), 1e-5);
  // The reference lengths are part of the model's saved state.
  EXPECT_TRUE(model->named_buffers().contains("reference_bone_lengths"));
  RecognizerConfig plain;
  EXPECT_FALSE(ActionRecognizer(plain, smpl)->named_buffers().contains("reference_bone_lengths"));
  // A config saved before these options existed loads with both off.
  auto old = to_json(RecognizerConfig{});
  old.erase("normalize_view");
  old.erase("canonical_bones");
  old.erase("view_up");
  const auto loaded = recognizer_config_from_json(old, "old config");
  EXPECT_FALSE(loaded.normalize_view || loaded.canonical_bones);
}

TEST(RealData, RecognizerTrainingResumesBitForBitAndWritesItsHeldOutScores) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset all = load_humanact12(test::humanact12_dir());
  MotionDataset dataset = all;  // every 8th clip keeps the test short; P11 and P12 are among them
  dataset.clips.clear();
  for (size_t i = 0; i < all.clips.size(); i += 8) dataset.clips.push_back(all.clips[i]);
  const size_t held_out_clips = split_by_subject(dataset, {11, 12}).second.clips.size();
  ASSERT_GT(held_out_clips, 0u);
  // Once as trained by default; once with mixup (its Beta draws and partners come from the
  // checkpointed augmentation generator) and other block widths; once on every subject with
  // both input normalisations (the reference bone lengths are a buffer the checkpoint carries).
  for (const int variant : {0, 1, 2}) {
    const double mixup_alpha = variant == 1 ? 0.4 : 0.0;
    const bool all_subjects = variant == 2;
    SCOPED_TRACE("variant " + std::to_string(variant));
    const std::vector<int> channels = variant == 1 ? std::vector<int>{8, 16, 24} : RecognizerConfig().channels;
    auto options_for = [&](const std::string& name, int iterations, bool resume) {
      RecognizerTrainOptions options;
      options.batch_size = 8;
      options.mixup_alpha = mixup_alpha;
      options.channels = channels;
      options.normalize_view = options.canonical_bones = all_subjects;
      if (all_subjects) options.holdout_subjects.clear();
      options.loop.out_dir = test::temp_path(name);
      options.loop.iterations = iterations;
      options.loop.checkpoint_every = 2;
      options.loop.log_every = 1;
      options.loop.quiet = true;
      options.loop.resume = resume;
      options.schedule_iterations = 4;  // the learning-rate schedule of the whole run
      if (!resume) std::filesystem::remove_all(options.loop.out_dir);
      return options;
    };
    train_recognizer(dataset, options_for("recognizer_full", 4, false));
    train_recognizer(dataset, options_for("recognizer_half", 2, false));
    torch::manual_seed(777);  // a different global state: the checkpoint must carry everything
    train_recognizer(dataset, options_for("recognizer_half", 4, true));
    auto full = load_recognizer(test::temp_path("recognizer_full")), resumed = load_recognizer(test::temp_path("recognizer_half"));
    EXPECT_EQ(full.config.channels, channels);
    auto a = full.model->parameters(), b = resumed.model->parameters();
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i], b[i])) << "parameter " << i;
    const auto config = nlohmann::json::parse(read_file(test::temp_path("recognizer_full") + "/config.json"));
    EXPECT_EQ(config["config"]["training"]["mixup_alpha"].get<double>(), mixup_alpha);
    if (all_subjects) {
      EXPECT_TRUE(full.config.normalize_view && full.config.canonical_bones);
      EXPECT_EQ(full.config.view_up, (std::vector<double>{0, -1, 0}));  // HumanAct12's y points down
      EXPECT_TRUE(torch::allclose(full.model->reference_bone_lengths,
                                  dataset.mean_bone_lengths().to(torch::kFloat32)));
      EXPECT_TRUE(full.holdout_subjects.empty());
      EXPECT_FALSE(std::filesystem::exists(test::temp_path("recognizer_full") + "/heldout.json"));
      const auto scores = nlohmann::json::parse(read_file(test::temp_path("recognizer_full") + "/training_scores.json"));
      EXPECT_EQ(scores["training_clips"].get<size_t>(), dataset.clips.size());
      continue;
    }
    const auto scores = nlohmann::json::parse(read_file(test::temp_path("recognizer_full") + "/heldout.json"));
    EXPECT_EQ(scores["heldout_clips"].get<size_t>(), held_out_clips);
    EXPECT_EQ(scores["heldout_confusion_matrix"].size(), 12u);
    for (const char* key : {"heldout_accuracy", "heldout_crop_accuracy", "heldout_first_crop_accuracy"})
      EXPECT_TRUE(scores[key].get<double>() >= 0 && scores[key].get<double>() <= 1) << key;
  }
  RecognizerTrainOptions two_blocks;
  two_blocks.channels = {8, 16};
  two_blocks.loop.out_dir = test::temp_path("recognizer_two_blocks");
  try {
    train_recognizer(dataset, two_blocks);
    ADD_FAILURE() << "two widths for three blocks were accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--channels: give 3 widths"), std::string::npos) << e.what();
  }
  // Values no training could use are refused naming the option and the value, before any step.
  const auto refused = [&](const std::function<void(RecognizerTrainOptions&)>& set, const std::string& expected) {
    RecognizerTrainOptions options;
    options.loop.out_dir = test::temp_path("recognizer_never_trained");
    set(options);
    try {
      train_recognizer(dataset, options);
      ADD_FAILURE() << expected << ": accepted";
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()), expected);
    }
    EXPECT_FALSE(std::filesystem::exists(options.loop.out_dir)) << expected;
  };
  refused([](RecognizerTrainOptions& o) { o.batch_size = 0; }, "--batch-size 0: must be at least 1");
  refused([](RecognizerTrainOptions& o) { o.frames = 1; }, "--frames 1: must be at least 2");
  refused([](RecognizerTrainOptions& o) { o.learning_rate = -1; }, "--lr -1: must be a positive number");
  refused([](RecognizerTrainOptions& o) { o.max_speed_change = 2; }, "--max-speed-change 2: must lie in [0, 1)");
  refused([](RecognizerTrainOptions& o) { o.mixup_alpha = -1; }, "--mixup -1: must be a number at least 0 (0: off)");
  refused([](RecognizerTrainOptions& o) { o.channels = {8, 0, 16}; }, "--channels 0: each width must be at least 1");
  refused([](RecognizerTrainOptions& o) { o.loop.checkpoint_every = 0; }, "--checkpoint-every 0: must be at least 1");
}

TEST(RealData, CommittedRecognizerReproducesItsHeldOutAccuracy) {
  POSEGEN_REQUIRE_SHARED(shared);
  ASSERT_TRUE(std::filesystem::exists(heldout_recognizer() + "/checkpoint.pt"));
  TrainedRecognizer recognizer = load_recognizer(heldout_recognizer());
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  auto [training, held_out] = split_by_subject(dataset, recognizer.holdout_subjects);
  EXPECT_EQ(recognizer.holdout_subjects, (std::vector<int>{11, 12}));
  EXPECT_EQ(held_out.clips.size(), 272u);
  const double accuracy = recognizer_accuracy(recognizer, held_out);
  const auto committed = nlohmann::json::parse(read_file(heldout_recognizer() + "/heldout.json"));
  std::cout << "held-out (P11, P12) accuracy: " << accuracy << "\n";
  // The committed figure is what this model really scores, per clip over all its crops. P11 and
  // P12 are the hardest pair of subjects (cross-validation: models/recognizer/README.md).
  EXPECT_NEAR(accuracy, committed["heldout_accuracy"].get<double>(), 1e-6);
  EXPECT_GT(accuracy, 0.5);  // far above the 12-class chance level
  EXPECT_GT(score_recognizer(recognizer, training, 60, 30).clip_accuracy, accuracy);  // sparser crops: faster
}

TEST(RealData, FidRecognizerReproducesItsTrainingScores) {
  POSEGEN_REQUIRE_SHARED(shared);
  ASSERT_TRUE(std::filesystem::exists(fid_recognizer() + "/checkpoint.pt"));
  TrainedRecognizer recognizer = load_recognizer(fid_recognizer());
  EXPECT_TRUE(recognizer.holdout_subjects.empty());
  EXPECT_TRUE(recognizer.config.normalize_view);
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  const auto committed = nlohmann::json::parse(read_file(fid_recognizer() + "/training_scores.json"));
  EXPECT_EQ(committed["training_clips"].get<size_t>(), dataset.clips.size());
  // Loading, the view normalisation and scoring give what training wrote, on each clip's first
  // 60 frames (its every crop would take minutes).
  const RecognizerScores scores = score_recognizer(recognizer, dataset, 60, 1 << 20);
  std::cout << "accuracy on the first 60 frames of every clip: " << scores.first_crop_accuracy << "\n";
  EXPECT_NEAR(scores.first_crop_accuracy, committed["training_first_crop_accuracy"].get<double>(), 1e-6);
}

TEST(RealData, GcnFidSeparatesRealFromWrongMotion) {
  POSEGEN_REQUIRE_SHARED(shared);
  TrainedRecognizer recognizer = load_recognizer(fid_recognizer());
  const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  std::mt19937_64 rng(5);
  enum class Wrong { none, reversed, frozen };
  auto crops = [&](Wrong wrong) {
    std::uniform_int_distribution<size_t> pick(0, dataset.clips.size() - 1);
    std::vector<torch::Tensor> out;
    for (int i = 0; i < 800; ++i) {
      const auto& clip = dataset.clips[pick(rng)];
      const int64_t frames = clip.joints.size(0);
      const int64_t start = frames > 60 ? std::uniform_int_distribution<int64_t>(0, frames - 60)(rng) : 0;
      auto crop = crop_clip(clip.joints, 60, start);
      if (wrong == Wrong::reversed) crop = crop_clip(crop.flip(0), 60, 0);
      if (wrong == Wrong::frozen) crop = crop.narrow(0, 0, 1).expand_as(crop).clone();  // no motion at all
      out.push_back(crop.to(torch::kFloat32));
    }
    return torch::stack(out);
  };
  auto a = recognizer.run(crops(Wrong::none)).features, b = recognizer.run(crops(Wrong::none)).features;
  const double real = fid(a, b);
  const double reversed = fid(a, recognizer.run(crops(Wrong::reversed)).features);
  const double frozen = fid(a, recognizer.run(crops(Wrong::frozen)).features);
  std::cout << "fid_gcn real vs real " << real << ", vs time-reversed " << reversed << ", vs frozen " << frozen << "\n";
  EXPECT_LT(real, reversed);
  EXPECT_LT(real * 5, frozen);
}

TEST(CommandLine, EvaluateAddsTheGcnMetrics) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string json = test::temp_path("eval_gcn.json");
  auto result = test::run_posegen("evaluate --real --data " + test::humanact12_dir() + " --classifier " + shared +
                                  "/models/action2motion/action_recognition_model_humanact12.tar --samples 300"
                                  " --replications 2 --recognizer " + fid_recognizer() + " --json " + json);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("fid_gcn"), std::string::npos);
  auto parsed = nlohmann::json::parse(read_file(json));
  EXPECT_TRUE(parsed["metrics"]["fid_gcn"].contains("ci95"));
  EXPECT_GT(parsed["metrics"]["accuracy_gcn"]["mean"].get<double>(), 0.8);
}
