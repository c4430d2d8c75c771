#!/usr/bin/env python3
"""Converts PySPH output files (.hdf5 or .npz) into Tait's final.json shape, so Tait's own
scoring code (`tait score CASE FILE...`) measures the peer exactly as it measures Tait.

Usage (inside the PySPH venv):
  pysph_to_final_json.py PYSPH_OUTPUT OUT.json            one state (e.g. the cavity's last)
  pysph_to_final_json.py --each OUT_DIR PYSPH_OUTPUT...   every state, OUT_DIR/<stem>.json
                                                          (Taylor-Green, dam break: scored
                                                          over time)
  --shift-x DX (before the other arguments)               adds DX to every x (moves a peer's
                                                          wall face onto Tait's x = 0)
"""
import json
import os
import sys

from pysph.solver.utils import load


def convert(src, dst, shift_x=0.0):
    data = load(src)
    arrays = data["arrays"]
    t = float(data["solver_data"]["t"])
    out = {"x": [], "y": [], "kind": [], "vx": [], "vy": [], "rho": [], "p": []}
    for name, pa in arrays.items():
        kind = "fluid" if name == "fluid" else "boundary"
        n = pa.get_number_of_particles()
        for key, prop in (("x", "x"), ("y", "y"), ("vx", "u"), ("vy", "v"), ("rho", "rho"), ("p", "p")):
            vals = pa.get(prop) if prop in pa.properties and len(pa.get(prop)) == n else [0.0] * n
            offset = shift_x if key == "x" else 0.0
            out[key].extend(float(v) + offset for v in vals)
        out["kind"].extend([kind] * n)
    with open(dst, "w") as f:
        json.dump({"time": t, "particles": out}, f)


def main(argv):
    shift_x = 0.0
    if len(argv) >= 2 and argv[0] == "--shift-x":
        shift_x = float(argv[1])
        argv = argv[2:]
    if len(argv) >= 3 and argv[0] == "--each":
        out_dir = argv[1]
        os.makedirs(out_dir, exist_ok=True)
        for src in argv[2:]:
            stem = os.path.splitext(os.path.basename(src))[0]
            convert(src, os.path.join(out_dir, stem + ".json"), shift_x)
    elif len(argv) == 2:
        convert(argv[0], argv[1], shift_x)
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
