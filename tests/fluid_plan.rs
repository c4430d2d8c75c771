//! The speed machinery changes nothing physical: the Verlet skin, renumbering particles in cell
//! order and the plan-specialised pair loops against their plain counterparts.
mod fluid_support;

use fluid_support::{cavity, channel, taylor_green};
use tait::sph::fluid::{DensityMode, FluidParams, FluidProblem, FluidSim, PressureForm};
use tait::sph::observer::Status;
use tait::sph::runner::{self, Control};
use tait::sph::snapshot::Snapshot;

fn run(problem: FluidProblem, steps: u64, all_terms: bool) -> (Snapshot, FluidSim) {
    let mut sim = FluidSim::new(problem).expect("valid problem");
    if all_terms {
        sim.use_all_terms();
    }
    run_sim(sim, steps)
}

/// `steps` runner steps of a scene already built (and configured), its final snapshot.
fn run_sim(mut sim: FluidSim, steps: u64) -> (Snapshot, FluidSim) {
    let ctl = Control {
        max_steps: steps,
        ..Control::default()
    };
    let term = runner::run_quiet(&mut sim, &ctl);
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
        // The gather loops: their sums run over each particle's list in list order, so extra
        // zero terms change nothing. (The half-list loops' stripes follow the cell rows, whose
        // size the skin changes; `half_lists_equal_the_gather_loops` covers them.)
        let base = FluidParams {
            reorder: false,
            half_pairs: false,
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

/// Scenes with several stripes each, so that sweeps run in parallel (48² fluid particles),
/// covering every pair term: the TVF cavity (summation density, Hu & Adams pressure, Morris
/// viscosity, transport velocity, moving Adami walls), a channel under gravity (continuity,
/// δ-SPH with the Fourtakas correction, symmetric pressure, artificial viscosity, periodic x)
/// and Taylor–Green (periodic in both axes, so pairs across the y boundary are "far"; δ-SPH,
/// shifting).
fn half_list_scenes() -> Vec<(&'static str, FluidProblem)> {
    let n = 48;
    let dx = 1.0 / n as f64;
    vec![
        ("cavity", cavity(n, 3, 1.0, cavity_params(n))),
        (
            "channel under gravity",
            channel(
                n,
                48,
                3,
                1.0,
                0.0,
                FluidParams {
                    rho0: 1000.0,
                    c0: 40.0,
                    gamma: 7.0,
                    nu: 1e-6,
                    gravity: [0.3, -9.81],
                    h: dx,
                    dx,
                    density: DensityMode::Continuity,
                    pressure_form: PressureForm::Symmetric,
                    delta_sph: 0.1,
                    artificial_viscosity: 0.02,
                    ..FluidParams::default()
                },
            ),
        ),
        (
            "taylor-green",
            taylor_green(
                n,
                1.0,
                FluidParams {
                    rho0: 1.0,
                    c0: 10.0,
                    gamma: 1.0,
                    nu: 0.01,
                    h: dx,
                    dx,
                    density: DensityMode::Continuity,
                    delta_sph: 0.2,
                    shifting: 6.0,
                    ..FluidParams::default()
                },
            ),
        ),
    ]
}

#[test]
fn half_lists_equal_the_gather_loops() {
    // Evaluating a pair once and applying it to both particles reorders each particle's sums
    // (and factors 1/m out of a product): rounding at 1e-16 relative per evaluation. Over 100
    // steps the particle systems amplify it (an e-fold per ~0.3 s of the cavity, docs/fluid.md;
    // 100 steps are t < 0.1 s here): measured 1.3e-12 (cavity, U = 1 m/s, p ~ 100 Pa),
    // 7.1e-10 (channel, p up to ρgH ≈ 1e4 Pa: 7e-14 relative), 2.4e-13 (Taylor–Green). The
    // bound, 1e-7 absolute (1e-11 of the channel's pressure), is far below what a wrong term
    // gives: a wrong sign of the b side's hydrostatic correction moves the channel by 840 Pa,
    // a 1 % error in the b side's artificial stress the cavity by 7e-6.
    for (name, problem) in half_list_scenes() {
        let gather = |p: FluidProblem| FluidProblem {
            params: FluidParams {
                half_pairs: false,
                ..p.params.clone()
            },
            ..p
        };
        let (half, sim) = run(problem.clone(), 100, false);
        let (full, _) = run(gather(problem), 100, false);
        let d = max_difference(&half, &full);
        assert!(d < 1e-7, "{name}: half lists differ from gather by {d}");
        assert!(sim.uses_half_lists(), "{name}: the half path must have run");
    }
}

#[test]
fn the_drifts_continuity_from_the_pair_cache_changes_no_bit() {
    // Kick–drift–kick takes dρ/dt in the drift at the positions, densities and volumes of the
    // last evaluation, only the velocities changed: the cache hands it that evaluation's ∇W_ab
    // and δ-SPH parts, and the sums are formed in the same order, so every bit is the same. A
    // scene that sums its density (the TVF cavity) has no continuity sweep and must not read
    // the cache; the other two (walls, gravity with the Fourtakas correction, periodic far
    // pairs) must read it every step.
    for (name, problem) in half_list_scenes() {
        let steps = 100;
        let (cached, sim) = run(problem.clone(), steps, false);
        let mut plain = FluidSim::new(problem.clone()).expect("valid problem");
        plain.without_pair_cache();
        let (apart, plain) = run_sim(plain, steps);
        assert_eq!(max_difference(&cached, &apart), 0.0, "{name}");
        assert_eq!(
            plain.pair_cache_reads(),
            0,
            "{name}: the baseline read the cache"
        );
        let sums = problem.params.density == DensityMode::Summation;
        let expected = if sums { 0 } else { steps };
        assert_eq!(sim.pair_cache_reads(), expected, "{name}");
        let n = sim.fluid_count() + sim.boundary_count();
        eprintln!(
            "{name}: {n} particles, pair cache {} B ({} B per particle)",
            sim.pair_cache_bytes(),
            sim.pair_cache_bytes() / n
        );
    }
}

#[test]
fn verlet_fused_half_lists_equal_the_fused_gather_loop() {
    // The Verlet scheme takes dρ/dt (and the diffusive parts it lags) from the momentum
    // traversal itself; with `half_pairs: false` that traversal is the gather loop, which
    // visits each pair from both sides. The two are the same sums in another order, so the
    // bound of `half_lists_equal_the_gather_loops` holds (measured: channel 7.6e-10,
    // Taylor–Green 2.0e-13; against the symplectic scheme 5.3 and 4.8e-3); a wrong fused term
    // — the b side's δ-SPH hydrostatic correction, a wall counted with its velocity, a
    // diffusive part missing on one side — moves them by orders more.
    for (name, problem) in half_list_scenes().into_iter().skip(1) {
        let verlet = |p: FluidProblem, half_pairs: bool| FluidProblem {
            params: FluidParams {
                integrator: tait::sph::integrate::Integrator::Verlet,
                half_pairs,
                ..p.params.clone()
            },
            ..p
        };
        let (fused, sim) = run(verlet(problem.clone(), true), 100, false);
        let (apart, other) = run(verlet(problem.clone(), false), 100, false);
        let d = max_difference(&fused, &apart);
        assert!(
            d < 1e-7,
            "{name}: fused rates differ from the separate loops by {d}"
        );
        assert!(sim.uses_half_lists() && !other.uses_half_lists(), "{name}");
        // And the scheme is not the symplectic one under another name.
        let (kdk, _) = run(problem, 100, false);
        assert!(max_difference(&fused, &kdk) > 1e3 * d.max(1e-12), "{name}");
    }
}

#[test]
fn half_list_results_do_not_depend_on_the_thread_count() {
    // Stripes are fixed by the particles, not the threads, and each particle receives its
    // contributions in one fixed order: 1 and 2 threads give the same bits.
    for (name, problem) in half_list_scenes() {
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            pool.install(|| run(problem.clone(), 60, false).0)
        };
        assert_eq!(max_difference(&on(1), &on(2)), 0.0, "{name}");
    }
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
        let top = (0..p.len())
            .filter(|&i| p.kind[i] == tait::sph::snapshot::ParticleKind::Fluid)
            .max_by(|&a, &b| p.pos[1][a].total_cmp(&p.pos[1][b]))
            .expect("fluid");
        p.vel[1][top] = 8.0;
        let mut sim = FluidSim::new(p).expect("valid");
        let ctl = Control {
            max_steps: 40,
            ..Control::default()
        };
        let term = runner::run_quiet(&mut sim, &ctl);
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
