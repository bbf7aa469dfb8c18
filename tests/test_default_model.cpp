// The models bundled under models/: models/default (what generate and render use without
// --model) and models/proposed (the paper's model). Each loads, samples without the dataset, and
// (where ../shared is present) still scores what its committed metrics say.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "data/humanact12.h"
#include "data/npy.h"
#include "evaluation/evaluate.h"
#include "models/sampling.h"
#include "skeleton/kinematics.h"
#include "test_helpers.h"
#include "util/error.h"
#include "util/files.h"
#include "util/zip_archive.h"

using namespace posegen;
namespace fs = std::filesystem;

namespace {
const std::string kModels = std::string(POSEGEN_SOURCE_DIR) + "/models/";
}  // namespace

// Outside the anonymous namespace: the TEST_P classes derive from it, and in a unity build (where
// this file is included into a batch) GCC warns about a base class of internal linkage.
class BundledModel : public ::testing::TestWithParam<std::pair<std::string, std::string>> {
 protected:
  std::string dir() const { return kModels + GetParam().first; }
};

namespace {

// Each bundled folder and the variant it must hold ("": any, as its own config says).
const auto kShippedModels = ::testing::Values(std::make_pair("default", ""), std::make_pair("proposed", "proposed"));

std::string bundled_name(const ::testing::TestParamInfo<std::pair<std::string, std::string>>& info) {
  return info.param.first;
}
}  // namespace

INSTANTIATE_TEST_SUITE_P(Shipped, BundledModel,
                         kShippedModels,
                         bundled_name);

TEST_P(BundledModel, LoadsAndGenerates) {
  ASSERT_TRUE(fs::exists(dir() + "/checkpoint.pt")) << dir();
  ASSERT_TRUE(fs::exists(dir() + "/config.json"));
  ASSERT_TRUE(fs::exists(dir() + "/metrics.json"));
  ASSERT_TRUE(fs::exists(dir() + "/README.md"));
  TrainedGenerator generator = load_generator(dir(), torch::kCPU, GetParam().second);
  EXPECT_EQ(generator.model_config.num_classes, 12);
  EXPECT_LT(fs::file_size(dir() + "/checkpoint.pt"), 8u << 20);  // a few MB: no optimiser state
  auto joints = sample_joints(generator, torch::arange(12, torch::kLong), 80, 3);  // (12, 80, 24, 3)
  EXPECT_EQ(joints.sizes(), (std::vector<int64_t>{12, 80, 24, 3}));
  EXPECT_TRUE(torch::isfinite(joints).all().item<bool>());
  // Forward kinematics over the stored mean bone lengths keeps them in every frame.
  auto lengths = bone_lengths(generator.skeleton, joints.flatten(0, 1)).slice(1, 1);  // (12 * 80, 23)
  EXPECT_TRUE(torch::allclose(lengths, generator.mean_bone_lengths.slice(0, 1).expand_as(lengths), 1e-4, 1e-4));
  // First poses differ between seeds (drawn from z_f, or from the first frame's prior).
  auto other = sample_joints(generator, torch::arange(12, torch::kLong), 2, 4);
  EXPECT_GT((joints.select(1, 0) - other.select(1, 0)).abs().max().item<double>(), 1e-3);
}

TEST_P(BundledModel, MetricsAreOfTheShippedIterationUnderTheFairProtocol) {
  const auto config = nlohmann::json::parse(read_file(dir() + "/config.json"));
  const auto metrics = nlohmann::json::parse(read_file(dir() + "/metrics.json"));
  EXPECT_EQ(metrics.at("settings").at("protocol"), "matched");
  EXPECT_EQ(metrics.at("settings").at("model_iteration"), config.at("iteration"));
}

TEST(CommandLine, GenerateAndRenderUseTheBundledModelWithoutModelOption) {
  const std::string out = test::temp_path("default_generated.npy");
  auto generated = test::run_posegen("generate --action walk --count 2 --seed 1 --out " + out);
  ASSERT_EQ(generated.exit_code, 0) << generated.output;
  EXPECT_EQ(read_npy(out).sizes(), (std::vector<int64_t>{2, 60, 72}));
  const std::string figure = test::temp_path("default_render.png");
  fs::remove(figure);
  auto rendered = test::run_posegen("render --action eat --count 3 --overview --out " + figure);
  ASSERT_EQ(rendered.exit_code, 0) << rendered.output;
  EXPECT_GT(fs::file_size(figure), 1000u);
  auto both = test::run_posegen("render " + out + " --action eat --out " + figure);
  EXPECT_NE(both.exit_code, 0);
  EXPECT_NE(both.output.find("not both"), std::string::npos) << both.output;
  // Without a bundled model the error says so.
  setenv("POSEGEN_MODEL", "/nonexistent/model", 1);
  auto missing = test::run_posegen("generate --action walk --out " + out);
  unsetenv("POSEGEN_MODEL");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.output.find("/nonexistent/model"), std::string::npos) << missing.output;
}

