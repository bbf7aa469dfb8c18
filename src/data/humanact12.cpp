#include "data/humanact12.h"

#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <regex>
#include <sstream>

#include "data/npy.h"
#include "skeleton/kinematics.h"
#include "util/error.h"

namespace posegen {

const std::vector<std::string>& coarse_action_names() {
  static const std::vector<std::string> names = {
      "warm_up", "walk", "run", "jump", "drink", "lift_dumbbell",
      "sit", "eat", "turn_steering_wheel", "phone", "boxing", "throw"};
  return names;
}

const std::vector<int>& fine_action_codes() {
  static const std::vector<int> codes = {101, 102, 103, 104, 105, 106, 107, 201, 301, 401, 402, 501,
                                         502, 503, 504, 505, 601, 602, 603, 604, 605, 701, 801, 802,
                                         803, 901, 1001, 1002, 1101, 1102, 1103, 1104, 1201, 1202};
  return codes;
}

const std::vector<std::string>& fine_action_names() {
  static const std::vector<std::string> names = {
      "warm_up_wristankle", "warm_up_pectoral", "warm_up_elbowback", "warm_up_bodylean_right_arm",
      "warm_up_bodylean_left_arm", "warm_up_bow_right", "warm_up_bow_left", "walk", "run",
      "jump_handsup", "jump_vertical", "drink_bottle_righthand", "drink_bottle_lefthand",
      "drink_cup_righthand", "drink_cup_lefthand", "drink_both_hands", "lift_dumbbell_right_hand",
      "lift_dumbbell_left_hand", "lift_dumbbell_both_hands", "lift_dumbbell_over_head",
      "lift_dumbbell_both_hands_bend_legs", "sit", "eat_finger_right", "eat_pie_or_hamburger",
      "eat_left_hand", "turn_steering_wheel", "phone_call_and_put_back", "phone_call_left_hand",
      "boxing_left_right", "boxing_left_upwards", "boxing_right_upwards", "boxing_right_left",
      "throw_right_hand", "throw_both_hands"};
  return names;
}

const std::vector<std::string>& action_names(LabelLevel level) {
  return level == LabelLevel::coarse ? coarse_action_names() : fine_action_names();
}

int action_index(const std::string& name_or_index, LabelLevel level) {
  const auto& names = action_names(level);
  if (!name_or_index.empty() && std::all_of(name_or_index.begin(), name_or_index.end(), ::isdigit)) {
    const long index = std::stol(name_or_index);
    if (index >= 0 && index < static_cast<long>(names.size())) return static_cast<int>(index);
  }
  std::string normalised = name_or_index;
  std::replace(normalised.begin(), normalised.end(), ' ', '_');
  std::transform(normalised.begin(), normalised.end(), normalised.begin(), ::tolower);
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == normalised) return static_cast<int>(i);
  std::string valid;
  for (size_t i = 0; i < names.size(); ++i) valid += (i ? ", " : "") + names[i];
  fail("--action " + name_or_index, "unknown action (valid: " + valid + ", or an index 0-" +
                                        std::to_string(names.size() - 1) + ")");
}

std::vector<std::string> read_action_labels(const std::string& labels_path, int64_t count) {
  auto labels = read_npy(labels_path).flatten();
  if (labels.is_floating_point()) fail(labels_path, "labels must be integers");
  if (labels.size(0) != count)
    fail(labels_path, std::to_string(labels.size(0)) + " labels for " + std::to_string(count) + " motions");
  const auto& names = coarse_action_names();
  std::vector<std::string> result;
  for (int64_t i = 0; i < count; ++i) {
    const int64_t label = labels[i].item<int64_t>();
    if (label < 0 || label >= static_cast<int64_t>(names.size()))
      fail(labels_path, "label " + std::to_string(label) + " is not an action (0-" + std::to_string(names.size() - 1) + ")");
    result.push_back(names[label]);
  }
  return result;
}

