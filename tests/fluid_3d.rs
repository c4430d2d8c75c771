//! The fluid core in three dimensions: the same code as 2D with D = 3 (`FluidSim<3>`). Each test
//! holds a 3D scene to a property it must have whatever the dimension — the pair-once loops
//! equal the gather loops and do not depend on the thread count, a checkpoint continues bit for
//! bit — or to a solution: the Taylor–Green vortex extruded along z decays as the 2D one does,
//! water at rest in a box carries its weight.
mod fluid_support;

use tait::sph::boundary::seed_reflect::Aabb;
use tait::sph::fluid::{DensityMode, FluidParams, FluidProblem, FluidSim, PressureForm};
use tait::sph::integrate::Integrator;
use tait::sph::neighbours::Periodic;
use tait::sph::observer::Status;
use tait::sph::physics::tait_eos::TaitEos;
use tait::sph::runner::{self, Control};
use tait::sph::snapshot::{ParticleKind, Snapshot};

/// Runs `steps` steps (or to `t_end`) through the one run loop.
fn run<const D: usize>(sim: &mut FluidSim<D>, steps: u64, t_end: Option<f64>) -> Snapshot
where
    FluidSim<D>: runner::Scheme,
{
    let ctl = Control {
        max_steps: steps,
        t_end,
        ..Control::default()
    };
    let term = runner::run_quiet(sim, &ctl);
    assert_eq!(term.status, Status::Completed, "{:?}", term.reason);
    sim.snapshot(sim.steps(), sim.time())
}

/// Cell centres of an n₀ × n₁ × n₂ lattice of spacing `dx` from the origin, x fastest.
fn cell_centres(n: [usize; 3], dx: f64) -> [Vec<f64>; 3] {
    let mut pos: [Vec<f64>; 3] = Default::default();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for (axis, c) in [i, j, k].into_iter().enumerate() {
                    pos[axis].push((c as f64 + 0.5) * dx);
                }
            }
        }
    }
    pos
}

/// The 2D Taylor–Green vortex (side 1, period 1 in x and y) on `n`² particles, repeated over
/// `nz` layers along z (period nz/n): the exact velocity and pressure of
/// [`fluid_support::taylor_green`] in every layer, w = 0.
fn taylor_green_3d(n: usize, nz: usize, u: f64, params: FluidParams<3>) -> FluidProblem<3> {
    use std::f64::consts::PI;
    let dx = 1.0 / n as f64;
    let pos = cell_centres([n, n, nz], dx);
    let eos = TaitEos::from_sound_speed(params.rho0, params.c0, params.gamma);
    let rho0 = params.rho0;
    let kind = vec![ParticleKind::Fluid; pos[0].len()];
    let mut p = FluidProblem::lattice_in(pos, kind, params);
    for i in 0..p.len() {
        let (a, b) = (2.0 * PI * p.pos[0][i], 2.0 * PI * p.pos[1][i]);
        p.vel[0][i] = -u * a.cos() * b.sin();
        p.vel[1][i] = u * a.sin() * b.cos();
        let pr = -0.25 * rho0 * u * u * ((2.0 * a).cos() + (2.0 * b).cos());
        p.rho[i] = eos.density(pr);
    }
    p.periodicity = Periodic {
        axes: [
            Some((0.0, 1.0)),
            Some((0.0, 1.0)),
            Some((0.0, nz as f64 * dx)),
        ],
    };
    p
}

/// The Taylor–Green parameters of `cases/taylor_green.json` (continuity density, δ-SPH 0.5,
/// shifting A = 12, quintic h = dx, c₀ = 10 U, γ = 1, ν = 0.01 m²/s: Re = 100).
fn tg_params<const D: usize>(n: usize) -> FluidParams<D> {
    let dx = 1.0 / n as f64;
    FluidParams {
        rho0: 1.0,
        c0: 10.0,
        gamma: 1.0,
        nu: 0.01,
        h: dx,
        dx,
        density: DensityMode::Continuity,
        delta_sph: 0.5,
        shifting: 12.0,
        ..FluidParams::default()
    }
}

/// Water at rest in a closed box, `n` particles along x and y, `nz` along z (gravity −z),
/// hydrostatic start (each fluid particle fills its cell: m = ρΔx³), `layers` Adami wall
/// layers on every side; the box is `n`Δx × `n`Δx × `nz`Δx with Δx = `dx`.
fn tank_3d(n: usize, nz: usize, layers: usize, dx: f64, params: FluidParams<3>) -> FluidProblem<3> {
    let l = layers as isize;
    let mut pos: [Vec<f64>; 3] = Default::default();
    let mut kind = Vec::new();
    let (ni, nk) = (n as isize, nz as isize);
    for k in -l..nk + l {
        for j in -l..ni + l {
            for i in -l..ni + l {
                let fluid = (0..ni).contains(&i) && (0..ni).contains(&j) && (0..nk).contains(&k);
                // Walls on the sides and the bottom; the top is open (free surface).
                if !fluid && k >= nk {
                    continue;
                }
                pos[0].push((i as f64 + 0.5) * dx);
                pos[1].push((j as f64 + 0.5) * dx);
                pos[2].push((k as f64 + 0.5) * dx);
                kind.push(if fluid {
                    ParticleKind::Fluid
                } else {
                    ParticleKind::Boundary
                });
            }
        }
    }
    let eos = TaitEos::from_sound_speed(params.rho0, params.c0, params.gamma);
    let (rho0, g) = (params.rho0, params.gravity[2].abs());
    let height = nz as f64 * dx;
    let mut p = FluidProblem::lattice_in(pos, kind, params);
    for i in 0..p.len() {
        if p.kind[i] == ParticleKind::Fluid {
            p.rho[i] = eos.density(rho0 * g * (height - p.pos[2][i]));
            p.mass[i] = p.rho[i] * dx * dx * dx;
        }
    }
    let side = n as f64 * dx;
    p.container = Some(Aabb {
        min: [0.0, 0.0, 0.0],
        max: [side, side, f64::INFINITY],
    });
    p
}

