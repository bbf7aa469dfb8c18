// Shared by the tests: where ../shared is, and running the posegen binary.
#pragma once
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "util/files.h"

namespace posegen::test {

// The HumanAct12 folder, or "" (the caller skips, saying why).
inline std::string humanact12_dir() {
  const std::string shared = shared_dir();
  return shared.empty() ? std::string() : shared + "/data/HumanAct12";
}

#define POSEGEN_REQUIRE_SHARED(dir_variable)                                                        \
  const std::string dir_variable = ::posegen::shared_dir();                                         \
  if (dir_variable.empty()) GTEST_SKIP() << "../shared not found (set POSEGEN_SHARED): skipping"

struct CommandResult {
  int exit_code;
  std::string output;  // stdout and stderr together
};

// Runs the posegen binary with `arguments` through the shell.
inline CommandResult run_posegen(const std::string& arguments) {
  const std::string log = ::testing::TempDir() + "posegen_command_output.txt";
  const std::string command = std::string(POSEGEN_BINARY) + " " + arguments + " > " + log + " 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  return {WEXITSTATUS(status), text.str()};
}

inline std::string temp_path(const std::string& name) { return ::testing::TempDir() + name; }

}  // namespace posegen::test
