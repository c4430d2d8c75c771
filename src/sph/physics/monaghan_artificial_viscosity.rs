//! Artificial viscosity of Monaghan (1992, Eq. 4.1 with β = 0):
//! dv_a/dt += −Σ_b m_b Π_ab ∇_a W_ab, Π_ab = −α c̄ μ_ab/ρ̄_ab for v_ab·x_ab < 0 (else 0),
//! μ_ab = h v_ab·x_ab/(r² + ε²). α dimensionless, c̄ m/s, ρ̄ kg/m³, h m.
//!
//! Returns c with (dv_a/dt) += c ∇_a W_ab.

/// `alpha_c0_h` = α c₀ h (m²/s) with c̄ = c₀, `vx` = v_ab·x_ab (m²/s), `inv_r2_eps` =
/// 1/(r² + ε²) (1/m²), `inv_rho_sum` = 1/(ρ_a + ρ_b) so 1/ρ̄_ab = 2·inv_rho_sum. Receding pairs
/// (vx ≥ 0) give 0 through a clamp rather than a test.
#[inline]
pub fn coefficient(m_b: f64, alpha_c0_h: f64, vx: f64, inv_r2_eps: f64, inv_rho_sum: f64) -> f64 {
    // −m_b Π_ab, Π_ab = −α c̄ μ_ab / ρ̄_ab, μ_ab = h vx/(r² + ε²)
    m_b * alpha_c0_h * vx.min(0.0) * inv_r2_eps * (2.0 * inv_rho_sum)
}

#[cfg(test)]
mod tests {
    /// Equals Monaghan's Π written out (1e-14 relative) when approaching, 0 when receding.
    #[test]
    fn equals_monaghan_pi_and_vanishes_when_receding() {
        let (m_b, alpha, c0, h, ra, rb, r2e) = (0.4, 0.02, 88.0, 0.014, 1003.0, 997.5, 2.0e-4);
        let vx = -3.0e-3;
        let got = super::coefficient(m_b, alpha * c0 * h, vx, 1.0 / r2e, 1.0 / (ra + rb));
        let mu = h * vx / r2e;
        let pi = -alpha * c0 * mu / (0.5 * (ra + rb));
        let want = -m_b * pi;
        assert!((got - want).abs() <= 1e-14 * want.abs(), "{got} vs {want}");
        assert_eq!(
            super::coefficient(m_b, alpha * c0 * h, 3.0e-3, 1.0 / r2e, 1.0 / (ra + rb)),
            0.0
        );
    }
}
