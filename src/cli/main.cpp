// posegen's command line: parses arguments and calls library functions.
// Every error, a bad argument included, becomes one line on stderr and exit status 1.
#include <iostream>

#include <CLI/CLI.hpp>

#include "cli/commands.h"
#include "util/error.h"
#include "util/threads.h"

int main(int argc, char** argv) {
  posegen::retain_freed_memory();
  CLI::App app{"posegen: action-conditioned 3D human motion generation and evaluation"};
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("--threads", threads, "compute threads (0 = all cores)")->check(CLI::Range(0, 4096))->capture_default_str();
  posegen::cli::register_commands(app, argc, argv);
  // An unknown command, named as such (CLI11 alone says "A subcommand is required").
  const std::vector<CLI::App*> commands = app.get_subcommands([](CLI::App*) { return true; });
  for (int i = 1; i < argc; ++i) {
    const std::string argument = argv[i];
    if (argument == "--threads") {
      ++i;
      continue;
    }
    if (argument.empty() || argument[0] == '-') continue;
    std::string known;
    bool found = false;
    for (const CLI::App* command : commands) {
      found = found || command->get_name() == argument;
      known += (known.empty() ? "" : ", ") + command->get_name();
    }
    if (!found) {
      std::cerr << "posegen: error: unknown command '" << argument << "' (the commands: " << known << ")\n";
      return 1;
    }
    break;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Like every other error: one line and status 1, not CLI11's two lines and its own codes.
    std::cerr << "posegen: error: " << e.what() << " (see posegen --help)\n";
    return 1;
  }
  try {
    posegen::set_thread_count(threads);
    posegen::cli::run_selected(app);
  } catch (const posegen::Error& e) {
    std::cerr << "posegen: error: " << e.what() << "\n";
    return 1;
  } catch (const c10::Error& e) {
    std::cerr << "posegen: error: " << e.what_without_backtrace() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "posegen: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
