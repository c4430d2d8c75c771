//! Shared set-ups for the fluid tests and the `fluid_*` examples; scoring is the library's
//! (`cases/reference/cavity.rs`).
#![allow(dead_code)]

use tait::cases::reference::cavity;
use tait::sph::fluid::{FluidParams, FluidProblem};
use tait::sph::snapshot::{ParticleKind, Snapshot};

/// RMS error of u(y) on x = 0.5 and v(x) on y = 0.5 against Ghia's Re = 100 tables at the 15
/// interior points, divided by U (fractions, not %): the library's scoring, unchanged.
pub fn ghia_errors(snap: &Snapshot, dx: f64, u: f64) -> (f64, f64) {
    ghia_errors_scaled(snap, dx, u, 1.0)
}

/// As [`ghia_errors`] for a cavity of side `l` (m) with lid speed `u` (m/s).
pub fn ghia_errors_scaled(snap: &Snapshot, dx: f64, u: f64, l: f64) -> (f64, f64) {
    let (e, _) = cavity::score(snap, [0.0; 3], l, u, dx, cavity::CavityTable::Ghia1982Re100);
    (e["ghia_u_rel_l2"], e["ghia_v_rel_l2"])
}

/// The lid-driven cavity of PySPH's `cavity.py`: unit square of n×n fluid particles at cell
/// centres, `layers` rows of wall particles around it on the same lattice, the wall rows above
/// y = 1 moving at U along +x.
pub fn cavity(n: usize, layers: usize, u: f64, params: FluidParams) -> FluidProblem {
    let dx = 1.0 / n as f64;
    let (mut x, mut y, mut kind, mut vx) = (vec![], vec![], vec![], vec![]);
    let l = layers as isize;
    for j in -l..(n as isize + l) {
        for i in -l..(n as isize + l) {
            let px = (i as f64 + 0.5) * dx;
            let py = (j as f64 + 0.5) * dx;
            let inside = i >= 0 && i < n as isize && j >= 0 && j < n as isize;
            x.push(px);
            y.push(py);
            kind.push(if inside {
                ParticleKind::Fluid
            } else {
                ParticleKind::Boundary
            });
            vx.push(if !inside && py > 1.0 { u } else { 0.0 });
        }
    }
    let mut p = FluidProblem::lattice(x, y, kind, params);
    p.vel[0] = vx;
    p.container = Some(tait::sph::boundary::seed_reflect::Aabb {
        min: [0.0, 0.0],
        max: [1.0, 1.0],
    });
    p
}

/// Taylor–Green vortex on the periodic unit square: u = −U cos 2πx sin 2πy,
/// v = U sin 2πx cos 2πy, p = −ρ₀U²/4 (cos 4πx + cos 4πy), on an n×n lattice.
pub fn taylor_green(n: usize, u: f64, params: FluidParams) -> FluidProblem {
    use std::f64::consts::PI;
    let dx = 1.0 / n as f64;
    let (mut x, mut y) = (vec![], vec![]);
    for j in 0..n {
        for i in 0..n {
            x.push((i as f64 + 0.5) * dx);
            y.push((j as f64 + 0.5) * dx);
        }
    }
    let kind = vec![ParticleKind::Fluid; x.len()];
    let eos = tait::sph::physics::tait_eos::TaitEos::from_sound_speed(
        params.rho0,
        params.c0,
        params.gamma,
    );
    let rho0 = params.rho0;
    let mut p = FluidProblem::lattice(x, y, kind, params);
    for i in 0..p.len() {
        let (a, b) = (2.0 * PI * p.pos[0][i], 2.0 * PI * p.pos[1][i]);
        p.vel[0][i] = -u * a.cos() * b.sin();
        p.vel[1][i] = u * a.sin() * b.cos();
        let pr = -0.25 * rho0 * u * u * ((2.0 * a).cos() + (2.0 * b).cos());
        p.rho[i] = eos.density(pr);
    }
    p.periodicity = tait::sph::neighbours::Periodicity {
        x: Some((0.0, 1.0)),
        y: Some((0.0, 1.0)),
    }
    .into();
    p
}

