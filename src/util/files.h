// Owns file-system helpers shared by every writer: atomic writes (temp file,
// then rename, so a killed process never leaves a half-written output) and
// whole-file reads with clear errors.
#pragma once
#include <functional>
#include <iosfwd>
#include <string>

namespace posegen {

// Writes through `writer` into "<path>.tmp.<pid>", flushes, then renames onto
// `path`. On any failure the temp file is removed and an Error names `path`.
void write_atomically(const std::string& path, const std::function<void(std::ostream&)>& writer);
void write_text_atomically(const std::string& path, const std::string& text);

std::string read_file(const std::string& path);

// Where ../shared lives: $POSEGEN_SHARED, else <source dir>/../shared. Empty if absent.
std::string shared_dir();

// Where the bundled data (models/, web/dist/) is: this build's source tree while it has
// models/default, else the copy `cmake --install` made (share/posegen beside the running
// program's bin/, then the configured prefix's), else the source tree again, so that the error
// for a missing model names it.
std::string data_dir();

// The generator used when no --model is given: $POSEGEN_MODEL, else <data_dir>/models/default.
std::string default_model_dir();

}  // namespace posegen
