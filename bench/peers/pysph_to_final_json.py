#!/usr/bin/env python3
"""Converts a PySPH output file (.hdf5 or .npz) into Tait's final.json shape, so Tait's own
scoring code (`tait score CASE FILE`) measures the peer exactly as it measures Tait.

Usage: pysph_to_final_json.py PYSPH_OUTPUT OUT.json   (run inside the PySPH venv)
"""
import json
import sys

from pysph.solver.utils import load


def main(src, dst):
    data = load(src)
    arrays = data["arrays"]
    t = float(data["solver_data"]["t"])
    out = {"x": [], "y": [], "kind": [], "vx": [], "vy": [], "rho": [], "p": []}
    for name, pa in arrays.items():
        kind = "fluid" if name == "fluid" else "boundary"
        n = pa.get_number_of_particles()
        for key, prop in (("x", "x"), ("y", "y"), ("vx", "u"), ("vy", "v"), ("rho", "rho"), ("p", "p")):
            vals = pa.get(prop) if prop in pa.properties and len(pa.get(prop)) == n else [0.0] * n
            out[key].extend(float(v) for v in vals)
        out["kind"].extend([kind] * n)
    with open(dst, "w") as f:
        json.dump({"time": t, "particles": out}, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
