#!/usr/bin/env bash
# Ships the ablation's `proposed` run as the bundled default model (models/default):
# the checkpoint without optimiser state (posegen package), the ablation's evaluation
# of that same checkpoint as metrics.json, and a README written from that evaluation,
# so that the model, its figures and their provenance cannot drift apart.
#
#   scripts/package-default.sh RUNS_DIR [EVALUATION_JSON]
# EVALUATION_JSON defaults to results/humanact12/evaluations/proposed.json, as written by
# scripts/ablation-results.sh RUNS_DIR; it must be newer than the checkpoint and of its iteration.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:?runs directory (with proposed)}
evaluation=${2:-results/humanact12/evaluations/proposed.json}
bin="${POSEGEN_BIN:-./build/posegen}"
run="$runs/proposed"
out=models/default
[ -f "$run/checkpoint.pt" ] || { echo "$run/checkpoint.pt: missing" >&2; exit 1; }
[ -f "$evaluation" ] || { echo "$evaluation: missing (run scripts/ablation-results.sh $runs first)" >&2; exit 1; }
[ "$evaluation" -nt "$run/checkpoint.pt" ] || { echo "$evaluation: older than $run/checkpoint.pt; evaluate it again" >&2; exit 1; }
iterations=$(tail -1 "$run/log.csv" | cut -d, -f1)
python3 scripts/evaluation-matches.py "$evaluation" --samples 3000 --replications 20 --h0 randn --iteration "$iterations"
"$bin" package --run "$run" --out "$out"
cp "$evaluation" "$out/metrics.json.tmp" && mv "$out/metrics.json.tmp" "$out/metrics.json"
python3 - "$out/metrics.json" "$iterations" "$runs" "$evaluation" "$(date -u +%F)" > "$out/README.md.tmp" <<'EOF_PY'
import json, sys
path, iterations, runs, evaluation, day = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
result = json.load(open(path))
m = result["metrics"]
def mean(name, digits):
    return f"{m[name]['mean']:.{digits}f}"
def interval(name, digits):
    return f"{mean(name, digits)} +- {m[name]['ci95']:.{digits}f}"
interim = iterations < 20000
gcn = "fid_gcn" in m  # evaluated with the GCN recognizer too (issue #7's metric)
recognizer_option = f" \\\n        --recognizer {result['settings']['recognizer']}" if gcn else ""
gcn_figures = (f"; on the GCN recognizer's features\nfid_gcn {interval('fid_gcn', 2)}, accuracy_gcn {interval('accuracy_gcn', 3)}"
               if gcn else "")
print("# The bundled generator (`posegen generate` and `posegen render` without `--model`)\n")
if interim:
    print(f"**Interim model.** This is the `proposed` variant (initial-frame VAE + MS-GCN decoder) after\n"
          f"**{iterations} training iterations** of the ablation run, short of the 20,000 that issue #6 asks for;\n"
          "it is here so that a fresh clone can generate and render motions without the dataset, and it is\n"
          "replaced as the ablation runs go on. Expect rough motions: see the metrics below.\n")
else:
    print(f"The `proposed` variant (initial-frame VAE + MS-GCN decoder) after {iterations} training\n"
          "iterations of the ablation run.\n")
print(f"Written on {day} by `scripts/package-default.sh {runs}`, which ran\n\n"
      f"    PRESETS=\"init proposed\" scripts/train-ablation.sh {runs} {iterations} 500 1   # seed 1, batch 128\n"
      f"    posegen package --run {runs}/proposed --out models/default\n\n"
      "`checkpoint.pt` holds the model, its full config and the training set's mean bone lengths, but no\n"
      "optimiser state (it samples; it cannot be resumed). `config.json`, `log.csv` and `loss.png` are the\n"
      f"run's. `metrics.json` is `{evaluation}`, the ablation's evaluation\n"
      "of the run checkpoint this model was packaged from (the same weights), made by\n\n"
      f"    posegen evaluate --model {runs}/proposed --data ../shared/data/HumanAct12 \\\n"
      "        --classifier ../shared/models/action2motion/action_recognition_model_humanact12.tar \\\n"
      f"        --samples 3000 --replications 20 --json {evaluation}{recognizer_option}\n\n"
      f"(the standard protocol: 3000 motions, 20 replications, randn h0, the published classifier;\n"
      f"{result['seconds']:.0f} s): FID {interval('fid', 2)}, accuracy {interval('accuracy', 3)}, "
      f"diversity {interval('diversity', 2)},\nmultimodality {interval('multimodality', 2)}, "
      f"first-frame diversity D {mean('first_frame_diversity', 4)}{gcn_figures}.\n"
      "A test checks that the model loads and generates, and (with `../shared`) that 600 of its samples\n"
      "classify at this accuracy within three binomial standard deviations plus the committed interval.")
EOF_PY
mv "$out/README.md.tmp" "$out/README.md"
echo "packaged $run (iteration $iterations) into $out with $evaluation as metrics.json"
