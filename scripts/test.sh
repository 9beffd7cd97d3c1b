#!/usr/bin/env bash
# Sets up what the tests need (ONNX Runtime, project-local) and runs every test of msos.
# This is the README's test command and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# The Khronos glTF-Validator (npm) for the .glb tests, project-local and pinned by its lock file.
if ! command -v npm >/dev/null 2>&1; then
  echo "test.sh: npm not found; the .glb validation tests need Node.js and npm (apt-get install nodejs npm)" >&2
  exit 1
fi
npm ci --prefix scripts/gltf-validator --no-audit --no-fund --loglevel=error
cargo test --locked --all-features
