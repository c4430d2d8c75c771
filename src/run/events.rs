//! A run's observer events as a file another process follows: `tait run --events FILE` appends
//! one JSON line per event (start, progress, residual rows, snapshot, log, resume, end), and an
//! [`EventFollower`] reads the complete lines as they arrive. This is how a run on another
//! machine — a Slurm node writing into the results folder shared with the server — reports
//! progress exactly as an in-process run does (issue #16).
//!
//! The file is only appended to (a resumed run adds a new `start`), each line is written whole
//! and flushed, and the follower ignores a line until its newline has arrived, so a reader never
//! sees half an event and a writer killed mid-line loses at most that line. Snapshots are
//! written beside the log (`live/snapshot.json`, the `final.json` format, atomically, at most
//! once a second, decimated to [`SNAPSHOT_POINTS`]) and announced by a `snapshot` event: a
//! follower reads the newest, as the stream sends only the newest.

use crate::io::json::{read_final_json, write_final_json};
use crate::sph::observer::{Observer, OwnedStep, Resumed, RunInfo, StepReport, Termination};
use crate::sph::snapshot::Snapshot;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Progress lines at most this often (the stream's own rate).
pub const PROGRESS_EVERY: Duration = Duration::from_millis(100);
/// Snapshots at most this often.
pub const SNAPSHOT_EVERY: Duration = Duration::from_secs(1);
/// Points of a live snapshot at most (the stream's largest `max_points`).
pub const SNAPSHOT_POINTS: usize = 100_000;
/// The live snapshot, relative to the event log's folder.
pub const SNAPSHOT_FILE: &str = "live/snapshot.json";

/// One line of the event log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// A session of the run starts (again, after a resume).
    Start {
        info: RunInfo,
        /// The writing process.
        pid: u32,
    },
    /// The latest step.
    Progress {
        step: u64,
        /// s.
        time: f64,
        /// s.
        dt: f64,
        dt_limit: String,
        /// 0–1.
        progress: f64,
        residuals: Vec<f64>,
    },
    /// New rows of the residual history: step, time, dt, residuals….
    Rows {
        rows: Vec<Vec<f64>>,
    },
    /// A new live snapshot is in [`SNAPSHOT_FILE`].
    Snapshot {
        step: u64,
        /// s.
        time: f64,
        /// Particles in the run (the file holds at most [`SNAPSHOT_POINTS`] of them).
        total: usize,
        /// A live snapshot (between output times, [`Observer::on_live_snapshot`]), not an
        /// output one.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        live: bool,
    },
    Log {
        message: String,
    },
    Resumed(Resumed),
    End(Termination),
}

impl Event {
    /// The `progress` line of a step.
    fn progress(r: &StepReport) -> Self {
        Event::Progress {
            step: r.step,
            time: r.time,
            dt: r.dt,
            dt_limit: r.dt_limit.to_owned(),
            progress: r.progress,
            residuals: r.residuals.to_vec(),
        }
    }
}

/// Writes a run's events to `path` (appending), as an [`Observer`]. A write error stops the log,
/// never the run: the results folder is the record, the log only its live view.
pub struct EventLog {
    file: Option<File>,
    snapshot: PathBuf,
    last_progress: Option<Instant>,
    last_snapshot: Option<Instant>,
    rows: Vec<Vec<f64>>,
    /// The latest step not yet written (rate limit), written at the end; its buffers are
    /// reused, so a step that writes nothing allocates nothing.
    pending: OwnedStep,
    error: Option<String>,
}

