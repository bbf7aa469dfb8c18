#!/usr/bin/env bash
# Ships a trained generator as a bundled model folder (models/default, models/proposed): the
# checkpoint without optimiser state (posegen package), its evaluations under the fair protocols
# and a README written from them, so that a model, its numbers and their provenance cannot drift
# apart.
#
#   scripts/ship-model.sh SOURCE OUT_DIR ROW [EVALUATIONS_DIR]
# SOURCE: a training run or an already packaged model (packaging one again gives the same bytes).
# ROW: its row name in EVALUATIONS_DIR/PROTOCOL/ROW.json (default folder results/humanact12/evaluations);
# an evaluation there of the same weights is kept, otherwise scripts/evaluate-protocols.sh makes it.
# PROTOCOLS (default "matched actor") picks what ships: metrics.json is matched, metrics-PROTOCOL.json
# the others. WHY, if set, is a Markdown paragraph for the README saying why this model ships here;
# unset, the paragraph of the README already in OUT_DIR is kept.
set -euo pipefail
cd "$(dirname "$0")/.."
source_dir=${1:?SOURCE (a run or a packaged model)}
out=${2:?OUT_DIR (e.g. models/default)}
row=${3:?ROW (its name in the evaluations folder)}
default_evaluations=results/humanact12/evaluations
evaluations=${4:-$default_evaluations}
protocols=${PROTOCOLS:-matched actor}
bin="${POSEGEN_BIN:-./build/posegen}"
[ "$(realpath -m "$source_dir")" = "$(realpath -m "$out")" ] || "$bin" package --run "$source_dir" --out "$out"
PROTOCOLS="$protocols" scripts/evaluate-protocols.sh "$evaluations" "$row=$out"
rm -f "$out"/metrics*.json  # a model shipped here before may have had other protocols
iterations=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["iteration"])' "$out/config.json")
shipped=()
for protocol in $protocols; do
  evaluation="$evaluations/$protocol/$row.json"
  python3 scripts/evaluation-matches.py "$evaluation" --protocol "$protocol" --samples "${SAMPLES:-3000}" \
    --replications "${REPLICATIONS:-20}" --h0 randn --iteration "$iterations" --guidance-of-model "$out"
  target="$out/metrics-$protocol.json"; [ "$protocol" = matched ] && target="$out/metrics.json"
  cp "$evaluation" "$target.tmp" && mv "$target.tmp" "$target"
  shipped+=("$protocol=$(basename "$target")")
done
POSEGEN_BIN="$bin" DEFAULT_EVALUATIONS="$default_evaluations" python3 - "$out" "$source_dir" "$row" "$evaluations" "$(date -u +%F)" "${WHY:-}" "${shipped[@]}" \
  > "$out/README.md.tmp" <<'EOF_PY'
import json, os, subprocess, sys
out, source, row, evaluations, day, why = sys.argv[1:7]
files = dict(item.split("=", 1) for item in sys.argv[7:])
checkpoint = json.load(open(f"{out}/config.json"))
config, iterations = checkpoint["config"], checkpoint["iteration"]
variant, training = config["model"]["variant"], config["training"]
what = {
    "a2m": "Action2Motion's model (GRU prior, posterior and decoder, the Lie pose head; no initial-frame VAE)",
    "init": "the paper's change (1) alone: the initial-frame VAE on Action2Motion's GRU decoder",
    "gcn": "the paper's change (2) alone: the MS-GCN decoder, no initial-frame VAE",
    "proposed": "the paper's model: (1) the initial-frame VAE and (2) the MS-GCN decoder",
    "proposed-plus": "this project's extension of the paper's model: `proposed` with a class-conditional prior for z_f",
}.get(variant, f"the `{variant}` variant")
results = {p: json.load(open(f"{out}/{f}")) for p, f in files.items()}
def cell(m, name, digits):
    return f"{m[name]['mean']:.{digits}f} ± {m[name]['ci95']:.{digits}f}" if name in m else "-"
print(f"# `{out}`: {what}\n")
if not why and os.path.exists(f"{out}/README.md"):  # reshipping keeps the folder's paragraph
    kept = open(f"{out}/README.md").read().split("\n\n")[1:]
    why = "\n\n".join(kept[:next((i for i, p in enumerate(kept) if p.startswith("Trained ")), 0)])
if why:
    print(why.strip() + "\n")
