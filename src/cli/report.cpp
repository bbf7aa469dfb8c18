// `posegen report`: reads a motions file, its labels, an evaluation's metrics and a run's loss
// log, and writes one self-contained HTML page with a 3D viewer (output/report).
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <vector>

#include "cli/commands.h"
#include "cli/motion_files.h"
#include "data/bvh_file.h"
#include "data/humanact12.h"
#include "data/motion_file.h"
#include "output/report.h"
#include "training/train_loop.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen::cli {
namespace {

struct ReportOptions {
  std::string motions, labels, metrics, run_dir, output;
  std::string skeleton = "humanact12";
  std::string dataset;  // optional manifest: its skeleton and class names
  BvhUnits bvh_units;   // for a .bvh motions file
  std::optional<double> fps;
};

// The training losses of a run directory, from its log.csv, as the page's script reads them.
nlohmann::json read_losses(const std::string& run_dir) {
  const std::string path = (std::filesystem::path(run_dir) / "log.csv").string();
  if (!std::filesystem::is_regular_file(path)) fail(run_dir, "no log.csv in this run directory");
  const TrainingLog log = read_training_log(path);
  if (log.names.size() < 3) fail(path, "not a posegen training log");
  nlohmann::json series = nlohmann::json::object();
  for (size_t c = 1; c + 1 < log.names.size(); ++c) series[log.names[c]] = log.columns[c];  // the losses
  return {{"iterations", log.columns[0]}, {"series", series}};
}

// The bundle scripts/setup.sh builds: $POSEGEN_THREE_JS, else web/dist in the data folder.
std::string three_js_bundle_path() {
  if (const char* env = std::getenv("POSEGEN_THREE_JS"); env && *env) return env;
  return data_dir() + "/web/dist/three.iife.js";
}

std::string write_report(const ReportOptions& options) {
  ReportContent content;
  const MotionVocabulary vocabulary = motion_vocabulary(options.skeleton, options.dataset);
  content.skeleton = vocabulary.skeleton;
  if (!is_bvh_path(options.motions) && options.bvh_units.up_axis != "y") fail("--bvh-up-axis", "is for BVH input");
  const MotionArray motion = read_motion_array(options.motions, content.skeleton, options.bvh_units);
  content.joints = motion.values;  // (N, T, J, 3)
  if (!options.labels.empty()) {
    ActionLabels labels =
        read_action_labels(options.labels, content.joints.size(0), content.joints.size(1), vocabulary.class_names);
    content.names = std::move(labels.captions);
    content.frame_names = std::move(labels.per_frame);
  }
  content.source = options.motions;
  if (!options.metrics.empty()) {
    if (!std::filesystem::is_regular_file(options.metrics)) fail(options.metrics, "metrics file not found");
    try {
      content.metrics = nlohmann::json::parse(read_file(options.metrics));
    } catch (const nlohmann::json::parse_error&) {
      fail(options.metrics, "not valid JSON");
    }
  }
  if (!options.run_dir.empty()) content.losses = read_losses(options.run_dir);
  content.fps = frame_rate_for_output(options.fps, motion.frame_rate, options.motions);
  const std::string bundle_path = three_js_bundle_path();
  if (!std::filesystem::is_regular_file(bundle_path))
    fail(bundle_path, "three.js bundle not found (scripts/setup.sh builds it: npm ci and esbuild in web/)");
  content.three_js = read_file(bundle_path);
  const std::string html = report_html(content);
  write_text_atomically(options.output, html);
  std::ostringstream out;
  out << "wrote " << options.output << " (" << content.joints.size(0) << " motions, " << (html.size() + 512) / 1024
      << " KiB)";
  return out.str();
}

}  // namespace

void add_report_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("report", "Write a self-contained HTML report with a 3D viewer");
  auto options = std::make_shared<ReportOptions>();
  command->add_option("--motions", options->motions, "motions .npy: (N, T, 72), (T, 72) or (T, 24, 3); or a .bvh file")->required();
  command->add_option("--labels", options->labels, "labels .npy, (N,) or per frame (N, T) (generate --actions)");
  command->add_option("--metrics", options->metrics, "metrics JSON from posegen evaluate --json");
  command->add_option("--run", options->run_dir, "training run directory (for its loss curves)");
  command->add_option("--out", options->output, "report .html")->required();
  command->add_option("--skeleton", options->skeleton, "built-in skeleton name or skeleton JSON file")->capture_default_str();
  command->add_option("--dataset", options->dataset, "dataset manifest: its skeleton, and its class names for --labels");
  add_fps_option(command, options->fps, "playback frame rate");
  add_bvh_input_options(command, options->bvh_units, "BVH input: its up axis (y, -y, z, -z)");
  command->callback([=, &selected] { selected = [=] { std::cout << write_report(*options) << "\n"; }; });
}

}  // namespace posegen::cli
