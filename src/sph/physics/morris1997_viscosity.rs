//! Laminar viscosity of Morris, Fox & Zhu (1997, Eq. 8), in the volume form of Hu & Adams (2006)
//! and Adami, Hu & Adams (2013, Eq. 8):
//! dv_a/dt += (1/m_a) Σ_b (V_a² + V_b²) η̃_ab (x_ab·∇_a W_ab)/(r² + ε²) v_ab,
//! η̃_ab = 2η_aη_b/(η_a + η_b), η = ρν (Pa·s), ε² = 0.01h² (m²).
//! For V = m/ρ and uniform density it equals Morris' Σ_b m_b(μ_a+μ_b)/(ρ_aρ_b) F_ab v_ab/(r²+ε²).
//!
//! The returned scalar multiplies v_ab (m/s) to give an acceleration (m/s²).

#[inline]
pub fn coefficient(inv_m_a: f64, vv: f64, eta_a: f64, eta_b: f64, f_ab: f64, r2_eps: f64) -> f64 {
    let eta_ab = 2.0 * eta_a * eta_b / (eta_a + eta_b);
    inv_m_a * vv * eta_ab * f_ab / r2_eps
}
