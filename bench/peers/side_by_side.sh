#!/usr/bin/env bash
# Tait and PySPH side by side on one machine, in one run: the lid-driven cavity (Re = 100, to
# t = 10) and the Taylor-Green vortex (Re = 100, to t = 2) at each resolution, the two codes
# alternating run by run so that a change in machine load hits both alike, both on THREADS
# threads (tait run --threads / OMP_NUM_THREADS with PySPH's --openmp). Every state is scored
# by Tait's own code (`tait score`): the cavity's final state against Ghia et al. (1982), the
# Taylor-Green outputs over time on the peak-speed decay (the max over the outputs, as a Tait
# run takes it over its snapshots, both every 0.1 s of simulated time).
#
# Usage: bench/peers/side_by_side.sh            (the full sweep: ~15 min of both cores)
#   Environment (defaults in brackets):
#     VENV         PySPH venv; installed by install_pysph.sh if missing  [$root/.venv-pysph]
#     TAIT         the tait binary                  [$CARGO_TARGET_DIR or target]/release/tait
#     SIZES        particles across the box                               ["25 50"]
#     CAVITY_T     cavity end time, s                                     [10]
#     TG_T         Taylor-Green end time, s                               [2]
#     CASES        which cases                                            ["cavity tg"]
#     TG_SCHEME    PySPH's scheme for taylor_green.py                     [edac]
#     TG_PFREQ     its output interval, steps               [4.4 n: every 0.1 s, as Tait's]
#     THREADS      threads for both codes                                 [2]
#     TARGET_ERROR the error for "time to reach"                          [0.02]
#     OUT          run folders                                            [$root/runs/peers]
#     PEERS_CSV    the table                              [$root/docs/benchmarks/peers.csv]
#   Quick check of the plumbing (seconds, figures meaningless):
#     CAVITY_T=0.2 TG_T=0.2 PEERS_CSV=/tmp/peers.csv bench/peers/side_by_side.sh
#
# Timing: `solver_s` is each code's own figure for its run (Tait: summary.json wall_seconds,
# which includes building the scene and scoring; PySPH: the "Run took" line of its log, which
# excludes its set-up and Cython compilation). `wall_s` is the whole process, start to exit
# (PySPH: Python start-up, set-up and its post-processing too). Ratios use solver_s. PySPH's
# generated code is compiled once, untimed, before the sweep (a 2-step run of each example).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
here="$root/bench/peers"
venv="${VENV:-$root/.venv-pysph}"
tait="${TAIT:-${CARGO_TARGET_DIR:-$root/target}/release/tait}"
read -r -a sizes <<< "${SIZES:-25 50}"
read -r -a cases <<< "${CASES:-cavity tg}"
cavity_t="${CAVITY_T:-10}"
tg_t="${TG_T:-2}"
tg_scheme="${TG_SCHEME:-edac}"
threads="${THREADS:-2}"
target="${TARGET_ERROR:-0.02}"
out="${OUT:-$root/runs/peers}"
csv="${PEERS_CSV:-$root/docs/benchmarks/peers.csv}"

# shellcheck source=bench/peers/common.sh
. "$here/common.sh"
peers_setup

now() { date +%s.%N; }
minus() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", a - b }'; }

# The shipped case at resolution $2 and end time $3, without VTK output.
case_json() {
  "$tait" cases "$1" | jq --argjson n "$2" --argjson t "$3" \
    '.resolution.nx = $n | .run.t_end = $t | .output.vtk = false'
}

# Particle counts of a final.json-shaped file: "fluid boundary".
counts() {
  jq -r '[(.particles.kind | map(select(. == "fluid")) | length),
          (.particles.kind | map(select(. != "fluid")) | length)] | "\(.[0]) \(.[1])"' "$1"
}

echo "code,case,n,scheme,fluid,boundary,particles,steps,t_end,wall_s,solver_s,particle_steps_per_s,ghia_u_rel_l2,ghia_v_rel_l2,peak_speed_decay_rel" > "$csv"

row() { # code case n scheme fluid boundary steps t_end wall solver score.json
  local code=$1 case=$2 n=$3 scheme=$4 nf=$5 nb=$6 steps=$7 t_end=$8 wall=$9 solver=${10} score=${11}
  local np=$((nf + nb))
  local rate
  rate=$(awk -v p="$np" -v s="$steps" -v t="$solver" 'BEGIN { if (t > 0) printf "%.6e", p * s / t; else print "nan" }')
  local eu ev etg
  eu=$(jq -r '.ghia_u_rel_l2 // "nan"' "$score")
  ev=$(jq -r '.ghia_v_rel_l2 // "nan"' "$score")
  etg=$(jq -r '.peak_speed_decay_rel // "nan"' "$score")
  echo "$code,$case,$n,$scheme,$nf,$nb,$np,$steps,$t_end,$wall,$solver,$rate,$eu,$ev,$etg" >> "$csv"
  echo "  $code $case n=$n: $np particles, $steps steps, solver $solver s (process $wall s), $rate particle-steps/s, errors $(jq -c . "$score")" >&2
}

