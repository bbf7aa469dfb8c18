#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for SECONDS
# (default 300). The torch.save target starts from the small committed seeds in
# fuzz/corpus_torch_legacy (fuzz/make_seeds.py wrote them) with fuzz/torch_legacy.dict, and
# caps inputs at 64 KiB, so a run parses a small file; the npy target from tests/data; the BVH
# target from fuzz/corpus_bvh; the checkpoint-archive target from a small archive that Debian's
# python3-torch writes here (torch.save's zip format, as libtorch's checkpoints).
# Crashes land in build-fuzz/; each target's last status line (runs, exec/s) is printed.
#   scripts/dev/fuzz.sh [SECONDS] [TARGETS]   (TARGETS: "torch_legacy npy bvh zip_archive", the default)
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-300}
targets=${2:-torch_legacy npy bvh zip_archive}
CXX=clang++ cmake -S fuzz -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
cmake --build build-fuzz -j"$(nproc)"
mkdir -p build-fuzz/corpus_torch_legacy build-fuzz/corpus_npy build-fuzz/corpus_bvh build-fuzz/corpus_zip_archive
cp fuzz/corpus_torch_legacy/* build-fuzz/corpus_torch_legacy/
cp tests/data/*.npy build-fuzz/corpus_npy/
cp fuzz/corpus_bvh/* build-fuzz/corpus_bvh/
/usr/bin/python3 -c 'import sys, torch; torch.save({"kind": "generator", "iteration": torch.tensor(3), "weights": torch.arange(6.0).reshape(2, 3)}, sys.argv[1])' \
  build-fuzz/corpus_zip_archive/small.pt
cd build-fuzz
# Torch's allocator trips ASan's leak check at exit; leaks are not what we hunt here.
export ASAN_OPTIONS=detect_leaks=0
for target in $targets; do
  case $target in
    torch_legacy) extra=(-dict=../fuzz/torch_legacy.dict -max_len=65536) ;;
    npy|bvh) extra=() ;;
    zip_archive) extra=(-max_len=65536) ;;
    *) echo "scripts/dev/fuzz.sh: unknown target '$target' (torch_legacy, npy, bvh or zip_archive)" >&2; exit 1 ;;
  esac
  ./fuzz_"$target" -max_total_time="$seconds" -rss_limit_mb=4096 -print_final_stats=1 "${extra[@]}" \
    corpus_"$target" 2>&1 | tee fuzz_"$target".log | grep -E '^#[0-9]+[[:space:]]+DONE|stat::(number_of_executed_units|average_exec_per_sec)|ERROR' || true
  if grep -q 'ERROR: ' fuzz_"$target".log; then
    echo "fuzz_$target: found a crash, see build-fuzz/fuzz_$target.log" >&2
    exit 1
  fi
done
