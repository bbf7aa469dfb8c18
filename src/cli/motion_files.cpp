#include "cli/motion_files.h"

#include <cmath>
#include <filesystem>

#include "data/dataset.h"
#include "data/humanact12.h"
#include "data/motion_file.h"
#include "util/error.h"

namespace posegen::cli {

void add_motion_file_options(CLI::App* command, MotionFileOptions& options) {
  command->add_option("motions", options.input, "motions .npy: (N, T, 72), (T, 72) or (T, 24, 3); or a .bvh file")->required();
  command->add_option("--index", options.index, "which sequence")->capture_default_str();
  command->add_option("--labels", options.labels, "labels .npy, (N,) or per frame (N, T), for captions");
  command->add_option("--skeleton", options.skeleton, "built-in skeleton name or skeleton JSON file")->capture_default_str();
  command->add_option("--dataset", options.dataset, "dataset manifest: its skeleton, and its class names for --labels");
  add_bvh_input_options(command, options.bvh_units, "up axis of BVH files read or written (y, -y, z, -z)");
}

void add_bvh_input_options(CLI::App* command, BvhUnits& units, const std::string& up_axis_help) {
  command->add_option("--bvh-up-axis", units.up_axis, up_axis_help)->capture_default_str();
  command->add_option("--unit-scale", units.unit_scale, "BVH input: metres per file unit (0.01 for centimetres)")
      ->capture_default_str();
}

void add_fps_option(CLI::App* command, std::optional<double>& fps, const std::string& help) {
  command->add_option_function<double>("--fps", [&fps](const double& value) { fps = value; },
                                       help + " (default: a BVH input's own frame rate, else 20)");
}

double frame_rate_for_output(const std::optional<double>& fps, double file_frame_rate, const std::string& source) {
  if (fps) return *fps;  // the writers refuse one that is not positive, naming --fps
  if (file_frame_rate == 0) return kDefaultFps;
  if (!std::isfinite(file_frame_rate)) fail(source, "its Frame Time is too small to give a frame rate; give --fps");
  return file_frame_rate;
}

MotionVocabulary motion_vocabulary(const std::string& skeleton, const std::string& dataset) {
  if (dataset.empty()) return {skeleton_by_name(skeleton), coarse_action_names()};
  const DatasetManifest manifest = read_dataset_manifest(dataset);
  return {manifest_skeleton(manifest), manifest_class_names(manifest)};
}

LoadedMotions load_motions(const MotionFileOptions& options) {
  LoadedMotions loaded;
  const MotionVocabulary vocabulary = motion_vocabulary(options.skeleton, options.dataset);
  loaded.skeleton = vocabulary.skeleton;
  const MotionArray motion = read_motion_array(options.input, loaded.skeleton, options.bvh_units);
  loaded.joints = motion.values;
  loaded.frame_rate = motion.frame_rate;
  if (options.index < 0 || options.index >= loaded.joints.size(0))
    fail("--index " + std::to_string(options.index),
         "out of range: " + options.input + " has " + std::to_string(loaded.joints.size(0)) + " sequences");
  if (!options.labels.empty()) {
    ActionLabels labels =
        read_action_labels(options.labels, loaded.joints.size(0), loaded.joints.size(1), vocabulary.class_names);
    loaded.captions = std::move(labels.captions);
    loaded.frame_captions = std::move(labels.per_frame);
  }
  return loaded;
}

void check_writable(const std::string& path) {
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent)) fail(path, "cannot write: directory does not exist");
}

}  // namespace posegen::cli
