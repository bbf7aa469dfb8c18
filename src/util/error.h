// Owns posegen's error type: every user-facing failure is a posegen::Error
// whose message is one line naming the file (or option) and the problem.
#pragma once
#include <stdexcept>
#include <string>

namespace posegen {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Throws Error("<where>: <what>"); `where` is usually a file path.
[[noreturn]] void fail(const std::string& where, const std::string& what);

}  // namespace posegen
