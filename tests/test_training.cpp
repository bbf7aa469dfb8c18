#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <tuple>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "data/npy.h"
#include "models/sampling.h"
#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "test_helpers.h"
#include "training/adam.h"
#include "training/generator_training.h"
#include "training/prior_fit.h"
#include "util/config_json.h"
#include "util/error.h"

using namespace posegen;
namespace fs = std::filesystem;

namespace {

// Clips of random but smooth motion, so these tests run without ../shared.
MotionDataset synthetic_dataset(int clips) {
  MotionDataset dataset;
  dataset.skeleton = humanact12_skeleton();
  dataset.class_names = coarse_action_names();
  torch::manual_seed(9);
  for (int i = 0; i < clips; ++i) {
    const int frames = 30 + 7 * i;
    auto start = torch::randn({1, 24, 3}, torch::kFloat64) * 0.4;
    auto velocity = torch::randn({1, 24, 3}, torch::kFloat64) * 0.01;
    auto time = torch::arange(frames, torch::kFloat64).view({frames, 1, 1});
    auto poses = start + velocity * time;
    auto joints = forward_kinematics(dataset.skeleton, poses, torch::full({24}, 0.2, torch::kFloat64));
    Clip clip;
    clip.label = clip.info.coarse_label = i % 12;
    clip.joints = joints - joints.index({0, 0}).view({1, 1, 3});
    dataset.clips.push_back(clip);
  }
  return dataset;
}

std::string fresh_dir(const std::string& name) {
  const std::string dir = test::temp_path(name);
  fs::remove_all(dir);
  return dir;
}

std::vector<torch::Tensor> checkpoint_parameters(const std::string& dir) {
  TrainedGenerator trained = load_generator(dir, torch::kCPU);
  std::vector<torch::Tensor> params;
  for (const auto& p : trained.model->parameters()) params.push_back(p.detach().clone());
  return params;
}

TrainConfig small_training() {
  TrainConfig train;
  train.batch_size = 8;
  train.frames = 20;
  train.seed = 5;
  return train;
}

// The losses of a fresh task's first batch, by name.
std::map<std::string, double> first_batch_losses(const std::string& preset, const TrainConfig& train,
                                                 const MotionDataset& data) {
  GeneratorTrainingTask task(model_preset(preset), train, data, torch::kCPU);
  std::map<std::string, double> values;
  for (const auto& [name, loss] : task.compute_losses()) values[name] = loss.item<double>();
  return values;
}

// Trains `preset` with `train` for `iterations` into a fresh run folder; returns the loop's
// config, so that a test can resume the run or train another task into it.
LoopConfig trained_run(const std::string& preset, const TrainConfig& train, const MotionDataset& dataset,
                       const std::string& name, int iterations, int log_every = LoopConfig{}.log_every) {
  LoopConfig loop;
  loop.iterations = iterations;
  loop.log_every = log_every;
  loop.quiet = true;
  loop.out_dir = fresh_dir(name);
  GeneratorTrainingTask task(model_preset(preset), train, dataset, torch::kCPU);
  run_training(task, loop);
  return loop;
}

// Running `task`'s loop fails with an Error whose message contains `fragment`.
void expect_training_error(GeneratorTrainingTask& task, const LoopConfig& loop, const std::string& fragment) {
  try {
    run_training(task, loop);
    ADD_FAILURE() << "expected an error containing: " << fragment;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

// A generator of `preset` trained 2 iterations on `dataset`, loaded back from its run folder.
TrainedGenerator briefly_trained(const std::string& preset, const MotionDataset& dataset, const std::string& name) {
  return load_generator(trained_run(preset, small_training(), dataset, name, 2).out_dir, torch::kCPU);
}

}  // namespace

// The one-pass step is libtorch's Adam bit for bit: with and without weight decay, at lengths
// that leave a tail after the 16-lane blocks, gradients from 1e-3 to 1 (in some steps), a
// parameter with no gradient (skipped by both), after a hand-over of libtorch's state mid-run
// (a checkpoint saved by the old trainer resumes), and a non-contiguous gradient (libtorch's step).
TEST(FusedAdam, IsLibtorchsAdamBitForBit) {
  for (const double weight_decay : {0.0, 1e-5}) {
    torch::manual_seed(3);
    const std::vector<std::vector<int64_t>> shapes{{384, 128}, {384}, {69, 69}, {7}, {3, 5, 2}};
    std::vector<torch::Tensor> reference, fused;
    for (const auto& shape : shapes) {
      reference.push_back(torch::randn(shape).requires_grad_());
      fused.push_back(reference.back().detach().clone().requires_grad_());
    }
    const auto options = torch::optim::AdamOptions(2e-4).betas({0.9, 0.999}).weight_decay(weight_decay);
    torch::optim::Adam libtorch_adam(reference, options);
    // The fused optimiser takes over libtorch's state after step 20, as a resumed run would.
    torch::optim::Adam first_steps(fused, options);
    std::optional<FusedAdam> fused_adam;
    for (int step = 1; step <= 120; ++step) {
      for (size_t i = 0; i < shapes.size(); ++i) {
        if (i == 3 && step % 5 == 0) {  // no gradient this step
          reference[i].mutable_grad() = torch::Tensor();
          fused[i].mutable_grad() = torch::Tensor();
          continue;
        }
        auto gradient = torch::randn(shapes[i]) * (step % 7 == 0 ? 1e-3 : 1.0);
        reference[i].mutable_grad() = gradient.clone();
        fused[i].mutable_grad() = gradient.clone();
      }
      if (step == 100) {  // a transposed copy's transpose: the same values, not contiguous
        fused[0].mutable_grad() = fused[0].grad().t().contiguous().t();
        ASSERT_FALSE(fused[0].grad().is_contiguous());
      }
      libtorch_adam.step();
      if (step <= 20) {
        first_steps.step();
      } else {
        if (!fused_adam) {
          std::stringstream saved;
          torch::serialize::OutputArchive archive;
          first_steps.save(archive);
          archive.save_to(saved);
          torch::serialize::InputArchive loaded;
          loaded.load_from(saved);
          fused_adam.emplace(fused, options);
          fused_adam->load(loaded);
        }
        fused_adam->step();
      }
      for (size_t i = 0; i < shapes.size(); ++i)
        ASSERT_TRUE(torch::equal(reference[i].detach(), fused[i].detach()))
            << "weight decay " << weight_decay << ", step " << step << ", parameter " << i << ": max difference "
            << (reference[i] - fused[i]).abs().max().item<float>();
    }
  }
}

// The loss is recon + lambda_kld * kld + lambda_kld_f * kld_f with the configured weights, in the
// step's own losses and in every logged row (weights away from the presets' 0.001, so a total that
// ignored either weight, or swapped them, would differ).
// A crop longer than every clip is refused before the sampler pads the data set to it (which took
// memory without bound and printed nothing); a crop of the longest clip's length still trains.
TEST(Losses, CropsLongerThanEveryClipAreRefused) {
  const MotionDataset dataset = synthetic_dataset(4);  // clips of 30, 37, 44 and 51 frames
  TrainConfig train = small_training();
  train.frames = 100000;
  EXPECT_ERROR_CONTAINING(GeneratorTrainingTask(model_preset("a2m"), train, dataset, torch::kCPU),
                          "training.frames: 100000 frames is longer than the data set's longest clip (51 frames)");
  train.frames = 51;
  EXPECT_NO_THROW(GeneratorTrainingTask(model_preset("a2m"), train, dataset, torch::kCPU));
}

// Values no run could use are refused before any data is read, in one line naming the option.
TEST(CommandLine, BadSeedsThreadsAndGroupsAreRefusedBeforeTheDataLoads) {
  const std::string out = test::temp_path("refused_run");
  const std::string train = "train --preset a2m --data /nonexistent --out " + out + " ";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {train + "--seed -1", "training config key 'seed' must be a whole number at least 0, got -1"},
      {train + "--world-size 0", "--world-size 0: must be at least 1"},
      {train + "--rank 1", "--rank 1: must lie in [0, 1)"},
      {train + "--rank 2 --world-size 2 --master 127.0.0.1:1", "--rank 2: must lie in [0, 2)"},
      {train + "--master 127.0.0.1:29500", "--master: joins a group"},
      {train + "--workers 0", "--workers 0: must be at least 1"},
      {"--threads -1 " + train, "--threads"},
  };
  for (const auto& [arguments, expected] : cases) {
    const auto result = test::run_posegen(arguments);
    EXPECT_EQ(result.exit_code, 1) << arguments << "\n" << result.output;
    EXPECT_NE(result.output.find(expected), std::string::npos) << arguments << "\n" << result.output;
    EXPECT_EQ(result.output.find("/nonexistent"), std::string::npos) << arguments << ": read the data first\n" << result.output;
    EXPECT_EQ(std::count(result.output.begin(), result.output.end(), '\n'), 1) << arguments << "\n" << result.output;
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST(Losses, TotalIsReconPlusTheConfiguredWeightsTimesTheKlTerms) {
  const MotionDataset dataset = synthetic_dataset(16);
  TrainConfig train = small_training();
  train.lambda_kld = 0.37;
  train.lambda_kld_f = 0.23;
  const auto expected_total = [&](double recon, double kld, double kld_f) {
    return recon + train.lambda_kld * kld + train.lambda_kld_f * kld_f;
  };
  GeneratorTrainingTask task(model_preset("proposed"), train, dataset, torch::kCPU);
  const auto losses = task.compute_losses();
  const double recon = losses.at("recon").item<double>(), kld = losses.at("kld").item<double>(),
               kld_f = losses.at("kld_f").item<double>();
  ASSERT_GT(kld, 0.0);
  ASSERT_GT(kld_f, 0.0);
  EXPECT_NEAR(losses.at("total").item<double>(), expected_total(recon, kld, kld_f), 1e-5 * expected_total(recon, kld, kld_f));

  const LoopConfig loop = trained_run("proposed", train, dataset, "losses_weighted", 3, 1);
  std::ifstream log(loop.out_dir + "/log.csv");
  std::string line;
  std::getline(log, line);
  ASSERT_EQ(line.rfind("iteration,total,recon,kld,kld_f", 0), 0u) << line;
  int rows = 0;
  while (std::getline(log, line)) {
    std::vector<double> values;
    std::stringstream cells(line);
    for (std::string cell; std::getline(cells, cell, ',');) values.push_back(std::stod(cell));
    ASSERT_GE(values.size(), 5u) << line;
    EXPECT_NEAR(values[1], expected_total(values[2], values[3], values[4]), 1e-5 * values[1]) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 3);
}

TEST(Resume, TwoHalvesEqualOneRunBitForBit) {
  const MotionDataset dataset = synthetic_dataset(16);
  for (const std::string preset : {"a2m", "proposed"}) {
    LoopConfig loop;
    loop.iterations = 6;
    loop.checkpoint_every = 3;
    loop.log_every = 1;
    loop.quiet = true;
    loop.out_dir = fresh_dir("resume_full_" + preset);
    {
      GeneratorTrainingTask task(model_preset(preset), small_training(), dataset, torch::kCPU);
      run_training(task, loop);
    }
    LoopConfig first_half = loop;
    first_half.iterations = 3;
    first_half.out_dir = fresh_dir("resume_half_" + preset);
    {
      GeneratorTrainingTask task(model_preset(preset), small_training(), dataset, torch::kCPU);
      run_training(task, first_half);
    }
    LoopConfig second_half = loop;
    second_half.out_dir = first_half.out_dir;
    second_half.resume = true;
    {
      // A fresh process state: different global seed, new task.
      torch::manual_seed(12345);
      GeneratorTrainingTask task(model_preset(preset), small_training(), dataset, torch::kCPU);
      run_training(task, second_half);
    }
    auto full = checkpoint_parameters(loop.out_dir), resumed = checkpoint_parameters(second_half.out_dir);
    ASSERT_EQ(full.size(), resumed.size());
    for (size_t i = 0; i < full.size(); ++i) EXPECT_TRUE(torch::equal(full[i], resumed[i])) << preset << " parameter " << i;
    EXPECT_EQ(read_file(loop.out_dir + "/log.csv").substr(0, 400).size() > 0, true);
    // The logs agree on every loss (the speed column differs).
    auto losses = [](const std::string& dir) {
      std::ifstream in(dir + "/log.csv");
      std::string line, out;
      while (std::getline(in, line)) out += line.substr(0, line.rfind(',')) + "\n";
      return out;
    };
    EXPECT_EQ(losses(loop.out_dir), losses(second_half.out_dir)) << preset;
    EXPECT_TRUE(fs::exists(loop.out_dir + "/loss.png"));
    EXPECT_TRUE(fs::exists(loop.out_dir + "/config.json"));
  }
}

// training.weight_average_decay: the run keeps the moving average of its weights (recomputed here
// from each step's weights), resumes it bit for bit, samples with it, and packages either set.
TEST(WeightAverage, IsTheWeightsMovingAverageResumesAndIsWhatTheRunSamplesWith) {
  const MotionDataset dataset = synthetic_dataset(12);
  TrainConfig train = small_training();
  train.weight_average_decay = 0.5;
  GeneratorTrainingTask task(model_preset("a2m"), train, dataset, torch::kCPU);
  std::vector<torch::Tensor> expected;
  for (const auto& weight : task.model()->parameters()) expected.push_back(weight.detach().clone());
  for (int n = 0; n < 4; ++n) {
    task.train_step();
    const double decay = std::min(0.5, (1.0 + n) / (10.0 + n));
    const auto weights = task.model()->parameters();
    for (size_t i = 0; i < weights.size(); ++i) expected[i] = decay * expected[i] + (1 - decay) * weights[i].detach();
  }
  const auto averages = task.average_model()->parameters(), weights = task.model()->parameters();
  ASSERT_EQ(averages.size(), expected.size());
  for (size_t i = 0; i < averages.size(); ++i) EXPECT_TRUE(torch::allclose(averages[i], expected[i], 1e-5, 1e-7)) << i;
  EXPECT_FALSE(torch::equal(averages[0], weights[0]));

  LoopConfig loop;
  loop.iterations = 4;
  loop.checkpoint_every = 2;
  loop.quiet = true;
  loop.out_dir = fresh_dir("average_full");
  {
    GeneratorTrainingTask full(model_preset("a2m"), train, dataset, torch::kCPU);
    run_training(full, loop);
  }
  LoopConfig half = loop;
  half.iterations = 2;
  half.out_dir = fresh_dir("average_resumed");
  {
    GeneratorTrainingTask first(model_preset("a2m"), train, dataset, torch::kCPU);
    run_training(first, half);
  }
  half.iterations = 4;
  half.resume = true;
  {
    GeneratorTrainingTask second(model_preset("a2m"), train, dataset, torch::kCPU);
    run_training(second, half);
  }
  const auto run_average = checkpoint_parameters(loop.out_dir), resumed_average = checkpoint_parameters(half.out_dir);
  for (size_t i = 0; i < run_average.size(); ++i) EXPECT_TRUE(torch::equal(run_average[i], resumed_average[i])) << i;
  std::vector<torch::Tensor> run_last;
  for (const auto& weight : load_generator(loop.out_dir, torch::kCPU, "", GeneratorWeights::last).model->parameters())
    run_last.push_back(weight.detach().clone());
  EXPECT_FALSE(torch::equal(run_last[0], run_average[0]));

  const std::string average_package = fresh_dir("average_package"), last_package = fresh_dir("average_package_last");
  EXPECT_NE(package_generator(loop.out_dir, average_package).find("moving average"), std::string::npos);
  EXPECT_NE(package_generator(loop.out_dir, last_package, GeneratorWeights::last).find("last weights"), std::string::npos);
  const auto packaged_average = checkpoint_parameters(average_package), packaged_last = checkpoint_parameters(last_package);
  // What a model samples with is recorded where evaluations read it (settings' model_weights).
  EXPECT_TRUE(load_generator(loop.out_dir, torch::kCPU).weights_averaged);
  EXPECT_FALSE(load_generator(loop.out_dir, torch::kCPU, "", GeneratorWeights::last).weights_averaged);
  EXPECT_TRUE(load_generator(average_package, torch::kCPU).weights_averaged);
  EXPECT_FALSE(load_generator(last_package, torch::kCPU).weights_averaged);
  for (size_t i = 0; i < run_average.size(); ++i) {
    EXPECT_TRUE(torch::equal(packaged_average[i], run_average[i])) << i;
    EXPECT_TRUE(torch::equal(packaged_last[i], run_last[i])) << i;
  }
  EXPECT_EQ(read_json_file(last_package + "/config.json")["config"]["packaged_weights"], "last");
  EXPECT_EQ(read_json_file(average_package + "/config.json")["config"]["packaged_weights"], "average");
  // A run keeps its own setting: resuming without it is refused.
  loop.resume = true;
  loop.iterations = 6;
  GeneratorTrainingTask without(model_preset("a2m"), small_training(), dataset, torch::kCPU);
  expect_training_error(without, loop, "training.weight_average_decay=0.5, not 0.0");
}

TEST(Package, PackagedRunSamplesTheSameAndCannotBeResumed) {
  const MotionDataset dataset = synthetic_dataset(12);
  LoopConfig loop;
  loop.iterations = 2;
  loop.checkpoint_every = 2;
  loop.quiet = true;
  loop.out_dir = fresh_dir("package_run");
  {
    GeneratorTrainingTask task(model_preset("proposed"), small_training(), dataset, torch::kCPU);
    run_training(task, loop);
  }
  const std::string packaged = fresh_dir("package_out");
  package_generator(loop.out_dir, packaged);
  for (const char* name : {"checkpoint.pt", "config.json", "log.csv", "loss.png"})
    EXPECT_TRUE(fs::exists(packaged + "/" + name)) << name;
  EXPECT_LT(fs::file_size(packaged + "/checkpoint.pt"), fs::file_size(loop.out_dir + "/checkpoint.pt") / 2);
  TrainedGenerator run = load_generator(loop.out_dir, torch::kCPU), shipped = load_generator(packaged, torch::kCPU, "proposed");
  EXPECT_EQ(shipped.iteration, 2);
  auto labels = torch::tensor({0, 5, 11}, torch::kLong);
  EXPECT_TRUE(torch::equal(sample_joints(run, labels, 30, 8), sample_joints(shipped, labels, 30, 8)));
  LoopConfig resume = loop;
  resume.out_dir = packaged;
  resume.resume = true;
  resume.iterations = 4;
  GeneratorTrainingTask task(model_preset("proposed"), small_training(), dataset, torch::kCPU);
  try {
    run_training(task, resume);
    ADD_FAILURE() << "resuming a packaged model should fail";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("optimizer state"), std::string::npos) << e.what();
  }
}

// `package --guidance S` makes S the package's default scale: what sampling uses unless the caller
// gives one, and what a package's config says; a model that never learned motion without an action,
// or a scale out of range, is refused when packaging and when loading.
TEST(Package, AGuidanceScaleBecomesThePackagesDefault) {
  const MotionDataset dataset = synthetic_dataset(12);
  TrainConfig train = small_training();
  train.condition_dropout = 0.5;
  const LoopConfig guided_run = trained_run("proposed-plus", train, dataset, "guidance_run", 2);
  const std::string plain_dir = fresh_dir("guidance_plain"), guided_dir = fresh_dir("guidance_package");
  package_generator(guided_run.out_dir, plain_dir);
  const std::string summary = package_generator(guided_run.out_dir, guided_dir, GeneratorWeights::sampling, 1.5);
  EXPECT_NE(summary.find("guidance 1.5 by default"), std::string::npos) << summary;
  TrainedGenerator plain = load_generator(plain_dir, torch::kCPU), guided = load_generator(guided_dir, torch::kCPU);
  EXPECT_EQ(plain.sampling.guidance, 1.0);
  EXPECT_EQ(guided.sampling.guidance, 1.5);
  EXPECT_EQ(read_json_file(guided_dir + "/config.json")["config"]["sampling"]["guidance"], 1.5);
  const auto labels = torch::tensor({0, 5, 11}, torch::kLong);
  SamplingControls at_one_and_a_half, at_one;
  at_one_and_a_half.guidance = 1.5;
  at_one.guidance = 1.0;
  const auto by_default = sample_joints(guided, labels, 20, 4);
  EXPECT_TRUE(torch::equal(by_default, sample_joints(plain, labels, 20, 4, {}, at_one_and_a_half)));
  EXPECT_TRUE(torch::equal(sample_joints(guided, labels, 20, 4, {}, at_one), sample_joints(plain, labels, 20, 4)));
  EXPECT_GT((by_default - sample_joints(plain, labels, 20, 4)).abs().max().item<double>(), 1e-4);
  SamplingControls out_of_range;
  out_of_range.guidance = 11;
  EXPECT_ERROR_CONTAINING(sample_joints(guided, labels, 20, 4, {}, out_of_range), "--guidance: must be a number in [0, 10]");

  EXPECT_ERROR_CONTAINING(package_generator(guided_run.out_dir, fresh_dir("guidance_eleven"), GeneratorWeights::sampling, 11),
                          "sampling config key 'guidance' must be a number in [0, 10]");
  const LoopConfig unguided_run = trained_run("proposed-plus", small_training(), dataset, "guidance_never", 2);
  EXPECT_ERROR_CONTAINING(package_generator(unguided_run.out_dir, fresh_dir("guidance_refused"), GeneratorWeights::sampling, 2),
                          "--guidance: needs a model trained with the action dropped");
  // A package edited by hand is checked when it loads, naming its file.
  torch::serialize::InputArchive archive;
  const CheckpointHeader header = open_checkpoint(checkpoint_path(unguided_run.out_dir), archive, "generator");
  const TrainedGenerator unguided = load_generator(unguided_run.out_dir, torch::kCPU);
  for (const auto& [sampling, expected] :
       std::vector<std::pair<nlohmann::json, std::string>>{
           {{{"guidance", 2.0}}, "sampling.guidance: needs a model trained with the action dropped"},
           {{{"guidance", "strong"}}, "sampling config key 'guidance' must be like 1.0"},
           {{{"guidence", 1.0}}, "unknown sampling config key 'guidence'"}}) {
    CheckpointHeader edited = header;
    edited.config["sampling"] = sampling;
    const std::string out_dir = fresh_dir("guidance_edited");
    const std::string path = write_generator_package(unguided, edited, unguided_run.out_dir, out_dir);
    EXPECT_ERROR_CONTAINING(load_generator(out_dir, torch::kCPU), path + ": " + expected);
  }
}

// A run samples with its config's guidance (a preset's sampling section), and so does its package.
TEST(Package, ARunAndItsPackageSampleWithTheConfigsGuidance) {
  const MotionDataset dataset = synthetic_dataset(12);
  TrainConfig train = small_training();
  train.condition_dropout = 0.5;
  SamplingConfig sampling;
  sampling.guidance = 1.5;
  LoopConfig loop;
  loop.iterations = 2;
  loop.quiet = true;
  loop.out_dir = fresh_dir("config_guidance_run");
  {
    GeneratorTrainingTask task(model_preset("proposed-plus"), train, dataset, torch::kCPU, sampling);
    run_training(task, loop);
  }
  EXPECT_EQ(load_generator(loop.out_dir, torch::kCPU).sampling.guidance, 1.5);
  const std::string packaged = fresh_dir("config_guidance_package");
  const std::string summary = package_generator(loop.out_dir, packaged);
  EXPECT_NE(summary.find("guidance 1.5 by default"), std::string::npos) << summary;
  EXPECT_EQ(load_generator(packaged, torch::kCPU).sampling.guidance, 1.5);
  EXPECT_EQ(read_json_file(loop.out_dir + "/config.json")["config"]["sampling"]["guidance"], 1.5);
}

TEST(Resume, WrongVariantOrExistingRunIsAClearError) {
  const MotionDataset dataset = synthetic_dataset(8);
  LoopConfig loop = trained_run("gcn", small_training(), dataset, "wrong_variant", 1);
  GeneratorTrainingTask other(model_preset("a2m"), small_training(), dataset, torch::kCPU);
  EXPECT_THROW(run_training(other, loop), Error);  // exists, no --resume
  loop.resume = true;
  expect_training_error(other, loop, "'gcn' model, not 'a2m'");
  EXPECT_THROW(load_generator(loop.out_dir, torch::kCPU, "proposed"), Error);

  // Same variant, other training settings: resuming would silently make it another run.
  TrainConfig other_training = small_training();
  other_training.seed = 6;
  other_training.learning_rate = 0.001;
  GeneratorTrainingTask same_variant(model_preset("gcn"), other_training, dataset, torch::kCPU);
  expect_training_error(same_variant, loop,
                        "was trained with training.learning_rate=0.0002, not 0.001, training.seed=5, not 6");
  GeneratorTrainingTask same_run(model_preset("gcn"), small_training(), dataset, torch::kCPU);
  loop.iterations = 2;
  EXPECT_NO_THROW(run_training(same_run, loop));
}

// With --workers, rank 0 creates the run folder while another worker checks for a checkpoint in it;
// the file they look for must not depend on whether the folder exists yet (it once named the
// folder itself, and a fresh two-worker run failed with "already exists" when rank 0 won the race).
TEST(TrainLoop, ARunsCheckpointIsTheSameFileBeforeAndAfterItsFolderExists) {
  const std::string dir = fresh_dir("checkpoint_path_race");
  const std::string before = run_checkpoint_path(dir);
  fs::create_directories(dir);
  EXPECT_EQ(before, run_checkpoint_path(dir));
  EXPECT_EQ(before, (fs::path(dir) / "checkpoint.pt").string());
}

// bf16 is oneDNN's CPU route: on another device the products would run in fp32 without saying so.
TEST(Precision, Bf16OffTheCpuIsAClearError) {
  const MotionDataset dataset = synthetic_dataset(4);
  TrainConfig train = small_training();
  train.precision = "bf16";
  try {
    GeneratorTrainingTask task(model_preset("a2m"), train, dataset, torch::Device(torch::kCUDA, 0));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--precision bf16: runs on the CPU only"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--device cuda:0 use fp32"), std::string::npos) << e.what();
  }
}

