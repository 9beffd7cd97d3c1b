#!/usr/bin/env bash
# Sets up what msos needs at run time, into this checkout only (nothing system-wide):
#   .ort/      the ONNX Runtime shared library from the PyPI `onnxruntime` wheel (pinned version).
#   --gpu:     .ort-gpu/ instead, from the `onnxruntime-gpu` wheel (same version, ~250 MB): the
#              build with the CUDA execution provider, which `--device cuda[:N]` looks for first.
#              It needs the NVIDIA driver and the CUDA and cuDNN libraries that build was made for
#              on the library path (msos names a missing one); they are not installed here.
# Idempotent: a second run does nothing. Needs python3 with pip and access to PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."

ORT_VERSION=1.32.0
PACKAGE=onnxruntime
ORT_DIR=.ort
case "${1:-}" in
  "") ;;
  --gpu) PACKAGE=onnxruntime-gpu ORT_DIR=.ort-gpu ;;
  *) echo "usage: bash scripts/setup.sh [--gpu]" >&2; exit 2 ;;
esac
lib="$ORT_DIR/onnxruntime/capi/libonnxruntime.so.$ORT_VERSION"

if [[ -f "$lib" ]]; then
  echo "setup: ONNX Runtime $ORT_VERSION ($PACKAGE) already installed at $lib"
  exit 0
fi

if ! command -v python3 >/dev/null 2>&1; then
  echo "setup: python3 not found. Install Python 3 with pip, or download the onnxruntime==$ORT_VERSION" >&2
  echo "       wheel elsewhere and set ORT_DYLIB_PATH to its onnxruntime/capi/libonnxruntime.so.$ORT_VERSION" >&2
  exit 1
fi
if ! python3 -m pip --version >/dev/null 2>&1; then
  echo "setup: python3 has no pip (try: apt-get install python3-pip), or set ORT_DYLIB_PATH by hand" >&2
  exit 1
fi

echo "setup: installing $PACKAGE==$ORT_VERSION (library only) into $ORT_DIR/"
rm -rf "$ORT_DIR.partial"
# --no-deps: only the shared library is needed, not numpy & co. Installed into a temporary folder
# first so an interrupted install never looks complete.
python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore --no-deps --no-compile \
  --target "$ORT_DIR.partial" "$PACKAGE==$ORT_VERSION"
if [[ ! -f "$ORT_DIR.partial/onnxruntime/capi/libonnxruntime.so.$ORT_VERSION" ]]; then
  echo "setup: the wheel did not contain onnxruntime/capi/libonnxruntime.so.$ORT_VERSION (unsupported platform?)" >&2
  exit 1
fi
if [[ $PACKAGE == onnxruntime-gpu && ! -f "$ORT_DIR.partial/onnxruntime/capi/libonnxruntime_providers_cuda.so" ]]; then
  echo "setup: the onnxruntime-gpu wheel has no libonnxruntime_providers_cuda.so" >&2
  exit 1
fi
rm -rf "$ORT_DIR"
mv "$ORT_DIR.partial" "$ORT_DIR"
echo "setup: ONNX Runtime installed at $lib"
