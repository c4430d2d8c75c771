//! Couette flow, upper plate (y = L) impulsively moved at u₀ at t = 0: Morris, Fox & Zhu (1997),
//! Eq. 22, u(y, t) = u₀y/L + Σ_{n≥1} 2u₀/(nπ) (−1)ⁿ sin(nπy/L) e^{−νn²π²t/L²}.

use std::f64::consts::PI;

/// u(y, t), m/s.
pub fn velocity(y: f64, t: f64, u0: f64, nu: f64, l: f64) -> f64 {
    let mut u = u0 * y / l;
    if t <= 0.0 {
        return if y >= l { u0 } else { 0.0 };
    }
    for n in 1..2000 {
        let k = n as f64;
        let decay = (-nu * k * k * PI * PI * t / (l * l)).exp();
        if decay < 1e-17 {
            break;
        }
        let sgn = if n % 2 == 0 { 1.0 } else { -1.0 };
        u += 2.0 * u0 / (k * PI) * sgn * (k * PI * y / l).sin() * decay;
    }
    u
}

#[cfg(test)]
mod tests {
    #[test]
    fn couette_series_is_linear_at_steady_state() {
        let (u0, nu, l) = (2.5e-5, 1e-6, 1e-3);
        assert!((super::velocity(0.25e-3, 100.0, u0, nu, l) - 0.25 * u0).abs() < 1e-15);
        assert!(super::velocity(0.5e-3, 1e-4, u0, nu, l).abs() < 1e-3 * u0);
    }
}
