//! Body-force-driven Poiseuille flow between plates at y = 0 and y = L started from rest:
//! Morris, Fox & Zhu (1997), J. Comput. Phys. 136:214–226, Eq. 21,
//! u(y, t) = F/(2ν) y(L − y) − Σ_{n≥0} 4FL²/(νπ³(2n+1)³) sin(π(2n+1)y/L) e^{−(2n+1)²π²νt/L²},
//! F in m/s², ν in m²/s, L in m; u_max = FL²/(8ν).

use std::f64::consts::PI;

/// u(y, t), m/s.
pub fn velocity(y: f64, t: f64, f: f64, nu: f64, l: f64) -> f64 {
    let mut u = f / (2.0 * nu) * y * (l - y);
    for n in 0..200 {
        let k = (2 * n + 1) as f64;
        let decay = (-k * k * PI * PI * nu * t / (l * l)).exp();
        if decay < 1e-17 {
            break;
        }
        u -= 4.0 * f * l * l / (nu * PI.powi(3) * k.powi(3)) * (PI * y * k / l).sin() * decay;
    }
    u
}

/// Centre-line steady speed FL²/(8ν), m/s.
pub fn u_max(f: f64, nu: f64, l: f64) -> f64 {
    f * l * l / (8.0 * nu)
}

#[cfg(test)]
mod tests {
    #[test]
    fn poiseuille_series_starts_at_rest_and_ends_parabolic() {
        let (f, nu, l) = (2e-4, 1e-6, 1e-3);
        // 200 odd terms of a 1/k³ series: truncation ~1e-7 of u_max at t = 0.
        assert!(super::velocity(0.5e-3, 0.0, f, nu, l).abs() < 1e-6 * super::u_max(f, nu, l));
        let u = super::velocity(0.5e-3, 100.0, f, nu, l);
        assert!((u - super::u_max(f, nu, l)).abs() < 1e-12);
    }
}