/// The parameters of `cases/hydrostatic_tank.json` for a water depth `height` (m): continuity
/// density with δ-SPH 0.1 and the Fourtakas correction, symmetric pressure gradient, γ = 7,
/// c₀ = 10√(2gH), ν = 1e-6 m²/s plus artificial viscosity 0.02, quintic h = dx.
fn tank_params(dx: f64, height: f64) -> FluidParams<3> {
    let g = 9.81;
    FluidParams {
        rho0: 1000.0,
        c0: 10.0 * (2.0 * g * height).sqrt(),
        gamma: 7.0,
        nu: 1e-6,
        gravity: [0.0, 0.0, -g],
        h: dx,
        dx,
        density: DensityMode::Continuity,
        pressure_form: PressureForm::Symmetric,
        delta_sph: 0.1,
        artificial_viscosity: 0.02,
        ..FluidParams::default()
    }
}

/// Scenes that between them switch on every term of the 3D pair loops: periodic Taylor–Green
/// with δ-SPH and shifting; the same with the transport-velocity formulation (summation
/// density, artificial stress); a tank under gravity with Adami walls, artificial viscosity,
/// the symmetric pressure form and the Fourtakas term.
fn scenes_3d() -> Vec<(&'static str, FluidProblem<3>)> {
    let n = 12;
    let tvf = FluidParams {
        density: DensityMode::Summation,
        delta_sph: 0.0,
        shifting: 0.0,
        transport_velocity: Some(100.0),
        background_pressure: 100.0,
        ..tg_params(n)
    };
    vec![
        ("taylor-green", taylor_green_3d(n, 8, 1.0, tg_params(n))),
        (
            "taylor-green, transport velocity",
            taylor_green_3d(n, 8, 1.0, tvf),
        ),
        ("tank", tank_3d(8, 8, 3, 0.125, tank_params(0.125, 1.0))),
    ]
}

/// Largest |a − b| over every field and position.
fn max_difference(a: &Snapshot, b: &Snapshot) -> f64 {
    for (fa, fb) in a.fields.iter().zip(&b.fields) {
        assert_eq!(fa.name, fb.name);
    }
    a.max_difference(b)
}

#[test]
fn three_d_half_lists_equal_the_gather_loops() {
    // As in 2D (`tests/fluid_plan.rs::half_lists_equal_the_gather_loops`): the pair-once loops
    // over stripes of cell planes reorder each particle's sums, so the two paths differ by
    // rounding amplified over the steps. Measured after 60 steps: Taylor–Green 1.1e-13,
    // transport velocity 8.5e-14, tank 5.0e-10 (p ~ ρgH ≈ 1e4 Pa: 5e-14 relative). The bound,
    // 1e-7 absolute, is the 2D one; the loops are the 2D code with D = 3, whose wrong b-side
    // terms the 2D test measured at 7e-6 to 840 Pa.
    for (name, problem) in scenes_3d() {
        let gather = FluidProblem {
            params: FluidParams {
                half_pairs: false,
                ..problem.params.clone()
            },
            ..problem.clone()
        };
        let mut half = FluidSim::new(problem).expect("valid 3D problem");
        let mut full = FluidSim::new(gather).expect("valid 3D problem");
        let (a, b) = (run(&mut half, 60, None), run(&mut full, 60, None));
        assert!(half.uses_half_lists() && !full.uses_half_lists(), "{name}");
        let d = max_difference(&a, &b);
        eprintln!("{name}: half lists against gather {d:.2e}");
        assert!(d < 1e-7, "{name}: half lists differ from gather by {d}");
        assert_eq!(a.z.len(), a.x.len(), "{name}: a 3D snapshot carries z");
    }
}

#[test]
fn three_d_results_do_not_depend_on_the_thread_count() {
    for (name, problem) in scenes_3d() {
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            pool.install(|| {
                let mut sim = FluidSim::new(problem.clone()).expect("valid");
                run(&mut sim, 40, None)
            })
        };
        assert_eq!(max_difference(&on(1), &on(2)), 0.0, "{name}");
    }
}

#[test]
fn a_3d_run_restored_from_its_state_continues_bit_for_bit() {
    // The checkpoint state of a 3D scene (per-axis arrays as lists of three, derivatives and
    // wall states flattened) puts back everything the next steps read, with the Verlet scheme
    // (history and lagged rates) as with the symplectic one. The restored scene is one that
    // started elsewhere, so a restore that missed something would show.
    let mut saved = None;
    for integrator in [Integrator::Symplectic, Integrator::Verlet] {
        let (_, mut problem) = scenes_3d().remove(2);
        problem.params.integrator = integrator;
        problem.params.shifting = 0.0;
        let mut once = FluidSim::new(problem.clone()).expect("valid");
        run(&mut once, 30, None);
        let state = once.save_state();
        let end = run(&mut once, 60, None);
        // Restore into a scene started differently (fluid pushed along x at 0.01 m/s): only
        // a restore of every array the steps read brings it onto the saved run's path.
        let mut pushed = problem.clone();
        for i in 0..pushed.len() {
            if pushed.kind[i] == ParticleKind::Fluid {
                pushed.vel[0][i] = 0.01;
            }
        }
        let mut other = FluidSim::new(pushed.clone()).expect("valid");
        let apart = run(&mut other, 60, None);
        assert!(max_difference(&end, &apart) > 1e-4, "{integrator:?}");
        let mut again = FluidSim::new(pushed).expect("valid");
        again
            .restore_state(state.clone())
            .expect("a state of this scene");
        let resumed = run(&mut again, 60, None);
        assert_eq!(max_difference(&end, &resumed), 0.0, "{integrator:?}");
        saved = Some(state);
    }
    // A 2D scene refuses a 3D state by name.
    let state = saved.expect("a saved state");
    let mut flat =
        FluidSim::new(fluid_support::taylor_green(12, 1.0, tg_params(12))).expect("valid");
    let err = flat
        .restore_state(state)
        .expect_err("3D state into a 2D scene");
    assert!(err.contains("3D scene"), "{err}");
}

