#!/usr/bin/env bash
# Refits a trained model's class prior after training (`posegen fit-prior`; results README,
# "Class prior refit") and evaluates the refits beside the model as trained:
#
#   scripts/refit-prior.sh MODEL_DIR
#     writes MODEL_DIR-mixture (components chosen on held-out clips) and MODEL_DIR-refit1 (one
#     component: the control, only the weight-decay bias removed), their `matched` rows and
#     MODEL_DIR's in RESULTS/prior-fit/ (scripts/temperature-study.sh at 1.0:1.0, with its table),
#     the refits' `actor` rows in RESULTS/prior-fit/protocols/actor/ (scripts/evaluate-protocols.sh),
#     the mixture's first-frame nearest-class share, RESULTS/first-frame-nearest-NAME-mixture.json,
#     and the mixture as its recipe's row of the ablation: RESULTS/evaluations-BUDGET-refit/PROTOCOL/
#     VARIANT[-seedN].json (`matched` and `actor`, with the GCN recognizer as the ablation's rows),
#     beside links to the other variants' as-trained rows of the same budget, and the tables
#     RESULTS/{ablation,table}-BUDGET-refit-PROTOCOL.{json,md} (posegen ablation labels the row refitted).
#
# For models with initial_prior "class" (proposed-plus); scripts/land-run.sh calls it for them.
# THREADS (default 1), POSEGEN_BIN, POSEGEN_SHARED, RESULTS (default results/humanact12). A refit
# already written is kept, and so is an evaluation already made of it.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/lib/link-rows.sh
model=${1:?MODEL_DIR (a trained model with a class prior)}
model=${model%/}
shared="${POSEGEN_SHARED:-../shared}"
bin="${POSEGEN_BIN:-./build/posegen}"
results=${RESULTS:-results/humanact12}
threads=${THREADS:-1}
name=$(basename "$model")
for refit in mixture:0 refit1:1; do
  out="$model-${refit%%:*}"
  [ -f "$out/checkpoint.pt" ] && { echo "$out: kept"; continue; }
  "$bin" --threads "$threads" fit-prior --model "$model" --data "$shared/data/HumanAct12" \
    --components "${refit##*:}" --out "$out"
done
THREADS=$threads scripts/temperature-study.sh "$results/prior-fit" \
  "$model:1.0:1.0" "$model-mixture:1.0:1.0" "$model-refit1:1.0:1.0"
THREADS=$threads RECOGNIZER= PROTOCOLS=actor scripts/evaluate-protocols.sh "$results/prior-fit/protocols" \
  "$name-mixture=$model-mixture" "$name-refit1=$model-refit1"
# How often the mixture's first poses have a nearest real first frame of the class asked for.
PYTHONPATH=build/python /usr/bin/python3 scripts/first-frame-nearest.py --data "$shared/data/HumanAct12" \
  --model "$name-mixture=$model-mixture" --count 100 --json "$results/first-frame-nearest-$name-mixture.json"

# The mixture as the extension's row of the ablation, the paper's variants as trained beside it.
read -r variant seed iteration < <(python3 -c 'import json,sys; c=json.load(open(sys.argv[1]))
print(c["config"]["model"]["variant"], c["config"]["training"]["seed"], c["iteration"])' "$model-mixture/config.json")
suffix=""; [ "$seed" = 1 ] || suffix="-seed$seed"
refit_evaluations="$results/evaluations-$iteration-refit"
for protocol in matched actor; do
  link_other_rows "$results/evaluations-$iteration/$protocol" "$refit_evaluations/$protocol" "$variant"
done
THREADS=$threads PROTOCOLS="matched actor" POSEGEN_BIN="$bin" scripts/evaluate-protocols.sh "$refit_evaluations" \
  "$variant$suffix=$model-mixture"
for protocol in matched actor; do
  "$bin" ablation --partial --evaluations "$refit_evaluations/$protocol" \
    --json "$results/ablation-$iteration-refit-$protocol.json" --markdown "$results/table-$iteration-refit-$protocol.md"
done