// Tests that need ../shared live in suites named RealData*.
using RealDataBundledModel = BundledModel;
INSTANTIATE_TEST_SUITE_P(Shipped, RealDataBundledModel,
                         kShippedModels,
                         bundled_name);

TEST_P(RealDataBundledModel, SamplesClassifyAtTheCommittedAccuracy) {
  POSEGEN_REQUIRE_SHARED(shared);
  const auto committed = nlohmann::json::parse(read_file(dir() + "/metrics.json"));
  const double committed_accuracy = committed.at("metrics").at("accuracy").at("mean").get<double>();
  EvaluationSources sources;
  sources.model_dir = dir();
  sources.data_dir = test::humanact12_dir();
  sources.classifier = shared + "/models/action2motion/action_recognition_model_humanact12.tar";
  EvaluationConfig config;
  // The committed figures' own protocol (files from before protocols existed were a2m-uniform).
  config.protocol = parse_protocol(committed.at("settings").value("protocol", "a2m-uniform"));
  config.samples = 600;  // reduced from the committed 3000 x 20
  config.replications = 1;
  config.seed = 11;
  const EvaluationResult result = evaluate(sources, config);
  const double accuracy = result.metrics.at("accuracy").mean;
  // Three binomial standard deviations at 600 samples, plus the committed figure's own ci95.
  const double tolerance = 3 * std::sqrt(committed_accuracy * (1 - committed_accuracy) / config.samples) +
                           committed.at("metrics").at("accuracy").at("ci95").get<double>();
  std::cout << "bundled model accuracy " << accuracy << " (committed " << committed_accuracy << " +- " << tolerance << ")\n";
  EXPECT_NEAR(accuracy, committed_accuracy, tolerance);
}

// Every committed checkpoint passes the archive check that loading runs (so old checkpoints still
// load), and a copy with damaged bytes is refused on load, naming the file, rather than sampled.
TEST(CheckpointIntegrity, CommittedCheckpointsPassAndDamagedOnesAreRefused) {
  int checked = 0;
  for (const char* tree : {"models", "results"})
    for (const auto& entry : fs::recursive_directory_iterator(std::string(POSEGEN_SOURCE_DIR) + "/" + tree))
      if (entry.path().filename() == "checkpoint.pt") {
        EXPECT_NO_THROW(check_zip_archive(read_file(entry.path().string()), entry.path().string())) << entry.path();
        ++checked;
      }
  EXPECT_GT(checked, 20);

  const std::string dir = test::temp_path("damaged_checkpoint");
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const char* file : {"checkpoint.pt", "config.json"}) fs::copy_file(kModels + "default/" + file, dir + "/" + file);
  std::string bytes = read_file(dir + "/checkpoint.pt");
  for (size_t at = bytes.size() / 3; at < bytes.size() / 3 + 100; ++at) bytes[at] = static_cast<char>(bytes[at] ^ 0x5a);
  write_text_atomically(dir + "/checkpoint.pt", bytes);
  try {
    load_generator(dir, torch::kCPU);
    ADD_FAILURE() << "a damaged checkpoint loaded";
  } catch (const Error& error) {
    EXPECT_NE(std::string(error.what()).find(dir + "/checkpoint.pt"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("corrupt"), std::string::npos) << error.what();
  }
  const auto cli = test::run_posegen("generate --model " + dir + " --action walk --out " + dir + "/walk.npy");
  EXPECT_EQ(cli.exit_code, 1) << cli.output;
  EXPECT_NE(cli.output.find("is corrupt"), std::string::npos) << cli.output;
  EXPECT_FALSE(fs::exists(dir + "/walk.npy"));

  // An input the fuzzer (scripts/dev/fuzz.sh zip_archive) read past the buffer with: a ZIP64 central
  // directory offset of 2^64 - 1, whose bounds check wrapped. Now a clean error.
  const std::string wrapped = std::string(POSEGEN_SOURCE_DIR) + "/tests/data/fuzz_regressions/zip64_directory_offset_wraps.pt";
  EXPECT_THROW(check_zip_archive(read_file(wrapped), wrapped), Error);

  // A truncated file is refused too.
  write_text_atomically(dir + "/checkpoint.pt", read_file(kModels + "default/checkpoint.pt").substr(0, 1000000));
  EXPECT_THROW(load_generator(dir, torch::kCPU), Error);
}
