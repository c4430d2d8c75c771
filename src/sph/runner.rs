//! The run loop shared by every time-marching scheme (argmin's executor pattern): the scheme only
//! knows how to take a step; the runner owns termination, output times, residual history,
//! observers, cancellation and divergence checks, so every run ends with a [`Termination`].

use super::checkpoint::{Checkpoint, Moment, Resume, RunnerState, SchemeState};
use super::observer::{CancelToken, Observer, RunInfo, Status, StepReport, Termination};
use super::snapshot::Snapshot;
use std::sync::Arc;

/// A time-marching scheme, as the runner drives it.
pub trait Scheme {
    /// The time step the scheme's stability limits allow now, s, and the active limit's name.
    fn stable_dt(&mut self) -> (f64, &'static str);
    /// Advances the state by `dt` (s). `Err` carries a divergence reason (particle, cause).
    fn advance(&mut self, dt: f64) -> Result<(), String>;
    /// Residuals after the last step, in the order of [`RunInfo::residual_names`]; element 0 is
    /// the steady-state residual compared against the tolerance. Borrowed from the scheme's own
    /// buffer: the step loop allocates nothing.
    fn residuals(&mut self) -> &[f64];
    /// The current state as a snapshot (step and time are filled in by the runner).
    fn snapshot(&self) -> Snapshot;
    /// A copy of the complete state for a checkpoint; `None` when the scheme cannot continue
    /// from one (then no checkpoint is taken).
    fn save_state(&self) -> Option<SchemeState> {
        None
    }
    /// Puts back a state from [`Scheme::save_state`] of a scheme built from the same case.
    fn restore_state(&mut self, state: SchemeState) -> Result<(), String> {
        Err(format!(
            "this scheme cannot continue from a {} checkpoint",
            state.kind()
        ))
    }
}

/// When to stop and what to report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// Stop (completed) at this simulated time, s.
    pub t_end: Option<f64>,
    /// Stop (converged) when residual 0 falls below this.
    pub steady_tolerance: Option<f64>,
    pub max_steps: u64,
    /// Snapshot every this much simulated time, s (steps land on these times exactly).
    pub snapshot_interval: Option<f64>,
    /// Otherwise, snapshot every this many steps (0: only first and last).
    pub snapshot_every: u64,
    /// Record residuals every this many steps.
    pub residual_every: u64,
    /// Δt below this fraction of the first step's Δt is a collapse (diverged).
    pub dt_collapse_fraction: f64,
}

impl Default for Control {
    fn default() -> Self {
        Self {
            t_end: None,
            steady_tolerance: None,
            max_steps: 10_000_000,
            snapshot_interval: None,
            snapshot_every: 1000,
            residual_every: 10,
            dt_collapse_fraction: 1e-6,
        }
    }
}

/// Relative slack when comparing times to output/end times, so rounding never adds a sliver step.
const TIME_EPS: f64 = 1e-12;

/// Runs `scheme` until a stop rule fires; returns how it ended and the final state.
pub fn run<S: Scheme>(
    scheme: &mut S,
    info: &RunInfo,
    ctl: &Control,
    obs: &mut dyn Observer,
    cancel: &CancelToken,
) -> (Termination, Snapshot) {
    run_from(scheme, info, ctl, obs, cancel, None)
}

