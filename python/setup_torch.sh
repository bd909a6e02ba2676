#!/usr/bin/env bash
# Installs the wheel python/setup.sh built (target/wheels/) into the PyTorch venv of the network
# oracle (tests/oracle/.venv-torch, made by tests/oracle/setup_torch.sh), with the package's own
# dependencies and pytest, so `darts.torch` is tested against the PyTorch the oracles use.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
venv="$root/tests/oracle/.venv-torch"
wheel=$(ls "$root"/target/wheels/darts-*.whl 2>/dev/null | head -n 1)
if [ -z "$wheel" ]; then
  echo "no darts wheel in target/wheels: run python/setup.sh first" >&2
  exit 1
fi
if ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
  echo "no PyTorch venv at $venv: run tests/oracle/setup_torch.sh first" >&2
  exit 1
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check scipy==1.17.1 pytest==9.2.0
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheel"
"$venv/bin/python" -c "import darts.torch, torch; print('torch venv has darts', darts.__version__, 'torch', torch.__version__)"