// "auto" (the default) is bf16 only where the CPU has AVX-512 BF16 instructions; a run records the
// precision it trained in, and a resumed run keeps it whatever the machine's "auto" would pick.
TEST(Precision, AutoIsRecordedAndAResumedRunKeepsItsOwn) {
  const std::string native = __builtin_cpu_supports("avx512bf16") ? "bf16" : "fp32";
  EXPECT_EQ(TrainConfig().precision, "auto");
  EXPECT_EQ(gemm_precision_name(gemm_precision_from_name("auto", "test")), native);
  const MotionDataset dataset = synthetic_dataset(8);
  const auto trained_precision = [](const std::string& dir) {
    return read_json_file(dir + "/config.json").at("config").at("training").at("precision").get<std::string>();
  };
  EXPECT_EQ(trained_precision(trained_run("a2m", small_training(), dataset, "precision_auto", 1).out_dir), native);

  TrainConfig fp32 = small_training();
  fp32.precision = "fp32";
  LoopConfig loop = trained_run("a2m", fp32, dataset, "precision_fp32", 1);
  loop.resume = true;
  loop.iterations = 2;
  const TrainConfig resumed = training_for_resume(small_training(), loop.out_dir);
  EXPECT_EQ(resumed.precision, "fp32");
  {
    GeneratorTrainingTask task(model_preset("a2m"), resumed, dataset, torch::kCPU);
    EXPECT_NO_THROW(run_training(task, loop));
  }
  EXPECT_EQ(trained_precision(loop.out_dir), "fp32");
  EXPECT_EQ(read_json_file(loop.out_dir + "/config.json").at("iteration"), 2);
  if (native == "bf16") {  // asking for the other precision by name is the resume check's error
    TrainConfig bf16 = small_training();
    bf16.precision = "bf16";
    EXPECT_EQ(training_for_resume(bf16, loop.out_dir).precision, "bf16");
    loop.iterations = 3;
    GeneratorTrainingTask task(model_preset("a2m"), bf16, dataset, torch::kCPU);
    expect_training_error(task, loop, "training.precision=\"fp32\", not \"bf16\"");
  }
}

