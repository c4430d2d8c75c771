//! The service's [`Observer`]: runs on the solver's thread and never blocks it.
//!
//! * progress, residual rows and log lines go through a bounded `mpsc` channel with `try_send`;
//!   when the channel is full the message is dropped and counted, and the stream later says
//!   `lagged` (residual rows are kept and retried instead, up to a bound);
//! * progress is throttled to one message per [`PROGRESS_INTERVAL`] (the solver may take
//!   10⁴ steps a second);
//! * snapshots go through a `watch` (latest only), decimated to [`SNAPSHOT_CAP`] points;
//! * `status` and `end` are not sent from here: the job manager publishes them once the run has
//!   returned, so they can never be dropped.

use super::model::{Metrics, Particles};
use crate::cases::model::Case;
use crate::run::live::{LiveScore, LiveScorer};
use crate::sph::observer::{Observer, OwnedStep, Resumed, RunInfo, StepReport, Termination};
use crate::sph::snapshot::Snapshot;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

/// Least wall time between two progress messages.
pub const PROGRESS_INTERVAL: Duration = Duration::from_millis(100);
/// Least wall time between two snapshots the stream asks the solver for between output times.
pub const LIVE_SNAPSHOT_EVERY: Duration = Duration::from_secs(1);
/// Events the solver may get ahead of the stream pump before messages are dropped.
pub const CHANNEL_CAPACITY: usize = 256;
/// Largest snapshot kept for the stream, points (clients ask for at most this many).
pub const SNAPSHOT_CAP: usize = 100_000;
/// Least wall time between two live scores (the final state is always scored).
pub const SCORE_INTERVAL: Duration = Duration::from_secs(1);
/// Residual rows held back while the channel is full; older ones are dropped.
const PENDING_ROWS_CAP: usize = 10_000;

/// What the observer hands to the pump.
#[derive(Debug)]
pub enum Event {
    Start(RunInfo),
    /// Latest metrics and fraction done (0–1).
    Progress(Metrics, f64),
    /// Residual history rows: `[step, time, dt, residuals…]`.
    Rows(Vec<Vec<f64>>),
    /// A new snapshot is in the watch.
    Snapshot,
    /// A new live score is in the score watch.
    Score,
    Log(String),
    /// The run resumed from a checkpoint at `step` (or continued another's): the message for
    /// the job, and whether the results folder's residual history up to `step` is this run's
    /// (a resume; a continuation starts a new folder).
    Resumed {
        step: u64,
        message: String,
        own_history: bool,
    },
}

/// The receiving ends, for the pump.
pub struct Taps {
    pub events: mpsc::Receiver<Event>,
    pub snapshots: watch::Receiver<Option<(Arc<Snapshot>, usize)>>,
    /// The latest live score (of a snapshot already in, or before, `snapshots`).
    pub scores: watch::Receiver<Option<Arc<LiveScore>>>,
    /// Messages dropped since the pump last looked.
    pub dropped: Arc<AtomicU64>,
    /// Residual rows the observer could not send before the run ended.
    pub leftover: Arc<Mutex<Vec<Vec<f64>>>>,
}

pub struct StreamObserver {
    tx: mpsc::Sender<Event>,
    snap: watch::Sender<Option<(Arc<Snapshot>, usize)>>,
    score: watch::Sender<Option<Arc<LiveScore>>>,
    /// Scores against the case's reference (`None`: no live score).
    scorer: Option<LiveScorer>,
    last_score: Option<Instant>,
    /// When the last snapshot (output or live) went to the pump.
    last_snapshot: Option<Instant>,
    /// The latest full snapshot not scored yet (scored at the end: the final state).
    unscored: Option<Arc<Snapshot>>,
    dropped: Arc<AtomicU64>,
    leftover: Arc<Mutex<Vec<Vec<f64>>>>,
    pending: Vec<Vec<f64>>,
    names: Vec<String>,
    particles: Particles,
    started: Instant,
    last_flush: Option<Instant>,
    /// The latest step not yet flushed (`pending`), sent at the end.
    last: OwnedStep,
    /// Set by a resume: rates and the ETA then count from this session's first step (step,
    /// progress), not from step 0.
    resumed: bool,
    base: Option<(u64, f64)>,
}

