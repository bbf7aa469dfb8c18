#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for
# SECONDS (default 300), seeded with real files. Crashes land in build-fuzz/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-300}
shared="${POSEGEN_SHARED:-../shared}"
CXX=clang++ cmake -S fuzz -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
cmake --build build-fuzz -j"$(nproc)"
mkdir -p build-fuzz/corpus_legacy build-fuzz/corpus_npy
cp "$shared"/models/action2motion/*.tar build-fuzz/corpus_legacy/ 2>/dev/null || true
cp tests/data/*.npy build-fuzz/corpus_npy/
cd build-fuzz
# Torch's allocator trips ASan's leak check at exit; leaks are not what we hunt here.
export ASAN_OPTIONS=detect_leaks=0
./fuzz_torch_legacy -max_total_time="$seconds" -rss_limit_mb=4096 -max_len=4000000 corpus_legacy
./fuzz_npy -max_total_time="$seconds" -rss_limit_mb=4096 corpus_npy
