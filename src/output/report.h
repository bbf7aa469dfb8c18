// Owns the HTML report: one self-contained page (no server, no network) with an orbitable,
// playable three.js view of every motion, the metrics table and the training loss curves.
// three.js comes from web/ (npm, pinned), bundled once by esbuild and inlined into each report.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

struct ReportContent {
  Skeleton skeleton;
  torch::Tensor joints;            // (N, T, J, 3) metres
  std::vector<std::string> names;  // a caption per motion, or empty
  // Per motion and frame, where motions hold several actions in turn; the viewer names the
  // action of the frame it shows. Empty otherwise.
  std::vector<std::vector<std::string>> frame_names;
  nlohmann::json metrics;          // `posegen evaluate --json`'s object, or null
  nlohmann::json losses;           // {"iterations": [...], "series": {"NAME": [...]}}, or null
  double fps = 20;
  std::string three_js;            // the three.js bundle's source, inlined
  std::string source = "report";   // names the motions in messages (their file)
};
// The page, as one string.
std::string report_html(const ReportContent& content);

}  // namespace posegen
