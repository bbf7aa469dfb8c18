// Owns datasets: the JSON manifest that describes a folder of labelled (T, J, 3) clips
// (skeleton, class names, where labels come from, unit, up axis, crop length), loading
// it into clips in metres and HumanAct12's axes, the crop protocol, seeded batches, and
// the summary `posegen data` prints. HumanAct12 is one manifest (data/humanact12.h).
#pragma once
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "skeleton/skeleton.h"

namespace posegen {

enum class LabelLevel { coarse, fine };

// A dataset manifest (JSON; paths relative to the manifest's folder). Read with
// util/config_json.h: an unknown key is an error naming it, a missing one keeps its default.
struct DatasetManifest {
  std::string name = "humanact12";
  std::string clips = ".";              // folder of clips: .npy, each (T, J, 3), or .bvh
  std::string skeleton = "humanact12";  // a built-in skeleton name, or a skeleton JSON file
  // "file-names": HumanAct12's P..G..R..F....T....A....npy names, coarse classes;
  // "file-names-fine": the same, fine classes; otherwise a CSV file with a header row and the
  // columns clip (file name, ".npy" or ".bvh" optional), action (a class name) and optionally subject.
  std::string labels = "file-names";
  // Class names in label order; for file-name labels empty means HumanAct12's own.
  std::vector<std::string> classes;
  double unit_scale = 1.0;   // multiplies the stored values into metres (0.01 for centimetres)
  std::string up_axis = "-y";  // the data's up direction: -y (HumanAct12's camera axes), y, z or -z
  int crop_length = 60;      // default training crop in frames (training.frames)
  int frame_step = 1;        // keep every frame_step-th frame: 6 takes 120 fps mocap to 20 fps
  // Set by read_dataset_manifest: the manifest's folder, which relative paths start from.
  std::string base_dir;
};

// What a HumanAct12 file name says of its clip (zeros for other datasets, but for a subject
// column in their labels CSV).
struct ClipInfo {
  int subject = 0, group = 0, repeat = 0, first_frame = 0, last_frame = 0;
  int action_code = 0;  // the 4 digits after 'A'
  int coarse_label = 0;  // 0-based
  int fine_label = 0;    // 0-based
};
struct Clip {
  std::string path;
  int label = 0;  // 0-based index into the dataset's class_names
  ClipInfo info;
  torch::Tensor joints;  // (T, J, 3) float64 metres, HumanAct12's axes, frame 0's root at the origin
};

struct MotionDataset {
  std::string name;  // the manifest's
  Skeleton skeleton;
  std::vector<std::string> class_names;
  LabelLevel level = LabelLevel::coarse;  // HumanAct12's labels: which of its two class lists
  int crop_length = 60;                   // the manifest's default training crop
  std::vector<Clip> clips;
  int num_classes() const { return static_cast<int>(class_names.size()); }
  int64_t num_frames() const;
  // Mean bone lengths over every frame of every clip, (J,) float64.
  torch::Tensor mean_bone_lengths() const;
};

nlohmann::json to_json(const DatasetManifest& manifest);  // without base_dir
// Throws posegen::Error naming `path` on bad JSON, unknown keys, or impossible values.
DatasetManifest read_dataset_manifest(const std::string& path);
// HumanAct12 in Action2Motion's layout in `directory` (what --data DIR means).
DatasetManifest humanact12_manifest(const std::string& directory, LabelLevel level = LabelLevel::coarse);
// The manifest's skeleton (a built-in name, or a JSON file beside the manifest) and class names
// in label order, without reading its clips: what render, export and report need.
Skeleton manifest_skeleton(const DatasetManifest& manifest);
std::vector<std::string> manifest_class_names(const DatasetManifest& manifest);
// Loads every clip, in file-name order, into metres and HumanAct12's axes (y down), frame 0's
// root at the origin. A clip of the wrong shape, with NaN or Inf, or without a label is an
// error naming the file.
MotionDataset load_dataset(const DatasetManifest& manifest);
// What a command's --data DIR (HumanAct12, at `level`) or --dataset MANIFEST names: exactly one.
MotionDataset load_dataset_from(const std::string& data_dir, const std::string& manifest_path,
                                LabelLevel level = LabelLevel::coarse);

// Accepts a class name ("walk"; spaces for underscores, any case) or a 0-based index; throws
// posegen::Error listing the valid names otherwise.
// `option` names what gave the action in the error.
int class_index(const std::string& name_or_index, const std::vector<std::string>& names,
                const std::string& option = "--action");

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
  // Rows [first_row, first_row + rows) of the batch next(batch_size) would return, drawing (and
  // so advancing the engine) as it would: a data-parallel worker's share, without building the rest.
  Batch next_rows(int batch_size, int first_row, int rows);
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

}  // namespace posegen