# A variant made with --set model.variant=NAME has no preset of its name: the "config" object of its
# config.json, saved as a file, is the recipe.
preset = os.path.exists(f"configs/{variant}.json")
# A model whose class prior was refitted after training (posegen fit-prior) says so, with the line.
fit = checkpoint["config"].get("initial_prior_fit")
refit = ""
if fit:
    chosen = "chosen by the lowest KL bound on held-out clips" if fit.get("held_out_kl_bound") else "as asked"
    refit = (f" then its class prior p(z_f | c) was refitted to E_f's posteriors on the training crops, a mixture of "
             f"{fit['components']} Gaussians per action ({chosen}), by\n\n"
             f"    posegen fit-prior --model {fit['from']} --data ../shared/data/HumanAct12 "
             f"--components {0 if fit.get('held_out_kl_bound') else fit['components']} --out {source}\n\n"
             "(weights unchanged, only the prior replaced; results README, \"Class prior refit\"),")
# A scale that `posegen package --guidance` made the model's default is part of what ships.
guidance = checkpoint["config"].get("sampling", {}).get("guidance", 1.0)
guided = (f" packaged to sample with classifier-free guidance at scale {guidance:g} by default (`posegen package "
          f"--guidance {guidance:g}`; `--guidance 1` samples it unguided),") if guidance != 1.0 else ""
recipe = f"--preset {variant}" if preset else "--config RECIPE.json"
def resolved_training(*source, stdin=None):  # posegen train's resolved training config
    printed = subprocess.run([os.environ["POSEGEN_BIN"], "train", *source, "--print-config"], input=stdin,
                             check=True, capture_output=True, text=True).stdout
    return json.loads(printed)["training"]
if preset:
    # The line names each --set the run made beyond its preset (a key the preset has changed since,
    # too). A key the run's config lacks predates it and took the default.
    preset_training = resolved_training("--preset", variant)
    run_training = {**resolved_training("--config", "/dev/stdin", stdin='{"training": {}}'), **training}
    for key, value in sorted(run_training.items()):  # seed and precision have their own flags below
        if key not in ("seed", "precision") and preset_training.get(key) != value:
            recipe += f" --set training.{key}={json.dumps(value)}"
print(f"Trained {iterations} iterations with the `{variant}` {'preset' if preset else 'config'} (seed {training['seed']}, batch "
      f"{training['batch_size']}, {training.get('precision', 'fp32')}, {training['frames']}-frame crops of HumanAct12), as\n\n"
      f"    posegen train {recipe} --data ../shared/data/HumanAct12 --out RUN --iters {iterations} "
      f"--seed {training['seed']} --precision {training.get('precision', 'fp32')}\n\n"
      + ("does (`scripts/reproduce-ablation.sh` runs that line, resuming from checkpoints)," if preset else
         "does, with RECIPE.json the `config` object of `config.json` here,") + refit + guided +
      " and shipped by\n\n"
      f"    scripts/ship-model.sh {source} {out} {row}"
      + ("" if evaluations == os.environ["DEFAULT_EVALUATIONS"] else f" {evaluations}") + "\n\n"
      "`checkpoint.pt` holds the model, its full config and the training set's mean bone lengths, but no\n"
      "optimiser state (it samples; it cannot be resumed). `config.json`, `log.csv` and `loss.png` are the\n"
      f"run's. Use it with `--model {out}` (`posegen generate`, `render`, `evaluate`) or `posegen.Model(\"{out}\")`.\n")
print(f"## How it scores (written on {day} by `scripts/ship-model.sh`)\n")
settings = next(iter(results.values()))["settings"]
recognizer, replications = settings.get("recognizer"), settings["replications"]
print(f"The published Action2Motion classifier with randn h0, {replications} replications, mean ± 95% interval;\n"
      + (f"`fid_gcn` from the GCN recognizer `{recognizer}`.\n" if recognizer else "no `fid_gcn`.\n"))
print("| protocol | file | scored per replication | FID | accuracy | diversity | multimodality | first-frame D | fid_gcn |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for protocol, result in results.items():
    m, s = result["metrics"], result["settings"]
    print(f"| `{protocol}` | `{files[protocol]}` | {s['samples']} | {cell(m, 'fid', 3)} | {cell(m, 'accuracy', 3)} | "
          f"{cell(m, 'diversity', 3)} | {cell(m, 'multimodality', 3)} | {cell(m, 'first_frame_diversity', 4)} | "
          f"{cell(m, 'fid_gcn', 3)} |")
real = {p: json.load(open(f"{evaluations}/{p}/real.json"))["metrics"]["fid"]["mean"] for p in files}
print("\n`matched` (the default) gives every generated motion the label and body of one real crop, so both sets\n"
      "share HumanAct12's class mix; `actor` is ACTOR's protocol (every clip once, a 60-frame window).\n"
      "Real vs real scores FID " + " and ".join(f"{fid:.3f} (`{p}`)" for p, fid in real.items()) + ".\n\n"
      "Each file was made, or kept as already made of the same weights under the same protocol, by\n\n"
      f"    scripts/evaluate-protocols.sh {evaluations} {row}={out}\n")
EOF_PY
mv "$out/README.md.tmp" "$out/README.md"
echo "shipped $out (iteration $iterations): ${shipped[*]}"