impl EventLog {
    /// Opens (creates) the log for appending.
    pub fn open(path: &Path) -> Result<Self, String> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .read(true)
            .open(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        // A writer killed mid-line left a prefix without its newline: end it, so that it stays
        // one bad line and this session's first line is read whole.
        let len = file.metadata().map_or(0, |m| m.len());
        if len > 0 {
            let mut last = [0u8; 1];
            let torn = file
                .seek(SeekFrom::Start(len - 1))
                .and_then(|_| file.read_exact(&mut last))
                .is_ok_and(|()| last[0] != b'\n');
            if torn {
                file.write_all(b"\n")
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        Ok(Self {
            file: Some(file),
            snapshot: dir.join(SNAPSHOT_FILE),
            last_progress: None,
            last_snapshot: None,
            rows: Vec::new(),
            pending: OwnedStep::default(),
            error: None,
        })
    }

    /// The first write error, if the log stopped.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    fn write(&mut self, e: &Event) {
        let Some(f) = self.file.as_mut() else {
            return;
        };
        let mut line = match serde_json::to_vec(e) {
            Ok(l) => l,
            Err(err) => {
                self.error.get_or_insert(err.to_string());
                return;
            }
        };
        line.push(b'\n');
        // One write per line: with O_APPEND a line lands whole or, if the process dies in the
        // call, as a prefix without its newline that the follower never reads.
        if let Err(err) = f.write_all(&line) {
            self.error.get_or_insert(err.to_string());
            self.file = None;
        }
    }

    fn flush_rows(&mut self) {
        if !self.rows.is_empty() {
            let rows = std::mem::take(&mut self.rows);
            self.write(&Event::Rows { rows });
        }
    }

    /// Writes `snap` as the live snapshot and announces it (at most once a second).
    fn write_snapshot(&mut self, snap: &Snapshot, live: bool) {
        if !self.wants_snapshot() || self.file.is_none() {
            return;
        }
        self.last_snapshot = Some(Instant::now());
        let total = snap.len();
        let r = if total > SNAPSHOT_POINTS {
            let idx: Vec<usize> = (0..SNAPSHOT_POINTS)
                .map(|i| i * total / SNAPSHOT_POINTS)
                .collect();
            write_final_json(&self.snapshot, &snap.select(&idx))
        } else {
            write_final_json(&self.snapshot, snap)
        };
        match r {
            Ok(()) => self.write(&Event::Snapshot {
                step: snap.step,
                time: snap.time,
                total,
                live,
            }),
            Err(e) => {
                self.error.get_or_insert(e.to_string());
            }
        }
    }
}

impl Observer for EventLog {
    fn on_start(&mut self, info: &RunInfo) {
        self.write(&Event::Start {
            info: info.clone(),
            pid: std::process::id(),
        });
    }

    fn on_step(&mut self, r: &StepReport) {
        if r.record {
            let mut row = Vec::with_capacity(3 + r.residuals.len());
            row.extend_from_slice(&[r.step as f64, r.time, r.dt]);
            row.extend_from_slice(r.residuals);
            self.rows.push(row);
        }
        let due = self
            .last_progress
            .is_none_or(|t| t.elapsed() >= PROGRESS_EVERY);
        if due {
            self.last_progress = Some(Instant::now());
            self.flush_rows();
            self.write(&Event::progress(r));
            self.pending.pending = false;
        } else {
            // Kept for the end (buffers reused after the first).
            self.pending.set(r);
        }
    }

    fn wants_snapshot(&self) -> bool {
        self.last_snapshot
            .is_none_or(|t| t.elapsed() >= SNAPSHOT_EVERY)
    }

    fn on_snapshot(&mut self, snap: &Snapshot) {
        self.write_snapshot(snap, false);
    }

    fn wants_live_snapshot(&self) -> bool {
        self.file.is_some() && self.wants_snapshot()
    }

    fn on_live_snapshot(&mut self, snap: &Snapshot) {
        self.write_snapshot(snap, true);
    }

    fn on_log(&mut self, message: &str) {
        self.write(&Event::Log {
            message: message.to_owned(),
        });
    }

    fn on_resume(&mut self, r: &Resumed) {
        self.write(&Event::Resumed(r.clone()));
    }

