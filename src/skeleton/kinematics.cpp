#include "skeleton/kinematics.h"

#include <algorithm>
#include <cmath>
#include <vector>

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

// Each joint placed from its chain predecessor, in the skeleton's chain order: `parent` is that
// predecessor, and `inherits` says whether the joint's world rotation composes the predecessor's
// (every bone but a chain's first, as Action2Motion's FK does).
struct ChainOrder {
  std::vector<int64_t> joint, parent;
  std::vector<bool> inherits;
};

ChainOrder chain_order(const Skeleton& skeleton) {
  ChainOrder order;
  for (const auto& chain : skeleton.chains)
    for (size_t i = 1; i < chain.size(); ++i) {
      order.joint.push_back(chain[i]);
      order.parent.push_back(chain[i - 1]);
      order.inherits.push_back(i > 1);
    }
  return order;
}

// Rodrigues' formula for one joint, as exp_map below computes it: R = I + s K + c K^2 with K the
// cross-product matrix of a, u = |a|^2, s = sin(theta)/theta and c = (1 - cos(theta))/u, or
// their Taylor series below kSmallAngleSquared. (3,) -> row-major (3, 3).
template <typename scalar_t>
void rodrigues(const scalar_t* a, scalar_t* rotation) {
  const scalar_t x = a[0], y = a[1], z = a[2], u = x * x + y * y + z * z;
  scalar_t s, c;
  if (u < scalar_t(kSmallAngleSquared)) {
    s = scalar_t(1) - u / scalar_t(6);
    c = scalar_t(0.5) - u / scalar_t(24);
  } else {
    const scalar_t theta = std::sqrt(u);
    s = std::sin(theta) / theta;
    c = (scalar_t(1) - std::cos(theta)) / u;
  }
  rotation[0] = scalar_t(1) + c * (x * x - u), rotation[1] = -s * z + c * x * y, rotation[2] = s * y + c * x * z;
  rotation[3] = s * z + c * x * y, rotation[4] = scalar_t(1) + c * (y * y - u), rotation[5] = -s * x + c * y * z;
  rotation[6] = -s * y + c * x * z, rotation[7] = s * x + c * y * z, rotation[8] = scalar_t(1) + c * (z * z - u);
}

// The gradient of <G, R(a)> with respect to a, for G = dL/dR (3, 3):
//   2a (s'(u) <G, K> + c'(u) <G, K^2>) + s v + c (G a + G^T a - 2 a tr G),
// where v = (G21 - G12, G02 - G20, G10 - G01), so that <G, K> = a . v, and <G, K^2> = a^T G a - u tr G.
template <typename scalar_t>
void rodrigues_backward(const scalar_t* a, const scalar_t* g, scalar_t* d_a) {
  const scalar_t x = a[0], y = a[1], z = a[2], u = x * x + y * y + z * z;
  scalar_t s, c, ds, dc;  // s, c and their derivatives in u
  if (u < scalar_t(kSmallAngleSquared)) {
    s = scalar_t(1) - u / scalar_t(6), c = scalar_t(0.5) - u / scalar_t(24);
    ds = scalar_t(-1) / scalar_t(6), dc = scalar_t(-1) / scalar_t(24);
  } else {
    const scalar_t theta = std::sqrt(u), cos_theta = std::cos(theta);
    s = std::sin(theta) / theta, c = (scalar_t(1) - cos_theta) / u;
    ds = (cos_theta - s) / (2 * u), dc = (s - 2 * c) / (2 * u);
  }
  const scalar_t v[3] = {g[7] - g[5], g[2] - g[6], g[3] - g[1]};
  const scalar_t trace = g[0] + g[4] + g[8];
  scalar_t g_a[3], gt_a[3];  // G a, G^T a
  for (int i = 0; i < 3; ++i) {
    g_a[i] = g[i * 3] * x + g[i * 3 + 1] * y + g[i * 3 + 2] * z;
    gt_a[i] = g[i] * x + g[3 + i] * y + g[6 + i] * z;
  }
  const scalar_t g_k = x * v[0] + y * v[1] + z * v[2];
  const scalar_t g_k_squared = x * g_a[0] + y * g_a[1] + z * g_a[2] - u * trace;
  const scalar_t common = 2 * (ds * g_k + dc * g_k_squared);
  for (int i = 0; i < 3; ++i) d_a[i] = common * a[i] + s * v[i] + c * (g_a[i] + gt_a[i] - 2 * a[i] * trace);
}

