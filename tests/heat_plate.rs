//! The seed's first problem: steady and transient conduction in the unit plate, against the exact
//! series solution (Carslaw & Jaeger), plus the conduction terms' own properties.

use tait::cases::model::{Physics, SteadySolver, StopRule};
use tait::cases::reference::heat_plate::{erfcx, half_line, PlateReference, EIGEN_SWITCH};
use tait::cases::{parse_case, shipped::shipped, Case};
use tait::run::{run_case, RunOptions, Summary};
use tait::sph::observer::{CancelToken, NoObserver, Observer, Status};
use tait::sph::snapshot::{ParticleKind, Snapshot};

fn case(name: &str) -> Case {
    parse_case(shipped(name).expect("shipped case")).expect("valid case")
}

fn run(case: &Case, obs: &mut dyn Observer) -> (Summary, Snapshot) {
    let dir = tempfile::tempdir().expect("temp dir");
    let s = run_case(case, &RunOptions::new(dir.path()), obs, &CancelToken::new()).expect("run");
    let fin = tait::io::json::read_final_json(&dir.path().join("final.json")).expect("final.json");
    (s, fin)
}

fn with_nx(mut c: Case, nx: u32) -> Case {
    c.resolution.nx = Some(nx);
    c.output.vtk = false;
    c
}

#[test]
fn heat_plate_converges_within_five_hundredths_of_a_degree() {
    let (s, fin) = run(&case("heat_plate"), &mut NoObserver);
    assert_eq!(s.status, "converged", "{:?}", s.reason);
    assert_eq!(s.particles.fluid, 400);
    let rms = s.errors["rms_T"];
    // Issue target ≤ 0.05 °C RMS at 20×20 (the seed's set-up is at ~0.4 °C on this measure).
    assert!(rms <= 0.05, "RMS error {rms} °C");
    // final.json carries T for every particle, inner first.
    let t = fin.field("T").expect("T");
    assert_eq!(t.values.len(), fin.len());
    assert_eq!(
        fin.kind
            .iter()
            .filter(|k| **k == ParticleKind::Fluid)
            .count(),
        400
    );
}

#[test]
fn heat_plate_is_second_order() {
    let errs: Vec<f64> = [20, 40, 80]
        .iter()
        .map(|&n| {
            let (s, _) = run(&with_nx(case("heat_plate"), n), &mut NoObserver);
            assert_eq!(s.status, "converged");
            s.errors["rms_T"]
        })
        .collect();
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        // Issue target: observed order ≥ 1.8 on each refinement.
        assert!(order >= 1.8, "observed order {order} from errors {errs:?}");
    }
}

#[test]
fn seed_setup_has_the_seed_particles_and_first_order_error() {
    let c = case("heat_plate_seed");
    let (s, _) = run(&c, &mut NoObserver);
    assert_eq!(s.status, "converged", "{:?}", s.reason);
    assert_eq!((s.particles.fluid, s.particles.boundary), (400, 80));
    let (d, _) = run(&case("heat_plate"), &mut NoObserver);
    let (seed, ours) = (s.errors["rms_T"], d.errors["rms_T"]);
    // The seed's one wall layer truncates the kernel at the wall: tenths of a degree, and the
    // default treatment is more than 50× better at the same particle count.
    assert!(seed > 0.2, "seed error {seed}");
    assert!(seed > 50.0 * ours, "seed {seed} vs default {ours}");
}

