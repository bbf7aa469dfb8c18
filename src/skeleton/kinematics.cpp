#include "skeleton/kinematics.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "util/error.h"
#include "util/simd.h"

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
// their Taylor series below kSmallAngleSquared. c comes from the half angle, 2 sin^2(theta/2) / u:
// 1 - cos(theta) cancels to nothing in float32 just above the threshold (c off by up to ~10x
// there, and the pose gradient with it). The forward keeps s, c and their derivatives in u for
// the backward, which then needs no sine or cosine of its own (they were half of FK's time).
template <typename scalar_t>
struct RodriguesCoefficients {
  scalar_t s, c, ds, dc;
};

template <typename scalar_t>
RodriguesCoefficients<scalar_t> rodrigues_coefficients(const scalar_t* a) {
  const scalar_t u = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
  if (u < scalar_t(kSmallAngleSquared))
    return {scalar_t(1) - u / scalar_t(6), scalar_t(0.5) - u / scalar_t(24), scalar_t(-1) / scalar_t(6),
            scalar_t(-1) / scalar_t(24)};
  const scalar_t theta = std::sqrt(u), sin_half = std::sin(theta / 2), cos_half = std::cos(theta / 2);
  const scalar_t s = 2 * sin_half * cos_half / theta, c = 2 * sin_half * sin_half / u;
  const scalar_t cos_theta = 1 - 2 * sin_half * sin_half;
  return {s, c, (cos_theta - s) / (2 * u), (s - 2 * c) / (2 * u)};
}

// The Rodrigues and chain steps below are written once for a value that is a float, a double, or 16
// floats in AVX-512 lanes (the lanes pass): always inlined, so that in the lanes pass they are
// compiled for its target.
#define POSEGEN_ALWAYS_INLINE inline __attribute__((always_inline))

// a (3,) and its coefficients -> row-major (3, 3).
template <typename Value>
POSEGEN_ALWAYS_INLINE void rodrigues(const Value* a, Value s, Value c, Value* rotation) {
  const Value x = a[0], y = a[1], z = a[2], u = x * x + y * y + z * z;
  rotation[0] = 1 + c * (x * x - u), rotation[1] = -s * z + c * x * y, rotation[2] = s * y + c * x * z;
  rotation[3] = s * z + c * x * y, rotation[4] = 1 + c * (y * y - u), rotation[5] = -s * x + c * y * z;
  rotation[6] = -s * y + c * x * z, rotation[7] = s * x + c * y * z, rotation[8] = 1 + c * (z * z - u);
}

// The gradient of <G, R(a)> with respect to a, for G = dL/dR (3, 3):
//   2a (s'(u) <G, K> + c'(u) <G, K^2>) + s v + c (G a + G^T a - 2 a tr G),
// where v = (G21 - G12, G02 - G20, G10 - G01), so that <G, K> = a . v, and <G, K^2> = a^T G a - u tr G.
template <typename Value>
POSEGEN_ALWAYS_INLINE void rodrigues_backward(const Value* a, Value s, Value c, Value ds, Value dc, const Value* g,
                                              Value* d_a) {
  const Value x = a[0], y = a[1], z = a[2], u = x * x + y * y + z * z;
  const Value v[3] = {g[7] - g[5], g[2] - g[6], g[3] - g[1]};
  const Value trace = g[0] + g[4] + g[8];
  Value g_a[3], gt_a[3];  // G a, G^T a
  for (int i = 0; i < 3; ++i) {
    g_a[i] = g[i * 3] * x + g[i * 3 + 1] * y + g[i * 3 + 2] * z;
    gt_a[i] = g[i] * x + g[3 + i] * y + g[6 + i] * z;
  }
  const Value g_k = x * v[0] + y * v[1] + z * v[2];
  const Value g_k_squared = x * g_a[0] + y * g_a[1] + z * g_a[2] - u * trace;
  const Value common = 2 * (ds * g_k + dc * g_k_squared);
  for (int i = 0; i < 3; ++i) d_a[i] = common * a[i] + s * v[i] + c * (g_a[i] + gt_a[i] - 2 * a[i] * trace);
}

