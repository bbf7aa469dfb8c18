#!/usr/bin/env bash
# Leave-two-subjects-out cross-validation of the recognizer recipe: six folds (P01,P02 ... P11,P12),
# each trained from scratch on the other ten subjects and scored on its own two, so that every
# HumanAct12 clip is held out exactly once. Writes OUT/P01-P02/heldout.json (and the run) per fold,
# then OUT/crossval.json: each fold's held-out accuracy and the accuracy pooled over all clips.
# A fold that already has its heldout.json is kept, so an interrupted run continues.
#
#   scripts/recognizer-folds.sh OUT [ITERATIONS] [more train-recognizer options]
# POSEGEN_BIN overrides the binary; THREADS sets its thread count (default 1).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?output directory}
iterations=${2:-1500}
shift $(( $# >= 2 ? 2 : 1 ))
data="${POSEGEN_SHARED:-../shared}/data/HumanAct12"
mkdir -p "$out"
for fold in P01,P02 P03,P04 P05,P06 P07,P08 P09,P10 P11,P12; do
  run="$out/${fold/,/-}"
  [ -f "$run/heldout.json" ] && continue
  resume=""
  [ -f "$run/checkpoint.pt" ] && resume="--resume"
  "${POSEGEN_BIN:-./build/posegen}" --threads "${THREADS:-1}" train-recognizer --data "$data" --out "$run" \
    --holdout-subjects "$fold" --iters "$iterations" --checkpoint-every 250 $resume "$@"
done
python3 - "$out" "$iterations" "$*" <<'PY'
import json, os, sys
out, iterations, options = sys.argv[1], int(sys.argv[2]), sys.argv[3]
folds, correct, clips = [], 0.0, 0
for name in sorted(os.listdir(out)):
    path = os.path.join(out, name, "heldout.json")
    if not os.path.isfile(path):
        continue
    scores = json.load(open(path))
    if scores["iterations"] != iterations:
        sys.exit(f"{path}: scored at iteration {scores['iterations']}, not {iterations}")
    folds.append({"heldout_subjects": scores["heldout_subjects"], "heldout_clips": scores["heldout_clips"],
                  "heldout_accuracy": scores["heldout_accuracy"]})
    correct += scores["heldout_accuracy"] * scores["heldout_clips"]
    clips += scores["heldout_clips"]
summary = {"iterations": iterations, "extra_options": options, "folds": folds,
           "pooled_heldout_accuracy": correct / clips, "clips": clips,
           "mean_fold_accuracy": sum(f["heldout_accuracy"] for f in folds) / len(folds),
           "protocol": "leave two subjects out; a clip's label is the argmax of the mean logits of its 60-frame crops"}
tmp = os.path.join(out, "crossval.json.tmp")
with open(tmp, "w") as f:
    json.dump(summary, f, indent=2)
    f.write("\n")
os.replace(tmp, os.path.join(out, "crossval.json"))
for fold in folds:
    print(f"{'+'.join(fold['heldout_subjects'])}: {fold['heldout_accuracy']:.3f} on {fold['heldout_clips']} clips")
print(f"pooled over {clips} clips: {summary['pooled_heldout_accuracy']:.3f}; mean of folds {summary['mean_fold_accuracy']:.3f}")
PY
