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

use super::ProfileRow;
use crate::cases::heat::{HeatEdge, HeatSpec};
use crate::cases::model::{Case, Edge};
use crate::sph::snapshot::{ParticleKind, Snapshot};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Distance from the hot edge's end points inside which the scoring skips particles, as a
/// fraction of the hot edge's length (the exact solution jumps from T₁ to T₀ there): 0.2 m on the
/// unit plate, as the team's error convention says.
pub const CORNER_EXCLUSION: f64 = 0.2;

/// Series terms smaller than this fraction of ΔT are dropped (e⁻⁴⁰ ≈ 4e-18 < 1e-17).
const TERM_CUTOFF: f64 = 1e-17;

/// Exponent past which a decaying term e^{−x} is below [`TERM_CUTOFF`].
const CUT_EXPONENT: f64 = 40.0;

/// erfc(x) < 1e-17 for x ≥ 6.2 (erfc(6.2) ≈ 2.1e-18).
const ERFC_CUT_ARGUMENT: f64 = 6.2;

/// The transient switches from images to the eigen series at τ = αt/(ab) = 0.02: there the
/// eigen series needs ≈ 1.6/τ = 80 terms and the image form, on the unit plate, a handful of
/// modes of two half-line terms each.
pub const EIGEN_SWITCH: f64 = 0.02;

/// Last ξ-mode the image form sums. Reached only when both kη ≤ 40 and αk²t ≤ 40 hold up to
/// m = 200 001, i.e. η < 6.4e-5·a and αt < 1e-10·a² together (a point within a hair of the hot
/// edge at essentially t = 0, where T is within the neglected tail
/// Σ_{m>M} 4ΔT/(mπ)·e^{−kη} of T₁); particles never sit there.
const MAX_MODE: u32 = 200_001;

/// The half-line solution for A = 1 (Carslaw & Jaeger 1959, §2.5 Eq. (5) with the k² sink):
/// ĥ(z, t) = ½[e^{−kz} erfc(z/(2√(αt)) − k√(αt)) + e^{kz} erfc(z/(2√(αt)) + k√(αt))] solves
/// ĥ_t = α(ĥ_zz − k²ĥ), ĥ(0, t) = 1, ĥ(z, 0) = 0, ĥ → e^{−kz} as t → ∞, 0 ≤ ĥ ≤ e^{−kz}.
/// `sq` = √(αt), m. Both products are formed as exp(−z²/(4αt) − k²αt)·erfcx(w) (the exponents
/// combine exactly), so e^{kz} never overflows; for a negative first argument,
/// erfc(w) = 2 − erfc(−w).
pub fn half_line(z: f64, k: f64, sq: f64) -> f64 {
    let w1 = z / (2.0 * sq) - k * sq;
    let w2 = z / (2.0 * sq) + k * sq;
    let g = (-(z * z) / (4.0 * sq * sq) - k * k * sq * sq).exp();
    let first = if w1 >= 0.0 {
        g * erfcx(w1)
    } else {
        2.0 * (-k * z).exp() - g * erfcx(-w1)
    };
    0.5 * (first + g * erfcx(w2))
}

