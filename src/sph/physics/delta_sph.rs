//! δ-SPH density diffusion (Molteni & Colagrossi 2009, Eq. 8; Antuono et al. 2010):
//! dρ_a/dt += δ h c₀ · 2 Σ_b V_b (ρ_b − ρ_a)(x_ba·∇_a W_ab)/(r² + ε²),
//! δ ≈ 0.1 dimensionless, h m, c₀ m/s, V_b m². Fluid–fluid pairs only.
//!
//! `f_ab` is x_ab·∇_a W_ab (≤ 0), so x_ba·∇_a W_ab = −f_ab.

#[inline]
pub fn pair(delta_h_c0: f64, v_b: f64, rho_a: f64, rho_b: f64, f_ab: f64, r2_eps: f64) -> f64 {
    2.0 * delta_h_c0 * v_b * (rho_b - rho_a) * (-f_ab) / r2_eps
}

/// The hydrostatic part of ρ_b − ρ_a that the diffusion must leave alone under gravity
/// (Fourtakas et al. 2019, Eq. 13): ρ^H_ba = ρ₀[(ρ₀ g·x_ba / B + 1)^{1/γ} − 1], kg/m³, with
/// g·x_ba (m²/s²) the body-force potential difference from a to b. Without it δ-SPH diffuses
/// the hydrostatic stratification where the kernel is truncated (walls, free surface).
#[inline]
pub fn hydrostatic_difference(rho0: f64, b: f64, gamma: f64, g_dot_xba: f64) -> f64 {
    let s = (rho0 * g_dot_xba / b + 1.0).max(1e-6);
    if gamma == 1.0 {
        rho0 * (s - 1.0)
    } else {
        rho0 * (s.powf(1.0 / gamma) - 1.0)
    }
}
