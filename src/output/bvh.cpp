#include "output/bvh.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen {
namespace {

struct Node {
  std::string name;
  int parent = -1;               // node index
  int joint = -1;                // skeleton joint placed by this node (-1 for helpers)
  int rotation_bone = -1;        // the joint whose bone's world rotation this node takes (-1: inherit)
  bool helper = false;
  std::vector<int> children;
};

std::vector<Node> build_hierarchy(const Skeleton& skeleton) {
  std::vector<std::vector<int>> children(skeleton.num_joints());
  for (int j = 1; j < skeleton.num_joints(); ++j) children[skeleton.parents[j]].push_back(j);
  std::vector<Node> nodes;
  // Depth-first, so the MOTION columns follow the HIERARCHY order.
  std::function<void(int, int)> visit = [&](int joint, int parent_node) {
    const int index = static_cast<int>(nodes.size());
    nodes.push_back({skeleton.joint_names[joint], parent_node, joint, -1, false, {}});
    if (parent_node >= 0) nodes[parent_node].children.push_back(index);
    const auto& kids = children[joint];
    if (kids.size() == 1) {
      nodes[index].rotation_bone = kids[0];
      visit(kids[0], index);
    } else {
      for (int child : kids) {
        const int helper = static_cast<int>(nodes.size());
        nodes.push_back({skeleton.joint_names[child] + "_branch", index, -1, child, true, {}});
        nodes[index].children.push_back(helper);
        visit(child, helper);
      }
    }
  };
  visit(0, -1);
  return nodes;
}

std::string number(double value) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(6) << (std::abs(value) < 5e-7 ? 0.0 : value);
  return out.str();
}

}  // namespace

std::array<double, 3> euler_zxy(const torch::Tensor& rotation) {
  auto r = rotation.to(torch::kFloat64).contiguous();
  auto m = r.accessor<double, 2>();
  const double sx = std::clamp(m[2][1], -1.0, 1.0);
  const double x = std::asin(sx);
  double z, y;
  if (std::abs(sx) < 1 - 1e-9) {
    z = std::atan2(-m[0][1], m[1][1]);
    y = std::atan2(-m[2][0], m[2][2]);
  } else {  // gimbal lock: only z + y (or z - y) is defined; put it all in z
    y = 0;
    z = std::atan2(m[1][0], m[0][0]);
  }
  return {z, x, y};
}

