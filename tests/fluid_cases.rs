//! Fluid cases end to end through the case layer: shipped cases parse, lay out the particles
//! the description states, run and are scored; bad fluid cases are rejected with a field path.

use tait::cases::parse_case;
use tait::cases::shipped::shipped;
use tait::run::{check, run_case, RunOptions};
use tait::sph::observer::{CancelToken, NoObserver};

/// Runs `c` into a fresh temporary folder (kept alive by the returned guard).
fn run(c: &tait::cases::Case) -> (tait::run::Summary, tempfile::TempDir) {
    run_observed(c, &mut NoObserver)
}

/// [`run`] reporting to `obs`.
fn run_observed(
    c: &tait::cases::Case,
    obs: &mut dyn tait::sph::observer::Observer,
) -> (tait::run::Summary, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("tempdir");
    let s = run_case(c, &RunOptions::new(dir.path()), obs, &CancelToken::new()).expect("run");
    (s, dir)
}

/// Keeps every snapshot a run offers (what a peer's output series stands in for).
struct Keep(Vec<tait::sph::snapshot::Snapshot>);

impl tait::sph::observer::Observer for Keep {
    fn wants_snapshot(&self) -> bool {
        true
    }
    fn on_snapshot(&mut self, s: &tait::sph::snapshot::Snapshot) {
        self.0.push(s.clone());
    }
}

fn case(name: &str) -> tait::cases::Case {
    parse_case(shipped(name).expect("shipped")).expect("valid")
}

#[test]
fn shipped_fluid_cases_parse_and_lay_out_the_stated_particles() {
    let c = check(&case("lid_driven_cavity")).expect("check");
    assert_eq!(c.particles.fluid, 2500);
    // Three wall layers (Wendland C2 support 2h, h = 1.5dx: 3dx) around a 50×50 square: 56² − 50².
    assert_eq!(c.particles.boundary, 56 * 56 - 2500);
    let s = check(&case("lid_driven_cavity_seed")).expect("check");
    assert_eq!((s.particles.fluid, s.particles.boundary), (400, 160));
    let r = check(&case("lid_driven_cavity_re1000")).expect("check");
    assert_eq!(r.particles.fluid, 10_000);
    for name in ["poiseuille", "couette", "taylor_green"] {
        check(&case(name)).expect(name);
    }
}

#[test]
fn verlet_needs_continuity_density_and_no_transport_velocity() {
    let with = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value =
            serde_json::from_str(shipped("lid_driven_cavity").expect("shipped")).expect("json");
        v["physics"]["fluid"]["integrator"] = "verlet".into();
        edit(&mut v);
        parse_case(&v.to_string()).err().map(|e| e.to_string())
    };
    assert_eq!(with(&|_| {}), None, "the cavity runs on verlet");
    let summation = with(&|v| {
        let f = &mut v["physics"]["fluid"];
        f["density_form"] = "summation".into();
        f["delta_sph"] = 0.0.into();
        f["closed_volume"] = false.into();
    })
    .expect("rejected");
    assert!(
        summation.contains("physics.fluid.integrator: verlet needs continuity density"),
        "{summation}"
    );
}

#[test]
fn closed_volume_needs_a_filled_walled_box_and_continuity() {
    let with = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value =
            serde_json::from_str(shipped("lid_driven_cavity").expect("shipped")).expect("json");
        edit(&mut v);
        parse_case(&v.to_string()).err().map(|e| e.to_string())
    };
    assert_eq!(with(&|_| {}), None, "the shipped cavity holds its volume");
    let open = with(&|v| v["physics"]["fluid"]["edges"]["top"] = "free".into()).expect("rejected");
    assert!(
        open.contains("physics.fluid.closed_volume: needs walls on every edge (face)"),
        "{open}"
    );
    let summation =
        with(&|v| v["physics"]["fluid"]["density_form"] = "summation".into()).expect("rejected");
    assert!(
        summation.contains("physics.fluid.closed_volume: applies to continuity density"),
        "{summation}"
    );
}

#[test]
fn periodic_edges_must_come_in_pairs() {
    let mut c = case("poiseuille");
    if let tait::cases::model::Physics::Fluid(f) = &mut c.physics {
        f.edges.right = tait::cases::fluid::FluidEdge::Wall;
    }
    let err = check(&c).expect_err("rejected").to_string();
    assert!(err.contains("physics.fluid.edges"), "{err}");
}

