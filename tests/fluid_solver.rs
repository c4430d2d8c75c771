//! Properties of the fluid solver: rest states stay at rest, conservation, divergence detection,
//! cancellation, steady-state stop, Poiseuille against Morris et al. (1997).
mod fluid_support;

use fluid_support::{channel, poiseuille_exact, taylor_green};
use tait::sph::fluid::{DensityMode, FluidParams, FluidSim, WallMode};
use tait::sph::integrate::Integrator;
use tait::sph::observer::{CancelToken, Observer, Status, StepReport};
use tait::sph::runner::{self, Control};
use tait::sph::snapshot::ParticleKind;

fn tg_params(n: usize) -> FluidParams {
    let dx = 1.0 / n as f64;
    FluidParams {
        rho0: 1.0,
        c0: 10.0,
        nu: 0.01,
        h: dx,
        dx,
        ..FluidParams::default()
    }
}

#[test]
fn periodic_fluid_at_rest_stays_at_rest() {
    let mut sim = FluidSim::new(taylor_green(16, 0.0, tg_params(16))).expect("valid");
    let ctl = Control {
        t_end: Some(0.2),
        ..Control::default()
    };
    let term = runner::run_quiet(&mut sim, &ctl);
    assert_eq!(term.status, Status::Completed);
    let (vx, vy) = sim.fluid_velocity();
    assert!(vx.iter().chain(vy).all(|v| v.abs() < 1e-12));
}

#[test]
fn periodic_flow_conserves_momentum_and_mass_for_both_integrators() {
    for (integrator, density) in [
        (Integrator::Symplectic, DensityMode::Summation),
        (Integrator::PredictorCorrector, DensityMode::Continuity),
    ] {
        let p = FluidParams {
            integrator,
            density,
            ..tg_params(16)
        };
        let mut sim = FluidSim::new(taylor_green(16, 1.0, p)).expect("valid");
        let ctl = Control {
            t_end: Some(0.05),
            ..Control::default()
        };
        runner::run_quiet(&mut sim, &ctl);
        let (vx, vy) = sim.fluid_velocity();
        let (px, py): (f64, f64) = (vx.iter().sum(), vy.iter().sum());
        // Equal masses: Σv is the momentum; pairwise-antisymmetric forces keep it at round-off.
        assert!(px.abs() < 1e-10 && py.abs() < 1e-10, "{px} {py}");
        let (ke, _) = sim.energy_and_density();
        // Viscous decay over 0.05 s: exp(-16π²ν t) = 0.924 of 0.25 J/m; dissipation only.
        assert!(ke < 0.25 && ke > 0.2, "{ke}");
    }
}

/// Poiseuille at 20 particles across (Morris et al. 1997 parameters): the transient and the
/// steady profile within 1.5 % of u_max (measured 0.67 % and 1.03 %).
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn poiseuille_follows_the_transient_series() {
    let (l, nu, f) = (1e-3, 1e-6, 2e-4);
    let umax = f * l * l / (8.0 * nu);
    let n = 20;
    let dx = l / n as f64;
    let p = FluidParams {
        rho0: 1000.0,
        c0: 10.0 * umax,
        nu,
        h: dx,
        dx,
        gravity: [f, 0.0],
        ..FluidParams::default()
    };
    let mut sim = FluidSim::new(channel(n, 8, 4, l, 0.0, p)).expect("valid");
    for t in [0.0225, 0.225, 1.0] {
        let ctl = Control {
            t_end: Some(t),
            snapshot_interval: Some(t),
            ..Control::default()
        };
        let term = runner::run_quiet(&mut sim, &ctl);
        assert_eq!(term.status, Status::Completed);
        let (_, y) = sim.fluid_position();
        let (vx, _) = sim.fluid_velocity();
        let e = vx
            .iter()
            .zip(y)
            .map(|(&u, &y)| (u - poiseuille_exact(y, t, f, nu, l)).abs() / umax)
            .fold(0.0, f64::max);
        assert!(e < 0.015, "t = {t}: {e}");
    }
}

#[test]
fn a_nan_is_reported_as_divergence_naming_the_particle() {
    let mut prob = taylor_green(12, 1.0, tg_params(12));
    // An absurd body force at a fixed step overflows the state within a few steps.
    prob.params.gravity = [1e300, 0.0];
    prob.params.time_step.fixed = Some(1e-3);
    let mut sim = FluidSim::new(prob).expect("valid");
    let ctl = Control {
        t_end: Some(1.0),
        ..Control::default()
    };
    let term = runner::run_quiet(&mut sim, &ctl);
    assert_eq!(term.status, Status::Diverged);
    let why = term.reason.unwrap_or_default();
    assert!(why.contains("step") && why.contains("particle"), "{why}");
    assert!(term.steps < 10);
}

