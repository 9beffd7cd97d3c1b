#!/usr/bin/env bash
# Sets up what the tests need (ONNX Runtime, project-local) and runs every test of msos.
# This is the README's test command and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --locked --all-features