// One link of the chain, for either pass: W_j = W_p L_j (L_j alone for a chain's first bone, whose
// parent_world is null) and x_j = x_p + W_j o_j. All (3, 3) row-major, (3,) vectors.
template <typename Value>
POSEGEN_ALWAYS_INLINE void chain_link(const Value* parent_world, const Value* local, const Value* parent_position,
                                      const Value* offset, Value* world, Value* position) {
  if (parent_world) {
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        world[a * 3 + b] = parent_world[a * 3] * local[b] + parent_world[a * 3 + 1] * local[3 + b] +
                           parent_world[a * 3 + 2] * local[6 + b];
  } else {
    for (int e = 0; e < 9; ++e) world[e] = local[e];
  }
  for (int a = 0; a < 3; ++a)
    position[a] = parent_position[a] + world[a * 3] * offset[0] + world[a * 3 + 1] * offset[1] + world[a * 3 + 2] * offset[2];
}

// Its backward, from g = d x_j, complete once every descendant (later in the chain order) has
// added its share: adds to d x_p, d W_j and d W_p, and writes d L_j and, where d_offset is not
// null, d o_j = W_j^T g.
template <typename Value>
POSEGEN_ALWAYS_INLINE void chain_link_backward(const Value* parent_world, const Value* local, const Value* world,
                                               const Value* offset, const Value* g, Value* d_parent_position,
                                               Value* d_world, Value* d_parent_world, Value* d_local, Value* d_offset) {
  for (int a = 0; a < 3; ++a) {
    d_parent_position[a] = d_parent_position[a] + g[a];
    for (int b = 0; b < 3; ++b) d_world[a * 3 + b] = d_world[a * 3 + b] + g[a] * offset[b];  // d W_j += g o_j^T
  }
  if (d_offset)
    for (int b = 0; b < 3; ++b) d_offset[b] = world[b] * g[0] + world[3 + b] * g[1] + world[6 + b] * g[2];
  if (parent_world) {
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        // d L_j = W_p^T d W_j;  d W_p += d W_j L_j^T
        d_local[a * 3 + b] = parent_world[a] * d_world[b] + parent_world[3 + a] * d_world[3 + b] +
                             parent_world[6 + a] * d_world[6 + b];
        d_parent_world[a * 3 + b] = d_parent_world[a * 3 + b] + d_world[a * 3] * local[b * 3] +
                                    d_world[a * 3 + 1] * local[b * 3 + 1] + d_world[a * 3 + 2] * local[b * 3 + 2];
      }
  } else {
    for (int e = 0; e < 9; ++e) d_local[e] = d_world[e];
  }
}

#ifdef POSEGEN_MVEC_AVX512
// The same FK on 16 frames at once, one AVX-512 lane a frame (float32, where the CPU has
// AVX-512): the scalar pass spends most of its time in the divisions, square root, sine and
// cosine of each joint's coefficients and in the chain's 3x3 products, which every frame repeats
// with the same joints. A block's lanes read and write the (N, J, 3) tensors by gather and scatter;
// what the backward needs is kept lane-major, (blocks, J, 9 or 4, 16). sinf and cosf are
// libmvec's (within 4 ulp), so results agree with the scalar pass to float rounding, not bit for bit.
#pragma GCC push_options
#pragma GCC target("avx512f")

using Lanes = __m512;
constexpr int64_t kLanes = 16;

struct LaneBlock {
  __mmask16 active;  // the block's frames (the last block may hold fewer than 16)
  __m512i index;     // lane l -> l * J * 3: the lane's frame in an (N, J, 3) tensor
};

LaneBlock lane_block(int64_t first, int64_t frames, int64_t joints) {
  const int64_t count = std::min<int64_t>(kLanes, frames - first);
  const __m512i lane = _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  return {static_cast<__mmask16>(count == kLanes ? 0xFFFF : (1u << count) - 1),
          _mm512_mullo_epi32(lane, _mm512_set1_epi32(static_cast<int>(joints * 3)))};
}

