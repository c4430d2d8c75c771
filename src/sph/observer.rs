//! How a run reports what it is doing: the solver calls an [`Observer`]; the layers above
//! (progress bar, result files, WebSocket stream) implement it. Every hook has a no-op default.
//!
//! Observers must be cheap: they run on the solver's thread between steps. An observer that
//! forwards to a slow consumer must drop progress rather than block (see the service).

use super::checkpoint::{Checkpoint, Moment};
use super::snapshot::Snapshot;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Static facts about a run, sent once before the first step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub case: String,
    /// Moving/inner particles.
    pub fluid_particles: usize,
    /// Wall, ghost and other fixed particles.
    pub boundary_particles: usize,
    /// What the run will do ("steady heat: conjugate gradient", "WCSPH, symplectic", …).
    pub method: String,
    /// Simulated end time, s, if the run is time-bounded.
    pub t_end: Option<f64>,
    /// Step budget.
    pub max_steps: u64,
    /// Names of the residuals that [`StepReport::residuals`] carries, in order.
    pub residual_names: Vec<String>,
}

/// Progress after a step (or a solver iteration, for direct steady solves). Borrowed, so that
/// reporting a step allocates nothing (issue 5: no allocation inside a step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepReport<'a> {
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Time step just taken, s (0 for iterative steady solves).
    pub dt: f64,
    /// Which stability limit set Δt ("cfl", "viscous", "force", "conduction", "output", "end").
    pub dt_limit: &'a str,
    /// Fraction done, 0–1 (best estimate).
    pub progress: f64,
    /// Latest residual values, in the order of [`RunInfo::residual_names`].
    pub residuals: &'a [f64],
    /// Whether this report also closes a residual-history interval (the history keeps these).
    pub record: bool,
}

/// An owned copy of a [`StepReport`] (the latest one an observer has not passed on yet), its
/// buffers reused from step to step so that keeping it allocates nothing once warm.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct OwnedStep {
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub dt_limit: String,
    pub progress: f64,
    pub residuals: Vec<f64>,
    pub record: bool,
    /// Set by [`OwnedStep::set`]; the owner clears it once it has passed the step on.
    pub pending: bool,
}

impl OwnedStep {
    pub fn set(&mut self, r: &StepReport) {
        self.pending = true;
        (self.step, self.time, self.dt, self.progress, self.record) =
            (r.step, r.time, r.dt, r.progress, r.record);
        self.dt_limit.clear();
        self.dt_limit.push_str(r.dt_limit);
        self.residuals.clear();
        self.residuals.extend_from_slice(r.residuals);
    }

    pub fn report(&self) -> StepReport<'_> {
        StepReport {
            step: self.step,
            time: self.time,
            dt: self.dt,
            dt_limit: &self.dt_limit,
            progress: self.progress,
            residuals: &self.residuals,
            record: self.record,
        }
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// The steady-state residual fell below the case's tolerance.
    Converged,
    /// The run reached its end time or step budget.
    Completed,
    /// The state became unphysical (NaN, escape, density blow-up, Δt collapse).
    Diverged,
    /// Stopped by the cancel token.
    Cancelled,
    /// An error outside the numerics (bad output folder, panic).
    Failed,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::Completed => "completed",
            Status::Diverged => "diverged",
            Status::Cancelled => "cancelled",
            Status::Failed => "failed",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How a run ended: a status and, unless it simply completed, the reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Termination {
    pub status: Status,
    pub reason: Option<String>,
    pub steps: u64,
    /// Simulated time reached, s.
    pub time: f64,
    /// Final value of the convergence residual.
    pub residual: f64,
}

/// Where a resumed run picks up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Resumed {
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// "resumed at step N, t = … s" and which checkpoint (and any skipped as damaged).
    pub message: String,
    /// A continuation of another run (into a new folder), not a resume of this one.
    pub continuation: bool,
}

/// Receives a run's progress. All hooks default to doing nothing.
pub trait Observer {
    fn on_start(&mut self, _info: &RunInfo) {}
    fn on_step(&mut self, _report: &StepReport) {}
    /// Whether the observer wants the snapshots at output times (building one costs a copy of
    /// the state; the runner skips it when no observer wants it). Default yes.
    fn wants_snapshot(&self) -> bool {
        true
    }
    /// A snapshot at an output time (when [`Observer::wants_snapshot`]), and the first and the
    /// last state of every run (always).
    fn on_snapshot(&mut self, _snap: &Snapshot) {}
    /// Whether the observer wants a live snapshot after this step: a view of the state between
    /// output times (a watcher's, at a wall-clock rate the observer sets). Asked after every
    /// step that is not an output time.
    fn wants_live_snapshot(&self) -> bool {
        false
    }
    /// A live snapshot: the state now, for viewing only. Never written to the results and
    /// never part of a reported figure (those come from the output snapshots), so a run's
    /// results do not depend on who watched it.
    fn on_live_snapshot(&mut self, _snap: &Snapshot) {}
    fn on_log(&mut self, _message: &str) {}
    fn on_end(&mut self, _end: &Termination) {}
    /// Whether the observer wants a checkpoint at this step boundary; asked after every step
    /// ([`Moment::Interval`]), when the run is cancelled and when it ends by a stop rule.
    /// Building one costs a copy of the state.
    fn wants_checkpoint(&self, _moment: Moment) -> bool {
        false
    }
    /// A checkpoint of the run at the current step boundary, after some observer wanted one
    /// (shared, so an observer may keep it and write it on another thread).
    fn on_checkpoint(&mut self, _checkpoint: &Arc<Checkpoint>) {}
    /// The run continues from a checkpoint (called before [`Observer::on_start`]).
    fn on_resume(&mut self, _resumed: &Resumed) {}
    /// Adds what this observer needs to carry on exactly after a resume, as (name, JSON text)
    /// (the layer that built the observer restores it from [`Checkpoint::observer`]).
    fn save_state(&self, _out: &mut Vec<(String, String)>) {}
}