namespace {

// A one-parameter task whose loss turns NaN at a chosen iteration.
class NaNAtTask : public TrainingTask {
 public:
  explicit NaNAtTask(int bad_iteration) : bad_iteration_(bad_iteration) {}
  std::string kind() const override { return "test"; }
  std::vector<std::string> loss_names() const override { return {"total"}; }
  std::map<std::string, torch::Tensor> compute_losses() override {
    ++calls_;
    auto loss = (weight_ - 3.0).pow(2).sum();
    if (calls_ == bad_iteration_) loss = loss * std::nan("");
    return {{"total", loss}};
  }
  std::map<std::string, double> backward(const std::map<std::string, torch::Tensor>& losses) override {
    optimizer_.zero_grad();
    losses.at("total").backward();
    return loss_numbers(losses);
  }
  void step() override { optimizer_.step(); }
  nlohmann::json config_json() const override { return {{"test", true}}; }
  void check_compatible(const nlohmann::json&, const std::string&) const override {}
  void save_state(torch::serialize::OutputArchive& archive) override { archive.write("weight", weight_); }
  void load_state(torch::serialize::InputArchive& archive, const std::string& source) override {
    weight_.data().copy_(read_tensor(archive, "weight", source));
  }
  torch::Tensor weight_ = torch::zeros({1}, torch::requires_grad());
  torch::optim::SGD optimizer_{{weight_}, torch::optim::SGDOptions(0.1)};
  int bad_iteration_, calls_ = 0;
};

}  // namespace

