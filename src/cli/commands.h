// Owns the subcommand table: each subcommand's options and the library call it
// makes. Nothing here computes; it only wires arguments to library functions.
#pragma once
#include <CLI/CLI.hpp>

namespace posegen::cli {

void register_commands(CLI::App& app);
// Runs the subcommand that parsing selected.
void run_selected(CLI::App& app);

}  // namespace posegen::cli
