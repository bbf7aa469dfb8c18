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
  return class_index(name_or_index, action_names(level));
}

ActionLabels action_labels(const torch::Tensor& labels, int64_t count, int64_t frames,
                           const std::vector<std::string>& names, const std::string& source) {
  if (labels.is_floating_point()) fail(source, "labels must be integers");
  const bool per_frame = labels.dim() == 2;
  if (labels.dim() == 1 && labels.size(0) != count)
    fail(source, std::to_string(labels.size(0)) + " labels for " + std::to_string(count) + " motions");
  if (labels.dim() < 1 || labels.dim() > 2 || labels.size(0) != count || (per_frame && labels.size(1) != frames))
    fail(source, "labels of shape " + shape_string(labels.sizes()) + " for " + std::to_string(count) +
                     " motions of " + std::to_string(frames) + " frames (expected (" + std::to_string(count) +
                     ",) or (" + std::to_string(count) + ", " + std::to_string(frames) + "))");
  const auto values = labels.to(torch::kInt64).reshape({count, per_frame ? frames : 1}).contiguous();
  const int64_t* data = values.data_ptr<int64_t>();
  const int64_t columns = values.size(1);
  ActionLabels result;
  for (int64_t n = 0; n < count; ++n) {
    std::vector<std::string> frame_names;
    std::string caption;
    const int64_t* row = data + n * columns;
    std::string last_action, transition;  // the last frame's action; the current transition's name
    for (int64_t t = 0; t < columns; ++t) {
      const int64_t label = row[t];
      if (label == kTransitionLabel && per_frame) {
        if (t == 0 || row[t - 1] != kTransitionLabel) {  // named after the actions either side of its run
          int64_t next = t;
          while (next < columns && row[next] == kTransitionLabel) ++next;
          const bool known = next < columns && row[next] >= 0 && row[next] < static_cast<int64_t>(names.size());
          transition = (last_action.empty() ? "start" : last_action) + " to " + (known ? names[row[next]] : "end");
        }
        frame_names.push_back(transition);
        continue;
      }
      if (label < 0 || label >= static_cast<int64_t>(names.size()))
        fail(source, "label " + std::to_string(label) + " is not an action (0-" + std::to_string(names.size() - 1) +
                         (per_frame ? ", or " + std::to_string(kTransitionLabel) + " between two)" : ")"));
      if (t == 0 || row[t - 1] != label) caption += (caption.empty() ? "" : " > ") + names[label];
      last_action = names[label];
      frame_names.push_back(names[label]);
    }
    result.captions.push_back(caption);
    if (per_frame) result.per_frame.push_back(std::move(frame_names));
  }
  return result;
}

ActionLabels read_action_labels(const std::string& labels_path, int64_t count, int64_t frames,
                                const std::vector<std::string>& names) {
  return action_labels(read_npy(labels_path), count, frames, names, labels_path);
}

ClipInfo parse_clip_name(const std::string& file_name, const std::string& path) {
  // Bounded digit runs, so std::stoi below cannot overflow.
  static const std::regex pattern(R"(P(\d{1,6})G(\d{1,6})R(\d{1,6})F(\d{1,6})T(\d{1,6})A(\d{4})\.(npy|bvh))");
  const std::string& source = path.empty() ? file_name : path;
  std::smatch match;
  if (!std::regex_match(file_name, match, pattern))
    fail(source, "not a HumanAct12 clip name (expected P..G..R..F....T....A....npy or .bvh)");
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
    fail(source, "unknown action code A" + match[6].str());
  info.fine_label = static_cast<int>(found - codes.begin());
  return info;
}

MotionDataset load_humanact12(const std::string& directory, LabelLevel level) {
  return load_dataset(humanact12_manifest(directory, level));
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
  for (const auto& clip : dataset.clips) ++counts.at(clip.info.coarse_label);
  const auto& names = coarse_action_names();
  for (size_t c = 0; c < counts.size(); ++c)
    if (counts[c] != published_counts[c])
      fail(source, std::to_string(counts[c]) + " clips of '" + names[c] + "'" + published +
                       std::to_string(published_counts[c]) + ")");
}

}  // namespace posegen
