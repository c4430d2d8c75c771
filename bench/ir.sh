#!/usr/bin/env bash
# Instructions executed by two tait binaries on one case, one thread each, counted by valgrind's
# cachegrind (no cache simulation): a count that does not move with the host's speed, for
# changes too small for wall-clock A/B (bench/ab.sh) on a noisy machine. It counts work, not
# time — memory stalls and the second thread are bench/ab.sh's to measure. Valgrind 3.19 (this
# machine's) stops with SIGILL at an AVX2 instruction of the 3D pair loop ("vex amd64->IR:
# unhandled instruction bytes") in the x86-64-v3 build: 2D cases only there.
# Usage: bench/ir.sh BIN_A BIN_B CASE
# Example (the 2D dam break to t = 0.01 s, ~1 min each under valgrind):
#   target/release/tait cases bench_dam_break | jq '.run.t_end = 0.01 | .output.vtk = false
#     | .output.snapshot_interval = 0.01' > /tmp/db.json
#   bench/ir.sh /tmp/tait-a target/release/tait /tmp/db.json
set -euo pipefail
command -v valgrind > /dev/null || { echo "needs valgrind (cachegrind)" >&2; exit 2; }
a="$1"; b="$2"; case="$3"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
for which in a b; do
  bin="$a"; [ "$which" = b ] && bin="$b"
  valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file="$tmp/cg_$which" \
    "$bin" -q run "$case" --out "$tmp/out_$which" --threads 1 > "$tmp/log_$which" 2>&1 \
    || { echo "$which: run failed"; cat "$tmp/log_$which" >&2; exit 1; }
  ir="$(grep -o 'I *refs: *[0-9,]*' "$tmp/log_$which" | tr -dc '0-9')"
  echo "$ir" > "$tmp/ir_$which"
  echo "$which: $ir instructions ($(jq .steps "$tmp/out_$which/summary.json") steps)"
done
cmp -s "$tmp/out_a/final.json" "$tmp/out_b/final.json" && same="equal" || same="differ"
echo "b / a: $(echo "scale=4; $(cat "$tmp/ir_b") / $(cat "$tmp/ir_a")" | bc); final.json $same"