/// An observer that ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoObserver;
impl Observer for NoObserver {
    fn wants_snapshot(&self) -> bool {
        false
    }
}

/// Fans every call out to several observers, in order.
#[derive(Default)]
pub struct Observers<'a> {
    list: Vec<&'a mut dyn Observer>,
}

impl<'a> Observers<'a> {
    pub fn new() -> Self {
        Self { list: Vec::new() }
    }

    pub fn push(&mut self, o: &'a mut dyn Observer) -> &mut Self {
        self.list.push(o);
        self
    }
}

impl Observer for Observers<'_> {
    fn on_start(&mut self, info: &RunInfo) {
        self.list.iter_mut().for_each(|o| o.on_start(info));
    }
    fn on_step(&mut self, report: &StepReport) {
        self.list.iter_mut().for_each(|o| o.on_step(report));
    }
    fn wants_snapshot(&self) -> bool {
        self.list.iter().any(|o| o.wants_snapshot())
    }
    fn on_snapshot(&mut self, snap: &Snapshot) {
        self.list.iter_mut().for_each(|o| o.on_snapshot(snap));
    }
    fn wants_live_snapshot(&self) -> bool {
        self.list.iter().any(|o| o.wants_live_snapshot())
    }
    fn on_live_snapshot(&mut self, snap: &Snapshot) {
        for o in self.list.iter_mut() {
            if o.wants_live_snapshot() {
                o.on_live_snapshot(snap);
            }
        }
    }
    fn on_log(&mut self, message: &str) {
        self.list.iter_mut().for_each(|o| o.on_log(message));
    }
    fn on_end(&mut self, end: &Termination) {
        self.list.iter_mut().for_each(|o| o.on_end(end));
    }
    fn wants_checkpoint(&self, moment: Moment) -> bool {
        self.list.iter().any(|o| o.wants_checkpoint(moment))
    }
    fn on_resume(&mut self, resumed: &Resumed) {
        self.list.iter_mut().for_each(|o| o.on_resume(resumed));
    }
    fn on_checkpoint(&mut self, checkpoint: &Arc<Checkpoint>) {
        self.list
            .iter_mut()
            .for_each(|o| o.on_checkpoint(checkpoint));
    }
    fn save_state(&self, out: &mut Vec<(String, String)>) {
        self.list.iter().for_each(|o| o.save_state(out));
    }
}

/// A cancellation flag shared between the solver (which checks it every step) and whoever may
/// stop the run. Besides a plain cancel it can carry a failure: an observer that finds a budget
/// exceeded calls [`CancelToken::fail`], and the loop then ends `failed` with that reason
/// instead of `cancelled` (the first reason wins).
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<Inner>);

#[derive(Debug, Default)]
struct Inner {
    cancelled: AtomicBool,
    /// Set by [`CancelToken::stop_and_keep`]: the caller wants the run's results so far.
    keep: AtomicBool,
    reason: Mutex<Option<String>>,
    /// A token whose cancellation this one also obeys ([`CancelToken::child`]).
    parent: Option<CancelToken>,
}

impl CancelToken {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn cancel(&self) {
        self.0.cancelled.store(true, Ordering::Relaxed);
    }
    /// Cancels the run as a request to end it early and keep what it has done (the service's
    /// `POST /jobs/{id}/stop`): the loop stops at its next step exactly as for [`Self::cancel`];
    /// the layer above reads [`Self::keep_requested`] to report it `stopped` instead of
    /// `cancelled`.
    pub fn stop_and_keep(&self) {
        self.0.keep.store(true, Ordering::Relaxed);
        self.cancel();
    }
    /// Whether [`Self::stop_and_keep`] was called on this token or an ancestor.
    pub fn keep_requested(&self) -> bool {
        self.0.keep.load(Ordering::Relaxed)
            || self.0.parent.as_ref().is_some_and(|p| p.keep_requested())
    }
    pub fn is_cancelled(&self) -> bool {
        self.0.cancelled.load(Ordering::Relaxed)
            || self.0.parent.as_ref().is_some_and(|p| p.is_cancelled())
    }
    /// A token that stops when `self` does, and that can also be failed on its own without
    /// touching `self`: a run fails its child token when a budget runs out, so the caller's
    /// token keeps meaning "someone asked to stop".
    pub fn child(&self) -> CancelToken {
        CancelToken(Arc::new(Inner {
            parent: Some(self.clone()),
            ..Inner::default()
        }))
    }
    /// Stops the run as failed, for `reason` (e.g. "disk budget exceeded: …"). Also sets the
    /// cancel flag, so every loop that checks [`Self::is_cancelled`] stops at its next step.
    pub fn fail(&self, reason: impl Into<String>) {
        {
            let mut r = self.0.reason.lock().unwrap_or_else(|e| e.into_inner());
            if r.is_none() {
                *r = Some(reason.into());
            }
        }
        self.cancel();
    }
    /// The failure reason given to [`Self::fail`], if any (`None` after a plain cancel).
    pub fn reason(&self) -> Option<String> {
        let own = self
            .0
            .reason
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        own.or_else(|| self.0.parent.as_ref().and_then(|p| p.reason()))
    }
    /// How a loop that found the token set at `step` ends: `failed` with the failure's reason,
    /// else `cancelled`.
    pub fn stop_status(&self, step: u64) -> (Status, String) {
        match self.reason() {
            Some(r) => (Status::Failed, format!("{r} (stopped at step {step})")),
            None => (Status::Cancelled, format!("cancelled at step {step}")),
        }
    }
}
