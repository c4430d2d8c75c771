//! Exact solutions for conduction in a rectangle with one edge at T₁ and the other three at T₀
//! (Carslaw & Jaeger 1959, §5.4; separation of variables), and the scoring of heat runs.
//!
//! In coordinates ξ along the hot edge (length a) and η away from it (plate depth b), with
//! u = T − T₀ and ΔT = T₁ − T₀:
//!
//! * steady: u(ξ, η) = Σ_{m odd} (4ΔT/(mπ)) sin(mπξ/a) · sinh(mπ(b − η)/a) / sinh(mπb/a);
//! * transient from T = T₀ everywhere at t = 0:
//!   u(ξ, η, t) = u_steady − Σ_{m odd} Σ_{n ≥ 1} B_mn sin(mπξ/a) sin(nπη/b) e^{−απ²(m²/a² + n²/b²)t},
//!   B_mn = (4ΔT/(mπ)) · (2/b) · s/(k² + s²), k = mπ/a, s = nπ/b
//!   (the sine coefficients of the steady profile, obtained by integrating g″ = k²g by parts).

use crate::cases::heat::{HeatEdge, HeatSpec};
use crate::cases::model::{Case, Edge};
use crate::sph::snapshot::{ParticleKind, Snapshot};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Distance from the hot edge's end points inside which the scoring skips particles, as a
/// fraction of the hot edge's length (the exact solution jumps from T₁ to T₀ there): 0.2 m on the
/// unit plate, as the team's error convention says.
pub const CORNER_EXCLUSION: f64 = 0.2;

/// The plate problem a case poses, if it is the one-hot-edge problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateReference {
    hot: Edge,
    min: [f64; 2],
    max: [f64; 2],
    t0: f64,
    t1: f64,
    /// Thermal diffusivity, m²/s.
    pub alpha: f64,
}

impl PlateReference {
    /// Recognises the problem: all four edges at fixed temperatures, exactly one differing from
    /// the other three, uniform material. (The transient also needs T(0) = T₀: see
    /// [`Self::transient_applies`].)
    pub fn from_case(case: &Case, spec: &HeatSpec) -> Option<Self> {
        if !spec.regions.is_empty() {
            return None;
        }
        let mut temps = Vec::new();
        for e in Edge::ALL {
            match spec.edges.get(e) {
                HeatEdge::Temperature(value) => temps.push((e, *value)),
                HeatEdge::Insulated => return None,
            }
        }
        let hot = temps
            .iter()
            .find(|(e, v)| temps.iter().filter(|(f, w)| f != e && w == v).count() == 0)
            .copied()?;
        let others: Vec<f64> = temps.iter().filter(|t| t.0 != hot.0).map(|t| t.1).collect();
        if others.iter().any(|v| *v != others[0]) {
            return None;
        }
        Some(Self {
            hot: hot.0,
            min: case.domain.min,
            max: case.domain.max,
            t0: others[0],
            t1: hot.1,
            alpha: spec.material.diffusivity(),
        })
    }

    /// Whether the transient series applies (initial temperature equals T₀).
    pub fn transient_applies(&self, spec: &HeatSpec) -> bool {
        spec.initial_temperature == self.t0
    }

    /// (ξ, η, a, b): position along and away from the hot edge, and the two side lengths, m.
    fn local(&self, x: f64, y: f64) -> (f64, f64, f64, f64) {
        let (w, h) = (self.max[0] - self.min[0], self.max[1] - self.min[1]);
        match self.hot {
            Edge::Bottom => (x - self.min[0], y - self.min[1], w, h),
            Edge::Top => (x - self.min[0], self.max[1] - y, w, h),
            Edge::Left => (y - self.min[1], x - self.min[0], h, w),
            Edge::Right => (y - self.min[1], self.max[0] - x, h, w),
        }
    }

    /// Exact steady temperature at (x, y), °C.
    pub fn steady(&self, x: f64, y: f64) -> f64 {
        let (xi, eta, a, b) = self.local(x, y);
        let dt = self.t1 - self.t0;
        if eta <= 0.0 {
            return self.t1;
        }
        let mut u = 0.0;
        let mut m = 1u32;
        loop {
            let k = m as f64 * PI / a;
            // sinh(k(b−η))/sinh(kb) without overflow.
            let decay = (-k * eta).exp();
            if decay < 1e-17 || m > 200_001 {
                break;
            }
            let ratio = decay * (1.0 - (-2.0 * k * (b - eta)).exp()) / (1.0 - (-2.0 * k * b).exp());
            u += 4.0 * dt / (m as f64 * PI) * (k * xi).sin() * ratio;
            m += 2;
        }
        self.t0 + u
    }

