//! The `tait` binary as a user runs it: exit codes, one-line errors, the results folder.

use std::process::Command;

fn tait() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tait"))
}

#[test]
fn run_writes_the_results_contract_and_readable_vtk() {
    let dir = tempfile::tempdir().unwrap();
    let out = tait()
        .args(["run", "heat_plate", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    for key in [
        "case",
        "status",
        "reason",
        "steps",
        "simulated_time",
        "wall_seconds",
        "particles",
        "residual",
        "errors",
        "particle_steps_per_second",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["status"], "converged");
    assert_eq!(summary["particles"]["fluid"], 400);
    let fin = tait::io::json::read_final_json(&dir.path().join("final.json")).unwrap();
    // The last .vtu of the fluid series and of the boundary series hold the particles of
    // final.json between them: the fluid's 400 and the rest.
    let points = |series: &str| {
        let pvd = std::fs::read_to_string(dir.path().join(series)).unwrap();
        let last = pvd
            .split("file=\"")
            .last()
            .and_then(|s| s.split('"').next())
            .unwrap()
            .to_owned();
        let vtk = vtkio::Vtk::import(dir.path().join(&last)).expect("vtkio reads the snapshot");
        let vtkio::model::DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("not an UnstructuredGrid")
        };
        let vtkio::model::Piece::Inline(piece) = &pieces[0] else {
            panic!("not inline")
        };
        piece.points.len() / 3
    };
    let fluid = points("heat_plate.pvd");
    assert_eq!(fluid, 400);
    assert_eq!(fluid + points("heat_plate_boundary.pvd"), fin.len());
    for c in ["summary.json", "final.json", "residuals.csv", "case.json"] {
        assert!(dir.path().join(c).exists(), "{c} missing");
    }
}

#[test]
fn a_bad_case_fails_with_one_line_and_nonzero_exit() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    let text = include_str!("../cases/heat_plate.json").replace("237.0", "-1");
    std::fs::write(&bad, text).unwrap();
    for args in [
        vec!["run", bad.to_str().unwrap(), "--out", "x"],
        vec!["check", bad.to_str().unwrap()],
    ] {
        let out = tait().args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains("physics.heat.material.conductivity: must be > 0, got -1"),
            "{err}"
        );
    }
    let out = tait()
        .args(["run", "no_such_case", "--out", "x"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = tait().args(["frobnicate"]).output().unwrap();
    assert_ne!(out.status.code(), Some(0));
}

#[test]
fn check_reports_counts_and_cases_lists_the_shipped_cases() {
    let out = tait().args(["check", "heat_plate_seed"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("400 fluid/inner + 80 boundary = 480"),
        "{text}"
    );
    // The budgets a server checks are printed too (issue #15).
    assert!(
        text.contains("memory     ~") && text.contains("output     ~"),
        "{text}"
    );
    let out = tait().args(["cases"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for (name, _) in tait::cases::shipped::SHIPPED {
        assert!(text.contains(name), "{name} not listed");
    }
}

/// Ctrl-C during `tait run` (SIGINT to a child process) stops at the next step with a
/// checkpoint, `summary.json` `cancelled` and the way to resume; `tait run --resume` then ends
/// with the `final.json` of a run that was never interrupted (same thread count).
#[test]
fn sigint_then_resume_gives_the_uninterrupted_result() {
    let dir = tempfile::tempdir().unwrap();
    let mut v: serde_json::Value =
        serde_json::from_str(tait::cases::shipped::shipped("lid_driven_cavity").unwrap()).unwrap();
    v["resolution"] = serde_json::json!({ "nx": 20 });
    v["run"]["t_end"] = 6.0.into();
    v["output"] = serde_json::json!({
        "snapshot_interval": 1.0, "residual_every": 50, "checkpoint_interval": 0.05
    });
    let case = dir.path().join("cavity.json");
    std::fs::write(&case, v.to_string()).unwrap();
    let (straight, stopped) = (dir.path().join("straight"), dir.path().join("stopped"));
    // One thread count for every run: resume is exact on the same count.
    let run = || {
        let mut c = tait();
        c.env("RAYON_NUM_THREADS", "2").arg("run");
        c
    };
    let out = run()
        .arg(&case)
        .arg("--out")
        .arg(&straight)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let child = run()
        .arg(&case)
        .arg("--out")
        .arg(&stopped)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the run is well under way (it has written a periodic checkpoint).
    let t0 = std::time::Instant::now();
    while tait::io::checkpoint::list(&stopped.join("checkpoints"))
        .unwrap()
        .is_empty()
    {
        assert!(t0.elapsed() < std::time::Duration::from_secs(120));
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok);
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("resume with: tait run --resume"), "{said}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(stopped.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "cancelled");
    assert!(summary["simulated_time"].as_f64().unwrap() < 6.0);

    let out = run().arg("--resume").arg(&stopped).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(stopped.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(
        summary["provenance"]["resumed"].as_array().unwrap().len(),
        1
    );
    assert!(
        std::fs::read(stopped.join("final.json")).unwrap()
            == std::fs::read(straight.join("final.json")).unwrap(),
        "the resumed final.json differs from the uninterrupted run's"
    );
}

/// `tait run --events FILE` (how a run on a cluster node reports to the server, issue #16):
/// the file holds the run from `start` to `end`, with the summary's status and steps; `--quiet`
/// leaves stderr without progress.
#[test]
fn run_with_events_writes_a_followable_log_and_quiet_prints_no_progress() {
    use tait::run::events::{Event, EventFollower};
    let dir = tempfile::tempdir().unwrap();
    let events = dir.path().join("events.jsonl");
    let out = tait()
        .args(["--quiet", "run", "heat_plate", "--out"])
        .arg(dir.path().join("run"))
        .arg("--events")
        .arg(&events)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "quiet: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = EventFollower::new(&events).poll(u64::MAX).unwrap();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("run/summary.json")).unwrap())
            .unwrap();
    assert!(matches!(got.first(), Some(Event::Start { .. })), "{got:?}");
    let Some(Event::End(end)) = got.last() else {
        panic!("no end: {got:?}")
    };
    assert_eq!(end.status.as_str(), summary["status"]);
    assert_eq!(end.steps, summary["steps"].as_u64().unwrap());
}
