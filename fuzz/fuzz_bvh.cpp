// libFuzzer target: the BVH reader must turn any text into a motion or a posegen::Error.
#include <cstdint>
#include <string>

#include "data/bvh_file.h"
#include "util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    posegen::parse_bvh(std::string(reinterpret_cast<const char*>(data), size), "fuzz.bvh");
  } catch (const posegen::Error&) {
  }
  return 0;
}