inline Lanes gather(const LaneBlock& block, const float* at) {
  return _mm512_mask_i32gather_ps(_mm512_setzero_ps(), block.active, block.index, at, 4);
}
inline void scatter(const LaneBlock& block, float* at, Lanes value) {
  _mm512_mask_i32scatter_ps(at, block.active, block.index, value, 4);
}
inline Lanes lanes_of(float value) { return _mm512_set1_ps(value); }

// One block's forward. pose, offsets and positions point at the block's first frame; local
// (J, 9), world (J, 9) and coefficients (J, 4: s, c, ds, dc) are the block's kept lanes, and
// position (J, 3) scratch.
void forward_kinematics_lanes(const LaneBlock& block, const float* pose, const float* offsets,
                              const ChainOrder& order, int64_t joints, Lanes* local, Lanes* world,
                              Lanes* coefficients, Lanes* position, float* positions) {
  const Lanes one = lanes_of(1.0f), two = lanes_of(2.0f);
  for (int64_t j = 1; j < joints; ++j) {
    const Lanes x = gather(block, pose + j * 3), y = gather(block, pose + j * 3 + 1), z = gather(block, pose + j * 3 + 2);
    const Lanes u = x * x + y * y + z * z;
    const __mmask16 small = _mm512_cmp_ps_mask(u, lanes_of(static_cast<float>(kSmallAngleSquared)), _CMP_LT_OQ);
    const Lanes theta = _mm512_sqrt_ps(u), half = theta * lanes_of(0.5f);
    const Lanes sin_half = _ZGVeN16v_sinf(half), cos_half = _ZGVeN16v_cosf(half);
    const Lanes cos_theta = one - two * sin_half * sin_half;
    // Lanes below the threshold (and idle ones) divide by zero here; the blend replaces them.
    Lanes s = two * sin_half * cos_half / theta, c = two * sin_half * sin_half / u;
    Lanes ds = (cos_theta - s) / (two * u), dc = (s - two * c) / (two * u);
    s = _mm512_mask_blend_ps(small, s, one - u / lanes_of(6.0f));
    c = _mm512_mask_blend_ps(small, c, lanes_of(0.5f) - u / lanes_of(24.0f));
    ds = _mm512_mask_blend_ps(small, ds, lanes_of(-1.0f / 6.0f));
    dc = _mm512_mask_blend_ps(small, dc, lanes_of(-1.0f / 24.0f));
    Lanes* k = coefficients + j * 4;
    k[0] = s, k[1] = c, k[2] = ds, k[3] = dc;
    const Lanes a[3] = {x, y, z};
    rodrigues(a, s, c, local + j * 9);
  }
  for (int c = 0; c < 3; ++c) position[c] = gather(block, pose + c);
  for (size_t k = 0; k < order.joint.size(); ++k) {
    const int64_t j = order.joint[k], p = order.parent[k];
    const Lanes o[3] = {gather(block, offsets + j * 3), gather(block, offsets + j * 3 + 1),
                        gather(block, offsets + j * 3 + 2)};
    chain_link(order.inherits[k] ? world + p * 9 : nullptr, local + j * 9, position + p * 3, o, world + j * 9,
               position + j * 3);
  }
  for (int64_t j = 0; j < joints; ++j)
    for (int c = 0; c < 3; ++c) scatter(block, positions + j * 3 + c, position[j * 3 + c]);
}