#[test]
fn an_extruded_taylor_green_vortex_decays_as_the_2d_one() {
    // The vortex does not depend on z, so a 3D run of it is the 2D problem with a 3D kernel.
    // Error: the mode's amplitude (projection on the exact field) against e^{−8π²νt}.
    // t = 0.25 s (exact decay 0.82): measured at 20², 2D 1.26 %, 3D 1.75 %.
    // The lattice moments of the 3D kernel, its gradient and the viscous operator are exact to
    // 0.1 % (as in 2D), so the gap lies in δ-SPH and shifting, tuned in 2D.
    //
    // Known and open (issue #14): with shifting the z-symmetric state is unstable in 3D. The
    // rounding-level w (1e-16) grows at ≈ 60/s: |w| 5.9e-12 m/s at t = 0.1 s, 8.6e-8 at 0.25 s,
    // 2.0e-2 at 0.5 s (U = 1 m/s); without shifting it stays at 1e-13 but the vortex itself
    // decays wrongly (amplitude 64 % off at 20² in 2D and 3D alike). At 0.5 s the amplitude
    // errors are 2.33 % (2D) and 3.02 % (3D) at 20², 1.20 % and 1.58 % at 30².
    //
    // Bounds: both errors under 4 %, within one percentage point of each other (a 3D term off
    // by 1 % — a viscous Laplacian scaled by 2/3, a kernel normalised for 2D — moves the 3D
    // error by several points), and w still at rounding level at 0.25 s (below 1e-6 m/s).
    let n = 20;
    let t = 0.25;
    let mut flat = FluidSim::new(fluid_support::taylor_green(n, 1.0, tg_params(n))).expect("2D");
    let mut deep = FluidSim::new(taylor_green_3d(n, 8, 1.0, tg_params(n))).expect("3D");
    run(&mut flat, u64::MAX, Some(t));
    run(&mut deep, u64::MAX, Some(t));
    let (e2, e3) = (tg_amplitude_error(&flat), tg_amplitude_error(&deep));
    let w = deep.fluid_velocities()[2]
        .iter()
        .fold(0.0f64, |m, w| m.max(w.abs()));
    eprintln!("Taylor–Green amplitude error at {n}², t = {t} s: 2D {e2:.4e}, 3D {e3:.4e}; |w| {w:.3e} m/s");
    assert!(e2 < 0.04 && e3 < 0.04, "2D {e2}, 3D {e3}");
    assert!((e3 - e2).abs() < 0.01, "2D {e2}, 3D {e3}");
    assert!(w < 1e-6, "w = {w} m/s");
}

