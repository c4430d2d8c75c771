//! The Arnold–Beltrami–Childress (ABC) flow with A = B = C = U on a periodic cube of side L:
//! a Beltrami field (∇×u = k u, k = 2π/L), so the non-linear term is a gradient and the flow is
//! an exact solution of the incompressible Navier–Stokes equations, decaying as e^(−νk²t)
//! (Ethier & Steinman 1994 give the family; Dombre et al. 1986 the ABC case):
//!
//! u = U f (sin kz + cos ky), v = U f (sin kx + cos kz), w = U f (sin ky + cos kx),
//! p = −ρ₀ (|u|² − 3U²f²)/2, f = e^(−νk²t).
//!
//! The mean of |u|² over the cube is 3U²f², so the mean pressure is 0. Units SI.

use std::f64::consts::PI;

/// Velocity (m/s) and pressure (Pa) at `x` (m, relative to the cube's lower corner), time `t`
/// (s), for speed scale `u` (m/s), kinematic viscosity `nu` (m²/s), side `l` (m) and density
/// `rho0` (kg/m³).
pub fn state(x: [f64; 3], t: f64, u: f64, nu: f64, l: f64, rho0: f64) -> ([f64; 3], f64) {
    let k = 2.0 * PI / l;
    let f = u * (-nu * k * k * t).exp();
    let [a, b, c] = x.map(|v| k * v);
    let v = [
        f * (c.sin() + b.cos()),
        f * (a.sin() + c.cos()),
        f * (b.sin() + a.cos()),
    ];
    let u2: f64 = v.iter().map(|c| c * c).sum();
    (v, -0.5 * rho0 * (u2 - 3.0 * f * f))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the field at a few points (step 1e-5 L: truncation ~1e-10,
    /// rounding ~1e-11 relative), so the identities below hold to 1e-7.
    fn grad(f: impl Fn([f64; 3]) -> f64, x: [f64; 3]) -> [f64; 3] {
        let e = 1e-5;
        std::array::from_fn(|a| {
            let (mut p, mut m) = (x, x);
            p[a] += e;
            m[a] -= e;
            (f(p) - f(m)) / (2.0 * e)
        })
    }

    #[test]
    fn the_field_is_divergence_free_and_solves_navier_stokes() {
        let (u, nu, l, rho) = (1.3, 0.02, 1.0, 2.0);
        for x in [[0.1, 0.2, 0.3], [0.7, 0.45, 0.9], [0.33, 0.81, 0.05]] {
            let t = 0.2;
            let vel = |c: usize, t: f64| move |p: [f64; 3]| state(p, t, u, nu, l, rho).0[c];
            let (v, _) = state(x, t, u, nu, l, rho);
            let div: f64 = (0..3).map(|c| grad(vel(c, t), x)[c]).sum();
            assert!(div.abs() < 1e-7, "div u = {div}");
            let gp = grad(|p| state(p, t, u, nu, l, rho).1, x);
            for c in 0..3 {
                // ∂u/∂t + (u·∇)u = −∇p/ρ + ν∇²u, with ∇²u = −k²u for a Beltrami field.
                let e = 1e-5;
                let dudt = (vel(c, t + e)(x) - vel(c, t - e)(x)) / (2.0 * e);
                let g = grad(vel(c, t), x);
                let adv: f64 = (0..3).map(|a| v[a] * g[a]).sum();
                let k = 2.0 * PI / l;
                let rhs = -gp[c] / rho - nu * k * k * v[c];
                assert!(
                    (dudt + adv - rhs).abs() < 1e-6,
                    "momentum residual {} in component {c}",
                    dudt + adv - rhs
                );
            }
        }
    }
}
