//! Taylor–Green vortex on a periodic square of side L: the velocity decays as
//! U e^{−8π²νt/L²} (e^{−8π²t/Re} for L = 1, Re = UL/ν), exact for the Navier–Stokes equations.

use std::f64::consts::PI;

/// The peak speed at time t, m/s.
pub fn peak_speed(u: f64, nu: f64, l: f64, t: f64) -> f64 {
    u * (-8.0 * PI * PI * nu * t / (l * l)).exp()
}
