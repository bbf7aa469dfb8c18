#!/usr/bin/env bash
# The main job: set up and build, then sample motions for a few actions from the
# bundled model (models/default) and render them into out/main-job/. Needs no
# dataset; where ../shared is present it also summarises HumanAct12.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out=out/main-job
mkdir -p "$out"
for action in walk drink boxing run eat; do
  ./build/posegen generate --action "$action" --count 4 --seed 1 --out "$out/$action.npy"
  ./build/posegen render "$out/$action.npy" --labels "$out/${action}_labels.npy" --overview --out "$out/$action.png"
  ./build/posegen render "$out/$action.npy" --labels "$out/${action}_labels.npy" --gif "$out/$action.gif"
done
data="${POSEGEN_SHARED:-../shared}/data/HumanAct12"
if [ -d "$data" ]; then
  ./build/posegen data --data "$data"
else
  echo "($data not found: skipped the dataset summary)"
fi
echo "main job done: motions, figures and GIFs in $out/"
