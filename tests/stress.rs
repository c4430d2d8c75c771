//! The quick parts of the stability stress suite (`tait stress`, docs/stability.md): a too-large
//! time step is caught by the divergence detector with a named cause and leaves no NaN in the
//! results; perturbed starts are deterministic, stay in the container and reach the unperturbed
//! answer; a short long run keeps density bounded and kinetic energy steady. Each test runs in
//! seconds in release (`cargo test --release --test stress`).

use tait::cases::fluid::{InitialJitter, MAX_JITTER_FRACTION};
use tait::cases::model::Physics;
use tait::cases::shipped::shipped;
use tait::cases::{parse_case, Case};
use tait::run::stress::{non_finite_output, run_one, StressRow};
use tait::sph::snapshot::ParticleKind;

fn case(name: &str) -> Case {
    parse_case(shipped(name).expect("shipped")).expect("valid")
}

/// The shipped Re = 100 cavity (continuity + δ-SPH + shifting, Wendland C2 h = 1.5dx, fixed Δt)
/// at n×n, to `t_end`, no VTK.
fn cavity(n: u32, t_end: f64) -> Case {
    let mut c = case("lid_driven_cavity");
    c.resolution.nx = Some(n);
    c.run.t_end = Some(t_end);
    c.output.vtk = false;
    c.output.residual_every = 10;
    c
}

fn jitter(c: &mut Case, fraction: f64, seed: u64) {
    match &mut c.physics {
        Physics::Fluid(f) => f.initial_jitter = Some(InitialJitter { fraction, seed }),
        Physics::Heat(_) => panic!("not a fluid case"),
    }
}

fn run(c: &Case, score: bool) -> (StressRow, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("tempdir");
    let row = run_one("test", &c.name, "", c, dir.path(), score).expect("run");
    (row, dir)
}

/// The causes the fluid detector names (src/sph/fluid/run.rs, src/sph/runner.rs).
const CAUSES: [&str; 5] = [
    "non-finite state",
    "left the domain",
    "crossed a wall",
    "density deviation",
    "time step collapsed",
];

#[test]
fn too_large_a_time_step_diverges_with_a_named_cause_and_no_nan_in_the_output() {
    // Control: the same 20² cavity at the default step completes.
    let (ok, _d0) = run(&cavity(20, 0.2), false);
    assert_eq!(ok.status, "completed", "{:?}", ok.reason);
    // dt_factor 10 = CFL coefficient 2.5, far past the symplectic scheme's acoustic limit.
    let mut c = cavity(20, 0.2);
    c.run.dt_factor = Some(10.0);
    let (row, dir) = run(&c, false);
    assert_eq!(row.status, "diverged", "{:?}", row.reason);
    let reason = row.reason.clone().unwrap_or_default();
    assert!(reason.contains("diverged at step"), "{reason}");
    assert!(
        CAUSES.iter().any(|c| reason.contains(c)),
        "no named cause in {reason:?}"
    );
    // Nothing non-finite (JSON null) in summary.json, final.json or residuals.csv.
    assert!(
        row.non_finite_output.is_empty(),
        "{:?}",
        row.non_finite_output
    );
    assert!(non_finite_output(dir.path()).expect("read").is_empty());
}

#[test]
fn the_nan_check_finds_a_null_in_final_json() {
    // The check above must be able to fail: a results folder with a NaN (written as null).
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        dir.path().join("summary.json"),
        r#"{"case":"x","status":"diverged","reason":null,"errors":{"e":0.1}}"#,
    )
    .expect("write");
    std::fs::write(
        dir.path().join("final.json"),
        r#"{"time":1.0,"particles":{"x":[0.5,null],"y":[0.5,0.5]}}"#,
    )
    .expect("write");
    let bad = non_finite_output(dir.path()).expect("read");
    assert_eq!(bad, vec!["final.json.particles.x[1]".to_owned()]);
}