    /// Exact temperature at (x, y) and time t > 0 from T₀ everywhere at t = 0, °C.
    pub fn transient(&self, x: f64, y: f64, t: f64) -> f64 {
        let (xi, eta, a, b) = self.local(x, y);
        let dt = self.t1 - self.t0;
        let steady = self.steady(x, y);
        if t <= 0.0 {
            return self.t0;
        }
        // Terms with απ²(m²/a² + n²/b²)t > 40 are below e⁻⁴⁰ ≈ 4e-18 of the leading one.
        let lim = 40.0 / (self.alpha * PI * PI * t);
        let m_max = (lim.sqrt() * a).ceil() as u32 + 1;
        let n_max = (lim.sqrt() * b).ceil() as u32 + 1;
        let mut w = 0.0;
        let mut m = 1u32;
        while m <= m_max {
            let k = m as f64 * PI / a;
            let am = 4.0 * dt / (m as f64 * PI) * (k * xi).sin();
            for n in 1..=n_max {
                let s = n as f64 * PI / b;
                let e = self.alpha * (k * k + s * s) * t;
                if e > 40.0 {
                    break;
                }
                w += am * (2.0 / b) * s / (k * k + s * s) * (s * eta).sin() * (-e).exp();
            }
            m += 2;
        }
        steady - w
    }

    /// Whether a point is scored (farther than the exclusion radius from the hot edge's ends).
    pub fn scored(&self, x: f64, y: f64) -> bool {
        let (xi, eta, a, _) = self.local(x, y);
        let r = CORNER_EXCLUSION * a;
        let d0 = (xi * xi + eta * eta).sqrt();
        let d1 = ((a - xi) * (a - xi) + eta * eta).sqrt();
        d0 > r && d1 > r
    }

    /// Distance of (x, y) from the plate's centre line perpendicular to the hot edge, m.
    pub fn distance_from_centre_line(&self, x: f64, y: f64) -> f64 {
        let (xi, _, a, _) = self.local(x, y);
        (xi - 0.5 * a).abs()
    }
}

/// RMS and max of (SPH − exact) over the scored inner particles.
fn rms_max(
    snap: &Snapshot,
    exact: impl Fn(f64, f64) -> f64,
    keep: impl Fn(f64, f64) -> bool,
) -> Option<(f64, f64)> {
    let t = snap.field("T")?;
    let (mut s2, mut mx, mut n) = (0.0, 0.0f64, 0usize);
    for i in 0..snap.len() {
        if snap.kind[i] != ParticleKind::Fluid || !keep(snap.x[i], snap.y[i]) {
            continue;
        }
        let e = t.values[i] - exact(snap.x[i], snap.y[i]);
        s2 += e * e;
        mx = mx.max(e.abs());
        n += 1;
    }
    (n > 0).then(|| ((s2 / n as f64).sqrt(), mx))
}

/// Errors of a heat run's final state against the exact solution, °C, keyed by name:
/// `rms_T`, `max_T` (scored particles: all inner particles except near the hot edge's ends), and
/// for transient runs `rms_T_centre_line` (inner particles within one spacing of the centre line).
pub fn score(
    case: &Case,
    spec: &HeatSpec,
    snap: &Snapshot,
    steady: bool,
    dx: f64,
) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    let Some(r) = PlateReference::from_case(case, spec) else {
        return out;
    };
    if steady {
        if let Some((rms, mx)) = rms_max(snap, |x, y| r.steady(x, y), |x, y| r.scored(x, y)) {
            out.insert("rms_T".to_owned(), rms);
            out.insert("max_T".to_owned(), mx);
        }
    } else if r.transient_applies(spec) {
        let t = snap.time;
        if let Some((rms, mx)) = rms_max(snap, |x, y| r.transient(x, y, t), |x, y| r.scored(x, y)) {
            out.insert("rms_T".to_owned(), rms);
            out.insert("max_T".to_owned(), mx);
        }
        if let Some((rms, _)) = rms_max(
            snap,
            |x, y| r.transient(x, y, t),
            |x, y| r.distance_from_centre_line(x, y) < dx,
        ) {
            out.insert("rms_T_centre_line".to_owned(), rms);
        }
    }
    out
}
