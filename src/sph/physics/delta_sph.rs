//! δ-SPH density diffusion (Molteni & Colagrossi 2009, Eq. 8; Antuono et al. 2010):
//! dρ_a/dt += δ h c₀ · 2 Σ_b V_b (ρ_b − ρ_a)(x_ba·∇_a W_ab)/(r² + ε²),
//! δ ≈ 0.1 dimensionless, h m, c₀ m/s, V_b m². Fluid–fluid pairs only.
//!
//! `f_ab` is x_ab·∇_a W_ab (≤ 0), so x_ba·∇_a W_ab = −f_ab.

#[inline]
pub fn pair(delta_h_c0: f64, v_b: f64, rho_a: f64, rho_b: f64, f_ab: f64, r2_eps: f64) -> f64 {
    2.0 * delta_h_c0 * v_b * (rho_b - rho_a) * (-f_ab) / r2_eps
}
