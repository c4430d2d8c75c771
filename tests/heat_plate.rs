//! The seed's first problem: steady and transient conduction in the unit plate, against the exact
//! series solution (Carslaw & Jaeger), plus the conduction terms' own properties.

use tait::cases::model::{Physics, SteadySolver, StopRule};
use tait::cases::reference::heat_plate::PlateReference;
use tait::cases::{parse_case, shipped::shipped, Case};
use tait::run::{run_case, RunOptions, Summary};
use tait::sph::observer::{CancelToken, NoObserver, Observer, Status};
use tait::sph::snapshot::{ParticleKind, Snapshot};

fn case(name: &str) -> Case {
    parse_case(shipped(name).expect("shipped case")).expect("valid case")
}

fn run(case: &Case, obs: &mut dyn Observer) -> (Summary, Snapshot) {
    let dir = tempfile::tempdir().expect("temp dir");
    let s = run_case(
        case,
        &RunOptions {
            out_dir: dir.path().to_owned(),
        },
        obs,
        &CancelToken::new(),
    )
    .expect("run");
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
    use tait::sph::runner::Scheme;
    for _ in 0..200 {
        let dt = p.stable_dt().0;
        p.advance(dt).expect("stable");
    }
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