// FK on the CPU, with its backward written out: per frame, each joint's local rotation
// L_j = exp_map(a_j), world rotation W_j = W_parent L_j (or L_j for a chain's first bone) and
// position x_j = x_parent + W_j o_j. Through libtorch's autograd the same products cost about
// 100 ms of a training step in small ops, and exp_map another 40 ms; here they are one pass over
// the frames each way.
//   pose (N, J, 3): row 0 the root position, rows 1.. axis-angles; offsets o (N, J, 3) -> positions (N, J, 3)
struct ForwardKinematicsFunction : torch::autograd::Function<ForwardKinematicsFunction> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& pose_in,
                               const torch::Tensor& offsets_in, const ChainOrder& order) {
    const auto pose = pose_in.contiguous(), offsets = offsets_in.contiguous();
    const int64_t frames = pose.size(0), joints = pose.size(1), links = order.joint.size();
    auto local = torch::empty({frames, joints, 3, 3}, pose.options());
    auto world = torch::zeros_like(local);
    auto positions = torch::empty_like(offsets);
    AT_DISPATCH_FLOATING_TYPES(pose.scalar_type(), "forward_kinematics", [&] {
      const scalar_t *q = pose.data_ptr<scalar_t>(), *o = offsets.data_ptr<scalar_t>();
      scalar_t *l = local.data_ptr<scalar_t>(), *w = world.data_ptr<scalar_t>(), *x = positions.data_ptr<scalar_t>();
      at::parallel_for(0, frames, 16, [&](int64_t begin, int64_t end) {
        for (int64_t n = begin; n < end; ++n) {
          const scalar_t *qn = q + n * joints * 3, *on = o + n * joints * 3;
          scalar_t *ln = l + n * joints * 9, *wn = w + n * joints * 9, *xn = x + n * joints * 3;
          for (int e = 0; e < 9; ++e) ln[e] = e % 4 == 0 ? 1 : 0;  // identity: row 0 is the root's position
          for (int64_t j = 1; j < joints; ++j) rodrigues(qn + j * 3, ln + j * 9);
          for (int c = 0; c < 3; ++c) xn[c] = qn[c];
          for (int64_t k = 0; k < links; ++k) {
            const int64_t j = order.joint[k], p = order.parent[k];
            scalar_t* wj = wn + j * 9;
            if (order.inherits[k]) {
              const scalar_t* wp = wn + p * 9;
              for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b)
                  wj[a * 3 + b] = wp[a * 3] * ln[j * 9 + b] + wp[a * 3 + 1] * ln[j * 9 + 3 + b] +
                                  wp[a * 3 + 2] * ln[j * 9 + 6 + b];
            } else {
              for (int e = 0; e < 9; ++e) wj[e] = ln[j * 9 + e];
            }
            for (int a = 0; a < 3; ++a)
              xn[j * 3 + a] = xn[p * 3 + a] + wj[a * 3] * on[j * 3] + wj[a * 3 + 1] * on[j * 3 + 1] +
                              wj[a * 3 + 2] * on[j * 3 + 2];
          }
        }
      });
    });
    ctx->saved_data["pose"] = pose;
    ctx->saved_data["local"] = local;
    ctx->saved_data["offsets"] = offsets;
    ctx->saved_data["world"] = world;
    ctx->saved_data["joint"] = order.joint;
    ctx->saved_data["parent"] = order.parent;
    ctx->saved_data["inherits"] = std::vector<int64_t>(order.inherits.begin(), order.inherits.end());
    return positions;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto pose = ctx->saved_data["pose"].toTensor(), local = ctx->saved_data["local"].toTensor();
    const auto offsets = ctx->saved_data["offsets"].toTensor(), world = ctx->saved_data["world"].toTensor();
    const auto joint = ctx->saved_data["joint"].toIntVector(), parent = ctx->saved_data["parent"].toIntVector();
    const auto inherits = ctx->saved_data["inherits"].toIntVector();
    const int64_t frames = local.size(0), joints = local.size(1), links = joint.size();
    // d positions accumulates each joint's descendants' share as the pass walks back up the chains.
    auto d_positions = grads[0].contiguous().clone();
    auto d_pose = torch::zeros_like(pose), d_offsets = torch::zeros_like(offsets);
    AT_DISPATCH_FLOATING_TYPES(local.scalar_type(), "forward_kinematics_backward", [&] {
      const scalar_t *q = pose.data_ptr<scalar_t>(), *l = local.data_ptr<scalar_t>();
      const scalar_t *o = offsets.data_ptr<scalar_t>(), *w = world.data_ptr<scalar_t>();
      scalar_t *dx = d_positions.data_ptr<scalar_t>(), *dq = d_pose.data_ptr<scalar_t>();
      scalar_t* dof = d_offsets.data_ptr<scalar_t>();
      at::parallel_for(0, frames, 16, [&](int64_t begin, int64_t end) {
        std::vector<scalar_t> d_world(joints * 9);
        scalar_t d_local[9];
        for (int64_t n = begin; n < end; ++n) {
          const scalar_t *qn = q + n * joints * 3, *ln = l + n * joints * 9, *on = o + n * joints * 3;
          const scalar_t* wn = w + n * joints * 9;
          scalar_t *dxn = dx + n * joints * 3, *dqn = dq + n * joints * 3, *don = dof + n * joints * 3;
          std::fill(d_world.begin(), d_world.end(), scalar_t(0));
          for (int64_t k = links - 1; k >= 0; --k) {
            const int64_t j = joint[k], p = parent[k];
            const scalar_t* wj = wn + j * 9;
            scalar_t* dwj = d_world.data() + j * 9;
            const scalar_t* g = dxn + j * 3;  // d x_j, complete: every descendant came later in the order
            for (int a = 0; a < 3; ++a) {
              dxn[p * 3 + a] += g[a];
              for (int b = 0; b < 3; ++b) dwj[a * 3 + b] += g[a] * on[j * 3 + b];  // d W_j += g o_j^T
            }
            for (int b = 0; b < 3; ++b) don[j * 3 + b] = wj[b] * g[0] + wj[3 + b] * g[1] + wj[6 + b] * g[2];  // W_j^T g
            if (inherits[k]) {
              const scalar_t* wp = wn + p * 9;
              scalar_t* dwp = d_world.data() + p * 9;
              for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b) {
                  // d L_j = W_p^T d W_j;  d W_p += d W_j L_j^T
                  d_local[a * 3 + b] = wp[a] * dwj[b] + wp[3 + a] * dwj[3 + b] + wp[6 + a] * dwj[6 + b];
                  dwp[a * 3 + b] += dwj[a * 3] * ln[j * 9 + b * 3] + dwj[a * 3 + 1] * ln[j * 9 + b * 3 + 1] +
                                    dwj[a * 3 + 2] * ln[j * 9 + b * 3 + 2];
                }
            } else {
              for (int e = 0; e < 9; ++e) d_local[e] = dwj[e];
            }
            rodrigues_backward(qn + j * 3, d_local, dqn + j * 3);
          }
          for (int c = 0; c < 3; ++c) dqn[c] = dxn[c];  // the root's position
        }
      });
    });
    return {d_pose, d_offsets, torch::Tensor()};
  }
};

