// Owns the process-wide compute settings: libtorch's thread count (Debian's
// build starts with one thread, so it is always set explicitly), how freed
// tensor memory is kept, and the device.
#pragma once
#include <string>

#include <torch/torch.h>

namespace posegen {

// 0 means "all hardware threads". Sets intra-op threads (and OpenMP/OpenBLAS with them).
void set_thread_count(int threads);
// Keeps freed heap memory in the process (glibc: no mmap-served blocks, no trimming) so that
// the large tensors freed and re-allocated every step reuse pages already mapped. Call it
// first thing in main. Results are unchanged; peak RSS can grow (up to about 1.6x in an evaluation).
// POSEGEN_RETAIN_FREED_MEMORY=0 in the environment keeps glibc's defaults instead (and, in a
// program linked with tcmalloc, tcmalloc's: util/tcmalloc_pages.cpp).
void retain_freed_memory();
// False where POSEGEN_RETAIN_FREED_MEMORY=0 asks for the allocator's defaults.
bool freed_memory_retained();
// "cpu", "cuda" or "cuda:N"; a CUDA device without a CUDA build is a clear error.
torch::Device parse_device(const std::string& name);

}  // namespace posegen
