// `posegen convert`: joints files to Lie parameters and back (data/motion_file).
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "data/motion_file.h"
#include "skeleton/skeleton.h"

namespace posegen::cli {

void add_convert_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("convert", "Convert joints files to Lie parameters and back");
  auto options = std::make_shared<ConvertOptions>();
  auto skeleton = std::make_shared<std::string>("humanact12");
  command->add_option("input", options->input, "input .npy: (N, T, 72), (T, 72) or (T, 24, 3)")->required();
  command->add_option("--out", options->output, "output .npy")->required();
  command->add_option("--to", options->to, "target representation")->required()->check(CLI::IsMember({"lie", "joints", "ntu25"}));
  command->add_option("--bones-from", options->bones_from_clip, "joints clip whose bone lengths FK uses");
  command->add_option("--bones-frame", options->bones_frame, "frame of --bones-from to measure")->capture_default_str();
  command->add_option("--bones-mean", options->bones_mean_data, "HumanAct12 folder whose mean bone lengths FK uses");
  command->add_option("--bones-per-frame", options->bones_per_frame_clip,
                      "joints clip of as many frames whose every frame's bone lengths FK uses (exact rebuild)");
  command->add_option("--skeleton", *skeleton, "built-in skeleton name or skeleton JSON file")->capture_default_str();
  command->callback([=, &selected] {
    selected = [=] { std::cout << convert_motion_file(*options, skeleton_by_name(*skeleton)) << "\n"; };
  });
}

}  // namespace posegen::cli