#[test]
fn jitter_is_deterministic_for_a_seed_moves_only_fluid_and_stays_in_the_container() {
    let lay_out = |fraction: f64, seed: u64| {
        let mut c = cavity(20, 1.0);
        jitter(&mut c, fraction, seed);
        let Physics::Fluid(f) = &c.physics else {
            unreachable!()
        };
        f.problem(&c, 1.0 / 20.0).expect("lays out")
    };
    let plain = {
        let c = cavity(20, 1.0);
        let Physics::Fluid(f) = &c.physics else {
            unreachable!()
        };
        f.problem(&c, 1.0 / 20.0).expect("lays out")
    };
    let (a, b, other) = (lay_out(0.1, 7), lay_out(0.1, 7), lay_out(0.1, 8));
    assert_eq!(a.pos, b.pos, "same seed, same start");
    assert_ne!(a.pos[0], other.pos[0], "another seed, another start");
    let dx = 1.0 / 20.0;
    let mut largest: f64 = 0.0;
    for i in 0..a.len() {
        let (ox, oy) = (a.pos[0][i] - plain.pos[0][i], a.pos[1][i] - plain.pos[1][i]);
        if a.kind[i] == ParticleKind::Fluid {
            // Within ±0.1·dx per axis (1e-12: rounding of the site coordinates).
            assert!(ox.abs() <= 0.1 * dx + 1e-12 && oy.abs() <= 0.1 * dx + 1e-12);
            largest = largest.max(ox.abs()).max(oy.abs());
        } else {
            assert_eq!((ox, oy), (0.0, 0.0), "wall particle {i} moved");
        }
    }
    // 800 uniform draws in ±0.1·dx: P(all below 0.09·dx) = 0.9⁸⁰⁰ ≈ 10⁻³⁷, so the jitter spans
    // its range (the offsets are not stuck at zero or scaled down).
    assert!(largest > 0.09 * dx, "largest offset {largest}");
    // The largest allowed fraction keeps every fluid particle strictly inside the unit box.
    let edge = lay_out(MAX_JITTER_FRACTION, 3);
    for i in 0..edge.len() {
        if edge.kind[i] == ParticleKind::Fluid {
            let (x, y) = (edge.pos[0][i], edge.pos[1][i]);
            assert!(x > 0.0 && x < 1.0 && y > 0.0 && y < 1.0);
        }
    }
}

#[test]
fn jitter_fraction_and_fluid_dt_factor_are_validated_with_their_paths() {
    let text = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value =
            serde_json::from_str(shipped("lid_driven_cavity").expect("shipped")).expect("json");
        edit(&mut v);
        v.to_string()
    };
    let err = parse_case(&text(&|v| {
        v["physics"]["fluid"]["initial_jitter"] = serde_json::json!({"fraction": 0.3, "seed": 1})
    }))
    .expect_err("0.3 > 0.25");
    assert!(
        err.to_string()
            .starts_with("physics.fluid.initial_jitter.fraction: must be within [0, 0.25]"),
        "{err}"
    );
    // Fluids may exceed the nominal coefficients (a stress run), up to 10; heat may not (tested in
    // tests/cases.rs).
    assert!(parse_case(&text(&|v| v["run"]["dt_factor"] = 4.0.into())).is_ok());
    let err = parse_case(&text(&|v| v["run"]["dt_factor"] = 12.0.into())).expect_err("> 10");
    assert!(err.to_string().starts_with("run.dt_factor:"), "{err}");
}

#[test]
fn a_jittered_cavity_reaches_the_unjittered_answer() {
    // 20² Re = 100 cavity to t = 8 s (8 L/U: the primary vortex has settled; ≈ 7 000 steps).
    let t = 8.0;
    let mut base = cavity(20, t);
    base.output.snapshot_interval = Some(t / 40.0);
    let mut jit = base.clone();
    jitter(&mut jit, 0.1, 1);
    let (b, _d1) = run(&base, true);
    let (j, _d2) = run(&jit, true);
    assert_eq!(
        (b.status.as_str(), j.status.as_str()),
        ("completed", "completed")
    );
    for name in ["ghia_u_rel_l2", "ghia_v_rel_l2"] {
        let (bb, jb) = (b.bands[name], j.bands[name]);
        // The answer is the error's mean over the last 20 % of the run (9 snapshots): the final
        // value alone is one draw of the particle noise (at 20² the error wanders by ~3 % of U
        // over that window). The tolerance is that noise, as each run shows it by itself: half
        // the larger of the two ranges over the window.
        let tol = 0.5 * bb.width().max(jb.width());
        let d = (jb.mean - bb.mean).abs();
        assert!(
            d <= tol,
            "{name}: jittered mean {:.4} vs unjittered {:.4}, |Δ| {d:.4} > ½ range {tol:.4}",
            jb.mean,
            bb.mean
        );
        // …and both are the cavity's answer at all, not two equally broken runs: within 10 % of
        // U of Ghia at 20² (the 25² errors are 4.2 % / 1.5 %, tait validate).
        assert!(jb.mean < 0.10 && bb.mean < 0.10, "{name}: {jb:?} {bb:?}");
    }
}

