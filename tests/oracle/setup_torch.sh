#!/usr/bin/env bash
# Creates the PyTorch oracle's own virtual environment at tests/oracle/.venv-torch (idempotent):
# kept apart from the libigl oracle's tests/oracle/.venv. If the venv already exists and its python
# runs, only `pip install -r requirements-torch.txt` is repeated (a no-op when the pins are met).
# A fresh install pulls torch's CUDA wheels too (~5 GB, ~3 min); the oracle runs on the CPU.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.venv-torch"
if ! "$venv/bin/python" -c "" 2>/dev/null; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements-torch.txt"
"$venv/bin/python" -c "import torch, numpy, safetensors; print('torch oracle venv ready: torch', torch.__version__, 'numpy', numpy.__version__, 'safetensors', safetensors.__version__)"
