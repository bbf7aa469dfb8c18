#!/bin/bash
# CTest `install.consumer`: `cmake --install BUILD_DIR` into a scratch prefix, then a program built
# against that prefix with find_package(posegen) (tests/install/consumer) must write, bit for bit,
# what the installed CLI writes from the installed copy of the bundled model.
set -euo pipefail
build=$(cd "${1:?build folder}" && pwd)
source=$(cd "$(dirname "$0")/../.." && pwd)
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
step() {  # step NAME COMMAND...: runs it quietly, or shows its log and fails
  local log="$prefix/$1.log"
  shift
  "$@" > "$log" 2>&1 || { cat "$log"; echo "install check: '$*' failed"; exit 1; }
}
step install cmake --install "$build" --prefix "$prefix/usr"
installed="$prefix/usr"
model="$installed/share/posegen/models/default"
for file in bin/posegen lib/libposegen_core.a lib/cmake/posegen/posegenConfig.cmake include/posegen/models/sampling.h \
            share/posegen/models/default/checkpoint.pt share/posegen/models/proposed/checkpoint.pt; do
  test -e "$installed/$file" || { echo "install check: $file was not installed"; exit 1; }
done
step configure cmake -S "$source/tests/install/consumer" -B "$prefix/consumer" -DCMAKE_PREFIX_PATH="$installed" \
  -DCMAKE_BUILD_TYPE=Release
step build cmake --build "$prefix/consumer"
"$prefix/consumer/consumer" "$model" "$prefix/from_library.npy"
"$installed/bin/posegen" --threads 1 generate --model "$model" --action boxing --count 3 --frames 20 --seed 5 \
  --out "$prefix/from_cli.npy" > /dev/null
cmp "$prefix/from_library.npy" "$prefix/from_cli.npy"
# The installed Python module, where the build put one (POSEGEN_PYTHON and pybind11).
if [ -n "${POSEGEN_INSTALLED_PYTHON_DIR:-}" ]; then
  PYTHONPATH="$installed/$POSEGEN_INSTALLED_PYTHON_DIR" /usr/bin/python3 -c "
import sys, numpy as np, posegen
assert posegen.__file__.startswith('$installed/'), posegen.__file__
posegen.set_threads(1)
motions = posegen.Model('$model').generate('boxing', 3, frames=20, seed=5)
sys.exit(0 if np.array_equal(motions.reshape(3, 20, -1), np.load('$prefix/from_cli.npy')) else 'python: differs from the CLI')
"
fi
echo "install check: the installed library${POSEGEN_INSTALLED_PYTHON_DIR:+, Python module} and CLI write the same motions"