#[test]
fn marching_and_direct_solve_reach_the_same_steady_state() {
    let mut direct = case("heat_plate");
    direct.output.vtk = false;
    let mut march = direct.clone();
    march.run.steady_solver = SteadySolver::March;
    march.output.residual_every = 100;
    let (a, fa) = run(&direct, &mut NoObserver);
    let (b, fb) = run(&march, &mut NoObserver);
    assert_eq!(a.status, "converged");
    assert_eq!(b.status, "converged", "{:?}", b.reason);
    assert!(
        b.steps > 10 * a.steps,
        "marching took {} steps, CG {}",
        b.steps,
        a.steps
    );
    let (ta, tb) = (
        &fa.field("T").unwrap().values,
        &fb.field("T").unwrap().values,
    );
    let diff = ta
        .iter()
        .zip(tb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    // Both stop at residual max|dT/dt|·L²/(αΔT) < 1e-9; the slowest mode's rate 2π²α/L² turns
    // that into a temperature error ≲ 1e-9·100/(2π²) ≈ 5e-9 °C per solution. 1e-6 °C is generous.
    assert!(diff < 1e-6, "march and CG differ by {diff} °C");
}

/// Records what the run loop reports of each step.
#[derive(Default)]
struct Steps(Vec<(u64, f64, f64, String)>);
impl Observer for Steps {
    fn on_step(&mut self, r: &tait::sph::observer::StepReport) {
        self.0.push((r.step, r.time, r.dt, r.dt_limit.to_owned()));
    }
}

/// The direct solve runs in the one run loop as an iterating scheme: every step is a
/// conjugate-gradient iteration at t = 0 with Δt = 0, and a step budget counts (and names)
/// iterations, stopping short of convergence with a larger residual.
#[test]
fn the_direct_solve_steps_are_iterations_in_the_run_loop() {
    let mut c = case("heat_plate");
    c.output.vtk = false;
    let mut obs = Steps::default();
    let (s, _) = run(&c, &mut obs);
    assert_eq!(s.status, "converged", "{:?}", s.reason);
    assert_eq!(obs.0.len() as u64, s.steps);
    assert!(obs
        .0
        .iter()
        .enumerate()
        .all(|(i, (step, t, dt, lim))| *step == i as u64 + 1
            && *t == 0.0
            && *dt == 0.0
            && lim == "steady"));
    assert_eq!(s.simulated_time, 0.0);
    c.run.max_steps = 5;
    let (b, _) = run(&c, &mut NoObserver);
    assert_eq!(b.status, "completed");
    assert_eq!(b.steps, 5);
    let reason = b.reason.unwrap_or_default();
    assert!(
        reason.starts_with("iteration budget of 5 iterations reached"),
        "{reason}"
    );
    assert!(b.residual > s.residual, "{} vs {}", b.residual, s.residual);
}

/// Collects snapshots at output times.
#[derive(Default)]
struct Collect(Vec<Snapshot>);
impl Observer for Collect {
    fn on_snapshot(&mut self, s: &Snapshot) {
        self.0.push(s.clone());
    }
}

#[test]
fn transient_centre_line_matches_the_series_solution() {
    let mut c = case("heat_plate");
    let Physics::Heat(spec) = &c.physics else {
        unreachable!()
    };
    let alpha = spec.material.diffusivity();
    let tau = 1.0 / alpha; // L²/α with L = 1 m
    c.run.stop = StopRule::Time;
    c.run.t_end = Some(0.1 * tau);
    c.output.snapshot_interval = Some(0.05 * tau);
    c.output.vtk = false;
    let spec = spec.clone();
    let reference = PlateReference::from_case(&c, &spec).expect("plate problem");
    let mut obs = Collect::default();
    let (s, _) = run(&c, &mut obs);
    assert_eq!(s.status, "completed", "{:?}", s.reason);
    let dx = 0.05;
    for target in [0.05 * tau, 0.1 * tau] {
        let snap = obs
            .0
            .iter()
            .find(|s| ((s.time - target) / target).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no snapshot at t = {target}"));
        let t = &snap.field("T").unwrap().values;
        let (mut s2, mut n) = (0.0, 0);
        for i in 0..snap.len() {
            if snap.kind[i] == ParticleKind::Fluid && (snap.x[i] - 0.5).abs() < dx {
                let e = t[i] - reference.transient(snap.x[i], snap.y[i], snap.time);
                s2 += e * e;
                n += 1;
            }
        }
        let rms = (s2 / n as f64).sqrt();
        assert_eq!(n, 40, "two particle columns straddle x = 0.5");
        // Issue target: within 0.2 °C RMS of the series at both times.
        assert!(rms < 0.2, "centre-line RMS {rms} °C at t = {}", snap.time);
    }
}

#[test]
fn series_solution_satisfies_its_boundary_conditions_and_laplace() {
    let c = case("heat_plate");
    let Physics::Heat(spec) = &c.physics else {
        unreachable!()
    };
    let r = PlateReference::from_case(&c, spec).expect("plate problem");
    // Edges: T₀ = 0 on the sides and top, → T₁ = 100 approaching the bottom mid-edge.
    assert!(r.steady(0.5, 1e-6) > 99.9);
    assert!(r.steady(1e-9, 0.5).abs() < 1e-6);
    assert!(r.steady(0.5, 1.0).abs() < 1e-9);
    // Symmetric about x = 0.5; centre value by symmetry of the four edges' superposition: 25 °C.
    assert!((r.steady(0.3, 0.4) - r.steady(0.7, 0.4)).abs() < 1e-9);
    assert!((r.steady(0.5, 0.5) - 25.0).abs() < 1e-9);
    // Harmonic: the 5-point Laplacian at e = 1e-3 is O(e²·T⁗) ≈ 1e-4 × T-scale.
    let e = 1e-3;
    for (x, y) in [(0.3, 0.2), (0.5, 0.5), (0.8, 0.7)] {
        let lap =
            (r.steady(x + e, y) + r.steady(x - e, y) + r.steady(x, y + e) + r.steady(x, y - e)
                - 4.0 * r.steady(x, y))
                / (e * e);
        assert!(lap.abs() < 0.05, "∇²T = {lap} at ({x}, {y})");
    }
    // Transient: T₀ at small times inside, the steady solution at long times.
    let tau = 1.0 / r.alpha;
    assert!(r.transient(0.5, 0.5, 1e-4 * tau).abs() < 1e-6);
    assert!((r.transient(0.5, 0.3, 5.0 * tau) - r.steady(0.5, 0.3)).abs() < 1e-9);
    // And it satisfies the heat equation: ∂T/∂t = α∇²T by finite differences.
    let (x, y, t) = (0.4, 0.3, 0.05 * tau);
    let dt = 1e-4 * tau;
    let dtdt = (r.transient(x, y, t + dt) - r.transient(x, y, t - dt)) / (2.0 * dt);
    let lap = (r.transient(x + e, y, t)
        + r.transient(x - e, y, t)
        + r.transient(x, y + e, t)
        + r.transient(x, y - e, t)
        - 4.0 * r.transient(x, y, t))
        / (e * e);
    assert!(
        (dtdt - r.alpha * lap).abs() < 1e-3 * (r.alpha * lap).abs() + 1e-9,
        "∂T/∂t = {dtdt}, α∇²T = {}",
        r.alpha * lap
    );
}

/// A composite slab: k₁ on the left half, k₂ on the right, 100 °C left, 0 °C right, insulated top
/// and bottom. Exact: piecewise linear with flux continuity, interface at
/// T_i = 100·(k₁/L₁)/(k₁/L₁ + k₂/L₂).
fn composite(laplacian: &str) -> (f64, Case) {
    let json = format!(
        r#"{{
        "name": "slab", "domain": {{"min": [0, 0], "max": [1, 0.5]}}, "resolution": {{"nx": 40}},
        "physics": {{"heat": {{
            "material": {{"density": 1, "specific_heat": 1, "conductivity": 1}},
            "regions": [{{"min": [0.5, 0], "max": [1, 0.5], "conductivity": 4}}],
            "initial_temperature": 0,
            "edges": {{"left": {{"temperature": 100}},
                       "right": {{"temperature": 0}},
                       "top": "insulated", "bottom": "insulated"}},
            "laplacian": "{laplacian}"}}}},
        "run": {{"stop": "steady", "steady_tolerance": 1e-10}},
        "output": {{"vtk": false}}
    }}"#
    );
    let c = parse_case(&json).expect("valid");
    let (s, fin) = run(&c, &mut NoObserver);
    assert_eq!(s.status, "converged", "{laplacian}: {:?}", s.reason);
    let ti = 100.0 * (1.0 / 0.5) / (1.0 / 0.5 + 4.0 / 0.5);
    let exact = |x: f64| {
        if x < 0.5 {
            100.0 + (ti - 100.0) * x / 0.5
        } else {
            ti * (1.0 - (x - 0.5) / 0.5)
        }
    };
    let t = &fin.field("T").unwrap().values;
    let mut worst = 0.0f64;
    for i in 0..fin.len() {
        if fin.kind[i] == ParticleKind::Fluid {
            worst = worst.max((t[i] - exact(fin.x[i])).abs());
        }
    }
    (worst, c)
}

