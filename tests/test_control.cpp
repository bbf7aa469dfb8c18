// Directing a sampled motion (models/sampling.h): a start pose, a prefix to continue, a sequence
// of actions; in every variant, and the command line's one-line errors for bad requests.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "data/humanact12.h"
#include "data/npy.h"
#include "models/config.h"
#include "models/sampling.h"
#include "skeleton/kinematics.h"
#include "test_helpers.h"
#include "util/error.h"

using namespace posegen;

namespace {

// An untrained generator of `preset` (its weights from a fixed seed): what these tests check holds
// for any weights.
TrainedGenerator untrained(const std::string& preset) {
  torch::manual_seed(4);
  TrainedGenerator generator;
  generator.model_config = model_preset(preset);
  generator.skeleton = humanact12_skeleton();
  generator.model = MotionGenerator(generator.model_config, generator.skeleton);
  generator.model->eval();
  generator.mean_bone_lengths = torch::full({24}, 0.12f);
  generator.mean_bone_lengths[0] = 0;
  return generator;
}

// A smooth clip (T, 24, 3) float64 in metres, standing away from the origin, with bone lengths
// unlike the model's mean.
torch::Tensor clip(int frames, double phase = 0) {
  auto time = torch::arange(frames, torch::kFloat64).view({frames, 1, 1});
  auto poses = 0.3 * torch::sin(0.2 * time + phase + torch::arange(72, torch::kFloat64).view({1, 24, 3}));
  poses.select(1, 0).copy_(torch::tensor({0.4, -0.9, 2.5}, torch::kFloat64) + 0.02 * time.view({frames, 1}));
  auto lengths = 0.08 + 0.004 * torch::arange(24, torch::kFloat64);
  return forward_kinematics(humanact12_skeleton(), poses, lengths);
}

// A request for `count` motions of `frames` frames of `action`.
SamplingRequest request_for(const std::string& action, int count, int frames) {
  SamplingRequest request;
  request.action = action;
  request.count = count;
  request.frames = frames;
  return request;
}

const std::vector<std::string> kVariants{"a2m", "init", "gcn", "proposed", "proposed-plus"};

torch::Tensor lengths_of(const torch::Tensor& joints) {  // (N, T, J, 3) -> (N, T, J - 1)
  return bone_lengths(humanact12_skeleton(), joints.to(torch::kFloat64)).narrow(-1, 1, 23);
}

}  // namespace

TEST(Control, AStartPoseIsFrameZeroAndItsBodyInEveryVariant) {
  const auto pose = clip(1).to(torch::kFloat32);  // (1, J, 3)
  for (const auto& preset : kVariants) {
    TrainedGenerator generator = untrained(preset);
    SamplingRequest request = request_for("walk", 3, 15);
    request.prefix = pose;
    const auto joints = sample_action_motions(generator, request).joints;  // (3, 15, J, 3)
    for (int n = 0; n < 3; ++n) EXPECT_TRUE(torch::equal(joints[n][0], pose[0])) << preset;
    // Every frame has the start pose's bones, not the model's mean ones.
    const auto lengths = lengths_of(joints), expected = lengths_of(pose.unsqueeze(0)).select(1, 0);
    EXPECT_LT((lengths - expected.unsqueeze(1)).abs().max().item<double>(), 1e-4) << preset;
    // Three motions from one pose, and the model reads the pose: another pose, moved back to the
    // same place, gives other motion after frame 0.
    EXPECT_GT((joints[0] - joints[1]).abs().max().item<float>(), 1e-3) << preset;
    SamplingRequest other = request;
    other.prefix = clip(1, 1.0).to(torch::kFloat32);
    auto moved = sample_action_motions(generator, other).joints;
    moved = moved - moved.select(1, 0).narrow(1, 0, 1).unsqueeze(1) + pose[0][0];
    EXPECT_GT((moved.narrow(1, 1, 14) - joints.narrow(1, 1, 14)).abs().max().item<float>(), 1e-3) << preset;
  }
}