#[test]
fn density_blow_up_is_reported_with_step_and_particle() {
    let mut prob = taylor_green(12, 1.0, tg_params(12));
    prob.params.max_density_deviation = 1e-4;
    let mut sim = FluidSim::new(prob).expect("valid");
    let ctl = Control {
        t_end: Some(1.0),
        ..Control::default()
    };
    let term = runner::run_quiet(&mut sim, &ctl);
    assert_eq!(term.status, Status::Diverged);
    let why = term.reason.unwrap_or_default();
    assert!(why.contains("particle") && why.contains("density"), "{why}");
}

struct CancelAfter(u64, CancelToken);
impl Observer for CancelAfter {
    fn on_step(&mut self, r: &StepReport) {
        if r.step >= self.0 {
            self.1.cancel();
        }
    }
}

#[test]
fn cancellation_stops_the_run_at_the_next_step() {
    let mut sim = FluidSim::new(taylor_green(12, 1.0, tg_params(12))).expect("valid");
    let token = CancelToken::new();
    let mut obs = CancelAfter(5, token.clone());
    let ctl = Control {
        t_end: Some(10.0),
        ..Control::default()
    };
    let term = runner::run_observed(&mut sim, &ctl, &mut obs, &token);
    assert_eq!(term.status, Status::Cancelled);
    assert_eq!(term.steps, 5);
}

#[test]
fn steady_couette_converges_by_the_eulerian_residual() {
    let (l, nu, u0) = (1e-3, 1e-6, 2.5e-5);
    let n = 10;
    let dx = l / n as f64;
    let p = FluidParams {
        rho0: 1000.0,
        c0: 10.0 * u0,
        nu,
        h: dx,
        dx,
        ..FluidParams::default()
    };
    let mut sim = FluidSim::new(channel(n, 8, 4, l, u0, p)).expect("valid");
    // The Eulerian velocity change sampled every 10 steps, relative to the wall speed.
    sim.configure_residuals(10, u0);
    let ctl = Control {
        t_end: Some(10.0),
        snapshot_interval: Some(0.05),
        steady_tolerance: Some(1e-3),
        ..Control::default()
    };
    let term = runner::run_quiet(&mut sim, &ctl);
    assert_eq!(term.status, Status::Converged, "{:?}", term.reason);
    assert!(term.time < 10.0);
}

#[test]
fn invalid_parameters_name_the_field() {
    let mut p = tg_params(12);
    p.nu = -1.0;
    let err = FluidSim::new(taylor_green(12, 1.0, p))
        .err()
        .expect("rejected");
    assert!(err.to_string().starts_with("nu"), "{err}");
    let mut p = tg_params(12);
    p.integrator = tait::sph::integrate::Integrator::Verlet;
    p.density = DensityMode::Summation;
    let err = FluidSim::new(taylor_green(12, 1.0, p))
        .err()
        .expect("rejected");
    assert!(err.to_string().starts_with("integrator"), "{err}");
    let mut p = tg_params(12);
    p.wall = WallMode::Seed { restitution: 2.0 };
    let err = FluidSim::new(taylor_green(12, 1.0, p))
        .err()
        .expect("rejected");
    assert!(err.to_string().contains("restitution"), "{err}");
}

/// A standing acoustic wave in a periodic box at rest: with no viscosity the density
/// perturbation oscillates and must not grow (linear stability of pressure + continuity).
#[test]
fn acoustic_wave_at_rest_does_not_grow() {
    let mut sim = FluidSim::new(acoustic_wave(24)).expect("valid");
    let mut worst: f64 = 0.0;
    for k in 1..=20 {
        let ctl = Control {
            t_end: Some(0.05 * k as f64),
            ..Control::default()
        };
        runner::run_quiet(&mut sim, &ctl);
        worst = worst.max(sim.energy_and_density().1);
    }
    // Measured 9.9e-4 (the initial 1e-3 amplitude); before ρ moved into the drift it was 2.3e-2.
    assert!(worst < 1.1e-3, "{worst}");
}

/// A periodic box at rest, inviscid, continuity density with a 10⁻³ density wave along x.
fn acoustic_wave(n: usize) -> tait::sph::fluid::FluidProblem {
    let mut prob = taylor_green(n, 0.0, tg_params(n));
    prob.params.nu = 0.0;
    prob.params.density = DensityMode::Continuity;
    for i in 0..prob.len() {
        prob.rho[i] = 1.0 + 1e-3 * (2.0 * std::f64::consts::PI * prob.pos[0][i]).cos();
    }
    prob
}