/// The coarse cavity through the whole results contract: summary errors and `profiles.csv`.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn cavity_case_writes_ghia_errors_and_profiles() {
    let mut c = case("lid_driven_cavity");
    c.resolution.nx = Some(20);
    c.run.t_end = Some(2.0);
    c.output.vtk = false;
    let (s, dir) = run(&c);
    assert_eq!(s.status, "completed", "{:?}", s.reason);
    let eu = s.errors["ghia_u_rel_l2"];
    let ev = s.errors["ghia_v_rel_l2"];
    // 20×20 at t = 2 is far from converged; the scorer must still give finite, bounded values.
    assert!(
        eu.is_finite() && eu < 0.2 && ev.is_finite() && ev < 0.2,
        "{eu} {ev}"
    );
    let profiles = std::fs::read_to_string(dir.path().join("profiles.csv")).expect("profiles");
    assert_eq!(profiles.lines().count(), 31);
    assert!(dir.path().join("residuals.csv").exists());
}

/// The shipped cavity scheme (continuity + δ-SPH 0.5 + shifting A = 12, Wendland C2 h = 1.5dx,
/// fixed fluid volume) at 25×25 to t = 10 s against Ghia. Measured 2.97 % / 0.95 %; without the
/// volume constraint 2.91 % / 1.25 %, and 2.7–3.5 % / 1.0–2.0 % over t = 6 … 10 s (the final
/// state is a draw from the particles' residual noise, docs/fluid.md): 5 % bounds that spread.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn shipped_cavity_scheme_matches_ghia_at_25x25_within_5_percent() {
    let mut c = case("lid_driven_cavity");
    c.resolution.nx = Some(25);
    c.output.vtk = false;
    let (s, dir) = run(&c);
    assert_eq!(s.status, "completed", "{:?}", s.reason);
    let (eu, ev) = (s.errors["ghia_u_rel_l2"], s.errors["ghia_v_rel_l2"]);
    assert!(eu < 0.05 && ev < 0.05, "u {eu}, v {ev}");
    // No particle left the square (the walls hold without the transport velocity's push).
    let f: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("final.json")).expect("final"),
    )
    .expect("json");
    let p = &f["particles"];
    let xs = p["x"].as_array().expect("x");
    let ys = p["y"].as_array().expect("y");
    let kinds = p["kind"].as_array().expect("kind");
    let rhos = p["rho"].as_array().expect("rho");
    let (mut fluid, mut inv_rho) = (0, 0.0);
    for (((x, y), k), r) in xs.iter().zip(ys).zip(kinds).zip(rhos) {
        if k.as_str() == Some("fluid") {
            fluid += 1;
            inv_rho += 1.0 / r.as_f64().expect("rho");
            let (x, y) = (x.as_f64().expect("x"), y.as_f64().expect("y"));
            assert!(
                (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y),
                "{x} {y}"
            );
        }
    }
    assert_eq!(fluid, 625);
    // The closed-volume constraint: with equal masses ρ₀dx², Σ m/ρ = V₀ = 1 m² means the
    // harmonic mean density is ρ₀ = 1 — to rounding (1e-9; the unconstrained scheme drifts to
    // 1.014 by t = 10 s at this resolution).
    let harmonic = fluid as f64 / inv_rho;
    assert!(
        (harmonic - 1.0).abs() < 1e-9,
        "harmonic mean density {harmonic}"
    );
}

/// Couette through the case layer: transient and steady errors land in the summary.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn couette_case_meets_its_tolerances() {
    let mut c = case("couette");
    c.output.vtk = false;
    let (s, _dir) = run(&c);
    assert_eq!(s.status, "completed", "{:?}", s.reason);
    assert!(s.errors["steady_linf_rel"] < 0.01, "{:?}", s.errors);
    assert!(s.errors["transient_linf_rel"] < 0.02, "{:?}", s.errors);
}

/// The dam break (Martin & Moyce 1952, n² = 2) at 20×40 particles in the column: the surge front
/// is tracked at every snapshot and scored up to T = 3. Measured 11.9 % (the SPH front runs
/// ahead of the experiment; PySPH's dam_break_2d at the same spacing 8.8 %); the tolerance
/// 15 % leaves three points for rounding drift and catches a broken front, scorer or the
/// case's dissipation going (α = 0.02 gives 15.3 %).
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn dam_break_front_tracks_martin_moyce_coarse() {
    let mut c = case("dam_break");
    c.resolution.nx = Some(100);
    c.output.vtk = false;
    let mut keep = Keep(Vec::new());
    let (s, dir) = run_observed(&c, &mut keep);
    assert_eq!(s.status, "completed", "{:?}", s.reason);
    let e = s.errors["front_rel_max"];
    assert!(e.is_finite() && e < 0.15, "front error {e}");
    let profiles = std::fs::read_to_string(dir.path().join("profiles.csv")).expect("profiles");
    assert!(profiles.lines().count() > 60);
    // A peer's series is scored by the same code (`tait score`): the run's own snapshots,
    // shuffled, give exactly its error, over all 9 reference points.
    keep.0.reverse();
    let scored = tait::run::score_states(&c, &keep.0).expect("scores");
    assert_eq!(scored["front_rel_max"], e);
    assert_eq!(scored["front_points"], 9.0);
}