/// A channel periodic in x between walls at y = 0 and y = `width`, `n` fluid particles across,
/// `ncol` columns, `layers` wall rows each side; the upper wall moves at `u_top` (Couette) and a
/// body force may drive the flow (Poiseuille).
pub fn channel(
    n: usize,
    ncol: usize,
    layers: usize,
    width: f64,
    u_top: f64,
    params: FluidParams,
) -> FluidProblem {
    let dx = width / n as f64;
    let (mut x, mut y, mut kind, mut vx) = (vec![], vec![], vec![], vec![]);
    let l = layers as isize;
    for j in -l..(n as isize + l) {
        for i in 0..ncol {
            let py = (j as f64 + 0.5) * dx;
            x.push((i as f64 + 0.5) * dx);
            y.push(py);
            let fluid = j >= 0 && j < n as isize;
            kind.push(if fluid {
                ParticleKind::Fluid
            } else {
                ParticleKind::Boundary
            });
            vx.push(if !fluid && py > width { u_top } else { 0.0 });
        }
    }
    let mut p = FluidProblem::lattice(x, y, kind, params);
    p.vel[0] = vx;
    p.periodicity = tait::sph::neighbours::Periodicity {
        x: Some((0.0, ncol as f64 * dx)),
        y: None,
    }
    .into();
    p.container = Some(tait::sph::boundary::seed_reflect::Aabb {
        min: [f64::NEG_INFINITY, 0.0],
        max: [f64::INFINITY, width],
    });
    p
}

/// Morris et al. (1997), Eq. 21: body-force-driven Poiseuille flow between plates at y = 0 and
/// y = l started from rest, u(y, t), m/s.
pub fn poiseuille_exact(y: f64, t: f64, f: f64, nu: f64, l: f64) -> f64 {
    use std::f64::consts::PI;
    let mut u = f / (2.0 * nu) * y * (l - y);
    for n in 0..200 {
        let k = (2 * n + 1) as f64;
        u -= 4.0 * f * l * l / (nu * PI.powi(3) * k.powi(3))
            * (PI * y * k / l).sin()
            * (-k * k * PI * PI * nu * t / (l * l)).exp();
    }
    u
}

/// Morris et al. (1997), Eq. 22: Couette flow, upper plate impulsively moved at u0, u(y, t).
pub fn couette_exact(y: f64, t: f64, u0: f64, nu: f64, l: f64) -> f64 {
    use std::f64::consts::PI;
    let mut u = u0 * y / l;
    for n in 1..400 {
        let k = n as f64;
        let sgn = if n % 2 == 0 { 1.0 } else { -1.0 };
        u += 2.0 * u0 / (k * PI)
            * sgn
            * (k * PI * y / l).sin()
            * (-nu * k * k * PI * PI * t / (l * l)).exp();
    }
    u
}

/// The seed's cavity (§4): 20×20 inner particles in a square of side `l`, two rows of fixed
/// boundary particles along each side without corners (2·4·20 = 160), the top rows moving at U.
pub fn seed_cavity(l: f64, u: f64, params: FluidParams) -> FluidProblem {
    let n = 20usize;
    let dx = l / n as f64;
    let (mut x, mut y, mut kind, mut vx) = (vec![], vec![], vec![], vec![]);
    for j in 0..n {
        for i in 0..n {
            x.push((i as f64 + 0.5) * dx);
            y.push((j as f64 + 0.5) * dx);
            kind.push(ParticleKind::Fluid);
            vx.push(0.0);
        }
    }
    for layer in 0..2 {
        let off = (layer as f64 + 0.5) * dx;
        for i in 0..n {
            let s = (i as f64 + 0.5) * dx;
            for (px, py, top) in [
                (-off, s, false),
                (l + off, s, false),
                (s, -off, false),
                (s, l + off, true),
            ] {
                x.push(px);
                y.push(py);
                kind.push(ParticleKind::Boundary);
                vx.push(if top { u } else { 0.0 });
            }
        }
    }
    let mut p = FluidProblem::lattice(x, y, kind, params);
    p.vel[0] = vx;
    p.container = Some(tait::sph::boundary::seed_reflect::Aabb {
        min: [0.0, 0.0],
        max: [l, l],
    });
    p
}
