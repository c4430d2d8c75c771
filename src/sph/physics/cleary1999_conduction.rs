//! Heat conduction: the SPH Laplacian of Brookshaw (1985) and the conductivity-weighted form of
//! Cleary & Monaghan (1999).
//!
//! Both are built on the pair factor F_ab = (x_ab·∇_a W_ab)/(r² + η²) (1/m²·1/m² = m⁻⁴·m² → 1/m²
//! per unit volume), η² = 0.01h², which is ≤ 0.
//!
//! * Brookshaw (1985), the seed report's Eq. 5 (with its sign made explicit):
//!   (∇²T)_a ≈ 2 Σ_b V_b (T_a − T_b) F_ab, so dT_a/dt = α_a (∇²T)_a with α_a = k_a/(ρ_a c_a).
//! * Cleary & Monaghan (1999), Eq. 8:
//!   c_a dT_a/dt = Σ_b (m_b/(ρ_a ρ_b)) · 4k_a k_b/(k_a + k_b) · (T_a − T_b) F_ab,
//!   which conserves energy exactly and handles jumps in conductivity (harmonic mean).
//!
//! The functions return the coefficient c_ab ≥ 0 (1/s) of dT_a/dt = Σ_b c_ab (T_b − T_a).

use crate::sph::kernel::Kernel;

/// η²/h²: keeps 1/(r² + η²) finite for nearly coincident particles (Monaghan 2005, §3.3).
pub const ETA2_OVER_H2: f64 = 0.01;

/// F_ab = (x_ab·∇_a W_ab)/(r² + η²) = r·W'(r)/(r² + η²), 1/m⁴ (≤ 0).
#[inline]
pub fn pair_factor<K: Kernel>(k: &K, r: f64) -> f64 {
    let h = k.h();
    r * k.dw(r) / (r * r + ETA2_OVER_H2 * h * h)
}

/// Brookshaw (1985): c_ab = −2 α_a V_b F_ab, 1/s.
///
/// `alpha_a`: diffusivity of a, m²/s; `v_b`: volume (area) of b, m²; `f_ab` from [`pair_factor`].
#[inline]
pub fn brookshaw(alpha_a: f64, v_b: f64, f_ab: f64) -> f64 {
    -2.0 * alpha_a * v_b * f_ab
}

/// Cleary & Monaghan (1999), Eq. 8: c_ab = −(m_b/(ρ_a ρ_b c_a)) · 4k_a k_b/(k_a + k_b) · F_ab,
/// 1/s. With m_b/ρ_b = V_b: c_ab = −V_b/(ρ_a c_a) · k̄_ab · F_ab.
///
/// `rho_a` kg/m³, `c_a` J/(kg·K), `k_a`, `k_b` W/(m·K), `v_b` m².
#[inline]
pub fn cleary_monaghan(rho_a: f64, c_a: f64, k_a: f64, k_b: f64, v_b: f64, f_ab: f64) -> f64 {
    let k_mean = 4.0 * k_a * k_b / (k_a + k_b);
    -v_b / (rho_a * c_a) * k_mean * f_ab
}
