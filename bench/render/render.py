"""Render the last fluid snapshot of Tait results folders to one PNG, off-screen (pyvista/VTK).

    bash bench/render/render.sh OUT.png DIR:FIELD[:TITLE] [DIR:FIELD[:TITLE] ...]

Each DIR:FIELD is one panel: the folder's `<case>.pvd` — the fluid series, so the colour map
spans the physical range without any filtering — at its last timestep, the particles coloured
by FIELD (`T`, `speed` = |v|, `vx`, `vy`, `p`, `rho`). Used for the README's picture; nothing
of Tait's own depends on it.
"""

import glob
import os
import sys

import numpy as np
import pyvista as pv

UNITS = {"T": "°C", "speed": "m/s", "vx": "m/s", "vy": "m/s", "p": "Pa", "rho": "kg/m³"}
CMAPS = {"T": "inferno"}


def last_fluid_state(folder):
    series = [
        p for p in glob.glob(os.path.join(folder, "*.pvd")) if not p.endswith("_boundary.pvd")
    ]
    if len(series) != 1:
        sys.exit(f"expected one fluid series (*.pvd) in {folder}, found {series}")
    reader = pv.get_reader(series[0])
    reader.set_active_time_value(reader.time_values[-1])
    return reader.read()[0]


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, panels = sys.argv[1], [a.split(":", 2) for a in sys.argv[2:]]
    plotter = pv.Plotter(off_screen=True, shape=(1, len(panels)), window_size=(720 * len(panels), 600))
    for i, panel in enumerate(panels):
        folder, field = panel[0], panel[1]
        title = panel[2] if len(panel) > 2 else None
        mesh = last_fluid_state(folder)
        if field == "speed":
            mesh.point_data["speed"] = np.linalg.norm(mesh.point_data["velocity"], axis=1)
        values = mesh.point_data[field]
        unit = UNITS.get(field, "")
        plotter.subplot(0, i)
        plotter.set_background("white")
        # Square markers about one particle spacing wide, so the plate reads as a field.
        n_across = np.sqrt(mesh.n_points)
        plotter.add_points(
            mesh,
            scalars=field,
            cmap=CMAPS.get(field, "viridis"),
            point_size=max(2.0, 520.0 / n_across),
            scalar_bar_args={
                "title": f"{field} ({unit})" if unit else field,
                "color": "black",
                "fmt": "%.3g",
                "vertical": True,
                "position_x": 0.84,
                "position_y": 0.12,
                "width": 0.09,
                "height": 0.72,
                "title_font_size": 14,
                "label_font_size": 13,
            },
        )
        if title:
            plotter.add_text(title, font_size=10, color="black")
        plotter.view_xy()
        # Leave the right sixth of the panel to the colour bar.
        (x0, x1, y0, y1, _, _) = mesh.bounds
        w = x1 - x0
        plotter.camera.focal_point = (x0 + 0.58 * w, 0.5 * (y0 + y1), 0.0)
        plotter.camera.position = (x0 + 0.58 * w, 0.5 * (y0 + y1), 3.0 * w)
        plotter.camera.zoom(1.0)
        print(f"{folder}: {mesh.n_points} particles, {field} {values.min():.4g}..{values.max():.4g} {unit}")
    plotter.screenshot(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
