#!/usr/bin/env bash
# Creates the oracle's own virtual environment at tests/oracle/.venv (idempotent).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [ ! -x "$here/.venv/bin/python" ]; then
  python3 -m venv "$here/.venv"
fi
"$here/.venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
"$here/.venv/bin/python" -c "import igl, numpy, scipy; print('oracle venv ready: numpy', numpy.__version__, 'scipy', scipy.__version__)"
