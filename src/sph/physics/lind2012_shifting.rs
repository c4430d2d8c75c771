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

/// Distance from a wall, in units of h, within which a shift towards that wall is dropped: h/2
/// (0.75dx at h = 1.5dx — the first fluid row, dx/2 from the wall at the start, stays put
/// against it). Measured (`tait run`, final state, Ghia u / v; Re = 1000 50² t = 10 s: guard
/// reflections): no bound 2.91 / 1.25 % at 25², 0.45 / 0.30 % at 50², 2 494 reflections;
/// 0.25h 3.26 / 1.21, 0.52 / 0.40, 86; **0.5h** 3.34 / 2.66, 0.46 / 0.43, 0; 1h 6.1 / 2.7,
/// 1.77 / 1.36, 0 (a one-h band without the shift leaves the lid layer disordered).
pub const WALL_NORMAL_REACH_OF_H: f64 = 0.5;

/// One component `s` (m) of a particle's shift at coordinate `x` between walls at `lo` and `hi`
/// (±∞ for open or periodic sides): the part that points towards a wall closer than `reach` is
/// dropped. Lind et al. (2012) drop the normal shift at a free surface; at a solid wall a shift
/// towards it only packs particles against it: on the Re = 1000 cavity (50², t = 10 s) the
/// unbounded shift with A = 12 pushed fluid past the lid and side walls 2 494 times (the wall
/// guard mirrored them back; 2 with the transport-velocity scheme, 0 with this bound).
#[inline]
pub fn bound_by_walls(s: f64, x: f64, lo: f64, hi: f64, reach: f64) -> f64 {
    if (s > 0.0 && hi - x < reach) || (s < 0.0 && x - lo < reach) {
        0.0
    } else {
        s
    }
}

/// Largest shift allowed per step, as a fraction of h (keeps a single step from jumping a
/// particle across the lattice; Xu et al. 2009 cap the shift likewise).
pub const MAX_FRACTION_OF_H: f64 = 0.1;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shift_towards_a_near_wall_is_dropped_and_any_other_kept() {
        let (lo, hi, reach) = (0.0, 1.0, 0.1);
        // Near the upper wall: towards it dropped, away from it kept.
        assert_eq!(bound_by_walls(0.01, 0.95, lo, hi, reach), 0.0);
        assert_eq!(bound_by_walls(-0.01, 0.95, lo, hi, reach), -0.01);
        // Near the lower wall, mirrored.
        assert_eq!(bound_by_walls(-0.01, 0.05, lo, hi, reach), 0.0);
        assert_eq!(bound_by_walls(0.01, 0.05, lo, hi, reach), 0.01);
        // In the bulk, and beside open sides (±∞), untouched.
        assert_eq!(bound_by_walls(0.01, 0.5, lo, hi, reach), 0.01);
        let inf = f64::INFINITY;
        assert_eq!(bound_by_walls(0.01, 0.95, -inf, inf, reach), 0.01);
        assert_eq!(bound_by_walls(-0.01, 0.05, -inf, inf, reach), -0.01);
    }
}