    fn on_end(&mut self, end: &Termination) {
        self.flush_rows();
        if self.pending.pending {
            let e = Event::progress(&self.pending.report());
            self.write(&e);
            self.pending.pending = false;
        }
        self.write(&Event::End(end.clone()));
        if let Some(f) = self.file.as_mut() {
            let _ = f.sync_data();
        }
    }
}

/// Reads the complete lines a writer has appended since the last call.
pub struct EventFollower {
    path: PathBuf,
    offset: u64,
    partial: Vec<u8>,
    /// Lines that did not parse (skipped), so far.
    pub bad_lines: u64,
}

impl EventFollower {
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            offset: 0,
            partial: Vec::new(),
            bad_lines: 0,
        }
    }

    /// The events of every line completed since the last call (none while the file does not
    /// exist yet). At most `max_bytes` are read per call, so one call is bounded.
    pub fn poll(&mut self, max_bytes: u64) -> std::io::Result<Vec<Event>> {
        let mut f = match File::open(&self.path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e),
        };
        let len = f.metadata()?.len();
        if len < self.offset {
            // Replaced by a new file: read it from the start.
            self.offset = 0;
            self.partial.clear();
        }
        f.seek(SeekFrom::Start(self.offset))?;
        let mut buf = Vec::new();
        let n = f.take(max_bytes).read_to_end(&mut buf)?;
        self.offset += n as u64;
        self.partial.extend_from_slice(&buf);
        let mut out = Vec::new();
        let mut start = 0;
        while let Some(i) = self.partial[start..].iter().position(|&b| b == b'\n') {
            let line = &self.partial[start..start + i];
            start += i + 1;
            if line.is_empty() {
                continue;
            }
            match serde_json::from_slice::<Event>(line) {
                Ok(e) => out.push(e),
                Err(_) => self.bad_lines += 1,
            }
        }
        self.partial.drain(..start);
        Ok(out)
    }

    /// The live snapshot a `snapshot` event announced (the newest written).
    pub fn snapshot(&self) -> Result<Snapshot, String> {
        let dir = self.path.parent().unwrap_or(Path::new("."));
        read_final_json(&dir.join(SNAPSHOT_FILE)).map_err(|e| e.to_string())
    }
}

/// Plays a followed event log into an [`Observer`], so that a run in another process reaches
/// the observers of this one (the service's stream) exactly as an in-process run does: `start`,
/// `log`, `resumed` and `end` map to their hooks one to one; each residual row becomes a
/// recorded step report and each `progress` line an unrecorded one (the log's rows and progress
/// lines are the steps the writer's observer saw, thinned to the rates above); a `snapshot`
/// reads the live snapshot file and hands it over if the observer wants one.
#[derive(Debug, Default)]
pub struct Replay {
    /// The latest progress line's Δt limit and fraction done (rows carry neither).
    dt_limit: String,
    progress: f64,
    ended: Option<Termination>,
    /// Snapshots announced but not readable (replaced or torn meanwhile: the next one serves).
    pub snapshot_misses: u64,
}

impl Replay {
    pub fn new() -> Self {
        Self::default()
    }

    /// How the followed run ended, once its `end` line has been played.
    pub fn ended(&self) -> Option<&Termination> {
        self.ended.as_ref()
    }

    /// Plays `events` into `obs`; `follower` reads the snapshots they announce.
    pub fn play(&mut self, events: Vec<Event>, obs: &mut dyn Observer, follower: &EventFollower) {
        for e in events {
            match e {
                Event::Start { info, .. } => {
                    self.ended = None;
                    obs.on_start(&info);
                }
                Event::Rows { rows } => {
                    for row in rows {
                        let [step, time, dt, residuals @ ..] = row.as_slice() else {
                            continue;
                        };
                        obs.on_step(&StepReport {
                            step: *step as u64,
                            time: *time,
                            dt: *dt,
                            dt_limit: &self.dt_limit,
                            progress: self.progress,
                            residuals,
                            record: true,
                        });
                    }
                }
                Event::Progress {
                    step,
                    time,
                    dt,
                    dt_limit,
                    progress,
                    residuals,
                } => {
                    self.dt_limit = dt_limit;
                    self.progress = progress;
                    obs.on_step(&StepReport {
                        step,
                        time,
                        dt,
                        dt_limit: &self.dt_limit,
                        progress,
                        residuals: &residuals,
                        record: false,
                    });
                }
                Event::Snapshot { live, .. } => {
                    let wanted = if live {
                        obs.wants_live_snapshot()
                    } else {
                        obs.wants_snapshot()
                    };
                    if wanted {
                        match follower.snapshot() {
                            Ok(s) if live => obs.on_live_snapshot(&s),
                            Ok(s) => obs.on_snapshot(&s),
                            Err(_) => self.snapshot_misses += 1,
                        }
                    }
                }
                Event::Log { message } => obs.on_log(&message),
                Event::Resumed(r) => obs.on_resume(&r),
                Event::End(t) => {
                    obs.on_end(&t);
                    self.ended = Some(t);
                }
            }
        }
    }
}
