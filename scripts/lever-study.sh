#!/usr/bin/env bash
# The lever study (results/humanact12/README.md, "Levers"): training runs of one budget that each
# change one lever of the shipped recipe (`proposed-plus`), landed side by side. Each run is
# packaged, its class prior refitted after training as the recipe ships (`posegen fit-prior`),
# the refitted model evaluated under `matched` and `actor` with the GCN recognizer's fid_gcn, and
# OUT_DIR/table.md written: the lever, what it changes (its config against the preset's), the
# chooser's criterion and the yardstick's figures with accuracy per action.
#
#   scripts/lever-study.sh OUT_DIR LEVER=RUN_DIR[@GUIDANCE] ...
#
# RUN_DIR@S samples that run with classifier-free guidance `--guidance S` (a run trained with
# training.condition_dropout); one run may appear in several rows, at several scales.
#
# The chooser's criterion is fid_gcn under `matched`, on posegen's own recognizer: the
# Action2Motion classifier's figures are reported, never used to choose. POSEGEN_BIN, THREADS
# (default 2) and POSEGEN_SHARED as for scripts/evaluate-protocols.sh; a model or evaluation
# already made of the same weights is kept, so an interrupted study continues.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?OUT_DIR}
shift
[ $# -gt 0 ] || { echo "scripts/lever-study.sh: give at least one LEVER=RUN_DIR" >&2; exit 1; }
shared="${POSEGEN_SHARED:-../shared}"
bin="${POSEGEN_BIN:-./build/posegen}"
# Puts the model made in NEW_DIR at DIR, unless DIR holds the same weights already: then DIR is
# left as it is, so the evaluations of DIR stay valid (scripts/evaluate-protocols.sh keeps an
# evaluation of a folder while it is newer than the folder's checkpoint).
renew() {  # NEW_DIR DIR
  if [ -f "$2/checkpoint.pt" ] && cmp -s "$1/checkpoint.pt" "$2/checkpoint.pt"; then rm -rf "$1"
  else rm -rf "$2" && mv "$1" "$2"; fi
}
rows=()
declare -A landed  # model folder -> 1 once packaged and refitted by this study
for lever in "$@"; do
  [[ $lever == *=* ]] || { echo "scripts/lever-study.sh: '$lever' is not LEVER=RUN_DIR" >&2; exit 1; }
  name=${lever%%=*} run=${lever#*=} guidance=
  if [[ $run == *@* ]]; then guidance=@${run##*@} run=${run%@*}; fi
  [ -f "$run/config.json" ] || { echo "$run: not a training run (no config.json)" >&2; exit 1; }
  python3 - "$run/config.json" <<'EOF_PY' || exit 1
import json, sys
run = json.load(open(sys.argv[1]))
if run["iteration"] != run["loop"]["iterations"]:
    sys.exit(f"{sys.argv[1]}: at iteration {run['iteration']} of {run['loop']['iterations']}, not finished")
EOF_PY
  model="$out/models/$(basename "$run")"
  if [ -n "${landed[$model]:-}" ]; then rows+=("$name=$model-refit$guidance"); continue; fi
  landed[$model]=1
  if [ ! -f "$model/checkpoint.pt" ] || [ "$run/checkpoint.pt" -nt "$model/checkpoint.pt" ]; then
    rm -rf "$model.new"
    "$bin" package --run "$run" --out "$model.new" > /dev/null
    renew "$model.new" "$model"
  fi
  if [ ! -f "$model-refit/checkpoint.pt" ] || [ "$model/checkpoint.pt" -nt "$model-refit/checkpoint.pt" ]; then
    rm -rf "$model-refit.new"
    "$bin" --threads "${THREADS:-2}" fit-prior --model "$model" --data "$shared/data/HumanAct12" --out "$model-refit.new"
    renew "$model-refit.new" "$model-refit"
  fi
  rows+=("$name=$model-refit$guidance")
done
PROTOCOLS="matched actor" THREADS=${THREADS:-2} POSEGEN_BIN="$bin" scripts/evaluate-protocols.sh "$out/evaluations" "${rows[@]}"

POSEGEN_BIN="$bin" python3 - "$out" "$@" > "$out/table.md.tmp" <<'EOF_PY'
import json, os, subprocess, sys
out, levers = sys.argv[1], [lever.split("=", 1) for lever in sys.argv[2:]]
preset = json.loads(subprocess.run([os.environ["POSEGEN_BIN"], "train", "--preset", "proposed-plus", "--print-config"],
                                   check=True, capture_output=True, text=True).stdout)

def changes(lever):
    run_dir, _, guidance = lever.partition("@")
    config = json.load(open(f"{run_dir}/config.json"))["config"]
    changed = [f"{section}.{key}={json.dumps(value)}" for section in ("model", "training")
               for key, value in sorted(config[section].items())
               if key not in ("seed", "precision", "skeleton") and preset[section].get(key) != value]
    if guidance:
        changed.append(f"--guidance {guidance}")
    return ", ".join(f"`{c}`" for c in changed) or "none: the recipe"

def evaluation(protocol, name):
    return json.load(open(f"{out}/evaluations/{protocol}/{name}.json"))

def cell(result, metric, decimals):
    m = result["metrics"][metric]
    return f"{m['mean']:.{decimals}f} ± {m['ci95']:.{decimals}f}"

first = evaluation("matched", levers[0][0])
actions = list(first["per_class"])
real = {p: evaluation(p, "real")["metrics"] for p in ("matched", "actor")}
settings = first["settings"]
print(f"# Levers at {settings['model_iteration']:,} iterations\n")
print("Each row is one training run (its seed in the `seed` column) of the shipped recipe with one lever changed, "
      "its class prior refitted after "
      f"training, scored by `posegen evaluate` ({settings['replications']} replications, mean ± 95% interval). **The chooser's "
      "criterion is `fid_gcn` under `matched`** (posegen's own GCN recognizer); FID and accuracy are the "
      "Action2Motion classifier's, reported and never used to choose. Made by `scripts/lever-study.sh`.\n")
print("| lever | seed | what it changes | fid_gcn, `matched` (chooser) | FID `matched` | FID `actor` | accuracy `matched` | "
      "accuracy `actor` | multimodality `matched` (real "
      f"{real['matched']['multimodality']['mean']:.2f}) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for name, run in levers:
    m, a = evaluation("matched", name), evaluation("actor", name)
    print(f"| {name} | {m['settings']['model_seed']} | {changes(run)} | {cell(m, 'fid_gcn', 3)} | {cell(m, 'fid', 3)} | {cell(a, 'fid', 3)} | "
          f"{cell(m, 'accuracy', 3)} | {cell(a, 'accuracy', 3)} | {cell(m, 'multimodality', 2)} |")
print("\nAccuracy per action, `matched`:\n")
print("| lever | " + " | ".join(actions) + " |")
print("| --- | " + " | ".join("---" for _ in actions) + " |")
for name, _ in levers:
    per_class = evaluation("matched", name)["per_class"]
    print(f"| {name} | " + " | ".join(f"{per_class[c]['accuracy']['mean']:.3f}" for c in actions) + " |")
EOF_PY
mv "$out/table.md.tmp" "$out/table.md"
echo "wrote $out/table.md"
