#!/usr/bin/env bash
# The dam break (Martin & Moyce 1952, n^2 = 2) in Tait and in PySPH's own dam_break_2d.py, both
# scored by Tait's code (`tait score`: the surge front of every output state against Martin &
# Moyce's Fig. 3 up to T = 3, the max relative error), at matching particle spacings.
#
# PySPH's geometry differs from Tait's in one way that matters to this measure: its first wall
# layer sits at x = 0 and its fluid column at x = dx ... 1 + dx (so the wall face is at dx/2 and
# the column is 1 + dx wide, volume-wise). Each PySPH state is therefore scored twice:
#   - `wall_face`: x moved by -dx/2 so that the wall face is at 0, column width a = 1 + dx
#     (Martin & Moyce's Z = x/a, x from the wall the column stands against: Tait's measure);
#   - `own`: x as PySPH writes it and a = 1, what its own post-processing plots.
#
# Usage: bench/peers/dam_break.sh          (default spacings 0.05 and 0.025: 20 x 40 and 40 x 80
#                                           columns, ~5 min on one core; at 0.02, Tait's shipped
#                                           50 x 100, PySPH's time step collapsed here)
#   Environment: VENV (PySPH venv, installed if missing) [$root/.venv-pysph], TAIT (binary),
#   DXS ["0.05 0.025"], THREADS [1], OUT [$root/runs/peers], CSV [docs/benchmarks/dam_break_peers.csv]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
here="$root/bench/peers"
venv="${VENV:-$root/.venv-pysph}"
tait="${TAIT:-${CARGO_TARGET_DIR:-$root/target}/release/tait}"
read -r -a dxs <<< "${DXS:-0.05 0.025}"
threads="${THREADS:-1}"
out="${OUT:-$root/runs/peers}"
csv="${CSV:-$root/docs/benchmarks/dam_break_peers.csv}"

# shellcheck source=bench/peers/common.sh
. "$here/common.sh"
peers_setup
echo "code,dx,fluid,steps,solver_s,front_rel_max,front_points,measure" > "$csv"

for dx in "${dxs[@]}"; do
  # Tait: the shipped case with nx = 5/dx across the 5 m tank (dx = 0.02 is the shipped one).
  nx=$(awk -v d="$dx" 'BEGIN { printf "%d", 5 / d + 0.5 }')
  dir="$out/tait_dam_break_$dx"
  rm -rf "$dir"; mkdir -p "$dir"
  "$tait" cases dam_break | jq --argjson n "$nx" '.resolution.nx = $n | .output.vtk = false' > "$dir/case.json"
  "$tait" run "$dir/case.json" --out "$dir/run" --threads "$threads" > "$dir/run.log" 2>&1 \
    || { echo "tait run failed (see $dir/run.log)" >&2; exit 1; }
  s="$dir/run/summary.json"
  echo "tait,$dx,$(jq -r .particles.fluid "$s"),$(jq -r .steps "$s"),$(jq -r .wall_seconds "$s"),$(jq -r .errors.front_rel_max "$s"),9,tait" >> "$csv"

  # PySPH: dam_break_2d.py (WCSPH, Wendland quintic h = 1.3 dx, alpha = 0.1, c0 = 10 sqrt(2 g H)),
  # to t = 0.7 s, an output every ~0.01 s (its fixed step is 0.125 h / c0).
  dir="$out/pysph_dam_break_$dx"
  rm -rf "$dir"; mkdir -p "$dir"
  pfreq=$(awk -v d="$dx" 'BEGIN { dt = 0.125 * 1.3 * d / (10 * sqrt(2 * 9.81 * 2)); printf "%d", 0.01 / dt + 0.5 }')
  # A run that stops early (PySPH crashed at finer spacings here: see docs/fluid.md) is still
  # scored over the reference points its outputs cover (`front_points`), and says so.
  timeout "${PYSPH_TIMEOUT:-3600}" pysph run dam_break_2d --openmp --dx "$dx" --tf 0.7 --pfreq "$pfreq" \
    -d "$dir/out" > "$dir/run.log" 2>&1 || true
  log="$dir/out/dam_break_2d.log"
  solver=$( (grep -o 'Run took: [0-9.e+-]*' "$log" || true) | tail -n 1 | awk '{ print $3 }')
  # The outputs that load (a crash can leave the last one half written).
  mapfile -t files < <(python - "$dir/out" <<'PY'
import glob, re, sys
from pysph.solver.utils import load
fs = sorted(glob.glob(sys.argv[1] + "/dam_break_2d_*.hdf5"), key=lambda f: int(re.findall(r"_(\d+)\.hdf5$", f)[0]))
for f in fs:
    try:
        load(f)
    except Exception:
        continue
    print(f)
PY
)
  [ ${#files[@]} -gt 1 ] || { echo "PySPH dam_break_2d dx=$dx wrote no outputs (see $dir/run.log)" >&2; exit 1; }
  read -r steps last_t < <(python -c "from pysph.solver.utils import load; d = load('${files[-1]}')['solver_data']; print(d['count'], d['t'])")
  if [ -z "$solver" ]; then
    solver="stopped at t=$last_t"
    echo "PySPH dam_break_2d dx=$dx stopped at t = $last_t s (see $dir/run.log); scoring what it wrote" >&2
  fi
  python "$here/pysph_to_final_json.py" --shift-x "$(awk -v d="$dx" 'BEGIN { print -d / 2 }')" \
    --each "$dir/face" "${files[@]}"
  python "$here/pysph_to_final_json.py" --each "$dir/own" "${files[@]}"
  nf=$(jq '[.particles.kind[] | select(. == "fluid")] | length' "$dir/own/$(basename "${files[0]%.hdf5}").json")
  "$tait" cases dam_break | jq --argjson w "$(awk -v d="$dx" 'BEGIN { print 1 + d }')" \
    '.physics.fluid.fluid_region.max[0] = $w' > "$dir/case_face.json"
  "$tait" cases dam_break > "$dir/case_own.json"
  mapfile -t face < <(ls -v "$dir"/face/*.json)
  mapfile -t own < <(ls -v "$dir"/own/*.json)
  "$tait" score "$dir/case_face.json" "${face[@]}" > "$dir/score_face.json"
  "$tait" score "$dir/case_own.json" "${own[@]}" > "$dir/score_own.json"
  for m in face own; do
    sc="$dir/score_$m.json"
    echo "pysph,$dx,$nf,$steps,$solver,$(jq -r .front_rel_max "$sc"),$(jq -r .front_points "$sc"),$([ $m = face ] && echo wall_face || echo own)" >> "$csv"
  done
  echo "dx = $dx done" >&2
done
column -s, -t < "$csv"
