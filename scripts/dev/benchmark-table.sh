#!/usr/bin/env bash
# The speed table of docs/performance.md in one invocation, on an otherwise idle machine:
#   - the a2m step, fp32 and bf16, against bench/reference_a2m.py (PyTorch eager) at 1 and 2 threads;
#   - train_iteration (batch 128 x 60, the same seeded 20 batches) for all four variants and
#     proposed-plus, fp32 and bf16, one process at 1 and at 2 threads;
#   - the same step in real training runs on HumanAct12, one process at 2 threads against two local
#     worker processes of one thread (train --workers 2): 60 iterations each, timed over the last 40;
#   - sampling 3000 x 60 for each variant, 2 threads.
#   scripts/dev/benchmark-table.sh [OUT.md]      (needs ../shared for the real data; build/ built)
# PRESETS (default: all five) narrows the table, e.g. PRESETS=a2m for the reference ratios alone
# in a few minutes. With a2m it ends with scripts/dev/speed-ratio.sh's interleaved rounds (ROUNDS, default 3).
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -z "${1:-}" ] || exec > "$1"  # else standard output (see scripts/dev/speed-ratio.sh)
data=${POSEGEN_SHARED:-../shared}/data/HumanAct12
work=$(mktemp -d)  # kept, with the raw benchmark output, if the table cannot be made
presets=${PRESETS:-a2m init gcn proposed proposed-plus}
# Google Benchmark's names are "train_iteration/PRESET/PRECISION/iterations:20": the slash after
# the preset keeps "proposed" from matching "proposed-plus".
alternatives=$(echo $presets | tr ' ' '|')

for threads in 1 2; do
  POSEGEN_THREADS=$threads build/bench/posegen_bench --benchmark_filter="train_iteration/($alternatives)/(fp32|bf16)/|sample_3000x60/($alternatives)/" \
    --benchmark_out="$work/bench$threads.json" --benchmark_out_format=json > "$work/bench$threads.txt"
done
for preset in $presets; do
  for precision in fp32 bf16; do
    build/posegen --threads 2 train --preset $preset --data "$data" --out "$work/$preset-$precision-threads" \
      --iters 60 --log-every 20 --precision $precision > /dev/null 2>&1
    build/posegen train --preset $preset --data "$data" --out "$work/$preset-$precision-workers" --iters 60 \
      --log-every 20 --precision $precision --workers 2 > /dev/null 2>&1
  done
done

/usr/bin/python3 - "$work" $presets <<'PY'
import csv, json, re, sys
work, presets = sys.argv[1], sys.argv[2:]
def bench(threads):
    runs = json.load(open(f"{work}/bench{threads}.json"))["benchmarks"]
    return {r["name"].split("/iterations")[0]: r["real_time"] / 1000.0 for r in runs}  # ms -> s
one, two = bench(1), bench(2)
def reference(threads):
    text = open(f"{work}/bench{threads}.txt").read()
    found = re.findall(r"(\d) threads?, (fp32|bf16)\): C\+\+ ([0-9.]+) s(?:, PyTorch eager reference ([0-9.]+) s)?", text)
    return {precision: (float(cpp), float(ref) if ref else None) for _, precision, cpp, ref in found}
def training_run(preset, precision, mode):
    # Seconds a step over iterations 21-60: each row's rate covers the 20 iterations before it.
    rows = list(csv.DictReader(open(f"{work}/{preset}-{precision}-{mode}/log.csv")))[1:]
    return len(rows) / sum(float(row["iterations_per_second"]) for row in rows)
print("| training step, batch 128 x 60 (s) | bench, 1 thread | bench, 2 threads | `train`, 2 threads | `train --workers 2` |")
print("| --- | --- | --- | --- | --- |")
for threads, name in ((1, "1 thread"), (2, "2 threads")):
    refs = reference(threads)
    ref = refs["fp32"][1]
    if ref:
        print(f"| PyTorch-eager reference `a2m` ({name}) | {ref:.3f} |  |  |  |" if threads == 1 else
              f"| PyTorch-eager reference `a2m` ({name}) |  | {ref:.3f} |  |  |")
for preset in presets:
    for precision in ("fp32", "bf16"):
        key = f"train_iteration/{preset}/{precision}"
        print(f"| `{preset}` {precision} | {one[key]:.3f} | {two[key]:.3f} | "
              f"{training_run(preset, precision, 'threads'):.3f} | {training_run(preset, precision, 'workers'):.3f} |")
print()
print("| a2m step vs the PyTorch-eager reference, same thread count | fp32 | bf16 |")
print("| --- | --- | --- |")
for threads in (1, 2):
    refs = reference(threads)
    cells = [f"{refs[p][1] / refs[p][0]:.2f}x ({refs[p][0]:.3f} vs {refs[p][1]:.3f} s)" if refs[p][1] else "n/a" for p in ("fp32", "bf16")]
    print(f"| {threads} thread{'s' if threads > 1 else ''} | " + " | ".join(cells) + " |")
if "a2m" in presets:
    # The whole machine each way: posegen's two one-thread workers (real HumanAct12 batches,
    # their sampling and logging included) against the reference's one process of 2 threads.
    refs = reference(2)
    cells = [f"{refs[p][1] / training_run('a2m', p, 'workers'):.2f}x ({training_run('a2m', p, 'workers'):.3f} vs {refs[p][1]:.3f} s)"
             if refs[p][1] else "n/a" for p in ("fp32", "bf16")]
    print("| 2 cores: `train --workers 2` against the reference at 2 threads | " + " | ".join(cells) + " |")
print()
print("| sampling 3000 x 60, 2 threads (s) | " + " | ".join(f"`{p}`" for p in presets) + " |")
print("| --- |" + " --- |" * len(presets))
print("| fp32, oneDNN | " + " | ".join(f"{two['sample_3000x60/' + p]:.2f}" for p in presets) + " |")
PY
if [[ " $presets " == *" a2m "* ]]; then
  # The ratio target again, its two sides timed back to back in rounds (scripts/dev/speed-ratio.sh):
  # the row above takes the reference and the workers minutes apart.
  { echo; echo "Interleaved rounds (scripts/dev/speed-ratio.sh):"; echo; ROUNDS=${ROUNDS:-3} scripts/dev/speed-ratio.sh; }
fi
rm -rf "$work"
