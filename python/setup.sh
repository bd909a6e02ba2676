#!/usr/bin/env bash
# Builds the darts Python package into its own virtual environment at python/.venv (created once)
# with the test requirements (libigl, Ray, pytest), then installs the package from the checkout
# (a wheel built by maturin from python/Cargo.toml, then installed).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements-test.txt"
# The venv's maturin builds the wheel (no second download into an isolated build environment).
# The wheel is kept in target/wheels/ so python/setup_torch.sh installs the same build into the PyTorch
# venv.
wheels="$root/target/wheels"
rm -f "$wheels"/darts-*.whl
PATH="$venv/bin:$PATH" "$venv/bin/pip" wheel --quiet --disable-pip-version-check --no-build-isolation --no-deps -w "$wheels" "$root"
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheels"/darts-*.whl
"$venv/bin/python" -c "import darts, igl, ray; print('python venv ready: darts', darts.__version__, 'libigl', igl.__version__ if hasattr(igl, '__version__') else '2.6', 'ray', ray.__version__)"
