#!/usr/bin/env bash
# The precision comparison: 2000 iterations of a2m and proposed in fp32 and bf16
# (seed 0, batch 128), two at a time with one thread each, into RUNS (default runs/precision).
# Resumes runs that have a checkpoint. Evaluate with scripts/precision-evaluate.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-runs/precision}
data=${POSEGEN_SHARED:-../shared}/data/HumanAct12
mkdir -p "$runs"
for preset in a2m proposed; do
  for precision in fp32 bf16; do
    out=$runs/$preset-$precision
    resume=(); [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    build/posegen --threads 1 train --preset $preset --data "$data" --out "$out" --iters 2000 \
      --precision $precision --checkpoint-every 500 --log-every 50 "${resume[@]}" > "$out.log" 2>&1 &
  done
  wait
done
