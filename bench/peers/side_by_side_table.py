#!/usr/bin/env python3
"""Ratio tables from side_by_side.sh's peers.csv (standard library only).

Usage: side_by_side_table.py PEERS_CSV [TARGET_ERROR]   (default 0.02)

Prints, as markdown:
  * per case and resolution: both codes' particle-steps/s (fluid + boundary particles × steps /
    the code's own solver time), the ratio Tait / PySPH, the same ratio over fluid particles only
    (the codes lay out different numbers of wall particles), the solver-time ratio PySPH / Tait
    and both codes' errors;
  * per case and code: the solver time to reach TARGET_ERROR (cavity: on max(u, v) of the
    relative L2 errors against Ghia, and on u and v alone; Taylor-Green: on the peak-speed decay
    error), interpolated linearly in log(error) against log(time) between the two resolutions
    that bracket the target. When no pair brackets it, the row says so: below the target at
    every size gives an upper bound (the cheapest run's time); above it at every size gives a
    log-log extrapolation from the two finest runs, marked "extrapolated" — add a finer size
    (SIZES="25 50 100") to bracket it.
"""
import csv
import math
import sys


def fnum(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def time_to_error(points, target):
    """points: [(solver_s, error)] in order of resolution. Returns (seconds, how)."""
    pts = [(t, e) for t, e in points if t > 0 and e > 0 and math.isfinite(e)]
    if not pts:
        return math.nan, "no finite errors"
    for (t0, e0), (t1, e1) in zip(pts, pts[1:]):
        if (e0 - target) * (e1 - target) <= 0 and e0 != e1:
            f = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0))), "interpolated"
    if all(e <= target for _, e in pts):
        t = min(t for t, _ in pts)
        return t, "upper bound: below target at every size"
    if len(pts) >= 2:
        (t0, e0), (t1, e1) = pts[-2], pts[-1]
        if e1 < e0:
            f = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            t = math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
            if t > 10 * t1:
                return math.nan, "not bracketed: over 10x the finest run's time, add finer SIZES"
            return t, "extrapolated"
        return math.nan, "error does not fall with resolution"
    return math.nan, "one size only, above target"


def main(path, target):
    rows = list(csv.DictReader(open(path)))
    for r in rows:
        r["n"] = int(r["n"])
        for k in ("solver_s", "wall_s", "particle_steps_per_s", "ghia_u_rel_l2", "ghia_v_rel_l2",
                  "peak_speed_decay_rel"):
            r[k] = fnum(r[k])
        r["ghia_max"] = max(r["ghia_u_rel_l2"], r["ghia_v_rel_l2"])

    def err_text(r):
        if r["case"] == "cavity":
            return "u %.2f %% / v %.2f %%" % (100 * r["ghia_u_rel_l2"], 100 * r["ghia_v_rel_l2"])
        return "decay %.2f %%" % (100 * r["peak_speed_decay_rel"])

    print("| case | n | t_end | Tait particle-steps/s | PySPH particle-steps/s (scheme) | ratio Tait/PySPH | "
          "ratio, fluid particles only | PySPH solver s / Tait solver s | Tait error | PySPH error |")
    print("|---|---|---|---|---|---|---|---|---|---|")

    def fluid_rate(r):
        return float(r["fluid"]) * float(r["steps"]) / r["solver_s"]

    keys = sorted({(r["case"], r["n"]) for r in rows})
    for case, n in keys:
        t = next((r for r in rows if r["code"] == "tait" and r["case"] == case and r["n"] == n), None)
        p = next((r for r in rows if r["code"] == "pysph" and r["case"] == case and r["n"] == n), None)
        if not (t and p):
            continue
        print("| %s | %d | %s | %.3e | %.3e (%s) | %.2f× | %.2f× | %.2f× | %s | %s |" % (
            case, n, t["t_end"], t["particle_steps_per_s"], p["particle_steps_per_s"], p["scheme"],
            t["particle_steps_per_s"] / p["particle_steps_per_s"], fluid_rate(t) / fluid_rate(p),
            p["solver_s"] / t["solver_s"], err_text(t), err_text(p)))

    print()
    print("Time to reach %.3g %% error (solver seconds):" % (100 * target))
    print()
    print("| case | error | Tait s | how | PySPH s | how | PySPH / Tait |")
    print("|---|---|---|---|---|---|---|")
    measures = {"cavity": ["ghia_max", "ghia_u_rel_l2", "ghia_v_rel_l2"], "tg": ["peak_speed_decay_rel"]}
    for case in sorted({r["case"] for r in rows}):
        for m in measures.get(case, []):
            res = {}
            for code in ("tait", "pysph"):
                pts = sorted((r for r in rows if r["code"] == code and r["case"] == case),
                             key=lambda r: r["n"])
                res[code] = time_to_error([(r["solver_s"], r[m]) for r in pts], target)
            (ts, th), (ps, ph) = res["tait"], res["pysph"]
            name = "max(u, v) vs Ghia" if m == "ghia_max" else m
            ratio = "%.2f×" % (ps / ts)
            if not (th == "interpolated" and ph == "interpolated"):
                ratio += " (not both interpolated)"
            print("| %s | %s | %.4g | %s | %.4g | %s | %s |" % (case, name, ts, th, ps, ph, ratio))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 0.02)
