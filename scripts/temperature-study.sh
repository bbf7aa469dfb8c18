#!/usr/bin/env bash
# What the sampling temperature does to the metrics (results/humanact12/README.md, "Sampling
# temperature"): evaluates each MODEL_DIR at each (per-frame, z_f) temperature pair under
# `matched`, with the published Action2Motion classifier, and tabulates the runs.
#
#   scripts/temperature-study.sh OUT_DIR MODEL_DIR:T:T_F ...
#     writes OUT_DIR/NAME-tT-iT_F.json (NAME: the model folder's name) and OUT_DIR/table.md
# (At 1.0:1.0 it is a plain `matched` comparison of models: results/humanact12/prior-fit/ is one.)
#
# REPLICATIONS (default 20), SAMPLES (3000), THREADS (0: all cores), POSEGEN_BIN, POSEGEN_SHARED.
# A file already there is kept (delete it to redo it); the table covers every JSON in OUT_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?output folder}
shift
shared="${POSEGEN_SHARED:-../shared}"
bin="${POSEGEN_BIN:-./build/posegen}"
mkdir -p "$out"
for spec in "$@"; do
  IFS=: read -r model frames initial <<< "$spec"
  [ -n "$initial" ] || { echo "scripts/temperature-study.sh: '$spec' is not MODEL_DIR:T:T_F" >&2; exit 1; }
  json="$out/$(basename "$model")-t$frames-i$initial.json"
  [ -f "$json" ] && { echo "kept $json"; continue; }
  echo "posegen evaluate --model $model --temperature $frames --initial-temperature $initial -> $json"
  "$bin" --threads "${THREADS:-0}" evaluate --model "$model" --protocol matched \
    --data "$shared/data/HumanAct12" --classifier "$shared/models/action2motion/action_recognition_model_humanact12.tar" \
    --samples "${SAMPLES:-3000}" --replications "${REPLICATIONS:-20}" \
    --temperature "$frames" --initial-temperature "$initial" --json "$json.tmp" > /dev/null
  mv "$json.tmp" "$json"
done
/usr/bin/python3 - "$out" > "$out/table.md.tmp" <<'PY'
import glob, json, os, sys
rows = []  # files from before --initial-temperature existed scaled z_f by --temperature too
for path in sorted(glob.glob(os.path.join(sys.argv[1], "*.json"))):
    result = json.load(open(path))
    settings, metrics = result["settings"], result["metrics"]
    rows.append((result["source"].split("/")[-1], settings["model_variant"], settings["temperature"],
                 settings.get("initial_temperature", settings["temperature"]), settings["replications"], metrics))
rows.sort(key=lambda row: (row[0], -row[2], -row[3]))
names = ("fid", "accuracy", "diversity", "multimodality", "first_frame_diversity")
print("| model | variant | temperature | z_f temperature | replications | FID | accuracy | diversity | multimodality (real 2.50) | first-frame D (real 0.084) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for model, variant, frames, initial, replications, metrics in rows:
    cells = [f"{metrics[n]['mean']:.{4 if n == 'first_frame_diversity' else 3}f} ± {metrics[n]['ci95']:.{4 if n == 'first_frame_diversity' else 3}f}" for n in names]
    print(f"| `{model}` | `{variant}` | {frames:g} | {initial:g} | {replications} | " + " | ".join(cells) + " |")
PY
mv "$out/table.md.tmp" "$out/table.md"
cat "$out/table.md"
