// `posegen convert`'s options and conversion, callable from tests: joints to Lie parameters
// (IK), Lie parameters to joints (FK with chosen bone lengths), SMPL-24 joints to NTU-25, and a
// BVH file's joints (by the skeleton's joint names) to any of those, and a BVH file's hierarchy to
// a skeleton JSON.
#pragma once
#include <string>

#include "data/motion_file.h"
#include "skeleton/skeleton.h"

namespace posegen::cli {

struct ConvertOptions {
  std::string input, output;
  std::string to;               // "lie", "joints", "ntu25" (SMPL-24 joints -> NTU-25 joints) or "skeleton"
                                // (a BVH file's hierarchy -> a skeleton JSON: data/bvh_file's skeleton_from_bvh)
  std::string bones_from_clip;  // for lie -> joints: a reference clip ...
  int bones_frame = 0;          // ... and which of its frames
  std::string bones_mean_data;  // ... or the mean over a HumanAct12 folder
  std::string bones_per_frame_clip;  // ... or every frame's own lengths from a clip of as many frames:
                                     // rebuilds a clip whose bones change length exactly
  BvhUnits bvh_units;  // BVH input: its up axis and metres per file unit
};
// Returns a one-line description of what was written.
std::string convert_motion_file(const ConvertOptions& options, const Skeleton& skeleton);

}  // namespace posegen::cli