TEST(TrainLoop, NaNLossStopsNamingTheStepAndKeepsTheLastCheckpoint) {
  NaNAtTask task(7);
  LoopConfig loop;
  loop.iterations = 20;
  loop.checkpoint_every = 5;
  loop.quiet = true;
  loop.out_dir = fresh_dir("nan_run");
  try {
    run_training(task, loop);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("NaN at iteration 7"), std::string::npos) << e.what();
  }
  torch::serialize::InputArchive archive;
  EXPECT_EQ(open_checkpoint(checkpoint_path(loop.out_dir), archive).iteration, 5);
  EXPECT_TRUE(torch::isfinite(read_tensor(archive, "weight", "x")).all().item<bool>());
  // config.json describes the kept checkpoint, not where the stopped launch was heading.
  const auto config = nlohmann::json::parse(read_file(loop.out_dir + "/config.json"));
  EXPECT_EQ(config.at("iteration"), 5);
  EXPECT_EQ(config.at("loop").at("iterations"), 20);
}

TEST(TrainLoop, CorruptCheckpointIsAClearError) {
  const std::string path = test::temp_path("corrupt_checkpoint.pt");
  std::ofstream(path) << "definitely not a checkpoint";
  try {
    load_generator(path, torch::kCPU);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
}

namespace {
// A request larger than the sampling batch runs in slices: each sequence keeps its own draws (the
// last slice is short), so the motions agree with one batch's to float32 round-off.
void expect_slices_sample_as_one_batch(TrainedGenerator& generator, const std::string& what) {
  auto rng = at::detail::createCPUGenerator(7);
  const SampleNoise noise = draw_sample_noise(7, 20, generator.model_config.latent_size, rng,
                                              generator.model_config.initial_prior_components);
  const auto labels = torch::arange(7, torch::kLong) % generator.model_config.num_classes;
  const auto whole = sample_joints_with_noise(generator, labels, noise, torch::Tensor());
  const auto sliced = sample_joints_with_noise(generator, labels, noise, torch::Tensor(), 3);  // 3 + 3 + 1
  ASSERT_EQ(sliced.sizes(), whole.sizes()) << what;
  EXPECT_LT((sliced - whole).abs().max().item<float>(), 1e-4) << what;
  EXPECT_GT((whole[6] - whole[0]).abs().max().item<float>(), 1e-3) << what;  // the rows differ at all
  // Guided, a slice holds half as many sequences (each runs as two rows), to the same motions.
  const auto guided = sample_joints_with_noise(generator, labels, noise, torch::Tensor(), kSamplingMaxBatch, {},
                                               PrefixReading::own_poses, 0, 2.0);
  const auto guided_sliced = sample_joints_with_noise(generator, labels, noise, torch::Tensor(), 4, {},
                                                      PrefixReading::own_poses, 0, 2.0);  // 2 + 2 + 2 + 1
  EXPECT_LT((guided_sliced - guided).abs().max().item<float>(), 1e-4) << what;
  EXPECT_GT((guided - whole).abs().max().item<float>(), 1e-4) << what;
}
}  // namespace

TEST(Sampling, DeterministicPerSeedAndFirstFramesVaryWithTheInitialFrameVAE) {
  const MotionDataset dataset = synthetic_dataset(8);
  for (const std::string preset : {"a2m", "init", "proposed"}) {
    TrainedGenerator generator = briefly_trained(preset, dataset, "sampling_" + preset);
    auto labels = torch::full({6}, 3, torch::kLong);
    auto a = sample_joints(generator, labels, 30, 1), b = sample_joints(generator, labels, 30, 1);
    auto c = sample_joints(generator, labels, 30, 2);
    EXPECT_TRUE(torch::equal(a, b)) << preset;
    EXPECT_FALSE(torch::equal(a, c)) << preset;
    EXPECT_EQ(a.sizes(), (std::vector<int64_t>{6, 30, 24, 3}));
    EXPECT_EQ(a.select(1, 0).select(1, 0).abs().max().item<float>(), 0.0f);  // frame 0 root at the origin
    expect_slices_sample_as_one_batch(generator, preset);
    SamplingRequest too_large;
    too_large.action = "3";
    too_large.count = 2000000000;
    too_large.frames = 1000000;
    EXPECT_ERROR_CONTAINING(sample_action_motions(generator, too_large),
                            "--count 2000000000 x --frames 1000000: the motions would take");
    if (generator.model_config.initial_frame_vae) {
      // z_f ~ N(0, I) makes the first pose differ between seeds.
      EXPECT_GT((a.select(1, 0) - c.select(1, 0)).abs().max().item<float>(), 1e-4) << preset;
      // Interpolation starts exactly at seed A's sample and moves its first frame steadily.
      auto path = interpolate_initial_latent(generator, 3, 30, 1, 2, 5);
      EXPECT_EQ(path.size(0), 5);
      auto single = sample_joints(generator, labels.narrow(0, 0, 1), 30, 1);
      // Equal up to float32 round-off, which differs with the batch size (BLAS kernels).
      EXPECT_LT((path[0] - single[0]).abs().max().item<float>(), 1e-4) << preset;
      auto first_frames = path.select(1, 0);
      auto steps = (first_frames.narrow(0, 1, 4) - first_frames.narrow(0, 0, 4)).flatten(1).norm(2, 1);
      EXPECT_GT(steps.min().item<float>(), 0.0f) << preset;
    } else {
      EXPECT_THROW(interpolate_initial_latent(generator, 3, 30, 1, 2, 5), Error);
    }
  }
}

TEST(Sampling, TemperatureScalesTheNoise) {
  const MotionDataset dataset = synthetic_dataset(8);
  // a2m: per-frame noise only; proposed: z_f ~ N(0, I) too; proposed-plus: z_f from the class prior.
  for (const std::string preset : {"a2m", "proposed", "proposed-plus"}) {
    TrainedGenerator generator = briefly_trained(preset, dataset, "temperature_" + preset);
    auto labels = torch::full({16}, 2, torch::kLong);
    auto sample = [&](uint64_t seed, double temperature, std::optional<double> initial = std::nullopt) {
      return sample_joints(generator, labels, 20, seed, torch::Tensor(), {temperature, initial});
    };
    EXPECT_TRUE(torch::equal(sample(5, 1.0), sample_joints(generator, labels, 20, 5))) << preset;
    // At 0 every draw is the distribution's mean: one motion, whatever the seed.
    EXPECT_TRUE(torch::equal(sample(5, 0.0), sample(6, 0.0))) << preset;
    EXPECT_TRUE(torch::equal(sample(5, 0.0)[0], sample(5, 0.0)[15])) << preset;
    // The spread between the 16 samples of one label grows with the temperature.
    auto spread = [&](double temperature) { return sample(5, temperature).std(0).mean().item<double>(); };
    const double cold = spread(0.0), warm = spread(0.5), trained = spread(1.0);
    EXPECT_EQ(cold, 0.0) << preset;
    EXPECT_GT(warm, 0.0) << preset;
    EXPECT_LT(warm, trained) << preset;
    // z_f's own temperature: at 0 with the per-frame noise as trained, every sample starts from
    // the same first pose (the initial-frame VAE's) and then moves its own way; a2m has no z_f.
    const auto fixed_start = sample(5, 1.0, 0.0);
    if (generator.model_config.initial_frame_vae) {
      EXPECT_EQ(fixed_start.select(1, 0).std(0).abs().max().item<float>(), 0.0f) << preset;
      EXPECT_GT(fixed_start.select(1, 19).std(0).mean().item<float>(), 0.0f) << preset;
    } else {
      EXPECT_TRUE(torch::equal(fixed_start, sample(5, 1.0))) << preset;
    }
    for (const auto& [bad, initial, option] : {std::tuple{-0.1, 1.0, "--temperature"}, std::tuple{10.5, 1.0, "--temperature"},
                                               std::tuple{std::nan(""), 1.0, "--temperature"},
                                               std::tuple{1.0, -2.0, "--initial-temperature"}}) {
      try {
        sample(5, bad, initial);
        ADD_FAILURE() << preset << ": temperature " << bad << ", " << initial << " was accepted";
      } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()).rfind(option, 0), 0u) << e.what();
      }
    }
  }
}

