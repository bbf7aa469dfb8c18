// Dataset manifests: any folder of labelled (T, J, 3) clips, with its own skeleton,
// class names, unit and up axis, read and trained on without touching code.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "data/dataset.h"
#include "data/humanact12.h"
#include "data/npy.h"
#include "output/bvh.h"
#include "skeleton/kinematics.h"
#include "util/error.h"
#include "util/files.h"
#include "test_helpers.h"

using namespace posegen;
namespace fs = std::filesystem;

namespace {

const std::string kCmuSkeleton = std::string(POSEGEN_TEST_DATA_DIR) + "/cmu_mocap20.json";

// HumanAct12's axes (y down, metres) -> a z-up, centimetre file: the inverse of what a manifest
// with up_axis "z" and unit_scale 0.01 undoes.
torch::Tensor to_z_up_centimetres(const torch::Tensor& joints) {
  auto x = joints.select(-1, 0), y = joints.select(-1, 1), z = joints.select(-1, 2);
  return torch::stack({x, z, -y}, -1) * 100.0;
}

// A fresh folder holding `clips` and a manifest naming them; returns the manifest's path.
std::string write_dataset(const std::string& name, const std::vector<torch::Tensor>& clips,
                          const std::string& labels_csv, const nlohmann::json& manifest_fields) {
  const std::string dir = test::temp_path(name);
  fs::remove_all(dir);
  fs::create_directories(dir + "/clips");
  for (size_t i = 0; i < clips.size(); ++i) {
    char file[32];
    std::snprintf(file, sizeof file, "/clips/clip_%03zu.npy", i);
    write_npy(dir + file, clips[i]);
  }
  write_text_atomically(dir + "/labels.csv", labels_csv);
  nlohmann::json manifest = {{"name", name}, {"clips", "clips"}, {"labels", "labels.csv"}};
  manifest.update(manifest_fields);
  write_text_atomically(dir + "/dataset.json", manifest.dump(2));
  return dir + "/dataset.json";
}

// Plausible CMU-20 motion in HumanAct12's axes: FK of small rotations, 30 cm bones.
torch::Tensor cmu_motion(int frames, int seed) {
  torch::manual_seed(seed);
  const Skeleton skeleton = load_skeleton(kCmuSkeleton);
  auto poses = torch::randn({frames, skeleton.num_joints(), 3}, torch::kFloat64) * 0.3;
  poses.select(1, 0).copy_(torch::randn({frames, 3}, torch::kFloat64));
  return forward_kinematics(skeleton, poses, torch::full({skeleton.num_joints()}, 0.3, torch::kFloat64));
}

}  // namespace

TEST(DatasetManifest, CsvLabelsUnitsAndUpAxis) {
  std::vector<torch::Tensor> metres = {cmu_motion(12, 1), cmu_motion(9, 2), cmu_motion(15, 3)};
  std::vector<torch::Tensor> stored;
  for (const auto& clip : metres) stored.push_back(to_z_up_centimetres(clip));
  const std::string manifest_path = write_dataset(
      "csv_dataset", stored, "clip,action,subject\nclip_000,wave,7\nclip_001.npy,kick,8\nclip_002,wave,7\n",
      {{"skeleton", kCmuSkeleton}, {"classes", {"kick", "wave"}}, {"unit_scale", 0.01}, {"up_axis", "z"},
       {"crop_length", 40}});
  const MotionDataset dataset = load_dataset(read_dataset_manifest(manifest_path));
  EXPECT_EQ(dataset.name, "csv_dataset");
  EXPECT_EQ(dataset.skeleton.num_joints(), 20);
  EXPECT_EQ(dataset.class_names, (std::vector<std::string>{"kick", "wave"}));
  EXPECT_EQ(dataset.crop_length, 40);
  ASSERT_EQ(dataset.clips.size(), 3u);
  EXPECT_EQ(dataset.clips[0].label, 1);
  EXPECT_EQ(dataset.clips[1].label, 0);
  EXPECT_EQ(dataset.clips[1].info.subject, 8);
  // Back in metres and HumanAct12's axes, frame 0's root at the origin, to float64 rounding.
  for (size_t i = 0; i < metres.size(); ++i) {
    auto expected = metres[i] - metres[i].index({0, 0}).view({1, 1, 3});
    EXPECT_TRUE(torch::allclose(dataset.clips[i].joints, expected, 1e-12, 1e-12)) << i;
  }
  // Class names resolve for the commands that take --action.
  EXPECT_EQ(class_index("Wave", dataset.class_names), 1);
  EXPECT_ERROR_CONTAINING(class_index("walk", dataset.class_names), "unknown action (valid: kick, wave");
}

