#include "data/dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include "data/bvh_file.h"
#include "data/humanact12.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "skeleton/axes.h"
#include "skeleton/kinematics.h"
#include "util/config_json.h"
#include "util/error.h"

namespace posegen {

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(DatasetManifest, name, clips, skeleton, labels, classes, unit_scale, up_axis,
                                   crop_length, frame_step)

nlohmann::json to_json(const DatasetManifest& manifest) { return nlohmann::json(manifest); }

namespace {

namespace fs = std::filesystem;

std::string resolve(const DatasetManifest& manifest, const std::string& path) {
  if (manifest.base_dir.empty() || fs::path(path).is_absolute()) return path;
  return (fs::path(manifest.base_dir) / path).lexically_normal().string();
}

// A clip is a .npy file of joints or a .bvh file, read by the manifest's skeleton's joint names.
bool is_clip_file(const fs::path& path) { return path.extension() == ".npy" || is_bvh_path(path.string()); }

// How a labels CSV names a clip: its file name, the extension optional.
std::string clip_key(const std::string& name) {
  return is_clip_file(name) ? fs::path(name).replace_extension().string() : name;
}

bool file_name_labels(const DatasetManifest& manifest) {
  return manifest.labels == "file-names" || manifest.labels == "file-names-fine";
}

struct CsvLabel {
  int label = 0, subject = 0;
};

// clip file name -> label, from a CSV with a header naming its columns.
std::map<std::string, CsvLabel> read_label_csv(const std::string& path, const std::vector<std::string>& classes) {
  std::ifstream in(path);
  if (!in) fail(path, "cannot read the labels CSV");
  std::string line;
  const auto split = [](const std::string& text) {
    std::vector<std::string> cells;
    std::stringstream stream(text);
    std::string cell;
    while (std::getline(stream, cell, ',')) {
      cell.erase(0, cell.find_first_not_of(" \t\r"));
      cell.erase(cell.find_last_not_of(" \t\r") + 1);
      cells.push_back(cell);
    }
    return cells;
  };
  if (!std::getline(in, line)) fail(path, "empty labels CSV (expected a header: clip,action[,subject])");
  if (line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte-order mark, as spreadsheets write
  const auto header = split(line);
  const auto column = [&](const std::string& name) {
    return static_cast<int>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const int clip_column = column("clip"), action_column = column("action"), subject_column = column("subject");
  const int columns = static_cast<int>(header.size());
  if (clip_column == columns || action_column == columns)
    fail(path, "header must name the columns clip and action (and optionally subject), got \"" + line + "\"");
  std::map<std::string, CsvLabel> labels;
  for (int line_number = 2; std::getline(in, line); ++line_number) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto cells = split(line);
    const std::string where = path + " line " + std::to_string(line_number);
    if (static_cast<int>(cells.size()) != columns)
      fail(where, std::to_string(cells.size()) + " cells, the header has " + std::to_string(columns));
    const std::string clip = clip_key(cells[clip_column]);
    const auto found = std::find(classes.begin(), classes.end(), cells[action_column]);
    if (found == classes.end()) fail(where, "action '" + cells[action_column] + "' is not one of the manifest's classes");
    CsvLabel label;
    label.label = static_cast<int>(found - classes.begin());
    if (subject_column != columns) {
      try {
        label.subject = std::stoi(cells[subject_column]);
      } catch (const std::exception&) {
        fail(where, "subject '" + cells[subject_column] + "' is not an integer");
      }
    }
    if (!labels.emplace(clip, label).second) fail(where, "clip " + clip + " is labelled twice");
  }
  if (labels.empty()) fail(path, "no labelled clips");
  return labels;
}

struct FirstBvhClip {
  std::string name;  // empty until one is read
  double frame_time = 0;
};

// frame_step thins every clip alike, so BVH clips of different frame rates (a 60 fps take among
// 120 fps ones) would train as motions of different speeds. Rates within 1% are one rate (119.88
// and 120, or a Frame Time written to fewer digits). A .npy clip stores no rate to compare.
void check_same_frame_rate(const BvhMotion& motion, const std::string& path, const std::string& name,
                           FirstBvhClip& first) {
  if (first.name.empty()) {
    first = {name, motion.frame_time};
    return;
  }
  if (std::abs(motion.frame_time - first.frame_time) <= 0.01 * first.frame_time) return;
  std::ostringstream detail;
  detail << std::setprecision(4) << 1 / motion.frame_time << " fps (Frame Time " << std::setprecision(6)
         << motion.frame_time << " s), while " << first.name << " is " << std::setprecision(4) << 1 / first.frame_time
         << " fps: a dataset's BVH clips must share one frame rate (frame_step thins them alike)";
  fail(path, detail.str());
}

}  // namespace

DatasetManifest read_dataset_manifest(const std::string& path) {
  DatasetManifest manifest = read_config<DatasetManifest>(read_json_file(path), path, "dataset");
  manifest.base_dir = fs::path(path).parent_path().string();
  if (manifest.name.empty()) fail(path, "dataset key 'name' must not be empty");
  if (!(manifest.unit_scale > 0)) fail(path, "dataset key 'unit_scale' must be positive");
  if (manifest.crop_length < 2) fail(path, "dataset key 'crop_length' must be at least 2 frames");
  if (manifest.frame_step < 1) fail(path, "dataset key 'frame_step' must be at least 1 (every frame)");
  axes_to_humanact12(manifest.up_axis, path);
  if (!file_name_labels(manifest) && manifest.classes.empty())
    fail(path, "a labels CSV needs the class names: dataset key 'classes'");
  for (size_t i = 0; i < manifest.classes.size(); ++i)
    if (std::count(manifest.classes.begin(), manifest.classes.end(), manifest.classes[i]) > 1)
      fail(path, "class '" + manifest.classes[i] + "' is listed twice");
  return manifest;
}

MotionDataset load_dataset_from(const std::string& data_dir, const std::string& manifest_path, LabelLevel level) {
  if (data_dir.empty() == manifest_path.empty())
    fail("posegen", "give one of --data DIR (HumanAct12) or --dataset MANIFEST.json");
  return load_dataset(data_dir.empty() ? read_dataset_manifest(manifest_path) : humanact12_manifest(data_dir, level));
}

int class_index(const std::string& name_or_index, const std::vector<std::string>& names, const std::string& option) {
  if (!name_or_index.empty() && std::all_of(name_or_index.begin(), name_or_index.end(), ::isdigit)) {
    const long index = std::stol(name_or_index);
    if (index >= 0 && index < static_cast<long>(names.size())) return static_cast<int>(index);
  }
  const auto normalise = [](std::string name) {
    std::replace(name.begin(), name.end(), ' ', '_');
    std::transform(name.begin(), name.end(), name.begin(), ::tolower);
    return name;
  };
  for (size_t i = 0; i < names.size(); ++i)
    if (normalise(names[i]) == normalise(name_or_index)) return static_cast<int>(i);
  std::string valid;
  for (size_t i = 0; i < names.size(); ++i) valid += (i ? ", " : "") + names[i];
  fail(option + " " + name_or_index, "unknown action (valid: " + valid + ", or an index 0-" +
                                        std::to_string(names.size() - 1) + ")");
}

DatasetManifest humanact12_manifest(const std::string& directory, LabelLevel level) {
  DatasetManifest manifest;
  manifest.clips = directory;
  manifest.labels = level == LabelLevel::coarse ? "file-names" : "file-names-fine";
  return manifest;
}

Skeleton manifest_skeleton(const DatasetManifest& manifest) {
  // A built-in skeleton by name ("humanact12", "ntu25"), or a JSON file beside the manifest.
  const bool skeleton_file = fs::path(manifest.skeleton).extension() == ".json";
  return skeleton_by_name(skeleton_file ? resolve(manifest, manifest.skeleton) : manifest.skeleton);
}

std::vector<std::string> manifest_class_names(const DatasetManifest& manifest) {
  if (!file_name_labels(manifest)) return manifest.classes;
  const auto& humanact12 = action_names(manifest.labels == "file-names-fine" ? LabelLevel::fine : LabelLevel::coarse);
  if (manifest.classes.empty()) return humanact12;
  if (manifest.classes.size() != humanact12.size())
    fail(manifest.name, "names " + std::to_string(manifest.classes.size()) + " classes; HumanAct12's " +
                            manifest.labels + " labels have " + std::to_string(humanact12.size()));
  return manifest.classes;
}

MotionDataset load_dataset(const DatasetManifest& manifest) {
  const std::string directory = resolve(manifest, manifest.clips);
  if (!fs::is_directory(directory)) fail(directory, "not a directory");
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(directory))
    if (entry.is_regular_file() && is_clip_file(entry.path())) names.push_back(entry.path().filename());
  std::sort(names.begin(), names.end());
  if (names.empty()) fail(directory, "no .npy or .bvh clips found");
  std::map<std::string, std::string> file_of_clip;
  for (const auto& name : names)
    if (const auto [found, added] = file_of_clip.emplace(clip_key(name), name); !added)
      fail(directory, "holds both " + found->second + " and " + name + ": which is the clip?");

