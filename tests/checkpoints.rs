//! Checkpoints and resume (issue #13), in-process: a run stopped at a step boundary and resumed
//! from its checkpoint writes the same results folder, byte for byte, as the run that was never
//! stopped (same thread count: the global rayon pool of this test binary); a damaged newest
//! checkpoint falls back to the previous one; a finished run continues to a later end time.
//! The crash and signal versions with real processes are in `tests/restart.rs` and `tests/cli.rs`.

use std::collections::BTreeMap;
use std::fs;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use tait::cases::{parse_case, shipped::shipped, Case};
use tait::run::{run_case, RunOptions, Start, Summary};
use tait::sph::observer::{CancelToken, NoObserver, Observer, StepReport};

/// A shipped case, shrunk by `edit`.
fn case(name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> Case {
    let mut v: serde_json::Value =
        serde_json::from_str(shipped(name).expect("shipped case")).expect("json");
    edit(&mut v);
    parse_case(&v.to_string()).expect("valid case")
}

/// The shipped cavity at 12² to t = 0.3 s: 108 steps of the full fluid scheme
/// (continuity, δ-SPH, shifting, closed volume, Adami walls with the moving lid), snapshots
/// every 0.05 s, residual rows every 10 steps.
fn cavity(integrator: Option<&str>) -> Case {
    case("lid_driven_cavity", |v| {
        v["resolution"] = serde_json::json!({ "nx": 12 });
        v["run"]["t_end"] = 0.3.into();
        v["output"] = serde_json::json!({ "snapshot_interval": 0.05, "residual_every": 10 });
        if let Some(i) = integrator {
            v["physics"]["fluid"]["integrator"] = i.into();
        }
    })
}

/// Cancels the run after `at` steps (once), like a Ctrl-C.
struct StopAt {
    at: u64,
    token: CancelToken,
}
impl Observer for StopAt {
    fn on_step(&mut self, r: &StepReport) {
        if r.step == self.at {
            self.token.cancel();
        }
    }
}

/// Panics after `at` steps: the run dies mid-way, as in a crash, leaving what it had written.
struct CrashAt(u64);
impl Observer for CrashAt {
    fn on_step(&mut self, r: &StepReport) {
        if r.step == self.0 {
            panic!("simulated crash at step {}", r.step);
        }
    }
}

fn run(
    case: &Case,
    dir: &Path,
    start: Start,
    obs: &mut dyn Observer,
    cancel: &CancelToken,
) -> Summary {
    let opts = RunOptions {
        start,
        ..RunOptions::new(dir)
    };
    run_case(case, &opts, obs, cancel).expect("run")
}

/// Every file under `dir` but `summary.json` (wall times, provenance) and `case.json`, by
/// relative path; checkpoint files are left out too (a resumed run writes them at other steps).
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).expect("read_dir") {
            let p = e.expect("entry").path();
            let rel = p.strip_prefix(dir).expect("prefix").to_path_buf();
            if p.is_dir() {
                if !rel.starts_with("checkpoints") {
                    stack.push(p);
                }
            } else if !matches!(rel.to_str(), Some("summary.json") | Some("case.json")) {
                out.insert(rel, fs::read(&p).expect("read"));
            }
        }
    }
    out
}

/// The folders hold the same files with the same bytes; names the first difference.
fn assert_same_files(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &BTreeMap<PathBuf, Vec<u8>>| f.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "the folders hold different files");
    for (k, v) in &fa {
        assert!(v == &fb[k], "{} differs", k.display());
    }
}

/// The summaries agree on everything but wall time and provenance.
fn assert_same_outcome(a: &Summary, b: &Summary) {
    assert_eq!(a.status, b.status);
    assert_eq!(a.reason, b.reason);
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.simulated_time.to_bits(), b.simulated_time.to_bits());
    assert_eq!(a.residual.to_bits(), b.residual.to_bits());
    assert_eq!(a.events, b.events);
    assert_eq!(a.errors.len(), b.errors.len());
    for (k, v) in &a.errors {
        assert_eq!(v.to_bits(), b.errors[k].to_bits(), "error {k}");
    }
}

