//! Transport-velocity formulation of Adami, Hu & Adams (2013).
//!
//! Particles are advected with ṽ = v + Δt/2 · a_b rather than v, where a_b is the
//! background-pressure force of Eq. 13, −(1/m_a) Σ_b (V_a² + V_b²) p_b ∇_a W_ab (m/s²) with a
//! constant p_b (Pa). The momentum equation gains the divergence of the artificial stress
//! A = ρ v (ṽ − v) (Pa), Eq. 8: dv_a/dt += (1/m_a) Σ_b (V_a² + V_b²) ½(A_a + A_b)·∇_a W_ab.

/// Background-pressure coefficient c with (da_b/dt) += c ∇_a W_ab.
#[inline]
pub fn background(inv_m_a: f64, vv: f64, p_b: f64) -> f64 {
    -inv_m_a * vv * p_b
}

/// The artificial stress A = ρ v ⊗ (ṽ − v) of one particle, [Axx, Axy, Ayx, Ayy], Pa.
#[inline]
pub fn stress(rho: f64, v: [f64; 2], vt: [f64; 2]) -> [f64; 4] {
    let d = [vt[0] - v[0], vt[1] - v[1]];
    [
        rho * v[0] * d[0],
        rho * v[0] * d[1],
        rho * v[1] * d[0],
        rho * v[1] * d[1],
    ]
}

/// Acceleration from the artificial stress of the pair, m/s².
#[inline]
pub fn stress_force(inv_m_a: f64, vv: f64, a: &[f64; 4], b: &[f64; 4], g: [f64; 2]) -> [f64; 2] {
    let s = 0.5 * inv_m_a * vv;
    [
        s * ((a[0] + b[0]) * g[0] + (a[1] + b[1]) * g[1]),
        s * ((a[2] + b[2]) * g[0] + (a[3] + b[3]) * g[1]),
    ]
}
