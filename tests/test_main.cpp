// The test runner: as posegen's own main, keeps freed memory before anything allocates.
#include <gtest/gtest.h>

#include "util/threads.h"

int main(int argc, char** argv) {
  posegen::retain_freed_memory();
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
