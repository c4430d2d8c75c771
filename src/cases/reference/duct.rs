//! Poiseuille flow in a rectangular duct driven by a body force F (m/s²) along its axis x, walls
//! at y = ±a and z = ±b (no slip), kinematic viscosity ν (m²/s), started from rest.
//!
//! Steady state (White, *Viscous Fluid Flow*, 3rd ed., Eq. 3-48, with −dp/dx/ρ = F):
//! u(y, z) = 16a²F/(νπ³) Σ_{n odd} (−1)^((n−1)/2)/n³ [1 − cosh(nπz/2a)/cosh(nπb/2a)] cos(nπy/2a).
//!
//! Start-up from rest: expanding the constant forcing in the duct's eigenfunctions
//! cos(mπy/2a) cos(nπz/2b) (m, n odd), whose coefficients of 1 are c_m c_n with
//! c_m = 4(−1)^((m−1)/2)/(mπ), each mode relaxes as 1 − e^(−νk²t), k² = (π/2)²(m²/a² + n²/b²):
//! u(y, z, t) = Σ_{m,n odd} F c_m c_n/(νk²) (1 − e^(−νk²t)) cos(mπy/2a) cos(nπz/2b).
//!
//! Coordinates here are centred: y ∈ [−a, a], z ∈ [−b, b].

use std::f64::consts::PI;

/// Odd terms summed by [`velocity`]: m, n = 1, 3, …, 2·TERMS − 1. The double series' tail is
/// O(1/TERMS²) of u_max: 2·10⁻⁵ at 200.
const TERMS: usize = 200;

/// Steady u(y, z), m/s, from the single series (converges as 1/n³; 200 odd terms).
pub fn steady(y: f64, z: f64, f: f64, nu: f64, a: f64, b: f64) -> f64 {
    let mut s = 0.0;
    for i in 0..TERMS {
        let n = (2 * i + 1) as f64;
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let k = n * PI / (2.0 * a);
        // cosh(kz)/cosh(kb) without overflow: e^{k(|z|−b)}(1 + e^{−2k|z|})/(1 + e^{−2kb}).
        let ratio = (k * (z.abs() - b)).exp() * (1.0 + (-2.0 * k * z.abs()).exp())
            / (1.0 + (-2.0 * k * b).exp());
        s += sign / (n * n * n) * (1.0 - ratio) * (k * y).cos();
    }
    16.0 * a * a * f / (nu * PI.powi(3)) * s
}

/// The start-up series at one time: its [`TERMS`]² mode amplitudes F c_m c_n (1 − e^(−νk²t))/(νk²)
/// computed once, so that each point costs one pass over them.
pub struct StartUp {
    amp: Vec<f64>,
    a: f64,
    b: f64,
}

impl StartUp {
    /// The series at time `t` (s) for forcing `f` (m/s²), viscosity `nu` (m²/s), half-widths
    /// `a`, `b` (m).
    pub fn at(t: f64, f: f64, nu: f64, a: f64, b: f64) -> Self {
        let c = |i: usize| 4.0 / ((2 * i + 1) as f64 * PI) * if i % 2 == 0 { 1.0 } else { -1.0 };
        let mut amp = Vec::with_capacity(TERMS * TERMS);
        for i in 0..TERMS {
            let m = (2 * i + 1) as f64;
            for j in 0..TERMS {
                let n = (2 * j + 1) as f64;
                let k2 = 0.25 * PI * PI * (m * m / (a * a) + n * n / (b * b));
                amp.push(f / nu * c(i) * c(j) / k2 * (1.0 - (-nu * k2 * t).exp()));
            }
        }
        Self { amp, a, b }
    }

    /// u at centred (y, z), m/s.
    pub fn velocity(&self, y: f64, z: f64) -> f64 {
        let cy: Vec<f64> = (0..TERMS)
            .map(|i| ((2 * i + 1) as f64 * PI * y / (2.0 * self.a)).cos())
            .collect();
        let cz: Vec<f64> = (0..TERMS)
            .map(|j| ((2 * j + 1) as f64 * PI * z / (2.0 * self.b)).cos())
            .collect();
        self.amp
            .chunks_exact(TERMS)
            .zip(&cy)
            .map(|(row, yi)| yi * row.iter().zip(&cz).map(|(a, zj)| a * zj).sum::<f64>())
            .sum()
    }
}

/// u(y, z, t) from rest, m/s (the double eigen series, [`TERMS`]² terms; [`StartUp`] for many
/// points at one time).
pub fn velocity(y: f64, z: f64, t: f64, f: f64, nu: f64, a: f64, b: f64) -> f64 {
    StartUp::at(t, f, nu, a, b).velocity(y, z)
}

/// The steady centre-line speed u(0, 0), m/s (0.2947 Fa²/ν for a square duct).
pub fn u_max(f: f64, nu: f64, a: f64, b: f64) -> f64 {
    steady(0.0, 0.0, f, nu, a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    const F: f64 = 2e-4;
    const NU: f64 = 1e-6;
    const A: f64 = 5e-4;

    #[test]
    fn the_square_duct_peaks_at_the_tabulated_centre_speed() {
        // White (2006), Table 3-1 / Eq. 3-49 for b/a = 1: u_max = 0.2947 F a²/ν (4 digits).
        let r = u_max(F, NU, A, A) / (F * A * A / NU);
        assert!((r - 0.2947).abs() < 5e-5, "u_max / (Fa²/ν) = {r}");
        // A wide duct tends to the plane channel between y = ±a: F a²/(2ν). The alternating
        // series' tail after 200 odd terms is below its first term, 32/(π³·401³) = 1.6e-8 of
        // the plane value.
        let wide = u_max(F, NU, A, 20.0 * A) / (F * A * A / (2.0 * NU));
        assert!((wide - 1.0).abs() < 1.6e-8, "{wide}");
    }

    #[test]
    fn the_steady_field_solves_the_duct_problem() {
        // ν∇²u = −F inside (central differences, step a/100: truncation ~1e-4 relative of the
        // O(F) terms), u = 0 on the walls, and the transient series ends on it (to its tail,
        // 2e-5 of u_max) and starts at rest.
        let b = 0.7 * A;
        let e = A / 100.0;
        let umax = u_max(F, NU, A, b);
        for (y, z) in [(0.0, 0.0), (0.3 * A, -0.2 * A), (-0.8 * A, 0.5 * b)] {
            let u = |y: f64, z: f64| steady(y, z, F, NU, A, b);
            let lap =
                (u(y + e, z) + u(y - e, z) + u(y, z + e) + u(y, z - e) - 4.0 * u(y, z)) / (e * e);
            assert!(
                (NU * lap + F).abs() < 1e-3 * F,
                "ν∇²u + F = {}",
                NU * lap + F
            );
            let late = velocity(y, z, 1e3, F, NU, A, b);
            assert!(
                (late - u(y, z)).abs() < 5e-5 * umax,
                "{late} vs {}",
                u(y, z)
            );
            assert!(velocity(y, z, 0.0, F, NU, A, b).abs() < 1e-15);
        }
        for s in [-0.9, -0.3, 0.0, 0.6] {
            assert!(steady(A, s * b, F, NU, A, b).abs() < 1e-12 * umax);
            assert!(steady(s * A, b, F, NU, A, b).abs() < 1e-6 * umax);
        }
    }
}
