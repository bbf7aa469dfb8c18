#!/usr/bin/env bash
# Evaluates the four ablation runs and the real-vs-real row with the standard
# protocol (3000 motions, 20 replications, randn h0, the published classifier,
# plus the GCN recognizer's fid_gcn unless RECOGNIZER is empty), renders the paper-style figures for "eat"
# and "run" from proposed and a2m, copies each run's log, loss curve and config,
# and writes ablation-PROTOCOL.json and table-PROTOCOL.md (posegen ablation) from the per-row evaluation
# files, and a report of how they were made, ablation-PROTOCOL.md. It never touches OUT_DIR/README.md,
# which is written by hand from these files.
#
#   scripts/ablation-results.sh RUNS_DIR [OUT_DIR]   (default OUT_DIR: results/humanact12)
# PROTOCOL picks the evaluation protocol (matched, the default; actor; a2m-uniform): evaluations go
# to OUT_DIR/evaluations/PROTOCOL/, the tables to OUT_DIR/ablation-PROTOCOL.json and table-PROTOCOL.md.
# SAMPLES and REPLICATIONS override the protocol (for a quick check of the script only).
# THREADS sets posegen's thread count (default: all cores).
# EVALUATIONS_ONLY="a2m gcn" evaluates just those rows (and real) and stops, for runs that finish early.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:?runs directory (with a2m, init, gcn, proposed)}
out=${2:-results/humanact12}
shared="${POSEGEN_SHARED:-../shared}"
bin="${POSEGEN_BIN:-./build/posegen}"
threads=(--threads "${THREADS:-0}")   # 0: all cores
protocol_name=${PROTOCOL:-matched}
evaluations="$out/evaluations/$protocol_name"
protocol=(--protocol "$protocol_name" --data "$shared/data/HumanAct12"
          --classifier "$shared/models/action2motion/action_recognition_model_humanact12.tar"
          --samples "${SAMPLES:-3000}" --replications "${REPLICATIONS:-20}")
# fid_gcn from the GCN recognizer (issue #7) roughly doubles a row's time at the full protocol
# (the real row: 8.4 min wall, 4.1 min CPU, on one contended thread in session 6; it had not finished
# after 12 minutes before posegen kept its freed memory); RECOGNIZER= (empty) leaves it out.
recognizer=${RECOGNIZER-models/recognizer/humanact12_coarse_all_subjects}
[ -z "$recognizer" ] || protocol+=(--recognizer "$recognizer")
mkdir -p "$evaluations" "$out/figures" "$out/runs"
variants=(${EVALUATIONS_ONLY:-a2m init gcn proposed})
iterations=""
for variant in "${variants[@]}"; do
  [ -f "$runs/$variant/checkpoint.pt" ] || { echo "$runs/$variant/checkpoint.pt: missing" >&2; exit 1; }
  last=$(tail -1 "$runs/$variant/log.csv" | cut -d, -f1)
  echo "$variant: last log row at iteration $last"
  [ -z "$iterations" ] || [ "$iterations" = "$last" ] || { echo "$runs: the runs have unequal budgets ($iterations, $last); finish the chunk first" >&2; exit 1; }
  iterations=$last
done
# An evaluation newer than its checkpoint and made with this protocol (samples, replications,
# randn h0, fid_gcn or not) is kept, so that runs that finish early can be evaluated while the others train
# (REEVALUATE=1 redoes them all).
same_protocol() {
  python3 scripts/evaluation-matches.py "$1" --protocol "$protocol_name" --samples "${SAMPLES:-3000}" --replications "${REPLICATIONS:-20}" \
    --fid-gcn "$([ -n "$recognizer" ] && echo yes || echo no)"
}
fresh() {
  [ -z "${REEVALUATE:-}" ] && [ -f "$1" ] && { [ -z "${2:-}" ] || [ "$1" -nt "$2" ]; } && same_protocol "$1"
}
fresh "$evaluations/real.json" || "$bin" "${threads[@]}" evaluate --real "${protocol[@]}" --json "$evaluations/real.json"
for variant in "${variants[@]}"; do
  fresh "$evaluations/$variant.json" "$runs/$variant/checkpoint.pt" ||
    "$bin" "${threads[@]}" evaluate --model "$runs/$variant" "${protocol[@]}" --json "$evaluations/$variant.json"
  mkdir -p "$out/runs/$variant"
  cp "$runs/$variant/log.csv" "$runs/$variant/loss.png" "$runs/$variant/config.json" "$out/runs/$variant/"
