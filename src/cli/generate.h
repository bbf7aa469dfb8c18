// `posegen generate`'s options, shared with `render --action`, which samples the same way.
#pragma once
#include <string>

#include <CLI/CLI.hpp>

#include "data/motion_file.h"
#include "models/sampling.h"

namespace posegen::cli {

struct GenerateOptions {
  std::string model_dir;  // empty: the bundled model (util/files.h default_model_dir)
  std::string device = "cpu";
  SamplingRequest request;    // its bone_lengths come from bones_from
  std::string bones_from;     // optional reference clip (frame 0's bone lengths)
  std::string actions;        // "walk:40,sit:60": request.segments, parsed when sampling
  std::string start_pose;     // FILE[:FRAME]: request.prefix of one frame
  std::string prefix;         // a clip whose first prefix_frames frames are request.prefix
  int prefix_frames = 0;
  BvhUnits bvh_units;         // how a BVH start pose or prefix is read
  std::string output;         // joints (N, T, 3J) float32
  std::string labels_output;  // (N,) int64; default: OUTPUT less .npy, then _labels.npy
};
// --temperature, --initial-temperature and --guidance, one text for generate, render and evaluate.
void add_sampling_controls(CLI::App* command, SamplingControls& controls);

// --actions, --start-pose, --prefix and --prefix-frames and the BVH options for the latter files:
// what directs a sampled motion, one text for generate and render.
void add_motion_control_options(CLI::App* command, GenerateOptions& options);

// Loads the model and samples options.request.
SampledMotions sample_motions(const GenerateOptions& options);

}  // namespace posegen::cli
