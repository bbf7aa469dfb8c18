// Owns HumanAct12 in Action2Motion's folder layout: parsing file names into
// labels, loading clips (offset so frame 0's root is at the origin), the
// 60-frame crop protocol, seeded batches, and the dataset summary.
#pragma once
#include <random>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

enum class LabelLevel { coarse, fine };

const std::vector<std::string>& coarse_action_names();  // 12, in class order 01..12
const std::vector<std::string>& fine_action_names();    // 34, in sorted code order
const std::vector<int>& fine_action_codes();            // 101, 102, ... 1202
const std::vector<std::string>& action_names(LabelLevel level);
// Accepts a name ("walk"; spaces or underscores) or a 0-based index; throws
// posegen::Error listing the valid names otherwise.
int action_index(const std::string& name_or_index, LabelLevel level);

// Reads a labels file ((N,) integers) for `count` motions and returns each
// label's coarse action name; a wrong length, dtype or label is a clear error.
std::vector<std::string> read_action_labels(const std::string& labels_path, int64_t count);

struct ClipInfo {
  int subject = 0, group = 0, repeat = 0, first_frame = 0, last_frame = 0;
  int action_code = 0;  // the 4 digits after 'A'
  int coarse_label = 0;  // 0-based
  int fine_label = 0;    // 0-based
};
// Parses "P01G01R01F0001T0064A0101.npy"; throws posegen::Error on any other name.
ClipInfo parse_clip_name(const std::string& file_name);

struct Clip {
  std::string path;
  ClipInfo info;
  torch::Tensor joints;  // (T, J, 3) float64, frame 0's root at the origin
  int label(LabelLevel level) const { return level == LabelLevel::coarse ? info.coarse_label : info.fine_label; }
};

struct MotionDataset {
  Skeleton skeleton;
  LabelLevel level = LabelLevel::coarse;
  std::vector<Clip> clips;
  int num_classes() const { return static_cast<int>(action_names(level).size()); }
  int64_t num_frames() const;
  // Mean bone lengths over every frame of every clip, (J,) float64.
  torch::Tensor mean_bone_lengths() const;
};

MotionDataset load_humanact12(const std::string& directory, LabelLevel level = LabelLevel::coarse);

// Action2Motion's crop: `length` frames from `start`, re-offset so the crop's
// first root is at the origin; a clip shorter than `length` is padded with its
// last pose. (T, J, 3) -> (length, J, 3).
torch::Tensor crop_clip(const torch::Tensor& joints, int length, int64_t start);
// The same window of any per-frame sequence, without the re-offset: (T, ...) -> (length, ...).
torch::Tensor crop_frames(const torch::Tensor& sequence, int length, int64_t start);

struct Batch {
  torch::Tensor joints;  // (B, T, J, 3) float32
  torch::Tensor labels;  // (B,) int64
  std::vector<int> clip_indices;
  std::vector<int64_t> starts;  // each crop's first frame in its clip
};

// Draws clips uniformly with replacement and a uniform crop start in each, from
// its own seeded engine so a batch sequence is reproducible and resumable.
class ClipSampler {
 public:
  ClipSampler(const MotionDataset& dataset, int length, uint64_t seed);
  Batch next(int batch_size);
  std::string state() const;            // serialised engine state, for checkpoints
  void set_state(const std::string& state);
  std::mt19937_64& engine() { return engine_; }

 private:
  const MotionDataset& dataset_;
  int length_;
  std::mt19937_64 engine_;
};

// The text `posegen data` prints: counts, per-class counts, length histogram,
// bone-length statistics.
std::string dataset_summary(const MotionDataset& dataset);
// Fails naming `source` at the first way a downloaded folder differs from the published
// HumanAct12: its clip count (1191), frame count (90,099) or clips per coarse class.
void check_published_humanact12(const MotionDataset& dataset, const std::string& source);

}  // namespace posegen
