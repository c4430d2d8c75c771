//! Steady conduction in a cube of side a: the face z = 0 at T₁, the other five faces at T₀. By
//! separation of variables (Carslaw & Jaeger 1959, §6.3, the rectangular parallelepiped), with
//! θ = (T − T₀)/(T₁ − T₀),
//!
//! θ(x, y, z) = Σ_{m, n odd} 16/(π² m n) · sin(mπx/a) · sin(nπy/a) · sinh(k(a − z))/sinh(ka),
//! k = π√(m² + n²)/a,
//!
//! the double Fourier sine series of θ = 1 on the hot face times the decaying sinh. The sinh
//! ratio is evaluated as e^{−kz}(1 − e^{−2k(a−z)})/(1 − e^{−2ka}), which never overflows.
//!
//! From θ = 0 everywhere at t = 0 (the hot face switched on), with τ = αt/a² and (u, v, w) the
//! position over a,
//!
//! θ(t) = θ_steady − Σ_{m, n odd} Σ_{p ≥ 1} 16/(π² m n) · 2pπ/(K² + p²π²)
//!        · sin(mπu) sin(nπv) sin(pπw) · e^{−(K² + p²π²)τ},  K = π√(m² + n²),
//!
//! the eigenfunction expansion of the difference from the steady state (2pπ/(K² + p²π²) is the
//! sine coefficient of sinh(K(1 − w))/sinh(K) on [0, 1], as in the plate's series:
//! `super::heat_plate`).

use crate::cases::heat::{HeatEdge, HeatSpec};
use crate::cases::model::{Case, StopRule};
use crate::sph::snapshot::{ParticleKind, Snapshot};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Terms whose decay e^{−kz} is below this are dropped (e⁻⁴⁰ ≈ 4·10⁻¹⁸ of ΔT).
const DECAY_CUTOFF: f64 = 40.0;

/// Earliest τ = αt/a² the transient series is summed for: there it needs
/// about ¼·(40/(π²τ))^{3/2} ≈ 2000 terms per point (every term with decay e^{−40} or more); earlier
/// states are not scored.
pub const TRANSIENT_MIN_TAU: f64 = 0.01;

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

    /// The temperature at (x, y, z) at time t (s) after the hot face was switched on, °C, in a
    /// material of diffusivity `alpha` (m²/s) that was at T₀ throughout: the series of the module
    /// doc. `None` before [`TRANSIENT_MIN_TAU`].
    pub fn transient(&self, x: f64, y: f64, z: f64, alpha: f64, t: f64) -> Option<f64> {
        let a = self.a;
        let tau = alpha * t / (a * a);
        // (A NaN time or diffusivity fails this too.)
        if tau.is_nan() || tau < TRANSIENT_MIN_TAU {
            return None;
        }
        let steady = self.steady(x, y, z);
        let (u, v, w) = (x / a, y / a, z / a);
        if !(u > 0.0 && u < 1.0 && v > 0.0 && v < 1.0 && w > 0.0 && w < 1.0) {
            return Some(steady);
        }
        // Terms with (m² + n² + p²)π²τ > DECAY_CUTOFF are dropped.
        let limit = DECAY_CUTOFF / (PI * PI * tau);
        let top = limit.sqrt().ceil() as usize + 1;
        let sines = |t: f64| -> Vec<f64> { (0..=top).map(|k| (k as f64 * PI * t).sin()).collect() };
        let (su, sv, sw) = (sines(u), sines(v), sines(w));
        let mut sum = 0.0;
        let mut m = 1;
        while ((m * m) as f64) < limit {
            let mut n = 1;
            while ((m * m + n * n) as f64) < limit {
                let k2 = PI * PI * (m * m + n * n) as f64;
                let amn = 16.0 / (PI * PI * (m * n) as f64) * su[m] * sv[n];
                let mut p = 1;
                while ((m * m + n * n + p * p) as f64) < limit {
                    let pp = p as f64 * PI;
                    sum += amn * 2.0 * pp / (k2 + pp * pp) * sw[p] * (-(k2 + pp * pp) * tau).exp();
                    p += 1;
                }
                n += 2;
            }
            m += 2;
        }
        Some(steady - (self.t_hot - self.t_cold) * sum)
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
    /// Thermal diffusivity, m²/s.
    pub alpha: f64,
    /// Whether the case starts at T₀ throughout (what the transient series assumes).
    pub starts_cold: bool,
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
            alpha: spec.material.diffusivity(),
            starts_cold: spec.initial_temperature == others[0],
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

    /// Errors of a steady run's final state, °C: (RMS, max, count) over the inner particles
    /// [`CubeReference::scored`] keeps (all but those near the hot face's edges).
    pub fn score(&self, snap: &Snapshot) -> Option<(f64, f64, usize)> {
        self.score_against(snap, |u, v, w| Some(self.reference.steady(u, v, w)))
    }

    /// [`Self::score`] against the transient series at the snapshot's time; `None` when the case
    /// does not start at T₀ or the time is before [`TRANSIENT_MIN_TAU`].
    pub fn score_transient(&self, snap: &Snapshot) -> Option<(f64, f64, usize)> {
        if !self.starts_cold {
            return None;
        }
        let t = snap.time;
        self.score_against(snap, |u, v, w| {
            self.reference.transient(u, v, w, self.alpha, t)
        })
    }

    fn score_against(
        &self,
        snap: &Snapshot,
        exact: impl Fn(f64, f64, f64) -> Option<f64>,
    ) -> Option<(f64, f64, usize)> {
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
            let e = t.values[i] - exact(u, v, w)?;
            s2 += e * e;
            mx = mx.max(e.abs());
            n += 1;
        }
        (n > 0).then(|| ((s2 / n as f64).sqrt(), mx, n))
    }
}