#[test]
fn cleary_monaghan_conducts_across_a_conductivity_jump() {
    let (cleary, _) = composite("cleary_monaghan");
    let (brookshaw, _) = composite("brookshaw");
    // Cleary & Monaghan's harmonic mean keeps the flux continuous: the profile is reproduced to
    // within a small fraction of the 80 °C drop; Brookshaw's one-sided diffusivity is not
    // conservative at the jump and is measurably worse.
    assert!(cleary < 0.5, "Cleary–Monaghan max error {cleary} °C");
    assert!(
        brookshaw > 2.0 * cleary,
        "Brookshaw {brookshaw} vs Cleary {cleary}"
    );
}

#[test]
fn insulated_plate_conserves_energy() {
    let json = r#"{
        "name": "insulated", "domain": {"min": [0, 0], "max": [1, 1]}, "resolution": {"nx": 16},
        "physics": {"heat": {
            "material": {"density": 2, "specific_heat": 3, "conductivity": 5},
            "regions": [{"min": [0, 0], "max": [0.5, 0.5], "conductivity": 20}],
            "initial_temperature": 10,
            "edges": {"left": "insulated", "right": "insulated",
                      "top": "insulated", "bottom": "insulated"}}},
        "run": {"stop": "time", "t_end": 0.01, "max_steps": 200},
        "output": {"vtk": false}
    }"#;
    let c = parse_case(json).expect("valid");
    let Physics::Heat(spec) = &c.physics else {
        unreachable!()
    };
    // A non-uniform start: hot left half.
    let mut setup = tait::cases::build::heat_setup(&c, spec);
    for i in 0..setup.x.len() {
        if setup.x[i] < 0.5 {
            setup.temperature[i] = 90.0;
        }
    }
    let energy = |t: &[f64]| -> f64 {
        (0..t.len())
            .map(|i| setup.density[i] * setup.specific_heat[i] * setup.volume[i] * t[i])
            .sum()
    };
    let mut p = tait::sph::heat::HeatProblem::new(setup.clone(), 0.9).expect("problem");
    let e0 = energy(p.temperatures());
    let term = tait::sph::runner::run_quiet(&mut p, &tait::sph::runner::Control::steps(200));
    assert_eq!(
        (term.status, term.steps),
        (Status::Completed, 200),
        "{:?}",
        term.reason
    );
    let e1 = energy(p.temperatures());
    // Cleary–Monaghan with symmetric ghosts exchanges heat pairwise: energy is conserved to
    // round-off (200 steps × ~1e-16 relative per operation).
    assert!(
        ((e1 - e0) / e0).abs() < 1e-12,
        "energy drift {}",
        (e1 - e0) / e0
    );
    // …and the temperatures did mix.
    let t = p.temperatures();
    let spread =
        t.iter().cloned().fold(f64::MIN, f64::max) - t.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 79.0, "no conduction happened");
}

