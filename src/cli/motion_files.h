// What `posegen render` and `posegen export` share: reading the motions file they are given.
#pragma once
#include <string>
#include <vector>

#include <torch/torch.h>

#include <CLI/CLI.hpp>

#include "skeleton/skeleton.h"

namespace posegen::cli {

struct MotionFileOptions {
  std::string input;
  std::string labels;  // optional: action labels for captions
  std::string skeleton = "humanact12";
  std::string dataset;  // optional manifest: its skeleton and class names replace --skeleton's and HumanAct12's
  int index = 0;
  std::string bvh_up_axis = "y";  // a BVH file's up axis, read or written (data/bvh_file.h)
  double unit_scale = 1.0;        // a BVH file's metres per file unit, read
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

struct LoadedMotions {
  Skeleton skeleton;
  torch::Tensor joints;  // (N, T, J, 3)
  std::vector<std::string> captions;  // the labels' action names; empty without --labels
};
// Reads the file and checks --index against it.
LoadedMotions load_motions(const MotionFileOptions& options);

// Fails naming `path` when its folder does not exist, before any drawing is spent on it.
void check_writable(const std::string& path);

}  // namespace posegen::cli