impl StreamObserver {
    /// An observer streaming a run of `case` (`None`: no live score).
    pub fn new(case: Option<Case>) -> (Self, Taps) {
        let (tx, events) = mpsc::channel(CHANNEL_CAPACITY);
        let (snap, snapshots) = watch::channel(None);
        let (score, scores) = watch::channel(None);
        let dropped = Arc::new(AtomicU64::new(0));
        let leftover = Arc::new(Mutex::new(Vec::new()));
        (
            Self {
                tx,
                snap,
                score,
                scorer: case.map(LiveScorer::new),
                last_score: None,
                last_snapshot: None,
                unscored: None,
                dropped: dropped.clone(),
                leftover: leftover.clone(),
                pending: Vec::new(),
                names: Vec::new(),
                particles: Particles::default(),
                started: Instant::now(),
                last_flush: None,
                last: OwnedStep::default(),
                resumed: false,
                base: None,
            },
            Taps {
                events,
                snapshots,
                scores,
                dropped,
                leftover,
            },
        )
    }

    fn send(&self, e: Event) -> Result<(), Event> {
        self.tx.try_send(e).map_err(|e| match e {
            mpsc::error::TrySendError::Full(e) | mpsc::error::TrySendError::Closed(e) => e,
        })
    }

    /// Scores `snap` (the full state) and hands the score to the pump (latest only, like
    /// snapshots: never dropped at the end, never blocking).
    fn score(&mut self, snap: &Snapshot) {
        let Some(scorer) = &self.scorer else { return };
        self.last_score = Some(Instant::now());
        self.unscored = None;
        if let Some(sc) = scorer.score(snap) {
            self.score.send_replace(Some(Arc::new(sc)));
            let _ = self.send(Event::Score);
        }
    }

    /// Hands `snap` to the pump (decimated) and scores it when a score is due.
    fn stream_snapshot(&mut self, snap: &Snapshot) {
        self.last_snapshot = Some(Instant::now());
        let total = snap.len();
        let s = Arc::new(if total > SNAPSHOT_CAP {
            decimate(snap, SNAPSHOT_CAP, None)
        } else {
            snap.clone()
        });
        self.snap.send_replace(Some((s.clone(), total)));
        if self.send(Event::Snapshot).is_err() {
            // The pump looks at the watch once more at the end; nothing is lost but a frame.
        }
        if self.scorer.is_some() {
            let due = self
                .last_score
                .is_none_or(|t| t.elapsed() >= SCORE_INTERVAL);
            if due {
                // Scored before the snapshot reaches any client, on the full state.
                self.score(snap);
            } else if total > SNAPSHOT_CAP {
                self.unscored = Some(Arc::new(snap.clone()));
            } else {
                self.unscored = Some(s);
            }
        }
    }

    fn drop_one(&self) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
    }

    fn flush(&mut self, r: &StepReport) {
        self.last_flush = Some(Instant::now());
        let elapsed = self.started.elapsed().as_secs_f64();
        let (step0, p0) = self.base.unwrap_or((0, 0.0));
        let done = r.progress - p0;
        let eta = (done > 0.0 && elapsed > 0.0).then(|| elapsed * (1.0 - r.progress) / done);
        let m = Metrics {
            step: r.step,
            simulated_time: r.time,
            dt: r.dt,
            dt_limit: r.dt_limit.to_owned(),
            residuals: self
                .names
                .iter()
                .cloned()
                .zip(r.residuals.iter().copied())
                .collect(),
            particle_steps_per_second: if elapsed > 0.0 {
                self.particles.fluid as f64 * r.step.saturating_sub(step0) as f64 / elapsed
            } else {
                0.0
            },
            eta_seconds: eta,
            particles: self.particles,
        };
        if self.send(Event::Progress(m, r.progress)).is_err() {
            self.drop_one();
        }
        if !self.pending.is_empty() {
            let rows = std::mem::take(&mut self.pending);
            if let Err(Event::Rows(rows)) = self.send(Event::Rows(rows)) {
                self.pending = rows;
            }
        }
    }
}

