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
//!
//! On a lattice the sums are exact for quadratics only up to the lattice's discrete second
//! moment of F ([`lattice_second_moment`]), an error that does not shrink as the lattice is
//! refined at fixed h/dx (Quinlan, Basa & Lastiwka 2006): with the cubic spline at h = 1.3 dx
//! and η² = 0.01h² the moment is 0.99984 in 2D but 0.98485 in 3D, a diffusivity 1.5 % low that
//! leaves the 3D transient off by 0.07 °C of 100 at every resolution. The heat operator divides
//! by it ([`lattice_correction`]); a steady state is unchanged (a uniform factor on every row).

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

/// The discrete second moment M = Σ_{o ≠ 0} dx^d · (−F(|o|·dx)) · (o_x·dx)² of the pair factor
/// over the infinite square (cubic) lattice of spacing `dx` (m), dimensionless. The continuum
/// value is 1 (∫ x²(−W′/r) dV = (1/d)∫ r(−W′) dV = 1, η aside), so that 2ΣV(T_a − T_b)F is
/// exactly ∇²T = 2 for T = x²; on the lattice the sum is M times that.
pub fn lattice_second_moment<K: Kernel>(k: &K, dx: f64, three_d: bool) -> f64 {
    let reach = (k.radius() / dx).ceil() as i64;
    let kz = if three_d { reach } else { 0 };
    let mut m = 0.0;
    for i in -reach..=reach {
        for j in -reach..=reach {
            for l in -kz..=kz {
                if (i, j, l) == (0, 0, 0) {
                    continue;
                }
                let (x, y, z) = (i as f64 * dx, j as f64 * dx, l as f64 * dx);
                let r = (x * x + y * y + z * z).sqrt();
                m -= pair_factor(k, r) * x * x;
            }
        }
    }
    m * dx.powi(if three_d { 3 } else { 2 })
}

/// The factor 1/M ([`lattice_second_moment`]) the conduction coefficients of a particle on a
/// lattice of spacing `dx` are multiplied by, so that the operator is exact for quadratics on
/// the lattice (a discrete normalisation in the spirit of the corrected Laplacians of
/// Fatehi & Manzari 2011; dimensionless).
pub fn lattice_correction<K: Kernel>(k: &K, dx: f64, three_d: bool) -> f64 {
    1.0 / lattice_second_moment(k, dx, three_d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::kernel::{CubicSpline, Dim, Kernel};

    /// The lattice moments of the cubic spline at h = 1.3 dx with η² = 0.01h², against an
    /// independent brute-force sum (a Python loop over the same lattice offsets, written from
    /// the formulas, not this code): 0.9998422 in 2D, 0.9848505 in 3D, to 1e-6 (both are
    /// sums of a few hundred terms of size ~0.05, exact to ~1e-14 in f64; the reference was
    /// printed to 7 digits). The moment does not depend on dx (F scales as dx⁻⁴·dx^(d+2)·dx^−d).
    #[test]
    fn the_lattice_moments_of_the_cubic_spline_are_the_brute_force_ones() {
        for dx in [1.0, 0.05, 0.003] {
            let k2 = CubicSpline::new_in(1.3 * dx, Dim::Two);
            let k3 = CubicSpline::new_in(1.3 * dx, Dim::Three);
            let (m2, m3) = (
                lattice_second_moment(&k2, dx, false),
                lattice_second_moment(&k3, dx, true),
            );
            assert!((m2 - 0.999_842_2).abs() < 1e-6, "2D moment {m2} at dx {dx}");
            assert!((m3 - 0.984_850_5).abs() < 1e-6, "3D moment {m3} at dx {dx}");
            assert!((lattice_correction(&k3, dx, true) * m3 - 1.0).abs() < 1e-15);
        }
    }
}