run_tait() { # case(shipped) n t_end label scheme
  local name=$1 n=$2 t_end=$3 label=$4 scheme=$5
  local dir="$out/tait_${label}_$n"
  rm -rf "$dir"; mkdir -p "$dir"
  case_json "$name" "$n" "$t_end" > "$dir/case_in.json"
  local start end
  start=$(now)
  "$tait" run "$dir/case_in.json" --out "$dir/run" --threads "$threads" > "$dir/run.log" 2>&1 \
    || { echo "tait run failed (see $dir/run.log)" >&2; exit 1; }
  end=$(now)
  local s="$dir/run/summary.json"
  jq '.errors' "$s" > "$dir/score.json"
  row tait "$label" "$n" "$scheme" \
    "$(jq -r .particles.fluid "$s")" "$(jq -r .particles.boundary "$s")" \
    "$(jq -r .steps "$s")" "$t_end" "$(minus "$end" "$start")" "$(jq -r .wall_seconds "$s")" "$dir/score.json"
}

run_pysph() { # example n t_end label scheme-args...
  local example=$1 n=$2 t_end=$3 label=$4; shift 4
  local dir="$out/pysph_${label}_$n"
  rm -rf "$dir"; mkdir -p "$dir"
  local start end
  start=$(now)
  # Its post-processing may fail (it plots with matplotlib, not installed): the run's outputs
  # and its log are what count, so the exit status is not.
  pysph run "$example" --openmp --nx "$n" --re 100 --tf "$t_end" "$@" -d "$dir/out" > "$dir/run.log" 2>&1 || true
  end=$(now)
  local log="$dir/out/$example.log"
  local solver steps
  solver=$(grep -o 'Run took: [0-9.e+-]*' "$log" | tail -n 1 | awk '{ print $3 }')
  [ -n "$solver" ] || { echo "PySPH $example n=$n did not finish (see $dir/run.log)" >&2; exit 1; }
  steps=$(grep -o 'iteration [0-9]*' "$log" | tail -n 1 | awk '{ print $2 }')
  mapfile -t files < <(ls -v "$dir/out/${example}"_*.hdf5 "$dir/out/${example}"_*.npz 2> /dev/null)
  [ ${#files[@]} -gt 0 ] || { echo "PySPH $example n=$n wrote no outputs in $dir/out" >&2; exit 1; }
  case_json "$( [ "$label" = cavity ] && echo lid_driven_cavity || echo taylor_green )" "$n" "$t_end" > "$dir/case.json"
  if [ "$label" = cavity ]; then
    python "$here/pysph_to_final_json.py" "${files[-1]}" "$dir/final.json"
    "$tait" score "$dir/case.json" "$dir/final.json" > "$dir/score.json"
    read -r nf nb <<< "$(counts "$dir/final.json")"
  else
    python "$here/pysph_to_final_json.py" --each "$dir/states" "${files[@]}"
    mapfile -t states < <(ls -v "$dir"/states/*.json)
    "$tait" score "$dir/case.json" "${states[@]}" > "$dir/score.json"
    read -r nf nb <<< "$(counts "${states[-1]}")"
  fi
  local last_t
  last_t=$(python -c "from pysph.solver.utils import load; print(load('${files[-1]}')['solver_data']['t'])")
  awk -v a="$last_t" -v b="$t_end" 'BEGIN { exit !((a - b) ^ 2 <= (1e-6 * b) ^ 2) }' \
    || { echo "PySPH $example n=$n stopped at t = $last_t, not $t_end (see $dir/run.log)" >&2; exit 1; }
  row pysph "$label" "$n" "${scheme_name:-tvf}" "$nf" "$nb" "$steps" "$t_end" "$(minus "$end" "$start")" "$solver" "$dir/score.json"
}

# Compile PySPH's generated code once, untimed.
echo "compiling PySPH's examples (untimed)" >&2
for c in "${cases[@]}"; do
  case $c in
    cavity) pysph run cavity --openmp --nx 10 --re 100 --max-steps 2 -d "$out/warmup_cavity" > /dev/null 2>&1 || true ;;
    tg) pysph run taylor_green --openmp --nx 10 --re 100 --max-steps 2 --scheme "$tg_scheme" -d "$out/warmup_tg" > /dev/null 2>&1 || true ;;
  esac
done

for c in "${cases[@]}"; do
  for n in "${sizes[@]}"; do
    case $c in
      cavity)
        echo "cavity Re=100, $n x $n, t = $cavity_t" >&2
        run_tait lid_driven_cavity "$n" "$cavity_t" cavity tvf
        scheme_name=tvf run_pysph cavity "$n" "$cavity_t" cavity
        ;;
      tg)
        echo "Taylor-Green Re=100, $n x $n, t = $tg_t" >&2
        run_tait taylor_green "$n" "$tg_t" tg continuity-delta-shifting
        # Output every 0.1 s, as Tait's case snapshots: taylor_green.py's fixed step is
        # 0.25 h / (c0 + U) with h = 1/n, c0 = 10 U, so 0.1 s is 4.4 n steps.
        pfreq="${TG_PFREQ:-$(awk -v n="$n" 'BEGIN { printf "%d", 4.4 * n + 0.5 }')}"
        scheme_name="$tg_scheme" run_pysph taylor_green "$n" "$tg_t" tg --scheme "$tg_scheme" --pfreq "$pfreq"
        ;;
      *) echo "unknown case $c (cavity, tg)" >&2; exit 2 ;;
    esac
  done
done

echo "wrote $csv" >&2
python3 "$here/side_by_side_table.py" "$csv" "$target"
python3 "$here/plot_peers.py" "$csv" "${csv%.csv}.svg"
