//! Steady conduction in a cube of side a: the face z = 0 at T₁, the other five faces at T₀. By
//! separation of variables (Carslaw & Jaeger 1959, §6.3, the rectangular parallelepiped), with
//! θ = (T − T₀)/(T₁ − T₀),
//!
//! θ(x, y, z) = Σ_{m, n odd} 16/(π² m n) · sin(mπx/a) · sin(nπy/a) · sinh(k(a − z))/sinh(ka),
//! k = π√(m² + n²)/a,
//!
//! the double Fourier sine series of θ = 1 on the hot face times the decaying sinh. The sinh
//! ratio is evaluated as e^{−kz}(1 − e^{−2k(a−z)})/(1 − e^{−2ka}), which never overflows.

use crate::cases::heat::{HeatEdge, HeatSpec};
use crate::cases::model::{Case, StopRule};
use crate::sph::snapshot::{ParticleKind, Snapshot};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Terms whose decay e^{−kz} is below this are dropped (e⁻⁴⁰ ≈ 4·10⁻¹⁸ of ΔT).
const DECAY_CUTOFF: f64 = 40.0;

/// Distance from the hot face's four edges inside which a point is not scored, as a fraction of
/// the side: the exact solution jumps from T₁ to T₀ along them (as the plate's corners do,
/// [`super::heat_plate::CORNER_EXCLUSION`], the team's convention).
pub const EDGE_EXCLUSION: f64 = 0.2;

/// The cube problem: side `a` (m), hot face z = 0 at `t_hot`, the rest at `t_cold` (°C).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubeReference {
    pub a: f64,
    pub t_hot: f64,
    pub t_cold: f64,
}

impl CubeReference {
    /// The steady temperature at (x, y, z) inside the cube [0, a]³, °C. Points on or outside the
    /// faces get the faces' values (the hot face's edges belong to the cold faces).
    pub fn steady(&self, x: f64, y: f64, z: f64) -> f64 {
        let a = self.a;
        let (u, v, w) = (x / a, y / a, z / a);
        if !(u > 0.0 && u < 1.0 && v > 0.0 && v < 1.0 && w < 1.0) {
            return self.t_cold;
        }
        if w <= 0.0 {
            return self.t_hot;
        }
        // Odd m, n with π√(m² + n²)·w ≤ DECAY_CUTOFF; sin(mπu) by the recurrence
        // sin((m + 2)θ) = 2cos(2θ)·sin(mθ) − sin((m − 2)θ), exact to a few ulps over these m.
        let kmax = DECAY_CUTOFF / (PI * w);
        let mmax = kmax.ceil() as usize + 1;
        let sines = |t: f64| -> Vec<f64> {
            let (c2, mut prev, mut cur) =
                (2.0 * (2.0 * PI * t).cos(), -(PI * t).sin(), (PI * t).sin());
            let mut out = Vec::with_capacity(mmax / 2 + 1);
            let mut m = 1;
            while m <= mmax {
                out.push(cur);
                let next = c2 * cur - prev;
                prev = cur;
                cur = next;
                m += 2;
            }
            out
        };
        let (su, sv) = (sines(u), sines(v));
        let mut theta = 0.0;
        for (i, &s_m) in su.iter().enumerate() {
            let m = (2 * i + 1) as f64;
            for (j, &s_n) in sv.iter().enumerate() {
                let n = (2 * j + 1) as f64;
                let k = PI * (m * m + n * n).sqrt();
                if k * w > DECAY_CUTOFF {
                    break;
                }
                let ratio =
                    (-k * w).exp() * (-(-2.0 * k * (1.0 - w)).exp_m1()) / (-(-2.0 * k).exp_m1());
                theta += 16.0 / (PI * PI * m * n) * s_m * s_n * ratio;
            }
        }
        self.t_cold + (self.t_hot - self.t_cold) * theta
    }

    /// Whether a point is scored: farther than [`EDGE_EXCLUSION`]·a from each of the hot face's
    /// four edges (the lines z = 0 with x or y at 0 or a).
    pub fn scored(&self, x: f64, y: f64, z: f64) -> bool {
        let r = EDGE_EXCLUSION * self.a;
        [x, self.a - x, y, self.a - y]
            .iter()
            .all(|&d| d.hypot(z) > r)
    }
}

/// The cube problem a case poses, placed in the case's frame: which face is hot and where the
/// cube sits. Any of the six faces may be the hot one (the series is symmetric in the two axes
/// along it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubeCase {
    /// The problem in the cube's own frame (hot face ζ = 0).
    pub reference: CubeReference,
    /// The axis across the hot face (0 = x, 1 = y, 2 = z), and whether it is that axis' high end.
    hot_axis: usize,
    hot_high: bool,
    min: [f64; 3],
}