/// Errors of a heat cube run (`cases/heat_cube.json`) against the series, °C: `rms_T`, `max_T`,
/// for a case [`CubeCase::from_case`] recognises — against the steady series for
/// `run.stop = steady`, else against the transient one at the state's time (from
/// [`TRANSIENT_MIN_TAU`] on, for a case that starts at T₀); empty otherwise.
pub fn score(case: &Case, spec: &HeatSpec, snap: &Snapshot) -> BTreeMap<String, f64> {
    if case.run.stop == StopRule::Steady {
        return score_steady(case, spec, snap);
    }
    let mut out = BTreeMap::new();
    if let Some((rms, mx, _)) =
        CubeCase::from_case(case, spec).and_then(|c| c.score_transient(snap))
    {
        out.insert("rms_T".to_owned(), rms);
        out.insert("max_T".to_owned(), mx);
    }
    out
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

    /// The transient series solves the heat equation and meets its limits: θ_t = α∇²θ by
    /// finite differences at interior points (truncation O(δ²) of a field whose derivatives are
    /// O(10): 1e-4 of the terms' size is generous, a wrong coefficient or exponent is off by
    /// O(1)); the steady series once the transient has decayed (τ = 3: e^{−3π²·3} ≈ 1e-39); the
    /// far faces still at T₀ at the first scored time (the centre is 0.5 a from the hot face,
    /// ≈ 5 diffusion lengths √(ατ)·a: erfc(2.5) ≈ 4e-4).
    #[test]
    fn the_transient_series_solves_the_heat_equation_and_meets_its_limits() {
        let c = CubeReference {
            a: 1.0,
            t_hot: 1.0,
            t_cold: 0.0,
        };
        let alpha = 1e-4;
        let at = |tau: f64| tau / alpha;
        assert!(c
            .transient(0.5, 0.5, 0.5, alpha, at(0.5 * TRANSIENT_MIN_TAU))
            .is_none());
        let centre = c
            .transient(0.5, 0.5, 0.5, alpha, at(TRANSIENT_MIN_TAU))
            .unwrap();
        assert!(
            centre.abs() < 1e-3,
            "centre at the first scored time: {centre}"
        );
        for &(x, y, z) in &[(0.5, 0.5, 0.1), (0.3, 0.6, 0.25), (0.8, 0.2, 0.5)] {
            let late = c.transient(x, y, z, alpha, at(3.0)).unwrap();
            assert!((late - c.steady(x, y, z)).abs() < 1e-12, "late {late}");
            let t = at(0.03);
            let (d, dt) = (1e-3, at(1e-5));
            let f = |dx: f64, dy: f64, dz: f64, dtt: f64| {
                c.transient(x + dx, y + dy, z + dz, alpha, t + dtt).unwrap()
            };
            let lap = (f(d, 0.0, 0.0, 0.0)
                + f(-d, 0.0, 0.0, 0.0)
                + f(0.0, d, 0.0, 0.0)
                + f(0.0, -d, 0.0, 0.0)
                + f(0.0, 0.0, d, 0.0)
                + f(0.0, 0.0, -d, 0.0)
                - 6.0 * f(0.0, 0.0, 0.0, 0.0))
                / (d * d);
            let rate = (f(0.0, 0.0, 0.0, dt) - f(0.0, 0.0, 0.0, -dt)) / (2.0 * dt);
            let scale = (alpha * lap).abs().max(rate.abs()).max(1e-9);
            assert!(
                (rate - alpha * lap).abs() < 1e-4 * scale + 1e-9,
                "θ_t {rate} vs α∇²θ {} at ({x}, {y}, {z})",
                alpha * lap
            );
            // Not a trivial check: the field is still changing there.
            assert!(rate.abs() > 1e-7, "θ_t {rate} at ({x}, {y}, {z})");
        }
    }
}
