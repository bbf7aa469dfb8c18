// What `posegen render`, `export`, `report` and `convert` share: reading the motions file they are
// given, and the frame rate of what they write.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include <CLI/CLI.hpp>

#include "data/motion_file.h"
#include "skeleton/skeleton.h"

namespace posegen::cli {

struct MotionFileOptions {
  std::string input;
  std::string labels;  // optional: action labels for captions
  std::string skeleton = "humanact12";
  std::string dataset;  // optional manifest: its skeleton and class names replace --skeleton's and HumanAct12's
  int index = 0;
  BvhUnits bvh_units;  // a BVH file's up axis (read, and written by export) and metres per file unit
  std::optional<double> fps;  // --fps if given: see frame_rate_for_output
};
// The skeleton and the caption of each label: a manifest's (`dataset` non-empty), else `skeleton`'s
// and HumanAct12's 12 coarse class names. Shared with `report`.
struct MotionVocabulary {
  Skeleton skeleton;
  std::vector<std::string> class_names;
};
MotionVocabulary motion_vocabulary(const std::string& skeleton, const std::string& dataset);
// Registers the options above (the motions file as the positional argument).
void add_motion_file_options(CLI::App* command, MotionFileOptions& options);
// --bvh-up-axis and --unit-scale, for a command that reads BVH files.
void add_bvh_input_options(CLI::App* command, BvhUnits& units, const std::string& up_axis_help);
// --fps, left unset when not given.
void add_fps_option(CLI::App* command, std::optional<double>& fps, const std::string& help);

// What a command writes plays at --fps if given, else at the motions file's own rate (a BVH file's
// Frame Time: re-exporting a 120 fps capture at 20 would play it six times slower), else at 20,
// HumanAct12's rate and every bundled model's. `source` names the file in the error.
constexpr double kDefaultFps = 20;
double frame_rate_for_output(const std::optional<double>& fps, double file_frame_rate, const std::string& source);

struct LoadedMotions {
  Skeleton skeleton;
  torch::Tensor joints;  // (N, T, J, 3)
  std::vector<std::string> captions;  // the labels' action names; empty without --labels
  std::vector<std::vector<std::string>> frame_captions;  // each frame's, for per-frame labels
  double frame_rate = 0;  // the file's own, or 0 (data/motion_file.h)
};
// Reads the file and checks --index against it.
LoadedMotions load_motions(const MotionFileOptions& options);

// Fails naming `path` when its folder does not exist, before any drawing is spent on it.
void check_writable(const std::string& path);

}  // namespace posegen::cli
