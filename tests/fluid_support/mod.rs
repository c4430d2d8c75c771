//! Shared set-ups and scoring for the fluid tests and the `fluid_*` examples (until the case
//! layer owns them: `cases/reference/ghia1982.rs`).
#![allow(dead_code)]

use tait::sph::fluid::{FluidParams, FluidProblem};
use tait::sph::kernel::{CubicSpline, Kernel};
use tait::sph::snapshot::{ParticleKind, Snapshot};

/// Ghia, Ghia & Shin (1982), J. Comput. Phys. 48:387–411, Re = 100, Table I: u on x = 0.5 at
/// the 15 interior points (y, u).
pub const GHIA_U_RE100: [(f64, f64); 15] = [
    (0.9766, 0.84123),
    (0.9688, 0.78871),
    (0.9609, 0.73722),
    (0.9531, 0.68717),
    (0.8516, 0.23151),
    (0.7344, 0.00332),
    (0.6172, -0.13641),
    (0.5000, -0.20581),
    (0.4531, -0.21090),
    (0.2813, -0.15662),
    (0.1719, -0.10150),
    (0.1016, -0.06434),
    (0.0703, -0.04775),
    (0.0625, -0.04192),
    (0.0547, -0.03717),
];
/// Table II: v on y = 0.5 at the 15 interior points (x, v).
pub const GHIA_V_RE100: [(f64, f64); 15] = [
    (0.9688, -0.05906),
    (0.9609, -0.07391),
    (0.9531, -0.08864),
    (0.9453, -0.10313),
    (0.9063, -0.16914),
    (0.8594, -0.22445),
    (0.8047, -0.24533),
    (0.5000, 0.05454),
    (0.2344, 0.17527),
    (0.2266, 0.17507),
    (0.1563, 0.16077),
    (0.0938, 0.12317),
    (0.0781, 0.10890),
    (0.0703, 0.10091),
    (0.0625, 0.09233),
];

/// Shepard-normalised cubic-spline interpolation of field `name` over fluid particles,
/// h = 1.3·dx: f(p) = Σ_f f_f W(p − x_f) / Σ_f W(p − x_f).
pub fn shepard(snap: &Snapshot, name: &str, dx: f64, px: f64, py: f64) -> f64 {
    let k = CubicSpline::new(1.3 * dx);
    let vals = &snap.field(name).expect("field").values;
    let (mut s, mut w) = (0.0, 0.0);
    for i in 0..snap.len() {
        if snap.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let r = (snap.x[i] - px).hypot(snap.y[i] - py);
        let wi = k.w(r);
        s += vals[i] * wi;
        w += wi;
    }
    if w > 0.0 {
        s / w
    } else {
        0.0
    }
}

/// RMS error of u(y) on x = 0.5 and v(x) on y = 0.5 against Ghia at the 15 interior points,
/// divided by U (fractions, not %).
pub fn ghia_errors(snap: &Snapshot, dx: f64, u: f64) -> (f64, f64) {
    let eu = GHIA_U_RE100
        .iter()
        .map(|&(y, g)| (shepard(snap, "vx", dx, 0.5, y) / u - g).powi(2))
        .sum::<f64>()
        / 15.0;
    let ev = GHIA_V_RE100
        .iter()
        .map(|&(x, g)| (shepard(snap, "vy", dx, x, 0.5) / u - g).powi(2))
        .sum::<f64>()
        / 15.0;
    (eu.sqrt(), ev.sqrt())
}

/// The lid-driven cavity of PySPH's `cavity.py`: unit square of n×n fluid particles at cell
/// centres, `layers` rows of wall particles around it on the same lattice, the wall rows above
/// y = 1 moving at U along +x.
pub fn cavity(n: usize, layers: usize, u: f64, params: FluidParams) -> FluidProblem {
    let dx = 1.0 / n as f64;
    let (mut x, mut y, mut kind, mut vx) = (vec![], vec![], vec![], vec![]);
    let l = layers as isize;
    for j in -l..(n as isize + l) {
        for i in -l..(n as isize + l) {
            let px = (i as f64 + 0.5) * dx;
            let py = (j as f64 + 0.5) * dx;
            let inside = i >= 0 && i < n as isize && j >= 0 && j < n as isize;
            x.push(px);
            y.push(py);
            kind.push(if inside {
                ParticleKind::Fluid
            } else {
                ParticleKind::Boundary
            });
            vx.push(if !inside && py > 1.0 { u } else { 0.0 });
        }
    }
    let mut p = FluidProblem::lattice(x, y, kind, params);
    p.vx = vx;
    p.container = Some(tait::sph::boundary::seed_reflect::Aabb {
        min: [0.0, 0.0],
        max: [1.0, 1.0],
    });
    p
}
