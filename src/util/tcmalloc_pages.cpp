// Compiled into each program that links tcmalloc (CMake's posegen_use_tcmalloc), never into the
// library: tcmalloc by default hands freed page runs back to the system over time, and each
// reused page then faults in again, which on the virtual machines posegen runs on costs a tenth
// of a `generate --count 3000` (3.75-4.11 s against 3.37-3.50 s kept) and of a benchmarked
// training step. Keeping them is what retain_freed_memory does for glibc (util/threads.h), and
// POSEGEN_RETAIN_FREED_MEMORY=0 leaves tcmalloc's default too. Set before main, so it covers
// every allocation the program makes.
#include <gperftools/malloc_extension.h>

#include "util/threads.h"

namespace {
const bool kept_freed_pages = [] {
  if (!posegen::freed_memory_retained()) return false;
  MallocExtension::instance()->SetMemoryReleaseRate(0.0);
  return true;
}();
}  // namespace