  MotionDataset dataset;
  dataset.name = manifest.name;
  dataset.skeleton = manifest_skeleton(manifest);
  dataset.level = manifest.labels == "file-names-fine" ? LabelLevel::fine : LabelLevel::coarse;
  dataset.crop_length = manifest.crop_length;
  dataset.class_names = manifest_class_names(manifest);
  std::map<std::string, CsvLabel> csv_labels;
  if (!file_name_labels(manifest)) {
    csv_labels = read_label_csv(resolve(manifest, manifest.labels), manifest.classes);
  }
  const auto rotation = axes_to_humanact12(manifest.up_axis, manifest.name);
  const int joint_count = dataset.skeleton.num_joints();
  FirstBvhClip first_bvh;
  for (const auto& name : names) {
    const std::string path = (fs::path(directory) / name).string();
    Clip clip;
    clip.path = path;
    if (file_name_labels(manifest)) {
      clip.info = parse_clip_name(name, path);
      clip.label = dataset.level == LabelLevel::coarse ? clip.info.coarse_label : clip.info.fine_label;
    } else {
      const auto found = csv_labels.find(clip_key(name));
      if (found == csv_labels.end()) fail(path, "has no label in " + resolve(manifest, manifest.labels));
      clip.label = found->second.label;
      clip.info.subject = found->second.subject;
      csv_labels.erase(found);
    }
    // A BVH clip's joints in its own axes and units, so that unit_scale and up_axis below apply to
    // both kinds of clip alike (-y is the identity: posegen's axes are the file's).
    torch::Tensor joints;
    if (is_bvh_path(path)) {
      const BvhMotion motion = read_bvh(path);
      check_same_frame_rate(motion, path, name, first_bvh);
      joints = bvh_joints_for_skeleton(motion, dataset.skeleton, "-y", path);
    } else {
      joints = read_npy(path);
    }
    if (joints.dim() != 3 || joints.size(1) != joint_count || joints.size(2) != 3 || joints.size(0) < 1)
      fail(path, "expected shape (T, " + std::to_string(joint_count) + ", 3), got " + shape_string(joints.sizes()));
    joints = joints.to(torch::kFloat64);
    if (manifest.frame_step > 1) joints = joints.slice(0, 0, joints.size(0), manifest.frame_step).contiguous();
    if (!torch::isfinite(joints).all().item<bool>()) fail(path, "contains NaN or Inf");
    if (manifest.unit_scale != 1.0) joints = joints * manifest.unit_scale;
    check_coordinates_in_range(joints, path);
    if (manifest.up_axis != "-y") joints = torch::matmul(joints, rotation);
    clip.joints = joints - joints.index({0, 0}).view({1, 1, 3});
    dataset.clips.push_back(std::move(clip));
  }
  if (!csv_labels.empty())
    fail(resolve(manifest, manifest.labels), "labels clip " + csv_labels.begin()->first + ", which is not in " + directory);
  return dataset;
}

int64_t MotionDataset::num_frames() const {
  int64_t total = 0;
  for (const auto& clip : clips) total += clip.joints.size(0);
  return total;
}

torch::Tensor MotionDataset::mean_bone_lengths() const {
  auto sum = torch::zeros({skeleton.num_joints()}, torch::kFloat64);
  for (const auto& clip : clips) sum += bone_lengths(skeleton, clip.joints).sum(0);
  return sum / static_cast<double>(num_frames());
}

torch::Tensor crop_frames(const torch::Tensor& sequence, int length, int64_t start) {
  const int64_t frames = sequence.size(0);
  if (frames >= length) return sequence.narrow(0, start, length);
  std::vector<int64_t> padding_shape = sequence.sizes().vec();
  padding_shape[0] = length - frames;
  return torch::cat({sequence, sequence.narrow(0, frames - 1, 1).expand(padding_shape)}, 0);
}

torch::Tensor crop_clip(const torch::Tensor& joints, int length, int64_t start) {
  auto crop = crop_frames(joints, length, start);
  return crop - crop.index({0, 0}).view({1, 1, 3});
}

ClipSampler::ClipSampler(const MotionDataset& dataset, int length, uint64_t seed)
    : dataset_(dataset), length_(length), engine_(seed) {}

Batch ClipSampler::next(int batch_size) { return next_rows(batch_size, 0, batch_size); }

namespace {

// Whether crop_clip_into serves this clip's joints.
bool plain_float64_clip(const torch::Tensor& joints) {
  return joints.device().is_cpu() && joints.scalar_type() == torch::kFloat64 && joints.is_contiguous() &&
         joints.dim() == 3 && joints.size(0) > 0;
}

// crop_clip(joints, length, start) converted to float32, written into `out` (length * J * 3
// floats) by one loop: the same float64 subtraction and rounding to float as the libtorch ops,
// without their half-dozen dispatches and two copies a row (a worker crops 64 rows a step).
void crop_clip_into(const torch::Tensor& joints, int length, int64_t start, float* out) {
  const int64_t frames = joints.size(0), values = joints.size(1) * joints.size(2);
  const double* data = joints.data_ptr<double>();
  const double* root = data + start * values;  // the crop's first frame's root joint
  for (int64_t f = 0; f < length; ++f) {
    const double* frame = data + std::min(start + f, frames - 1) * values;  // padded with the last frame
    for (int64_t v = 0; v < values; ++v) out[f * values + v] = static_cast<float>(frame[v] - root[v % 3]);
  }
}

}  // namespace

Batch ClipSampler::next_rows(int batch_size, int first_row, int rows) {
  Batch batch;
  std::vector<int64_t> labels;
  std::uniform_int_distribution<size_t> pick_clip(0, dataset_.clips.size() - 1);
  for (int b = 0; b < batch_size; ++b) {
    const size_t index = pick_clip(engine_);
    const Clip& clip = dataset_.clips[index];
    const int64_t frames = clip.joints.size(0);
    int64_t start = 0;
    if (frames > length_) start = std::uniform_int_distribution<int64_t>(0, frames - length_)(engine_);
    if (b < first_row || b >= first_row + rows) continue;
    labels.push_back(clip.label);
    batch.clip_indices.push_back(static_cast<int>(index));
    batch.starts.push_back(start);
  }
  bool plain = !batch.clip_indices.empty();
  for (const int index : batch.clip_indices) {
    const auto& joints = dataset_.clips[index].joints;
    plain = plain && plain_float64_clip(joints) &&
            joints.sizes().slice(1) == dataset_.clips[batch.clip_indices[0]].joints.sizes().slice(1);
  }
  if (plain) {
    const auto& first = dataset_.clips[batch.clip_indices[0]].joints;
    batch.joints = torch::empty({static_cast<int64_t>(batch.clip_indices.size()), length_, first.size(1), first.size(2)},
                                torch::kFloat32);
    const int64_t row_values = batch.joints[0].numel();
    for (size_t r = 0; r < batch.clip_indices.size(); ++r)
      crop_clip_into(dataset_.clips[batch.clip_indices[r]].joints, length_, batch.starts[r],
                     batch.joints.data_ptr<float>() + r * row_values);
  } else {
    std::vector<torch::Tensor> crops;
    for (size_t r = 0; r < batch.clip_indices.size(); ++r)
      crops.push_back(crop_clip(dataset_.clips[batch.clip_indices[r]].joints, length_, batch.starts[r]));
    batch.joints = torch::stack(crops).to(torch::kFloat32);
  }
  batch.labels = torch::tensor(labels, torch::kLong);
  return batch;
}

std::string ClipSampler::state() const {
  std::ostringstream out;
  out << engine_;
  return out.str();
}

void ClipSampler::set_state(const std::string& state) {
  std::istringstream in(state);
  in >> engine_;
  if (!in) throw Error("checkpoint: corrupt sampler state");
}

std::string dataset_summary(const MotionDataset& dataset) {
  std::ostringstream out;
  const auto& names = dataset.class_names;
  out << "dataset: " << dataset.name << " (skeleton " << dataset.skeleton.name << ", " << dataset.skeleton.num_joints()
      << " joints)\n";
  out << "clips: " << dataset.clips.size() << "\n";
  out << "frames: " << dataset.num_frames() << "\n";
  out << "classes: " << names.size();
  if (dataset.name == "humanact12") out << " (" << (dataset.level == LabelLevel::coarse ? "coarse" : "fine") << ")";
  out << "\n";
  std::vector<int> counts(names.size(), 0);
  std::vector<int64_t> lengths;
  for (const auto& clip : dataset.clips) {
    ++counts.at(clip.label);
    lengths.push_back(clip.joints.size(0));
  }
  out << "per-class clip counts:\n";
  for (size_t c = 0; c < names.size(); ++c)
    out << "  " << std::setw(2) << c << " " << std::left << std::setw(36) << names[c] << std::right
        << std::setw(5) << counts[c] << "\n";

  std::sort(lengths.begin(), lengths.end());
  out << "clip length: min " << lengths.front() << ", median " << lengths[lengths.size() / 2] << ", max "
      << lengths.back() << " frames\n";
  out << "length histogram (frames):\n";
  // The last bin is open, so every clip is counted whatever its length.
  const std::vector<int64_t> edges = {0, 20, 40, 60, 80, 100, 150, 200, 300, 500};
  for (size_t e = 0; e < edges.size(); ++e) {
    const bool last = e + 1 == edges.size();
    const auto count = std::count_if(lengths.begin(), lengths.end(), [&](int64_t l) {
      return l >= edges[e] && (last || l < edges[e + 1]);
    });
    std::ostringstream bin;
    bin << "[" << std::setw(3) << edges[e] << ", " << (last ? std::string("inf") : std::to_string(edges[e + 1])) << ")";
    out << "  " << std::left << std::setw(11) << bin.str() << std::right << std::setw(5) << count << " "
        << std::string(static_cast<size_t>((count * 60 + lengths.size() - 1) / lengths.size()), '#') << "\n";
  }

  auto all_lengths = torch::cat([&] {
    std::vector<torch::Tensor> parts;
    for (const auto& clip : dataset.clips) parts.push_back(bone_lengths(dataset.skeleton, clip.joints));
    return parts;
  }());  // (frames, J)
  out << "bone lengths (m) over all frames: mean, std, min, max\n";
  out << std::fixed << std::setprecision(4);
  for (const auto& [parent, child] : dataset.skeleton.bones()) {
    auto column = all_lengths.select(1, child);
    out << "  " << std::left << std::setw(15) << dataset.skeleton.joint_names[parent] << "-> " << std::setw(15)
        << dataset.skeleton.joint_names[child] << std::right << std::setw(8) << column.mean().item<double>()
        << std::setw(8) << column.std().item<double>() << std::setw(8) << column.min().item<double>() << std::setw(8)
        << column.max().item<double>() << "\n";
  }
  return out.str();
}

}  // namespace posegen