TEST(Control, APrefixIsKeptBitForBitAndReadByTheModel) {
  const auto given = clip(6);  // float64, as HumanAct12's clips are
  for (const auto& preset : kVariants) {
    TrainedGenerator generator = untrained(preset);
    SamplingRequest request = request_for("sit", 2, 14);
    request.prefix = given;
    const auto joints = sample_action_motions(generator, request).joints;
    EXPECT_TRUE(torch::equal(joints.narrow(1, 0, 6), given.to(torch::kFloat32).unsqueeze(0).expand({2, 6, 24, 3})))
        << preset;
    EXPECT_TRUE(torch::equal(joints, sample_action_motions(generator, request).joints)) << preset;  // per seed
    // An earlier prefix frame changes what follows: the model read it, not only the last one.
    SamplingRequest changed = request;
    changed.prefix = given.clone();
    changed.prefix[2] = clip(6, 0.7)[2];
    const auto after = sample_action_motions(generator, changed).joints;
    EXPECT_TRUE(torch::equal(after.narrow(1, 5, 1), joints.narrow(1, 5, 1))) << preset;
    EXPECT_GT((after.narrow(1, 6, 8) - joints.narrow(1, 6, 8)).abs().max().item<float>(), 1e-5) << preset;
  }
}

TEST(Control, ASequenceOfActionsLabelsEveryFrameAndKeepsTheBody) {
  for (const auto& preset : kVariants) {
    TrainedGenerator generator = untrained(preset);
    SamplingRequest one = request_for("walk", 2, 20);
    one.seed = 3;
    SamplingRequest as_segments = one;
    as_segments.segments = parse_action_segments("walk:20");
    EXPECT_TRUE(torch::equal(sample_action_motions(generator, one).joints,
                             sample_action_motions(generator, as_segments).joints))
        << preset;

    SamplingRequest request = one;
    request.segments = parse_action_segments("walk:20,sit:25,4:15");
    const SampledMotions sampled = sample_action_motions(generator, request);
    // 20 + 15 (transition) + 25 + 15 + 15.
    ASSERT_EQ(sampled.joints.sizes(), (std::vector<int64_t>{2, 90, 24, 3})) << preset;
    EXPECT_EQ(sampled.action, "walk > sit > drink");
    ASSERT_EQ(sampled.labels.sizes(), (std::vector<int64_t>{2, 90}));
    EXPECT_EQ(sampled.labels[1][19].item<int64_t>(), 1);
    for (const int frame : {20, 34, 60, 74}) EXPECT_EQ(sampled.labels[1][frame].item<int64_t>(), kTransitionLabel) << frame;
    EXPECT_EQ(sampled.labels[1][35].item<int64_t>(), 6);
    EXPECT_EQ(sampled.labels[1][59].item<int64_t>(), 6);
    EXPECT_EQ(sampled.labels[0][75].item<int64_t>(), 4);
    EXPECT_EQ(sampled.labels[0][89].item<int64_t>(), 4);
    // The blended frames keep the body too.
    const auto lengths = lengths_of(sampled.joints);
    EXPECT_LT((lengths - generator.mean_bone_lengths.narrow(0, 1, 23).to(torch::kFloat64)).abs().max().item<double>(), 1e-4)
        << preset;
    // A transition ends close to the next segment's first pose, from the previous one's motion.
    const auto gap = [&](int a, int b) {
      return (sampled.joints.select(1, a) - sampled.joints.select(1, b)).norm(2, -1).max().item<double>();
    };
    EXPECT_LT(gap(34, 35), gap(20, 35)) << preset;
    EXPECT_LT(gap(74, 75), gap(60, 75)) << preset;
    // An earlier segment's action leaves the earlier frames' noise as it was: the later segments are
    // the same motions of their actions, moved rigidly to where the new one ends, not mixed with it.
    request.segments = parse_action_segments("run:20,sit:25,4:15");
    const auto other = sample_action_motions(generator, request).joints;
    EXPECT_GT((other.narrow(1, 0, 20) - sampled.joints.narrow(1, 0, 20)).abs().max().item<float>(), 1e-4) << preset;
    for (const auto& [first, frames] : {std::pair{35, 25}, std::pair{75, 15}}) {
      const auto moved = other.narrow(1, first, frames) - sampled.joints.narrow(1, first, frames);  // (N, F, J, 3)
      EXPECT_LT((moved - moved.select(1, 0).select(1, 0).view({2, 1, 1, 3})).abs().max().item<double>(), 1e-5)
          << preset << " frame " << first;
    }
  }
}

