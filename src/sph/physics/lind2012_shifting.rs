//! Fickian particle shifting (Lind, Xu, Stansby & Rogers 2012, J. Comput. Phys. 231:1499, Eqs.
//! 8–13; the same form as Sun et al. 2017's δ⁺-SPH shift): after each drift a fluid particle
//! moves by δr_a = −D ∇C_a with D = A·h·U·Δt (U the peak fluid speed, A the case's coefficient,
//! Lind et al. use 1 … 6), and the concentration gradient with the anti-clumping term
//! ∇C_a = Σ_b V_b [1 + R (W_ab / W(Δx))ⁿ] ∇_a W_ab, R = 0.2, n = 4 (their Eq. 13). The
//! shift is a position correction only (the ALE terms are neglected, as in both papers).

/// Anti-clumping coefficient R.
pub const R: f64 = 0.2;

/// Weight [1 + R (W_ab/W(Δx))⁴] · V_b multiplying ∇_a W_ab, m².
pub fn pair_weight(vol_b: f64, w_ab: f64, w_dx: f64) -> f64 {
    let q = w_ab / w_dx;
    vol_b * (1.0 + R * q * q * q * q)
}

/// Largest shift allowed per step, as a fraction of h (keeps a single step from jumping a
/// particle across the lattice; Xu et al. 2009 cap the shift likewise).
pub const MAX_FRACTION_OF_H: f64 = 0.1;