TEST(CommandLine, TrainGenerateAndBadInputs) {
  POSEGEN_REQUIRE_SHARED(shared);
  const std::string run = fresh_dir("cli_run");
  auto trained = test::run_posegen("train --preset init --data " + test::humanact12_dir() + " --out " + run +
                                   " --iters 4 --batch-size 8 --checkpoint-every 2 --log-every 1");
  ASSERT_EQ(trained.exit_code, 0) << trained.output;
  const std::string out = test::temp_path("cli_generated.npy");
  auto generated = test::run_posegen("generate --model " + run + " --action drink --count 3 --frames 90 --seed 4 --out " + out);
  ASSERT_EQ(generated.exit_code, 0) << generated.output;
  auto joints = read_npy(out);
  EXPECT_EQ(joints.sizes(), (std::vector<int64_t>{3, 90, 72}));
  EXPECT_EQ(joints.scalar_type(), torch::kFloat32);
  auto labels = read_npy(test::temp_path("cli_generated_labels.npy"));
  EXPECT_EQ(labels.scalar_type(), torch::kInt64);
  EXPECT_TRUE(torch::equal(labels, torch::full({3}, 4, torch::kLong)));
  // The same seed gives the same file.
  const std::string again = test::temp_path("cli_generated_again.npy");
  ASSERT_EQ(test::run_posegen("generate --model " + run + " --action 4 --count 3 --frames 90 --seed 4 --out " + again).exit_code, 0);
  EXPECT_TRUE(torch::equal(read_npy(again), joints));
  // Bone lengths from a clip.
  const std::string clip = test::humanact12_dir() + "/P01G01R01F0001T0064A0101.npy";
  ASSERT_EQ(test::run_posegen("generate --model " + run + " --action 4 --count 1 --out " + again + " --bones-from " + clip).exit_code, 0);
  auto clip_lengths = bone_lengths(humanact12_skeleton(), read_npy(clip)[0]).to(torch::kFloat32);
  auto sample_lengths = bone_lengths(humanact12_skeleton(), read_npy(again).view({1, 60, 24, 3})[0][10]);
  EXPECT_TRUE(torch::allclose(sample_lengths, clip_lengths, 1e-4, 1e-4));

  const std::string cooler = test::temp_path("cli_generated_cooler.npy");
  ASSERT_EQ(test::run_posegen("generate --model " + run + " --action 4 --count 3 --frames 90 --seed 4 --temperature 0.5 --out " +
                              cooler).exit_code, 0);
  EXPECT_FALSE(torch::equal(read_npy(cooler), joints));
  auto hot = test::run_posegen("generate --model " + run + " --action 4 --out " + out + " --temperature nan");
  EXPECT_NE(hot.exit_code, 0);
  EXPECT_NE(hot.output.find("--temperature"), std::string::npos) << hot.output;
  EXPECT_EQ(std::count(hot.output.begin(), hot.output.end(), '\n'), 1) << hot.output;
  // --steps without --interpolate would be ignored without a word; it is refused instead.
  auto stray_steps = test::run_posegen("generate --model " + run + " --action 4 --steps 5 --out " + out);
  EXPECT_NE(stray_steps.exit_code, 0);
  EXPECT_NE(stray_steps.output.find("--steps requires --interpolate"), std::string::npos) << stray_steps.output;
  auto unknown = test::run_posegen("generate --model " + run + " --action moonwalk --out " + out);
  EXPECT_NE(unknown.exit_code, 0);
  EXPECT_NE(unknown.output.find("unknown action"), std::string::npos) << unknown.output;
  auto wrong = test::run_posegen("train --preset gcn --data " + test::humanact12_dir() + " --out " + run +
                                 " --iters 6 --resume");
  EXPECT_NE(wrong.exit_code, 0);
  EXPECT_NE(wrong.output.find("'init' model, not 'gcn'"), std::string::npos) << wrong.output;
  EXPECT_EQ(std::count(wrong.output.begin(), wrong.output.end(), '\n'), 1) << wrong.output;
  auto no_prior = test::run_posegen("fit-prior --model " + run + " --data " + test::humanact12_dir() + " --out " +
                                    test::temp_path("cli_refit"));
  EXPECT_NE(no_prior.exit_code, 0);
  EXPECT_NE(no_prior.output.find("no class prior"), std::string::npos) << no_prior.output;
  EXPECT_EQ(std::count(no_prior.output.begin(), no_prior.output.end(), '\n'), 1) << no_prior.output;
  auto missing = test::run_posegen("generate --model /nonexistent/run --action walk --out " + out);
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.output.find("/nonexistent/run"), std::string::npos) << missing.output;
}