TEST(Control, ALaterSegmentIsPlacedRigidlyOnThePreviousOnesEndAndFloor) {
  auto before = clip(12).unsqueeze(0).repeat({2, 1, 1, 1});  // (2, 12, J, 3), standing away from the origin
  before.select(0, 1).add_(torch::tensor({1.0, 0.3, -2.0}, torch::kFloat64));
  const auto original = clip(9, 2.0).unsqueeze(0).repeat({2, 1, 1, 1}) * 0.9;
  auto motion = original.clone();
  place_after(motion, before);
  const auto moved = motion - original;  // one translation for every frame and joint of a sequence
  EXPECT_LT((moved - moved.select(1, 0).select(1, 0).view({2, 1, 1, 3})).abs().max().item<double>(), 1e-12);
  for (int n = 0; n < 2; ++n) {
    const auto root = motion[n][0][0], last = before[n][11][0];
    EXPECT_NEAR(root[0].item<double>(), last[0].item<double>(), 1e-12);  // across the ground
    EXPECT_NEAR(root[2].item<double>(), last[2].item<double>(), 1e-12);
    // On the same floor: the lowest point each reaches (y down: the largest y).
    EXPECT_NEAR(motion[n].select(-1, 1).max().item<double>(), before[n].select(-1, 1).max().item<double>(), 1e-12);
  }
  EXPECT_GT(std::abs(moved[1][0][0][1].item<double>() - moved[0][0][0][1].item<double>()), 0.1);
}

// The lead-in into a later segment runs the segment's first step backwards, slowing, so the
// transition meets the segment moving as the segment does, not from a standstill.
TEST(Control, ALeadInRunsASegmentsFirstStepBackwardsAndSlowing) {
  const Skeleton skeleton = humanact12_skeleton();
  const auto motion = clip(5).unsqueeze(0);  // (1, 5, J, 3)
  const auto lengths = 0.08 + 0.004 * torch::arange(24, torch::kFloat64);
  const auto frames = lead_in(skeleton, motion, 4, lengths);  // (1, 4, J, 3)
  ASSERT_EQ(frames.sizes(), (std::vector<int64_t>{1, 4, 24, 3}));
  EXPECT_LT((lengths_of(frames) - lengths.narrow(0, 1, 23)).abs().max().item<double>(), 1e-9);
  const auto root_step = motion[0][1][0] - motion[0][0][0];
  // k frames before the segment, the root lies 0.5 + 0.25 + ... (k terms) first steps back.
  double back = 0, step = 1;
  for (int before = 1; before <= 4; ++before) {
    step *= kLeadInDecay;
    back += step;
    const auto expected = motion[0][0][0] - back * root_step;
    EXPECT_LT((frames[0][4 - before][0] - expected).abs().max().item<double>(), 1e-12) << before;
  }
  // Each bone turns back along its first step's arc: half as far in the last frame as in the step.
  const auto angle = [&](const torch::Tensor& a, const torch::Tensor& b) {  // between bone 1's directions
    const auto bone = [&](const torch::Tensor& joints) { return joints[1] - joints[0]; };
    const auto u = bone(a) / bone(a).norm(), v = bone(b) / bone(b).norm();
    return std::acos(std::clamp((u * v).sum().item<double>(), -1.0, 1.0));
  };
  const double first_step = angle(motion[0][0], motion[0][1]);
  ASSERT_GT(first_step, 1e-3);
  EXPECT_NEAR(angle(frames[0][3], motion[0][0]), kLeadInDecay * first_step, 1e-9);
  // A one-frame segment has no first step: its pose is held.
  const auto held = lead_in(skeleton, motion.narrow(1, 0, 1), 3, lengths);
  EXPECT_LT((held - motion.narrow(1, 0, 1)).abs().max().item<double>(), 1e-9);
}

// A continued clip's last step carries on, slowing as a lead-in does: the continuation leaves the
// clip at the clip's own speed or less, not at the model's quicker first step.
TEST(Control, ACarryOnRunsAClipsLastStepOnAndSlowing) {
  const Skeleton skeleton = humanact12_skeleton();
  const auto motion = clip(5).unsqueeze(0);  // (1, 5, J, 3)
  const auto lengths = 0.08 + 0.004 * torch::arange(24, torch::kFloat64);
  const auto frames = carry_on(skeleton, motion, 4, lengths);  // (1, 4, J, 3)
  ASSERT_EQ(frames.sizes(), (std::vector<int64_t>{1, 4, 24, 3}));
  EXPECT_LT((lengths_of(frames) - lengths.narrow(0, 1, 23)).abs().max().item<double>(), 1e-9);
  const auto last = motion[0][4][0], root_step = motion[0][4][0] - motion[0][3][0];
  ASSERT_GT(root_step.norm().item<double>(), 1e-3);
  // k frames after the clip, the root lies 0.5 + 0.25 + ... (k terms) last steps on.
  double on = 0, step = 1;
  for (int after = 1; after <= 4; ++after) {
    step *= kLeadInDecay;
    on += step;
    EXPECT_LT((frames[0][after - 1][0] - (last + on * root_step)).abs().max().item<double>(), 1e-12) << after;
  }
  const auto held = carry_on(skeleton, motion.narrow(1, 0, 1), 3, lengths);
  EXPECT_LT((held - motion.narrow(1, 0, 1)).abs().max().item<double>(), 1e-9);
}

