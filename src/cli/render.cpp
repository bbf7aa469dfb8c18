// `posegen render`: draws motions from a file, or freshly sampled, as a grid of frames, an
// overview, a GIF or an MP4 (output/render).
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "cli/generate.h"
#include "cli/motion_files.h"
#include "data/humanact12.h"
#include "output/render.h"
#include "skeleton/axes.h"
#include "util/error.h"

namespace posegen::cli {
namespace {

struct RenderFileOptions : MotionFileOptions {
  std::string output;  // .png / .svg / .pdf
  std::string gif;
  std::string mp4;
  std::string up;      // empty: inferred
  bool overview = false;
  int every = 4;
};

// Draws (N, T, J, 3) joints as the options ask; returns what was written.
std::string render_motions(const RenderFileOptions& options, const Skeleton& skeleton, const torch::Tensor& joints,
                           const ActionLabels& captions, double fps) {
  if (options.output.empty() && options.gif.empty() && options.mp4.empty())
    fail("posegen render", "give --out FIGURE, --gif FILE and/or --mp4 FILE");
  if (options.index < 0 || options.index >= joints.size(0))
    fail("--index " + std::to_string(options.index), "out of range: there are " + std::to_string(joints.size(0)) + " sequences");
  if (options.every < 1) fail("--every " + std::to_string(options.every), "must be at least 1");
  RenderOptions render;
  render.every = options.every;
  render.captions = captions.captions;
  render.frame_captions = captions.per_frame;
  if (!options.up.empty()) render.up = parse_up_axis(options.up);
  std::string done;
  auto note = [&](const std::string& path) { done += std::string(done.empty() ? "" : "; ") + "wrote " + path; };
  if (!options.output.empty()) {
    check_writable(options.output);
    if (options.overview) render_overview(options.output, skeleton, joints, render);
    else render_grid(options.output, skeleton, joints, options.index, render);
    note(options.output);
  }
  if (!options.gif.empty()) {
    check_writable(options.gif);
    write_gif(options.gif, skeleton, joints, options.index, fps, render);
    note(options.gif);
  }
  if (!options.mp4.empty()) {
    check_writable(options.mp4);
    write_mp4(options.mp4, skeleton, joints, options.index, fps, render);
    note(options.mp4);
  }
  return done;
}

}  // namespace

void add_render_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("render", "Draw motions from a file, or freshly sampled: a grid of frames, an overview, a GIF");
  auto options = std::make_shared<RenderFileOptions>();
  auto sampling = std::make_shared<GenerateOptions>();
  add_motion_file_options(command, *options);
  command->get_option("motions")->required(false);
  command->add_option("--action", sampling->request.action, "instead of a motions file: sample this action (name or index)");
  command->add_option("--model", sampling->model_dir, "model to sample from (default: the bundled model)");
  command->add_option("--count", sampling->request.count, "sequences to sample")->capture_default_str();
  command->add_option("--frames", sampling->request.frames, "frames per sampled sequence")->capture_default_str();
  add_motion_control_options(command, *sampling);
  command->add_option("--seed", sampling->request.seed, "noise seed")->capture_default_str();
  add_sampling_controls(command, sampling->request.controls);
  command->add_option("--out", options->output, "figure: .png, .svg or .pdf");
  command->add_option("--gif", options->gif, "animated GIF of sequence --index");
  command->add_option("--mp4", options->mp4, "MP4 of sequence --index (needs ffmpeg)");
  command->add_option("--every", options->every, "frame step between panels")->capture_default_str();
  add_fps_option(command, options->fps, "GIF and MP4 frame rate");
  command->add_option("--up", options->up, "up axis (x, y, z, -x, -y, -z); default: from the skeleton's spine");
  command->add_flag("--overview", options->overview, "one row per sequence");
  command->callback([=, &selected] {
    selected = [=] {
      const bool sampling_asked = !sampling->request.action.empty() || !sampling->actions.empty();
      if (options->input.empty() != sampling_asked)
        throw Error("posegen render: give a motions file or --action/--actions (to sample), not both or neither");
      if (!options->input.empty()) {
        const LoadedMotions motions = load_motions(*options);
        std::cout << render_motions(*options, motions.skeleton, motions.joints, {motions.captions, motions.frame_captions},
                                    frame_rate_for_output(options->fps, motions.frame_rate, options->input))
                  << "\n";
        return;
      }
      sampling->bvh_units = options->bvh_units;  // one --bvh-up-axis and --unit-scale for every file read
      const SampledMotions sampled = sample_motions(*sampling);
      const ActionLabels captions = action_labels(sampled.labels, sampled.joints.size(0), sampled.joints.size(1),
                                                  sampled.class_names, "sampled labels");
      std::cout << render_motions(*options, sampled.skeleton, sampled.joints, captions,
                                  frame_rate_for_output(options->fps, 0, "")) << "\n";
    };
  });
}

}  // namespace posegen::cli
