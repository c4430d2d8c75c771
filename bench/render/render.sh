#!/usr/bin/env bash
# Renders Tait results folders' last fluid snapshots to one PNG with pyvista (off-screen), in a
# venv of its own (TAIT_RENDER_VENV, default target/render-venv):
#   bash bench/render/render.sh OUT.png DIR:FIELD[:TITLE] [DIR:FIELD[:TITLE] ...]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="${TAIT_RENDER_VENV:-$here/../../target/render-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q -r "$here/requirements.txt"
fi
exec "$venv/bin/python" "$here/render.py" "$@"
