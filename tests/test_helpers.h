// Shared by the tests: where ../shared is, running the posegen binary, and reading back a GIF.
#pragma once
#include <gif_lib.h>
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "util/error.h"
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

// A scratch folder of this test process's own. CTest runs each test in its own process, several at
// once, so a shared /tmp name would let one test read another's output (CI saw exactly that).
inline std::string scratch_dir() {
  static const std::string dir = [] {
    const std::string path = ::testing::TempDir() + "posegen-test-" + std::to_string(::getpid()) + "/";
    std::filesystem::create_directories(path);
    return path;
  }();
  return dir;
}

inline std::string temp_path(const std::string& name) { return scratch_dir() + name; }

// Expects `statement` to throw posegen::Error with `expected` in its message.
#define EXPECT_ERROR_CONTAINING(statement, expected)                                              \
  do {                                                                                            \
    try {                                                                                         \
      statement;                                                                                  \
      ADD_FAILURE() << "no posegen::Error from " #statement;                                      \
    } catch (const ::posegen::Error& error) {                                                     \
      EXPECT_NE(std::string(error.what()).find(expected), std::string::npos) << error.what();     \
    }                                                                                             \
  } while (0)

// Runs the posegen binary with `arguments` through the shell.
inline CommandResult run_posegen(const std::string& arguments) {
  const std::string log = temp_path("posegen_command_output.txt");
  const std::string command = std::string(POSEGEN_BINARY) + " " + arguments + " > " + log + " 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  return {WEXITSTATUS(status), text.str()};
}

// A written GIF's frames' delays in centiseconds, in order (empty if unreadable).
inline std::vector<int> read_gif_delays(const std::string& path) {
  int error = 0;
  GifFileType* gif = DGifOpenFileName(path.c_str(), &error);
  if (!gif) return {};
  std::vector<int> delays;
  GraphicsControlBlock control;
  if (DGifSlurp(gif) == GIF_OK)
    for (int i = 0; i < gif->ImageCount && DGifSavedExtensionToGCB(gif, i, &control) == GIF_OK; ++i)
      delays.push_back(control.DelayTime);
  DGifCloseFile(gif, &error);
  return delays;
}

}  // namespace posegen::test
