// Owns the data's axes: which way is up in a set of joints, the up-axis names the CLI and
// dataset manifests use, the camera's lateral axis, and the rotation that brings a dataset's
// axes to HumanAct12's camera frame (y down). Render, the recognizer and the dataset loader
// share these, so they live below all three.
#pragma once
#include <array>
#include <string>

#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

// The vector from the root to the end of the skeleton's centre chain (the head), averaged over
// every frame of joints (..., J, 3), and that vector's mean length: when the two are close the
// spines all point one way.
struct SpineDirection {
  std::array<double, 3> mean;
  double mean_length;
};
SpineDirection spine_direction(const Skeleton& skeleton, const torch::Tensor& joints);
// The signed data axis closest to "up", spine_direction's mean. joints: (..., J, 3).
std::array<double, 3> infer_up_axis(const Skeleton& skeleton, const torch::Tensor& joints);
// "x", "-y", ... -> unit axis; otherwise throws posegen::Error naming `option` (the CLI's, or the
// Python module's argument).
std::array<double, 3> parse_up_axis(const std::string& name, const std::string& option = "--up");

// The horizontal axis across a camera's view, for a unit vertical `up` (3,): up x z (z being
// the camera's depth axis), or x when up is the depth axis itself. (3,) unit vector, up's dtype.
torch::Tensor camera_lateral_axis(const torch::Tensor& up);
// The left-right mirror of joints (..., J, 3) like `joints`: the reflection (3, 3) float64, applied
// to row vectors, in the plane of their vertical (infer_up_axis) and the camera's depth axis, so a
// subject facing the camera still faces it. Swap left and right joints too (mirror_permutation).
torch::Tensor mirror_reflection(const Skeleton& skeleton, const torch::Tensor& joints);
// The rotation taking a dataset's axes, named by its manifest's up_axis (-y, y, z or -z), to
// HumanAct12's (y down): a proper rotation, so that left stays left. (3, 3) float64, applied
// to row vectors: joints @ R. Another name is an error naming `source`.
torch::Tensor axes_to_humanact12(const std::string& up_axis, const std::string& source);

}  // namespace posegen
