#!/usr/bin/env bash
# Installs every Debian package treerecon's build, tests and benchmarks need. Idempotent:
# packages already installed are skipped, and apt is not touched when nothing is missing.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config clang lld
  libeigen3-dev libnanoflann-dev nlohmann-json3-dev libcli11-dev libtinygltf-dev libstb-dev
  libtbb-dev libgtest-dev libgmock-dev libbenchmark-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev glslang-tools
  libembree-dev libosd-dev libqhull-dev
  libcpp-httplib-dev chromium
  munge slurmctld slurmd slurm-client
  python3-dev python3-pybind11 python3-numpy python3-pytest
)
# Blender (~300 MB) for the add-on's headless test (bindings/blender): only on request, so CI
# stays light; without it the ctest test blender_addon is skipped.
if [ "${TREERECON_WITH_BLENDER:-0}" = 1 ]; then packages+=(blender); fi

# The Khronos glTF validator (npm) for the .glb tests; optional: without node they skip.
validator_dir="$(cd "$(dirname "$0")/.." && pwd)/tools/gltf-validator"
if command -v npm >/dev/null 2>&1 && [ ! -f "$validator_dir/node_modules/gltf-validator/package.json" ]; then
  npm ci --prefix "$validator_dir" --no-audit --no-fund --loglevel=error ||
    echo "setup-deps: glTF validator not installed (npm ci failed); the validator test will skip"
fi

# three.js (embedded into `treerecon view` at build time) and playwright-core (its end-to-end
# tests drive the system chromium); without them the page says so and the e2e test skips.
viewer_dir="$(cd "$(dirname "$0")/.." && pwd)/web/viewer"
if command -v npm >/dev/null 2>&1 && [ ! -f "$viewer_dir/node_modules/three/package.json" ]; then
  npm ci --prefix "$viewer_dir" --no-audit --no-fund --loglevel=error ||
    echo "setup-deps: viewer packages not installed (npm ci failed); treerecon view will lack three.js"
fi

# laz-perf (npm, WebAssembly): the reference LAZ decoder the LAZ tests and bench compare with;
# optional: without it those tests skip.
lazperf_dir="$(cd "$(dirname "$0")/.." && pwd)/tests/lazperf"
if command -v npm >/dev/null 2>&1 && [ ! -f "$lazperf_dir/node_modules/laz-perf/package.json" ]; then
  npm ci --prefix "$lazperf_dir" --no-audit --no-fund --loglevel=error ||
    echo "setup-deps: laz-perf not installed (npm ci failed); the LAZ reference test will skip"
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-deps: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