TEST(CommandLine, PrintConfigConfigFileAndSet) {
  // Action2Motion's recipe for other datasets (100-frame crops, lambda_kld 0.01) without recompiling.
  auto printed = test::run_posegen("train --preset proposed --set training.frames=100 --set training.lambda_kld=0.01 "
                                   "--batch-size 16 --print-config");
  ASSERT_EQ(printed.exit_code, 0) << printed.output;
  const auto resolved = nlohmann::json::parse(printed.output);
  EXPECT_EQ(resolved["training"]["frames"], 100);
  EXPECT_EQ(resolved["training"]["lambda_kld"], 0.01);
  EXPECT_EQ(resolved["training"]["batch_size"], 16);
  EXPECT_EQ(resolved["model"], to_json(model_preset("proposed")));
  // What --print-config prints is a config file that resolves to the same.
  const std::string config = test::temp_path("printed_config.json");
  write_text_atomically(config, printed.output);
  auto again = test::run_posegen("train --config " + config + " --print-config");
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_EQ(nlohmann::json::parse(again.output), resolved);

  auto typo = test::run_posegen("train --preset a2m --set model.hiden_size=64 --print-config");
  EXPECT_EQ(typo.exit_code, 1);
  EXPECT_NE(typo.output.find("--set model.hiden_size=64: unknown model config key 'hiden_size'"), std::string::npos)
      << typo.output;
  EXPECT_EQ(std::count(typo.output.begin(), typo.output.end(), '\n'), 1) << typo.output;
  auto neither = test::run_posegen("train --data x --out y");
  EXPECT_EQ(neither.exit_code, 1);
  EXPECT_NE(neither.output.find("give exactly one of --preset and --config"), std::string::npos) << neither.output;

  POSEGEN_REQUIRE_SHARED(shared);
  // The resolved config trains and is saved with the checkpoint; resuming with another is refused.
  const std::string run = fresh_dir("config_run");
  auto trained = test::run_posegen("train --config " + config + " --set model.hidden_size=32 --set training.frames=40 --data " +
                                   test::humanact12_dir() + " --out " + run + " --iters 2 --batch-size 4 --log-every 1");
  ASSERT_EQ(trained.exit_code, 0) << trained.output;
  const auto saved = nlohmann::json::parse(read_file(run + "/config.json"))["config"];
  EXPECT_EQ(saved["model"]["hidden_size"], 32);
  EXPECT_EQ(saved["training"]["frames"], 40);
  EXPECT_EQ(saved["training"]["lambda_kld"], 0.01);
  EXPECT_EQ(saved["training"]["batch_size"], 4);
  EXPECT_EQ(load_generator(run, torch::kCPU).model_config.hidden_size, 32);
  // The run's own config.json repeats it, say with another seed.
  auto repeated = test::run_posegen("train --config " + run + "/config.json --set training.seed=7 --print-config");
  ASSERT_EQ(repeated.exit_code, 0) << repeated.output;
  const auto repeated_config = nlohmann::json::parse(repeated.output);
  EXPECT_EQ(repeated_config["model"], saved["model"]);
  auto expected_training = saved["training"];
  expected_training["seed"] = 7;
  EXPECT_EQ(repeated_config["training"], expected_training);
  const std::string recognizer_config = test::temp_path("recognizer_run_config.json");
  write_text_atomically(recognizer_config, R"({"kind": "recognizer", "iteration": 3, "config": {"model": {}}})");
  auto recognizer = test::run_posegen("train --config " + recognizer_config + " --print-config");
  EXPECT_EQ(recognizer.exit_code, 1);
  EXPECT_NE(recognizer.output.find(recognizer_config + ": is the config of a 'recognizer' run, not of a generator"),
            std::string::npos)
      << recognizer.output;
  auto other = test::run_posegen("train --config " + config + " --data " + test::humanact12_dir() + " --out " + run +
                                 " --iters 3 --resume");
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_NE(other.output.find("model config differs"), std::string::npos) << other.output;
}

// Values no training could use are refused before any data is read, with one line naming the key
// or option and the value: a batch of 0 used to end in libtorch's "stack expects a non-empty
// TensorList", and --log-every 0 in a division by zero (SIGFPE).
TEST(CommandLine, TrainingValuesOutOfRangeAreRefused) {
  for (const auto& [arguments, expected] : std::vector<std::pair<std::string, std::string>>{
           {"--batch-size 0", "training config key 'batch_size' must be at least 1, got 0"},
           {"--set training.frames=1", "training config key 'frames' must be at least 2, got 1"},
           {"--set training.learning_rate=0", "training config key 'learning_rate' must be a positive number, got 0.0"},
           {"--set training.beta2=1", "training config key 'beta2' must lie in [0, 1), got 1.0"},
           {"--set training.lambda_kld=-0.5", "training config key 'lambda_kld' must be a number at least 0, got -0.5"},
           {"--set training.feed_predictions_probability=1.5",
            "training config key 'feed_predictions_probability' must lie in [0, 1], got 1.5"},
           {"--set training.mirror_probability=-0.1",
            "training config key 'mirror_probability' must lie in [0, 1], got -0.1"},
           {"--set training.weight_average_decay=1",
            "training config key 'weight_average_decay' must lie in [0, 1), got 1.0"}}) {
    auto refused = test::run_posegen("train --preset a2m " + arguments + " --print-config");
    EXPECT_EQ(refused.exit_code, 1) << arguments;
    EXPECT_EQ(refused.output, "posegen: error: preset a2m with --set: " + expected + "\n") << arguments;
  }
  for (const char* option : {"--iters", "--checkpoint-every", "--log-every"}) {
    auto refused = test::run_posegen(std::string("train --preset a2m --data /nonexistent --out ") +
                                     test::temp_path("never_trained") + " " + option + " 0");
    EXPECT_EQ(refused.exit_code, 1) << option;
    EXPECT_EQ(refused.output, "posegen: error: " + std::string(option) + " 0: must be at least 1\n") << option;
  }
}

TEST(RealData, ThreeHundredIterationsHalveTheReconstructionLoss) {
  POSEGEN_REQUIRE_SHARED(shared);
  MotionDataset dataset = load_humanact12(test::humanact12_dir());
  dataset.clips.resize(64);  // the first 64 clips (warm_up and walk)
  for (const std::string preset : {"a2m", "proposed"}) {
    TrainConfig train;
    train.batch_size = 32;
    train.seed = 1;
    GeneratorTrainingTask task(model_preset(preset), train, dataset, torch::kCPU);
    double first = 0, last = 0;
    for (int i = 0; i < 300; ++i) {
      const double recon = task.train_step().at("recon");
      if (i < 10) first += recon / 10;
      if (i >= 290) last += recon / 10;
    }
    std::cout << preset << ": recon over the first 10 iterations " << first << ", over the last 10 " << last << "\n";
    EXPECT_LT(last, 0.5 * first) << preset;
  }
}

namespace {

// Loss columns of a run's log.csv (the speed column dropped), one row per logged iteration.
std::vector<std::vector<double>> logged_losses(const std::string& dir) {
  std::ifstream in(dir + "/log.csv");
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::stringstream cells(line.substr(0, line.rfind(',')));
    for (std::string cell; std::getline(cells, cell, ',');) row.push_back(std::stod(cell));
    rows.push_back(row);
  }
  return rows;
}

std::string train_command(const std::string& data, const std::string& out, int iterations,
                          const std::string& extra) {
  return "--threads 1 train --preset a2m --data " + data + " --out " + out + " --iters " +
         std::to_string(iterations) + " --batch-size 8 --log-every 1 --checkpoint-every 2 " + extra;
}

}  // namespace

// A rank that never arrives ends the rendezvous within its timeout, naming the missing rank,
// instead of waiting without a word.
TEST(DataParallel, ARankThatNeverArrivesIsNamedWithinTheTimeout) {
  const auto started = std::chrono::steady_clock::now();
  EXPECT_ERROR_CONTAINING(DataParallel(0, 3, "127.0.0.1", 0, {}, std::chrono::seconds(2)),
                          "ranks 1, 2 did not arrive within 2 s (--rendezvous-timeout)");
  EXPECT_LT(std::chrono::steady_clock::now() - started, std::chrono::seconds(30));
}

