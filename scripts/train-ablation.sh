#!/usr/bin/env bash
# Trains the four ablation variants with the same seed, batch size and budget,
# round-robin in chunks so that at any time all four have (nearly) the same
# number of iterations. Resumable: rerun it and every run continues from its
# last checkpoint.
#
#   scripts/train-ablation.sh RUNS_DIR TOTAL_ITERATIONS [CHUNK] [THREADS]
# POSEGEN_BIN overrides the binary (use a copy, so rebuilding during a run is safe).
# PRESETS picks a subset, so that two single-threaded lanes can share the work
# (one thread per process uses a core better than two threads in one process):
#   PRESETS="a2m gcn" nohup scripts/train-ablation.sh /work/runs/humanact12 20000 500 1 > a.log 2>&1 &
#   PRESETS="init proposed" nohup scripts/train-ablation.sh /work/runs/humanact12 20000 500 1 > b.log 2>&1 &
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:?runs directory}
total=${2:?total iterations}
chunk=${3:-1000}
threads=${4:-1}
data="${POSEGEN_SHARED:-../shared}/data/HumanAct12"
mkdir -p "$runs"
target=0
while [ "$target" -lt "$total" ]; do
  target=$(( target + chunk > total ? total : target + chunk ))
  for preset in ${PRESETS:-a2m init gcn proposed}; do
    resume=""
    [ -f "$runs/$preset/checkpoint.pt" ] && resume="--resume"
    echo "$(date -u +%FT%TZ) $preset -> $target"
    "${POSEGEN_BIN:-./build/posegen}" --threads "$threads" train --preset "$preset" --data "$data" --out "$runs/$preset" \
      --iters "$target" --seed 1 --checkpoint-every 250 $resume
  done
done