#[test]
fn explicit_step_is_stable_at_the_derived_limit() {
    // dt = 0.9 × 2/Gershgorin(A) is inside the explicit-Euler stability region (A's eigenvalues
    // lie in [−Gershgorin, 0]); a march of many steps from a rough start stays bounded by the
    // maximum principle's bounds [0, 100] °C.
    let mut c = with_nx(case("heat_plate"), 24);
    c.run.steady_solver = SteadySolver::March;
    c.run.max_steps = 3000;
    c.run.steady_tolerance = 1e-14;
    let (s, fin) = run(&c, &mut NoObserver);
    assert_eq!(s.status, "completed");
    assert_ne!(s.status, Status::Diverged.as_str());
    let t = &fin.field("T").unwrap().values;
    for i in 0..fin.len() {
        if fin.kind[i] == ParticleKind::Fluid {
            assert!(
                (-1e-9..=100.0 + 1e-9).contains(&t[i]),
                "T = {} breaks the maximum principle",
                t[i]
            );
        }
    }
}

fn plate() -> PlateReference {
    let c = case("heat_plate");
    let Physics::Heat(spec) = &c.physics else {
        unreachable!()
    };
    PlateReference::from_case(&c, spec).expect("plate problem")
}

#[test]
fn erfcx_matches_high_precision_values() {
    // e^{x²}·erfc(x) from mpmath at 30 digits (`mp.erfc(x)*mp.exp(x*x)`), both sides of the
    // switch to the asymptotic series at x = 26. Documented accuracy: libm's erfc ≈ 1 ulp
    // times e^{x²}'s x²·ε ≤ 1.5e-13 relative; the series' first omitted term ≤ 1.6e-15.
    let table = [
        (0.0, 1.0),
        (0.1, 0.896_456_979_969_126_6),
        (0.5, 0.615_690_344_192_925_9),
        (1.0, 0.427_583_576_155_807),
        (2.0, 0.255_395_676_310_505_74),
        (5.0, 0.110_704_637_733_068_63),
        (10.0, 0.056_140_992_743_822_59),
        (25.0, 0.022_549_572_432_641_36),
        (26.0, 0.021_683_584_850_562_907),
        (30.0, 0.018_795_888_861_416_75),
        (100.0, 0.005_641_613_782_989_433),
        (1e4, 5.641_895_807_268_084e-5),
    ];
    for (x, want) in table {
        let got = erfcx(x);
        assert!(
            ((got - want) / want).abs() < 2e-13,
            "erfcx({x}) = {got:e}, want {want:e}"
        );
    }
}

