//! Pressure-gradient force on fluid particle a from neighbour b. Each function returns the scalar
//! c with (dv_a/dt) += c ∇_a W_ab (m⁵/(kg·s²)·… so that c∇W is m/s²).

/// Symmetric form (Monaghan 1992, Eq. 3.5; sign as in the notes, the seed's Eq. 3 lost it):
/// dv_a/dt = −Σ_b m_b (p_a/ρ_a² + p_b/ρ_b²) ∇_a W_ab. Pressures Pa, densities kg/m³, m_b kg.
#[inline]
pub fn symmetric(m_b: f64, p_a: f64, rho_a: f64, p_b: f64, rho_b: f64) -> f64 {
    -m_b * (p_a / (rho_a * rho_a) + p_b / (rho_b * rho_b))
}

/// Inter-particle-averaged form of Hu & Adams (2006) as used by Adami, Hu & Adams (2013, Eq. 8
/// with the density-weighted p̃_ab of Eq. 9): dv_a/dt = −(1/m_a) Σ_b (V_a² + V_b²) p̃_ab ∇_a W_ab,
/// p̃_ab = (ρ_b p_a + ρ_a p_b)/(ρ_a + ρ_b). Volumes V in m², m_a in kg (per unit depth).
#[inline]
pub fn hu_adams(inv_m_a: f64, vv: f64, p_a: f64, rho_a: f64, p_b: f64, rho_b: f64) -> f64 {
    let p_ab = (rho_b * p_a + rho_a * p_b) / (rho_a + rho_b);
    -inv_m_a * vv * p_ab
}
