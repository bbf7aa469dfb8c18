#include "skeleton/axes.h"

#include <cmath>
#include <vector>

#include "util/error.h"

namespace posegen {

SpineDirection spine_direction(const Skeleton& skeleton, const torch::Tensor& joints) {
  int head = -1;
  for (size_t c = 0; c < skeleton.chains.size(); ++c)
    if (skeleton.chains[c][0] == 0 && (skeleton.chain_sides.empty() || skeleton.chain_sides[c] == "centre"))
      head = skeleton.chains[c].back();
  if (head < 0) head = skeleton.chains[0].back();
  auto flat = joints.reshape({-1, skeleton.num_joints(), 3}).to(torch::kFloat64);
  const auto spines = flat.select(1, head) - flat.select(1, 0);  // (N, 3)
  const auto mean = spines.mean(0);
  return {{mean[0].item<double>(), mean[1].item<double>(), mean[2].item<double>()},
          spines.norm(2, -1).mean().item<double>()};
}

std::array<double, 3> infer_up_axis(const Skeleton& skeleton, const torch::Tensor& joints) {
  const auto direction = spine_direction(skeleton, joints).mean;
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (std::abs(direction[k]) > std::abs(direction[axis])) axis = k;
  std::array<double, 3> up{0, 0, 0};
  up[axis] = direction[axis] >= 0 ? 1.0 : -1.0;
  return up;
}

std::array<double, 3> parse_up_axis(const std::string& name, const std::string& option) {
  const std::vector<std::string> names = {"x", "y", "z", "-x", "-y", "-z"};
  for (size_t i = 0; i < names.size(); ++i)
    if (name == names[i]) {
      std::array<double, 3> up{0, 0, 0};
      up[i % 3] = i < 3 ? 1.0 : -1.0;
      return up;
    }
  fail(option + " " + name, "unknown axis (use x, y, z, -x, -y or -z)");
}

torch::Tensor mirror_reflection(const Skeleton& skeleton, const torch::Tensor& joints) {
  const auto up = infer_up_axis(skeleton, joints);
  const auto lateral = camera_lateral_axis(torch::tensor({up[0], up[1], up[2]}, torch::kFloat64));
  return torch::eye(3, torch::kFloat64) - 2 * torch::outer(lateral, lateral);
}

torch::Tensor camera_lateral_axis(const torch::Tensor& up) {
  auto lateral = torch::cross(up, torch::tensor({0.0, 0.0, 1.0}, up.options()), 0);
  if (lateral.norm().item<double>() < 0.5) lateral = torch::tensor({1.0, 0.0, 0.0}, up.options());
  return lateral / lateral.norm();
}

torch::Tensor axes_to_humanact12(const std::string& up_axis, const std::string& source) {
  // Row i is where the data's axis i goes.
  std::vector<double> rows;
  if (up_axis == "-y") rows = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  else if (up_axis == "y") rows = {1, 0, 0, 0, -1, 0, 0, 0, -1};   // half a turn about x
  else if (up_axis == "z") rows = {1, 0, 0, 0, 0, 1, 0, -1, 0};    // a quarter turn about x: z -> -y
  else if (up_axis == "-z") rows = {1, 0, 0, 0, 0, -1, 0, 1, 0};
  else fail(source, "up_axis must be -y, y, z or -z, got \"" + up_axis + "\"");
  return torch::tensor(rows, torch::kFloat64).view({3, 3});
}

}  // namespace posegen