#[test]
fn water_at_rest_in_a_3d_tank_carries_its_weight() {
    // Bottom pressure of a 1 m deep tank against ρ₀gH at the bottom row, after the start's
    // acoustic transient has been damped (2 s = 90 sound crossings): the issue's target is 1 %.
    // Measured 0.51 % at 10 × 10 × 10 (2D tank at 20 × 20 after 10 s: 0.64 %), largest speed
    // 4.4e-3 m/s. Also: no particle leaves through a wall (the run would end as diverged).
    let (n, dx) = (10, 0.1);
    let height = n as f64 * dx;
    let mut sim = FluidSim::new(tank_3d(n, n, 3, dx, tank_params(dx, height))).expect("tank");
    let snap = run(&mut sim, u64::MAX, Some(2.0));
    let p = snap.field("p").expect("pressure");
    let (mut s, mut count) = (0.0, 0);
    for i in 0..snap.len() {
        if snap.kind[i] == ParticleKind::Fluid && snap.z[i] < dx {
            s += p.values[i] / (1000.0 * 9.81 * (height - 0.5 * dx));
            count += 1;
        }
    }
    assert_eq!(count, n * n);
    let err = (s / count as f64 - 1.0).abs();
    eprintln!("3D tank bottom pressure error {err:.4e}");
    assert!(err < 0.01, "bottom pressure off by {err}");
    let v = sim.fluid_velocities();
    let vmax = (0..sim.fluid_count())
        .map(|a| v.iter().map(|c| c[a] * c[a]).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    eprintln!("3D tank largest speed {vmax:.3e} m/s");
    // At rest against √(gH) = 3.1 m/s: under 1 %.
    assert!(vmax < 0.03, "largest speed {vmax} m/s");
}

/// The Arnold–Beltrami–Childress flow with A = B = C = 1 on the periodic unit cube, k = 2π:
/// u = (sin kz + cos ky, sin kx + cos kz, sin ky + cos kx). Its vorticity is k·u, so u·∇u =
/// ∇(|u|²/2) and it solves the Navier–Stokes equations with p = p₀ − ρ|u|²/2, decaying as
/// e^{−νk²t} (pressure as e^{−2νk²t}) (Ethier & Steinman 1994 give the family; the ABC form is
/// Dombre et al. 1986).
fn beltrami_velocity(p: [f64; 3], t: f64, nu: f64) -> [f64; 3] {
    let k = 2.0 * std::f64::consts::PI;
    let f = (-nu * k * k * t).exp();
    let [x, y, z] = p.map(|c| k * c);
    [
        f * (z.sin() + y.cos()),
        f * (x.sin() + z.cos()),
        f * (y.sin() + x.cos()),
    ]
}

fn beltrami(n: usize, params: FluidParams<3>) -> FluidProblem<3> {
    let dx = 1.0 / n as f64;
    let pos = cell_centres([n, n, n], dx);
    let eos = TaitEos::from_sound_speed(params.rho0, params.c0, params.gamma);
    let (rho0, nu) = (params.rho0, params.nu);
    let kind = vec![ParticleKind::Fluid; pos[0].len()];
    let mut p = FluidProblem::lattice_in(pos, kind, params);
    for i in 0..p.len() {
        let u = beltrami_velocity([p.pos[0][i], p.pos[1][i], p.pos[2][i]], 0.0, nu);
        for (c, uc) in u.iter().enumerate() {
            p.vel[c][i] = *uc;
        }
        // p = −ρ(|u|² − 3)/2: the mean of |u|² over the cube is 3, so the mean pressure is 0.
        let u2: f64 = u.iter().map(|c| c * c).sum();
        p.rho[i] = eos.density(-0.5 * rho0 * (u2 - 3.0));
    }
    p.periodicity = Periodic {
        axes: [Some((0.0, 1.0)); 3],
    };
    p
}

/// RMS of |v − v_exact| over the fluid, relative to the RMS of |v_exact| (exact field at the
/// particles' current positions).
fn beltrami_error(sim: &FluidSim<3>, nu: f64) -> f64 {
    let (x, v) = (sim.fluid_positions(), sim.fluid_velocities());
    let (mut e2, mut u2) = (0.0, 0.0);
    for a in 0..sim.fluid_count() {
        let u = beltrami_velocity([x[0][a], x[1][a], x[2][a]], sim.time(), nu);
        for c in 0..3 {
            e2 += (v[c][a] - u[c]).powi(2);
            u2 += u[c] * u[c];
        }
    }
    (e2 / u2).sqrt()
}

#[test]
fn the_beltrami_flow_decays_as_the_exact_solution() {
    // A truly three-dimensional exact solution: every velocity component varies along two axes,
    // so a wrong z term of any loop shows. ν = 0.02 m²/s, c₀ = 25 m/s (10 × the largest speed
    // 2.45 m/s), t = 0.25 s (e^{−νk²t} = 0.82); the Taylor–Green numerics (continuity, δ-SPH
    // 0.5, shifting A = 12, quintic h = dx). Measured relative RMS velocity error 6.47 % at 12³,
    // 3.17 % at 16³, 2.26 % at 20³ (order 2.5, then 1.5); at 16³ δ-SPH 0.1 gives 3.02 %, no
    // shifting 15.0 % (the particles disorder along the flow's stretching directions). Bounds:
    // 4 % at 16³ and an observed order above 1.5 from 12³; the issue's 1 % at 32³ is for
    // `tait validate` once the case ships.
    let nu = 0.02;
    let error = |n: usize| {
        let params = FluidParams {
            c0: 25.0,
            nu,
            ..tg_params(n)
        };
        let mut sim = FluidSim::new(beltrami(n, params)).expect("valid");
        run(&mut sim, u64::MAX, Some(0.25));
        beltrami_error(&sim, nu)
    };
    let (e12, e16) = (error(12), error(16));
    let order = (e12 / e16).ln() / (16.0f64 / 12.0).ln();
    eprintln!(
        "Beltrami relative RMS velocity error: 12³ {e12:.4e}, 16³ {e16:.4e}, order {order:.2}"
    );
    assert!(e16 < 0.04, "relative RMS velocity error {e16} at 16³");
    assert!(order > 1.5, "observed order {order}");
}

/// Relative error of the amplitude of the Taylor–Green mode: the projection of the fluid's
/// (u, v) on the exact field at the particles, Σ v·u_ex / Σ |u_ex|², against e^{−8π²νt}.
fn tg_amplitude_error<const D: usize>(sim: &FluidSim<D>) -> f64 {
    use std::f64::consts::PI;
    let (x, v) = (sim.fluid_positions(), sim.fluid_velocities());
    let decay = |t| tait::cases::reference::taylor_green::peak_speed(1.0, sim.params().nu, 1.0, t);
    let f = decay(sim.time());
    let (mut num, mut den) = (0.0, 0.0);
    for a in 0..sim.fluid_count() {
        let (p, q) = (2.0 * PI * x[0][a], 2.0 * PI * x[1][a]);
        let u = [-p.cos() * q.sin(), p.sin() * q.cos()];
        num += v[0][a] * u[0] + v[1][a] * u[1];
        den += u[0] * u[0] + u[1] * u[1];
    }
    (num / den / f - 1.0).abs()
}

// ---- 3D case files: the builder lays out the scenes above, the scorer measures what they do ----

fn shipped_case(name: &str) -> tait::cases::Case {
    tait::cases::parse_case(tait::cases::shipped::shipped(name).expect("a shipped case"))
        .expect("parses")
}

fn fluid_spec(c: &tait::cases::Case) -> &tait::cases::fluid::FluidSpec {
    match &c.physics {
        tait::cases::model::Physics::Fluid(f) => f,
        _ => panic!("{} is not a fluid case", c.name),
    }
}

/// The case builder's scene against a hand-built one with the case's own parameters: the
/// same particles in the same order with the same initial state, bit for bit.
fn assert_same_layout(case: &tait::cases::Case, hand: impl Fn(FluidParams<3>) -> FluidProblem<3>) {
    let spec = fluid_spec(case);
    let dx = tait::cases::build::spacing(case);
    let built = spec.problem_in::<3>(case, dx).expect("the case lays out");
    let mut expected = hand(built.params.clone());
    // The hand-built scenes leave the container and escape box to the caller.
    expected.container = built.container;
    assert_eq!(built.len(), expected.len(), "{}: particle count", case.name);
    assert_eq!(built.kind, expected.kind, "{}: kinds", case.name);
    assert_eq!(built.pos, expected.pos, "{}: positions", case.name);
    assert_eq!(built.vel, expected.vel, "{}: velocities", case.name);
    assert_eq!(built.rho, expected.rho, "{}: densities", case.name);
    assert_eq!(built.mass, expected.mass, "{}: masses", case.name);
    assert_eq!(
        built.periodicity, expected.periodicity,
        "{}: periodic axes",
        case.name
    );
}

#[test]
fn the_3d_case_files_lay_out_the_scenes_the_tests_above_build() {
    // cases/beltrami.json, cases/taylor_green_3d.json and cases/hydrostatic_tank_3d.json at a
    // test resolution are exactly the hand-built scenes whose physics the tests above check.
    let mut c = shipped_case("beltrami");
    c.resolution.nx = Some(12);
    assert_same_layout(&c, |p| beltrami(12, p));
    let mut c = shipped_case("taylor_green_3d");
    c.resolution.nx = Some(12);
    c.domain.max = [1.0, 1.0, 8.0 * (1.0 / 12.0)].into();
    assert_same_layout(&c, |p| taylor_green_3d(12, 8, 1.0, p));
    let mut c = shipped_case("hydrostatic_tank_3d");
    c.resolution.nx = Some(8);
    assert_same_layout(&c, |p| tank_3d(8, 8, 3, 0.125, p));
    // The tank's walls: sides and floor closed, the top open.
    let built = fluid_spec(&c).problem_in::<3>(&c, 0.125).expect("lays out");
    let container = built.container.expect("a container");
    assert_eq!(container.min, [0.0; 3]);
    assert_eq!(container.max, [1.0, 1.0, f64::INFINITY]);
}

#[test]
fn a_3d_region_obstacle_and_lid_are_laid_out_on_the_lattice() {
    // A walled box 1 × 0.5 × 0.4 m at dx = 0.05 (Wendland h = 1.3dx: 3 wall layers), fluid
    // only where x < 0.4, an obstacle [0.6, 0.8] × [0, 0.2] × [0, 0.4] on the floor, the top
    // (y = 0.5) a lid moving at 1 m/s in +x, the z faces walls.
    let json = r#"{
      "name": "box3d", "domain": {"min": [0, 0, 0], "max": [1.0, 0.5, 0.4]},
      "resolution": {"dx": 0.05}, "kernel": {"type": "wendland_c2", "h_over_dx": 1.3},
      "physics": {"fluid": {"density": 1000, "viscosity": 1e-6, "reference_velocity": 1,
        "edges": {"bottom": "wall", "top": {"moving_wall": [1.0, 0.0, 0.0]}, "left": "wall",
                  "right": "wall", "z_min": "wall", "z_max": "wall"},
        "fluid_region": {"min": [0, 0, 0], "max": [0.4, 0.5, 0.4]},
        "obstacles": [{"min": [0.6, 0.0, 0.0], "max": [0.8, 0.2, 0.4]}]}},
      "run": {"stop": "time", "t_end": 0.01}}"#;
    let case = tait::cases::parse_case(json).expect("parses");
    assert!(tait::cases::validate::validate(&case).is_empty());
    let p = fluid_spec(&case)
        .problem_in::<3>(&case, 0.05)
        .expect("lays out");
    let layers = 3.0;
    let reach = layers * 0.05;
    let (mut fluid, mut obstacle, mut lid) = (0, 0, 0);
    for i in 0..p.len() {
        let x = [p.pos[0][i], p.pos[1][i], p.pos[2][i]];
        let inside =
            x[0] > 0.0 && x[0] < 1.0 && x[1] > 0.0 && x[1] < 0.5 && x[2] > 0.0 && x[2] < 0.4;
        let in_obstacle = inside && x[0] > 0.6 && x[0] < 0.8 && x[1] < 0.2;
        match p.kind[i] {
            ParticleKind::Fluid => {
                fluid += 1;
                assert!(inside && x[0] < 0.4, "fluid at {x:?}");
            }
            ParticleKind::Boundary => {
                assert!(
                    !inside || in_obstacle,
                    "a wall particle inside the fluid at {x:?}"
                );
                if in_obstacle {
                    obstacle += 1;
                    // Within `reach` of one of the obstacle's faces.
                    let depth = (x[0] - 0.6)
                        .min(0.8 - x[0])
                        .min(x[1])
                        .min(0.2 - x[1])
                        .min(x[2])
                        .min(0.4 - x[2]);
                    assert!(
                        depth < reach,
                        "an obstacle particle {depth} m deep at {x:?}"
                    );
                }
                // Every particle above the lid moves with it, edges and corners included; no
                // other wall moves.
                let v = [p.vel[0][i], p.vel[1][i], p.vel[2][i]];
                if x[1] > 0.5 {
                    lid += 1;
                    assert_eq!(v, [1.0, 0.0, 0.0], "lid particle at {x:?}");
                } else {
                    assert_eq!(v, [0.0; 3], "wall particle at {x:?}");
                }
            }
        }
    }
    // 8 × 10 × 8 fluid cells; the obstacle's 4 × 4 × 8 cells are all within 3 cells of a face;
    // the lid frame is 3 layers over the (20 + 6) × (8 + 6) footprint.
    assert_eq!(fluid, 8 * 10 * 8);
    assert_eq!(obstacle, 4 * 4 * 8);
    assert_eq!(lid, 3 * 26 * 14);
    let est = tait::run::estimate(&case);
    assert_eq!(est.particles.fluid, fluid);
    assert_eq!(est.particles.boundary, p.len() - fluid);
}

