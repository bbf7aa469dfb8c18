#!/usr/bin/env bash
# The training-speed ratio against the PyTorch-eager reference, the two sides drawn alike: ROUNDS rounds, each timing the
# PyTorch-eager reference (bench/reference_a2m.py, 2 threads, REFERENCE_ITERS steps, the malloc
# settings posegen_bench gives it) and then posegen's `a2m` step on the whole machine
# (`train --workers 2`, real HumanAct12 batches, 60 iterations timed over the last 40) in each
# PRECISIONS, back to back. A virtual machine's speed can drift by 10-20% within an hour (docs/performance.md,
# "Training speed"), so a ratio of one reference run and one posegen run taken minutes apart moves
# with it; within a round both sides see the same machine, and the rounds show the spread.
#
#   scripts/dev/speed-ratio.sh [OUT.md]        (an otherwise idle machine; build/ built; ../shared)
# ROUNDS (default 5), REFERENCE_ITERS (default 20), PRECISIONS (default "bf16 fp32").
set -euo pipefail
cd "$(dirname "$0")/../.."
# Written to standard output unless OUT.md is given: reopening /dev/stdout would truncate a file
# the caller appends to (scripts/dev/benchmark-table.sh does).
[ -z "${1:-}" ] || exec > "$1"
data=${POSEGEN_SHARED:-../shared}/data/HumanAct12
rounds=${ROUNDS:-5}
reference_iters=${REFERENCE_ITERS:-20}
precisions=${PRECISIONS:-bf16 fp32}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for round in $(seq 1 "$rounds"); do
  MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=2147483647 /usr/bin/python3 bench/reference_a2m.py --threads 2 \
    --iters "$reference_iters" > "$work/reference-$round.txt"
  for precision in $precisions; do
    build/posegen train --preset a2m --data "$data" --out "$work/$precision-$round" --iters 60 --log-every 20 \
      --precision "$precision" --workers 2 > /dev/null 2>&1
  done
  echo "round $round of $rounds done" >&2
done
/usr/bin/python3 - "$work" "$rounds" $precisions <<'PY'
import csv, re, statistics, sys
work, rounds, precisions = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
def reference(round_):
    return float(re.search(r"seconds_per_iteration=([0-9.]+)", open(f"{work}/reference-{round_}.txt").read()).group(1))
def posegen(precision, round_):
    # Seconds a step over iterations 21-60: each row's rate covers the 20 iterations before it.
    rows = list(csv.DictReader(open(f"{work}/{precision}-{round_}/log.csv")))[1:]
    return len(rows) / sum(float(row["iterations_per_second"]) for row in rows)
print("| round | reference, 2 threads (s) | " + " | ".join(f"`a2m` {p}, `--workers 2` (s) | ratio {p}" for p in precisions) + " |")
print("| --- | --- |" + " --- | --- |" * len(precisions))
ratios = {p: [] for p in precisions}
for round_ in range(1, rounds + 1):
    ref = reference(round_)
    cells = []
    for p in precisions:
        step = posegen(p, round_)
        ratios[p].append(ref / step)
        cells += [f"{step:.3f}", f"{ref / step:.2f}x"]
    print(f"| {round_} | {ref:.3f} | " + " | ".join(cells) + " |")
print()
for p in precisions:
    values = sorted(ratios[p])
    print(f"- {p}: median ratio {statistics.median(values):.2f}x, lowest {values[0]:.2f}x, highest {values[-1]:.2f}x, "
          f"{sum(v >= 4 for v in values)} of {rounds} rounds at 4x or more")
PY
