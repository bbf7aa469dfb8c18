// libFuzzer target: the checkpoint loader's first step, the archive check, must pass an input or
// refuse it with a posegen::Error; an input it passes then goes to libtorch's archive reader,
// as `open_checkpoint` does, which must answer with a c10::Error when it cannot read it.
#include <cstdint>
#include <string>

#include <torch/torch.h>

#include "util/error.h"
#include "util/zip_archive.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    posegen::check_zip_archive(bytes, "fuzz.pt");
  } catch (const posegen::Error&) {
    return 0;
  }
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(bytes.data(), bytes.size());
    torch::Tensor kind;
    archive.try_read("iteration", kind);
  } catch (const c10::Error&) {
  }
  return 0;
}