impl Observer for StreamObserver {
    fn on_start(&mut self, info: &RunInfo) {
        self.started = Instant::now();
        self.names = info.residual_names.clone();
        self.particles = Particles {
            fluid: info.fluid_particles as u64,
            boundary: info.boundary_particles as u64,
        };
        if self.send(Event::Start(info.clone())).is_err() {
            self.drop_one();
        }
    }

    fn on_step(&mut self, r: &StepReport) {
        if self.resumed && self.base.is_none() {
            self.base = Some((r.step.saturating_sub(1), r.progress));
        }
        if r.record {
            if self.pending.len() >= PENDING_ROWS_CAP {
                self.pending.remove(0);
                self.drop_one();
            }
            let mut row = Vec::with_capacity(3 + r.residuals.len());
            row.extend_from_slice(&[r.step as f64, r.time, r.dt]);
            row.extend_from_slice(r.residuals);
            self.pending.push(row);
        }
        let due = self
            .last_flush
            .is_none_or(|t| t.elapsed() >= PROGRESS_INTERVAL);
        if due {
            self.flush(r);
            self.last.pending = false;
        } else {
            // Kept so the final figures go out at the end (buffers reused after the first).
            self.last.set(r);
        }
    }

    fn wants_snapshot(&self) -> bool {
        true
    }

    fn on_snapshot(&mut self, snap: &Snapshot) {
        // Every output snapshot counts toward the transient figures, scored or not.
        if let Some(s) = self.scorer.as_mut() {
            s.record(snap);
        }
        self.stream_snapshot(snap);
    }

    /// Between output times the watchers still see the particles move (and the live score
    /// follow them) once every [`LIVE_SNAPSHOT_EVERY`].
    fn wants_live_snapshot(&self) -> bool {
        self.last_snapshot
            .is_none_or(|t| t.elapsed() >= LIVE_SNAPSHOT_EVERY)
    }

    fn on_live_snapshot(&mut self, snap: &Snapshot) {
        self.stream_snapshot(snap);
    }

    fn on_resume(&mut self, r: &Resumed) {
        self.resumed = true;
        let e = Event::Resumed {
            step: r.step,
            message: r.message.clone(),
            own_history: !r.continuation,
        };
        if self.send(e).is_err() {
            self.drop_one();
        }
    }

    fn on_log(&mut self, message: &str) {
        if self.send(Event::Log(message.to_owned())).is_err() {
            self.drop_one();
        }
    }

    fn on_end(&mut self, end: &Termination) {
        // The final state (the runner delivers it before `on_end`) is scored, unless the run
        // was cancelled (dismissed, stopped, or requeued by a shutdown): then returning at once
        // matters more than one last figure.
        if !matches!(end.status, crate::sph::observer::Status::Cancelled) {
            if let Some(s) = self.unscored.take() {
                self.score(&s);
            }
        }
        if self.last.pending {
            let last = std::mem::take(&mut self.last);
            self.flush(&last.report());
        }
        if !self.pending.is_empty() {
            let rows = std::mem::take(&mut self.pending);
            if let Err(Event::Rows(rows)) = self.send(Event::Rows(rows)) {
                if let Ok(mut l) = self.leftover.lock() {
                    l.extend(rows);
                }
            }
        }
    }
}

/// Evenly spaced particles of `snap`, at most `max_points`, with only `fields` (all if `None`).
pub fn decimate(snap: &Snapshot, max_points: usize, fields: Option<&[String]>) -> Snapshot {
    let n = snap.len();
    let m = n.min(max_points.max(1));
    let idx: Vec<usize> = if m == n {
        (0..n).collect()
    } else {
        (0..m).map(|i| i * n / m).collect()
    };
    snap.select_fields(&idx, |name| {
        fields.is_none_or(|want| want.iter().any(|w| w == name))
    })
}
