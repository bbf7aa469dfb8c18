#include <gtest/gtest.h>
#include <malloc.h>

#include <torch/torch.h>

#include "util/threads.h"

using namespace posegen;

// The test runner calls retain_freed_memory() first, as posegen's main does: a large tensor
// then comes from the heap, not from a fresh mmap, and its pages stay with the process when freed.
TEST(Runtime, LargeTensorsAreServedFromTheRetainedHeap) {
  const size_t mapped_before = mallinfo2().hblkhd;
  {
    auto large = torch::ones({64, 1024, 1024});  // 256 MiB
    EXPECT_LT(mallinfo2().hblkhd, mapped_before + (64u << 20));
  }
  EXPECT_GE(mallinfo2().fordblks, size_t(256) << 20);  // freed, yet still in the heap
}