#[test]
fn half_line_solution_meets_its_boundary_initial_and_long_time_conditions() {
    let k = 3.0 * std::f64::consts::PI;
    for sq in [1e-6, 1e-3, 0.05, 1.0] {
        // ĥ(0, t) = 1 exactly (erfc(−w) + erfc(w) = 2): to rounding.
        assert!((half_line(0.0, k, sq) - 1.0).abs() < 1e-14, "sq = {sq}");
        for z in [1e-4, 0.01, 0.1, 0.5, 2.0] {
            let h = half_line(z, k, sq);
            // 0 ≤ ĥ ≤ e^{−kz}, to rounding.
            assert!(
                h >= -1e-15 && h <= (-k * z).exp() + 1e-14,
                "ĥ({z}, {sq}) = {h}"
            );
        }
    }
    // t → ∞: e^{−kz}; t → 0 (√(αt) = 1e-6 m, z = 0.01 m, 5000 diffusion lengths): 0.
    assert!((half_line(0.1, k, 1e3) - (-k * 0.1f64).exp()).abs() < 1e-12);
    assert_eq!(half_line(0.01, k, 1e-6), 0.0);
    // ĥ_t = α(ĥ_zz − k²ĥ) by central differences in z and in t (through √(αt)); with α = 1,
    // steps of 1e-4 give O(1e-8) truncation, so 1e-5 relative to the terms' size.
    let (z, t, e) = (0.05f64, 2.5e-3f64, 1e-4);
    let h = |z: f64, t: f64| half_line(z, k, t.sqrt());
    let ht = (h(z, t + e * t) - h(z, t - e * t)) / (2.0 * e * t);
    let hzz = (h(z + e, t) - 2.0 * h(z, t) + h(z - e, t)) / (e * e);
    let rhs = hzz - k * k * h(z, t);
    assert!(
        (ht - rhs).abs() < 1e-5 * (k * k * h(z, t)),
        "ĥ_t = {ht}, ĥ_zz − k²ĥ = {rhs}"
    );
}

