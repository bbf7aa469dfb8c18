#!/usr/bin/env bash
# Evaluates the precision comparison's checkpoints (scripts/precision-runs.sh) under the matched
# protocol, 20 x 3000, one thread each: results/humanact12/precision/PRESET-PRECISION.json.
#   scripts/precision-evaluate.sh RUNS_DIR PRESET...
set -euo pipefail
cd "$(dirname "$0")/.."
runs=$1; shift
shared=${POSEGEN_SHARED:-../shared}
for preset in "$@"; do
  for precision in fp32 bf16; do
    build/posegen --threads 1 evaluate --model "$runs/$preset-$precision" --data "$shared/data/HumanAct12" \
      --classifier "$shared/models/action2motion/action_recognition_model_humanact12.tar" --protocol matched \
      --json "results/humanact12/precision/$preset-$precision.json" > "results/humanact12/precision/$preset-$precision.txt" &
  done
  wait
done
