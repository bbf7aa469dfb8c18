// Owns what is HumanAct12's own: its coarse and fine action names, parsing its
// file names into labels, and the published counts a downloaded copy is checked
// against. Loading any labelled dataset, HumanAct12 included, is data/dataset.h.
#pragma once
#include <string>
#include <vector>

#include <torch/torch.h>

#include "data/dataset.h"

namespace posegen {

const std::vector<std::string>& coarse_action_names();  // 12, in class order 01..12
const std::vector<std::string>& fine_action_names();    // 34, in sorted code order
const std::vector<int>& fine_action_codes();            // 101, 102, ... 1202
const std::vector<std::string>& action_names(LabelLevel level);
// Accepts a name ("walk"; spaces or underscores) or a 0-based index; throws
// posegen::Error listing the valid names otherwise.
int action_index(const std::string& name_or_index, LabelLevel level);

// The actions of `count` motions of `frames` frames, by name: labels (N,), one action per motion,
// or (N, T), each frame's, as `generate --actions` writes them. In per-frame labels,
// kTransitionLabel marks the frames between two actions, named "A to B" after them.
constexpr int64_t kTransitionLabel = -1;
struct ActionLabels {
  std::vector<std::string> captions;                // per motion: its action, or its actions in turn joined by " > "
  std::vector<std::vector<std::string>> per_frame;  // per motion and frame; empty for (N,) labels
};
// From integer labels in memory; `source` names them in errors (a wrong shape or label).
ActionLabels action_labels(const torch::Tensor& labels, int64_t count, int64_t frames,
                           const std::vector<std::string>& names, const std::string& source);
// From a labels file; a wrong shape, dtype or label is a clear error naming it.
ActionLabels read_action_labels(const std::string& labels_path, int64_t count, int64_t frames,
                                const std::vector<std::string>& names = coarse_action_names());

// Parses "P01G01R01F0001T0064A0101.npy" (or .bvh); throws posegen::Error on any other name, naming `path`
// (the file's full path, for the message) or else the name.
ClipInfo parse_clip_name(const std::string& file_name, const std::string& path = "");

// HumanAct12 in Action2Motion's layout: load_dataset(humanact12_manifest(directory, level)).
MotionDataset load_humanact12(const std::string& directory, LabelLevel level = LabelLevel::coarse);

// Fails naming `source` at the first way a downloaded folder differs from the published
// HumanAct12: its clip count (1191), frame count (90,099) or clips per coarse class.
void check_published_humanact12(const MotionDataset& dataset, const std::string& source);

}  // namespace posegen
