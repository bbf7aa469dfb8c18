#!/usr/bin/env bash
# Lands a finished ablation run: packages it, evaluates it under the fair protocols,
# measures how often its first frames' nearest real first frame has the class asked for, and
# rewrites the ablation tables of its budget, so that every run of an ablation
# lands the same way and under the names `posegen ablation` reads.
#
#   scripts/land-run.sh RUN_DIR
# RUN_DIR: a finished `posegen train` run (its config.json's iteration is its loop's budget).
# The variant and the training seed come from the run's config, so the names cannot disagree:
#   model        results/humanact12/models/VARIANT-50k[-seedN]    (seed 1 has no suffix)
#   evaluations  results/humanact12/evaluations-50000/PROTOCOL/VARIANT[-seedN].json
#   first frames results/humanact12/first-frame-nearest-VARIANT-50k[-seedN].json
#   tables       results/humanact12/{ablation,table}-50000-PROTOCOL.{json,md} (posegen ablation --partial),
#                and the refit tables' {ablation,table}-50000-refit-PROTOCOL for a variant without a class prior
#   refits       with a class prior (proposed-plus): scripts/refit-prior.sh on the model
# PROTOCOLS (default "matched actor"), POSEGEN_BIN, THREADS and POSEGEN_SHARED as for
# scripts/evaluate-protocols.sh; RESULTS (default results/humanact12) moves all of the above.
# BASELINE (a results tree, e.g. results/humanact12) links that tree's evaluations of the same
# budget, every variant but the landed one's, into RESULTS' before the tables are written, so a
# recipe landed in its own tree (RESULTS=results/humanact12/weight-average) is judged against the
# paper's variants as trained (and its refit tables too, which link RESULTS' rows).
# Rerunning it keeps evaluations of the same weights. scripts/reproduce-ablation.sh calls it for
# every run it trains.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/lib/link-rows.sh
run=${1:?RUN_DIR (a finished training run)}
shared="${POSEGEN_SHARED:-../shared}"
bin="${POSEGEN_BIN:-./build/posegen}"
protocols=${PROTOCOLS:-matched actor}
results=${RESULTS:-results/humanact12}
[ -f "$run/config.json" ] && [ -f "$run/checkpoint.pt" ] || { echo "$run: not a training run (no config.json or checkpoint.pt)" >&2; exit 1; }
read -r variant seed iteration budget < <(python3 - "$run/config.json" <<'EOF_PY'
import json, sys
run = json.load(open(sys.argv[1]))
print(run["config"]["model"]["variant"], run["config"]["training"]["seed"], run["iteration"], run["loop"]["iterations"])
EOF_PY
)
[ "$iteration" = "$budget" ] || { echo "$run: at iteration $iteration of $budget, not finished" >&2; exit 1; }
suffix=""; [ "$seed" = 1 ] || suffix="-seed$seed"
name="$variant-$((budget / 1000))k$suffix"  # the model's name: proposed-50k, a2m-50k-seed2
model="$results/models/$name"
evaluations="$results/evaluations-$budget"
row="$variant$suffix"
echo "$run: $variant, seed $seed, $iteration iterations -> $model, row $row"
if [ -n "${BASELINE:-}" ]; then
  for protocol in $protocols; do
    link_other_rows "$BASELINE/evaluations-$budget/$protocol" "$evaluations/$protocol" "$variant"
  done
fi
"$bin" package --run "$run" --out "$model"
PROTOCOLS="$protocols" scripts/evaluate-protocols.sh "$evaluations" "$row=$model"
PYTHONPATH=build/python /usr/bin/python3 scripts/first-frame-nearest.py --data "$shared/data/HumanAct12" \
  --model "$name=$model" --count 100 --json "$results/first-frame-nearest-$name.json"
for protocol in $protocols; do
  "$bin" ablation --partial --evaluations "$evaluations/$protocol" \
    --json "$results/ablation-$budget-$protocol.json" \
    --markdown "$results/table-$budget-$protocol.md"
done
# The refit tables hold the paper's variants as trained beside the refitted extension
# (scripts/refit-prior.sh): a variant without a class prior joins them as it is.
config_prior=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["config"]["model"].get("initial_prior", "standard"))' "$model/config.json")
if [ "$config_prior" != class ] && [ -d "$evaluations-refit" ]; then
  for protocol in $protocols; do
    ln -sfn "../../evaluations-$budget/$protocol/$row.json" "$evaluations-refit/$protocol/$row.json"
    "$bin" ablation --partial --evaluations "$evaluations-refit/$protocol" \
      --json "$results/ablation-$budget-refit-$protocol.json" \
      --markdown "$results/table-$budget-refit-$protocol.md"
  done
fi
# A class prior is refitted after training too, and the refits evaluated beside it (results README, "Class prior refit").
if [ "$config_prior" = class ]; then
  POSEGEN_BIN="$bin" POSEGEN_SHARED="$shared" RESULTS="$results" THREADS="${THREADS:-1}" scripts/refit-prior.sh "$model"
fi