ClipInfo parse_clip_name(const std::string& file_name) {
  static const std::regex pattern(R"(P(\d+)G(\d+)R(\d+)F(\d+)T(\d+)A(\d{4})\.npy)");
  std::smatch match;
  if (!std::regex_match(file_name, match, pattern))
    fail(file_name, "not a HumanAct12 clip name (expected P..G..R..F....T....A....npy)");
  ClipInfo info;
  info.subject = std::stoi(match[1]);
  info.group = std::stoi(match[2]);
  info.repeat = std::stoi(match[3]);
  info.first_frame = std::stoi(match[4]);
  info.last_frame = std::stoi(match[5]);
  info.action_code = std::stoi(match[6]);
  info.coarse_label = info.action_code / 100 - 1;
  const auto& codes = fine_action_codes();
  const auto found = std::find(codes.begin(), codes.end(), info.action_code);
  if (info.coarse_label < 0 || info.coarse_label >= 12 || found == codes.end())
    fail(file_name, "unknown action code A" + match[6].str());
  info.fine_label = static_cast<int>(found - codes.begin());
  return info;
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

MotionDataset load_humanact12(const std::string& directory, LabelLevel level) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(directory)) fail(directory, "not a directory");
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(directory))
    if (entry.is_regular_file() && entry.path().extension() == ".npy") names.push_back(entry.path().filename());
  std::sort(names.begin(), names.end());
  if (names.empty()) fail(directory, "no .npy clips found");

  MotionDataset dataset;
  dataset.skeleton = humanact12_skeleton();
  dataset.level = level;
  const int joint_count = dataset.skeleton.num_joints();
  for (const auto& name : names) {
    const std::string path = (fs::path(directory) / name).string();
    Clip clip;
    clip.path = path;
    clip.info = parse_clip_name(name);
    auto joints = read_npy(path);
    if (joints.dim() != 3 || joints.size(1) != joint_count || joints.size(2) != 3 || joints.size(0) < 1)
      fail(path, "expected shape (T, " + std::to_string(joint_count) + ", 3), got " + shape_string(joints.sizes()));
    joints = joints.to(torch::kFloat64);
    clip.joints = joints - joints.index({0, 0}).view({1, 1, 3});
    dataset.clips.push_back(std::move(clip));
  }
  return dataset;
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

Batch ClipSampler::next(int batch_size) {
  Batch batch;
  std::vector<torch::Tensor> crops;
  std::vector<int64_t> labels;
  std::uniform_int_distribution<size_t> pick_clip(0, dataset_.clips.size() - 1);
  for (int b = 0; b < batch_size; ++b) {
    const size_t index = pick_clip(engine_);
    const Clip& clip = dataset_.clips[index];
    const int64_t frames = clip.joints.size(0);
    int64_t start = 0;
    if (frames > length_) start = std::uniform_int_distribution<int64_t>(0, frames - length_)(engine_);
    crops.push_back(crop_clip(clip.joints, length_, start));
    labels.push_back(clip.label(dataset_.level));
    batch.clip_indices.push_back(static_cast<int>(index));
    batch.starts.push_back(start);
  }
  batch.joints = torch::stack(crops).to(torch::kFloat32);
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
  const auto& names = action_names(dataset.level);
  out << "clips: " << dataset.clips.size() << "\n";
  out << "frames: " << dataset.num_frames() << "\n";
  out << "classes: " << names.size() << " (" << (dataset.level == LabelLevel::coarse ? "coarse" : "fine") << ")\n";
  std::vector<int> counts(names.size(), 0);
  std::vector<int64_t> lengths;
  for (const auto& clip : dataset.clips) {
    ++counts[clip.label(dataset.level)];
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

void check_published_humanact12(const MotionDataset& dataset, const std::string& source) {
  // Action2Motion's release: 1191 clips, 90,099 frames, and these clips per coarse class.
  const std::vector<int> published_counts = {215, 47, 50, 94, 88, 218, 54, 77, 56, 61, 140, 91};
  const std::string published = " (the published HumanAct12 has ";
  if (dataset.clips.size() != 1191)
    fail(source, std::to_string(dataset.clips.size()) + " clips" + published + "1191)");
  if (dataset.num_frames() != 90099)
    fail(source, std::to_string(dataset.num_frames()) + " frames" + published + "90099)");
  std::vector<int> counts(published_counts.size(), 0);
  for (const auto& clip : dataset.clips) ++counts.at(clip.label(LabelLevel::coarse));
  const auto& names = coarse_action_names();
  for (size_t c = 0; c < counts.size(); ++c)
    if (counts[c] != published_counts[c])
      fail(source, std::to_string(counts[c]) + " clips of '" + names[c] + "'" + published +
                       std::to_string(published_counts[c]) + ")");
}

}  // namespace posegen
