#include "skeleton/kinematics.h"

#include "util/error.h"

namespace posegen {
namespace {

using torch::indexing::Ellipsis;
using torch::indexing::Slice;

// Below this squared angle the closed forms lose precision; Taylor series take over.
constexpr double kSmallAngleSquared = 1e-8;

torch::Tensor rest_direction_tensor(const Skeleton& skeleton, const torch::TensorOptions& options) {
  std::vector<double> flat;
  for (const auto& d : skeleton.rest_directions) flat.insert(flat.end(), d.begin(), d.end());
  return torch::tensor(flat, torch::kFloat64).reshape({skeleton.num_joints(), 3}).to(options);
}

torch::Tensor parent_index(const Skeleton& skeleton, const torch::Device& device) {
  return torch::tensor(skeleton.parents, torch::kLong).clamp_min(0).to(device);
}

}  // namespace

torch::Tensor camera_lateral_axis(const torch::Tensor& up) {
  auto lateral = torch::cross(up, torch::tensor({0.0, 0.0, 1.0}, up.options()), 0);
  if (lateral.norm().item<double>() < 0.5) lateral = torch::tensor({1.0, 0.0, 0.0}, up.options());
  return lateral / lateral.norm();
}

torch::Tensor exp_map(const torch::Tensor& axis_angle) {
  TORCH_CHECK(axis_angle.size(-1) == 3, "exp_map expects (..., 3)");
  auto theta_sq = (axis_angle * axis_angle).sum(-1, /*keepdim=*/true).unsqueeze(-1);  // (..., 1, 1)
  auto small = theta_sq < kSmallAngleSquared;
  // Evaluate the closed form on a safe angle so its gradient is finite where unused.
  auto safe_sq = torch::where(small, torch::ones_like(theta_sq), theta_sq);
  auto safe_theta = safe_sq.sqrt();
  auto sin_over_theta = torch::where(small, 1.0 - theta_sq / 6.0, safe_theta.sin() / safe_theta);
  auto one_minus_cos_over_sq =
      torch::where(small, 0.5 - theta_sq / 24.0, (1.0 - safe_theta.cos()) / safe_sq);
  auto x = axis_angle.select(-1, 0), y = axis_angle.select(-1, 1), z = axis_angle.select(-1, 2);
  auto zero = torch::zeros_like(x);
  std::vector<int64_t> matrix_shape = axis_angle.sizes().vec();
  matrix_shape.back() = 3;
  matrix_shape.push_back(3);
  auto k = torch::stack({zero, -z, y, z, zero, -x, -y, x, zero}, -1).reshape(matrix_shape);
  auto identity = torch::eye(3, axis_angle.options()).expand(matrix_shape);
  return identity + sin_over_theta * k + one_minus_cos_over_sq * torch::matmul(k, k);
}

torch::Tensor quaternion_from_matrix(const torch::Tensor& rotation) {
  // Shepperd's method: pick the largest of (trace, diagonal) to divide by, so
  // the result is accurate for every angle including pi.
  auto m = [&](int i, int j) { return rotation.select(-2, i).select(-1, j); };
  auto m00 = m(0, 0), m11 = m(1, 1), m22 = m(2, 2);
  auto trace = m00 + m11 + m22;
  auto candidates = torch::stack({trace, m00, m11, m22}, -1);  // (..., 4)
  auto choice = candidates.argmax(-1, /*keepdim=*/true);

  auto clamp_sqrt = [](const torch::Tensor& t) { return t.clamp_min(1e-12).sqrt(); };
  // Each row is 4*q*q_k for the branch k, laid out as (w, x, y, z).
  auto r_w = clamp_sqrt(1.0 + trace);
  auto q_w = torch::stack({r_w * r_w, m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)}, -1) / (2.0 * r_w.unsqueeze(-1));
  auto r_x = clamp_sqrt(1.0 + m00 - m11 - m22);
  auto q_x = torch::stack({m(2, 1) - m(1, 2), r_x * r_x, m(0, 1) + m(1, 0), m(0, 2) + m(2, 0)}, -1) / (2.0 * r_x.unsqueeze(-1));
  auto r_y = clamp_sqrt(1.0 - m00 + m11 - m22);
  auto q_y = torch::stack({m(0, 2) - m(2, 0), m(0, 1) + m(1, 0), r_y * r_y, m(1, 2) + m(2, 1)}, -1) / (2.0 * r_y.unsqueeze(-1));
  auto r_z = clamp_sqrt(1.0 - m00 - m11 + m22);
  auto q_z = torch::stack({m(1, 0) - m(0, 1), m(0, 2) + m(2, 0), m(1, 2) + m(2, 1), r_z * r_z}, -1) / (2.0 * r_z.unsqueeze(-1));
  auto all = torch::stack({q_w, q_x, q_y, q_z}, -2);  // (..., 4 branches, 4)
  std::vector<int64_t> index_shape = choice.sizes().vec();
  index_shape.push_back(4);
  auto picked = all.gather(-2, choice.unsqueeze(-1).expand(index_shape)).squeeze(-2);
  return picked / picked.norm(2, -1, true);
}