// Two local workers split each batch of 8 and average gradients over c10d Gloo: the same training
// as one process on the whole batch, to float tolerance; and a two-worker run resumed halfway is
// bit for bit the straight one.
// The match is timed in fp32. In bf16 each GEMM operand's rounding is a step function: the two runs'
// last-bit differences (8 rows summed at once, or 4 + 4 through the all-reduce) flip a few
// roundings, and Adam's first steps amplify those to 1e-5 in some weights (seeds 11 and 13 here,
// with either FK route), which is bf16's precision, not the workers'. Resume is bit for
// bit in both precisions.
TEST(DataParallel, TwoLocalWorkersMatchOneProcessAndResumeBitForBit) {
  const std::string data = test::humanact12_dir();
  if (data.empty()) GTEST_SKIP() << "../shared not found (set POSEGEN_SHARED): skipping";
  const std::string one = fresh_dir("dp_one"), two = fresh_dir("dp_two"), resumed = fresh_dir("dp_resumed");
  ASSERT_EQ(test::run_posegen(train_command(data, one, 4, "--precision fp32")).exit_code, 0);
  auto result = test::run_posegen(train_command(data, two, 4, "--workers 2 --precision fp32"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto single = logged_losses(one), parallel = logged_losses(two);
  ASSERT_EQ(single.size(), 4u);
  ASSERT_EQ(parallel.size(), 4u);
  for (size_t i = 0; i < single.size(); ++i)
    for (size_t j = 0; j < single[i].size(); ++j)
      EXPECT_NEAR(parallel[i][j], single[i][j], 1e-5 * std::max(1.0, std::abs(single[i][j]))) << "row " << i << " column " << j;
  const auto single_parameters = checkpoint_parameters(one), parallel_parameters = checkpoint_parameters(two);
  ASSERT_EQ(single_parameters.size(), parallel_parameters.size());
  for (size_t i = 0; i < single_parameters.size(); ++i)
    EXPECT_TRUE(torch::allclose(parallel_parameters[i], single_parameters[i], 1e-4, 1e-6)) << "parameter " << i;

  for (const std::string precision : {"fp32", "bf16"}) {
    const std::string whole = precision == "fp32" ? two : fresh_dir("dp_two_bf16");
    if (precision == "bf16")
      ASSERT_EQ(test::run_posegen(train_command(data, whole, 4, "--workers 2 --precision bf16")).exit_code, 0);
    fs::remove_all(resumed);
    ASSERT_EQ(test::run_posegen(train_command(data, resumed, 2, "--workers 2 --precision " + precision)).exit_code, 0);
    result = test::run_posegen(train_command(data, resumed, 4, "--workers 2 --resume --precision " + precision));
    ASSERT_EQ(result.exit_code, 0) << result.output;
    const auto whole_parameters = checkpoint_parameters(whole), resumed_parameters = checkpoint_parameters(resumed);
    for (size_t i = 0; i < whole_parameters.size(); ++i)
      EXPECT_TRUE(torch::equal(resumed_parameters[i], whole_parameters[i])) << precision << " parameter " << i;
    EXPECT_EQ(logged_losses(resumed), logged_losses(whole)) << precision;
  }
}

// Killing a worker mid-run ends the run with one clear line and status 1, and the last
// checkpoint resumes.
TEST(DataParallel, AKilledWorkerEndsTheRunClearlyAndItsCheckpointResumes) {
  const std::string data = test::humanact12_dir();
  if (data.empty()) GTEST_SKIP() << "../shared not found (set POSEGEN_SHARED): skipping";
  const std::string out = fresh_dir("dp_killed"), log = test::temp_path("dp_killed.log");
  const std::string status_file = test::temp_path("dp_killed.status");
  fs::remove(status_file);
  const std::string command = "(" + std::string(POSEGEN_BINARY) + " " + train_command(data, out, 100000, "--workers 2") +
                              " > " + log + " 2>&1; echo $? > " + status_file + ") &";
  ASSERT_EQ(std::system(command.c_str()), 0);
  const auto wait_for = [](const std::string& path) {
    for (int i = 0; i < 1200 && !fs::exists(path); ++i) usleep(100000);
    return fs::exists(path);
  };
  ASSERT_TRUE(wait_for(out + "/checkpoint.pt")) << "no checkpoint within 2 minutes";
  // [-]: the pattern must not match the shell that runs pkill.
  const std::string kill = "pkill -9 -f -- '--out " + out + " .*[-]-rank 1'";
  ASSERT_EQ(std::system(kill.c_str()), 0) << "no worker with rank 1 to kill";
  ASSERT_TRUE(wait_for(status_file)) << "the run did not end within 2 minutes of losing a worker";
  usleep(200000);  // the status line's write
  EXPECT_EQ(read_file(status_file), "1\n");
  const std::string output = read_file(log);
  std::vector<std::string> errors;
  std::stringstream lines(output);
  for (std::string line; std::getline(lines, line);)
    if (line.find("error") != std::string::npos) errors.push_back(line);
  ASSERT_EQ(errors.size(), 1u) << output;
  EXPECT_EQ(errors[0].rfind("posegen: error: worker group: ", 0), 0u) << errors[0];

  torch::serialize::InputArchive archive;
  const int64_t saved = open_checkpoint(checkpoint_path(out), archive).iteration;
  auto result = test::run_posegen(train_command(data, out, static_cast<int>(saved) + 2, "--workers 2 --resume"));
  EXPECT_EQ(result.exit_code, 0) << result.output;
}

// Training crops the poses of each clip's IK and its bone lengths, computed once, instead of
// computing them on every batch: that is the same because IK and bone lengths are per frame and
// the crop's re-offset only moves the root row, which the trainer takes from the cropped joints.
// training.mirror_probability 1 trains on the mirror images of the crops it draws: its losses are
// those of training on a data set of the mirrored clips (the same crops, the same noise).
TEST(TrainingData, MirroredCropsTrainAsTheMirroredDataSetDoes) {
  const MotionDataset dataset = synthetic_dataset(16);
  const auto up = infer_up_axis(dataset.skeleton, dataset.clips.front().joints);
  const auto lateral = camera_lateral_axis(torch::tensor({up[0], up[1], up[2]}, torch::kFloat64));
  const auto reflection = torch::eye(3, torch::kFloat64) - 2 * torch::outer(lateral, lateral);
  const auto mirror_joints = torch::tensor(dataset.skeleton.mirror_permutation(), torch::kLong);
  MotionDataset mirrored = dataset;
  for (auto& clip : mirrored.clips) clip.joints = torch::matmul(clip.joints, reflection).index_select(1, mirror_joints);
  TrainConfig train = small_training();
  train.precision = "fp32";
  const auto first_losses = [&](const MotionDataset& data, double mirror_probability) {
    TrainConfig config = train;
    config.mirror_probability = mirror_probability;
    return first_batch_losses("proposed", config, data);
  };
  const auto flipped = first_losses(dataset, 1.0), of_mirrored = first_losses(mirrored, 0.0),
             plain = first_losses(dataset, 0.0);
  for (const auto& [name, value] : of_mirrored) EXPECT_NEAR(flipped.at(name), value, 1e-5 * std::abs(value)) << name;
  EXPECT_GT(std::abs(plain.at("recon") - of_mirrored.at("recon")), 1e-3 * of_mirrored.at("recon"));
}

// training.condition_dropout = 1 trains every crop's per-frame conditions without its action, so
// the per-frame losses are those of any labelling; at 0 they read the labels.
TEST(TrainingData, DroppedConditionsTrainWithoutTheAction) {
  const MotionDataset dataset = synthetic_dataset(16);
  MotionDataset relabelled = dataset;
  for (auto& clip : relabelled.clips) clip.label = (clip.label + 5) % 12;
  TrainConfig train = small_training();
  train.precision = "fp32";
  const auto first_losses = [&](const MotionDataset& data, double dropout) {
    TrainConfig config = train;
    config.condition_dropout = dropout;
    return first_batch_losses("proposed-plus", config, data);
  };
  const auto dropped = first_losses(dataset, 1.0), dropped_relabelled = first_losses(relabelled, 1.0);
  for (const std::string name : {"recon", "kld"})
    EXPECT_NEAR(dropped.at(name), dropped_relabelled.at(name), 1e-6 * std::abs(dropped.at(name))) << name;
  const auto kept = first_losses(dataset, 0.0), kept_relabelled = first_losses(relabelled, 0.0);
  EXPECT_GT(std::abs(kept.at("recon") - kept_relabelled.at("recon")), 1e-4 * kept.at("recon"));
  EXPECT_GT(std::abs(kept.at("recon") - dropped.at("recon")), 1e-4 * kept.at("recon"));
}

TEST(TrainingData, CropOfTheClipsIKAndBoneLengthsAreThoseOfTheCrop) {
  const MotionDataset dataset = synthetic_dataset(6);
  const Skeleton& skeleton = dataset.skeleton;
  for (const auto& clip : dataset.clips) {
    const auto clip_poses = inverse_kinematics(skeleton, clip.joints);
    for (int64_t start : {int64_t{0}, clip.joints.size(0) / 3}) {
      for (int length : {20, 80}) {  // 80: longer than every clip, so padded
        if (length > clip.joints.size(0)) start = 0;
        const auto crop = crop_clip(clip.joints, length, start);
        auto from_clip = crop_frames(clip_poses, length, start).clone();
        from_clip.select(1, 0).copy_(crop.select(1, 0));
        EXPECT_LT((from_clip - inverse_kinematics(skeleton, crop)).abs().max().item<double>(), 1e-9)
            << "start " << start << " length " << length;
        // The same holds for the bone lengths the reconstruction loss takes (training crops its clip's).
        const auto lengths_from_clip = crop_frames(bone_lengths(skeleton, clip.joints), length, start);
        EXPECT_LT((lengths_from_clip - bone_lengths(skeleton, crop)).abs().max().item<double>(), 1e-12)
            << "start " << start << " length " << length;
      }
    }
  }
}

// `posegen fit-prior`. EM's one-component fit is the moment match the KL
// term trains towards, and with several components it finds separated clusters.
TEST(PriorFit, OneComponentIsTheMomentMatchAndSeveralFindSeparatedClusters) {
  torch::manual_seed(3);
  FirstFramePosteriors data;
  data.mu = torch::randn({50, 4}, torch::kFloat64);
  data.variance = torch::rand({50, 4}, torch::kFloat64) + 0.1;
  data.weight = torch::rand({50}, torch::kFloat64) + 0.5;
  data.clip = torch::arange(50);
  data.clips = 50;
  const auto single = fit_gaussian_mixture(data, 1, 1);
  auto weight = (data.weight / data.weight.sum()).unsqueeze(1);
  auto mean = (weight * data.mu).sum(0);
  auto variance = (weight * ((data.mu - mean).pow(2) + data.variance)).sum(0);
  EXPECT_TRUE(torch::allclose(single.mu[0], mean, 1e-12, 1e-12));
  EXPECT_TRUE(torch::allclose(single.logvar[0].exp(), variance, 1e-10, 1e-12));
  // For one Gaussian the bound is exact: the weighted mean of the closed-form KLs.
  auto kl = gaussian_kl(data.mu, data.variance.log(), single.mu[0], single.logvar[0]);
  EXPECT_NEAR(mixture_kl_bound(single, data), (weight.squeeze(1) * kl).sum().item<double>(), 1e-10);

  // Three tight clusters, weights 0.5 / 0.3 / 0.2 of the mass.
  auto centres = torch::tensor({{-5.0, 0.0}, {0.0, 4.0}, {6.0, -2.0}}, torch::kFloat64);
  auto members = torch::cat({torch::zeros({50}, torch::kLong), torch::ones({30}, torch::kLong),
                             torch::full({20}, 2, torch::kLong)});
  FirstFramePosteriors clusters;
  clusters.mu = centres.index_select(0, members) + 0.1 * torch::randn({100, 2}, torch::kFloat64);
  clusters.variance = torch::full({100, 2}, 0.01, torch::kFloat64);
  clusters.weight = torch::ones({100}, torch::kFloat64);
  clusters.clip = torch::arange(100);
  clusters.clips = 100;
  const auto three = fit_gaussian_mixture(clusters, 3, 7);
  auto order = std::get<1>(three.mu.select(1, 0).sort());
  EXPECT_TRUE(torch::allclose(three.mu.index_select(0, order), centres, 0, 0.1)) << three.mu;
  EXPECT_TRUE(torch::allclose(three.log_weights.index_select(0, order).exp(),
                              torch::tensor({0.5, 0.3, 0.2}, torch::kFloat64), 0, 1e-6));
  EXPECT_LT(mixture_kl_bound(three, clusters), mixture_kl_bound(fit_gaussian_mixture(clusters, 1, 7), clusters) - 3.0);
  EXPECT_ERROR_CONTAINING(fit_gaussian_mixture(clusters, 0, 7), "--components");
}

// The refitted model is the trained one but for its prior: it samples from the mixture, its
// interpolation runs from seed A's sample to seed B's first pose, and its config records the fit.
TEST(PriorFit, RefittedModelKeepsItsWeightsAndSamplesFromTheMixture) {
  const MotionDataset dataset = synthetic_dataset(36);
  TrainedGenerator trained = briefly_trained("proposed-plus", dataset, "prior_fit_run");
  PriorFitOptions options;
  options.candidates = {1, 2};
  options.crop_length = small_training().frames;
  const PriorFit chosen = fit_initial_prior(trained, dataset, options);
  ASSERT_EQ(chosen.held_out_kl.size(), 2u);
  EXPECT_TRUE(chosen.components == 1 || chosen.components == 2);
  EXPECT_TRUE(std::isfinite(chosen.training_kl));
  options.components = 2;
  const PriorFit fit = fit_initial_prior(trained, dataset, options);
  EXPECT_TRUE(fit.held_out_kl.empty());
  ASSERT_EQ(fit.per_action.size(), 12u);
  const std::string out = fresh_dir("prior_fit_refitted");
  write_refitted_model(test::temp_path("prior_fit_run"), trained, fit, out);
  TrainedGenerator refitted = load_generator(out, torch::kCPU, "proposed-plus");
  EXPECT_EQ(refitted.model_config.initial_prior_components, 2);
  EXPECT_EQ(refitted.initial_prior_refit_components, 2);  // what evaluations record, so ablation rows keep recipes apart
  EXPECT_EQ(trained.initial_prior_refit_components, 0);
  EXPECT_EQ(refitted.model->initial_prior_log_weights.sizes(), (std::vector<int64_t>{12, 2}));
  auto before = trained.model->named_parameters();
  for (const auto& item : refitted.model->named_parameters())
    if (item.key().rfind("initial_prior_", 0) != 0) EXPECT_TRUE(torch::equal(item.value(), before[item.key()])) << item.key();
  EXPECT_TRUE(torch::allclose(refitted.model->initial_prior_mu.narrow(0, 6, 2), fit.per_action[3].mu.to(torch::kFloat32)));
  std::ifstream config_file(out + "/config.json");
  const auto config = nlohmann::json::parse(config_file);
  EXPECT_EQ(config["config"]["initial_prior_fit"]["components"], 2);
  EXPECT_EQ(config["config"]["model"]["initial_prior_components"], 2);
  {  // A package whose fit record is malformed is refused by name, not read as "not refitted".
    torch::serialize::InputArchive archive;
    CheckpointHeader header = open_checkpoint(checkpoint_path(out), archive, "generator");
    header.config["initial_prior_fit"]["components"] = "two";
    const std::string bad = fresh_dir("prior_fit_bad_record");
    write_generator_package(refitted, header, out, bad);
    EXPECT_ERROR_CONTAINING(load_generator(bad, torch::kCPU), "initial_prior_fit has no positive integer 'components'");
  }
  EXPECT_FALSE(refitted.weights_averaged);
  {  // A refit of a run with a weight average keeps the average, and its package says so.
    TrainConfig train = small_training();
    train.weight_average_decay = 0.5;
    const std::string run = trained_run("proposed-plus", train, dataset, "prior_fit_averaged_run", 2).out_dir;
    TrainedGenerator averaged = load_generator(run, torch::kCPU);
    PriorFitOptions one = options;
    one.components = 1;
    const std::string averaged_out = fresh_dir("prior_fit_averaged_refit");
    write_refitted_model(run, averaged, fit_initial_prior(averaged, dataset, one), averaged_out);
    EXPECT_TRUE(load_generator(averaged_out, torch::kCPU).weights_averaged);
  }

  auto labels = torch::full({6}, 3, torch::kLong);
  auto a = sample_joints(refitted, labels, 30, 1), b = sample_joints(refitted, labels, 30, 1);
  EXPECT_TRUE(torch::equal(a, b));
  EXPECT_TRUE(torch::isfinite(a).all().item<bool>());
  expect_slices_sample_as_one_batch(refitted, "refitted, 2 components");
  auto path = interpolate_initial_latent(refitted, 3, 30, 1, 2, 4);
  auto first = sample_joints(refitted, labels.narrow(0, 0, 1), 30, 1), last = sample_joints(refitted, labels.narrow(0, 0, 1), 30, 2);
  EXPECT_LT((path[0] - first[0]).abs().max().item<float>(), 1e-4);
  // The far end has seed B's z_f (seed A's per-frame noise is held), so seed B's first pose.
  EXPECT_LT((path[3][0] - last[0][0]).abs().max().item<float>(), 1e-4);

  TrainedGenerator standard = briefly_trained("proposed", dataset, "prior_fit_standard");
  EXPECT_ERROR_CONTAINING(fit_initial_prior(standard, dataset, options), "no class prior");
  options.components = -1;
  EXPECT_ERROR_CONTAINING(fit_initial_prior(trained, dataset, options), "--components");
}
