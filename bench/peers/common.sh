# Shared set-up of the peer scripts (sourced, not run): checks the tait binary and jq, installs
# PySPH into $venv if it is missing, activates it, pins OpenMP to $threads and creates the
# output folders. Expects $tait, $venv, $here, $threads, $out and $csv to be set.
# shellcheck shell=bash
peers_setup() {
  [ -x "$tait" ] || { echo "no tait binary at $tait: cargo build --release (or set TAIT)" >&2; exit 2; }
  command -v jq > /dev/null || { echo "needs jq" >&2; exit 2; }
  if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import pysph" 2> /dev/null; then
    echo "installing PySPH into $venv" >&2
    "$here/install_pysph.sh" "$venv"
  fi
  # shellcheck disable=SC1091
  . "$venv/bin/activate"
  export OMP_NUM_THREADS="$threads"
  mkdir -p "$out" "$(dirname "$csv")"
}
