#!/usr/bin/env bash
# Runs PySPH's own examples beside Tait and scores their final states with Tait's code.
# Usage: bench/peers/run_pysph.sh [NX...]     (default: 25 50)
# Needs bench/peers/install_pysph.sh first (VENV=.venv-pysph by default) and a built tait
# (cargo build --release). Results: runs/peers/pysph_cavity_NX/{cavity.log,final.json,score.json}
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
venv="${VENV:-$root/.venv-pysph}"
tait="$root/target/release/tait"
# shellcheck disable=SC1091
. "$venv/bin/activate"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-2}"
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(25 50)
for nx in "${sizes[@]}"; do
  out="$root/runs/peers/pysph_cavity_$nx"
  rm -rf "$out"; mkdir -p "$out"
  # PySPH's transport-velocity cavity, Re = 100, to t = 10 (its default), 2 OpenMP threads.
  start=$(date +%s.%N)
  pysph run cavity --openmp --nx "$nx" --re 100 --tf 10 -d "$out" > "$out/run.log" 2>&1
  end=$(date +%s.%N)
  last=$(ls "$out"/cavity_*.hdf5 | sort | tail -n 1)
  python "$root/bench/peers/pysph_to_final_json.py" "$last" "$out/final.json"
  # Score on the same measure as Tait: the shipped cavity case at this resolution.
  sed "s/\"nx\": 50/\"nx\": $nx/" "$root/cases/lid_driven_cavity.json" > "$out/case.json"
  "$tait" score "$out/case.json" "$out/final.json" > "$out/score.json"
  steps=$(grep -o "count': [0-9]*" -m1 <(python -c "from pysph.solver.utils import load; print(load('$last')['solver_data'])") | grep -o "[0-9]*" || echo "?")
  echo "pysph cavity nx=$nx wall=$(echo "$end - $start" | bc) s steps=$steps $(tr -d '\n ' < "$out/score.json")"
done
