//! Budgets (issue #15): what a case will cost, reported before it runs (`check`, `estimate`)
//! and enforced while it runs (`RunOptions::budget`): a run past a limit stops at its next step,
//! `failed`, with a reason naming the limit, and its folder stays a valid result.

use std::fs;
use std::path::Path;
use tait::cases::model::StopRule;
use tait::cases::{parse_case, shipped::shipped, shipped::SHIPPED, Case};
use tait::run::{check, estimate, run_case, Budget, RunOptions, Summary};
use tait::sph::observer::{CancelToken, NoObserver};

fn case(name: &str) -> Case {
    parse_case(shipped(name).expect("shipped case")).expect("valid case")
}

fn run_with(c: &Case, dir: &Path, budget: Budget) -> Summary {
    let opts = RunOptions {
        budget,
        ..RunOptions::new(dir)
    };
    run_case(c, &opts, &mut NoObserver, &CancelToken::new()).expect("run")
}

/// Total bytes of the files under `dir`, recursively.
fn folder_bytes(dir: &Path) -> u64 {
    let mut n = 0;
    for e in fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let m = e.metadata().unwrap();
        n += if m.is_dir() {
            folder_bytes(&e.path())
        } else {
            m.len()
        };
    }
    n
}

/// A heat plate marched in time (explicit Euler, the shared runner).
fn march(t_end: f64) -> Case {
    let mut c = case("heat_plate");
    c.run.stop = StopRule::Time;
    c.run.t_end = Some(t_end);
    c
}