/// The standing wave of [`acoustic_wave_at_rest_does_not_grow`] under the Verlet scheme, whose
/// rates (a and dρ/dt) come from one evaluation: without diffusion the leap is neutral
/// (measured 9.9e-4, the initial amplitude, over 1 s); with δ-SPH 0.5 the wave must not grow
/// either (measured 8.1e-4 over 1 s: damped). That needs the leap to take the diffusive rate of the
/// level before: leaping over δ-SPH at the current level (Richardson's scheme) diverged
/// within 0.2 s here, and the Re = 100 cavity within 20 steps (docs/fluid.md).
#[test]
fn verlet_acoustic_wave_does_not_grow_with_or_without_delta_sph() {
    let run = |delta: f64, t_end: f64| {
        let mut prob = acoustic_wave(24);
        prob.params.delta_sph = delta;
        prob.params.integrator = tait::sph::integrate::Integrator::Verlet;
        let mut sim = FluidSim::new(prob).expect("valid");
        let mut worst: f64 = 0.0;
        for k in 1..=20 {
            let ctl = Control {
                t_end: Some(t_end * k as f64 / 20.0),
                ..Control::default()
            };
            let term = runner::run_quiet(&mut sim, &ctl);
            worst = worst.max(sim.energy_and_density().1);
            if term.status != tait::sph::observer::Status::Completed {
                return f64::INFINITY;
            }
        }
        worst
    };
    let plain = run(0.0, 1.0);
    assert!(plain < 1.1e-3, "no diffusion: {plain}");
    let strong = run(0.5, 1.0);
    assert!(strong < 1.1e-3, "delta 0.5: {strong}");
}

/// The seed's cavity (20×20 inner + 160 fixed boundary particles, side 0.1 m, water, U = 1 mm/s,
/// Re = 100, c₀ = 10U, cubic spline h = 1.3Δx, continuity + δ-SPH 0.1 + α = 0.1, reflection)
/// runs stably to t = 2000 s = 20 L/U with no particle lost; its Ghia errors were 17.2 % / 5.9 %.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn seed_cavity_runs_stably_to_steady_state() {
    let (l, u, nu) = (0.1, 1e-3, 1e-6);
    let dx = l / 20.0;
    let p = FluidParams {
        rho0: 1000.0,
        c0: 10.0 * u,
        nu,
        kernel: tait::sph::kernel::KernelKind::CubicSpline,
        h: 1.3 * dx,
        dx,
        density: DensityMode::Continuity,
        pressure_form: tait::sph::fluid::PressureForm::Symmetric,
        delta_sph: 0.1,
        artificial_viscosity: 0.1,
        wall: WallMode::Seed { restitution: 1.0 },
        ..FluidParams::default()
    };
    let prob = fluid_support::seed_cavity(l, u, p);
    assert_eq!(
        prob.kind
            .iter()
            .filter(|k| **k == ParticleKind::Boundary)
            .count(),
        160
    );
    let mut sim = FluidSim::new(prob).expect("valid");
    let ctl = Control {
        t_end: Some(2000.0),
        snapshot_interval: Some(50.0),
        ..Control::default()
    };
    let term = runner::run_quiet(&mut sim, &ctl);
    assert_eq!(term.status, Status::Completed, "{:?}", term.reason);
    let snap = sim.snapshot(term.steps, term.time);
    let (eu, ev) = fluid_support::ghia_errors_scaled(&snap, dx, u, l);
    assert!(eu < 0.25 && ev < 0.10, "{eu} {ev}");
    let (x, y) = sim.fluid_position();
    assert!(x
        .iter()
        .zip(y)
        .all(|(&a, &b)| (0.0..=l).contains(&a) && (0.0..=l).contains(&b)));
}

/// The run loop continues a scheme from its own clock: four runs to 0.25, 0.5, 0.75 and 1 × t
/// take exactly the steps of one run to t with output times at the same four instants (each
/// stage end shortens a step as an output time does), so the states are bit-identical.
#[test]
fn a_run_continued_in_stages_equals_one_run_with_outputs_at_the_stage_ends() {
    // 5·2⁻⁷ s: the quarters and their sums are exact in binary, so the stage ends and the
    // output times are the same numbers (about 5 steps a quarter).
    let t = 0.0390625;
    let mut once = FluidSim::new(taylor_green(12, 1.0, tg_params(12))).expect("valid");
    let whole = runner::run_quiet(
        &mut once,
        &Control {
            t_end: Some(t),
            snapshot_interval: Some(0.25 * t),
            ..Control::default()
        },
    );
    let mut staged = FluidSim::new(taylor_green(12, 1.0, tg_params(12))).expect("valid");
    let mut last = None;
    for k in 1..=4 {
        last = Some(runner::run_quiet(
            &mut staged,
            &Control::until(0.25 * t * k as f64),
        ));
    }
    let last = last.expect("four stages");
    assert_eq!(whole.status, Status::Completed);
    assert_eq!(last.status, Status::Completed);
    assert_eq!((last.steps, last.time), (whole.steps, whole.time));
    assert_eq!(
        staged.snapshot(staged.steps(), staged.time()),
        once.snapshot(once.steps(), once.time())
    );
}
