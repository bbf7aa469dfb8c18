// Owns checking a zip archive (a libtorch checkpoint) entry by entry against the CRC-32s its
// central directory records, before anything reads it.
#pragma once
#include <string>

namespace posegen {

// Fails naming `source` if `bytes` is not a readable zip archive of stored or deflated entries, or
// if any entry's data does not match its CRC-32 (a flipped byte) or runs past the end (a truncation).
void check_zip_archive(const std::string& bytes, const std::string& source);

}  // namespace posegen
