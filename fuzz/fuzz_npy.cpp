// libFuzzer target: the .npy reader must turn any input into a tensor or a posegen::Error.
#include <cstdint>
#include <string>

#include "data/npy.h"
#include "util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    posegen::parse_npy(std::string(reinterpret_cast<const char*>(data), size), "fuzz.npy");
  } catch (const posegen::Error&) {
  }
  return 0;
}