/// The particle spacing of [`closed_box`], m.
const BOX_DX: f64 = 0.1;

/// A closed box of `n` cells per axis at dx = [`BOX_DX`] in D dimensions, walls on every face.
fn closed_box<const D: usize>(kernel: &str, h_over_dx: f64, n: usize) -> tait::cases::Case {
    let max = vec![n as f64 * BOX_DX; D];
    let edges = if D == 2 {
        r#"{"bottom": "wall", "top": "wall", "left": "wall", "right": "wall"}"#
    } else {
        r#"{"bottom": "wall", "top": "wall", "left": "wall", "right": "wall",
            "z_min": "wall", "z_max": "wall"}"#
    };
    let json = format!(
        r#"{{"name": "box", "domain": {{"min": {min:?}, "max": {max:?}}},
          "resolution": {{"dx": {BOX_DX}}}, "kernel": {{"type": "{kernel}", "h_over_dx": {h_over_dx}}},
          "physics": {{"fluid": {{"density": 1000, "viscosity": 1e-3, "reference_velocity": 1,
            "edges": {edges}}}}},
          "run": {{"stop": "time", "t_end": 0.01}}}}"#,
        min = vec![0.0; D],
    );
    let case = tait::cases::parse_case(&json).expect("parses");
    assert!(tait::cases::validate::validate(&case).is_empty());
    case
}