std::string bvh_text(const Skeleton& skeleton, const torch::Tensor& joints_in, double fps, const std::string& up_axis) {
  require_positive(fps, "--fps");
  // axes_to_humanact12 takes the file's axes to posegen's (row vectors, joints @ R); its
  // transpose takes them back.
  auto joints = torch::matmul(joints_in.to(torch::kFloat64), axes_to_humanact12(up_axis, "--bvh-up-axis").t());
  TORCH_CHECK(joints.dim() == 3 && joints.size(1) == skeleton.num_joints() && joints.size(2) == 3, "bvh expects (T, J, 3)");
  const int64_t frames = joints.size(0);
  const int joint_count = skeleton.num_joints();
  auto pose = inverse_kinematics(skeleton, joints);             // (T, J, 3)
  auto lengths = bone_lengths(skeleton, joints);                 // (T, J)
  auto local = exp_map(pose);                                    // (T, J, 3, 3)
  // World rotation of each bone, as forward kinematics composes it.
  std::vector<torch::Tensor> world(joint_count);
  const auto rotation_parents = skeleton.rotation_parents();
  for (const auto& chain : skeleton.chains)
    for (size_t i = 1; i < chain.size(); ++i) {
      const int j = chain[i];
      world[j] = rotation_parents[j] < 0 ? local.select(1, j) : torch::matmul(world[rotation_parents[j]], local.select(1, j));
    }
  const bool varying = (lengths - lengths[0]).abs().max().item<double>() > 1e-6;
  const auto nodes = build_hierarchy(skeleton);
  // Global rotation of each node per frame: its bone's world rotation, or its parent's.
  auto identity = torch::eye(3, torch::kFloat64).expand({frames, 3, 3});
  std::vector<torch::Tensor> global(nodes.size());
  for (size_t n = 0; n < nodes.size(); ++n) {
    const auto& node = nodes[n];
    global[n] = node.rotation_bone >= 0 ? world[node.rotation_bone] : node.parent >= 0 ? global[node.parent] : identity;
  }
  auto offset_of = [&](const Node& node, int64_t frame) {
    std::array<double, 3> offset{0, 0, 0};
    if (node.joint > 0) {
      const double length = lengths[frame][node.joint].item<double>();
      for (int k = 0; k < 3; ++k) offset[k] = length * skeleton.rest_directions[node.joint][k];
    }
    return offset;
  };

  std::ostringstream out;
  out << "HIERARCHY\n";
  std::function<void(int, int)> write_node = [&](int n, int depth) {
    const Node& node = nodes[n];
    const std::string indent(2 * depth, ' ');
    out << indent << (node.parent < 0 ? "ROOT " : "JOINT ") << node.name << "\n" << indent << "{\n";
    const auto offset = offset_of(node, 0);
    out << indent << "  OFFSET " << number(offset[0]) << " " << number(offset[1]) << " " << number(offset[2]) << "\n";
    const bool positions = node.parent < 0 || (varying && node.joint > 0);
    out << indent << "  CHANNELS " << (positions ? "6 Xposition Yposition Zposition " : "3 ")
        << "Zrotation Xrotation Yrotation\n";
    for (int child : node.children) write_node(child, depth + 1);
    if (node.children.empty())
      out << indent << "  End Site\n" << indent << "  {\n" << indent << "    OFFSET 0.000000 0.000000 0.000000\n"
          << indent << "  }\n";
    out << indent << "}\n";
  };
  write_node(0, 0);
  out << "MOTION\nFrames: " << frames << "\nFrame Time: " << std::setprecision(8) << 1.0 / fps << "\n";
  for (int64_t t = 0; t < frames; ++t) {
    std::string line;
    for (size_t n = 0; n < nodes.size(); ++n) {
      const Node& node = nodes[n];
      if (node.parent < 0) {
        for (int k = 0; k < 3; ++k) line += number(pose[t][0][k].item<double>()) + " ";
      } else if (varying && node.joint > 0) {
        const auto offset = offset_of(node, t);
        for (int k = 0; k < 3; ++k) line += number(offset[k]) + " ";
      }
      auto parent_global = node.parent >= 0 ? global[node.parent][t] : identity[t];
      const auto angles = euler_zxy(torch::matmul(parent_global.t(), global[n][t]));
      for (double a : angles) line += number(a * 180.0 / M_PI) + " ";
    }
    line.back() = '\n';
    out << line;
  }
  return out.str();
}

void write_bvh(const std::string& path, const Skeleton& skeleton, const torch::Tensor& joints, double fps,
               const std::string& up_axis) {
  write_text_atomically(path, bvh_text(skeleton, joints, fps, up_axis));
}

void write_joints_json(const std::string& path, const Skeleton& skeleton, const torch::Tensor& joints, double fps) {
  require_positive(fps, "--fps");
  auto values = joints.to(torch::kFloat64).contiguous();
  auto a = values.accessor<double, 3>();
  nlohmann::json frames = nlohmann::json::array();
  for (int64_t t = 0; t < values.size(0); ++t) {
    nlohmann::json frame = nlohmann::json::array();
    for (int64_t j = 0; j < values.size(1); ++j)
      frame.push_back({std::round(a[t][j][0] * 1e5) / 1e5, std::round(a[t][j][1] * 1e5) / 1e5,
                       std::round(a[t][j][2] * 1e5) / 1e5});
    frames.push_back(frame);
  }
  write_text_atomically(path, nlohmann::json{{"skeleton", skeleton_to_json(skeleton)}, {"fps", fps}, {"frames", frames}}.dump() + "\n");
}

}  // namespace posegen
