#!/usr/bin/env bash
# Whether two tait binaries give bit-identical results on every shipped fluid case, each cut
# short to a few hundred steps (a refactoring that leaves the arithmetic alone must pass this;
# one that changes it must say where and by how much). Compares final.json byte for byte.
# Usage: bench/same_results.sh BIN_A BIN_B [THREADS=2] [STEPS_FRACTION=0.05]
# Example: cp target/release/tait /tmp/tait-a; (edit, build); bench/same_results.sh /tmp/tait-a target/release/tait
set -euo pipefail
a="$1"; b="$2"; threads="${3:-2}"; frac="${4:-0.05}"
here="$(cd "$(dirname "$0")/.." && pwd)"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
fail=0
for c in "$here"/cases/*.json; do
  name="$(basename "$c" .json)"
  grep -q '"fluid"' "$c" || continue
  python3 - "$c" "$tmp/$name.json" "$frac" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
d["run"]["t_end"] = d["run"]["t_end"] * float(sys.argv[3])
d.setdefault("output", {})["vtk"] = False
json.dump(d, open(sys.argv[2], "w"))
PY
  for which in a b; do
    bin="$a"; [ "$which" = b ] && bin="$b"
    "$bin" run "$tmp/$name.json" --out "$tmp/out_${name}_$which" --threads "$threads" --quiet >/dev/null 2>&1 || true
  done
  if [ ! -f "$tmp/out_${name}_a/final.json" ] && [ -f "$tmp/out_${name}_b/final.json" ]; then
    echo "$name: only B runs it (a case newer than A)"
  elif cmp -s "$tmp/out_${name}_a/final.json" "$tmp/out_${name}_b/final.json"; then
    echo "$name: identical ($(wc -c < "$tmp/out_${name}_a/final.json") bytes)"
  else
    echo "$name: DIFFERENT"; fail=1
  fi
done
exit "$fail"
