#include <gtest/gtest.h>

#include "data/humanact12.h"
#include "skeleton/kinematics.h"
#include "test_helpers.h"
#include "util/error.h"

using namespace posegen;

namespace {

// Loading all 1191 clips takes about a second; share it across the tests.
const MotionDataset& real_dataset() {
  static const MotionDataset dataset = load_humanact12(test::humanact12_dir());
  return dataset;
}

}  // namespace

TEST(ClipNames, ParsesLabelsFromTheName) {
  const ClipInfo info = parse_clip_name("P12G01R03F1234T1300A0503.npy");
  EXPECT_EQ(info.subject, 12);
  EXPECT_EQ(info.action_code, 503);
  EXPECT_EQ(info.coarse_label, 4);  // drink
  EXPECT_EQ(fine_action_names()[info.fine_label], "drink_cup_righthand");
  // The same clip as BVH (a dataset manifest's clips may be .bvh files with HumanAct12's names).
  EXPECT_EQ(parse_clip_name("P12G01R03F1234T1300A0503.bvh").fine_label, info.fine_label);
  EXPECT_THROW(parse_clip_name("P12G01R03F1234T1300A0503.txt"), Error);
  EXPECT_THROW(parse_clip_name("clip.npy"), Error);
  EXPECT_THROW(parse_clip_name("P01G01R01F0001T0064A1301.npy"), Error);
  // A run of digits too long for an int is a bad name, not an std::out_of_range from stoi.
  EXPECT_THROW(parse_clip_name("P99999999999G01R01F0001T0064A0101.npy"), Error);
  // The message names the file's full path where the caller knows it.
  try {
    parse_clip_name("clip.npy", "/data/mine/clip.npy");
    ADD_FAILURE() << "clip.npy was parsed";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("/data/mine/clip.npy: not a HumanAct12 clip name", 0), 0u) << e.what();
  }
}

TEST(ActionNames, NamesAndIndicesResolve) {
  EXPECT_EQ(action_index("walk", LabelLevel::coarse), 1);
  EXPECT_EQ(action_index("turn steering wheel", LabelLevel::coarse), 8);
  EXPECT_EQ(action_index("11", LabelLevel::coarse), 11);
  EXPECT_EQ(fine_action_names().size(), 34u);
  EXPECT_EQ(fine_action_codes().size(), 34u);
  try {
    action_index("moonwalk", LabelLevel::coarse);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("moonwalk"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("boxing"), std::string::npos);  // lists the valid names
  }
  EXPECT_THROW(action_index("12", LabelLevel::coarse), Error);
}

TEST(Crop, ReoffsetsAndPads) {
  auto clip = torch::arange(5 * 24 * 3, torch::kFloat64).reshape({5, 24, 3});
  auto long_crop = crop_clip(clip, 3, 1);
  EXPECT_EQ(long_crop.size(0), 3);
  EXPECT_EQ(long_crop[0][0].abs().sum().item<double>(), 0.0);
  EXPECT_TRUE(torch::allclose(long_crop[2], clip[3] - clip[1][0]));
  auto padded = crop_clip(clip, 8, 0);
  EXPECT_EQ(padded.size(0), 8);
  EXPECT_TRUE(torch::equal(padded[7], padded[4]));
  EXPECT_TRUE(torch::equal(padded[5], clip[4] - clip[0][0]));
}

TEST(RealData, SummaryMatchesThePublishedCounts) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset& dataset = real_dataset();
  EXPECT_EQ(dataset.clips.size(), 1191u);
  EXPECT_EQ(dataset.num_frames(), 90099);
  std::vector<int> counts(12, 0);
  for (const auto& clip : dataset.clips) ++counts[clip.info.coarse_label];
  EXPECT_EQ(counts, (std::vector<int>{215, 47, 50, 94, 88, 218, 54, 77, 56, 61, 140, 91}));
  for (const auto& clip : dataset.clips) ASSERT_EQ(clip.joints[0][0].abs().sum().item<double>(), 0.0) << clip.path;
  const std::string summary = dataset_summary(dataset);
  EXPECT_NE(summary.find("clips: 1191"), std::string::npos);
  EXPECT_NE(summary.find("frames: 90099"), std::string::npos);
  EXPECT_NO_THROW(check_published_humanact12(dataset, "HumanAct12"));
  // A folder missing clips, as a partial download would be, is told apart in one line.
  MotionDataset partial = dataset;
  partial.clips.resize(1000);
  try {
    check_published_humanact12(partial, "download/");
    ADD_FAILURE() << "a partial folder passed the check";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "download/: 1000 clips (the published HumanAct12 has 1191)");
  }
  auto result = test::run_posegen("data --data " + shared + "/data/HumanAct12");
  EXPECT_EQ(result.exit_code, 0);
  EXPECT_NE(result.output.find("matches the published HumanAct12"), std::string::npos) << result.output;
}

