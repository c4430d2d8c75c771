//! Ghia, U., Ghia, K. N. & Shin, C. T. (1982), "High-Re solutions for incompressible flow using
//! the Navier–Stokes equations and a multigrid method", J. Comput. Phys. 48(3):387–411, Tables I
//! and II: the lid-driven cavity (unit square, lid u = 1 at y = 1) centre-line velocities at
//! Re = 100 and Re = 1000 (the `re100` and `re1000` columns of Tables I and II, copied from
//! `shared/reference/ghia1982_cavity.csv`).
//!
//! Score: the RMS over Ghia's 15 interior points of u(y) on x = ½ and of v(x) on y = ½, divided
//! by the lid speed U, measured on the final particle state by Shepard-normalised cubic-spline
//! interpolation over fluid particles with h = 1.3·dx (never a time average).

use super::{shepard, ProfileRow};
use crate::sph::snapshot::Snapshot;
use std::collections::BTreeMap;

/// (y, u/U) on x = ½, Table I, Re = 100, interior points.
pub const U_VS_Y_RE100: [(f64, f64); 15] = [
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

/// (x, v/U) on y = ½, Table II, Re = 100, interior points.
pub const V_VS_X_RE100: [(f64, f64); 15] = [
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

/// (y, u/U) on x = ½, Table I, Re = 1000, interior points.
pub const U_VS_Y_RE1000: [(f64, f64); 15] = [
    (0.9766, 0.65928),
    (0.9688, 0.57492),
    (0.9609, 0.51117),
    (0.9531, 0.46604),
    (0.8516, 0.33304),
    (0.7344, 0.18719),
    (0.6172, 0.05702),
    (0.5000, -0.06080),
    (0.4531, -0.10648),
    (0.2813, -0.27805),
    (0.1719, -0.38289),
    (0.1016, -0.29730),
    (0.0703, -0.22220),
    (0.0625, -0.20196),
    (0.0547, -0.18109),
];

/// (x, v/U) on y = ½, Table II, Re = 1000, interior points.
pub const V_VS_X_RE1000: [(f64, f64); 15] = [
    (0.9688, -0.21388),
    (0.9609, -0.27669),
    (0.9531, -0.33714),
    (0.9453, -0.39188),
    (0.9063, -0.51550),
    (0.8594, -0.42665),
    (0.8047, -0.31966),
    (0.5000, 0.02526),
    (0.2344, 0.32235),
    (0.2266, 0.33075),
    (0.1563, 0.37095),
    (0.0938, 0.32627),
    (0.0781, 0.30353),
    (0.0703, 0.29012),
    (0.0625, 0.27485),
];

/// Ghia's 15 interior points of one profile: (coordinate, velocity / U).
pub type GhiaTable = [(f64, f64); 15];

/// Which of Ghia's Reynolds-number columns a cavity is scored against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GhiaRe {
    Re100,
    Re1000,
}

impl GhiaRe {
    /// (u(y) on x = ½, v(x) on y = ½) interior points of this column.
    pub fn tables(self) -> (&'static GhiaTable, &'static GhiaTable) {
        match self {
            GhiaRe::Re100 => (&U_VS_Y_RE100, &V_VS_X_RE100),
            GhiaRe::Re1000 => (&U_VS_Y_RE1000, &V_VS_X_RE1000),
        }
    }
}

/// Errors `ghia_u_rel_l2`, `ghia_v_rel_l2` (fractions of U) of a cavity of side `l` (m) whose
/// lower-left corner is `origin`, with lid speed `u` (m/s) and particle spacing `dx` (m), plus the
/// profile rows (coordinates in units of l, velocities in units of U).
pub fn score(
    snap: &Snapshot,
    origin: [f64; 2],
    l: f64,
    u: f64,
    dx: f64,
    re: GhiaRe,
) -> (BTreeMap<String, f64>, Vec<ProfileRow>) {
    let h = 1.3 * dx;
    let mut rows = Vec::new();
    let mut err = |name: &str, field: &str, pts: &[(f64, f64)], along_y: bool| {
        let mut s2 = 0.0;
        for &(c, g) in pts {
            let (px, py) = if along_y { (0.5, c) } else { (c, 0.5) };
            let v = shepard(snap, field, h, origin[0] + px * l, origin[1] + py * l)
                .map_or(f64::NAN, |v| v / u);
            s2 += (v - g).powi(2);
            rows.push((name.to_owned(), c, v, g));
        }
        (s2 / pts.len() as f64).sqrt()
    };
    let (tu, tv) = re.tables();
    let eu = err("u_vs_y", "vx", tu, true);
    let ev = err("v_vs_x", "vy", tv, false);
    let mut out = BTreeMap::new();
    out.insert("ghia_u_rel_l2".to_owned(), eu);
    out.insert("ghia_v_rel_l2".to_owned(), ev);
    (out, rows)
}
