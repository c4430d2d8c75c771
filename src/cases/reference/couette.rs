//! Couette flow, upper plate (y = L) impulsively moved at u₀ at t = 0: Morris, Fox & Zhu (1997),
//! Eq. 22, u(y, t) = u₀y/L + Σ_{n≥1} 2u₀/(nπ) (−1)ⁿ sin(nπy/L) e^{−νn²π²t/L²}.
//!
//! The series needs ≈ √(40/(π²τ)) terms at τ = νt/L² (unbounded as t → 0, and a Gibbs
//! overshoot wherever it is cut short). For τ < [`IMAGE_SWITCH`] the same solution is summed by
//! the method of images instead (Carslaw & Jaeger 1959, §3.3; the step response of a slab):
//! u/u₀ = Σ_{j≥0} [erfc(((2j+1)L − y)/(2√(νt))) − erfc(((2j+1)L + y)/(2√(νt)))], whose terms
//! fall below 1e-17 once the argument passes 6.2, i.e. after 3.1√τ + 1 pairs.

use std::f64::consts::PI;

/// τ = νt/L² below which the image sum is used: there it needs ≤ 2 pairs of terms, and the
/// series above it ≤ √(40/(0.1π²)) ≈ 7 terms.
pub const IMAGE_SWITCH: f64 = 0.1;

/// u(y, t), m/s.
pub fn velocity(y: f64, t: f64, u0: f64, nu: f64, l: f64) -> f64 {
    velocity_counted(y, t, u0, nu, l).0
}

/// [`velocity`] and the number of terms it evaluated.
pub fn velocity_counted(y: f64, t: f64, u0: f64, nu: f64, l: f64) -> (f64, u64) {
    if t <= 0.0 {
        return (if y >= l { u0 } else { 0.0 }, 0);
    }
    if nu * t / (l * l) < IMAGE_SWITCH {
        images(y, t, u0, nu, l)
    } else {
        series(y, t, u0, nu, l)
    }
}

/// The eigen series (module docs), terms with νn²π²t/L² > 40 dropped (below e⁻⁴⁰ ≈ 4e-18).
pub fn series(y: f64, t: f64, u0: f64, nu: f64, l: f64) -> (f64, u64) {
    let mut u = u0 * y / l;
    let mut n = 1u64;
    loop {
        let k = n as f64;
        let e = nu * k * k * PI * PI * t / (l * l);
        if e > 40.0 {
            break;
        }
        let sgn = if n % 2 == 0 { 1.0 } else { -1.0 };
        u += 2.0 * u0 / (k * PI) * sgn * (k * PI * y / l).sin() * (-e).exp();
        n += 1;
    }
    (u, n - 1)
}

/// The image sum (module docs); each pair is positive and the pairs decrease, so the tail after
/// the first negligible term is below it.
pub fn images(y: f64, t: f64, u0: f64, nu: f64, l: f64) -> (f64, u64) {
    let w = 2.0 * (nu * t).sqrt();
    let (mut u, mut terms) = (0.0, 0u64);
    for j in 0u64.. {
        let a = ((2 * j + 1) as f64 * l - y) / w;
        if a > 6.2 {
            break;
        }
        u += libm::erfc(a) - libm::erfc(((2 * j + 1) as f64 * l + y) / w);
        terms += 2;
    }
    (u0 * u, terms)
}

#[cfg(test)]
mod tests {
    use super::velocity;

    #[test]
    fn couette_series_is_linear_at_steady_state() {
        let (u0, nu, l) = (2.5e-5, 1e-6, 1e-3);
        assert!((velocity(0.25e-3, 100.0, u0, nu, l) - 0.25 * u0).abs() < 1e-15);
        assert!(velocity(0.5e-3, 1e-4, u0, nu, l).abs() < 1e-3 * u0);
    }
}
