#include "util/threads.h"

#include <climits>
#include <cstdlib>
#include <thread>

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "util/error.h"

namespace posegen {

void set_thread_count(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  torch::set_num_threads(threads);
}

bool freed_memory_retained() {
  const char* setting = std::getenv("POSEGEN_RETAIN_FREED_MEMORY");
  return !(setting && std::string(setting) == "0");
}

void retain_freed_memory() {
#ifdef __GLIBC__
  if (!freed_memory_retained()) return;  // glibc's defaults: lower peak memory
  // By default glibc serves blocks over 128 KiB-32 MiB (nearly every tensor here) from fresh
  // mmaps and returns them on free, so each step faults all its pages in again. On the virtual
  // machines this project runs on a fault is expensive: a recognizer pass over 2000 crops took
  // 53 s this way and 12 s with the pages kept, and a proposed training step about 30% less wall time.
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, INT_MAX);
#endif
}

torch::Device parse_device(const std::string& name) {
  if (name == "cpu") return torch::kCPU;
  if (name.rfind("cuda", 0) == 0) {
    if (!torch::cuda::is_available()) fail("--device " + name, "CUDA is not available in this build or machine");
    return torch::Device(name);
  }
  fail("--device " + name, "unknown device (use cpu or cuda)");
}

}  // namespace posegen
