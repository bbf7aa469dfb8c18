// Owns the subcommand table. Each subcommand is one file, src/cli/NAME.cpp: its options, the
// parsing of its paths and devices, the library calls it makes and the summary it prints.
// The library below takes tensors, config structs and a torch::Device, never argv.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace posegen::cli {

// argc/argv: the process's command line, which `train --workers` reuses to start its workers.
void register_commands(CLI::App& app, int argc, char** argv);
// Runs the subcommand that parsing selected.
void run_selected(CLI::App& app);

// What the parsed subcommand does. Its CLI11 callback only stores it; it runs after parsing,
// so that library errors are reported by main() (one line, status 1), not by CLI11.
using Action = std::function<void()>;

void add_data_command(CLI::App& app, Action& selected);
void add_convert_command(CLI::App& app, Action& selected);
// command_line: this process's own, for `--workers N` to start its workers with.
void add_train_command(CLI::App& app, Action& selected, const std::vector<std::string>& command_line);
void add_package_command(CLI::App& app, Action& selected);
void add_fit_prior_command(CLI::App& app, Action& selected);
void add_plot_logs_command(CLI::App& app, Action& selected);
void add_generate_command(CLI::App& app, Action& selected);
void add_evaluate_command(CLI::App& app, Action& selected);
void add_ablation_command(CLI::App& app, Action& selected);
void add_render_command(CLI::App& app, Action& selected);
void add_export_command(CLI::App& app, Action& selected);
void add_report_command(CLI::App& app, Action& selected);
void add_train_recognizer_command(CLI::App& app, Action& selected);

}  // namespace posegen::cli