#[test]
fn image_and_eigen_forms_agree_around_the_switch() {
    // Both are exact; what separates them is truncation (terms < 1e-17·ΔT) and rounding
    // (≈ 1e-15·ΔT per term, at most a few hundred terms): 1e-9 °C leaves six digits of room.
    let r = plate();
    let ab = 1.0; // unit plate: a·b = 1 m²
    for factor in [0.1, 0.5, 1.0, 2.0, 10.0] {
        let t = factor * EIGEN_SWITCH * ab / r.alpha;
        for (x, y) in [
            (0.5, 0.05),
            (0.3, 0.2),
            (0.5, 0.5),
            (0.9, 0.7),
            (0.02, 0.98),
        ] {
            let (e, _) = r.transient_eigen(x, y, t);
            let (i, _) = r.transient_images(x, y, t);
            assert!(
                (e - i).abs() <= 1e-9,
                "t = {t} s at ({x}, {y}): eigen {e}, images {i}"
            );
        }
    }
}

#[test]
fn small_time_plate_is_the_one_dimensional_erfc_profile_far_from_the_sides() {
    // At √(αt) = 0.01 m the side walls (0.5 m away: erfc(25) ≈ 1e-274) and the top (1 m) are
    // invisible on the centre line, so T = ΔT·erfc(η/(2√(αt))) exactly, to the series'
    // rounding: 1e-9 °C.
    let r = plate();
    let sq = 0.01;
    let t = sq * sq / r.alpha;
    for eta in [1e-4, 0.002, 0.01, 0.02, 0.05, 0.1] {
        let x = eta / (2.0 * sq);
        let want = 100.0 * erfcx(x) * (-x * x).exp();
        let got = r.transient(0.5, eta, t);
        assert!(
            (got - want).abs() <= 1e-9,
            "η = {eta}: {got} °C, 1-D {want} °C"
        );
    }
}

#[test]
fn transient_series_work_is_bounded_for_every_time() {
    // The old double series needed (m_max/2)·n_max ≈ 20/(π²αt) terms per point: 2e9 at
    // t = 1e-4 s. Now, at the 20×20 particle centres (η ≥ 0.025 m): the steady part ≤ 1 + 7
    // terms (m odd ≤ 40/π), the image form ≤ (20/(π·0.025) + 1 = 256 modes) × 2 half-line
    // terms, the eigen form ≤ 1.6/τ ≤ 80 terms: 600 covers every t.
    let r = plate();
    let bound = 600;
    for t in [1e-9, 1e-4, 1.0, 1e2, 1e3, 2e2 / r.alpha * 1e-2, 1e4, 1e6] {
        let mut worst = 0;
        for i in 0..20 {
            for j in 0..20 {
                let (x, y) = ((i as f64 + 0.5) / 20.0, (j as f64 + 0.5) / 20.0);
                let (v, n) = r.transient_counted(x, y, t);
                assert!(
                    v.is_finite() && (-1e-9..=100.0 + 1e-9).contains(&v),
                    "T = {v}"
                );
                worst = worst.max(n);
            }
        }
        assert!(worst <= bound, "t = {t} s: {worst} terms at one point");
    }
    // The steady series no longer depends on η: 8 terms on the unit plate even 1e-12 m from
    // the hot edge (the old series needed m ≈ 1e13 there and stopped at its 200 001 guard).
    let (v, n) = r.steady_counted(0.5, 1e-12);
    assert!(n <= 8 && (v - 100.0).abs() < 1e-9, "{v} °C after {n} terms");
}

#[test]
fn a_plate_stopped_at_a_tiny_time_finishes_scoring() {
    // The defect: `"stop": "time", "t_end": 1e-4` printed `completed`, then scored for hours.
    for t_end in [1e-9, 1e-4, 1e6] {
        let mut c = case("heat_plate");
        c.run.stop = StopRule::Time;
        c.run.t_end = Some(t_end);
        c.output.vtk = false;
        let (s, _) = run(&c, &mut NoObserver);
        assert_eq!(s.status, "completed", "{:?}", s.reason);
        let rms = s.errors["rms_T"];
        // One step from 0 °C (at t_end ≤ 1e-4 s, far below dt): only the ghost-driven rows
        // move, the exact profile is a 1 µm boundary layer; the error is bounded by ΔT.
        assert!(
            rms.is_finite() && rms <= 100.0,
            "t_end = {t_end}: rms {rms}"
        );
    }
}
