#include "cli/commands.h"

namespace posegen::cli {
namespace {

Action g_selected;
std::vector<std::string> g_command_line;

}  // namespace

void register_commands(CLI::App& app, int argc, char** argv) {
  g_command_line.assign(argv, argv + argc);
  add_data_command(app, g_selected);
  add_convert_command(app, g_selected);
  add_train_command(app, g_selected, g_command_line);
  add_package_command(app, g_selected);
  add_fit_prior_command(app, g_selected);
  add_plot_logs_command(app, g_selected);
  add_generate_command(app, g_selected);
  add_evaluate_command(app, g_selected);
  add_ablation_command(app, g_selected);
  add_render_command(app, g_selected);
  add_export_command(app, g_selected);
  add_report_command(app, g_selected);
  add_train_recognizer_command(app, g_selected);
}

void run_selected(CLI::App&) {
  if (g_selected) g_selected();
}

}  // namespace posegen::cli