/// The wall depth of [`tait::cases::fluid::FluidSpec::wall_layers`] in a closed box: every
/// fluid particle's kernel sum Σ_b W_ab (fluid and walls, brute force over all particles) is
/// that of the unbounded lattice, so the walls complete every support; the deepest layer lies
/// within the support of a particle on the face, the next one would not; the estimate counts
/// the particles built.
fn walls_reach_as_deep_as_the_kernel_and_no_deeper<const D: usize>(kind: &str, h_over_dx: f64) {
    use tait::sph::kernel::Kernel as _;
    const CELLS: usize = 6;
    let case = closed_box::<D>(kind, h_over_dx, CELLS);
    let spec = fluid_spec(&case);
    let dx = BOX_DX;
    let p = spec.problem_in::<D>(&case, dx).expect("lays out");
    let layers = spec.wall_layers(&case) as f64;
    let kernel = case.kernel.kind;
    let h = h_over_dx * dx;
    let reach = kernel.support() * h;
    let label = format!("{kind}, h = {h_over_dx} dx, {D}D, {layers} layers");
    // The depth of a wall particle: how far beyond the box it lies along the axis it is
    // farthest out on; a layer j has depth (j − ½)·dx.
    let side = CELLS as f64 * dx;
    let depth = |i: usize| {
        (0..D)
            .map(|a| (-p.pos[a][i]).max(p.pos[a][i] - side))
            .fold(0.0f64, f64::max)
    };
    let deepest = (0..p.len())
        .filter(|&i| p.kind[i] == ParticleKind::Boundary)
        .map(depth)
        .fold(0.0f64, f64::max);
    // 1e-9 m: the lattice's rounding (sites at min + (i + ½)·dx), far below dx/2.
    assert!(
        (deepest - (layers - 0.5) * dx).abs() < 1e-9,
        "{label}: deepest wall particle {deepest} m beyond the box"
    );
    assert!(
        deepest < reach && deepest + dx >= reach,
        "{label}: layers at most (L − ½)dx = {deepest} m deep must reach into, and one more \
         would lie beyond, the support {reach} m"
    );
    // The unbounded lattice's sum: Σ W(|m|·dx) over integer offsets m within the support.
    tait::with_kernel!(kernel, h, tait::sph::kernel::Dim::of::<D>(), |k| {
        let m = (reach / dx).ceil() as i64;
        let mut lattice = 0.0;
        let mut at = [-m; D];
        'offsets: loop {
            let r = at
                .iter()
                .map(|&c| (c as f64 * dx).powi(2))
                .sum::<f64>()
                .sqrt();
            lattice += k.w(r);
            for c in at.iter_mut() {
                *c += 1;
                if *c <= m {
                    continue 'offsets;
                }
                *c = -m;
            }
            break;
        }
        for a in (0..p.len()).filter(|&i| p.kind[i] == ParticleKind::Fluid) {
            let sum: f64 = (0..p.len())
                .map(|b| {
                    let r2: f64 = (0..D).map(|x| (p.pos[x][a] - p.pos[x][b]).powi(2)).sum();
                    k.w(r2.sqrt())
                })
                .sum();
            // 1e-12 relative: the two sums hold the same ≤ 200 terms in another order and
            // with separations rounded at 1e-16 m (a few 1e-14 apart at most); a wall layer
            // too few removes whole terms of ≥ 1e-3 of the sum.
            assert!(
                (sum / lattice - 1.0).abs() < 1e-12,
                "{label}: particle {a} at {:?}: Σ W = {sum} against the lattice's {lattice}",
                (0..D).map(|x| p.pos[x][a]).collect::<Vec<_>>()
            );
        }
    });
    let est = tait::run::estimate(&case);
    let fluid = p.kind.iter().filter(|&&k| k == ParticleKind::Fluid).count();
    assert_eq!(est.particles.fluid, fluid, "{label}: fluid estimate");
    assert_eq!(
        est.particles.boundary,
        p.len() - fluid,
        "{label}: wall estimate"
    );
}

#[test]
fn adami_walls_complete_every_support_with_no_layer_to_spare() {
    // The 3D dam break's cubic spline at h = √3·dx reaches 3.46 dx: 3 layers (the fourth's
    // sites, 3.5 dx beyond the face, are out of every fluid particle's reach); at h = 1.2 dx
    // it reaches 2.4 dx: 2 layers. Wendland C2 at h = 1.5 dx (the cavities) and the quintic
    // at h = dx reach 3 dx, Wendland at the 2D dam break's 1.414 dx 2.83 dx: 3 layers each.
    for (kind, h) in [
        ("cubic_spline", 1.7320508),
        ("cubic_spline", 1.2),
        ("wendland_c2", 1.5),
        ("wendland_c2", 1.414),
        ("quintic", 1.0),
    ] {
        walls_reach_as_deep_as_the_kernel_and_no_deeper::<2>(kind, h);
        walls_reach_as_deep_as_the_kernel_and_no_deeper::<3>(kind, h);
    }
}

/// The final state of a shipped case run through `run_case` (the service's path) at `nx`.
fn run_shipped(
    name: &str,
    edit: impl Fn(&mut tait::cases::Case),
) -> (tait::run::Summary, serde_json::Value, tempfile::TempDir) {
    let mut c = shipped_case(name);
    c.output.vtk = false;
    c.output.checkpoint_interval = None;
    edit(&mut c);
    let dir = tempfile::tempdir().expect("temp dir");
    let s = tait::run::run_case(
        &c,
        &tait::run::RunOptions::new(dir.path()),
        &mut tait::sph::observer::NoObserver,
        &tait::sph::observer::CancelToken::new(),
    )
    .expect("runs");
    assert_eq!(s.status.as_str(), "completed", "{:?}", s.reason);
    let text = std::fs::read_to_string(dir.path().join("final.json")).expect("final.json");
    (s, serde_json::from_str(&text).expect("json"), dir)
}

