#!/usr/bin/env bash
# The test command: set up and build, then run the whole suite through CTest.
# Tests that need ../shared (or $POSEGEN_SHARED) say so and skip when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cd build
ctest --output-on-failure -j"$(nproc)" --timeout 900
