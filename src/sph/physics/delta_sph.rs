//! δ-SPH density diffusion (Molteni & Colagrossi 2009, Eq. 8; Antuono et al. 2010):
//! dρ_a/dt += δ h c₀ · 2 Σ_b V_b (ρ_b − ρ_a)(x_ba·∇_a W_ab)/(r² + ε²),
//! δ ≈ 0.1 dimensionless, h m, c₀ m/s, V_b m². Fluid–fluid pairs only.
//!
//! `f_ab` is x_ab·∇_a W_ab (≤ 0), so x_ba·∇_a W_ab = −f_ab.

/// `inv_r2_eps` = 1/(r² + ε²) (1/m²), shared with the pair's other terms (no division here).
#[inline]
pub fn pair(delta_h_c0: f64, v_b: f64, rho_a: f64, rho_b: f64, f_ab: f64, inv_r2_eps: f64) -> f64 {
    2.0 * delta_h_c0 * v_b * (rho_b - rho_a) * (-f_ab) * inv_r2_eps
}

/// The hydrostatic part of ρ_b − ρ_a that the diffusion must leave alone under gravity
/// (Fourtakas et al. 2019, Eq. 13): ρ^H_ba = ρ₀[(ρ₀ g·x_ba / B + 1)^{1/γ} − 1], kg/m³, with
/// g·x_ba (m²/s²) the body-force potential difference from a to b. Without it δ-SPH diffuses
/// the hydrostatic stratification where the kernel is truncated (walls, free surface).
///
/// Within a kernel support u = ρ₀ g·x_ba / B is small (u = γ g r / c₀²: the 2D dam break of
/// DualSPHysics |u| ≤ 3·10⁻⁴, its 3D `CaseDambreak` with h = √3 dp up to 1.7·10⁻³), so for
/// |u| ≤ 10⁻² the power is its binomial series (1 + u)^{1/γ} − 1 = Σ_{k=1..8} C(1/γ, k) uᵏ:
/// for 0 < 1/γ ≤ 1, |C(1/γ, k)| ≤ (1/γ)/k, so the truncation |C(1/γ, 9)||u|⁹ is below u⁸/9 ≤
/// 1.2·10⁻¹⁷ of the leading term u/γ, i.e. rounding — a few multiplications instead of a
/// `powf` per pair (with the 10⁻³ switch of five terms, a quarter of the 3D dam break's pairs
/// took two `powf`: 14 % of its step time, `perf record`).
#[inline]
pub fn hydrostatic_difference(rho0: f64, b: f64, gamma: f64, g_dot_xba: f64) -> f64 {
    Hydrostatic::new(rho0, b, gamma).difference(g_dot_xba)
}

/// Terms of the binomial series in [`Hydrostatic`].
const SERIES_TERMS: usize = 8;

/// |u| up to which [`Hydrostatic`] sums the series instead of calling `powf`.
const SERIES_LIMIT: f64 = 1e-2;

/// The smallest (ρ₀ + ρ^H)/ρ₀ the closed form is evaluated at (1 + u floored): keeps the
/// hydrostatic density positive however far a pair reaches up a column, dimensionless.
const MIN_RATIO: f64 = 1e-6;

/// [`hydrostatic_difference`] with everything that depends only on the scene (ρ₀/B, 1/γ, the
/// series coefficients) computed once, for the pair loop: no division per pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hydrostatic {
    rho0: f64,
    rho0_over_b: f64,
    inv_gamma: f64,
    linear: bool,
    /// γ ≥ 1, where the series' truncation bound holds (else `powf` always).
    series: bool,
    /// C(1/γ, k) for k = 1 … 8.
    c: [f64; SERIES_TERMS],
}

impl Hydrostatic {
    /// ρ₀ kg/m³, B Pa, γ.
    pub fn new(rho0: f64, b: f64, gamma: f64) -> Self {
        let n = 1.0 / gamma;
        let mut c = [0.0; SERIES_TERMS];
        let mut ck = 1.0;
        for (k, slot) in c.iter_mut().enumerate() {
            // C(n, k) = C(n, k − 1)(n − k + 1)/k
            ck *= (n - k as f64) / (k as f64 + 1.0);
            *slot = ck;
        }
        Self {
            rho0,
            rho0_over_b: rho0 / b,
            inv_gamma: n,
            linear: gamma == 1.0,
            series: gamma >= 1.0,
            c,
        }
    }

    /// ρ^H_ba, kg/m³, for g·x_ba in m²/s².
    #[inline]
    pub fn difference(&self, g_dot_xba: f64) -> f64 {
        let u = self.rho0_over_b * g_dot_xba;
        if self.linear {
            return self.linear_difference(u);
        }
        if self.series && u.abs() <= SERIES_LIMIT {
            let (even, odd) = self.series(u);
            return self.rho0 * (even + odd);
        }
        let s = (u + 1.0).max(MIN_RATIO);
        self.rho0 * (s.powf(self.inv_gamma) - 1.0)
    }

    /// (ρ^H_ba, ρ^H_ab) of one pair: for g·x_ba and for g·x_ab = −g·x_ba, the two sides of a
    /// pair evaluated once. In the series branch both come from the even and odd parts of one
    /// polynomial, (1 ± u)^{1/γ} − 1 = E(u) ± O(u).
    /// Inlined in the pair loop (the compiler had kept it a call: 5 % of the 3D dam break's
    /// step), the linear equation of state (γ = 1) included; the closed form of γ ≠ 1 outside
    /// the series' range stays out of line.
    #[inline(always)]
    pub fn difference_pair(&self, g_dot_xba: f64) -> (f64, f64) {
        let u = self.rho0_over_b * g_dot_xba;
        if self.linear {
            // ρ₀ g·x_ab / B = −u exactly (negation is exact), as `difference(−g·x_ba)` has it.
            return (self.linear_difference(u), self.linear_difference(-u));
        }
        if !self.series || u.abs() > SERIES_LIMIT {
            return self.difference_pair_closed(g_dot_xba);
        }
        let (even, odd) = self.series(u);
        (self.rho0 * (even + odd), self.rho0 * (even - odd))
    }