impl CubeCase {
    /// Recognises the problem: a 3D domain with equal sides, every face at a fixed temperature,
    /// exactly one differing from the five others (which agree), one material.
    pub fn from_case(case: &Case, spec: &HeatSpec) -> Option<Self> {
        let d = case.domain;
        if d.dim() != 3 || !spec.regions.is_empty() {
            return None;
        }
        let a = d.width();
        if (d.height() - a).abs() > 1e-9 * a || (d.depth() - a).abs() > 1e-9 * a {
            return None;
        }
        let mut faces = Vec::with_capacity(6);
        for axis in 0..3 {
            for high in [false, true] {
                match spec.edges.face(axis, high)? {
                    HeatEdge::Temperature(t) => faces.push((axis, high, *t)),
                    HeatEdge::Insulated => return None,
                }
            }
        }
        let odd = |f: &(usize, bool, f64)| faces.iter().filter(|g| g.2 == f.2).count() == 1;
        let &(hot_axis, hot_high, t_hot) = faces.iter().find(|f| odd(f))?;
        let others: Vec<f64> = faces
            .iter()
            .filter(|f| (f.0, f.1) != (hot_axis, hot_high))
            .map(|f| f.2)
            .collect();
        if others.iter().any(|t| *t != others[0]) {
            return None;
        }
        Some(Self {
            reference: CubeReference {
                a,
                t_hot,
                t_cold: others[0],
            },
            hot_axis,
            hot_high,
            min: d.min.to_xyz(),
        })
    }

    /// The cube frame's (ξ, η, ζ) of the case's point p: ζ the distance from the hot face, ξ and
    /// η the other two coordinates from the cube's corner, m.
    pub fn local(&self, p: [f64; 3]) -> [f64; 3] {
        let r = [p[0] - self.min[0], p[1] - self.min[1], p[2] - self.min[2]];
        let (i, j) = match self.hot_axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let zeta = if self.hot_high {
            self.reference.a - r[self.hot_axis]
        } else {
            r[self.hot_axis]
        };
        [r[i], r[j], zeta]
    }

    /// Errors of a steady run's final state, °C: `rms_T` and `max_T` over the inner particles
    /// [`CubeReference::scored`] keeps (all but those near the hot face's edges).
    pub fn score(&self, snap: &Snapshot) -> Option<(f64, f64, usize)> {
        let t = snap.field("T")?;
        if snap.z.len() != snap.len() {
            return None;
        }
        let (mut s2, mut mx, mut n) = (0.0, 0.0f64, 0usize);
        for i in 0..snap.len() {
            let [u, v, w] = self.local([snap.x[i], snap.y[i], snap.z[i]]);
            if snap.kind[i] != ParticleKind::Fluid || !self.reference.scored(u, v, w) {
                continue;
            }
            let e = t.values[i] - self.reference.steady(u, v, w);
            s2 += e * e;
            mx = mx.max(e.abs());
            n += 1;
        }
        (n > 0).then(|| ((s2 / n as f64).sqrt(), mx, n))
    }
}

/// Errors of a heat cube run (`cases/heat_cube.json`) against the series, °C: `rms_T`, `max_T`
/// for a steady run (`run.stop = steady`) of a case [`CubeCase::from_case`] recognises; empty
/// otherwise (no transient reference in 3D).
pub fn score(case: &Case, spec: &HeatSpec, snap: &Snapshot) -> BTreeMap<String, f64> {
    if case.run.stop != StopRule::Steady {
        return BTreeMap::new();
    }
    score_steady(case, spec, snap)
}

/// [`score`] whatever the case's stop rule: the state taken as the steady one.
pub fn score_steady(case: &Case, spec: &HeatSpec, snap: &Snapshot) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    if let Some((rms, mx, _)) = CubeCase::from_case(case, spec).and_then(|c| c.score(snap)) {
        out.insert("rms_T".to_owned(), rms);
        out.insert("max_T".to_owned(), mx);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series meets its own boundary conditions and Laplace's equation: zero on the cold
    /// faces, 1 (approached linearly) at the hot face's centre as z → 0, the symmetric value
    /// 1/6 at the centre (by superposition of the six faces), and a 7-point Laplacian of O(h²)
    /// at interior points.
    #[test]
    fn the_series_satisfies_laplace_and_its_faces() {
        let c = CubeReference {
            a: 1.0,
            t_hot: 1.0,
            t_cold: 0.0,
        };
        assert!((c.steady(0.5, 0.5, 0.5) - 1.0 / 6.0).abs() < 1e-12);
        // Near the hot face's centre θ → 1 linearly in z: 1 − θ at z = 0.01 is half that at
        // 0.02 to within the O(z²) curvature (a few per cent of it).
        let (d1, d2) = (
            1.0 - c.steady(0.5, 0.5, 0.01),
            1.0 - c.steady(0.5, 0.5, 0.02),
        );
        assert!(d1 > 0.0 && (d2 / d1 - 2.0).abs() < 0.1, "{d1} {d2}");
        assert!(c.steady(0.5, 0.5, 0.999_999).abs() < 1e-5);
        assert!(c.steady(1e-7, 0.5, 0.5).abs() < 1e-6);
        let h = 1e-3;
        for &(x, y, z) in &[(0.5, 0.5, 0.3), (0.2, 0.7, 0.4), (0.8, 0.3, 0.6)] {
            let f = |dx: f64, dy: f64, dz: f64| c.steady(x + dx, y + dy, z + dz);
            let lap = (f(h, 0.0, 0.0)
                + f(-h, 0.0, 0.0)
                + f(0.0, h, 0.0)
                + f(0.0, -h, 0.0)
                + f(0.0, 0.0, h)
                + f(0.0, 0.0, -h)
                - 6.0 * f(0.0, 0.0, 0.0))
                / (h * h);
            // Truncation O(h²·T⁗) ≈ 1e-6·O(10), rounding 1e-16/h² = 1e-10: 1e-3 is generous.
            assert!(lap.abs() < 1e-3, "Laplacian {lap} at ({x}, {y}, {z})");
        }
    }
}
