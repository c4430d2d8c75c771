//! Lid-driven cavity at Re = 100 against Ghia, Ghia & Shin (1982), coarse (25×25, t = 10 s),
//! with the transport-velocity scheme (Adami et al. 2013) built at the solver level. The shipped
//! case's scheme (continuity + δ-SPH + shifting) is tested through the case layer in
//! `tests/fluid_cases.rs`; the 50×50 and 100×100 figures are `tait validate [--full]`'s.
mod fluid_support;

use fluid_support::{cavity, ghia_errors};
use tait::sph::fluid::{DensityMode, FluidParams, FluidSim};
use tait::sph::kernel::KernelKind;
use tait::sph::observer::Status;
use tait::sph::runner::{self, Control};

fn tvf_cavity_params(n: usize) -> FluidParams {
    let dx = 1.0 / n as f64;
    let mut p = FluidParams {
        rho0: 1.0,
        c0: 10.0,
        gamma: 1.0,
        nu: 0.01,
        kernel: KernelKind::Quintic,
        h: dx,
        dx,
        density: DensityMode::Summation,
        transport_velocity: Some(100.0),
        ..FluidParams::default()
    };
    p.time_step.fixed = Some((0.25 * p.h / (p.c0 + 1.0)).min(0.125 * p.h * p.h / p.nu));
    p
}

/// 25×25 TVF cavity to t = 10 (PySPH's final state at 25×25: 2.5 % / 2.7 %). The final state
/// of this particle system is chaotic: rounding-level differences grow by e-folds every ~0.3 s
/// (density deviation of two runs differing in summation order: 1e-15 at t = 0.1, 1e-9 at 2.8,
/// O(1) by 4.6), so the t = 10 error is one draw from the flow's particle noise. Measured on the
/// 25² TVF case over Δt perturbations of 1e-6: u 2.5–7.5 %, v 1.1–2.7 % (docs/fluid.md).
/// 8 % bounds that spread; a broken term (no viscosity, a sign error) gives > 20 %.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn cavity_re100_25x25_matches_ghia_within_8_percent() {
    let n = 25;
    let mut sim = FluidSim::new(cavity(n, 4, 1.0, tvf_cavity_params(n))).expect("valid");
    let ctl = Control {
        t_end: Some(10.0),
        snapshot_interval: Some(1.0),
        ..Control::default()
    };
    let term = runner::run_quiet(&mut sim, &ctl);
    assert_eq!(term.status, Status::Completed, "{:?}", term.reason);
    let snap = sim.snapshot(term.steps, term.time);
    let (eu, ev) = ghia_errors(&snap, 1.0 / n as f64, 1.0);
    assert!(eu < 0.08 && ev < 0.08, "u {eu}, v {ev}");
    // No-penetration: every fluid particle is inside the unit square.
    let (x, y) = sim.fluid_position();
    assert!(x
        .iter()
        .zip(y)
        .all(|(&a, &b)| (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b)));
}

/// Runs are deterministic: the same case twice gives bit-identical states (gather loops only).
#[test]
fn cavity_runs_are_bit_identical() {
    let n = 12;
    let run = || {
        let mut sim = FluidSim::new(cavity(n, 4, 1.0, tvf_cavity_params(n))).expect("valid");
        let ctl = Control {
            t_end: Some(0.05),
            ..Control::default()
        };
        runner::run_quiet(&mut sim, &ctl);
        sim.snapshot(0, 0.0)
    };
    assert_eq!(run(), run());
}