/// The dam-break score of a series built on Martin & Moyce's own curve is exact: a front that
/// follows the a = 1.125 in points scores the gap to the a = 2.25 in points only, and the same
/// front 10 % further out scores 10 % more against each point.
#[test]
fn dam_break_score_of_a_synthetic_front() {
    use tait::cases::reference::martin_moyce::{points, A_1_125_IN};
    use tait::sph::snapshot::{ParticleKind, Snapshot};
    let c = case("dam_break");
    let g = 9.81_f64;
    let t_scale = (2.0 * g / 1.0).sqrt(); // a = 1 m column
    let states = |stretch: f64| -> Vec<Snapshot> {
        A_1_125_IN
            .iter()
            .map(|&(t, z)| Snapshot {
                time: t / t_scale,
                // Two fluid particles and a wall particle further out: the front is the fluid's.
                x: vec![0.1, z * stretch, 4.9],
                y: vec![0.1, 0.02, 0.0],
                z: Vec::new(),
                kind: vec![
                    ParticleKind::Fluid,
                    ParticleKind::Fluid,
                    ParticleKind::Boundary,
                ],
                ..Snapshot::default()
            })
            .collect()
    };
    let exact = tait::run::score_states(&c, &states(1.0)).expect("scores");
    // The series spans T = 0.849 … 2.950: the a = 2.25 in point at T = 0.832 lies outside.
    assert_eq!(exact["front_points"], 8.0);
    let series: Vec<(f64, f64)> = A_1_125_IN.to_vec();
    let by_hand = points()
        .filter_map(|(t, z)| {
            tait::cases::reference::martin_moyce::interpolate(&series, t)
                .map(|s| (s / z - 1.0).abs())
        })
        .fold(0.0, f64::max);
    assert!((exact["front_rel_max"] - by_hand).abs() < 1e-12);
    let ahead = tait::run::score_states(&c, &states(1.1)).expect("scores");
    let by_hand = points()
        .filter_map(|(t, z)| {
            tait::cases::reference::martin_moyce::interpolate(&series, t)
                .map(|s| (1.1 * s / z - 1.0).abs())
        })
        .fold(0.0, f64::max);
    assert!((ahead["front_rel_max"] - by_hand).abs() < 1e-12);
    assert!(ahead["front_rel_max"] >= 0.1 - 1e-12);
}

#[test]
fn dam_break_cases_lay_out_the_column() {
    let d = check(&case("dam_break")).expect("check");
    assert_eq!(d.particles.fluid, 50 * 100);
    let b = check(&case("bench_dam_break")).expect("check");
    assert_eq!(b.particles.fluid, 100 * 200);
}

/// Taylor–Green (Re = 100) at 25×25 to t = 2 with the shipped scheme (continuity density from
/// the exact initial pressure, δ-SPH 0.5, Lind et al. 2012 shifting A = 12): measured 1.94 %
/// against 59.7 % without the shifting (and 31.7 % for the transport-velocity scheme it replaced).
/// Asserts ≤ 3 % with shifting and a tenfold improvement over the same run without it.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn taylor_green_shifting_keeps_the_decay_coarse() {
    let run = |shift: f64| {
        let mut c = case("taylor_green");
        c.resolution.nx = Some(25);
        c.output.vtk = false;
        if let tait::cases::model::Physics::Fluid(f) = &mut c.physics {
            f.shifting = shift;
        }
        let (s, _dir) = run(&c);
        assert_eq!(s.status, "completed", "{:?}", s.reason);
        s.errors["peak_speed_decay_rel"]
    };
    let (with, without) = (run(12.0), run(0.0));
    assert!(with <= 0.03, "with shifting {with}");
    assert!(with * 10.0 < without, "{with} vs {without}");
}

/// A peer's Taylor–Green outputs are scored with the run's own measure: `score_states` (what
/// `tait score` calls) over a Tait run's snapshots gives exactly the error the run reported.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn taylor_green_states_score_as_the_run_scores_them() {
    let mut c = case("taylor_green");
    c.resolution.nx = Some(16);
    c.run.t_end = Some(0.3);
    c.output.vtk = false;
    let mut keep = Keep(Vec::new());
    let (s, _dir) = run_observed(&c, &mut keep);
    assert!(keep.0.len() >= 4, "{} snapshots", keep.0.len());
    let scored = tait::run::score_states(&c, &keep.0).expect("scores");
    let e = s.errors["peak_speed_decay_rel"];
    assert!(e > 0.0 && e.is_finite());
    assert_eq!(scored["peak_speed_decay_rel"], e);
    // A steady reference refuses a series.
    assert!(tait::run::score_states(&case("lid_driven_cavity"), &keep.0).is_err());
}
