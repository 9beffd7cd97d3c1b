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
# puppeteer-core (drives the system Chromium; downloads no browser) for the page tests
# (tests/integration/html.rs), and three.js + esbuild, which made assets/viewer/three-msos.min.js.
npm ci --prefix scripts/viewer --no-audit --no-fund --loglevel=error
# Debian's Chromium, the real browser the pages are opened in.
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
if [[ ! -x $CHROMIUM ]]; then
  if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null 2>&1; then
    echo "test.sh: installing Debian's chromium for the page tests"
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium >/dev/null
  else
    echo "test.sh: no Chromium at $CHROMIUM; the page tests need it (sudo apt-get install chromium, or set CHROMIUM)" >&2
    exit 1
  fi
fi
export CHROMIUM
# numpy and pycocotools for scripts/convert_nocs_pkl.py's tests (real NOCS/SPD pickles hold numpy
# arrays; the RLE is checked against pycocotools) and `msos detect`'s results; trimesh, the
# external reader the output meshes must be watertight in: a project-local venv, pinned; tests/
# integration/convert_nocs.rs, detect.rs and meshes.rs fail without it. Idempotent: the stamp names the pinned set.
TEST_VENV=.venv-test
TEST_PYTHON_PACKAGES="numpy==2.4.6 pycocotools==2.0.11 trimesh==4.12.2"
if [[ "$(cat "$TEST_VENV/.msos-packages" 2>/dev/null)" != "$TEST_PYTHON_PACKAGES" ]]; then
  echo "test.sh: installing $TEST_PYTHON_PACKAGES into $TEST_VENV/"
  rm -rf "$TEST_VENV"
  python3 -m venv "$TEST_VENV"
  # shellcheck disable=SC2086
  "$TEST_VENV/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: $TEST_PYTHON_PACKAGES
  echo "$TEST_PYTHON_PACKAGES" > "$TEST_VENV/.msos-packages"
fi
cargo test --locked --all-features
# The Python package (PyO3 + maturin): wheel, fresh venv, pytest (scripts/test_python.sh).
bash scripts/test_python.sh