// A segment is sampled with the transition's frames more; its time counter still ends at its own
// last frame, as over every training clip, and holds there over the extra frames.
TEST(Control, ASegmentsTimeCounterRunsOverItsOwnFrames) {
  const auto labels = torch::tensor({3, 5}, torch::kLong);
  const auto time = frame_conditions(labels, 12, 20, 15).select(-1, 12);  // (2, 20)
  EXPECT_FLOAT_EQ(time[1][0].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(time[1][7].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(time[0][14].item<float>(), 1.0f);
  EXPECT_FLOAT_EQ(time[0][19].item<float>(), 1.0f);
  EXPECT_TRUE(torch::equal(frame_conditions(labels, 12, 20, 20), frame_conditions(labels, 12, 20)));
  EXPECT_FLOAT_EQ(frame_conditions(labels, 12, 20)[0][10][12].item<float>(), 10.0f / 19.0f);
}

// --guidance needs a model that learned motion without an action; it applies to every request.
TEST(Control, GuidanceSamplesOnlyAModelTrainedWithoutTheActionSometimes) {
  TrainedGenerator generator = untrained("proposed-plus");
  SamplingRequest request = request_for("walk", 2, 20);
  request.seed = 3;
  request.controls.guidance = 2.0;
  EXPECT_ERROR_CONTAINING(sample_action_motions(generator, request), "--guidance: needs a model trained with the action dropped");
  generator.condition_dropout = 0.1;
  const auto guided = sample_action_motions(generator, request).joints;
  request.controls.guidance = 1.0;
  const auto plain = sample_action_motions(generator, request).joints;
  EXPECT_EQ(guided.sizes(), plain.sizes());
  EXPECT_GT((guided - plain).abs().max().item<double>(), 1e-3);
  EXPECT_TRUE(torch::equal(guided.select(1, 0).select(1, 0), plain.select(1, 0).select(1, 0)));  // both at the origin
  request.controls.guidance = -1;
  EXPECT_ERROR_CONTAINING(sample_action_motions(generator, request), "--guidance: must be a number in [0, 10]");
  request.controls.guidance = 2.0;
  request.segments = {{"walk", 20}, {"sit", 20}};
  EXPECT_EQ(sample_action_motions(generator, request).joints.size(1), 20 + kTransitionFrames + 20);
}

TEST(Control, ActionListsAreParsedOrRefused) {
  const auto segments = parse_action_segments("walk:40,Lift Dumbbell:60,3:1");
  ASSERT_EQ(segments.size(), 3u);
  EXPECT_EQ(segments[1].action, "Lift Dumbbell");
  EXPECT_EQ(segments[1].frames, 60);
  EXPECT_EQ(segments[2].frames, 1);
  EXPECT_ERROR_CONTAINING(parse_action_segments("walk"), "expected ACTION:FRAMES");
  EXPECT_ERROR_CONTAINING(parse_action_segments("walk:40,"), "expected ACTION:FRAMES");
  EXPECT_ERROR_CONTAINING(parse_action_segments("walk:4x"), "got 'walk:4x'");
  EXPECT_ERROR_CONTAINING(parse_action_segments(":40"), "expected ACTION:FRAMES");
  EXPECT_ERROR_CONTAINING(parse_action_segments("walk:0"), "segment 'walk:0' has no frames");
  TrainedGenerator generator = untrained("a2m");
  SamplingRequest request;
  request.segments = parse_action_segments("walk:40,sot:60");
  EXPECT_ERROR_CONTAINING(sample_action_motions(generator, request), "--actions sot: unknown action (valid: warm_up");
}

// Each bad request fails with one line on stderr naming what is wrong, and a non-zero status.
TEST(CommandLine, BadControlRequestsAreOneLineErrors) {
  const std::string clip_path = test::temp_path("control_clip.npy"), wrong = test::temp_path("control_20_joints.npy");
  write_npy(clip_path, clip(30));
  write_npy(wrong, torch::zeros({30, 20, 3}, torch::kFloat64));
  const std::string out = " --out " + test::temp_path("control_out.npy");
  const std::vector<std::pair<std::string, std::string>> cases{
      {"--action walk --start-pose " + wrong, wrong + ": expected shape"},
      {"--action walk --start-pose " + clip_path + ":30", clip_path + ": has 30 frames, too few for --start-pose frame 30"},
      {"--action walk --start-pose " + clip_path + ":x", "expected FILE or FILE:FRAME"},
      {"--action walk --prefix " + clip_path + " --prefix-frames 31 --frames 80",
       clip_path + ": has 30 frames, too few for --prefix-frames 31"},
      {"--action walk --prefix " + clip_path + " --prefix-frames 20 --frames 20", "leave none of the 20 to sample"},
      {"--action walk --prefix " + clip_path + " --prefix-frames 0", "--prefix-frames: must be at least 1"},
      {"--action walk --prefix " + clip_path, "--prefix requires --prefix-frames"},
      {"--actions walk:40,sot:60", "--actions sot: unknown action"},
      {"--actions walk:40,sit:0", "segment 'sit:0' has no frames"},
      {"--actions walk:40,sit:20 --transition-frames 0", "--transition-frames: must be at least 1"},
      {"--action walk --transition-frames 5", "--transition-frames requires --actions"},
      {"--actions walk:40 --action walk", "excludes"},
      {"--action walk --start-pose " + clip_path + " --bones-from " + clip_path, "excludes"},
      {"--frames 60", "give one of --action ACTION or --actions ACTION:FRAMES"},
      {"--action walk --guidance 2", "--guidance: needs a model trained with the action dropped"},
      {"--action walk --guidance nan", "--guidance: must be a number in [0, 10]"},
  };
  for (const auto& [arguments, expected] : cases) {
    const auto result = test::run_posegen("generate " + arguments + out);
    EXPECT_NE(result.exit_code, 0) << arguments;
    EXPECT_NE(result.output.find(expected), std::string::npos) << arguments << "\n" << result.output;
    EXPECT_EQ(std::count(result.output.begin(), result.output.end(), '\n'), 1) << arguments << "\n" << result.output;
  }
}

TEST(CommandLine, GenerateWritesPerFrameLabelsForASequenceOfActions) {
  const std::string out = test::temp_path("control_sequence.npy"), labels = test::temp_path("control_sequence_labels.npy");
  const auto result = test::run_posegen("generate --actions walk:20,sit:30 --count 2 --out " + out);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("(walk > sit)"), std::string::npos) << result.output;
  EXPECT_EQ(read_npy(out).sizes(), (std::vector<int64_t>{2, 65, 72}));
  const auto written = read_npy(labels);
  ASSERT_EQ(written.sizes(), (std::vector<int64_t>{2, 65}));
  EXPECT_EQ(written[0][19].item<int64_t>(), 1);
  EXPECT_EQ(written[0][20].item<int64_t>(), kTransitionLabel);
  EXPECT_EQ(written[0][35].item<int64_t>(), 6);
  // The per-frame labels name the transition after its two actions.
  const ActionLabels named = read_action_labels(labels, 2, 65);
  EXPECT_EQ(named.captions[1], "walk > sit");
  EXPECT_EQ(named.per_frame[1][19], "walk");
  EXPECT_EQ(named.per_frame[1][20], "walk to sit");
  EXPECT_EQ(named.per_frame[1][34], "walk to sit");
  EXPECT_EQ(named.per_frame[1][35], "sit");
}

// --transition-frames sets how long each join lasts.
TEST(CommandLine, TheTransitionsLengthIsAnOption) {
  const std::string quick = test::temp_path("control_quick.npy");
  const auto result = test::run_posegen("generate --actions walk:20,sit:30,drink:10 --transition-frames 3 --out " + quick);
  ASSERT_EQ(result.exit_code, 0) << result.output;
  ASSERT_EQ(read_npy(quick).sizes(), (std::vector<int64_t>{1, 20 + 3 + 30 + 3 + 10, 72}));
  const auto labels = read_npy(test::temp_path("control_quick_labels.npy"))[0];
  for (const auto& [frame, label] : std::vector<std::pair<int, int64_t>>{
           {19, 1}, {20, kTransitionLabel}, {22, kTransitionLabel}, {23, 6}, {52, 6}, {53, kTransitionLabel}, {56, 4}})
    EXPECT_EQ(labels[frame].item<int64_t>(), label) << "frame " << frame;
}
