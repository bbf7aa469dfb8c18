#include <gtest/gtest.h>

#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "skeleton/skeleton.h"

using namespace posegen;

namespace {

torch::Tensor random_axis_angles(int64_t count, double min_angle, double max_angle, torch::Dtype dtype) {
  auto axes = torch::randn({count, 3}, torch::kFloat64);
  axes = axes / axes.norm(2, -1, true);
  auto angles = torch::rand({count, 1}, torch::kFloat64) * (max_angle - min_angle) + min_angle;
  return (axes * angles).to(dtype);
}

double max_abs(const torch::Tensor& t) { return t.abs().max().item<double>(); }

}  // namespace

TEST(CameraLateralAxis, IsHorizontalAndAcrossTheDepthAxis) {
  // HumanAct12's camera frame (y down): the axis across the view is x, with up x z's sign.
  EXPECT_TRUE(torch::allclose(camera_lateral_axis(torch::tensor({0.0, -1.0, 0.0})), torch::tensor({-1.0, 0.0, 0.0})));
  EXPECT_TRUE(torch::allclose(camera_lateral_axis(torch::tensor({0.0, 1.0, 0.0})), torch::tensor({1.0, 0.0, 0.0})));
  // When the vertical is the depth axis, x is still horizontal.
  EXPECT_TRUE(torch::allclose(camera_lateral_axis(torch::tensor({0.0, 0.0, -1.0})), torch::tensor({1.0, 0.0, 0.0})));
  auto tilted = torch::tensor({0.3, -0.9, 0.1}, torch::kFloat64);
  tilted = tilted / tilted.norm();
  const auto lateral = camera_lateral_axis(tilted);
  EXPECT_NEAR(lateral.norm().item<double>(), 1.0, 1e-12);
  EXPECT_NEAR(lateral.dot(tilted).item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(lateral[2].item<double>(), 0.0, 1e-12);
}

TEST(ExpLog, RoundTripsRandomRotations) {
  torch::manual_seed(1);
  auto v = random_axis_angles(10000, 0.0, M_PI - 1e-3, torch::kFloat64);
  EXPECT_LT(max_abs(log_map(exp_map(v)) - v), 1e-9);
}

TEST(ExpLog, RoundTripsNearZero) {
  torch::manual_seed(2);
  for (double scale : {0.0, 1e-12, 1e-8, 1e-5, 1e-3}) {
    auto v = random_axis_angles(1000, 0.0, scale, torch::kFloat64);
    auto back = log_map(exp_map(v));
    EXPECT_LT(max_abs(back - v), 1e-12 + scale * 1e-6) << "scale " << scale;
    EXPECT_TRUE(torch::isfinite(back).all().item<bool>());
  }
}

TEST(ExpLog, NearPiGivesTheSameRotation) {
  torch::manual_seed(3);
  // At pi, v and -v are the same rotation, so compare matrices, and angles.
  for (double gap : {1e-2, 1e-4, 1e-6, 0.0}) {
    auto v = random_axis_angles(1000, M_PI - gap, M_PI - gap, torch::kFloat64);
    auto back = log_map(exp_map(v));
    EXPECT_LT(max_abs(exp_map(back) - exp_map(v)), 1e-9) << "gap " << gap;
    EXPECT_LT(max_abs(back.norm(2, -1) - v.norm(2, -1)), 1e-6) << "gap " << gap;
    if (gap >= 1e-4) {
      EXPECT_LT(max_abs(back - v), 1e-6) << "gap " << gap;
    }
  }
}

TEST(ExpLog, ExpMapIsOrthonormalInFloat32) {
  torch::manual_seed(4);
  auto r = exp_map(random_axis_angles(1000, 0, 3.1, torch::kFloat32));
  auto identity = torch::eye(3).expand({1000, 3, 3});
  EXPECT_LT(max_abs(torch::matmul(r, r.transpose(1, 2)) - identity), 1e-5);
  EXPECT_LT(max_abs(torch::linalg_det(r) - 1.0), 1e-5);
}

TEST(ExpLog, GradientIsFiniteAtZero) {
  auto v = torch::zeros({4, 3}, torch::TensorOptions().dtype(torch::kFloat64).requires_grad(true));
  exp_map(v).sum().backward();
  EXPECT_TRUE(torch::isfinite(v.grad()).all().item<bool>());
  auto w = torch::zeros({4, 3, 3}, torch::kFloat64);
  w.copy_(torch::eye(3, torch::kFloat64).expand({4, 3, 3}));
  w.requires_grad_(true);
  log_map(w).sum().backward();
  EXPECT_TRUE(torch::isfinite(w.grad()).all().item<bool>());
}

TEST(Swing, TakesFromToTo) {
  torch::manual_seed(5);
  auto from = torch::randn({2000, 3}, torch::kFloat64);
  from = from / from.norm(2, -1, true);
  auto to = torch::randn({2000, 3}, torch::kFloat64);
  to = to / to.norm(2, -1, true);
  to.narrow(0, 0, 10).copy_(-from.narrow(0, 0, 10));  // antiparallel
  to.narrow(0, 10, 10).copy_(from.narrow(0, 10, 10));  // identical
  auto rotation = exp_map(quaternion_log(swing_quaternion(from, to)));
  auto moved = torch::matmul(rotation, from.unsqueeze(-1)).squeeze(-1);
  EXPECT_LT(max_abs(moved - to), 1e-9);
  // Minimal: the rotation axis is perpendicular to both vectors.
  auto axis = quaternion_log(swing_quaternion(from, to));
  EXPECT_LT(max_abs((axis * from).sum(-1)), 1e-9);
}

TEST(ForwardKinematics, GradientsMatchFiniteDifferences) {
  const Skeleton& skeleton = humanact12_skeleton();
  torch::manual_seed(6);
  auto pose = (torch::randn({2, 24, 3}, torch::kFloat64) * 0.8).requires_grad_(true);
  auto lengths = (torch::rand({2, 24}, torch::kFloat64) * 0.3 + 0.05).requires_grad_(true);
  auto weights = torch::randn({2, 24, 3}, torch::kFloat64);
  auto objective = [&](const torch::Tensor& p, const torch::Tensor& l) {
    return (forward_kinematics(skeleton, p, l) * weights).sum();
  };
  objective(pose, lengths).backward();
  const double step = 1e-6;
  auto check = [&](const torch::Tensor& variable, const torch::Tensor& gradient, const char* name) {
    auto flat = variable.detach().flatten();
    for (int64_t i = 0; i < flat.numel(); ++i) {
      auto plus = flat.clone(), minus = flat.clone();
      plus[i] += step;
      minus[i] -= step;
      const bool is_pose = variable.dim() == 3;
      auto p_plus = is_pose ? plus.view_as(variable) : pose.detach();
      auto l_plus = is_pose ? lengths.detach() : plus.view_as(variable);
      auto p_minus = is_pose ? minus.view_as(variable) : pose.detach();
      auto l_minus = is_pose ? lengths.detach() : minus.view_as(variable);
      const double numeric =
          (objective(p_plus, l_plus).item<double>() - objective(p_minus, l_minus).item<double>()) / (2 * step);
      EXPECT_NEAR(gradient.flatten()[i].item<double>(), numeric, 1e-6) << name << " element " << i;
    }
  };
  check(pose, pose.grad(), "pose");
  check(lengths, lengths.grad(), "bone lengths");
}

// The CPU's one pass (Rodrigues and the chain) and the op-by-op FK other devices run agree,
// forward and backward, for a batch with leading dimensions and bone lengths broadcast from (J,),
// with angles up to about pi, and zero and tiny ones (exp_map's Taylor branch and just above it).
// 39 frames: in float32 on an AVX-512 CPU, two full blocks of 16 lanes and a block of 7.
TEST(ForwardKinematics, OnePassChainMatchesTheOpByOpChain) {
  const Skeleton& skeleton = humanact12_skeleton();
  torch::manual_seed(8);
  for (auto dtype : {torch::kFloat64, torch::kFloat32}) {
    auto pose = torch::randn({3, 13, 24, 3}, dtype) * 0.8;
    pose.narrow(2, 3, 2).zero_();
    pose.narrow(2, 5, 2).mul_(1e-5);
    pose.narrow(2, 7, 2).mul_(2e-4);
    pose.requires_grad_(true);
    auto lengths = (torch::rand({24}, dtype) * 0.3 + 0.05).requires_grad_(true);
    auto weights = torch::randn({3, 13, 24, 3}, dtype);
    auto ours = forward_kinematics(skeleton, pose, lengths);
    auto ours_grad = torch::autograd::grad({(ours * weights).sum()}, {pose, lengths});
    auto by_ops = forward_kinematics_by_ops(skeleton, pose, lengths);
    auto by_ops_grad = torch::autograd::grad({(by_ops * weights).sum()}, {pose, lengths});
    const double tolerance = dtype == torch::kFloat64 ? 1e-12 : 1e-4;
    EXPECT_LT(max_abs(ours - by_ops), tolerance);
    EXPECT_LT(max_abs(ours_grad[0] - by_ops_grad[0]), tolerance);
    EXPECT_LT(max_abs(ours_grad[1] - by_ops_grad[1]), tolerance * 10);
    // Bone lengths from data (no gradient wanted, as in training) leave the pose's gradient as it was.
    auto fixed = forward_kinematics(skeleton, pose, lengths.detach());
    auto fixed_grad = torch::autograd::grad({(fixed * weights).sum()}, {pose});
    EXPECT_TRUE(torch::equal(fixed_grad[0], ours_grad[0]));
  }
}

// Just above exp_map's Taylor threshold (|a| of 1e-4 to 1e-3) float32 loses 1 - cos(theta) to
// cancellation; both float32 routes must still give the float64 pose gradient (about 10 at most
// here) to float accuracy. With 1 - cos(theta) they were off by 4e-4 (libtorch ops) and 6e-4 (one pass).
TEST(ForwardKinematics, Float32GradientHoldsJustAboveTheSmallAngleThreshold) {
  const Skeleton& skeleton = humanact12_skeleton();
  torch::manual_seed(9);
  auto pose = torch::randn({40, 24, 3}, torch::kFloat64);
  pose.narrow(1, 1, 23).mul_(torch::logspace(-4, -3, 40, 10.0, torch::kFloat64).view({40, 1, 1}));
  pose.narrow(1, 12, 12).mul_(2000.0);  // the other half at ordinary angles
  const auto lengths = torch::rand({24}, torch::kFloat64) * 0.3 + 0.05;
  const auto weights = torch::randn({40, 24, 3}, torch::kFloat64);
  auto pose_gradient = [&](torch::ScalarType dtype, bool by_ops) {
    auto p = pose.to(dtype).requires_grad_(true);
    const auto l = lengths.to(dtype);
    auto joints = by_ops ? forward_kinematics_by_ops(skeleton, p, l) : forward_kinematics(skeleton, p, l);
    return torch::autograd::grad({(joints * weights.to(dtype)).sum()}, {p})[0].to(torch::kFloat64);
  };
  const auto reference = pose_gradient(torch::kFloat64, false);
  EXPECT_LT(max_abs(pose_gradient(torch::kFloat32, false) - reference), 1e-5);
  EXPECT_LT(max_abs(pose_gradient(torch::kFloat32, true) - reference), 1e-5);
}

TEST(Kinematics, InverseThenForwardOnRandomSkeletonPoses) {
  const Skeleton& skeleton = humanact12_skeleton();
  torch::manual_seed(7);
  auto pose = torch::randn({50, 24, 3}, torch::kFloat64);
  auto lengths = torch::rand({50, 24}, torch::kFloat64) * 0.3 + 0.05;
  auto joints = forward_kinematics(skeleton, pose, lengths);
  auto recovered = forward_kinematics(skeleton, inverse_kinematics(skeleton, joints), bone_lengths(skeleton, joints));
  EXPECT_LT(max_abs(recovered - joints), 1e-10);
}

TEST(Kinematics, RootRowIsTheRootPosition) {
  const Skeleton& skeleton = humanact12_skeleton();
  auto pose = torch::zeros({24, 3}, torch::kFloat64);
  pose[0] = torch::tensor({1.0, 2.0, 3.0}, torch::kFloat64);
  auto lengths = torch::ones({24}, torch::kFloat64);
  auto joints = forward_kinematics(skeleton, pose, lengths);
  // Zero rotations put every bone along its rest direction.
  EXPECT_LT(max_abs(joints[0] - pose[0]), 1e-12);
  EXPECT_LT(max_abs(joints[1] - joints[0] - torch::tensor({1.0, 0.0, 0.0}, torch::kFloat64)), 1e-12);
  EXPECT_LT(max_abs(joints[15] - joints[12] - torch::tensor({0.0, 0.0, 1.0}, torch::kFloat64)), 1e-12);
}

// IK near a reference pose gives the joints back under FK, and gives the reference itself back
// when the joints are the reference's, axis-angles beyond pi and twists about each bone included
// (plain IK gives neither: angles in [0, pi], no twist).
TEST(InverseKinematicsNear, ReachesTheJointsInTheReferencesOwnParameters) {
  const Skeleton skeleton = humanact12_skeleton();
  torch::manual_seed(12);
  auto reference = 1.6 * torch::randn({5, 24, 3}, torch::kFloat64);  // many angles beyond pi
  reference.select(1, 0).copy_(0.3 * torch::randn({5, 3}, torch::kFloat64));
  const auto lengths = 0.05 + 0.2 * torch::rand({24}, torch::kFloat64);
  const auto joints = forward_kinematics(skeleton, reference, lengths);
  const auto back = inverse_kinematics_near(skeleton, joints, reference);
  EXPECT_LT((back - reference).abs().max().item<double>(), 1e-9);
  EXPECT_GT((inverse_kinematics(skeleton, joints) - reference).abs().max().item<double>(), 0.5);
  // Other joints: FK of the result reproduces them, and the result stays near the reference.
  auto moved_pose = reference + 0.2 * torch::randn({5, 24, 3}, torch::kFloat64);
  const auto moved = forward_kinematics(skeleton, moved_pose, lengths);
  const auto near = inverse_kinematics_near(skeleton, moved, reference);
  EXPECT_LT((forward_kinematics(skeleton, near, lengths) - moved).abs().max().item<double>(), 1e-9);
  EXPECT_LT((near - reference).norm(2, -1).mean().item<double>(),
            (inverse_kinematics(skeleton, moved) - reference).norm(2, -1).mean().item<double>());
}

// Blending two sets of joints gives each at its ends, keeps every bone's length between them, and
// moves every joint smoothly along the way even where a limb turns nearly half a circle (mixing
// joint positions would pass that bone through almost zero length) and where legs hang opposite
// their rest direction (mixing local rotations would swing them about the singular half turn).
TEST(BlendJoints, GoesFromOneSetOfJointsToTheOtherAlongTheShorterArcKeepingTheBones) {
  const Skeleton skeleton = humanact12_skeleton();
  torch::manual_seed(3);
  const auto lengths = 0.05 + 0.2 * torch::rand({24}, torch::kFloat64);
  auto from_pose = 0.5 * torch::randn({24, 3}, torch::kFloat64);
  for (int leg : {1, 2}) from_pose[leg] = torch::tensor({3.1, 0.0, 0.0}, torch::kFloat64);  // legs hanging down
  auto to_pose = from_pose.clone();
  to_pose.select(0, 0).add_(torch::tensor({0.3, 0.0, -0.2}, torch::kFloat64));
  to_pose[18] = to_pose[18] + torch::tensor({0.0, 0.0, 3.0}, torch::kFloat64);  // an elbow turned far round
  to_pose[1] = torch::tensor({0.0, 0.0, 3.1}, torch::kFloat64);  // a leg hanging down about another axis
  const auto from = forward_kinematics(skeleton, from_pose, lengths), to = forward_kinematics(skeleton, to_pose, lengths);
  const auto weights = torch::linspace(0, 1, 41, torch::kFloat64).view({41, 1, 1});
  const auto joints = blend_joints(skeleton, from.expand({41, 24, 3}), to.expand({41, 24, 3}), weights, lengths);
  EXPECT_LT(max_abs(joints[0] - from), 1e-9);
  EXPECT_LT(max_abs(joints[40] - to), 1e-9);
  EXPECT_LT(max_abs(joints[20][0] - 0.5 * (from[0] + to[0])), 1e-12);  // the root, linearly
  auto expected_lengths = lengths.clone();
  expected_lengths[0] = 0;
  EXPECT_LT(max_abs(bone_lengths(skeleton, joints) - expected_lengths), 1e-9);
  // No step moves a joint more than twice its mean step: every joint follows an arc.
  const auto steps = (joints.narrow(0, 1, 40) - joints.narrow(0, 0, 40)).norm(2, -1);  // (40, J)
  const auto moving = steps.mean(0) > 1e-9;
  EXPECT_LT((std::get<0>(steps.max(0)) / steps.mean(0)).masked_select(moving).max().item<double>(), 2.0);
  // A set of joints blended with itself stays where it is.
  EXPECT_LT(max_abs(blend_joints(skeleton, from.expand({41, 24, 3}), from.expand({41, 24, 3}), weights, lengths) - from),
            1e-9);
}
