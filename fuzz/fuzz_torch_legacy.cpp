// libFuzzer target: the legacy torch.save reader must turn any input into
// either contents or a posegen::Error; anything else (crash, sanitizer report,
// hang, huge allocation) is a bug.
#include <cstdint>
#include <string>

#include "data/torch_legacy.h"
#include "util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    posegen::parse_torch_legacy(std::string(reinterpret_cast<const char*>(data), size), "fuzz.tar");
  } catch (const posegen::Error&) {
  }
  return 0;
}
