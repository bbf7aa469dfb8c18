// `posegen generate`'s options, shared with `render --action`, which samples the same way.
#pragma once
#include <string>

#include <CLI/CLI.hpp>

#include "models/sampling.h"

namespace posegen::cli {

struct GenerateOptions {
  std::string model_dir;  // empty: the bundled model (util/files.h default_model_dir)
  std::string device = "cpu";
  SamplingRequest request;    // its bone_lengths come from bones_from
  std::string bones_from;     // optional reference clip (frame 0's bone lengths)
  std::string output;         // joints (N, T, 3J) float32
  std::string labels_output;  // (N,) int64; default: OUTPUT less .npy, then _labels.npy
};
// --temperature and --initial-temperature, one text for generate, render and evaluate.
void add_temperature_options(CLI::App* command, SamplingTemperature& temperature);

// Loads the model and samples options.request.
SampledMotions sample_motions(const GenerateOptions& options);

}  // namespace posegen::cli