// One block's backward, from d positions (pointing at the block's first frame): writes d pose
// and, where d_offsets is not null, d offsets. d_position (J, 3) and d_world (J, 9) are scratch.
void forward_kinematics_lanes_backward(const LaneBlock& block, const float* pose, const float* offsets,
                                       const float* d_positions, const ChainOrder& order, int64_t joints,
                                       const Lanes* local, const Lanes* world, const Lanes* coefficients,
                                       Lanes* d_position, Lanes* d_world, float* d_pose, float* d_offsets) {
  for (int64_t j = 0; j < joints; ++j)
    for (int c = 0; c < 3; ++c) d_position[j * 3 + c] = gather(block, d_positions + j * 3 + c);
  for (int64_t e = 0; e < joints * 9; ++e) d_world[e] = _mm512_setzero_ps();
  for (int64_t k = static_cast<int64_t>(order.joint.size()) - 1; k >= 0; --k) {
    const int64_t j = order.joint[k], p = order.parent[k];
    const Lanes o[3] = {gather(block, offsets + j * 3), gather(block, offsets + j * 3 + 1),
                        gather(block, offsets + j * 3 + 2)};
    Lanes d_local[9], d_offset[3];
    chain_link_backward(order.inherits[k] ? world + p * 9 : nullptr, local + j * 9, world + j * 9, o, d_position + j * 3,
                        d_position + p * 3, d_world + j * 9, d_world + p * 9, d_local, d_offsets ? d_offset : nullptr);
    if (d_offsets)
      for (int b = 0; b < 3; ++b) scatter(block, d_offsets + j * 3 + b, d_offset[b]);
    const Lanes a[3] = {gather(block, pose + j * 3), gather(block, pose + j * 3 + 1), gather(block, pose + j * 3 + 2)};
    const Lanes* kj = coefficients + j * 4;
    Lanes d_a[3];
    rodrigues_backward(a, kj[0], kj[1], kj[2], kj[3], d_local, d_a);
    for (int i = 0; i < 3; ++i) scatter(block, d_pose + j * 3 + i, d_a[i]);
  }
  for (int c = 0; c < 3; ++c) scatter(block, d_pose + c, d_position[c]);  // the root's position
}

#pragma GCC pop_options

bool lanes_serve(const torch::Tensor& pose) { return pose.scalar_type() == torch::kFloat32 && cpu_has_avx512(); }
#endif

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
    ctx->saved_data["pose"] = pose;
    ctx->saved_data["offsets"] = offsets;
    ctx->saved_data["joint"] = order.joint;
    ctx->saved_data["parent"] = order.parent;
    ctx->saved_data["inherits"] = std::vector<int64_t>(order.inherits.begin(), order.inherits.end());
    ctx->saved_data["lanes"] = false;
#ifdef POSEGEN_MVEC_AVX512
    if (lanes_serve(pose)) {
      const int64_t blocks = (frames + kLanes - 1) / kLanes;
      auto local = torch::empty({blocks, joints, 9, kLanes}, pose.options());
      auto world = torch::empty_like(local);
      auto coefficients = torch::empty({blocks, joints, 4, kLanes}, pose.options());
      auto positions = torch::empty_like(offsets);
      const float *q = pose.data_ptr<float>(), *o = offsets.data_ptr<float>();
      float* x = positions.data_ptr<float>();
      auto *l = reinterpret_cast<Lanes*>(local.data_ptr<float>()), *w = reinterpret_cast<Lanes*>(world.data_ptr<float>());
      auto* k = reinterpret_cast<Lanes*>(coefficients.data_ptr<float>());
      at::parallel_for(0, blocks, 1, [&](int64_t begin, int64_t end) {
        auto scratch = torch::empty({joints * 3, kLanes}, pose.options());
        auto* position = reinterpret_cast<Lanes*>(scratch.data_ptr<float>());
        for (int64_t b = begin; b < end; ++b) {
          const int64_t first = b * kLanes, start = first * joints * 3;
          forward_kinematics_lanes(lane_block(first, frames, joints), q + start, o + start, order, joints, l + b * joints * 9,
                                   w + b * joints * 9, k + b * joints * 4, position, x + start);
        }
      });
      ctx->saved_data["lanes"] = true;
      ctx->saved_data["local"] = local;
      ctx->saved_data["world"] = world;
      ctx->saved_data["coefficients"] = coefficients;
      return positions;
    }
