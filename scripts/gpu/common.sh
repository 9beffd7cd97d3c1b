# Sourced by the GPU training scripts (scripts/gpu/*.sh): the checks every one of them makes
# before spending minutes on data, so that a missing piece is named at once.
#   needs: $script (the script's name, for messages), $work, and $modules (the Python modules
#   its training imports, e.g. "torch, numpy, safetensors"); sets $out (OUT, the folder that comes
#   back), $device (DEVICE, default cuda), $msos (the carried release binary), $python (PYTHON).
out=${OUT:?set OUT to the folder that comes back}
device=${DEVICE:-cuda}
msos=target/release/msos
python=${PYTHON:-python3}
mkdir -p "$out" "$work"
[[ -x $msos ]] || { echo "$script: no $msos (build it here and carry it)" >&2; exit 1; }
[[ -d work/photos ]] || { echo "$script: no work/photos (carry the photo bank)" >&2; exit 1; }
$python -c "import $modules; import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available())" \
  || { echo "$script: the Python above lacks a package train.py needs" >&2; exit 1; }
start=$(date +%s)
