#include "util/files.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "installed_paths.h"
#include "util/error.h"

namespace posegen {

void fail(const std::string& where, const std::string& what) { throw Error(where + ": " + what); }

std::string comma_separated(const std::vector<std::string>& names) {
  std::string listed;
  for (const auto& name : names) listed += (listed.empty() ? "" : ", ") + name;
  return listed;
}

void require_positive(double value, const std::string& option) {
  if (!std::isfinite(value) || value <= 0) fail(option, "must be a positive number");
}

void write_atomically(const std::string& path, const std::function<void(std::ostream&)>& writer) {
  const std::string temp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) fail(path, "cannot open for writing");
    try {
      writer(out);
    } catch (...) {
      out.close();
      std::remove(temp.c_str());
      throw;
    }
    out.flush();
    if (!out) {
      out.close();
      std::remove(temp.c_str());
      fail(path, "write failed (disk full?)");
    }
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    std::remove(temp.c_str());
    fail(path, "cannot rename temporary file into place");
  }
}

void write_text_atomically(const std::string& path, const std::string& text) {
  write_atomically(path, [&](std::ostream& out) { out << text; });
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

std::string shared_dir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("POSEGEN_SHARED"); env && *env) {
    return fs::is_directory(env) ? std::string(env) : std::string();
  }
  const fs::path beside = fs::path(POSEGEN_SOURCE_DIR) / ".." / "shared";
  return fs::is_directory(beside) ? fs::weakly_canonical(beside).string() : std::string();
}

std::string data_dir() {
  namespace fs = std::filesystem;
  std::vector<fs::path> candidates = {POSEGEN_SOURCE_DIR};
  // An installed CLI moved to another prefix: PREFIX/bin/posegen finds PREFIX/share/posegen.
  std::error_code error;
  const fs::path executable = fs::read_symlink("/proc/self/exe", error);
  if (!error) candidates.push_back(executable.parent_path().parent_path() / "share" / "posegen");
  candidates.push_back(kInstalledDataDir);
  for (const auto& candidate : candidates)
    if (fs::is_directory(candidate / "models" / "default", error)) return candidate.string();
  return POSEGEN_SOURCE_DIR;
}

std::string default_model_dir() {
  if (const char* env = std::getenv("POSEGEN_MODEL"); env && *env) return env;
  return (std::filesystem::path(data_dir()) / "models" / "default").string();
}

}  // namespace posegen