// The same chain by libtorch ops, for other devices. One unbind per tensor rather than a select
// per joint (each select's backward writes a full-size zero gradient), and 3x3 products as
// broadcast sums (libtorch's batched matmul is slow on thousands of 3x3 matrices).
torch::Tensor chain_by_ops(const torch::Tensor& root, const torch::Tensor& local, const torch::Tensor& offsets,
                           const ChainOrder& order) {
  const auto local_rotations = local.unbind(-3);  // J x (N, 3, 3)
  const auto joint_offsets = offsets.unbind(-2);  // J x (N, 3)
  std::vector<torch::Tensor> world(local.size(-3)), positions(local.size(-3));
  positions[0] = root;
  for (size_t k = 0; k < order.joint.size(); ++k) {
    const int64_t j = order.joint[k], p = order.parent[k];
    world[j] = order.inherits[k] ? (world[p].unsqueeze(-1) * local_rotations[j].unsqueeze(-3)).sum(-2)
                                 : local_rotations[j];
    positions[j] = positions[p] + (world[j] * joint_offsets[j].unsqueeze(-2)).sum(-1);
  }
  return torch::stack(positions, -2);
}

}  // namespace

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
  // unbind, not select: select's backward writes a full-size zero gradient per component.
  const auto components = axis_angle.unbind(-1);
  const auto &x = components[0], &y = components[1], &z = components[2];
  auto zero = torch::zeros_like(x);
  std::vector<int64_t> matrix_shape = axis_angle.sizes().vec();
  matrix_shape.back() = 3;
  matrix_shape.push_back(3);
  auto k = torch::stack({zero, -z, y, z, zero, -x, -y, x, zero}, -1).reshape(matrix_shape);
  auto identity = torch::eye(3, axis_angle.options()).expand(matrix_shape);
  // K^2 = a a^T - |a|^2 I for K the cross-product matrix of a.
  auto k_squared = axis_angle.unsqueeze(-1) * axis_angle.unsqueeze(-2) - theta_sq * identity;
  return identity + sin_over_theta * k + one_minus_cos_over_sq * k_squared;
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

