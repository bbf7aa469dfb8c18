// Owns the Lie-algebra pose representation and the kinematics between it and
// joint positions. All functions are batched over any leading dimensions,
// differentiable, and work in float32 or float64 on any device.
//
// A pose is (..., J, 3): row 0 is the root position, row j > 0 the axis-angle
// of joint j's local rotation. Flattened it is Action2Motion's layout
// (root xyz, then 23 axis-angles for joints 1..23: 72 values for SMPL-24).
#pragma once
#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

// Rodrigues' formula: (..., 3) axis-angle -> (..., 3, 3) rotation matrix.
torch::Tensor exp_map(const torch::Tensor& axis_angle);
// (..., 3, 3) rotation matrix -> (..., 3) axis-angle with angle in [0, pi].
torch::Tensor log_map(const torch::Tensor& rotation);

// Quaternions are (..., 4) as (w, x, y, z).
torch::Tensor quaternion_from_matrix(const torch::Tensor& rotation);
torch::Tensor quaternion_log(const torch::Tensor& quaternion);  // -> axis-angle
torch::Tensor quaternion_multiply(const torch::Tensor& a, const torch::Tensor& b);
torch::Tensor quaternion_conjugate(const torch::Tensor& q);
// The minimal rotation taking unit vector `from` to unit vector `to`, (..., 4).
// Antiparallel inputs rotate by pi about an axis perpendicular to `from`.
torch::Tensor swing_quaternion(const torch::Tensor& from, const torch::Tensor& to);

// (..., J, 3) joints -> (..., J) bone lengths; entry 0 (the root) is 0.
torch::Tensor bone_lengths(const Skeleton& skeleton, const torch::Tensor& joints);

// Joints (..., J, 3) -> pose (..., J, 3) by Action2Motion's swing rotations.
torch::Tensor inverse_kinematics(const Skeleton& skeleton, const torch::Tensor& joints);

// Joints (..., J, 3) -> the pose nearest `reference` (..., J, 3) that has their bone directions:
// each bone's world rotation is the reference's, turned by the least rotation onto the joints'
// direction, and each axis-angle the equivalent one (by multiples of 2 pi) nearest the
// reference's. A model fed poses it produced itself (unbounded axis-angles, its own twist about
// each bone) reads a given pose this way in the parameters it is used to; FK gives the joints.
torch::Tensor inverse_kinematics_near(const Skeleton& skeleton, const torch::Tensor& joints,
                                      const torch::Tensor& reference);

// Joints (..., J, 3) `from` and `to` mixed by `weight` (broadcastable to (..., 1, 1); 0 is `from`,
// 1 is `to`) on bones of `lengths` (broadcastable to (..., J)): the root's position linearly, each
// bone's direction along the shorter great circle between its two. Mixing joint positions instead
// shortens every bone whose directions differ, and restoring the lengths swings a bone whose mixed
// vector is short; mixing the pose's local rotations swings legs whose rotation from their rest
// direction is near half a turn.
torch::Tensor blend_joints(const Skeleton& skeleton, const torch::Tensor& from, const torch::Tensor& to,
                           const torch::Tensor& weight, const torch::Tensor& lengths);

// Pose (..., J, 3) and bone lengths broadcastable to (..., J) -> joints (..., J, 3).
// On the CPU, exp_map and the chain of 3x3 products run as one pass with a written-out backward.
torch::Tensor forward_kinematics(const Skeleton& skeleton, const torch::Tensor& pose,
                                 const torch::Tensor& bone_lengths);
// The same by libtorch's ops and autograd: what other devices run; tests compare the two.
torch::Tensor forward_kinematics_by_ops(const Skeleton& skeleton, const torch::Tensor& pose,
                                        const torch::Tensor& bone_lengths);

}  // namespace posegen
