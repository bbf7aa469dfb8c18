#!/usr/bin/env bash
# The browser tests of `posegen report` (headless Chromium + playwright-core).
# Exits 77 (CTest: skipped) with a message when Chromium or web/node_modules is missing;
# scripts/setup.sh installs both, so CI runs them.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x /usr/bin/chromium ]; then echo "SKIPPED: /usr/bin/chromium not installed (scripts/setup.sh installs it)"; exit 77; fi
if [ ! -d web/node_modules/playwright-core ] || [ ! -f web/dist/three.iife.js ]; then
  echo "SKIPPED: web/ not built (scripts/setup.sh runs npm ci and esbuild there)"; exit 77
fi
export POSEGEN_BINARY="${POSEGEN_BINARY:-$PWD/build/posegen}"
exec timeout 120 node --test web/test/