#endif
    auto local = torch::empty({frames, joints, 3, 3}, pose.options());
    auto world = torch::zeros_like(local);
    auto coefficients = torch::empty({frames, joints, 4}, pose.options());  // s, c, ds, dc; row 0 unused
    auto positions = torch::empty_like(offsets);
    AT_DISPATCH_FLOATING_TYPES(pose.scalar_type(), "forward_kinematics", [&] {
      const scalar_t *q = pose.data_ptr<scalar_t>(), *o = offsets.data_ptr<scalar_t>();
      scalar_t *l = local.data_ptr<scalar_t>(), *w = world.data_ptr<scalar_t>(), *x = positions.data_ptr<scalar_t>();
      auto* kept = reinterpret_cast<RodriguesCoefficients<scalar_t>*>(coefficients.data_ptr<scalar_t>());
      at::parallel_for(0, frames, 16, [&](int64_t begin, int64_t end) {
        for (int64_t n = begin; n < end; ++n) {
          const scalar_t *qn = q + n * joints * 3, *on = o + n * joints * 3;
          scalar_t *ln = l + n * joints * 9, *wn = w + n * joints * 9, *xn = x + n * joints * 3;
          for (int e = 0; e < 9; ++e) ln[e] = e % 4 == 0 ? 1 : 0;  // identity: row 0 is the root's position
          RodriguesCoefficients<scalar_t>* kn = kept + n * joints;
          for (int64_t j = 1; j < joints; ++j) {
            kn[j] = rodrigues_coefficients(qn + j * 3);
            rodrigues(qn + j * 3, kn[j].s, kn[j].c, ln + j * 9);
          }
          for (int c = 0; c < 3; ++c) xn[c] = qn[c];
          for (int64_t k = 0; k < links; ++k) {
            const int64_t j = order.joint[k], p = order.parent[k];
            chain_link(order.inherits[k] ? wn + p * 9 : nullptr, ln + j * 9, xn + p * 3, on + j * 3, wn + j * 9, xn + j * 3);
          }
        }
      });
    });
    ctx->saved_data["local"] = local;
    ctx->saved_data["world"] = world;
    ctx->saved_data["coefficients"] = coefficients;
    return positions;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto pose = ctx->saved_data["pose"].toTensor(), local = ctx->saved_data["local"].toTensor();
    const auto offsets = ctx->saved_data["offsets"].toTensor(), world = ctx->saved_data["world"].toTensor();
    const auto coefficients = ctx->saved_data["coefficients"].toTensor();
    const auto joint = ctx->saved_data["joint"].toIntVector(), parent = ctx->saved_data["parent"].toIntVector();
    const auto inherits = ctx->saved_data["inherits"].toIntVector();
    const int64_t frames = pose.size(0), joints = pose.size(1), links = joint.size();
    // Training's offsets come from data: their gradient is only made where something asks for it.
    auto d_pose = torch::zeros_like(pose);
    const auto d_offsets = ctx->needs_input_grad(1) ? torch::zeros_like(offsets) : torch::Tensor();
#ifdef POSEGEN_MVEC_AVX512
    if (ctx->saved_data["lanes"].toBool()) {
      const ChainOrder order{joint, parent, std::vector<bool>(inherits.begin(), inherits.end())};
      const auto d_positions = grads[0].contiguous();
      const int64_t blocks = local.size(0);
      const float *q = pose.data_ptr<float>(), *o = offsets.data_ptr<float>(), *dx = d_positions.data_ptr<float>();
      float *dq = d_pose.data_ptr<float>(), *dof = d_offsets.defined() ? d_offsets.data_ptr<float>() : nullptr;
      const auto* l = reinterpret_cast<const Lanes*>(local.data_ptr<float>());
      const auto* w = reinterpret_cast<const Lanes*>(world.data_ptr<float>());
      const auto* k = reinterpret_cast<const Lanes*>(coefficients.data_ptr<float>());
      at::parallel_for(0, blocks, 1, [&](int64_t begin, int64_t end) {
        auto scratch = torch::empty({joints * 12, kLanes}, pose.options());  // d positions (J, 3), d world (J, 9)
        auto* d_position = reinterpret_cast<Lanes*>(scratch.data_ptr<float>());
        Lanes* d_world = d_position + joints * 3;
        for (int64_t b = begin; b < end; ++b) {
          const int64_t first = b * kLanes, start = first * joints * 3;
          forward_kinematics_lanes_backward(lane_block(first, frames, joints), q + start, o + start, dx + start, order, joints,
                                            l + b * joints * 9, w + b * joints * 9, k + b * joints * 4,
                                            d_position, d_world, dq + start, dof ? dof + start : nullptr);
        }
      });
      return {d_pose, d_offsets, torch::Tensor()};
    }
