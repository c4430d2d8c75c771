#!/usr/bin/env bash
# Side-by-side A/B timing of two tait binaries on one case, alternating runs so machine load
# hits both alike. Prints each run and the medians of wall and CPU (user+sys) seconds.
# Usage: bench/ab.sh BIN_A BIN_B CASE [REPEATS=5] [THREADS=2]
# Example: cp target/release/tait /tmp/tait-a; (edit, build); bench/ab.sh /tmp/tait-a target/release/tait cases/lid_driven_cavity.json
set -euo pipefail
a="$1"; b="$2"; case="$3"; reps="${4:-5}"; threads="${5:-2}"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
for i in $(seq "$reps"); do
  for which in a b; do
    bin="$a"; [ "$which" = b ] && bin="$b"
    /usr/bin/time -f "%e %U %S" -o "$tmp/t" "$bin" run "$case" --out "$tmp/out_$which" --threads "$threads" >/dev/null 2>&1
    read -r wall user sys < "$tmp/t"
    echo "$which run $i: wall $wall s cpu $(echo "$user + $sys" | bc) s"
    echo "$wall $(echo "$user + $sys" | bc)" >> "$tmp/$which"
  done
done
med() { sort -n | awk '{v[NR]=$1} END {print (NR%2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }
for which in a b; do
  echo "$which median: wall $(cut -d' ' -f1 "$tmp/$which" | med) s, cpu $(cut -d' ' -f2 "$tmp/$which" | med) s"
done
