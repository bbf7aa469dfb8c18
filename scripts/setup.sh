#!/usr/bin/env bash
# Installs every Debian package posegen needs and builds it into ./build.
# Safe to rerun; needs root (or sudo) for apt-get.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config libtorch-dev libopenblas0-openmp libcli11-dev
          nlohmann-json3-dev zlib1g-dev libdnnl-dev libgloo-dev libgoogle-perftools-dev libgtest-dev libbenchmark-dev libcairo2-dev libgif-dev
          pybind11-dev python3-torch python3-numpy chromium ffmpeg)
# Node.js and npm build the report's three.js bundle and run the browser tests.
command -v node > /dev/null && command -v npm > /dev/null || packages+=(nodejs npm)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# three.js for `posegen report`, pinned by web/package-lock.json, bundled by esbuild.
(cd web && npm ci --no-audit --no-fund --loglevel=error &&
  npx esbuild src/three-entry.js --bundle --minify --format=iife --global-name=THREE \
    --outfile=dist/three.iife.js --log-level=warning)

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build-configure.log 2>&1 || { cat build-configure.log; exit 1; }
rm -f build-configure.log
cmake --build build -j"$(nproc)"

# The Python module is in build/python; the set-up changes nothing outside the checkout, so a second
# checkout's build never re-points another's `import posegen`. Installing it is a step of its own
# (docs/python.md): `cmake --install build --prefix /usr/local`.
echo "python3: PYTHONPATH=$PWD/build/python python3 imports this build's posegen module"