TEST(DatasetManifest, BadManifestsAndClipsAreOneClearError) {
  const std::vector<torch::Tensor> clips = {cmu_motion(5, 4), cmu_motion(6, 5)};
  const nlohmann::json cmu = {{"skeleton", kCmuSkeleton}, {"classes", {"a", "b"}}};
  const std::string good_csv = "clip,action\nclip_000,a\nclip_001,b\n";
  EXPECT_NO_THROW(load_dataset(read_dataset_manifest(write_dataset("ok", clips, good_csv, cmu))));

  nlohmann::json typo = cmu;
  typo["up"] = "z";
  EXPECT_ERROR_CONTAINING(read_dataset_manifest(write_dataset("typo", clips, good_csv, typo)),
                          "dataset.json: unknown dataset config key 'up'");
  nlohmann::json axis = cmu;
  axis["up_axis"] = "w";
  EXPECT_ERROR_CONTAINING(read_dataset_manifest(write_dataset("axis", clips, good_csv, axis)), "up_axis must be");
  EXPECT_ERROR_CONTAINING(read_dataset_manifest(write_dataset("no_classes", clips, good_csv,
                                                              {{"skeleton", kCmuSkeleton}})),
                          "a labels CSV needs the class names");
  nlohmann::json scale = cmu;
  scale["unit_scale"] = 0;
  EXPECT_ERROR_CONTAINING(read_dataset_manifest(write_dataset("scale", clips, good_csv, scale)), "unit_scale");

  const auto load = [&](const std::string& name, const std::vector<torch::Tensor>& data, const std::string& csv) {
    return load_dataset(read_dataset_manifest(write_dataset(name, data, csv, cmu)));
  };
  EXPECT_ERROR_CONTAINING(load("unlabelled", clips, "clip,action\nclip_000,a\n"), "clip_001.npy: has no label in");
  EXPECT_ERROR_CONTAINING(load("missing", clips, good_csv + "clip_009,a\n"), "labels clip clip_009, which is not in");
  EXPECT_ERROR_CONTAINING(load("unknown_action", clips, "clip,action\nclip_000,a\nclip_001,c\n"),
                          "labels.csv line 3: action 'c' is not one of the manifest's classes");
  EXPECT_ERROR_CONTAINING(load("header", clips, "name,label\nclip_000,a\n"), "header must name the columns clip and action");
  EXPECT_ERROR_CONTAINING(load("twice", clips, good_csv + "clip_000,b\n"), "clip clip_000 is labelled twice");
  // A labels CSV saved by a spreadsheet starts with a UTF-8 byte-order mark: read as if it had none.
  const MotionDataset marked = load("byte_order_mark", clips, "\xEF\xBB\xBF" + good_csv);
  EXPECT_EQ(marked.clips.size(), clips.size());
  // A number too large for a double names the manifest, not only the parser.
  const std::string huge = write_dataset("huge_number", clips, good_csv, cmu);
  write_text_atomically(huge, "{\"name\": \"x\", \"unit_scale\": 1e400}");
  EXPECT_ERROR_CONTAINING(read_dataset_manifest(huge), huge + ": not usable JSON");
  auto with_nan = clips;
  with_nan[1] = with_nan[1].clone();
  with_nan[1].index_put_({2, 3, 1}, std::nan(""));
  EXPECT_ERROR_CONTAINING(load("nan", with_nan, good_csv), "clip_001.npy: contains NaN or Inf");
  auto with_huge = clips;
  with_huge[0] = with_huge[0].clone();
  with_huge[0].index_put_({4, 11, 2}, -3e300);
  EXPECT_ERROR_CONTAINING(load("huge", with_huge, good_csv), "clip_000.npy: frame 4, joint 11: value -3e+300 is beyond 1e+06");
  auto wrong_joints = clips;
  wrong_joints[0] = torch::zeros({5, 24, 3}, torch::kFloat64);
  EXPECT_ERROR_CONTAINING(load("joints", wrong_joints, good_csv), "clip_000.npy: expected shape (T, 20, 3)");
}

