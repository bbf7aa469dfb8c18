// Owns the process-wide compute settings: libtorch's thread count (Debian's
// build starts with one thread, so it is always set explicitly) and the device.
#pragma once
#include <string>

#include <torch/torch.h>

namespace posegen {

// 0 means "all hardware threads". Sets intra-op threads (and OpenMP/OpenBLAS with them).
void set_thread_count(int threads);
// "cpu", "cuda" or "cuda:N"; a CUDA device without a CUDA build is a clear error.
torch::Device parse_device(const std::string& name);

}  // namespace posegen
