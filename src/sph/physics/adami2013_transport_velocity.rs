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

/// The artificial stress A = ρ v ⊗ (ṽ − v) of one particle, A[i][j] = ρ v_i (ṽ_j − v_j), Pa.
#[inline]
pub fn stress<const D: usize>(rho: f64, v: [f64; D], vt: [f64; D]) -> [[f64; D]; D] {
    std::array::from_fn(|i| std::array::from_fn(|j| rho * v[i] * (vt[j] - v[j])))
}

/// Acceleration from the artificial stress of the pair, ½(1/m_a)(V_a² + V_b²)(A_a + A_b)·∇_a W_ab,
/// m/s² (`g` = ∇_a W_ab, 1/m^(D+1)).
#[inline]
pub fn stress_force<const D: usize>(
    inv_m_a: f64,
    vv: f64,
    a: &[[f64; D]; D],
    b: &[[f64; D]; D],
    g: [f64; D],
) -> [f64; D] {
    let s = 0.5 * inv_m_a * vv;
    std::array::from_fn(|i| {
        let mut t = (a[i][0] + b[i][0]) * g[0];
        for j in 1..D {
            t += (a[i][j] + b[i][j]) * g[j];
        }
        s * t
    })
}