/// The scaled complementary error function erfcx(x) = e^{x²} erfc(x) for x ≥ 0.
///
/// Below x = 26, libm's erfc (accurate to about an ulp) times e^{x²}, whose relative error is
/// x²·ε ≤ 1.5e-13 from rounding x²; from 26 on (where erfc nears the bottom of the f64 range)
/// the asymptotic series 1/(x√π)·Σ (−1)ⁿ (2n−1)!!/(2x²)ⁿ, whose first omitted term (n = 6) is
/// 10395/(2·26²)⁶ ≈ 1.6e-15 of the sum there.
pub fn erfcx(x: f64) -> f64 {
    if x < 26.0 {
        return libm::erfc(x) * (x * x).exp();
    }
    let r = 1.0 / (2.0 * x * x);
    let mut term = 1.0;
    let mut sum = 1.0;
    for n in 1..6 {
        term *= -((2 * n - 1) as f64) * r;
        sum += term;
    }
    sum / (x * std::f64::consts::PI.sqrt())
}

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
    /// Recognises the problem: a 2D domain, all four edges at fixed temperatures, exactly one
    /// differing from the other three, uniform material. (The transient also needs T(0) = T₀:
    /// see [`Self::transient_applies`].)
    pub fn from_case(case: &Case, spec: &HeatSpec) -> Option<Self> {
        if !spec.regions.is_empty() || case.domain.dim() != 2 {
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
            min: case.domain.min.to_xy(),
            max: case.domain.max.to_xy(),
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
        self.steady_counted(x, y).0
    }

    /// [`Self::steady`] and the number of series terms it evaluated.
    ///
    /// The semi-infinite strip (b → ∞) sums in closed form,
    /// Σ_{m odd} (4/(mπ)) sin(mθ) rᵐ = (2/π) atan(2r sin θ/(1 − r²)) with θ = πξ/a, r = e^{−πη/a}
    /// (Gradshteyn & Ryzhik 1.448.2), i.e. (2/π) atan(sin θ / sinh(πη/a)); what the finite depth
    /// adds, sinh(k(b−η))/sinh(kb) − e^{−kη} = −e^{−k(2b−η)}(1 − e^{−2kη})/(1 − e^{−2kb}), is at
    /// most e^{−kb} in size, so the remaining series stops at kb ≈ 40: about 20a/(πb) terms
    /// whatever η is (the old series needed 20a/(πη) and was cut at m = 200 001 near the edge).
    pub fn steady_counted(&self, x: f64, y: f64) -> (f64, u64) {
        let (xi, eta, a, b) = self.local(x, y);
        let dt = self.t1 - self.t0;
        if eta <= 0.0 {
            return (self.t1, 0);
        }
        if eta >= b {
            return (self.t0, 0);
        }
        let strip = 2.0 / PI * (PI * xi / a).sin().atan2((PI * eta / a).sinh());
        let mut u = dt * strip;
        let mut terms = 1u64;
        let mut m = 1u32;
        loop {
            let k = m as f64 * PI / a;
            let far = (-k * (2.0 * b - eta)).exp();
            if far < TERM_CUTOFF {
                break;
            }
            let corr = -far * (-(-2.0 * k * eta).exp_m1()) / (-(-2.0 * k * b).exp_m1());
            u += 4.0 * dt / (m as f64 * PI) * (k * xi).sin() * corr;
            terms += 1;
            m += 2;
        }
        (self.t0 + u, terms)
    }

    /// Exact temperature at (x, y) and time t > 0 from T₀ everywhere at t = 0, °C.
    ///
    /// The eigen (n-)series when τ = αt/(ab) ≥ [`EIGEN_SWITCH`], the method-of-images form
    /// otherwise ([`Self::transient_images`]); both are exact, and both stay cheap on their side
    /// of the switch (see [`Self::transient_counted`]).
    pub fn transient(&self, x: f64, y: f64, t: f64) -> f64 {
        self.transient_counted(x, y, t).0
    }

    /// [`Self::transient`] and the number of series terms it evaluated.
    ///
    /// Cost per point: the eigen series keeps the (m odd, n) with απ²(m²/a² + n²/b²)t ≤ 40, a
    /// quarter ellipse of ≈ 10ab/(π·αt)/2 ≈ 1.6/τ terms (≤ 80 at the switch), plus the steady
    /// series' ≈ 20a/(πb). The image form keeps the modes with kη ≤ 40 and αk²t ≤ 40, at most
    /// min(20a/(πη), a√(10/(αt))/π) + 1 of them, each with 2(J + 1) half-line terms,
    /// J ≤ min(20/(kb), 6.2√(αt)/b) — bounded by the aspect ratio at τ < 0.02, and never
    /// growing as t → 0.
    pub fn transient_counted(&self, x: f64, y: f64, t: f64) -> (f64, u64) {
        let (_, _, a, b) = self.local(x, y);
        if self.alpha * t / (a * b) >= EIGEN_SWITCH {
            self.transient_eigen(x, y, t)
        } else {
            self.transient_images(x, y, t)
        }
    }

    /// The transient by separation of variables (module docs): u_steady − Σ_m Σ_n B_mn …,
    /// terms with α(k² + s²)t > 40 (below e⁻⁴⁰ ≈ 4e-18 of the leading one) dropped. Exact for
    /// every t > 0 but costs ≈ 1.6ab/(αt) terms: use it for large t only. Returns the value, °C,
    /// and the terms evaluated.
    pub fn transient_eigen(&self, x: f64, y: f64, t: f64) -> (f64, u64) {
        let (xi, eta, a, b) = self.local(x, y);
        let dt = self.t1 - self.t0;
        if t <= 0.0 || eta >= b {
            return (self.t0, 0);
        }
        let (steady, mut terms) = self.steady_counted(x, y);
        if eta <= 0.0 {
            return (steady, terms);
        }
        let mut w = 0.0;
        let mut m = 1u32;
        loop {
            let k = m as f64 * PI / a;
            if self.alpha * k * k * t > CUT_EXPONENT {
                break;
            }
            let am = 4.0 * dt / (m as f64 * PI) * (k * xi).sin();
            let mut n = 1u32;
            loop {
                let s = n as f64 * PI / b;
                let e = self.alpha * (k * k + s * s) * t;
                if e > CUT_EXPONENT {
                    break;
                }
                w += am * (2.0 / b) * s / (k * k + s * s) * (s * eta).sin() * (-e).exp();
                terms += 1;
                n += 1;
            }
            m += 2;
        }
        (steady - w, terms)
    }

    /// The transient by the method of images, exact for every t > 0 and cheap for small t
    /// (Carslaw & Jaeger 1959, §2.7 and §14.2's images). Per ξ-mode m (k = mπ/a,
    /// A_m = 4ΔT/(mπ)) the η-problem c_t = α(c_ηη − k²c), c(0, t) = A_m, c(b, t) = 0,
    /// c(η, 0) = 0 has c = A_m Σ_{j≥0} [ĥ(2jb + η) − ĥ(2(j+1)b − η)] with the half-line
    /// solution [`half_line`]. The sum is written as u_steady − Σ_m sin(kξ)·d_m with
    /// d_m = A_m sinh(k(b−η))/sinh(kb) − c_m: by the maximum principle (e^{αk²t}d_m solves the
    /// heat equation with zero ends and data in [0, A_m]) 0 ≤ d_m ≤ A_m·min(e^{−kη}, e^{−αk²t}),
    /// so the modes stop where either exponent passes 40. Image pairs stop where the bound
    /// ĥ(z) ≤ min(e^{−kz}, erfc(z/(2√(αt)))) falls below 1e-17 (the tail of the alternating,
    /// decreasing image sum is below its first dropped term). Returns the value, °C, and the
    /// terms evaluated.
    pub fn transient_images(&self, x: f64, y: f64, t: f64) -> (f64, u64) {
        let (xi, eta, a, b) = self.local(x, y);
        let dt = self.t1 - self.t0;
        if t <= 0.0 || eta >= b {
            return (self.t0, 0);
        }
        let (steady, mut terms) = self.steady_counted(x, y);
        if eta <= 0.0 {
            return (steady, terms);
        }
        let sq = (self.alpha * t).sqrt();
        let mut w = 0.0;
        let mut m = 1u32;
        while m <= MAX_MODE {
            let k = m as f64 * PI / a;
            if k * eta > CUT_EXPONENT || self.alpha * k * k * t > CUT_EXPONENT {
                break;
            }
            let negligible = |z: f64| k * z > CUT_EXPONENT || z / (2.0 * sq) > ERFC_CUT_ARGUMENT;
            let mut c = 0.0;
            let mut j = 0u32;
            loop {
                let z1 = 2.0 * j as f64 * b + eta;
                if negligible(z1) {
                    break;
                }
                c += half_line(z1, k, sq);
                terms += 1;
                let z2 = 2.0 * (j + 1) as f64 * b - eta;
                if negligible(z2) {
                    break;
                }
                c -= half_line(z2, k, sq);
                terms += 1;
                j += 1;
            }
            let ratio =
                (-k * eta).exp() * (-(-2.0 * k * (b - eta)).exp_m1()) / (-(-2.0 * k * b).exp_m1());
            let am = 4.0 * dt / (m as f64 * PI);
            w += am * (k * xi).sin() * (ratio - c);
            m += 2;
        }
        (steady - w, terms)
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

/// The temperature profile along the centre line perpendicular to the hot edge: the inner
/// particles within one spacing `dx` (m) of it, as profile rows `T_vs_d` (distance from the hot
/// edge, m; SPH and exact temperature, °C), ordered by distance. `exact` is the reference the
/// case is scored against (steady, or the transient at the snapshot's time).
pub fn centre_line_profile(
    r: &PlateReference,
    snap: &Snapshot,
    dx: f64,
    exact: impl Fn(f64, f64) -> f64,
) -> Vec<ProfileRow> {
    let Some(t) = snap.field("T") else {
        return Vec::new();
    };
    let mut rows: Vec<ProfileRow> = (0..snap.len())
        .filter(|&i| {
            snap.kind[i] == ParticleKind::Fluid
                && r.distance_from_centre_line(snap.x[i], snap.y[i]) < dx
        })
        .map(|i| {
            let (x, y) = (snap.x[i], snap.y[i]);
            let (_, eta, _, _) = r.local(x, y);
            ("T_vs_d".to_owned(), eta, t.values[i], exact(x, y))
        })
        .collect();
    rows.sort_by(|a, b| a.1.total_cmp(&b.1));
    rows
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