#[test]
fn a_short_long_run_keeps_density_bounded_and_kinetic_energy_steady() {
    // 20² cavity (400 fluid + 276 wall particles), 2·10⁴ fixed steps of 1.14e-3 s = 23 s = 23 L/U.
    // (At 15² a particle crosses the lid near the top-right corner at step 17 859, and at 25² one
    // crosses the left wall below the lid at step 147 931: see docs/stability.md.)
    let mut c = cavity(20, 1.0e9);
    c.run.max_steps = 20_000;
    c.output.residual_every = 100;
    let (row, dir) = run(&c, false);
    assert_eq!(row.status, "completed", "{:?}", row.reason);
    assert_eq!(row.steps, 20_000);
    assert!(
        row.non_finite_output.is_empty(),
        "{:?}",
        row.non_finite_output
    );
    // Linear EOS with c₀ = 10U: Mach 0.1, so |ρ/ρ₀ − 1| ~ Ma² = 1 % in the bulk and a few times
    // that at the lid corners: 5 %. Measured 1.0 % (to t = 23 s) with the shipped closed-volume
    // constraint; without it the continuity density drifts: 7.4 % by t = 23 s, 15.8 % by 34 s.
    assert!(
        row.max_density_deviation < 0.05,
        "max |rho/rho0 - 1| = {}",
        row.max_density_deviation
    );
    // Steady: the mean KE of the last tenth of the run within 2 % of the tenth before (spin-up
    // from rest changes KE by 100 % in the first ~5 s; the particle noise about the mean is
    // ~1–2 %, the fluctuation the long run reports).
    let ke = row.kinetic_energy.expect("KE sampled");
    assert!(ke.mean_last > 0.0 && ke.mean_last.is_finite());
    assert!(ke.drift.abs() < 0.02, "KE drift {:+.3e}", ke.drift);
    // No particle through a wall: every fluid particle of the final state is inside the box
    // (the detector checks every step; this checks what was written).
    let fin = tait::io::json::read_final_json(&dir.path().join("final.json")).expect("final");
    for i in 0..fin.len() {
        if fin.kind[i] == ParticleKind::Fluid {
            assert!((0.0..=1.0).contains(&fin.x[i]) && (0.0..=1.0).contains(&fin.y[i]));
        }
    }
}

#[test]
fn tait_stress_prints_the_table_and_writes_stress_json_and_md() {
    // One quick CFL sweep (bench dam break, column 25×50, t = 0.2 s, factors 1, 2, 4, 8).
    let dir = tempfile::tempdir().expect("tempdir");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tait"))
        .args(["stress", "--quick", "--only", "column 25×50", "--out"])
        .arg(dir.path())
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.starts_with("| scenario | case, edits |"), "{stdout}");
    assert!(
        stdout.contains("| cfl | bench_dam_break: column 25×50"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("stress.json")).expect("json"))
            .expect("parses");
    assert_eq!(report["nan_free"], true);
    let rows = report["rows"].as_array().expect("rows");
    assert!(!rows.is_empty() && rows.iter().all(|r| r["scenario"] == "cfl"));
    // The sweep stops at its first divergence at a factor ≥ 1 and names the cause.
    let last = rows.last().expect("a row");
    if last["status"] == "diverged" {
        assert!(last["reason"]
            .as_str()
            .is_some_and(|r| r.contains("diverged at step")));
    }
    assert_eq!(report["cfl"][0]["case"], "bench_dam_break");
    let md = std::fs::read_to_string(dir.path().join("stress.md")).expect("md");
    assert!(md.contains("## CFL sweep") && md.contains("NaN in any output: none"));
}

/// `tait stress --quick` is quick (issue #17): every row is bounded and the whole plan fits the
/// time docs/stability.md states. A row's cost is `tait check`'s estimate — its particles times
/// the steps its `t_end` and `max_steps` allow, an upper bound (a diverging row stops sooner).
/// The suite once sat for 12 minutes in one row (the seed's B at its acoustic Δt to t = 2000 s:
/// 10⁷ steps); no row may come near that again.
#[test]
fn quick_suite_rows_are_bounded_and_the_plan_fits_its_stated_time() {
    use tait::run::stress::{planned, StressOptions};
    let rows = planned(&StressOptions {
        quick: true,
        only: None,
        out: "unused".into(),
    })
    .expect("plan");
    assert!(rows.len() >= 40, "{} rows", rows.len());
    // The largest quick row by design: the seed cavity (560 particles) at the seed's B for its
    // 2·10⁴-step budget, 1.12·10⁷ particle-steps.
    const ROW_MAX: f64 = 1.2e7;
    // The whole suite: ~1.2·10⁸ particle-steps planned today; at the ≥ 0.8·10⁶ particle-steps/s
    // these small 2D scenes run on 2 cores (docs/stability.md) that is under the 2.5 minutes
    // the docs state.
    const TOTAL_MAX: f64 = 1.5e8;
    let mut total = 0.0;
    for (label, case) in &rows {
        let r = tait::run::check(case).expect("check");
        assert!(
            r.estimated_particle_steps <= ROW_MAX,
            "{label}: {:.2e} particle-steps ({} steps)",
            r.estimated_particle_steps,
            r.estimated_steps
        );
        total += r.estimated_particle_steps;
    }
    assert!(total <= TOTAL_MAX, "{total:.2e} particle-steps in all");
}
