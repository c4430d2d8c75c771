#!/usr/bin/env bash
# Tait and DualSPHysics' CPU solver side by side on one machine, alternating run by run so that a
# change in machine load hits both alike: the 3D dam break against an obstacle (DualSPHysics'
# CaseDambreak, Tait's replica cases/bench_dam_break_3d.json) and optionally the 2D one
# (CaseDambreakVal2D, cases/bench_dam_break.json), both on THREADS threads, both to the same
# simulated time, no output files written by Tait but the summary (VTK off).
#
# DualSPHysics is not built or shipped by this repository: build it outside the checkout as
# ../shared/reference/peers.md says, generate the case with its GenCase, and point this script at
# both (the folder holding CaseDambreak.xml / .bi4 as GenCase wrote them).
#
# Usage: DSPH=/path/DualSPHysics5.4CPU_linux64 DSPH_CASES=/path/run/case \
#          bench/peers/dualsphysics_side_by_side.sh
#   Environment (defaults in brackets):
#     TAIT       the tait binary                       [$CARGO_TARGET_DIR or target]/release/tait
#     CASES      "3d", "2d" or both                                                    ["3d"]
#     REPEAT     alternating pairs of runs per case                                       [3]
#     THREADS    threads for both codes                                                   [2]
#     T3D / T2D  simulated time, s                                             [0.02 / 0.05]
#     OUT        run folders                                              [$root/runs/dsph]
#     CSV        the table                        [$root/docs/benchmarks/dualsphysics.csv]
#
# Timing: each code's own figure for its solver (Tait: summary.json wall_seconds, which includes
# building the scene; DualSPHysics: the log's "Simulation Runtime" line, which excludes loading
# the case). particle-steps/s counts every particle each code carries (fluid and
# boundary): Tait's Adami walls have as many layers as the kernel reaches from the fluid (3 for h = sqrt(3) dp),
# DualSPHysics' dynamic boundary one, so the like-for-like figure is the time to the same t_end.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
tait="${TAIT:-${CARGO_TARGET_DIR:-$root/target}/release/tait}"
dsph="${DSPH:?set DSPH to the DualSPHysics CPU binary (built outside the repository)}"
cases_dir="${DSPH_CASES:?set DSPH_CASES to the folder of GenCase output}"
read -r -a cases <<< "${CASES:-3d}"
repeat="${REPEAT:-3}"
threads="${THREADS:-2}"
t3d="${T3D:-0.02}"
t2d="${T2D:-0.05}"
out="${OUT:-$root/runs/dsph}"
csv="${CSV:-$root/docs/benchmarks/dualsphysics.csv}"
[ -x "$tait" ] || { echo "no tait binary at $tait: cargo build --release (or set TAIT)" >&2; exit 2; }
[ -x "$dsph" ] || { echo "no DualSPHysics binary at $dsph" >&2; exit 2; }
command -v jq > /dev/null || { echo "needs jq" >&2; exit 2; }
mkdir -p "$out" "$(dirname "$csv")"
echo "code,case,round,fluid,boundary,particles,steps,t_end,solver_s,particle_steps_per_s,fluid_steps_per_s" > "$csv"

row() { # code case round fluid boundary steps t_end solver_s
  local np=$(($4 + $5))
  local rate frate
  rate=$(awk -v p="$np" -v s="$6" -v t="$8" 'BEGIN { printf "%.4e", p * s / t }')
  frate=$(awk -v p="$4" -v s="$6" -v t="$8" 'BEGIN { printf "%.4e", p * s / t }')
  echo "$1,$2,$3,$4,$5,$np,$6,$7,$8,$rate,$frate" >> "$csv"
  echo "  $1 $2 round $3: $np particles ($4 fluid), $6 steps to t = $7 s in $8 s: $rate particle-steps/s" >&2
}

run_tait() { # case t_end round
  local dir="$out/tait_$1_$3"
  rm -rf "$dir"; mkdir -p "$dir"
  "$tait" cases "$1" | jq --argjson t "$2" '.run.t_end = $t | .output.vtk = false
    | .output.snapshot_interval = $t' > "$dir/case.json"
  "$tait" -q run "$dir/case.json" --out "$dir/run" --threads "$threads" > "$dir/run.log" 2>&1 \
    || { echo "tait run failed (see $dir/run.log)" >&2; exit 1; }
  local s="$dir/run/summary.json"
  row tait "$1" "$3" "$(jq .particles.fluid "$s")" "$(jq .particles.boundary "$s")" \
    "$(jq .steps "$s")" "$2" "$(jq .wall_seconds "$s")"
}

run_dsph() { # case t_end round
  local dir="$out/dsph_$1_$3"
  rm -rf "$dir"; mkdir -p "$dir"
  "$dsph" -cpu -ompthreads:"$threads" "$cases_dir/$1" "$dir" -tmax:"$2" -svres:1 -sv:none \
    > "$dir/run.log" 2>&1 || { echo "DualSPHysics failed (see $dir/run.log)" >&2; exit 1; }
  local log="$dir/run.log"
  # "Total particles: 171,496 (bound=43186 (fx=43186 mv=0 ft=0) fluid=128310)",
  # "Steps of simulation......: 231" (1,571 in 2D: thousands are comma-grouped),
  # "Simulation Runtime.......: 99.160179 sec."
  local fluid bound steps secs
  fluid=$(grep -m1 -oP 'Total particles:.*fluid=\K[0-9]+' "$log")
  bound=$(grep -m1 -oP 'Total particles:.*bound=\K[0-9]+' "$log")
  steps=$(grep -m1 -oP 'Steps of simulation\.*: *\K[0-9,]+' "$log" | tr -d ,)
  secs=$(grep -m1 -oP 'Simulation Runtime\.*: *\K[0-9.]+' "$log")
  row dualsphysics "$1" "$3" "$fluid" "$bound" "$steps" "$2" "$secs"
}

for c in "${cases[@]}"; do
  case "$c" in
    3d) tait_case=bench_dam_break_3d dsph_case=CaseDambreak t=$t3d ;;
    2d) tait_case=bench_dam_break dsph_case=CaseDambreakVal2D t=$t2d ;;
    *) echo "unknown case $c (3d or 2d)" >&2; exit 2 ;;
  esac
  for r in $(seq 1 "$repeat"); do
    run_dsph "$dsph_case" "$t" "$r"
    run_tait "$tait_case" "$t" "$r"
  done
done
echo "table: $csv" >&2
