// Owns `posegen report`: one self-contained HTML file (no server, no network)
// with an orbitable, playable three.js view of every motion, the metrics
// table and the training loss curves. three.js comes from web/ (npm, pinned),
// bundled once by esbuild and inlined into each report.
#pragma once
#include <string>

namespace posegen {

struct ReportOptions {
  std::string motions, labels, metrics, run_dir, output;
  std::string skeleton = "humanact12";
  std::string three_js;  // bundle path; default $POSEGEN_THREE_JS or <source>/web/dist/three.iife.js
  double fps = 20;
};
std::string three_js_bundle_path(const ReportOptions& options);
// Returns a one-line description (path and size) of what was written.
std::string write_report(const ReportOptions& options);

}  // namespace posegen
