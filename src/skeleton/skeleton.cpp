#include "skeleton/skeleton.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>

#include "builtin_skeletons.h"
#include "util/config_json.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen {

std::vector<int> Skeleton::rotation_parents() const {
  std::vector<int> result(num_joints(), -1);
  for (const auto& chain : chains)
    for (size_t i = 2; i < chain.size(); ++i) result[chain[i]] = chain[i - 1];
  return result;
}

std::vector<std::pair<int, int>> Skeleton::bones() const {
  std::vector<std::pair<int, int>> result;
  for (const auto& chain : chains)
    for (size_t i = 1; i < chain.size(); ++i) result.emplace_back(chain[i - 1], chain[i]);
  return result;
}

namespace {

// Where a name says its side: the first "left" or "right" (any case), else a lone L or R letter,
// one between separators or at a camel-case boundary ("LHip" but not "Lowerback" or "ROOT").
struct SideMark {
  std::string side = "centre";
  size_t at = 0, length = 0;
};

SideMark find_side_mark(const std::string& name) {
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const std::string word : {"left", "right"})
    if (const auto at = lower.find(word); at != std::string::npos) return {word, at, word.size()};
  const auto separator = [](char c) { return c == '_' || c == '.' || c == ' ' || c == ':' || c == '-'; };
  const auto upper = [](char c) { return std::isupper(static_cast<unsigned char>(c)) != 0; };
  const auto lower_case = [](char c) { return std::islower(static_cast<unsigned char>(c)) != 0; };
  for (size_t i = 0; i < name.size(); ++i) {
    if (lower[i] != 'l' && lower[i] != 'r') continue;
    const bool starts = i == 0 || separator(name[i - 1]);
    const bool ends = i + 1 == name.size() || separator(name[i + 1]) ||
                      (upper(name[i + 1]) && i + 2 < name.size() && lower_case(name[i + 2]));
    if (starts && ends) return {lower[i] == 'l' ? "left" : "right", i, 1};
  }
  return {};
}

}  // namespace

std::string side_from_joint_name(const std::string& name) { return find_side_mark(name).side; }

std::string mirrored_joint_name(const std::string& name) {
  const SideMark mark = find_side_mark(name);
  if (mark.side == "centre") return name;
  const std::string original = name.substr(mark.at, mark.length);
  std::string swapped = mark.length == 1 ? (mark.side == "left" ? "r" : "l") : (mark.side == "left" ? "right" : "left");
  // Keep the case: "LEFT" -> "RIGHT", "Left" -> "Right", "left" -> "right", "L" -> "R".
  const bool all_upper = std::all_of(original.begin(), original.end(), [](unsigned char c) { return std::isupper(c); });
  for (size_t k = 0; k < swapped.size(); ++k)
    if (all_upper || (k == 0 && std::isupper(static_cast<unsigned char>(original[0]))))
      swapped[k] = static_cast<char>(std::toupper(static_cast<unsigned char>(swapped[k])));
  return name.substr(0, mark.at) + swapped + name.substr(mark.at + mark.length);
}

std::vector<int64_t> Skeleton::mirror_permutation() const {
  std::vector<int64_t> mirror(joint_names.size());
  for (size_t j = 0; j < joint_names.size(); ++j) {
    auto found = std::find(joint_names.begin(), joint_names.end(), mirrored_joint_name(joint_names[j]));
    mirror[j] = found == joint_names.end() ? static_cast<int64_t>(j) : found - joint_names.begin();
  }
  return mirror;
}

std::string Skeleton::side_of_joint(int joint) const {
  for (size_t c = 0; c < chains.size(); ++c)
    for (size_t i = 1; i < chains[c].size(); ++i)
      if (chains[c][i] == joint) return chain_sides.empty() ? "centre" : chain_sides[c];
  return "centre";
}

