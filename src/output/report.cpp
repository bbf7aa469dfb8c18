#include "output/report.h"

#include <string>

#include <nlohmann/json.hpp>

#include "output/report_page.h"
#include "skeleton/axes.h"
#include "util/error.h"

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

// A script body must not contain "</script" (it would end the element early).
std::string script_safe(std::string text) {
  for (size_t at = text.find("</script"); at != std::string::npos; at = text.find("</script", at + 2))
    text.replace(at, 2, "<\\/");
  return text;
}

}  // namespace

std::string report_html(const ReportContent& content) {
  const Skeleton& skeleton = content.skeleton;
  const torch::Tensor& joints = content.joints;  // (N, T, J, 3)
  const int64_t count = joints.size(0), frames = joints.size(1);
  if (!content.names.empty() && static_cast<int64_t>(content.names.size()) != count)
    fail(content.source, std::to_string(content.names.size()) + " names for " + std::to_string(count) + " motions");
  const std::vector<std::string> names = content.names.empty() ? std::vector<std::string>(count) : content.names;
  // Each motion's segments as [first frame, action], from the per-frame names.
  nlohmann::json segments = nlohmann::json::array();
  if (!content.frame_names.empty()) {
    if (static_cast<int64_t>(content.frame_names.size()) != count)
      fail(content.source, std::to_string(content.frame_names.size()) + " label rows for " + std::to_string(count) + " motions");
    for (const auto& frame_names : content.frame_names) {
      nlohmann::json motion = nlohmann::json::array();
      for (size_t t = 0; t < frame_names.size(); ++t)
        if (t == 0 || frame_names[t] != frame_names[t - 1]) motion.push_back({t, frame_names[t]});
      segments.push_back(motion);
    }
  }
  require_positive(content.fps, "--fps");
  if (joints.abs().max().item<double>() > 32767 * kQuantum) fail(content.source, "joints exceed +-3.2 m; is it in metres?");
  auto quantised = (joints / kQuantum).round().to(torch::kInt16).contiguous();
  const std::string packed(static_cast<const char*>(quantised.data_ptr()), quantised.nbytes());
  const auto up = infer_up_axis(skeleton, joints);
  nlohmann::json data = {
      {"count", count},
      {"frames", frames},
      {"fps", content.fps},
      {"scale", kQuantum},
      {"skeleton", skeleton_to_json(skeleton)},
      {"names", names},
      {"segments", segments},
      {"up", up},
      {"joints", base64(packed)},
      {"metrics", content.metrics},
      {"losses", content.losses}};

  std::string html = report_page::kHead;
  html += "<script>\n" + script_safe(content.three_js) + "\n</script>\n";
  html += "<script>window.POSEGEN = " + script_safe(data.dump()) + ";</script>\n";
  html += "<script>" + std::string(report_page::kApp) + "</script>\n</body></html>\n";
  return html;
}

}  // namespace posegen