/// Runs `case` once straight through and once stopped after each of `stops` steps and resumed;
/// the two folders must be byte-identical.
fn stop_and_resume_matches(case: &Case, stops: &[u64]) {
    let tmp = tempfile::tempdir().expect("tmp");
    let (straight, resumed) = (tmp.path().join("straight"), tmp.path().join("resumed"));
    let whole = run(
        case,
        &straight,
        Start::Fresh,
        &mut NoObserver,
        &CancelToken::new(),
    );
    assert!(
        whole.steps > *stops.last().expect("stops"),
        "{} steps",
        whole.steps
    );
    let mut start = Start::Fresh;
    for &at in stops {
        let token = CancelToken::new();
        let s = run(
            case,
            &resumed,
            start,
            &mut StopAt {
                at,
                token: token.clone(),
            },
            &token,
        );
        assert_eq!(s.status, "cancelled");
        assert_eq!(s.steps, at, "stops at the step it was cancelled after");
        assert!(
            resumed
                .join("checkpoints")
                .join(format!("ckpt-{at:012}.tait"))
                .is_file(),
            "a checkpoint at the stop"
        );
        start = Start::Resume;
    }
    let last = run(
        case,
        &resumed,
        Start::Resume,
        &mut NoObserver,
        &CancelToken::new(),
    );
    assert_same_outcome(&whole, &last);
    assert_same_files(&straight, &resumed);
    let p = last.provenance.expect("provenance");
    let at: Vec<u64> = p.resumed.iter().map(|r| r.step).collect();
    assert_eq!(at, stops, "the provenance lists every resume");
    // A successful end keeps only the end state.
    let left: Vec<String> = fs::read_dir(resumed.join("checkpoints"))
        .expect("checkpoints")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["final.tait"]);
}

#[test]
fn a_cavity_stopped_twice_and_resumed_writes_the_uninterrupted_runs_files() {
    // Steps 37 and 81 of 108: off the residual (every 10) and snapshot (every 18) grids, so the
    // cut-back of residuals.csv and of the snapshot series is exercised.
    stop_and_resume_matches(&cavity(None), &[37, 81]);
}

#[test]
fn the_verlet_scheme_resumes_exactly_mid_cycle() {
    // Verlet keeps a previous level and an Euler step every 40: a stop at 53 resumes 13 steps
    // into a cycle, with the lagged diffusive rates.
    stop_and_resume_matches(&cavity(Some("verlet")), &[53]);
}

#[test]
fn a_dam_break_resumes_with_its_front_series() {
    // The transient score (max front error over all snapshots) must carry over the resume.
    let c = case("dam_break", |v| {
        v["resolution"] = serde_json::json!({ "nx": 50 });
        v["run"]["t_end"] = 0.2.into();
        v["output"]["snapshot_interval"] = 0.02.into();
    });
    stop_and_resume_matches(&c, &[90]);
}

#[test]
fn a_marched_heat_plate_resumes_exactly() {
    let c = case("heat_plate", |v| {
        v["resolution"] = serde_json::json!({ "nx": 16 });
        v["run"] = serde_json::json!({ "stop": "steady", "steady_solver": "march", "steady_tolerance": 1e-3 });
        v["output"] = serde_json::json!({ "snapshot_every": 100, "residual_every": 7 });
    });
    stop_and_resume_matches(&c, &[250]);
}

