#include "data/bvh_file.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <map>
#include <set>

#include "skeleton/axes.h"
#include "util/error.h"
#include "util/files.h"

namespace posegen {
namespace {

using Matrix = std::array<std::array<double, 3>, 3>;
using Vector = std::array<double, 3>;

Matrix multiply(const Matrix& a, const Matrix& b) {
  Matrix product{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) product[i][j] += a[i][k] * b[k][j];
  return product;
}

Vector rotate(const Matrix& m, const Vector& v) {
  return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2], m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
          m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}

Matrix rotation_about(int axis, double degrees) {
  const double angle = degrees * M_PI / 180.0, c = std::cos(angle), s = std::sin(angle);
  if (axis == 0) return {{{1, 0, 0}, {0, c, -s}, {0, s, c}}};
  if (axis == 1) return {{{c, 0, s}, {0, 1, 0}, {-s, 0, c}}};
  return {{{c, -s, 0}, {s, c, 0}, {0, 0, 1}}};
}

struct Channel {
  int axis;  // 0, 1, 2 for X, Y, Z
  bool position;
};

struct Joint {
  std::string name;
  int parent;
  Vector offset{0, 0, 0};
  std::vector<Channel> channels;
};

struct Token {
  std::string text;
  int line;
};

// The file as whitespace-separated words, each with its line for error messages.
std::vector<Token> tokenize(const std::string& text) {
  std::vector<Token> tokens;
  int line = 1;
  size_t i = 0;
  while (i < text.size()) {
    if (text[i] == '\n') ++line;
    if (std::isspace(static_cast<unsigned char>(text[i]))) {
      ++i;
      continue;
    }
    size_t end = i;
    while (end < text.size() && !std::isspace(static_cast<unsigned char>(text[end]))) ++end;
    tokens.push_back({text.substr(i, end - i), line});
    i = end;
  }
  return tokens;
}

class Parser {
 public:
  Parser(const std::string& text, const std::string& source) : tokens_(tokenize(text)), source_(source) {}

  BvhMotion parse() {
    expect("HIERARCHY");
    expect("ROOT");
    parse_joint(-1);
    if (peek() == "ROOT") error("more than one ROOT (several skeletons in one file) is not supported");
    expect("MOTION");
    expect("Frames:");
    const double frames = number("the frame count");
    if (frames < 1 || frames != std::floor(frames) || frames > 1e8)
      error("Frames: must be a whole number of at least 1, got " + tokens_[position_ - 1].text);
    expect("Frame");
    expect("Time:");
    const double frame_time = number("the frame time");
    if (frame_time <= 0) error("Frame Time: must be positive, got " + tokens_[position_ - 1].text);

    size_t channel_count = 0;
    for (const auto& joint : joints_) channel_count += joint.channels.size();
    const size_t frame_count = static_cast<size_t>(frames), expected = frame_count * channel_count;
    const size_t found = tokens_.size() - position_;
    if (found != expected)
      error("Frames: " + std::to_string(frame_count) + " of " + std::to_string(channel_count) +
            " channels need " + std::to_string(expected) + " values, the MOTION section has " + std::to_string(found));

    BvhMotion motion;
    motion.frame_time = frame_time;
    for (const auto& joint : joints_) {
      motion.joint_names.push_back(joint.name);
      motion.parents.push_back(joint.parent);
      motion.offsets.push_back(joint.offset);
    }
    const int64_t joint_count = static_cast<int64_t>(joints_.size());
    motion.positions = torch::empty({static_cast<int64_t>(frame_count), joint_count, 3}, torch::kFloat64);
    auto positions = motion.positions.accessor<double, 3>();
    std::vector<Matrix> global_rotation(joints_.size());
    std::vector<Vector> global_position(joints_.size());
    for (size_t t = 0; t < frame_count; ++t) {
      for (size_t j = 0; j < joints_.size(); ++j) {
        const Joint& joint = joints_[j];
        Vector translation = joint.offset;
        Matrix rotation{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
        for (const Channel& channel : joint.channels) {
          const double value = number("a channel value");
          if (channel.position) {
            translation[channel.axis] = value;
          } else {
            rotation = multiply(rotation, rotation_about(channel.axis, value));
          }
        }
        if (joint.parent < 0) {
          global_position[j] = translation;
          global_rotation[j] = rotation;
        } else {
          const Vector moved = rotate(global_rotation[joint.parent], translation);
          for (int k = 0; k < 3; ++k) global_position[j][k] = global_position[joint.parent][k] + moved[k];
          global_rotation[j] = multiply(global_rotation[joint.parent], rotation);
        }
        for (int k = 0; k < 3; ++k) positions[t][j][k] = global_position[j][k];
      }
    }
    return motion;
  }

 private:
  [[noreturn]] void error(const std::string& what) const {
    const size_t at = std::min(position_, tokens_.size());
    const int line = at < tokens_.size() ? tokens_[at].line : tokens_.empty() ? 1 : tokens_.back().line;
    // The message quotes the file's own text: a binary file given as BVH must not put its raw
    // bytes on the terminal, so anything but printable ASCII is written as \xNN, and it is cut short.
    std::string shown;
    for (const unsigned char c : what.substr(0, 240)) {
      if (c >= 0x20 && c < 0x7f) {
        shown += static_cast<char>(c);
      } else {
        char escaped[5];
        std::snprintf(escaped, sizeof escaped, "\\x%02x", c);
        shown += escaped;
      }
    }
    if (what.size() > 240) shown += "...";
    fail(source_, "line " + std::to_string(line) + ": " + shown);
  }

  std::string peek() const { return position_ < tokens_.size() ? tokens_[position_].text : std::string(); }

  const std::string& next(const std::string& wanted) {
    if (position_ >= tokens_.size()) error("the file ends where " + wanted + " should be");
    return tokens_[position_++].text;
  }

  void expect(const std::string& keyword) {
    if (peek() != keyword) {
      if (position_ >= tokens_.size()) error("the file ends where '" + keyword + "' should be");
      error("expected '" + keyword + "', found '" + peek() + "'");
    }
    ++position_;
  }

  double number(const std::string& wanted) {
    const std::string& text = next(wanted);
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size() || text.empty() || !std::isfinite(value)) {
      --position_;
      error("expected " + wanted + " (a finite number), found '" + text + "'");
    }
    return value;
  }