done
[ -z "${EVALUATIONS_ONLY:-}" ] || { echo "evaluated ${variants[*]} into $evaluations"; exit 0; }
# Each budget's evaluations are kept (history/PROTOCOL/ITERATIONS/), so the report can show how the
# variants move as training goes on; a rerun at the same budget replaces that budget's copy.
mkdir -p "$out/history/$protocol_name/$iterations"
for variant in "${variants[@]}"; do cp "$evaluations/$variant.json" "$out/history/$protocol_name/$iterations/"; done
for variant in proposed a2m; do
  for action in eat run; do
    "$bin" "${threads[@]}" render --model "$runs/$variant" --action "$action" --count 3 --seed 1 --every 6 --overview \
      --out "$out/figures/${action}_${variant}.png"
  done
done
# The table, the published rows and a verdict on each of the paper's claims, from the files above.
"$bin" ablation --evaluations "$evaluations" --json "$out/ablation-$protocol_name.json" --markdown "$out/table-$protocol_name.md"
# The report: how every number was made, the table with its verdicts, and the figures.
{
  cat <<EOF_README
# HumanAct12 ablation: Action2Motion, (1) initial frame, (2) GCN decoder, (1)+(2)

Written by \`scripts/ablation-results.sh $runs\` on $(date -u +%F) at commit $(git rev-parse --short HEAD)
(each checkpoint's iterations are in the table).
$([ "$iterations" -lt 20000 ] && printf '\n**Interim: %s iterations per variant, below the 20,000 that issue #6 asks for.** The\nnumbers are real measurements of these checkpoints, not the final ablation.\n' "$iterations")

The runs were trained by

    scripts/train-ablation.sh $runs $iterations   (or one preset at a time: PRESETS=gcn ...)

(seed 1, batch 128, 12 coarse classes, 60-frame crops; see \`runs/*/config.json\`). Every row below
was evaluated by

    posegen evaluate --real ${protocol[*]} --json evaluations/$protocol_name/real.json
    posegen evaluate --model $runs/VARIANT ${protocol[*]} --json evaluations/$protocol_name/VARIANT.json

(the published Action2Motion classifier with randn h0$([ -n "$recognizer" ] && printf '; `fid_gcn` and `accuracy_gcn` come from\nthe GCN recognizer in `%s`)' "$recognizer" || printf '; run without the GCN recognizer\n(`RECOGNIZER=` empty), so no `fid_gcn`)'), and tabulated by

    posegen ablation --evaluations evaluations/$protocol_name --json ablation-$protocol_name.json --markdown table-$protocol_name.md

EOF_README
  cat "$out/table-$protocol_name.md"
  echo
  echo "## Figures (3 samples each, every 6th frame)"
  echo
  for variant in proposed a2m; do
    for action in eat run; do echo "- $action, $variant: ![$action $variant](figures/${action}_${variant}.png)"; done
  done
  echo
  echo "## Over training (FID and first-frame D at each budget evaluated, same protocol)"
  echo
  echo "From \`history/$protocol_name/ITERATIONS/VARIANT.json\`, the evaluations this script kept at each budget."
  echo
  python3 - "$out/history/$protocol_name" <<'EOF_PY'
import json, os, sys
history = sys.argv[1]
budgets = sorted((d for d in os.listdir(history) if d.isdigit()), key=int)
variants = ["a2m", "init", "gcn", "proposed"]
print("| iterations | " + " | ".join(f"{v} FID" for v in variants) + " | " + " | ".join(f"{v} D" for v in variants) + " |")
print("| --- " * (1 + 2 * len(variants)) + "|")
for budget in budgets:
    fids, ds = [], []
    for variant in variants:
        path = os.path.join(history, budget, variant + ".json")
        if not os.path.exists(path):
            fids.append("-"); ds.append("-"); continue
        metrics = json.load(open(path))["metrics"]
        fids.append(f"{metrics['fid']['mean']:.3f} ± {metrics['fid']['ci95']:.3f}")
        ds.append(f"{metrics['first_frame_diversity']['mean']:.4f}")
    print(f"| {budget} | " + " | ".join(fids) + " | " + " | ".join(ds) + " |")
EOF_PY
  echo
  echo "Training logs and loss curves: \`runs/VARIANT/log.csv\`, \`runs/VARIANT/loss.png\`."
} > "$out/ablation-$protocol_name.md.tmp" && mv "$out/ablation-$protocol_name.md.tmp" "$out/ablation-$protocol_name.md"
echo "wrote $out/ablation-$protocol_name.md, $out/ablation-$protocol_name.json, $out/table-$protocol_name.md, $evaluations/, $out/figures/ and $out/runs/"
