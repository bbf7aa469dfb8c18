#include "models/recognizer.h"

#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "util/config_json.h"
#include "util/error.h"

namespace posegen {

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(RecognizerConfig, num_classes, channels, strides, scales, feature_size,
                                   velocity_stream, normalize_view, view_up, canonical_bones)

nlohmann::json to_json(const RecognizerConfig& config) { return nlohmann::json(config); }

RecognizerConfig recognizer_config_from_json(const nlohmann::json& json, const std::string& source) {
  RecognizerConfig config = read_config<RecognizerConfig>(json, source, "recognizer");
  if (config.channels.empty() || config.channels.size() != config.strides.size())
    fail(source, "recognizer config needs one stride per block");
  if (config.normalize_view && config.view_up.size() != 3)
    fail(source, "recognizer config normalizes the view but has no 3-vector view_up");
  return config;
}

MultiScaleTemporalConvImpl::MultiScaleTemporalConvImpl(int in_channels, int out_channels, int stride) {
  auto branch = [&](int dilation) {
    return torch::nn::Conv2d(torch::nn::Conv2dOptions(in_channels, out_channels / 2, {5, 1})
                                 .stride({stride, 1})
                                 .padding({2 * dilation, 0})
                                 .dilation({dilation, 1}));
  };
  near = register_module("near", branch(1));
  far = register_module("far", branch(2));
  norm = register_module("norm", torch::nn::BatchNorm2d(out_channels / 2 * 2));
}

torch::Tensor MultiScaleTemporalConvImpl::forward(const torch::Tensor& x) {
  return norm(torch::cat({near(x), far(x)}, 1));
}

RecognizerBlockImpl::RecognizerBlockImpl(const Skeleton& skeleton, int in_channels, int out_channels, int stride,
                                         int scales)
    : spatial(register_module("spatial", MSGCN(skeleton, in_channels, out_channels, scales))),
      temporal(register_module("temporal", MultiScaleTemporalConv(out_channels, out_channels, stride))) {
  if (in_channels != out_channels || stride != 1)
    shortcut = register_module("shortcut", torch::nn::Conv2d(torch::nn::Conv2dOptions(in_channels, out_channels, 1)
                                                                 .stride({stride, 1})));
}

torch::Tensor RecognizerBlockImpl::forward(const torch::Tensor& x) {
  auto channels_first = x.permute({0, 3, 1, 2});                                  // (N, C_in, T, J)
  auto y = temporal(spatial->forward(x).permute({0, 3, 1, 2}));                  // (N, C_out, T', J)
  // The shortcut gets a contiguous (NCHW) copy: on a channels-last input, oneDNN's strided 1x1
  // convolution backward writes past its workspace when C_in is under its channel block (16 with
  // AVX-512), corrupting the heap (upstream oneDNN bug 6035; reproduced with Debian's python3-torch 1.13).
  auto residual = shortcut ? shortcut(channels_first.contiguous()) : channels_first;
  return torch::relu(y + residual).permute({0, 2, 3, 1});                        // (N, T', J, C_out)
}

ActionRecognizerImpl::ActionRecognizerImpl(const RecognizerConfig& config_, const Skeleton& skeleton)
    : config(config_),
      parents(torch::tensor(skeleton.parents, torch::kLong).clamp_min(0)),
      joint_parents(skeleton.parents),
      embed(register_module("embed", Linear(config_.velocity_stream ? 9 : 6, config_.channels.front()))),
      feature(register_module("feature", Linear(config_.channels.back(), config_.feature_size))),
      classifier(register_module("classifier", Linear(config_.feature_size, config_.num_classes))),
      blocks(register_module("blocks", torch::nn::ModuleList())) {
  // The root's children that mirror each other are the hips (SMPL's left_hip and right_hip).
  const auto mirror = skeleton.mirror_permutation();
  hip_joints = {-1, -1};
  for (int j = 1; j < skeleton.num_joints(); ++j)
    if (skeleton.parents[j] == 0 && mirror[j] != j && skeleton.side_of_joint(j) == "left") hip_joints = {j, mirror[j]};
  if (config.normalize_view) {
    if (hip_joints.first < 0)
      fail("skeleton " + skeleton.name, "view normalisation needs a mirrored pair of the root's children (hips)");
    view_up = torch::tensor(config.view_up, torch::kFloat64);
    view_lateral = camera_lateral_axis(view_up);
  }
  // Chain order places every parent before its children (Skeleton::validate checks it).
  for (const auto& chain : skeleton.chains) joint_order.insert(joint_order.end(), chain.begin() + 1, chain.end());
  if (config.canonical_bones)
    reference_bone_lengths = register_buffer("reference_bone_lengths", torch::ones({skeleton.num_joints()}));
  int in = config.channels.front();
  for (size_t b = 0; b < config.channels.size(); ++b) {
    blocks->push_back(RecognizerBlock(skeleton, in, config.channels[b], config.strides[b], config.scales));
    in = config.channels[b];
  }
}

torch::Tensor ActionRecognizerImpl::normalize_input(const torch::Tensor& joints_in) const {
  auto joints = joints_in;  // (N, T, J, 3)
  if (config.canonical_bones) {
    const auto bones = joints - joints.index_select(2, parents.to(joints.device()));
    const auto directions = bones / bones.norm(2, -1, true).clamp_min(1e-8);
    std::vector<torch::Tensor> rebuilt(joints.size(2));
    rebuilt[0] = joints.select(2, 0);
    const auto lengths = reference_bone_lengths.to(joints.dtype());
    for (const int64_t j : joint_order)
      rebuilt[j] = rebuilt[joint_parents[j]] + directions.select(2, j) * lengths[j];
    joints = torch::stack(rebuilt, 2);
  }
  if (config.normalize_view) {
    // The angle about the vertical from frame 0's hip line (on the ground plane) to a fixed
    // lateral axis; rotating about the origin keeps frame 0's root there.
    const auto up = view_up.to(joints.options()), lateral = view_lateral.to(joints.options());
    auto hips = joints.select(1, 0).select(1, hip_joints.first) - joints.select(1, 0).select(1, hip_joints.second);  // (N, 3)
    hips = hips - (hips * up).sum(-1, true) * up;
    const auto sine = (torch::cross(hips, lateral.expand_as(hips), -1) * up).sum(-1);   // (N,)
    const auto cosine = (hips * lateral).sum(-1);
    const auto rotations = exp_map(torch::atan2(sine, cosine).unsqueeze(-1) * up);       // (N, 3, 3)
    joints = torch::einsum("nij,ntkj->ntki", {rotations, joints});
  }
  return joints;
}

ActionRecognizerImpl::Output ActionRecognizerImpl::forward(const torch::Tensor& joints_in) {
  const auto joints = normalize_input(joints_in);
  // Input streams per joint, as in MS-G3D's joint and bone inputs: the joint relative
  // to its frame's root (the root's row carrying the root's own path from frame 0),
  // and its bone vector from its parent, which does not depend on where the body is.
  auto root = joints.narrow(2, 0, 1);                                   // (N, T, 1, 3)
  auto relative = torch::cat({root, joints.narrow(2, 1, joints.size(2) - 1) - root}, 2);
  auto bones = joints - joints.index_select(2, parents.to(joints.device()));
  std::vector<torch::Tensor> streams = {relative, bones};
  if (config.velocity_stream) {
    // How each joint moves from the previous frame (zero at frame 0): actions that
    // share poses (throw and boxing) differ most in speed.
    auto velocity = relative - torch::cat({relative.narrow(1, 0, 1), relative.narrow(1, 0, relative.size(1) - 1)}, 1);
    streams.push_back(velocity);
  }
  auto x = embed(torch::cat(streams, -1));  // (N, T, J, 6 or 9) -> (N, T, J, C0)
  for (const auto& block : *blocks) x = block->as<RecognizerBlockImpl>()->forward(x);
  Output out;
  out.features = torch::tanh(feature(x.mean({1, 2})));  // global average pooling over time and joints
  out.logits = classifier(torch::dropout(out.features, 0.3, is_training()));
  return out;
}

}  // namespace posegen
