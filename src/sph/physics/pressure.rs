//! Pressure-gradient force on fluid particle a from neighbour b. Each function returns the scalar
//! c with (dv_a/dt) += c ∇_a W_ab (m⁵/(kg·s²)·… so that c∇W is m/s²).

/// Symmetric form (Monaghan 1992, Eq. 3.5; sign as in the notes, the seed's Eq. 3 lost it):
/// dv_a/dt = −Σ_b m_b (p_a/ρ_a² + p_b/ρ_b²) ∇_a W_ab. Pressures Pa, densities kg/m³, m_b kg.
///
/// Takes p/ρ² of each particle (Pa·m⁶/kg²), computed once per particle rather than per pair.
#[inline]
pub fn symmetric(m_b: f64, p_rho2_a: f64, p_rho2_b: f64) -> f64 {
    -m_b * (p_rho2_a + p_rho2_b)
}

/// Inter-particle-averaged form of Hu & Adams (2006) as used by Adami, Hu & Adams (2013, Eq. 8
/// with the density-weighted p̃_ab of Eq. 9): dv_a/dt = −(1/m_a) Σ_b (V_a² + V_b²) p̃_ab ∇_a W_ab,
/// p̃_ab = (ρ_b p_a + ρ_a p_b)/(ρ_a + ρ_b). Volumes V in m², m_a in kg (per unit depth).
///
/// `inv_rho_sum` = 1/(ρ_a + ρ_b) (m³/kg), shared with the other terms of the pair.
#[inline]
pub fn hu_adams(
    inv_m_a: f64,
    vv: f64,
    p_a: f64,
    rho_a: f64,
    p_b: f64,
    rho_b: f64,
    inv_rho_sum: f64,
) -> f64 {
    let p_ab = (rho_b * p_a + rho_a * p_b) * inv_rho_sum;
    -inv_m_a * vv * p_ab
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The factored forms equal the papers' expressions written out with plain divisions, to
    /// rounding (1e-14 relative: a few ulps of the products involved).
    #[test]
    fn factored_forms_equal_the_written_out_formulas() {
        let (m_b, p_a, rho_a, p_b, rho_b) = (0.4, 1234.5, 1003.0, -87.25, 997.5);
        let sym = symmetric(m_b, p_a / (rho_a * rho_a), p_b / (rho_b * rho_b));
        let want = -m_b * (p_a / rho_a.powi(2) + p_b / rho_b.powi(2));
        assert!((sym - want).abs() <= 1e-14 * want.abs());
        let (inv_m, vv) = (2.5, 3.0e-7);
        let hu = hu_adams(inv_m, vv, p_a, rho_a, p_b, rho_b, 1.0 / (rho_a + rho_b));
        let want = -inv_m * vv * (rho_b * p_a + rho_a * p_b) / (rho_a + rho_b);
        assert!((hu - want).abs() <= 1e-14 * want.abs());
    }
}