#[test]
fn a_crash_resumes_from_the_newest_checkpoint_and_a_damaged_one_falls_back() {
    let c = case("lid_driven_cavity", |v| {
        v["resolution"] = serde_json::json!({ "nx": 12 });
        v["run"]["t_end"] = 0.3.into();
        // A checkpoint at every step the writer is free for.
        v["output"] = serde_json::json!({ "snapshot_interval": 0.05, "residual_every": 10, "checkpoint_interval": 1e-9 });
    });
    let tmp = tempfile::tempdir().expect("tmp");
    let straight = tmp.path().join("straight");
    let whole = run(
        &c,
        &straight,
        Start::Fresh,
        &mut NoObserver,
        &CancelToken::new(),
    );
    for damage in ["none", "truncate", "flip"] {
        let dir = tmp.path().join(damage);
        let crashed = catch_unwind(AssertUnwindSafe(|| {
            run(
                &c,
                &dir,
                Start::Fresh,
                &mut CrashAt(90),
                &CancelToken::new(),
            )
        }));
        assert!(crashed.is_err(), "the run died");
        // The writer thread finishes what it was given after the panic; wait for it.
        std::thread::sleep(std::time::Duration::from_millis(300));
        let ck = tait::io::checkpoint::list(&dir.join("checkpoints")).expect("list");
        assert_eq!(ck.len(), 2, "the newest two are kept: {ck:?}");
        let (older, newest) = (ck[0].0, ck[1].0);
        assert!(older < newest && newest < 90);
        let path = &ck[1].1;
        let mut bytes = fs::read(path).expect("read");
        match damage {
            "truncate" => bytes.truncate(bytes.len() - 100),
            "flip" => {
                let mid = bytes.len() / 2;
                bytes[mid] ^= 0x01;
            }
            _ => {}
        }
        fs::write(path, &bytes).expect("write");
        let last = run(
            &c,
            &dir,
            Start::Resume,
            &mut NoObserver,
            &CancelToken::new(),
        );
        let from = last.provenance.as_ref().expect("provenance").resumed[0].step;
        let want = if damage == "none" { newest } else { older };
        assert_eq!(from, want, "{damage}: resumed from step {from}");
        assert_same_outcome(&whole, &last);
        assert_same_files(&straight, &dir);
    }
}

#[test]
fn a_finished_run_continues_to_a_later_end_time_as_if_it_had_run_on() {
    // The cavity to t = 0.3 s continued to 0.5 s equals the run straight to 0.5 s: 0.3 s is an
    // output time, so both runs' steps land on it.
    let short = cavity(None);
    let long = case("lid_driven_cavity", |v| {
        v["resolution"] = serde_json::json!({ "nx": 12 });
        v["run"]["t_end"] = 0.5.into();
        v["output"] = serde_json::json!({ "snapshot_interval": 0.05, "residual_every": 10 });
    });
    let tmp = tempfile::tempdir().expect("tmp");
    let (a, b, straight) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("s"),
    );
    let first = run(
        &short,
        &a,
        Start::Fresh,
        &mut NoObserver,
        &CancelToken::new(),
    );
    assert_eq!(first.status, "completed");
    let ck = a.join("checkpoints/final.tait");
    let cont = run(
        &long,
        &b,
        Start::Continue {
            checkpoint: ck.clone(),
            source: a.display().to_string(),
        },
        &mut NoObserver,
        &CancelToken::new(),
    );
    let whole = run(
        &long,
        &straight,
        Start::Fresh,
        &mut NoObserver,
        &CancelToken::new(),
    );
    assert_same_outcome(&whole, &cont);
    assert_eq!(
        fs::read(b.join("final.json")).unwrap(),
        fs::read(straight.join("final.json")).unwrap()
    );
    let from = cont
        .provenance
        .and_then(|p| p.continued_from)
        .expect("continued_from");
    assert_eq!((from.step, from.time), (first.steps, first.simulated_time));
    // A case that changes the physics cannot continue it.
    let other = case("lid_driven_cavity", |v| {
        v["resolution"] = serde_json::json!({ "nx": 12 });
        v["physics"]["fluid"]["viscosity"] = 0.02.into();
    });
    let e = run_case(
        &other,
        &RunOptions {
            start: Start::Continue {
                checkpoint: ck,
                source: "a".into(),
            },
            ..RunOptions::new(tmp.path().join("c"))
        },
        &mut NoObserver,
        &CancelToken::new(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("differs from this one"), "{e}");
}
