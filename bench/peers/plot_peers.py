#!/usr/bin/env python3
"""Error against solver time, log-log, Tait and PySPH side by side, from peers.csv (written by
side_by_side.sh). Dependency-free SVG (no matplotlib on the bench machine).

Usage: bench/peers/plot_peers.py [docs/benchmarks/peers.csv] [docs/benchmarks/peers.svg]
One panel per case: the cavity on max(u, v) of the L2 errors against Ghia, the
Taylor-Green vortex on the peak-speed decay error; one polyline per code over the resolutions,
each point labelled with n.
"""
import csv
import math
import sys

src = sys.argv[1] if len(sys.argv) > 1 else "docs/benchmarks/peers.csv"
dst = sys.argv[2] if len(sys.argv) > 2 else "docs/benchmarks/peers.svg"
rows = list(csv.DictReader(open(src)))


def fnum(s):
    try:
        v = float(s)
    except ValueError:
        return math.nan
    return v


def error_of(r):
    if r["case"] == "cavity":
        return max(fnum(r["ghia_u_rel_l2"]), fnum(r["ghia_v_rel_l2"]))
    return fnum(r["peak_speed_decay_rel"])


cases = [("cavity", "cavity Re=100: max(u, v) L2 vs Ghia"), ("tg", "Taylor-Green Re=100: peak-speed decay")]
colors = {"tait": "#1f77b4", "pysph": "#d62728"}
W, H, PAD = 460, 340, 60
out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{2 * W}" height="{H}" font-family="sans-serif" font-size="12">']
for k, (case, title) in enumerate(cases):
    pts = [(fnum(r["solver_s"]), error_of(r), r) for r in rows if r["case"] == case]
    pts = [p for p in pts if p[0] > 0 and p[1] > 0 and math.isfinite(p[1])]
    if not pts:
        continue
    ox = k * W
    xs = [math.log10(p[0]) for p in pts]
    ys = [math.log10(p[1]) for p in pts]
    x0, x1 = math.floor(min(xs)), math.ceil(max(xs))
    y0, y1 = math.floor(min(ys) - 0.05), math.ceil(max(ys) + 0.05)
    x1 = max(x1, x0 + 1)
    y1 = max(y1, y0 + 1)

    def px(x):
        return ox + PAD + (math.log10(x) - x0) / (x1 - x0) * (W - 1.5 * PAD)

    def py(y):
        return H - PAD - (math.log10(y) - y0) / (y1 - y0) * (H - 1.8 * PAD)

    out.append(f'<text x="{ox + W / 2}" y="20" text-anchor="middle">{title}</text>')
    out.append(f'<rect x="{ox + PAD}" y="{py(10 ** y1)}" width="{W - 1.5 * PAD}" height="{py(10 ** y0) - py(10 ** y1)}" fill="none" stroke="#888"/>')
    for e in range(x0, x1 + 1):
        out.append(f'<text x="{px(10 ** e)}" y="{H - PAD + 16}" text-anchor="middle">10^{e}</text>')
    for e in range(y0, y1 + 1):
        out.append(f'<text x="{ox + PAD - 6}" y="{py(10 ** e) + 4}" text-anchor="end">{100 * 10 ** e:g} %</text>')
    out.append(f'<text x="{ox + W / 2}" y="{H - 12}" text-anchor="middle">solver time, s (2 threads)</text>')
    for code in ("tait", "pysph"):
        sel = sorted((p for p in pts if p[2]["code"] == code), key=lambda p: p[0])
        if not sel:
            continue
        path = " ".join(f"{px(t):.1f},{py(e):.1f}" for t, e, _ in sel)
        out.append(f'<polyline points="{path}" fill="none" stroke="{colors[code]}" stroke-width="2"/>')
        for t, e, r in sel:
            out.append(f'<circle cx="{px(t):.1f}" cy="{py(e):.1f}" r="4" fill="{colors[code]}"/>')
            out.append(f'<text x="{px(t) + 6:.1f}" y="{py(e) - 6:.1f}" fill="{colors[code]}">{r["n"]}²</text>')
    ly = py(10 ** y1) + 16
    for i, code in enumerate(("tait", "pysph")):
        out.append(f'<text x="{ox + W - PAD * 1.6}" y="{ly + 16 * i}" fill="{colors[code]}">{code}</text>')
out.append("</svg>")
open(dst, "w").write("\n".join(out) + "\n")
print(f"wrote {dst}")
