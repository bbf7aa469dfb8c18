// `posegen export`: one sequence of a motions file as BVH, per-frame JSON or npy (output/bvh).
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "cli/motion_files.h"
#include "data/npy.h"
#include "output/bvh.h"
#include "util/error.h"

namespace posegen::cli {
namespace {

struct ExportFileOptions : MotionFileOptions {
  std::string bvh, json, npy;
};

}  // namespace

void add_export_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("export", "Export a sequence as BVH, per-frame JSON or npy");
  auto options = std::make_shared<ExportFileOptions>();
  add_motion_file_options(command, *options);
  command->add_option("--bvh", options->bvh, "BVH file");
  command->add_option("--json", options->json, "per-frame joints JSON (for web viewers)");
  command->add_option("--npy", options->npy, "(T, J, 3) float32 joints");
  add_fps_option(command, options->fps, "frame rate written to the BVH or JSON file");
  command->callback([=, &selected] {
    selected = [=] {
      if (options->bvh.empty() && options->json.empty() && options->npy.empty())
        fail("posegen export", "give --bvh, --json and/or --npy");
      const LoadedMotions motions = load_motions(*options);
      auto motion = motions.joints[options->index];  // (T, J, 3)
      const double fps = frame_rate_for_output(options->fps, motions.frame_rate, options->input);
      std::string done;
      auto note = [&](const std::string& path) { done += std::string(done.empty() ? "" : "; ") + "wrote " + path; };
      if (!options->bvh.empty()) {
        check_writable(options->bvh);
        write_bvh(options->bvh, motions.skeleton, motion, fps, options->bvh_units.up_axis);
        note(options->bvh);
      }
      if (!options->json.empty()) {
        check_writable(options->json);
        write_joints_json(options->json, motions.skeleton, motion, fps);
        note(options->json);
      }
      if (!options->npy.empty()) {
        check_writable(options->npy);
        write_npy(options->npy, motion.to(torch::kFloat32));
        note(options->npy);
      }
      std::cout << done << "\n";
    };
  });
}

}  // namespace posegen::cli
