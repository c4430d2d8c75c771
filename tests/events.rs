//! The event log a run writes for another process to follow (`tait run --events`, issue #16):
//! what a follower reads is what the run reported — one `start`, progress that only moves
//! forward, the residual rows of `residuals.csv` exactly, snapshots of the run's particles, one
//! `end` with the summary's status — and a line is never read before it is whole.

use std::io::Write;
use tait::cases::{parse_case, shipped::shipped};
use tait::run::events::{Event, EventFollower, EventLog};
use tait::run::{run_case, RunOptions};
use tait::sph::observer::{CancelToken, Status};

#[test]
fn a_follower_reads_the_run_as_it_reported_itself() {
    let dir = tempfile::tempdir().unwrap();
    // A short cavity: 12², to t = 0.5 s, residual rows every 10 steps, a snapshot every 0.1 s.
    let mut v: serde_json::Value =
        serde_json::from_str(shipped("lid_driven_cavity").unwrap()).unwrap();
    v["resolution"] = serde_json::json!({ "nx": 12 });
    v["run"]["t_end"] = 0.5.into();
    v["output"]["vtk"] = false.into();
    v["output"]["residual_every"] = 10.into();
    v["output"]["snapshot_interval"] = 0.1.into();
    let case = parse_case(&v.to_string()).unwrap();
    let path = dir.path().join("events.jsonl");
    let mut log = EventLog::open(&path).unwrap();
    let out = dir.path().join("run");
    let summary = run_case(&case, &RunOptions::new(&out), &mut log, &CancelToken::new()).unwrap();
    assert_eq!(log.error(), None);

    let mut f = EventFollower::new(&path);
    let events = f.poll(u64::MAX).unwrap();
    assert_eq!(f.bad_lines, 0);
    assert!(matches!(&events[0], Event::Start { info, .. } if info.fluid_particles == 144));
    let Some(Event::End(end)) = events.last() else {
        panic!("last event is not end: {:?}", events.last())
    };
    assert_eq!(end.status, Status::Completed);
    assert_eq!(end.status.as_str(), summary.status);
    assert_eq!(end.steps, summary.steps);
    // Progress moves forward; the last one is the last step.
    let steps: Vec<u64> = events
        .iter()
        .filter_map(|e| match e {
            Event::Progress { step, .. } => Some(*step),
            _ => None,
        })
        .collect();
    assert!(!steps.is_empty());
    assert!(steps.windows(2).all(|w| w[1] > w[0]), "{steps:?}");
    assert_eq!(*steps.last().unwrap(), summary.steps);
    // The rows are residuals.csv's, value for value (both print f64 round-trip exactly).
    let rows: Vec<Vec<f64>> = events
        .iter()
        .filter_map(|e| match e {
            Event::Rows { rows } => Some(rows.clone()),
            _ => None,
        })
        .flatten()
        .collect();
    let csv = std::fs::read_to_string(out.join("residuals.csv")).unwrap();
    let on_disk: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows, on_disk);
    // Snapshots: announced, and the file holds the run's particles.
    let snaps = events
        .iter()
        .filter(|e| matches!(e, Event::Snapshot { .. }))
        .count();
    assert!(snaps >= 1);
    let s = f.snapshot().unwrap();
    assert_eq!(
        s.len(),
        summary.particles.fluid + summary.particles.boundary
    );
    // Nothing more until something is written.
    assert!(f.poll(u64::MAX).unwrap().is_empty());
}