  void parse_joint(int parent) {
    const std::string name = next("a joint name");
    if (name == "{") {
      --position_;
      error("a joint needs a name");
    }
    for (const auto& joint : joints_)
      if (joint.name == name) error("joint name '" + name + "' appears twice");
    const int index = static_cast<int>(joints_.size());
    joints_.push_back({name, parent, {0, 0, 0}, {}});
    expect("{");
    bool has_offset = false, has_channels = false;
    while (true) {
      const std::string keyword = next("OFFSET, CHANNELS, JOINT, End Site or '}'");
      if (keyword == "OFFSET") {
        if (has_offset) error("joint '" + name + "' has two OFFSETs");
        for (int k = 0; k < 3; ++k) joints_[index].offset[k] = number("an OFFSET coordinate");
        has_offset = true;
      } else if (keyword == "CHANNELS") {
        if (has_channels) error("joint '" + name + "' has two CHANNELS lines");
        const double count = number("the channel count");
        if (count < 0 || count > 6 || count != std::floor(count))
          error("CHANNELS must be followed by a count from 0 to 6, got " + tokens_[position_ - 1].text);
        for (int c = 0; c < static_cast<int>(count); ++c) {
          if (kStructureWords.count(peek())) {  // the line names fewer channels than its count
            position_ -= c + 1;                  // reported at the count
            error("joint '" + name + "': CHANNELS " + tokens_[position_].text + " names only " +
                  std::to_string(c) + " channel" + (c == 1 ? "" : "s"));
          }
          joints_[index].channels.push_back(channel());
        }
        has_channels = true;
      } else if (keyword == "JOINT") {
        parse_joint(index);
      } else if (keyword == "End") {
        expect("Site");
        expect("{");
        expect("OFFSET");
        for (int k = 0; k < 3; ++k) number("an End Site OFFSET coordinate");
        expect("}");
      } else if (keyword == "}") {
        if (!has_offset) error("joint '" + name + "' has no OFFSET");
        return;
      } else {
        --position_;
        error("expected OFFSET, CHANNELS, JOINT, End Site or '}' in joint '" + name + "', found '" + keyword + "'");
      }
    }
  }

  // Words that end a CHANNELS line: the next part of the hierarchy.
  inline static const std::set<std::string> kStructureWords = {"JOINT", "End", "OFFSET", "CHANNELS", "}", "MOTION"};

  Channel channel() {
    static const std::map<std::string, Channel> names = {
        {"Xposition", {0, true}}, {"Yposition", {1, true}}, {"Zposition", {2, true}},
        {"Xrotation", {0, false}}, {"Yrotation", {1, false}}, {"Zrotation", {2, false}}};
    const std::string& text = next("a channel name");
    const auto found = names.find(text);
    if (found == names.end()) {
      --position_;
      error("unknown channel '" + text + "' (expected X/Y/Z followed by position or rotation)");
    }
    return found->second;
  }

  std::vector<Token> tokens_;
  std::string source_;
  size_t position_ = 0;
  std::vector<Joint> joints_;
};

}  // namespace

BvhMotion parse_bvh(const std::string& text, const std::string& source) { return Parser(text, source).parse(); }

BvhMotion read_bvh(const std::string& path) { return parse_bvh(read_file(path), path); }

bool is_bvh_path(const std::string& path) {
  const size_t dot = path.rfind('.');
  if (dot == std::string::npos) return false;
  std::string extension = path.substr(dot);
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return extension == ".bvh";
}