#endif
    // d positions accumulates each joint's descendants' share as the pass walks back up the chains.
    auto d_positions = grads[0].contiguous().clone();
    AT_DISPATCH_FLOATING_TYPES(local.scalar_type(), "forward_kinematics_backward", [&] {
      const scalar_t *q = pose.data_ptr<scalar_t>(), *l = local.data_ptr<scalar_t>();
      const scalar_t *o = offsets.data_ptr<scalar_t>(), *w = world.data_ptr<scalar_t>();
      scalar_t *dx = d_positions.data_ptr<scalar_t>(), *dq = d_pose.data_ptr<scalar_t>();
      scalar_t* dof = d_offsets.defined() ? d_offsets.data_ptr<scalar_t>() : nullptr;
      const auto* kept = reinterpret_cast<const RodriguesCoefficients<scalar_t>*>(coefficients.data_ptr<scalar_t>());
      at::parallel_for(0, frames, 16, [&](int64_t begin, int64_t end) {
        std::vector<scalar_t> d_world(joints * 9);
        scalar_t d_local[9];
        for (int64_t n = begin; n < end; ++n) {
          const scalar_t *qn = q + n * joints * 3, *ln = l + n * joints * 9, *on = o + n * joints * 3;
          const scalar_t* wn = w + n * joints * 9;
          scalar_t *dxn = dx + n * joints * 3, *dqn = dq + n * joints * 3, *don = dof ? dof + n * joints * 3 : nullptr;
          std::fill(d_world.begin(), d_world.end(), scalar_t(0));
          for (int64_t k = links - 1; k >= 0; --k) {
            const int64_t j = joint[k], p = parent[k];
            chain_link_backward(inherits[k] ? wn + p * 9 : nullptr, ln + j * 9, wn + j * 9, on + j * 3, dxn + j * 3,
                                dxn + p * 3, d_world.data() + j * 9, d_world.data() + p * 9, d_local,
                                don ? don + j * 3 : nullptr);
            const RodriguesCoefficients<scalar_t>& coefficient = kept[n * joints + j];
            rodrigues_backward(qn + j * 3, coefficient.s, coefficient.c, coefficient.ds, coefficient.dc, d_local,
                               dqn + j * 3);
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
  // (1 - cos(theta)) / theta^2 by the half angle, which does not cancel in float32 (see rodrigues_coefficients).
  auto one_minus_cos_over_sq =
      torch::where(small, 0.5 - theta_sq / 24.0, 2.0 * (0.5 * safe_theta).sin().square() / safe_sq);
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

torch::Tensor blend_joints(const Skeleton& skeleton, const torch::Tensor& from, const torch::Tensor& to,
                           const torch::Tensor& weight, const torch::Tensor& lengths) {
  TORCH_CHECK(from.sizes() == to.sizes() && from.size(-2) == skeleton.num_joints() && from.size(-1) == 3,
              "blend_joints expects two sets of joints (..., J, 3) alike");
  const auto parents = parent_index(skeleton, from.device());
  const auto direction = [&](const torch::Tensor& joints) {  // (..., J, 3), the root's zero
    const auto bones = joints - joints.index_select(-2, parents);
    return bones / bones.norm(2, -1, true).clamp_min(1e-12);
  };
  const auto w = weight.to(from.dtype());
  // Each bone turns by the fraction w of the least rotation from its `from` direction to its `to` one.
  const auto from_direction = direction(from);
  const auto turn = quaternion_log(swing_quaternion(from_direction, direction(to)));  // (..., J, 3)
  const auto directions = torch::matmul(exp_map(w * turn), from_direction.unsqueeze(-1)).squeeze(-1);
  const auto bone_vectors = directions * lengths.to(from.dtype()).unsqueeze(-1);
  auto root = (1 - w) * from.narrow(-2, 0, 1) + w * to.narrow(-2, 0, 1);  // (..., 1, 3)
  std::vector<torch::Tensor> joints(skeleton.num_joints());
  joints[0] = root.squeeze(-2);
  for (const auto& [parent, child] : skeleton.bones()) joints[child] = joints[parent] + bone_vectors.select(-2, child);
  return torch::stack(joints, -2);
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

torch::Tensor inverse_kinematics_near(const Skeleton& skeleton, const torch::Tensor& joints,
                                      const torch::Tensor& reference) {
  const int joint_count = skeleton.num_joints();
  TORCH_CHECK(joints.size(-2) == joint_count && joints.size(-1) == 3 && reference.sizes() == joints.sizes(),
              "inverse_kinematics_near expects joints and a reference pose, both (..., J, 3)");
  const auto rest = rest_direction_tensor(skeleton, joints.options());  // (J, 3)
  const auto bones = joints - joints.index_select(-2, parent_index(skeleton, joints.device()));
  const auto directions = bones / bones.norm(2, -1, true).clamp_min(1e-12);  // (..., J, 3)
  const auto reference_local = quaternion_from_matrix(exp_map(reference));   // (..., J, 4)
  const auto rotate = [](const torch::Tensor& q, const torch::Tensor& v) {  // q v q*, (..., 4), (..., 3)
    const auto pure = torch::cat({torch::zeros_like(v.narrow(-1, 0, 1)), v}, -1);
    return quaternion_multiply(quaternion_multiply(q, pure), quaternion_conjugate(q)).narrow(-1, 1, 3);
  };
  std::vector<torch::Tensor> axis_angles(joint_count), world(joint_count), reference_world(joint_count);
  for (const auto& chain : skeleton.chains)
    for (size_t i = 1; i < chain.size(); ++i) {
      const int j = chain[i];
      const auto local = reference_local.select(-2, j);
      reference_world[j] = i >= 2 ? quaternion_multiply(reference_world[chain[i - 1]], local) : local;
      const auto reference_direction = rotate(reference_world[j], rest[j].expand_as(directions.select(-2, j)));
      world[j] = quaternion_multiply(swing_quaternion(reference_direction, directions.select(-2, j)), reference_world[j]);
      const auto local_rotation =
          i >= 2 ? quaternion_multiply(quaternion_conjugate(world[chain[i - 1]]), world[j]) : world[j];
      // log's angle lies in [0, pi]; the same rotation is also that angle -+ 2 pi about the axis.
      const auto principal = quaternion_log(local_rotation), near = reference.select(-2, j);
      const auto angle = principal.norm(2, -1, true);
      const auto axis = principal / angle.clamp_min(1e-12);
      torch::Tensor best = principal, best_distance = (principal - near).norm(2, -1, true);
      for (const double turn : {-2 * M_PI, 2 * M_PI}) {
        const auto candidate = principal + turn * axis;
        const auto distance = (candidate - near).norm(2, -1, true);
        best = torch::where(distance < best_distance, candidate, best);
        best_distance = torch::minimum(distance, best_distance);
      }
      axis_angles[j] = best;
    }
  axis_angles[0] = joints.select(-2, 0);  // row 0: the root's position
  for (int j = 1; j < joint_count; ++j)
    TORCH_CHECK(axis_angles[j].defined(), "inverse_kinematics_near: joint ", j, " is on no chain");
  return torch::stack(axis_angles, -2);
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
