#!/usr/bin/env bash
# Builds the darts Python package into its own virtual environment at python/.venv (created once)
# with the test requirements (libigl, Ray, pytest), then installs the package from the checkout
# (`pip install .`, which runs maturin on python/Cargo.toml).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements-test.txt"
# The venv's maturin builds the wheel (no second download into an isolated build environment).
PATH="$venv/bin:$PATH" "$venv/bin/pip" install --quiet --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps "$root"
"$venv/bin/python" -c "import darts, igl, ray; print('python venv ready: darts', darts.__version__, 'libigl', igl.__version__ if hasattr(igl, '__version__') else '2.6', 'ray', ray.__version__)"
