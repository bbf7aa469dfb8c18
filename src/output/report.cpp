#include "output/report.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "output/render.h"
#include "output/report_page.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen {
namespace {

// Joints are stored as int16 multiples of this (0.1 mm, +-3.2 m): a quarter of
// float32's size, far below any visible difference.
constexpr double kQuantum = 1e-4;

std::string base64(const std::string& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t chunk = uint32_t(static_cast<unsigned char>(bytes[i])) << 16;
    if (i + 1 < bytes.size()) chunk |= uint32_t(static_cast<unsigned char>(bytes[i + 1])) << 8;
    if (i + 2 < bytes.size()) chunk |= static_cast<unsigned char>(bytes[i + 2]);
    out += table[(chunk >> 18) & 63];
    out += table[(chunk >> 12) & 63];
    out += i + 1 < bytes.size() ? table[(chunk >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? table[chunk & 63] : '=';
  }
  return out;
}

// The training losses of a run directory, from its log.csv.
nlohmann::json read_losses(const std::string& run_dir) {
  const std::string path = (std::filesystem::path(run_dir) / "log.csv").string();
  if (!std::filesystem::is_regular_file(path)) fail(run_dir, "no log.csv in this run directory");
  std::istringstream in(read_file(path));
  std::string header;
  std::getline(in, header);
  std::vector<std::string> columns;
  std::stringstream names(header);
  for (std::string name; std::getline(names, name, ',');) columns.push_back(name);
  if (columns.size() < 3 || columns[0] != "iteration") fail(path, "not a posegen training log");
  nlohmann::json iterations = nlohmann::json::array(), series;
  for (std::string line; std::getline(in, line);) {
    std::stringstream fields(line);
    std::vector<double> row;
    for (std::string field; std::getline(fields, field, ',');) row.push_back(std::stod(field));
    if (row.size() != columns.size()) fail(path, "malformed row: " + line);
    iterations.push_back(row[0]);
    for (size_t c = 1; c + 1 < columns.size(); ++c) series[columns[c]].push_back(row[c]);
  }
  return {{"iterations", iterations}, {"series", series}};
}

// A script body must not contain "</script" (it would end the element early).
std::string script_safe(std::string text) {
  for (size_t at = text.find("</script"); at != std::string::npos; at = text.find("</script", at + 2))
    text.replace(at, 2, "<\\/");
  return text;
}

}  // namespace

std::string three_js_bundle_path(const ReportOptions& options) {
  if (!options.three_js.empty()) return options.three_js;
  if (const char* env = std::getenv("POSEGEN_THREE_JS"); env && *env) return env;
  return std::string(POSEGEN_SOURCE_DIR) + "/web/dist/three.iife.js";
}

std::string write_report(const ReportOptions& options) {
  const Skeleton skeleton = skeleton_by_name(options.skeleton);
  const MotionArray motion = read_motion_array(options.motions, skeleton);
  const torch::Tensor joints = motion.values;  // (N, T, J, 3)
  const int64_t count = joints.size(0), frames = joints.size(1);
  const std::vector<std::string> names =
      options.labels.empty() ? std::vector<std::string>(count) : read_action_labels(options.labels, count);
  if (joints.abs().max().item<double>() > 32767 * kQuantum)
    fail(options.motions, "joints exceed +-3.2 m; is it in metres?");
  nlohmann::json metrics;
  if (!options.metrics.empty()) {
    if (!std::filesystem::is_regular_file(options.metrics)) fail(options.metrics, "metrics file not found");
    try {
      metrics = nlohmann::json::parse(read_file(options.metrics));
    } catch (const nlohmann::json::parse_error&) {
      fail(options.metrics, "not valid JSON");
    }
  }
  const std::string bundle_path = three_js_bundle_path(options);
  if (!std::filesystem::is_regular_file(bundle_path))
    fail(bundle_path, "three.js bundle not found (scripts/setup.sh builds it: npm ci and esbuild in web/)");

  auto quantised = (joints / kQuantum).round().to(torch::kInt16).contiguous();
  const std::string packed(static_cast<const char*>(quantised.data_ptr()), quantised.nbytes());
  const auto up = infer_up_axis(skeleton, joints);
  auto flat = joints.reshape({-1, 3});
  auto low = std::get<0>(flat.min(0)), high = std::get<0>(flat.max(0));
  auto centre = ((low + high) / 2).contiguous();
  const auto up_tensor = torch::tensor({up[0], up[1], up[2]}, torch::kFloat64);
  nlohmann::json data = {
      {"count", count},
      {"frames", frames},
      {"fps", options.fps},
      {"scale", kQuantum},
      {"skeleton", skeleton_to_json(skeleton)},
      {"names", names},
      {"up", up},
      {"ground", (flat * up_tensor).sum(1).min().item<double>()},
      {"centre", {centre[0].item<double>(), centre[1].item<double>(), centre[2].item<double>()}},
      {"radius", std::max(0.5, ((high - low) / 2).norm().item<double>() / 2)},
      {"joints", base64(packed)},
      {"metrics", metrics.is_null() ? nlohmann::json() : metrics},
      {"losses", options.run_dir.empty() ? nlohmann::json() : read_losses(options.run_dir)}};

  std::string html = report_page::kHead;
  html += "<script>\n" + script_safe(read_file(bundle_path)) + "\n</script>\n";
  html += "<script>window.POSEGEN = " + script_safe(data.dump()) + ";</script>\n";
  html += "<script>" + std::string(report_page::kApp) + "</script>\n</body></html>\n";
  write_text_atomically(options.output, html);
  std::ostringstream out;
  out << "wrote " << options.output << " (" << count << " motions, " << (html.size() + 512) / 1024 << " KiB)";
  return out.str();
}

}  // namespace posegen