    /// ρ^H of the linear equation of state (γ = 1), kg/m³: ρ₀·u with u = ρ₀ g·x_ba / B, floored
    /// as the closed form is.
    #[inline(always)]
    fn linear_difference(&self, u: f64) -> f64 {
        self.rho0 * u.max(MIN_RATIO - 1.0)
    }

    /// [`Self::difference_pair`] outside the series' range: [`Self::difference`] twice.
    #[inline(never)]
    #[cold]
    fn difference_pair_closed(&self, g_dot_xba: f64) -> (f64, f64) {
        (self.difference(g_dot_xba), self.difference(-g_dot_xba))
    }

    /// The even and odd parts of Σ_{k=1..8} C(1/γ, k) uᵏ (Horner in u²).
    #[inline(always)]
    fn series(&self, u: f64) -> (f64, f64) {
        let c = &self.c;
        let u2 = u * u;
        let even = u2 * (c[1] + u2 * (c[3] + u2 * (c[5] + u2 * c[7])));
        let odd = u * (c[0] + u2 * (c[2] + u2 * (c[4] + u2 * c[6])));
        (even, odd)
    }
}

#[cfg(test)]
mod tests {
    use super::{hydrostatic_difference, pair, Hydrostatic};

    /// Molteni & Colagrossi's term written out: 2δhc₀ V_b (ρ_b − ρ_a)(x_ba·∇W)/(r² + ε²), to
    /// rounding (1e-14 relative), and zero for equal densities.
    #[test]
    fn pair_equals_the_written_out_term() {
        let (dhc, vb, ra, rb, f, r2e) = (0.1 * 0.014 * 88.0, 1e-4, 1003.0, 997.5, -40.0, 2.0e-4);
        let got = pair(dhc, vb, ra, rb, f, 1.0 / r2e);
        let want = 2.0 * dhc * vb * (rb - ra) * (-f) / r2e;
        assert!((got - want).abs() <= 1e-14 * want.abs(), "{got} vs {want}");
        assert_eq!(pair(dhc, vb, ra, ra, f, 1.0 / r2e), 0.0);
    }

    /// Both sides of a pair at once equal two separate evaluations, to 1e-14 relative (the
    /// even/odd split sums the same series terms in another order), in and out of the series
    /// branch, and exactly for γ = 1.
    #[test]
    fn pair_sides_equal_two_evaluations() {
        for (gamma, b) in [(7.0, 1.116e6), (1.0, 1.0e5)] {
            let hy = Hydrostatic::new(1000.0, b, gamma);
            for u in [
                -2e-2, -1e-2, -2e-3, -1e-3, -3e-4, 1e-7, 2.5e-4, 9e-4, 5e-3, 1e-2, 3e-2,
            ] {
                let gx = u * b / 1000.0;
                let (ba, ab) = hy.difference_pair(gx);
                let (wba, wab) = (hy.difference(gx), hy.difference(-gx));
                if gamma == 1.0 {
                    // The linear form is the same arithmetic on both paths: bit-equal.
                    assert_eq!((ba, ab), (wba, wab), "γ = 1, u = {u}");
                }
                assert!(
                    (ba - wba).abs() <= 1e-14 * wba.abs(),
                    "u = {u}: {ba} vs {wba}"
                );
                assert!(
                    (ab - wab).abs() <= 1e-14 * wab.abs(),
                    "u = {u}: {ab} vs {wab}"
                );
            }
        }
    }

    /// The series branch equals the closed form where both are accurate: against `powf` to
    /// 1e-12 relative at |u| up to the 1e-2 switch (the closed form itself loses digits
    /// to cancellation in s^{1/γ} − 1 there: ~1e-16/u relative), for γ = 7 and γ = 1.5, and is
    /// continuous at the switch on both sides (the series' truncation there is ≤ 1.2e-17 of
    /// the term, the closed form's cancellation ~1e-14 relative).
    #[test]
    fn series_matches_the_closed_form() {
        for (rho0, b, gamma) in [(1000.0, 1.116e6, 7.0), (1000.0, 2.0e5, 1.5)] {
            for u in [
                -1e-2, -4e-3, -1e-3, -3e-4, -1e-5, 1e-7, 2.5e-4, 1e-3, 1.7e-3, 6e-3, 1e-2,
            ] {
                let gx = u * b / rho0;
                let got = hydrostatic_difference(rho0, b, gamma, gx);
                let want = rho0 * ((1.0 + u).powf(1.0 / gamma) - 1.0);
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs() + 1e-13,
                    "γ = {gamma}, u = {u}: {got} vs {want}"
                );
            }
            let at = |u: f64| hydrostatic_difference(rho0, b, gamma, u * b / rho0);
            for edge in [1e-2, -1e-2] {
                // u moves by 1e-12 relative across the switch, and so does ρ^H (≈ ρ₀u/γ);
                // a jump would show above that plus the closed form's ~1e-14.
                let (inside, outside) = (at(edge), at(edge * (1.0 + 1e-12)));
                assert!(
                    (outside - inside).abs() < 2e-12 * inside.abs(),
                    "γ = {gamma}, u = {edge}: {inside} vs {outside}"
                );
            }
        }
    }
}