void Skeleton::validate(const std::string& source) const {
  const int joint_count = num_joints();
  if (joint_count < 2) fail(source, "skeleton needs at least 2 joints");
  if (static_cast<int>(parents.size()) != joint_count)
    fail(source, "parents has " + std::to_string(parents.size()) + " entries, expected " +
                     std::to_string(joint_count));
  if (static_cast<int>(rest_directions.size()) != joint_count)
    fail(source, "rest_directions has " + std::to_string(rest_directions.size()) +
                     " entries, expected " + std::to_string(joint_count));
  if (parents[0] != -1) fail(source, "joint 0 must be the root (parent -1)");
  if (!chain_sides.empty() && chain_sides.size() != chains.size())
    fail(source, "chain_sides must have one entry per chain");
  for (const auto& side : chain_sides)
    if (side != "left" && side != "right" && side != "centre")
      fail(source, "chain side '" + side + "' is not left, right or centre");

  // Every non-root joint must appear exactly once as a non-first chain member,
  // and its chain predecessor must be its declared parent.
  std::vector<int> seen(joint_count, 0);
  for (const auto& chain : chains) {
    if (chain.size() < 2) fail(source, "every chain needs at least 2 joints");
    for (int joint : chain)
      if (joint < 0 || joint >= joint_count)
        fail(source, "chain joint " + std::to_string(joint) + " out of range");
    for (size_t i = 1; i < chain.size(); ++i) {
      if (parents[chain[i]] != chain[i - 1])
        fail(source, "joint " + std::to_string(chain[i]) + " follows " + std::to_string(chain[i - 1]) +
                         " in a chain but its parent is " + std::to_string(parents[chain[i]]));
      ++seen[chain[i]];
    }
  }
  for (int j = 1; j < joint_count; ++j) {
    if (seen[j] != 1)
      fail(source, "joint " + std::to_string(j) + " (" + joint_names[j] + ") appears " +
                       std::to_string(seen[j]) + " times as a chain member, expected once");
    const auto& d = rest_directions[j];
    const double norm = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(std::abs(norm - 1.0) <= 1e-6))  // written so that NaN fails too
      fail(source, "rest direction of joint " + std::to_string(j) + " is not a unit vector");
  }
  // A chain's first joint must already be placed by an earlier chain (or be the root).
  std::vector<bool> placed(joint_count, false);
  placed[0] = true;
  for (const auto& chain : chains) {
    if (!placed[chain[0]])
      fail(source, "chain starting at joint " + std::to_string(chain[0]) +
                       " comes before the chain that places that joint");
    for (int joint : chain) placed[joint] = true;
  }
}

Skeleton skeleton_from_json(const nlohmann::json& json, const std::string& source) {
  Skeleton skeleton;
  try {
    skeleton.name = json.at("name").get<std::string>();
    skeleton.joint_names = json.at("joints").get<std::vector<std::string>>();
    skeleton.parents = json.at("parents").get<std::vector<int>>();
    skeleton.chains = json.at("chains").get<std::vector<std::vector<int>>>();
    if (json.contains("chain_sides"))
      skeleton.chain_sides = json.at("chain_sides").get<std::vector<std::string>>();
    skeleton.rest_directions = json.at("rest_directions").get<std::vector<std::array<double, 3>>>();
  } catch (const nlohmann::json::exception& e) {
    fail(source, std::string("bad skeleton JSON: ") + e.what());
  }
  skeleton.validate(source);
  return skeleton;
}

nlohmann::json skeleton_to_json(const Skeleton& skeleton) {
  return {{"name", skeleton.name},
          {"joints", skeleton.joint_names},
          {"parents", skeleton.parents},
          {"chains", skeleton.chains},
          {"chain_sides", skeleton.chain_sides},
          {"rest_directions", skeleton.rest_directions}};
}

Skeleton load_skeleton(const std::string& path) { return skeleton_from_json(read_json_file(path), path); }

const Skeleton& humanact12_skeleton() {
  static const Skeleton skeleton =
      skeleton_from_json(nlohmann::json::parse(builtin::kHumanAct12SkeletonJson), "built-in humanact12");
  return skeleton;
}

const Skeleton& ntu25_skeleton() {
  static const Skeleton skeleton =
      skeleton_from_json(nlohmann::json::parse(builtin::kNtu25SkeletonJson), "built-in ntu25");
  return skeleton;
}

const std::vector<int>& ntu25_from_smpl24() {
  static const std::vector<int> mapping = {0,  -1, 12, 15, 16, 18, 20, 22, 17, 19, 21, 23, 1,
                                           4,  7,  10, 2,  5,  8,  11, 9,  -1, -1, -1, -1};
  return mapping;
}

torch::Tensor smpl24_to_ntu25(const torch::Tensor& joints) {
  TORCH_CHECK(joints.size(-2) == 24 && joints.size(-1) == 3, "smpl24_to_ntu25 expects (..., 24, 3)");
  auto j = [&](int index) { return joints.select(-2, index); };
  std::vector<torch::Tensor> out;
  const auto& mapping = ntu25_from_smpl24();
  for (int n = 0; n < 25; ++n) {
    if (mapping[n] >= 0) {
      out.push_back(j(mapping[n]));
    } else if (n == 1) {
      out.push_back((j(3) + j(6)) / 2);  // spine_mid
    } else {
      const bool left = n == 21 || n == 22;
      auto wrist = j(left ? 20 : 21), hand = j(left ? 22 : 23);
      const bool tip = n == 21 || n == 23;
      out.push_back(tip ? hand + 0.9 * (hand - wrist) : (wrist + hand) / 2);
    }
  }
  return torch::stack(out, -2);
}

Skeleton skeleton_by_name(const std::string& name_or_path) {
  if (name_or_path == "humanact12") return humanact12_skeleton();
  if (name_or_path == "ntu25") return ntu25_skeleton();
  if (std::filesystem::is_regular_file(name_or_path)) return load_skeleton(name_or_path);
  fail(name_or_path, "unknown skeleton (use 'humanact12', 'ntu25' or a skeleton JSON file)");
}

}  // namespace posegen