namespace {

// FK with the chain part chosen by the caller: `by_ops` forces libtorch's ops (what non-CPU devices run).
torch::Tensor forward_kinematics_impl(const Skeleton& skeleton, const torch::Tensor& pose, const torch::Tensor& lengths,
                                      bool by_ops) {
  const int joint_count = skeleton.num_joints();
  TORCH_CHECK(pose.size(-2) == joint_count && pose.size(-1) == 3, "forward_kinematics expects pose (..., J, 3)");
  TORCH_CHECK(lengths.size(-1) == joint_count, "forward_kinematics expects bone lengths (..., J)");
  auto options = pose.options();
  auto rest = rest_direction_tensor(skeleton, options);
  auto offsets = lengths.to(options).unsqueeze(-1) * rest;       // (..., J, 3), broadcast
  std::vector<int64_t> offsets_shape = pose.sizes().vec();        // (..., J, 3)
  const int64_t frames = pose.numel() / (joint_count * 3);
  const auto flat_offsets = offsets.expand(offsets_shape).reshape({frames, joint_count, 3});
  const ChainOrder order = chain_order(skeleton);
  if (pose.device().is_cpu() && !by_ops)
    return ForwardKinematicsFunction::apply(pose.reshape({frames, joint_count, 3}), flat_offsets, order)
        .view(pose.sizes());
  const auto root = pose.select(-2, 0).reshape({frames, 3});
  const auto flat_local = exp_map(pose).reshape({frames, joint_count, 3, 3});  // row 0 unused
  return chain_by_ops(root, flat_local, flat_offsets, order).view(pose.sizes());
}

}  // namespace

torch::Tensor forward_kinematics(const Skeleton& skeleton, const torch::Tensor& pose, const torch::Tensor& lengths) {
  return forward_kinematics_impl(skeleton, pose, lengths, /*by_ops=*/false);
}

torch::Tensor forward_kinematics_by_ops(const Skeleton& skeleton, const torch::Tensor& pose,
                                        const torch::Tensor& lengths) {
  return forward_kinematics_impl(skeleton, pose, lengths, /*by_ops=*/true);
}

}  // namespace posegen