// Every clip lands in a bin of `posegen data`'s length histogram, however long.
TEST(DatasetSummary, LengthHistogramCountsEveryClip) {
  MotionDataset dataset;
  dataset.skeleton = humanact12_skeleton();
  dataset.class_names = coarse_action_names();
  for (int frames : {10, 450, 600, 2000}) {
    Clip clip;
    clip.joints = torch::rand({frames, 24, 3}, torch::kFloat64);
    dataset.clips.push_back(clip);
  }
  const std::string summary = dataset_summary(dataset);
  EXPECT_NE(summary.find("[500, inf)     2"), std::string::npos) << summary;
  EXPECT_NE(summary.find("[300, 500)     1"), std::string::npos) << summary;
  EXPECT_THROW(check_published_humanact12(dataset, "four clips"), Error);
}

TEST(RealData, InverseThenForwardKinematicsReproducesEveryClip) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset& dataset = real_dataset();
  const Skeleton& skeleton = dataset.skeleton;
  double worst64 = 0, worst32 = 0;
  std::string worst_clip;
  for (const auto& clip : dataset.clips) {
    auto lengths = bone_lengths(skeleton, clip.joints);
    auto back64 = forward_kinematics(skeleton, inverse_kinematics(skeleton, clip.joints), lengths);
    const double error64 = (back64 - clip.joints).abs().max().item<double>();
    auto joints32 = clip.joints.to(torch::kFloat32);
    auto back32 = forward_kinematics(skeleton, inverse_kinematics(skeleton, joints32), bone_lengths(skeleton, joints32));
    const double error32 = (back32 - joints32).abs().max().item<double>();
    if (error64 > worst64) worst64 = error64, worst_clip = clip.path;
    worst32 = std::max(worst32, error32);
  }
  EXPECT_LT(worst64, 1e-4) << worst_clip;
  EXPECT_LT(worst32, 1e-3);
  std::cout << "IK->FK max error over 1191 clips: float64 " << worst64 << " m, float32 " << worst32 << " m\n";
}

TEST(RealData, SamplerIsSeededAndFollowsTheCropProtocol) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset& dataset = real_dataset();
  ClipSampler a(dataset, 60, 42), b(dataset, 60, 42), c(dataset, 60, 43);
  auto batch_a = a.next(16);
  auto batch_b = b.next(16);
  EXPECT_TRUE(torch::equal(batch_a.joints, batch_b.joints));
  EXPECT_TRUE(torch::equal(batch_a.labels, batch_b.labels));
  EXPECT_FALSE(torch::equal(batch_a.joints, c.next(16).joints));
  EXPECT_EQ(batch_a.joints.sizes(), (std::vector<int64_t>{16, 60, 24, 3}));
  // Every crop starts at the origin.
  EXPECT_EQ(batch_a.joints.select(1, 0).select(1, 0).abs().max().item<float>(), 0.0f);
  // Saving and restoring the state continues the same sequence.
  const std::string state = a.state();
  auto next_a = a.next(4);
  b.set_state(state);
  EXPECT_TRUE(torch::equal(next_a.joints, b.next(4).joints));
  // A worker's rows of a batch are those rows of the whole batch, and it draws as the whole would.
  b.set_state(state);
  auto rows = b.next_rows(4, 1, 2);
  EXPECT_TRUE(torch::equal(rows.joints, next_a.joints.narrow(0, 1, 2)));
  EXPECT_TRUE(torch::equal(rows.labels, next_a.labels.narrow(0, 1, 2)));
  EXPECT_EQ(rows.starts, std::vector<int64_t>(next_a.starts.begin() + 1, next_a.starts.begin() + 3));
  EXPECT_EQ(b.state(), a.state());
  // The sampler's one-loop crop is crop_clip's, rounded to float32, bit for bit: crops of 60
  // frames and of 400, longer than most clips, so padded with their last frame.
  for (const int length : {60, 400}) {
    ClipSampler sampler(dataset, length, 7);
    const auto batch = sampler.next(32);
    std::vector<torch::Tensor> crops;
    for (size_t r = 0; r < batch.clip_indices.size(); ++r)
      crops.push_back(crop_clip(dataset.clips[batch.clip_indices[r]].joints, length, batch.starts[r]));
    EXPECT_TRUE(torch::equal(batch.joints, torch::stack(crops).to(torch::kFloat32))) << "length " << length;
  }
}
