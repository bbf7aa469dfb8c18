// Owns posegen's error type: every user-facing failure is a posegen::Error
// whose message is one line naming the file (or option) and the problem.
#pragma once
#include <stdexcept>
#include <string>
#include <vector>

namespace posegen {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Throws Error("<where>: <what>"); `where` is usually a file path.
[[noreturn]] void fail(const std::string& where, const std::string& what);
// Fails with "<option>: must be a positive number" unless `value` is finite and above 0 (a plain
// `value <= 0` test would let NaN through).
void require_positive(double value, const std::string& option);
// "a, b, c": names listed in a message.
std::string comma_separated(const std::vector<std::string>& names);

}  // namespace posegen
