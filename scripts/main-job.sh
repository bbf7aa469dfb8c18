#!/usr/bin/env bash
# The main job: set up and build, then summarise the HumanAct12 data set.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
data="${POSEGEN_SHARED:-../shared}/data/HumanAct12"
./build/posegen data --data "$data"
