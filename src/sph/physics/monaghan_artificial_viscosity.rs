//! Artificial viscosity of Monaghan (1992, Eq. 4.1 with β = 0):
//! dv_a/dt += −Σ_b m_b Π_ab ∇_a W_ab, Π_ab = −α c̄ μ_ab/ρ̄_ab for v_ab·x_ab < 0 (else 0),
//! μ_ab = h v_ab·x_ab/(r² + ε²). α dimensionless, c̄ m/s, ρ̄ kg/m³, h m.
//!
//! Returns c with (dv_a/dt) += c ∇_a W_ab.

#[inline]
pub fn coefficient(
    m_b: f64,
    alpha: f64,
    c_mean: f64,
    rho_mean: f64,
    h: f64,
    vx: f64,
    r2_eps: f64,
) -> f64 {
    if vx >= 0.0 {
        return 0.0;
    }
    let mu = h * vx / r2_eps;
    let pi_ab = -alpha * c_mean * mu / rho_mean;
    -m_b * pi_ab
}
