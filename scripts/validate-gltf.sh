#!/usr/bin/env bash
# Runs the Khronos glTF validator on each FILE (.glb or .gltf); exits non-zero if any has an
# error. The validator is the npm package pinned in tools/gltf-validator/package-lock.json,
# installed there on first use (`npm ci`, needs the npm registry once; node_modules is
# git-ignored). Usage: scripts/validate-gltf.sh FILE.glb...
set -euo pipefail
tool_dir="$(cd "$(dirname "$0")/../tools/gltf-validator" && pwd)"
if [ $# -eq 0 ]; then
  echo "usage: $0 FILE.glb..." >&2
  exit 2
fi
command -v node >/dev/null || { echo "validate-gltf: node is not installed (apt-get install nodejs npm)" >&2; exit 2; }
if [ ! -f "$tool_dir/node_modules/gltf-validator/package.json" ]; then
  command -v npm >/dev/null || { echo "validate-gltf: npm is not installed (apt-get install npm)" >&2; exit 2; }
  echo "validate-gltf: installing the glTF validator into $tool_dir/node_modules" >&2
  npm ci --prefix "$tool_dir" --no-audit --no-fund --loglevel=error >&2
fi
exec node "$tool_dir/validate.js" "$@"
