#!/usr/bin/env bash
# The Python package's tests (issue 17): builds the wheel with maturin, offline (the crates are
# fetched first, from the lock file), installs it into a fresh venv with the pinned test
# packages, and runs python/tests with pytest against the CLI built from the same tree; then the
# example script. Called by scripts/test.sh (the README's test command); runs on its own too.
# Needs python3 (>= 3.9) with venv and pip, and PyPI for the pinned packages.
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD_VENV=${BUILD_VENV:-.venv-test}
MATURIN=maturin==1.16.0
# What the installed package needs, plus the tests' independent readers (Pillow for PNGs,
# trimesh for .glb and meshes) and pytest. numpy and onnxruntime are the package's own
# dependencies, pinned here to the versions msos is tested with.
RUN_PACKAGES="numpy==2.4.6 onnxruntime==1.32.0 pytest==9.2.0 trimesh==4.12.2 pillow==13.0.0"

if [[ ! -x $BUILD_VENV/bin/maturin ]] || [[ $("$BUILD_VENV/bin/maturin" --version) != "maturin ${MATURIN#maturin==}" ]]; then
  [[ -x $BUILD_VENV/bin/python ]] || python3 -m venv "$BUILD_VENV"
  "$BUILD_VENV/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: "$MATURIN"
fi

cargo fetch --locked
rm -rf target/python-wheel
"$BUILD_VENV/bin/maturin" build --release --locked --offline --quiet --out target/python-wheel
wheel=$(ls target/python-wheel/msos-*.whl)
# The CLI the tests compare against, from the same tree: the debug build `cargo test` made
# (same numbers as a release build: Rust does not reorder float arithmetic; a release build would
# recompile the library, whose dependencies the wheel's build resolves with other features).
cargo build --locked --offline --bin msos

venv=target/python-test-venv
rm -rf "$venv"
python3 -m venv "$venv"
# shellcheck disable=SC2086
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: "$wheel" $RUN_PACKAGES
# The tests must import the installed package, not the source folder python/msos.
"$venv/bin/python" -c 'import msos, sys; f = msos._msos.__file__; sys.exit(0 if "site-packages" in f else f"msos imported from {f}")'
MSOS_BIN=target/debug/msos "$venv/bin/python" -m pytest -q -p no:cacheprovider python/tests
# From another folder, so the installed package (not python/msos) is what runs.
(cd "$venv" && bin/python "$OLDPWD/examples/python/predict_example.py" >/dev/null)
echo "test_python.sh: the wheel $wheel passed python/tests and examples/python/predict_example.py"
