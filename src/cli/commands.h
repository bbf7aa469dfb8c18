// Owns the subcommand table: each subcommand's options and the library call it
// makes. Nothing here computes; it only wires arguments to library functions.
#pragma once
#include <CLI/CLI.hpp>

namespace posegen::cli {

// argc/argv: the process's command line, which `train --workers` reuses to start its workers.
void register_commands(CLI::App& app, int argc, char** argv);
// Runs the subcommand that parsing selected.
void run_selected(CLI::App& app);

}  // namespace posegen::cli
