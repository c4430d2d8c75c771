#!/usr/bin/env python3
"""What handing a job to Slurm costs, measured: N shipped heat plates (a direct solve, a few
milliseconds of work) run one after another through a `tait serve` with the in-process executor
and through one with `--executor slurm`, alternately, each timed from `POST /jobs` to the job's
`successful`. Prints every time, the medians and their difference (the per-job overhead of
sbatch, the node starting `tait run`, and the server seeing the end through `scontrol`).

Usage: SLURM_CONF=… python3 bench/slurm_overhead.py [N] [POLL_SECONDS]
Needs a running cluster (tests/slurm/slurm-up.sh DIR) and target/release/tait.
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TAIT = os.path.join(ROOT, "target", "release", "tait")


def serve(data, env):
    p = subprocess.Popen(
        [TAIT, "serve", "--addr", "127.0.0.1:0", "--data", data],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "RUST_LOG": "warn", "TAIT_MIN_FREE_BYTES": str(16 << 20), **env},
        text=True,
    )
    line = p.stdout.readline().strip()
    assert line.startswith("listening on http://"), line
    return p, line.removeprefix("listening on ")


def call(base, method, path, body=None):
    req = urllib.request.Request(base + path, method=method, data=body)
    if body is not None:
        req.add_header("content-type", "application/json")
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def one(base, case):
    t0 = time.perf_counter()
    job = call(base, "POST", "/jobs", case)["jobID"]
    while True:
        st = call(base, "GET", f"/jobs/{job}")["status"]
        if st not in ("accepted", "running"):
            assert st == "successful", st
            return time.perf_counter() - t0
        time.sleep(0.01)


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    poll = sys.argv[2] if len(sys.argv) > 2 else "0.5"
    if "SLURM_CONF" not in os.environ:
        sys.exit("SLURM_CONF is not set: start a cluster with tests/slurm/slurm-up.sh DIR")
    case = subprocess.run([TAIT, "cases", "heat_plate"], capture_output=True, check=True).stdout
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        local, lbase = serve(a, {"RAYON_NUM_THREADS": "2"})
        slurm, sbase = serve(
            b, {"TAIT_EXECUTOR": "slurm", "TAIT_SLURM_CPUS": "2", "TAIT_SLURM_POLL": poll}
        )
        try:
            lt, st = [], []
            for _ in range(n):  # alternately, so both see the same machine
                lt.append(one(lbase, case))
                st.append(one(sbase, case))
        finally:
            local.terminate()
            slurm.terminate()
    print("local  s:", " ".join(f"{t:.3f}" for t in lt))
    print("slurm  s:", " ".join(f"{t:.3f}" for t in st))
    ml, ms = statistics.median(lt), statistics.median(st)
    print(f"median submit→successful: local {ml:.3f} s, slurm {ms:.3f} s "
          f"(poll {poll} s): Slurm adds {ms - ml:.2f} s per job")


if __name__ == "__main__":
    main()
