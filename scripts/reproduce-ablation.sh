#!/usr/bin/env bash
# The experiment pipeline: trains the paper's four presets and this project's extension for one
# budget and a list of training seeds, then lands every finished run (scripts/land-run.sh:
# packaged weights, evaluations under `matched` and `actor`, first-frame nearest neighbours,
# the class-prior refit for the extension, and the ablation tables of that budget).
#
#   scripts/reproduce-ablation.sh [--budget 50000] [--seeds 1,2,3] [--presets a2m,init,gcn,proposed,proposed-plus]
#                                 [--runs runs/ablation] [--results results/humanact12] [--workers 2 | --threads N]
#                                 [--set SECTION.KEY=VALUE ...] [--baseline RESULTS_DIR] [--train-only | --land-only] [--dry-run]
#
# Resumable: every run continues from its last checkpoint (written every 250 iterations), and a
# run already landed keeps its evaluations, so rerunning the same line after a kill goes on where
# it stopped. Runs train in fp32, so rows trained at different times compare bit for bit.
# Runs go to RUNS/seedN/PRESET; the tables to RESULTS/table-BUDGET-PROTOCOL.md (and the refit
# tables RESULTS/table-BUDGET-refit-PROTOCOL.md). A recipe change (--set) belongs in its own
# --runs and --results folders, with --baseline results/humanact12 so that its tables set it
# beside the paper's rows of the same budget (scripts/land-run.sh's BASELINE).
# The published table: 50,000 iterations (Action2Motion's budget), seeds 1,2,3, about 2 hours a
# run on a 2-core machine with --workers 2.
set -euo pipefail
cd "$(dirname "$0")/.."

usage() { sed -n '7,9p' "$0" | sed 's/^#  *//' >&2; exit 1; }
budget=50000 seeds=1,2,3 presets=a2m,init,gcn,proposed,proposed-plus runs=runs/ablation
results=results/humanact12 baseline="" workers=2 threads="" stages="train land" dry_run=""
overrides=()
while [ $# -gt 0 ]; do
  case "$1" in
    --budget) budget=${2:?--budget needs a number}; shift 2 ;;
    --seeds) seeds=${2:?--seeds needs a list}; shift 2 ;;
    --presets) presets=${2:?--presets needs a list}; shift 2 ;;
    --runs) runs=${2:?--runs needs a folder}; shift 2 ;;
    --results) results=${2:?--results needs a folder}; shift 2 ;;
    --baseline) baseline=${2:?--baseline needs a results folder}; shift 2 ;;
    --workers) workers=${2:?--workers needs a number}; threads=""; shift 2 ;;
    --threads) threads=${2:?--threads needs a number}; workers=""; shift 2 ;;
    --set) overrides+=(--set "${2:?--set needs SECTION.KEY=VALUE}"); shift 2 ;;
    --train-only) stages=train; shift ;;
    --land-only) stages=land; shift ;;
    --dry-run) dry_run=1; shift ;;
    -h|--help) usage ;;
    *) echo "scripts/reproduce-ablation.sh: unknown option '$1'" >&2; usage ;;
  esac
done
[[ "$budget" =~ ^[1-9][0-9]*$ ]] || { echo "scripts/reproduce-ablation.sh: --budget '$budget' is not a positive whole number" >&2; exit 1; }
bin="${POSEGEN_BIN:-./build/posegen}"
data="${POSEGEN_SHARED:-../shared}/data/HumanAct12"
if [ -n "$workers" ]; then mode=(train --workers "$workers"); else mode=(--threads "$threads" train); fi
run() { echo "+ $*"; [ -n "$dry_run" ] || "$@"; }

for seed in ${seeds//,/ }; do
  for preset in ${presets//,/ }; do
    out="$runs/seed$seed/$preset"
    if [[ " $stages " == *" train "* ]]; then
      resume=(); [ -f "$out/checkpoint.pt" ] && resume=(--resume)
      run "$bin" "${mode[@]}" --preset "$preset" --data "$data" --out "$out" --iters "$budget" --seed "$seed" \
        --precision fp32 --checkpoint-every 250 "${overrides[@]}" "${resume[@]}"
    fi
    if [[ " $stages " == *" land "* ]]; then
      RESULTS="$results" BASELINE="$baseline" POSEGEN_BIN="$bin" run scripts/land-run.sh "$out"
    fi
  done
done
