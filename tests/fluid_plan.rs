//! The speed machinery changes nothing physical: the Verlet skin, renumbering particles in cell
//! order and the plan-specialised pair loops against their plain counterparts.
mod fluid_support;

use fluid_support::{cavity, channel, taylor_green};
use tait::sph::fluid::{
    DensityMode, FluidParams, FluidProblem, FluidSim, PressureForm, RunControl,
};
use tait::sph::observer::{CancelToken, NoObserver, Status};
use tait::sph::snapshot::Snapshot;

fn run(problem: FluidProblem, steps: u64, all_terms: bool) -> (Snapshot, FluidSim) {
    let mut sim = FluidSim::new(problem).expect("valid problem");
    if all_terms {
        sim.use_all_terms();
    }
    let ctl = RunControl {
        t_end: f64::INFINITY,
        max_steps: steps,
        output_interval: 1e9,
        ..RunControl::default()
    };
    let term = sim.run(&ctl, &mut NoObserver, &CancelToken::new());
    assert_eq!(term.status, Status::Completed, "{:?}", term.reason);
    (sim.snapshot(sim.steps(), sim.time()), sim)
}

/// Largest |a − b| over every field and position, in the caller's particle order.
fn max_difference(a: &Snapshot, b: &Snapshot) -> f64 {
    for (fa, fb) in a.fields.iter().zip(&b.fields) {
        assert_eq!(fa.name, fb.name);
    }
    a.max_difference(b)
}

fn cavity_params(n: usize) -> FluidParams {
    let dx = 1.0 / n as f64;
    FluidParams {
        rho0: 1.0,
        c0: 10.0,
        gamma: 1.0,
        nu: 0.01,
        h: dx,
        dx,
        transport_velocity: Some(100.0),
        background_pressure: 100.0,
        ..FluidParams::default()
    }
}

#[test]
fn verlet_skin_changes_no_bit_of_the_result() {
    // Pairs between the support and support + skin add exact zeros (the kernels vanish exactly
    // for r ≥ support) and lists stay ascending, so every sum is the same sum: bitwise equality.
    let steps = 300;
    for (name, make) in [
        (
            "cavity",
            (|p| cavity(16, 3, 1.0, p)) as fn(FluidParams) -> FluidProblem,
        ),
        ("taylor-green", |p| taylor_green(16, 1.0, p)),
    ] {
        let base = FluidParams {
            reorder: false,
            ..cavity_params(16)
        };
        let (plain, s0) = run(
            make(FluidParams {
                neighbour_skin: 0.0,
                ..base.clone()
            }),
            steps,
            false,
        );
        let (skinned, s1) = run(
            make(FluidParams {
                neighbour_skin: 0.5,
                ..base
            }),
            steps,
            false,
        );
        assert_eq!(max_difference(&plain, &skinned), 0.0, "{name}");
        // And the skin did its job: rebuilds on a fraction of the steps.
        assert_eq!(
            s0.rebuilds(),
            steps + 1,
            "{name}: no skin rebuilds every evaluation"
        );
        assert!(
            s1.rebuilds() < steps / 2,
            "{name}: {} rebuilds in {steps} steps",
            s1.rebuilds()
        );
    }
}

#[test]
fn renumbering_in_cell_order_changes_only_rounding() {
    // Renumbering changes the order of each particle's neighbour sum, i.e. rounding at 1e-16
    // relative. The cavity's particle system amplifies such differences by an e-fold every
    // ~0.3 s (docs/fluid.md), but 300 steps here are t ≈ 0.43 s, so they stay near 1e-15 against
    // a flow of U = 1 m/s, ρ₀ = 1: 1e-9 in any field or position leaves a wide margin and is a
    // bound a real permutation bug (a field left unpermuted) breaks by orders of magnitude.
    let make = |reorder| {
        cavity(
            16,
            3,
            1.0,
            FluidParams {
                reorder,
                ..cavity_params(16)
            },
        )
    };
    let (a, _) = run(make(false), 300, false);
    let (b, sb) = run(make(true), 300, false);
    let d = max_difference(&a, &b);
    assert!(d < 1e-9, "renumbered run differs by {d}");
    assert!(sb.rebuilds() > 1);
}

#[test]
fn planned_path_equals_the_all_terms_path_bit_for_bit() {
    // A scene needing few terms runs the loop specialised to them; the all-terms loop computes
    // every optional term with the scene's zero coefficients, each adding an exact 0.
    let dx = 1.0 / 20.0;
    let scenes: Vec<(&str, FluidProblem)> = vec![
        (
            "poiseuille (viscosity + body force)",
            channel(
                20,
                8,
                3,
                1.0,
                0.0,
                FluidParams {
                    rho0: 1.0,
                    c0: 1.0,
                    gamma: 1.0,
                    nu: 0.1,
                    gravity: [0.5, 0.0],
                    h: dx,
                    dx,
                    ..FluidParams::default()
                },
            ),
        ),
        (
            "taylor-green (continuity, symmetric pressure, inviscid)",
            taylor_green(
                20,
                1.0,
                FluidParams {
                    rho0: 1.0,
                    c0: 10.0,
                    gamma: 1.0,
                    h: dx,
                    dx,
                    density: DensityMode::Continuity,
                    pressure_form: PressureForm::Symmetric,
                    ..FluidParams::default()
                },
            ),
        ),
    ];
    for (name, problem) in scenes {
        let (planned, sim) = run(problem.clone(), 200, false);
        let (all, sim_all) = run(problem, 200, true);
        assert_ne!(
            sim.plan(),
            sim_all.plan(),
            "{name}: the baseline must differ in plan"
        );
        assert_eq!(max_difference(&planned, &all), 0.0, "{name}");
    }
}

#[test]
fn wall_guard_mirrors_a_particle_back_and_counts_it() {
    // One fluid particle next to the lid flung upwards at 0.8 c₀ (8 m/s, 8 U): it reaches the wall line within
    // a few steps, before the wall's pressure can stop it. Without the guard the detector ends
    // the run naming the crossing; with it the particle is mirrored back, counted, and the run
    // goes on with every fluid particle inside the unit square.
    let n = 12;
    let fling = |wall_guard| {
        let mut p = cavity(
            n,
            3,
            1.0,
            FluidParams {
                wall_guard,
                ..cavity_params(n)
            },
        );
        let top = (0..p.x.len())
            .filter(|&i| p.kind[i] == tait::sph::snapshot::ParticleKind::Fluid)
            .max_by(|&a, &b| p.y[a].total_cmp(&p.y[b]))
            .expect("fluid");
        p.vy[top] = 8.0;
        let mut sim = FluidSim::new(p).expect("valid");
        let ctl = RunControl {
            t_end: f64::INFINITY,
            max_steps: 40,
            output_interval: 1e9,
            ..RunControl::default()
        };
        let term = sim.run(&ctl, &mut NoObserver, &CancelToken::new());
        (term, sim)
    };
    let (term, sim) = fling(false);
    assert_eq!(term.status, Status::Diverged);
    let why = term.reason.unwrap_or_default();
    assert!(why.contains("crossed a wall"), "{why}");
    assert_eq!(sim.wall_guard_reflections(), 0);
    let (term, sim) = fling(true);
    assert_eq!(term.status, Status::Completed, "{:?}", term.reason);
    assert!(sim.wall_guard_reflections() >= 1);
    let (x, y) = sim.fluid_position();
    assert!(x
        .iter()
        .zip(y)
        .all(|(&a, &b)| (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b)));
}