#[test]
fn a_line_is_read_only_once_whole_and_a_torn_line_costs_only_itself() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("events.jsonl");
    let line = serde_json::to_string(&Event::Log {
        message: "one".into(),
    })
    .unwrap();
    let mut f = EventFollower::new(&path);
    assert!(f.poll(u64::MAX).unwrap().is_empty(), "no file yet");
    let mut w = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .unwrap();
    let (a, b) = line.split_at(10);
    w.write_all(a.as_bytes()).unwrap();
    assert!(f.poll(u64::MAX).unwrap().is_empty(), "half a line");
    w.write_all(format!("{b}\n").as_bytes()).unwrap();
    assert_eq!(
        f.poll(u64::MAX).unwrap(),
        vec![Event::Log {
            message: "one".into()
        }]
    );
    // A bounded read returns what it has and the rest on the next call.
    w.write_all(format!("{line}\n{line}\n").as_bytes()).unwrap();
    let first = f.poll(line.len() as u64 + 1).unwrap();
    assert_eq!(first.len(), 1);
    assert_eq!(f.poll(u64::MAX).unwrap().len(), 1);
    // A writer killed mid-line: the next session's log starts on a line of its own.
    w.write_all(a.as_bytes()).unwrap();
    drop(w);
    let mut log = EventLog::open(&path).unwrap();
    use tait::sph::observer::Observer;
    log.on_log("two");
    let got = f.poll(u64::MAX).unwrap();
    assert_eq!(
        got,
        vec![Event::Log {
            message: "two".into()
        }]
    );
    assert_eq!(f.bad_lines, 1, "the torn prefix");
}

/// What an observer was told: start, recorded rows, log lines, end.
#[derive(Default)]
struct Record {
    start: Option<tait::sph::observer::RunInfo>,
    rows: Vec<Vec<f64>>,
    last_step: u64,
    snapshots: usize,
    end: Option<tait::sph::observer::Termination>,
}

impl tait::sph::observer::Observer for Record {
    fn on_start(&mut self, info: &tait::sph::observer::RunInfo) {
        self.start = Some(info.clone());
    }
    fn on_step(&mut self, r: &tait::sph::observer::StepReport) {
        if r.record {
            let mut row = vec![r.step as f64, r.time, r.dt];
            row.extend_from_slice(r.residuals);
            self.rows.push(row);
        }
        self.last_step = r.step;
    }
    fn wants_snapshot(&self) -> bool {
        self.snapshots == 0
    }
    fn on_snapshot(&mut self, _: &tait::sph::snapshot::Snapshot) {
        self.snapshots += 1;
    }
    fn on_end(&mut self, end: &tait::sph::observer::Termination) {
        self.end = Some(end.clone());
    }
}

/// The Slurm executor's view of a run (its event log played into an observer) tells that
/// observer what the run told its own: the same start, every recorded residual row value for
/// value, the last step, snapshots, the same end.
#[test]
fn a_replayed_log_tells_an_observer_what_the_run_told_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let mut v: serde_json::Value =
        serde_json::from_str(shipped("lid_driven_cavity").unwrap()).unwrap();
    v["resolution"] = serde_json::json!({ "nx": 12 });
    v["run"]["t_end"] = 0.3.into();
    v["output"]["vtk"] = false.into();
    v["output"]["residual_every"] = 5.into();
    let case = parse_case(&v.to_string()).unwrap();
    let path = dir.path().join("events.jsonl");
    let mut log = EventLog::open(&path).unwrap();
    let mut direct = Record::default();
    {
        let mut both = tait::sph::observer::Observers::new();
        both.push(&mut log).push(&mut direct);
        run_case(
            &case,
            &RunOptions::new(dir.path().join("run")),
            &mut both,
            &CancelToken::new(),
        )
        .unwrap();
    }
    let mut f = EventFollower::new(&path);
    let mut replayed = Record::default();
    let mut replay = tait::run::events::Replay::new();
    // Read in small bites, as a follower of a live file does: lines split across reads.
    loop {
        let ev = f.poll(97).unwrap();
        if ev.is_empty() && replay.ended().is_some() {
            break;
        }
        replay.play(ev, &mut replayed, &f);
    }
    assert_eq!(replayed.start, direct.start);
    assert!(direct.rows.len() > 10);
    assert_eq!(replayed.rows, direct.rows);
    assert_eq!(replayed.last_step, direct.last_step);
    assert!(replayed.snapshots >= 1);
    assert_eq!(replayed.end, direct.end);
    assert_eq!(replay.ended(), direct.end.as_ref());
}