torch::Tensor bvh_joints_for_skeleton(const BvhMotion& motion, const Skeleton& skeleton, const std::string& up_axis,
                                      const std::string& source) {
  const auto rotation = axes_to_humanact12(up_axis, "--bvh-up-axis");  // checked before any lookup
  std::vector<int64_t> columns;
  for (const auto& name : skeleton.joint_names) {
    const auto found = std::find(motion.joint_names.begin(), motion.joint_names.end(), name);
    if (found == motion.joint_names.end()) {
      std::string present;
      for (size_t j = 0; j < motion.joint_names.size() && j < 12; ++j) present += (j ? ", " : "") + motion.joint_names[j];
      if (motion.joint_names.size() > 12) present += ", ...";
      fail(source, "has no joint named '" + name + "' (a joint of the " + skeleton.name + " skeleton); its joints are " +
                       present + ": `posegen convert " + source + " --to skeleton --out RIG.json` makes a skeleton of them");
    }
    columns.push_back(found - motion.joint_names.begin());
  }
  return torch::matmul(motion.positions.index_select(1, torch::tensor(columns, torch::kLong)), rotation);  // (T, J, 3)
}

Skeleton skeleton_from_bvh(const BvhMotion& motion, const std::string& name, const std::string& source) {
  const int file_joints = static_cast<int>(motion.joint_names.size());
  const auto length = [](const Vector& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
  double longest = 0;
  for (int j = 1; j < file_joints; ++j) longest = std::max(longest, length(motion.offsets[j]));
  if (longest == 0) fail(source, "every joint sits at its parent's place (all OFFSETs are zero): no bones to make a skeleton of");

  Skeleton skeleton;
  skeleton.name = name;
  std::vector<int> anchor(file_joints);    // the skeleton joint at or nearest above each file joint
  std::vector<Vector> carried(file_joints);  // the rest offset from that skeleton joint to this one
  for (int j = 0; j < file_joints; ++j) {
    const int parent = motion.parents[j];
    Vector offset = motion.offsets[j];
    if (parent >= 0)
      for (int k = 0; k < 3; ++k) offset[k] += carried[parent][k];
    if (parent >= 0 && length(motion.offsets[j]) <= 1e-9 * longest) {
      anchor[j] = anchor[parent];
      carried[j] = offset;
      continue;
    }
    anchor[j] = skeleton.num_joints();
    carried[j] = {0, 0, 0};
    skeleton.joint_names.push_back(motion.joint_names[j]);
    skeleton.parents.push_back(parent < 0 ? -1 : anchor[parent]);
    std::array<double, 3> direction{0, 0, 0};
    if (parent >= 0) {
      const double norm = length(offset);
      for (int k = 0; k < 3; ++k) direction[k] = offset[k] / norm;
    }
    skeleton.rest_directions.push_back(direction);
  }

  const int joint_count = skeleton.num_joints();
  std::vector<std::vector<int>> children(joint_count);
  for (int j = 1; j < joint_count; ++j) children[skeleton.parents[j]].push_back(j);
  std::vector<int> depth(joint_count, 0);  // joints below, down the longest path
  for (int j = joint_count - 1; j > 0; --j)  // file order lists a parent before its children
    depth[skeleton.parents[j]] = std::max(depth[skeleton.parents[j]], depth[j] + 1);
  std::deque<std::pair<int, int>> starts;  // (joint a chain starts at, its first child)
  for (int child : children[0]) starts.emplace_back(0, child);
  while (!starts.empty()) {
    const auto [from, first] = starts.front();
    starts.pop_front();
    std::vector<int> chain = {from, first};
    const std::string side = side_from_joint_name(skeleton.joint_names[first]);
    for (int at = first; !children[at].empty();) {
      const auto& below = children[at];
      int next = below.size() == 1 ? below[0] : -1;  // where the chain goes on, -1 where it ends
      if (below.size() > 1)
        for (int child : below)
          if (side_from_joint_name(skeleton.joint_names[child]) == side && (next < 0 || depth[child] > depth[next]))
            next = child;
      for (int child : below)
        if (child != next) starts.emplace_back(at, child);
      if (next < 0) break;
      chain.push_back(next);
      at = next;
    }
    skeleton.chains.push_back(chain);
    skeleton.chain_sides.push_back(side);
  }
  skeleton.validate(source);
  return skeleton;
}

nlohmann::json bvh_skeleton_json(const std::string& path) {
  const BvhMotion motion = read_bvh(path);
  const std::string file_name = std::filesystem::path(path).filename().string();
  const Skeleton skeleton = skeleton_from_bvh(motion, std::filesystem::path(path).stem().string(), path);
  std::vector<std::string> left_out;
  for (const auto& name : motion.joint_names)
    if (std::find(skeleton.joint_names.begin(), skeleton.joint_names.end(), name) == skeleton.joint_names.end())
      left_out.push_back(name);
  auto json = skeleton_to_json(skeleton);
  json["description"] = "Made by posegen from the hierarchy of " + file_name +
                        "; rest directions are its OFFSETs' directions" +
                        (left_out.empty() ? "." : "; left out, at their parent's place: " + comma_separated(left_out) + ".");
  json["left_out"] = left_out;
  return json;
}

}  // namespace posegen