#[test]
fn output_budget_stops_a_run_that_would_fill_the_disk() {
    // The case: a snapshot every 1e-12 s up to 1e12 s (1e24 snapshots) under 1 MB.
    let mut c = march(1e12);
    c.output.snapshot_interval = Some(1e-12);
    c.output.vtk = true;
    let dir = tempfile::tempdir().unwrap();
    let limit = 1_000_000;
    let s = run_with(
        &c,
        dir.path(),
        Budget {
            max_output_bytes: Some(limit),
            ..Budget::default()
        },
    );
    assert_eq!(s.status, "failed", "{:?}", s.reason);
    let reason = s.reason.clone().unwrap();
    assert!(reason.starts_with("disk budget exceeded: "), "{reason}");
    assert!(reason.contains("limit 1 MB"), "{reason}");
    // Under the budget, plus final.json and summary.json (written whatever the budget: the
    // final state, about one snapshot).
    let total = folder_bytes(dir.path());
    let extra = fs::metadata(dir.path().join("final.json")).unwrap().len()
        + fs::metadata(dir.path().join("summary.json")).unwrap().len();
    assert!(total <= limit + extra, "{total} bytes > {limit} + {extra}");
    assert!(total > limit / 2, "stopped early: {total} bytes");
    // The folder is a valid result: the .pvd lists exactly the snapshot files there, each
    // complete, and summary.json agrees with final.json.
    // (Two series: the fluid's and the boundary's, one file of each per snapshot.)
    let mut listed: Vec<String> = Vec::new();
    for series in ["heat_plate.pvd", "heat_plate_boundary.pvd"] {
        let pvd = fs::read_to_string(dir.path().join(series)).unwrap();
        assert!(pvd.ends_with("  </Collection>\n</VTKFile>\n"));
        listed.extend(
            pvd.lines()
                .filter_map(|l| l.split("file=\"").nth(1))
                .map(|f| f.trim_end_matches("\"/>").to_owned()),
        );
    }
    listed.sort();
    let mut on_disk: Vec<String> = fs::read_dir(dir.path().join("snapshots"))
        .unwrap()
        .map(|e| format!("snapshots/{}", e.unwrap().file_name().to_string_lossy()))
        .collect();
    on_disk.sort();
    assert_eq!(listed, on_disk);
    assert!(listed.len() > 5, "{} snapshots", listed.len());
    for f in &listed {
        let text = fs::read_to_string(dir.path().join(f)).unwrap();
        assert!(text.ends_with("</VTKFile>\n"), "{f} is cut");
    }
    let fin = tait::io::json::read_final_json(&dir.path().join("final.json")).unwrap();
    assert_eq!(fin.time, s.simulated_time);
    let on_file: Summary =
        serde_json::from_str(&fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(on_file.status, "failed");
}

#[test]
fn step_budget_fails_the_run_at_the_limit() {
    // Marching (shared runner) and conjugate gradient (the steady solver's own loop).
    let mut marched = case("heat_plate");
    marched.run.steady_solver = tait::cases::model::SteadySolver::March;
    for c in [marched, case("heat_plate")] {
        let dir = tempfile::tempdir().unwrap();
        let s = run_with(
            &c,
            dir.path(),
            Budget {
                max_steps: Some(7),
                ..Budget::default()
            },
        );
        assert_eq!(s.status, "failed", "{}: {:?}", s.method, s.reason);
        assert_eq!(s.steps, 7, "{}", s.method);
        let reason = s.reason.unwrap();
        assert!(
            reason.starts_with("step budget exceeded: limit 7 steps"),
            "{reason}"
        );
        // residuals.csv holds whole rows up to the stop (residual_every = 1).
        let (_, rows) = tait::io::csv::read_csv(&dir.path().join("residuals.csv")).unwrap();
        assert_eq!(rows.len(), 7);
    }
}

#[test]
fn wall_time_budget_of_zero_stops_after_the_first_step() {
    // Deterministic: any step takes more than 0 s.
    let dir = tempfile::tempdir().unwrap();
    let s = run_with(
        &march(1e6),
        dir.path(),
        Budget {
            max_wall_seconds: Some(0.0),
            ..Budget::default()
        },
    );
    assert_eq!(s.status, "failed");
    assert_eq!(s.steps, 1);
    assert!(s.reason.unwrap().starts_with("wall-time budget exceeded: "));
}

#[test]
fn a_budget_failure_leaves_the_callers_token_alone() {
    let parent = CancelToken::new();
    let child = parent.child();
    child.fail("output budget exceeded: 2 MB written, limit 1 MB");
    assert!(child.is_cancelled() && !parent.is_cancelled());
    assert_eq!(
        child.reason().as_deref(),
        Some("output budget exceeded: 2 MB written, limit 1 MB")
    );
    // The first reason wins; a parent's cancel reaches the child.
    child.fail("later");
    assert!(child.reason().unwrap().starts_with("output"));
    let (p, c) = (CancelToken::new(), CancelToken::new());
    let c2 = p.child();
    p.cancel();
    assert!(c2.is_cancelled() && c2.reason().is_none() && !c.is_cancelled());
}

#[test]
fn estimate_counts_equal_the_built_scenes() {
    // Exact equality on every shipped case, plus layouts the shipped ones do not cover.
    let mut cases: Vec<Case> = SHIPPED.iter().map(|(n, _)| case(n)).collect();
    let mut odd = case("heat_plate");
    odd.domain.max = [1.3, 0.7].into();
    odd.resolution.nx = Some(13);
    odd.kernel.h_over_dx = 2.1;
    cases.push(odd);
    let mut wide = case("dam_break");
    wide.kernel.h_over_dx = 1.7;
    cases.push(wide);
    // 3D: a column in a walled tank with a free top, an obstacle standing on the floor and one
    // touching a side wall (their wall shells counted, the cells they take off the fluid), a
    // moving lid, and a periodic axis.
    let mut tank: serde_json::Value =
        serde_json::from_str(include_str!("../cases/hydrostatic_tank_3d.json")).unwrap();
    let f = &mut tank["physics"]["fluid"];
    f["fluid_region"] = serde_json::json!({"min": [0.0, 0.0, 0.0], "max": [0.4, 1.0, 0.65]});
    f["obstacles"] = serde_json::json!([
        {"min": [0.55, 0.3, 0.0], "max": [0.75, 0.5, 0.45]},
        {"min": [0.0, 0.8, 0.2], "max": [0.3, 1.0, 0.4]}
    ]);
    f["edges"]["top"] = serde_json::json!({"moving_wall": [1.0, 0.0, 0.0]});
    f["initial"] = "rest".into();
    f["reference"] = "none".into();
    cases.push(parse_case(&tank.to_string()).expect("the 3D tank variant parses"));
    let mut channel = case("taylor_green_3d");
    channel.resolution.nx = Some(10);
    if let tait::cases::model::Physics::Fluid(f) = &mut channel.physics {
        f.edges.z_min = Some(tait::cases::fluid::FluidEdge::Wall);
        f.edges.z_max = Some(tait::cases::fluid::FluidEdge::Wall);
    }
    channel.domain.max = [1.0, 1.0, 0.5].into();
    cases.push(channel);
    for c in &cases {
        let built = check(c).expect("check");
        let e = estimate(c);
        assert_eq!(e.particles, built.particles, "{}", c.name);
        assert_eq!(
            e.particles_total as usize, built.particles_total,
            "{}",
            c.name
        );
        assert_eq!(
            built.particles_total,
            built.particles.fluid + built.particles.boundary
        );
        assert_eq!(
            e.estimated_memory_bytes, built.estimated_memory_bytes,
            "{}",
            c.name
        );
    }
}

#[test]
fn estimate_refuses_nothing_it_cannot_count_cheaply() {
    // 10⁸ particles are counted, not laid out (a layout would take gigabytes).
    let mut c = case("lid_driven_cavity");
    c.resolution.nx = Some(10_000);
    let e = estimate(&c);
    assert!(e.particles.fluid == 100_000_000, "{:?}", e.particles);
    assert!(e.estimated_memory_bytes > 100_000_000 * 1000);
}

#[test]
fn checked_output_bytes_are_within_a_factor_two_of_a_real_run() {
    // The output model counts the VTU arrays' base64 exactly and numbers in final.json and
    // residuals.csv at 20 bytes each (real: 3–24, the mix depends on the values), so a factor
    // of 2 either way is the model's stated accuracy.
    let mut heat = march(1e6);
    heat.run.max_steps = 60;
    heat.output.snapshot_every = 10;
    heat.output.vtk = true;
    let mut fluid = case("lid_driven_cavity");
    fluid.run.max_steps = 30;
    fluid.output.snapshot_every = 10;
    fluid.output.snapshot_interval = None;
    fluid.output.residual_every = 1;
    fluid.output.vtk = true;
    for c in [heat, fluid] {
        let predicted = check(&c).unwrap().estimated_output_bytes as f64;
        let dir = tempfile::tempdir().unwrap();
        let s = run_with(&c, dir.path(), Budget::default());
        assert_eq!(s.steps, c.run.max_steps, "{:?}", s.reason);
        let real = folder_bytes(dir.path()) as f64;
        let ratio = predicted / real;
        assert!(
            (0.5..=2.0).contains(&ratio),
            "{}: predicted {predicted} B, wrote {real} B",
            c.name
        );
    }
}

#[test]
fn couette_images_and_series_agree_and_stay_cheap() {
    use tait::cases::reference::couette::{images, series, velocity_counted};
    // Both exact; truncation < 1e-17 u₀ and rounding ~1e-16 u₀ per term: 1e-12 u₀.
    let (u0, nu, l) = (2.5e-5, 1e-6, 1e-3);
    for tau in [0.02, 0.05, 0.1, 0.2, 0.5] {
        let t = tau * l * l / nu;
        for y in [0.0, 0.1e-3, 0.5e-3, 0.9e-3, 0.999e-3, 1e-3] {
            let (a, _) = series(y, t, u0, nu, l);
            let (b, _) = images(y, t, u0, nu, l);
            assert!((a - b).abs() < 1e-12 * u0, "τ = {tau}, y = {y}: {a} vs {b}");
        }
    }
    // Terms: ≤ 4 (two pairs) below the switch, ≤ 7 above it, for any t > 0 (the old series
    // stopped at 2000 terms, short of the ≈ 2e6 it needed at t = 1e-9 s).
    for t in [1e-15, 1e-9, 1e-3, 0.1, 0.2, 1.0, 1e6] {
        for y in [0.0, 0.3e-3, 1e-3] {
            let (v, n) = velocity_counted(y, t, u0, nu, l);
            assert!(n <= 7, "t = {t}: {n} terms");
            assert!((-1e-12..=u0 * (1.0 + 1e-12)).contains(&v), "u = {v}");
        }
    }
}