TEST(DatasetManifest, HumanAct12IsOneManifest) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string dir = shared + "/data/HumanAct12";
  // The shipped manifest and --data DIR read the same clips, labels and class names.
  const MotionDataset from_dir = load_humanact12(dir);
  DatasetManifest shipped = read_dataset_manifest(std::string(POSEGEN_SOURCE_DIR) + "/datasets/humanact12.json");
  shipped.clips = dir;  // the shipped one points at ../shared beside the checkout; CI's may differ
  const MotionDataset from_manifest = load_dataset(shipped);
  EXPECT_EQ(from_manifest.class_names, coarse_action_names());
  ASSERT_EQ(from_manifest.clips.size(), from_dir.clips.size());
  for (size_t i = 0; i < from_dir.clips.size(); i += 97) {
    EXPECT_EQ(from_manifest.clips[i].label, from_dir.clips[i].label);
    EXPECT_TRUE(torch::equal(from_manifest.clips[i].joints, from_dir.clips[i].joints));
  }
  EXPECT_NO_THROW(check_published_humanact12(from_manifest, dir));
}

// A folder of BVH clips from one rig, as mocap libraries ship them (here CMU-20 in centimetres, z
// up): `convert --to skeleton` makes the manifest's skeleton from one file, and the clips load as
// .npy clips do, by that skeleton's joint names, with unit_scale and up_axis applied the same way.
TEST(DatasetManifest, BvhClipsReadByASkeletonMadeFromTheirHierarchy) {
  const std::vector<torch::Tensor> metres = {cmu_motion(12, 1), cmu_motion(9, 2), cmu_motion(15, 3)};
  const std::string dir = test::temp_path("bvh_dataset");
  fs::remove_all(dir);
  fs::create_directories(dir + "/clips");
  const Skeleton cmu = load_skeleton(kCmuSkeleton);
  for (size_t i = 0; i < metres.size(); ++i)
    write_bvh(dir + "/clips/clip_00" + std::to_string(i) + ".bvh", cmu, metres[i] * 100.0, 120, "z");
  const auto made = test::run_posegen("convert " + dir + "/clips/clip_000.bvh --to skeleton --out " + dir + "/rig.json");
  ASSERT_EQ(made.exit_code, 0) << made.output;
  EXPECT_NE(made.output.find("skeleton 'clip_000' of 20 joints in 5 chains"), std::string::npos) << made.output;
  write_text_atomically(dir + "/labels.csv", "clip,action\nclip_000,wave\nclip_001.bvh,kick\nclip_002,wave\n");
  const nlohmann::json manifest = {{"name", "bvh"},         {"clips", "clips"},     {"labels", "labels.csv"},
                                   {"skeleton", "rig.json"}, {"classes", {"kick", "wave"}}, {"unit_scale", 0.01},
                                   {"up_axis", "z"}};
  write_text_atomically(dir + "/dataset.json", manifest.dump(2));
  const MotionDataset dataset = load_dataset(read_dataset_manifest(dir + "/dataset.json"));
  ASSERT_EQ(dataset.clips.size(), 3u);
  EXPECT_EQ(dataset.clips[1].label, 0);
  ASSERT_EQ(dataset.skeleton.num_joints(), 20);
  for (size_t i = 0; i < metres.size(); ++i) {
    const auto expected = metres[i] - metres[i].index({0, 0}).view({1, 1, 3});
    for (int j = 0; j < 20; ++j) {
      const auto at = std::find(cmu.joint_names.begin(), cmu.joint_names.end(), dataset.skeleton.joint_names[j]);
      ASSERT_NE(at, cmu.joint_names.end()) << dataset.skeleton.joint_names[j];
      EXPECT_LT((dataset.clips[i].joints.select(1, j) - expected.select(1, at - cmu.joint_names.begin())).abs().max().item<double>(),
                1e-6)
          << i << " " << cmu.joint_names[j];
    }
  }
  // 120 fps taken to 40 fps: every third frame, the first kept.
  nlohmann::json every_third = manifest;
  every_third["frame_step"] = 3;
  write_text_atomically(dir + "/every_third.json", every_third.dump(2));
  const MotionDataset slower = load_dataset(read_dataset_manifest(dir + "/every_third.json"));
  for (size_t i = 0; i < metres.size(); ++i) {
    const auto kept = torch::arange(0, metres[i].size(0), 3, torch::kLong);
    EXPECT_TRUE(torch::equal(slower.clips[i].joints, dataset.clips[i].joints.index_select(0, kept))) << i;
  }
  every_third["frame_step"] = 0;
  write_text_atomically(dir + "/every_third.json", every_third.dump(2));
  EXPECT_ERROR_CONTAINING(read_dataset_manifest(dir + "/every_third.json"),
                          "every_third.json: dataset key 'frame_step' must be at least 1");
  // A take at another frame rate would be thinned like the others and train at another speed.
  write_bvh(dir + "/clips/clip_003.bvh", cmu, metres[0] * 100.0, 60, "z");
  write_text_atomically(dir + "/labels.csv", "clip,action\nclip_000,wave\nclip_001,kick\nclip_002,wave\nclip_003,kick\n");
  EXPECT_ERROR_CONTAINING(load_dataset(read_dataset_manifest(dir + "/dataset.json")),
                          "clip_003.bvh: 60 fps (Frame Time 0.0166667 s), while clip_000.bvh is 120 fps: a dataset's BVH "
                          "clips must share one frame rate");
  write_bvh(dir + "/clips/clip_003.bvh", cmu, metres[0] * 100.0, 119.88, "z");  // NTSC's 120 is the same rate
  EXPECT_EQ(load_dataset(read_dataset_manifest(dir + "/dataset.json")).clips.size(), 4u);
  write_npy(dir + "/clips/clip_001.npy", metres[1]);
  EXPECT_ERROR_CONTAINING(load_dataset(read_dataset_manifest(dir + "/dataset.json")),
                          "clips: holds both clip_001.bvh and clip_001.npy: which is the clip?");
}