torch::Tensor quaternion_log(const torch::Tensor& quaternion) {
  // Use the hemisphere with w >= 0 so the angle lies in [0, pi].
  auto sign = torch::where(quaternion.select(-1, 0) < 0, -torch::ones_like(quaternion.select(-1, 0)),
                           torch::ones_like(quaternion.select(-1, 0)))
                  .unsqueeze(-1);
  auto q = quaternion * sign;
  auto w = q.select(-1, 0).unsqueeze(-1);
  auto xyz = q.index({Ellipsis, Slice(1, 4)});
  auto sin_half_sq = (xyz * xyz).sum(-1, true);
  auto small = sin_half_sq < kSmallAngleSquared;
  auto safe_sin_half = torch::where(small, torch::ones_like(sin_half_sq), sin_half_sq).sqrt();
  // angle / sin(angle/2) with angle = 2 atan2(|xyz|, w); near 0 its series is 2/w (1 - s^2/(3 w^2)).
  auto scale = torch::where(small, 2.0 / w * (1.0 - sin_half_sq / (3.0 * w * w)),
                            2.0 * torch::atan2(safe_sin_half, w) / safe_sin_half);
  return xyz * scale;
}

torch::Tensor log_map(const torch::Tensor& rotation) {
  TORCH_CHECK(rotation.size(-1) == 3 && rotation.size(-2) == 3, "log_map expects (..., 3, 3)");
  return quaternion_log(quaternion_from_matrix(rotation));
}

torch::Tensor quaternion_multiply(const torch::Tensor& a, const torch::Tensor& b) {
  auto aw = a.select(-1, 0), ax = a.select(-1, 1), ay = a.select(-1, 2), az = a.select(-1, 3);
  auto bw = b.select(-1, 0), bx = b.select(-1, 1), by = b.select(-1, 2), bz = b.select(-1, 3);
  return torch::stack({aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                       aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw},
                      -1);
}

torch::Tensor quaternion_conjugate(const torch::Tensor& q) {
  auto sign = torch::tensor({1.0, -1.0, -1.0, -1.0}, q.options());
  return q * sign;
}

torch::Tensor swing_quaternion(const torch::Tensor& from, const torch::Tensor& to) {
  auto dot = (from * to).sum(-1, true);
  auto cross = torch::cross(from, to, -1);
  auto q = torch::cat({1.0 + dot, cross}, -1);  // unnormalised half-way quaternion
  // Antiparallel: any axis perpendicular to `from` works; cross with the basis
  // vector least aligned with it.
  auto abs_from = from.abs();
  auto basis = torch::zeros_like(from).scatter_(-1, abs_from.argmin(-1, true), 1.0);
  auto perpendicular = torch::cross(from, basis, -1);
  perpendicular = perpendicular / perpendicular.norm(2, -1, true);
  auto flipped = torch::cat({torch::zeros_like(dot), perpendicular}, -1);
  auto antiparallel = (1.0 + dot) < 1e-10;
  q = torch::where(antiparallel, flipped, q);
  return q / q.norm(2, -1, true);
}

