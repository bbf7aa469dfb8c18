#!/usr/bin/env bash
# Evaluates the four ablation runs and the real-vs-real row with the standard
# protocol (3000 motions, 20 replications, randn h0, the published classifier,
# plus the GCN recognizer's fid_gcn), renders the paper-style figures for "eat"
# and "run" from proposed and a2m, copies each run's log, loss curve and config,
# and writes ablation.json and table.md (posegen ablation) from the per-row evaluation files.
#
#   scripts/ablation-results.sh RUNS_DIR [OUT_DIR]   (default OUT_DIR: results/humanact12)
# SAMPLES and REPLICATIONS override the protocol (for a quick check of the script only).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:?runs directory (with a2m, init, gcn, proposed)}
out=${2:-results/humanact12}
shared="${POSEGEN_SHARED:-../shared}"
bin="${POSEGEN_BIN:-./build/posegen}"
protocol=(--data "$shared/data/HumanAct12"
          --classifier "$shared/models/action2motion/action_recognition_model_humanact12.tar"
          --samples "${SAMPLES:-3000}" --replications "${REPLICATIONS:-20}"
          --recognizer models/recognizer/humanact12_coarse)
mkdir -p "$out/evaluations" "$out/figures" "$out/runs"
variants=(a2m init gcn proposed)
for variant in "${variants[@]}"; do
  [ -f "$runs/$variant/checkpoint.pt" ] || { echo "$runs/$variant/checkpoint.pt: missing" >&2; exit 1; }
  echo "$variant: $(tail -1 "$runs/$variant/log.csv" | cut -d, -f1) iterations"
done
"$bin" evaluate --real "${protocol[@]}" --json "$out/evaluations/real.json"
for variant in "${variants[@]}"; do
  "$bin" evaluate --model "$runs/$variant" "${protocol[@]}" --json "$out/evaluations/$variant.json"
  mkdir -p "$out/runs/$variant"
  cp "$runs/$variant/log.csv" "$runs/$variant/loss.png" "$runs/$variant/config.json" "$out/runs/$variant/"
done
for variant in proposed a2m; do
  for action in eat run; do
    "$bin" render --model "$runs/$variant" --action "$action" --count 3 --seed 1 --every 6 --overview \
      --out "$out/figures/${action}_${variant}.png"
  done
done
# The table, the published rows and a verdict on each of the paper's claims, from the files above.
"$bin" ablation --evaluations "$out/evaluations" --json "$out/ablation.json" --markdown "$out/table.md"
echo "wrote $out/ablation.json, $out/table.md, $out/evaluations/, $out/figures/ and $out/runs/"
