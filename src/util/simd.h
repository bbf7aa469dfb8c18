// Owns what the AVX-512 passes share (models/dense's GRU gates and bf16 rounding,
// skeleton/kinematics' FK): x86 intrinsics where the compiler has them, glibc's libmvec
// functions on 16 lanes, and the run-time check that the CPU can run them. Each pass keeps a
// plain fallback for other CPUs.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define POSEGEN_X86_INTRINSICS 1
#endif

#if defined(POSEGEN_HAVE_MVEC) && defined(POSEGEN_X86_INTRINSICS)
#define POSEGEN_MVEC_AVX512 1
// glibc's libmvec (libc6, linked as -lmvec): the AVX-512 variants of the x86-64 vector function
// ABI. Declared by hand because glibc's header only declares them under -ffast-math, which this
// project does not use.
#pragma GCC push_options
#pragma GCC target("avx512f")
extern "C" __m512 _ZGVeN16v_expf(__m512);
extern "C" __m512 _ZGVeN16v_tanhf(__m512);
extern "C" __m512 _ZGVeN16v_sinf(__m512);
extern "C" __m512 _ZGVeN16v_cosf(__m512);
#pragma GCC pop_options
#endif

namespace posegen {

// Whether this CPU runs AVX-512F code (false where this build has no x86 intrinsics).
inline bool cpu_has_avx512() {
#ifdef POSEGEN_X86_INTRINSICS
  static const bool available = __builtin_cpu_supports("avx512f");
  return available;
#else
  return false;
#endif
}

}  // namespace posegen
