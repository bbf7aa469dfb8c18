#!/usr/bin/env bash
# Trains the four ablation variants with the same seed, batch size and budget,
# round-robin in chunks so that at any time all four have (nearly) the same
# number of iterations. Resumable: rerun it and every run continues from its
# last checkpoint.
#
#   scripts/train-ablation.sh RUNS_DIR TOTAL_ITERATIONS [CHUNK] [THREADS]
# POSEGEN_BIN overrides the binary (use a copy, so rebuilding during a run is safe).
# PRESETS picks a subset. On the 2-core machine one run at 2 threads now goes faster than two
# single-threaded lanes side by side (session 15, gcn: 2.6-2.7 it/s alone at 2 threads, 1.9-2.0
# alone at 1 thread, 1.2 beside a second run), so train one preset at a time:
#   PRESETS="gcn" nohup scripts/train-ablation.sh runs/humanact12 20000 20000 2 > gcn.log 2>&1 &
# WORKERS=N trains each run data-parallel in N one-thread processes instead (train --workers N;
# THREADS is then unused), the faster mode here since session 19 (README, "Training speed"). A run
# resumes bit for bit only in the mode it started with, so keep WORKERS the same across a run.
# SEED=N trains with --seed N (default 1, the ablation's); give each seed its own RUNS_DIR, e.g.
#   SEED=2 WORKERS=2 PRESETS="a2m" nohup scripts/train-ablation.sh runs/humanact12-50k-seed2 50000 50000 > a2m-seed2.log 2>&1 &
# PRECISION=bf16 trains with --precision bf16 (default fp32, not posegen's "auto": the ablation's
# runs are all fp32, so its later seeds stay comparable); give a bf16 run its own RUNS_DIR too
# (issue #18's quality check, e.g. runs/humanact12-50k-bf16).
# SET="SECTION.KEY=VALUE ..." passes each as --set (a recipe change; give it its own RUNS_DIR), e.g.
# the weights' moving average on a paper preset (proposed-plus sets it itself since session 48):
#   SET="training.weight_average_decay=0.999" SEED=1 WORKERS=2 PRESETS="a2m" nohup \
#     scripts/train-ablation.sh runs/humanact12-50k-a2m-average 50000 50000 > a2m-average.log 2>&1 &
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:?runs directory}
total=${2:?total iterations}
chunk=${3:-1000}
threads=${4:-1}
data="${POSEGEN_SHARED:-../shared}/data/HumanAct12"
mkdir -p "$runs"
if [ -n "${WORKERS:-}" ]; then train=(train --workers "$WORKERS"); else train=(--threads "$threads" train); fi
overrides=()
for item in ${SET:-}; do overrides+=(--set "$item"); done
target=0
while [ "$target" -lt "$total" ]; do
  target=$(( target + chunk > total ? total : target + chunk ))
  for preset in ${PRESETS:-a2m init gcn proposed}; do
    resume=""
    [ -f "$runs/$preset/checkpoint.pt" ] && resume="--resume"
    echo "$(date -u +%FT%TZ) $preset -> $target"
    "${POSEGEN_BIN:-./build/posegen}" "${train[@]}" --preset "$preset" --data "$data" --out "$runs/$preset" \
      --iters "$target" --seed "${SEED:-1}" --precision "${PRECISION:-fp32}" --checkpoint-every 250 "${overrides[@]}" $resume
  done
done