torch::Tensor bone_lengths(const Skeleton& skeleton, const torch::Tensor& joints) {
  TORCH_CHECK(joints.size(-2) == skeleton.num_joints() && joints.size(-1) == 3,
              "bone_lengths expects (..., J, 3)");
  auto parent_joints = joints.index_select(-2, parent_index(skeleton, joints.device()));
  return (joints - parent_joints).norm(2, -1);  // root: |j0 - j0| = 0
}

torch::Tensor inverse_kinematics(const Skeleton& skeleton, const torch::Tensor& joints) {
  const int joint_count = skeleton.num_joints();
  TORCH_CHECK(joints.size(-2) == joint_count && joints.size(-1) == 3,
              "inverse_kinematics expects (..., J, 3)");
  auto options = joints.options();
  auto bones = joints - joints.index_select(-2, parent_index(skeleton, joints.device()));                    // (..., J, 3)
  auto directions = bones / bones.norm(2, -1, true).clamp_min(1e-12);
  auto rest = rest_direction_tensor(skeleton, options);
  // World rotation of each bone: the swing from its rest direction to its direction.
  auto world = swing_quaternion(rest.expand_as(directions), directions);  // (..., J, 4)
  // Local rotation = inverse of the previous bone's world rotation, times this one;
  // identity for the first bone of each chain.
  std::vector<int64_t> previous(joint_count);
  const auto rotation_parents = skeleton.rotation_parents();
  for (int j = 0; j < joint_count; ++j) previous[j] = rotation_parents[j] < 0 ? joint_count : rotation_parents[j];
  std::vector<int64_t> identity_shape = world.sizes().vec();
  identity_shape[identity_shape.size() - 2] = 1;
  auto identity = torch::zeros(identity_shape, options);
  identity.select(-1, 0).fill_(1.0);
  auto with_identity = torch::cat({world, identity}, -2);
  auto previous_world = with_identity.index_select(-2, torch::tensor(previous, torch::kLong).to(joints.device()));
  auto local = quaternion_multiply(quaternion_conjugate(previous_world), world);
  auto axis_angles = quaternion_log(local);
  auto root = joints.index({Ellipsis, Slice(0, 1), Slice()});
  return torch::cat({root, axis_angles.index({Ellipsis, Slice(1, torch::indexing::None), Slice()})}, -2);
}

torch::Tensor forward_kinematics(const Skeleton& skeleton, const torch::Tensor& pose,
                                 const torch::Tensor& lengths) {
  const int joint_count = skeleton.num_joints();
  TORCH_CHECK(pose.size(-2) == joint_count && pose.size(-1) == 3, "forward_kinematics expects pose (..., J, 3)");
  TORCH_CHECK(lengths.size(-1) == joint_count, "forward_kinematics expects bone lengths (..., J)");
  auto options = pose.options();
  auto rest = rest_direction_tensor(skeleton, options);
  auto offsets = lengths.to(options).unsqueeze(-1) * rest;       // (..., J, 3), broadcast
  auto local = exp_map(pose);                                     // (..., J, 3, 3); row 0 unused
  std::vector<int64_t> batch_shape = pose.sizes().vec();
  batch_shape.resize(batch_shape.size() - 2);
  std::vector<int64_t> offsets_shape = batch_shape;
  offsets_shape.push_back(joint_count);
  offsets_shape.push_back(3);
  offsets = offsets.expand(offsets_shape);

  std::vector<torch::Tensor> world(joint_count), positions(joint_count);
  positions[0] = pose.select(-2, 0);
  for (const auto& chain : skeleton.chains) {
    for (size_t i = 1; i < chain.size(); ++i) {
      const int joint = chain[i];
      auto rotation = local.select(-3, joint);
      world[joint] = i == 1 ? rotation : torch::matmul(world[chain[i - 1]], rotation);
      positions[joint] =
          positions[chain[i - 1]] + torch::matmul(world[joint], offsets.select(-2, joint).unsqueeze(-1)).squeeze(-1);
    }
  }
  return torch::stack(positions, -2);
}

}  // namespace posegen