fn column(v: &serde_json::Value, name: &str) -> Vec<f64> {
    v["particles"][name]
        .as_array()
        .unwrap_or_else(|| panic!("final.json has no {name}"))
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

#[test]
fn the_beltrami_case_is_scored_on_its_final_state() {
    // cases/beltrami.json at 12³: the summary's velocity_rel_rms recomputed here from
    // final.json with this file's own exact field (agreement to 1e-6 relative: final.json
    // prints shortest round-trip decimals of the f64 state, the sums are over 1728 particles).
    // Bound 8 %: the hand-built 12³ scene measured 6.47 % (above), the case lands on output
    // times every 0.05 s, which changes the trajectory by rounding only.
    let (s, f, _dir) = run_shipped("beltrami", |c| c.resolution.nx = Some(12));
    let e = s.errors["velocity_rel_rms"];
    let (x, y, z) = (column(&f, "x"), column(&f, "y"), column(&f, "z"));
    let v = [column(&f, "vx"), column(&f, "vy"), column(&f, "vz")];
    let t = f["time"].as_f64().expect("time");
    let (mut e2, mut u2) = (0.0, 0.0);
    for i in 0..x.len() {
        let u = beltrami_velocity([x[i], y[i], z[i]], t, 0.02);
        for c in 0..3 {
            e2 += (v[c][i] - u[c]).powi(2);
            u2 += u[c] * u[c];
        }
    }
    let mine = (e2 / u2).sqrt();
    eprintln!("Beltrami 12³ through run_case: {e:.4e} (recomputed {mine:.4e})");
    assert!(
        (mine / e - 1.0).abs() < 1e-6,
        "summary {e}, recomputed {mine}"
    );
    assert!(e < 0.08, "relative RMS velocity error {e}");
}

#[test]
fn the_3d_tank_case_is_scored_on_its_bottom_layer() {
    // cases/hydrostatic_tank_3d.json at 8³ for 0.5 s: bottom_pressure_rel recomputed from
    // final.json (the fluid particles below z = dx against ρ₀g(H − dx/2)); bound 2 % (the 10³
    // tank measured 0.51 % at 2 s; at 0.5 s the start-up wave has not settled).
    let (s, f, _dir) = run_shipped("hydrostatic_tank_3d", |c| {
        c.resolution.nx = Some(8);
        c.run.t_end = Some(0.5);
    });
    let e = s.errors["bottom_pressure_rel"];
    let (z, p) = (column(&f, "z"), column(&f, "p"));
    let kind = f["particles"]["kind"].as_array().expect("kinds").clone();
    let dx = 0.125;
    let (mut sum, mut n) = (0.0, 0);
    for i in 0..z.len() {
        if kind[i] == "fluid" && z[i] < dx {
            sum += p[i] / (1000.0 * 9.81 * (1.0 - 0.5 * dx));
            n += 1;
        }
    }
    assert_eq!(n, 64, "the bottom layer");
    let mine = (sum / n as f64 - 1.0).abs();
    eprintln!("3D tank 8³ at 0.5 s through run_case: {e:.4e} (recomputed {mine:.4e})");
    assert!((mine - e).abs() < 1e-9, "summary {e}, recomputed {mine}");
    assert!(e < 0.02, "bottom pressure off by {e}");
}

#[test]
fn the_duct_case_converges_to_the_series_at_second_order() {
    // cases/duct_poiseuille.json at 6 and 10 particles across (dx = 1/6 and 1/10 mm, 8 along
    // the periodic axis): the summary's steady L∞ recomputed from final.json with the library's
    // steady series (tested against White's tabulated centre speed and ∇²u = −F/ν in
    // `cases::reference::duct`), then the observed order. Measured 2.44 % at 10 across, 0.64 %
    // at 20 (the shipped case, order 1.9); bounds: 3 % at 10 across and order above 1.5.
    let run = |n: u32| {
        let dx = 1e-3 / n as f64;
        let (s, f, _dir) = run_shipped("duct_poiseuille", |c| {
            c.resolution.dx = Some(dx);
            c.domain.max = [8.0 * dx, 1e-3, 1e-3].into();
        });
        let e = s.errors["steady_linf_rel"];
        let (y, z, u) = (column(&f, "y"), column(&f, "z"), column(&f, "vx"));
        let (force, nu, a) = (2e-4, 1e-6, 5e-4);
        let umax = tait::cases::reference::duct::u_max(force, nu, a, a);
        let kind = f["particles"]["kind"].as_array().expect("kinds").clone();
        let mut mine: f64 = 0.0;
        for i in (0..y.len()).filter(|&i| kind[i] == "fluid") {
            let exact = tait::cases::reference::duct::steady(y[i] - a, z[i] - a, force, nu, a, a);
            mine = mine.max((u[i] - exact).abs() / umax);
        }
        assert!(
            (mine / e - 1.0).abs() < 1e-6,
            "summary {e}, recomputed {mine}"
        );
        e
    };
    let (e6, e10) = (run(6), run(10));
    let order = (e6 / e10).ln() / (10.0f64 / 6.0).ln();
    eprintln!("duct steady L∞/u_max: 6 across {e6:.4e}, 10 across {e10:.4e}, order {order:.2}");
    assert!(e10 < 0.03, "steady L∞ {e10} at 10 across");
    assert!(order > 1.5, "observed order {order}");
}

/// The surge front series (T, x_front/a) a dam-break run wrote to profiles.csv.
fn front_series(dir: &std::path::Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(dir.join("profiles.csv")).expect("profiles.csv");
    text.lines()
        .filter(|l| l.starts_with("front_vs_T,"))
        .map(|l| {
            let f: Vec<f64> = l
                .split(',')
                .skip(1)
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect();
            (f[0], f[1])
        })
        .collect()
}

#[test]
fn a_column_across_a_3d_tank_surges_as_the_2d_one() {
    // cases/dam_break_column_3d.json at dx = 0.1 m (10 × 20 × 8 particles in the column, no-slip
    // walls on both z faces) against cases/dam_break.json at the same spacing: the fronts at
    // every output time (0.01 s) within 2 % of each other (issue #14). Measured 1.90 %: the 3D
    // front leads by up to 1.7 % at T ≈ 0.9 and trails by up to 1.9 % at T = 3.1 (the z walls'
    // drag).
    let (_, _, dir3) = run_shipped("dam_break_column_3d", |c| {
        c.resolution.dx = Some(0.1);
        c.domain.max = [5.0, 2.4, 0.8].into();
        if let tait::cases::model::Physics::Fluid(f) = &mut c.physics {
            f.fluid_region.as_mut().expect("a column").max = [1.0, 2.0, 0.8].into();
        }
    });
    let (_, _, dir2) = run_shipped("dam_break", |c| c.resolution.nx = Some(50));
    let (a, b) = (front_series(dir2.path()), front_series(dir3.path()));
    assert_eq!(a.len(), b.len(), "the same output times");
    assert!(a.len() > 60, "{} front points", a.len());
    let mut worst: f64 = 0.0;
    for (p, q) in a.iter().zip(&b) {
        assert!((p.0 - q.0).abs() < 1e-9, "T {} vs {}", p.0, q.0);
        worst = worst.max((q.1 - p.1).abs() / p.1);
    }
    eprintln!("3D column front against 2D at dx = 0.1 m: max relative difference {worst:.4e}");
    assert!(worst < 0.02, "fronts differ by {worst}");
}

/// Shepard-normalised cubic-spline average of `f` over the fluid particles at `p` with
/// smoothing length h (the team's measuring convention, written out here independently of the
/// library's `shepard_at`: the kernel's normalisation cancels in the ratio).
fn shepard_3d(x: &[Vec<f64>; 3], fluid: &[bool], f: &[f64], h: f64, p: [f64; 3]) -> f64 {
    let (mut s, mut w) = (0.0, 0.0);
    for i in 0..f.len() {
        if !fluid[i] {
            continue;
        }
        let r2: f64 = (0..3).map(|a| (x[a][i] - p[a]).powi(2)).sum();
        let q = r2.sqrt() / h;
        let wi = if q < 1.0 {
            1.0 - 1.5 * q * q + 0.75 * q * q * q
        } else if q < 2.0 {
            0.25 * (2.0 - q).powi(3)
        } else {
            0.0
        };
        s += wi * f[i];
        w += wi;
    }
    s / w
}

#[test]
fn the_lid_driven_cube_is_scored_on_its_mid_plane_centre_lines() {
    // cases/lid_driven_cube_re1000.json at 10³ to t = 5 s (5 L/U, the primary vortex spinning
    // up): the summary's errors recomputed from final.json against Albensoeder & Kuhlmann's
    // tables with this file's own Shepard average (agreement 1e-9: the same sums over the same
    // printed state), and the flow the lid drives: forward under the lid, backward near the
    // floor, mirror-symmetric about the mid plane z = ½ (the cube's symmetry; shifting and
    // rounding break it only at the level bounded below).
    let (s, f, _dir) = run_shipped("lid_driven_cube_re1000", |c| {
        c.resolution.nx = Some(10);
        c.run.t_end = Some(5.0);
    });
    let x = [column(&f, "x"), column(&f, "y"), column(&f, "z")];
    let (vx, vy) = (column(&f, "vx"), column(&f, "vy"));
    let kind = f["particles"]["kind"].as_array().expect("kinds").clone();
    let fluid: Vec<bool> = kind.iter().map(|k| k == "fluid").collect();
    let h = 1.3 * 0.1;
    let rms = |v: &[f64], t: &[(f64, f64)], along_y: bool| {
        let s2: f64 = t
            .iter()
            .map(|&(c, g)| {
                let p = if along_y {
                    [0.5, c, 0.5]
                } else {
                    [c, 0.5, 0.5]
                };
                (shepard_3d(&x, &fluid, v, h, p) - g).powi(2)
            })
            .sum();
        (s2 / t.len() as f64).sqrt()
    };
    use tait::cases::reference::albensoeder2005 as ak;
    let (eu, ev) = (
        s.errors["albensoeder_u_rel_l2"],
        s.errors["albensoeder_v_rel_l2"],
    );
    let (mu, mv) = (
        rms(&vx, &ak::U_VS_Y_RE1000, true),
        rms(&vy, &ak::V_VS_X_RE1000, false),
    );
    eprintln!(
        "lid-driven cube 10³ at t = 5 s: u {eu:.4e} v {ev:.4e} (recomputed {mu:.4e} {mv:.4e})"
    );
    assert!((mu / eu - 1.0).abs() < 1e-9 && (mv / ev - 1.0).abs() < 1e-9);
    // Measured 19.1 % / 19.5 % (the shipped 20³ at t = 50 s: 7.8 % / 7.0 %); bound 25 %, the
    // coarse validation row's.
    assert!(eu < 0.25 && ev < 0.25, "u {eu}, v {ev}");
    let at = |v: &[f64], p: [f64; 3]| shepard_3d(&x, &fluid, v, h, p);
    assert!(
        at(&vx, [0.5, 0.95, 0.5]) > 0.1,
        "the fluid under the lid moves with it"
    );
    assert!(
        at(&vx, [0.5, 0.15, 0.5]) < 0.0,
        "the return flow along the floor"
    );
    // Mirror symmetry about z = ½: vx(x, y, z) = vx(x, y, 1 − z) on a grid of probes.
    let mut asym: f64 = 0.0;
    for i in 1..5 {
        for j in 1..5 {
            let (px, py) = (0.2 * i as f64, 0.2 * j as f64);
            asym = asym.max((at(&vx, [px, py, 0.3]) - at(&vx, [px, py, 0.7])).abs());
        }
    }
    eprintln!("  mirror asymmetry of u about z = 1/2: {asym:.3e} U");
    assert!(
        asym < 0.02,
        "u differs by {asym} U between z = 0.3 and z = 0.7"
    );
}