// The "done when", as a new user would go: a folder of clips on another skeleton (CMU's
// 20 joints, re-jointed from HumanAct12), centimetres, z up, three classes of their own in a
// labels CSV; train, sample, render, export BVH and evaluate with a recognizer trained on it.
TEST(DatasetManifest, SecondDatasetEndToEndFromTheCommandLine) {
  POSEGEN_REQUIRE_SHARED(shared);
  const MotionDataset humanact12 = load_humanact12(shared + "/data/HumanAct12");
  // CMU-20 joint j is SMPL-24 joint kFromSmpl[j]: the same chains, spine1 and spine2 merged away.
  const std::vector<int64_t> from_smpl = {0, 9, 12, 15, 13, 16, 18, 20, 14, 17, 19, 21, 1, 4, 7, 10, 2, 5, 8, 11};
  const std::vector<std::pair<std::string, std::string>> classes = {{"walk", "walking"}, {"run", "running"},
                                                                    {"jump", "jumping"}};
  std::vector<torch::Tensor> clips;
  std::string csv = "clip,action,subject\n";
  for (const auto& [source, target] : classes) {
    const int label = action_index(source, LabelLevel::coarse);
    int taken = 0;
    for (const Clip& clip : humanact12.clips) {
      if (clip.label != label || taken == 8) continue;
      char name[32];
      std::snprintf(name, sizeof name, "clip_%03zu", clips.size());
      csv += std::string(name) + "," + target + "," + std::to_string(clip.info.subject) + "\n";
      clips.push_back(to_z_up_centimetres(clip.joints.index_select(1, torch::tensor(from_smpl))));
      ++taken;
    }
  }
  const std::string manifest = write_dataset(
      "cmu20_dataset", clips, csv,
      {{"skeleton", kCmuSkeleton}, {"classes", {"walking", "running", "jumping"}}, {"unit_scale", 0.01},
       {"up_axis", "z"}, {"crop_length", 40}});
  const std::string dir = fs::path(manifest).parent_path().string();
  const auto run = [](const std::string& arguments) {
    auto result = test::run_posegen(arguments);
    EXPECT_EQ(result.exit_code, 0) << arguments << "\n" << result.output;
    return result.output;
  };
  EXPECT_NE(run("data --dataset " + manifest).find("clips: 24"), std::string::npos);
  run("train --preset proposed-plus --dataset " + manifest + " --out " + dir + "/run --iters 3 --batch-size 8 --log-every 1");
  const auto config = nlohmann::json::parse(read_file(dir + "/run/config.json")).at("config");
  EXPECT_EQ(config["model"]["num_joints"], 20);
  EXPECT_EQ(config["model"]["actions"], nlohmann::json({"walking", "running", "jumping"}));
  EXPECT_EQ(config["training"]["frames"], 40);  // the manifest's crop length
  // --print-config shows the same fitted config, without training.
  const auto printed = nlohmann::json::parse(run("train --preset proposed-plus --dataset " + manifest + " --print-config"));
  EXPECT_EQ(printed["model"], config["model"]);
  EXPECT_EQ(printed["training"]["frames"], 40);

  run("generate --model " + dir + "/run --action running --count 3 --frames 30 --out " + dir + "/samples.npy");
  EXPECT_EQ(read_npy(dir + "/samples.npy").sizes(), (std::vector<int64_t>{3, 30, 60}));
  EXPECT_EQ(read_npy(dir + "/samples_labels.npy")[0].item<int64_t>(), 1);
  const auto unknown = test::run_posegen("generate --model " + dir + "/run --action walk --out " + dir + "/x.npy");
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_NE(unknown.output.find("valid: walking, running, jumping"), std::string::npos) << unknown.output;

  run("render --model " + dir + "/run --action jumping --frames 20 --out " + dir + "/jumping.png");
  EXPECT_EQ(read_file(dir + "/jumping.png").substr(1, 3), "PNG");
  run("export " + dir + "/samples.npy --skeleton " + kCmuSkeleton + " --bvh " + dir + "/samples.bvh");
  EXPECT_NE(read_file(dir + "/samples.bvh").find("left_forearm"), std::string::npos);
  // Captions in this dataset's class names, not HumanAct12's.
  run("report --motions " + dir + "/samples.npy --labels " + dir + "/samples_labels.npy --dataset " + manifest +
      " --out " + dir + "/report.html");
  EXPECT_NE(read_file(dir + "/report.html").find("\"names\":[\"running\",\"running\",\"running\"]"), std::string::npos);

  run("train-recognizer --dataset " + manifest + " --out " + dir + "/recognizer --iters 3 --batch-size 8 "
      "--holdout-subjects none");
  // The recognizer trains and scores on the manifest's crop length, as evaluation feeds it.
  const auto recognizer = nlohmann::json::parse(read_file(dir + "/recognizer/config.json")).at("config");
  EXPECT_EQ(recognizer["training"]["frames"], 40);
  run("evaluate --model " + dir + "/run --dataset " + manifest + " --recognizer " + dir +
      "/recognizer --samples 12 --replications 2 --json " + dir + "/evaluation.json");
  const auto evaluation = nlohmann::json::parse(read_file(dir + "/evaluation.json"));
  EXPECT_EQ(evaluation["settings"]["dataset"], "cmu20_dataset");
  EXPECT_EQ(evaluation["settings"]["classes"], 3);
  EXPECT_EQ(evaluation["settings"]["frames"], 40);  // the manifest's crop length, as training used
  for (const char* metric : {"fid", "accuracy", "diversity", "multimodality", "first_frame_diversity"})
    EXPECT_TRUE(evaluation["metrics"].contains(metric)) << metric;
  EXPECT_FALSE(evaluation["metrics"].contains("fid_gcn"));  // would repeat fid: the recognizer is the extractor
  EXPECT_TRUE(evaluation["per_class"].contains("jumping"));
  // The HumanAct12 classifier does not fit three classes: one clear error.
  const auto mismatch = test::run_posegen("evaluate --model " + dir + "/run --dataset " + manifest + " --classifier " +
                                          shared + "/models/action2motion/action_recognition_model_humanact12.tar");
  EXPECT_EQ(mismatch.exit_code, 1);
  EXPECT_NE(mismatch.output.find("has 12 classes; the data set 3"), std::string::npos) << mismatch.output;
}
