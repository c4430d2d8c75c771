#!/usr/bin/env bash
# Installs PySPH 1.0b2 (the peer Tait is measured against) into a venv, with OpenMP.
# Usage: bench/peers/install_pysph.sh [VENV_DIR]   (default: .venv-pysph beside the repo root)
# Nothing of PySPH is committed; this only fetches it from the package index.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
venv="${1:-$root/.venv-pysph}"
python3 -m venv "$venv"
# shellcheck disable=SC1091
. "$venv/bin/activate"
pip install -q --upgrade pip wheel setuptools
# PySPH 1.0b2 builds its Cython extensions at install time and needs these first.
pip install -q "numpy<2" "Cython<3.1" mako cyarray compyle pytools beaker h5py
pip install -q --no-build-isolation pysph==1.0b2
python -c "import pysph, sys; print('pysph', pysph.__version__, 'in', sys.prefix)"
