//! Lid-driven cavity centre-line profiles: the 2D square (Ghia, Ghia & Shin 1982) and the 3D cube
//! (Albensoeder & Kuhlmann 2005), both with the lid y = L moving at U in +x.
//!
//! Score: the RMS over the table's 15 interior points of u(y) on x = ½ (and z = ½ in 3D) and of
//! v(x) on y = ½ (z = ½), divided by the lid speed U, measured on the final particle state by
//! Shepard-normalised cubic-spline interpolation over fluid particles with h = 1.3·dx (never a
//! time average).

use super::{albensoeder2005, ghia1982, shepard_at, ProfileRow};
use crate::sph::snapshot::Snapshot;
use std::collections::BTreeMap;

/// 15 interior points of one profile: (coordinate / L, velocity / U).
pub type ProfileTable = [(f64, f64); 15];

/// Which published profiles a cavity is scored against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CavityTable {
    /// Ghia et al. (1982) Tables I and II, Re = 100 column (2D).
    Ghia1982Re100,
    /// Ghia et al. (1982) Tables I and II, Re = 1000 column (2D).
    Ghia1982Re1000,
    /// Albensoeder & Kuhlmann (2005) Tables 5 and 6, cube, Re = 1000 (3D).
    Albensoeder2005Re1000,
}

impl CavityTable {
    /// (u(y) on x = ½, v(x) on y = ½) interior points.
    pub fn tables(self) -> (&'static ProfileTable, &'static ProfileTable) {
        match self {
            CavityTable::Ghia1982Re100 => (&ghia1982::U_VS_Y_RE100, &ghia1982::V_VS_X_RE100),
            CavityTable::Ghia1982Re1000 => (&ghia1982::U_VS_Y_RE1000, &ghia1982::V_VS_X_RE1000),
            CavityTable::Albensoeder2005Re1000 => (
                &albensoeder2005::U_VS_Y_RE1000,
                &albensoeder2005::V_VS_X_RE1000,
            ),
        }
    }

    /// The names of the (u, v) errors in `summary.json`.
    pub fn error_names(self) -> (&'static str, &'static str) {
        match self {
            CavityTable::Ghia1982Re100 | CavityTable::Ghia1982Re1000 => {
                ("ghia_u_rel_l2", "ghia_v_rel_l2")
            }
            CavityTable::Albensoeder2005Re1000 => ("albensoeder_u_rel_l2", "albensoeder_v_rel_l2"),
        }
    }

    /// The reference's name for plots and the live view.
    pub fn label(self) -> &'static str {
        match self {
            CavityTable::Ghia1982Re100 => "Ghia, Ghia & Shin 1982, Re = 100",
            CavityTable::Ghia1982Re1000 => "Ghia, Ghia & Shin 1982, Re = 1000",
            CavityTable::Albensoeder2005Re1000 => "Albensoeder & Kuhlmann 2005, cube, Re = 1000",
        }
    }
}

/// The u and v errors (fractions of U, named by [`CavityTable::error_names`]) of a cavity of side
/// `l` (m) whose lowest corner is `origin` (z ignored in 2D), with lid speed `u` (m/s) and
/// particle spacing `dx` (m), plus the profile rows (coordinates in units of l, velocities in
/// units of U). A 3D snapshot is sampled on the mid plane z = origin_z + l/2.
pub fn score(
    snap: &Snapshot,
    origin: [f64; 3],
    l: f64,
    u: f64,
    dx: f64,
    table: CavityTable,
) -> (BTreeMap<String, f64>, Vec<ProfileRow>) {
    let h = 1.3 * dx;
    let z = origin[2] + 0.5 * l;
    let mut rows = Vec::new();
    let mut err = |name: &str, field: &str, pts: &[(f64, f64)], along_y: bool| {
        let mut s2 = 0.0;
        for &(c, g) in pts {
            let (px, py) = if along_y { (0.5, c) } else { (c, 0.5) };
            let v = shepard_at(snap, field, h, [origin[0] + px * l, origin[1] + py * l, z])
                .map_or(f64::NAN, |v| v / u);
            s2 += (v - g).powi(2);
            rows.push((name.to_owned(), c, v, g));
        }
        (s2 / pts.len() as f64).sqrt()
    };
    let (tu, tv) = table.tables();
    let eu = err("u_vs_y", "vx", tu, true);
    let ev = err("v_vs_x", "vy", tv, false);
    let (nu, nv) = table.error_names();
    let mut out = BTreeMap::new();
    out.insert(nu.to_owned(), eu);
    out.insert(nv.to_owned(), ev);
    (out, rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::snapshot::{Field, ParticleKind};

    /// On a lattice of fluid particles at the cell centres of the unit cube, with vx = vy =
    /// A + k(z − ½)² (uniform in x and y), the score is the RMS of (A − table) on both profiles:
    /// the samples are taken on the mid plane z = ½. Shepard's bias there is k·⟨Δz²⟩_W ≈ k·0.3h²
    /// = 1.3·10⁻³ at h = 1.3·dx, dx = 0.05 (tolerance 5·10⁻³); a score blind to z would see the
    /// layer average A + k/12 (0.083 off).
    #[test]
    fn the_cube_is_scored_on_its_mid_plane() {
        let n = 20;
        let dx = 1.0 / n as f64;
        let (a, k) = (0.1, 1.0);
        let mut s = Snapshot::default();
        let mut v = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let c = |m: usize| (m as f64 + 0.5) * dx;
                    s.x.push(c(i));
                    s.y.push(c(j));
                    s.z.push(c(l));
                    s.kind.push(ParticleKind::Fluid);
                    v.push(a + k * (c(l) - 0.5).powi(2));
                }
            }
        }
        s.fields.push(Field::new("vx", "m/s", v.clone()));
        s.fields.push(Field::new("vy", "m/s", v));
        let table = CavityTable::Albensoeder2005Re1000;
        let (e, rows) = score(&s, [0.0; 3], 1.0, 1.0, dx, table);
        assert_eq!(rows.len(), 30);
        let (tu, tv) = table.tables();
        let rms = |t: &ProfileTable| {
            (t.iter().map(|r| (a - r.1).powi(2)).sum::<f64>() / t.len() as f64).sqrt()
        };
        let (nu, nv) = table.error_names();
        assert!((e[nu] - rms(tu)).abs() < 5e-3, "{} vs {}", e[nu], rms(tu));
        assert!((e[nv] - rms(tv)).abs() < 5e-3, "{} vs {}", e[nv], rms(tv));
        for r in &rows {
            assert!((r.2 - a).abs() < 5e-3, "{r:?}");
        }
    }
}
