// `posegen report`: one self-contained HTML file with a 3D viewer (output/report).
#include <iostream>
#include <memory>

#include "cli/commands.h"
#include "output/report.h"

namespace posegen::cli {

void add_report_command(CLI::App& app, Action& selected) {
  auto* command = app.add_subcommand("report", "Write a self-contained HTML report with a 3D viewer");
  auto options = std::make_shared<ReportOptions>();
  command->add_option("--motions", options->motions, "motions .npy: (N, T, 72) joints")->required();
  command->add_option("--labels", options->labels, "labels .npy, (N,)");
  command->add_option("--metrics", options->metrics, "metrics JSON from posegen evaluate --json");
  command->add_option("--run", options->run_dir, "training run directory (for its loss curves)");
  command->add_option("--out", options->output, "report .html")->required();
  command->add_option("--skeleton", options->skeleton, "built-in skeleton name or skeleton JSON file")->capture_default_str();
  command->add_option("--fps", options->fps, "playback frame rate")->capture_default_str();
  command->callback([=, &selected] { selected = [=] { std::cout << write_report(*options) << "\n"; }; });
}

}  // namespace posegen::cli