/// [`run`], continuing from a checkpoint's loop state when `from` is given (the scheme's own
/// state must have been restored already, [`Scheme::restore_state`]): no initial snapshot is
/// delivered, and every step, output time and record falls where the uninterrupted run's did.
///
/// Checkpoints: after every step, and when the run is cancelled, the runner asks the observers
/// whether they want one ([`Observer::wants_checkpoint`]); if so it copies the loop's state, the
/// scheme's and the observers' into a [`Checkpoint`] and hands it to them. A failed run (a
/// budget) and a run that ended by a stop rule take none.
pub fn run_from<S: Scheme>(
    scheme: &mut S,
    info: &RunInfo,
    ctl: &Control,
    obs: &mut dyn Observer,
    cancel: &CancelToken,
    from: Option<Resume>,
) -> (Termination, Snapshot) {
    obs.on_start(info);
    let mut snap;
    let start = match from {
        Some(r) => {
            if r.first_snapshot {
                snap = scheme.snapshot();
                snap.step = r.state.step;
                snap.time = r.state.time;
                obs.on_snapshot(&snap);
            }
            r.state
        }
        None => {
            snap = scheme.snapshot();
            snap.step = 0;
            snap.time = 0.0;
            obs.on_snapshot(&snap);
            RunnerState {
                time: 0.0,
                step: 0,
                next_out: ctl.snapshot_interval,
                first_dt: None,
                residual: f64::NAN,
                r0: None,
                last_snap_step: 0,
            }
        }
    };
    let mut t = start.time;
    let mut step = start.step;
    let mut next_out = start.next_out;
    let mut first_dt = start.first_dt;
    let mut residual = start.residual;
    let mut r0 = start.r0;
    let mut last_snap_step = start.last_snap_step;
    let checkpoint = |scheme: &S, obs: &mut dyn Observer, moment, state: RunnerState| {
        if let Some(scheme_state) = scheme.save_state() {
            let mut observers = Vec::new();
            obs.save_state(&mut observers);
            obs.on_checkpoint(&Arc::new(Checkpoint {
                moment,
                runner: state,
                scheme: scheme_state,
                observers,
            }));
        }
    };

    let end = |status, reason: Option<String>, step, time, residual| Termination {
        status,
        reason,
        steps: step,
        time,
        residual,
    };

    // The loop's own state, for a checkpoint (a macro: it reads the loop's variables).
    macro_rules! runner_state {
        () => {
            RunnerState {
                time: t,
                step,
                next_out,
                first_dt,
                residual,
                r0,
                last_snap_step,
            }
        };
    }

    let term = loop {
        if cancel.is_cancelled() {
            let (status, reason) = cancel.stop_status(step);
            if status == Status::Cancelled && obs.wants_checkpoint(Moment::Cancelled) {
                checkpoint(scheme, obs, Moment::Cancelled, runner_state!());
            }
            break end(status, Some(reason), step, t, residual);
        }
        if let Some(te) = ctl.t_end {
            // Only a continuation starts here (from a state at or past its end time): no step,
            // never a negative one.
            if t >= te * (1.0 - TIME_EPS) {
                break end(
                    Status::Completed,
                    Some(format!(
                        "already at t = {t} s, the end time {te} s or later"
                    )),
                    step,
                    t,
                    residual,
                );
            }
        }
        if step >= ctl.max_steps {
            break end(
                Status::Completed,
                Some(format!("step budget of {} steps reached", ctl.max_steps)),
                step,
                t,
                residual,
            );
        }
        let (mut dt, mut limit) = scheme.stable_dt();
        let first = *first_dt.get_or_insert(dt);
        if !dt.is_finite() || dt <= 0.0 || dt < ctl.dt_collapse_fraction * first {
            break end(
                Status::Diverged,
                Some(format!(
                    "diverged at step {}: time step collapsed to {dt:e} s ({limit} limit; first step {first:e} s)",
                    step + 1
                )),
                step,
                t,
                residual,
            );
        }
        let mut hits_output = false;
        if let Some(te) = ctl.t_end {
            if t + dt >= te * (1.0 - TIME_EPS) {
                dt = te - t;
                limit = "end";
            }
        }
        if let Some(no) = next_out {
            if t + dt >= no * (1.0 - TIME_EPS) {
                if no - t < dt {
                    dt = no - t;
                    limit = "output";
                }
                hits_output = true;
            }
        }
        if let Err(reason) = scheme.advance(dt) {
            break end(
                Status::Diverged,
                Some(format!("diverged at step {}: {reason}", step + 1)),
                step + 1,
                t + dt,
                residual,
            );
        }
        step += 1;
        t += dt;
        let res = scheme.residuals();
        residual = res.first().copied().unwrap_or(f64::NAN);
        if residual.is_finite() && residual > 0.0 && r0.is_none() {
            r0 = Some(residual);
        }
        let progress = progress(t, step, residual, r0, ctl);
        obs.on_step(&StepReport {
            step,
            time: t,
            dt,
            dt_limit: limit,
            progress,
            residuals: res,
            record: step % ctl.residual_every == 0,
        });
        let by_steps = ctl.snapshot_interval.is_none()
            && ctl.snapshot_every > 0
            && step % ctl.snapshot_every == 0;
        if hits_output || by_steps {
            if let (true, Some(no), Some(iv)) = (hits_output, next_out, ctl.snapshot_interval) {
                next_out = Some(no + iv);
            }
            let mut s = scheme.snapshot();
            s.step = step;
            s.time = t;
            obs.on_snapshot(&s);
            last_snap_step = step;
        } else if obs.wants_live_snapshot() {
            let mut s = scheme.snapshot();
            s.step = step;
            s.time = t;
            obs.on_live_snapshot(&s);
        }
        if !residual.is_finite() {
            break end(
                Status::Diverged,
                Some(format!("diverged at step {step}: residual is {residual}")),
                step,
                t,
                residual,
            );
        }
        if let Some(tol) = ctl.steady_tolerance {
            if residual < tol {
                break end(
                    Status::Converged,
                    Some(format!("residual {residual:.3e} below tolerance {tol:e}")),
                    step,
                    t,
                    residual,
                );
            }
        }
        if let Some(te) = ctl.t_end {
            if t >= te * (1.0 - TIME_EPS) {
                let reason = if ctl.steady_tolerance.is_some() {
                    Some(format!(
                        "end time {te} s reached before steady state (residual {residual:.3e})"
                    ))
                } else {
                    None
                };
                break end(Status::Completed, reason, step, t, residual);
            }
        }
        if obs.wants_checkpoint(Moment::Interval) {
            checkpoint(scheme, obs, Moment::Interval, runner_state!());
        }
    };
    snap = scheme.snapshot();
    snap.step = term.steps;
    snap.time = term.time;
    if last_snap_step != term.steps || term.steps == 0 {
        obs.on_snapshot(&snap);
    }
    let ended = matches!(term.status, Status::Completed | Status::Converged);
    if ended && obs.wants_checkpoint(Moment::End) {
        let state = RunnerState {
            time: term.time,
            step: term.steps,
            next_out,
            first_dt,
            residual,
            r0,
            last_snap_step: term.steps,
        };
        checkpoint(scheme, obs, Moment::End, state);
    }
    obs.on_end(&term);
    (term, snap)
}

/// Fraction done: time-bounded runs by time, steady runs by the log of the residual drop.
fn progress(t: f64, step: u64, residual: f64, r0: Option<f64>, ctl: &Control) -> f64 {
    let mut p = step as f64 / ctl.max_steps as f64;
    if let Some(te) = ctl.t_end {
        p = p.max(t / te);
    }
    if let (Some(tol), Some(r0)) = (ctl.steady_tolerance, r0) {
        if residual.is_finite() && residual > 0.0 && r0 > tol {
            p = p.max((r0 / residual).ln() / (r0 / tol).ln());
        }
    }
    p.clamp(0.0, 1.0)
}
