#include "util/threads.h"

#include <thread>

#include "util/error.h"

namespace posegen {

void set_thread_count(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  torch::set_num_threads(threads);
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
