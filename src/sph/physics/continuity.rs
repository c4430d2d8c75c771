//! Continuity equation (Monaghan 1992, Eq. 2.14; the seed's Eq. 2):
//! dρ_a/dt = Σ_b m_b v_ab·∇_a W_ab (kg/(m³·s)), with v_ab = v_a − v_b; fixed wall particles
//! count with v_b = 0 (a lid's prescribed tangential velocity enters the viscous term only).

#[inline]
pub fn pair(m_b: f64, vab_dot_grad: f64) -> f64 {
    m_b * vab_dot_grad
}
