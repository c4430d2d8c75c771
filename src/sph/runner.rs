//! The one run loop (argmin's executor pattern), for every time-marching scheme and for the
//! steady solvers that iterate instead ([`Stepping::Iterate`]): the scheme only knows how to
//! take a step; the runner owns termination, output times, residual history, observers,
//! cancellation and divergence checks, so every run ends with a [`Termination`]. The service,
//! `tait run`, the tests, the examples and the benchmarks all drive schemes through it.

use super::checkpoint::{Checkpoint, Moment, Resume, RunnerState, SchemeState};
use super::observer::{CancelToken, Observer, RunInfo, Status, StepReport, Termination};
use super::snapshot::Snapshot;
use std::sync::Arc;

/// How a scheme's steps relate to time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stepping {
    /// Each step advances simulated time by a stable Δt (s).
    March,
    /// Each step is an iteration of a steady solver: time stays where it is, Δt is 0, there is
    /// no Δt to collapse, and the step budget counts iterations.
    Iterate,
}

/// A scheme, as the runner drives it.
pub trait Scheme {
    /// The time step the scheme's stability limits allow now, s, and the active limit's name
    /// (an iterating scheme returns 0 and the name it reports steps under).
    fn stable_dt(&mut self) -> (f64, &'static str);
    /// Advances the state by `dt` (s; 0 for an iterating scheme: one iteration). `Err` carries
    /// a divergence reason (particle, cause).
    fn advance(&mut self, dt: f64) -> Result<(), String>;
    /// Whether steps march in time or iterate ([`Stepping`]).
    fn stepping(&self) -> Stepping {
        Stepping::March
    }
    /// Simulated time (s) and steps taken so far: where a run that is not a [`Resume`] starts,
    /// so that a scheme can be driven onward in stages (0 and 0 for a scheme just built).
    fn clock(&self) -> (f64, u64) {
        (0.0, 0)
    }
    /// Called once when the loop has ended, before the final snapshot: a scheme brings what it
    /// derives lazily up to date (the steady heat solve recomputes its rates exactly) and
    /// returns the final state's residual 0 when that changed it.
    fn finish(&mut self) -> Option<f64> {
        None
    }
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
    /// Δt below this fraction of the first step's Δt is a collapse (diverged). Default 10⁻³:
    /// a WCSPH step is bounded by h/c₀ from above and shrinks only with the fastest particle
    /// or force, so a thousandfold drop is a blow-up, not a flow.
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
            dt_collapse_fraction: 1e-3,
        }
    }
}

/// Relative slack when comparing times to output/end times, so rounding never adds a sliver step.
const TIME_EPS: f64 = 1e-12;

impl Control {
    /// Run to `t_end` (s) with the other rules at their defaults.
    pub fn until(t_end: f64) -> Self {
        Self {
            t_end: Some(t_end),
            ..Self::default()
        }
    }

    /// Take `steps` steps (or iterations) with the other rules at their defaults.
    pub fn steps(steps: u64) -> Self {
        Self {
            max_steps: steps,
            ..Self::default()
        }
    }
}

/// [`run`] with no observer, no cancellation and an anonymous [`RunInfo`]: how tests, examples
/// and benchmarks drive a scheme onward from its [`Scheme::clock`] (call it again with a later
/// `t_end` to continue). Returns how the run ended.
pub fn run_quiet<S: Scheme>(scheme: &mut S, ctl: &Control) -> Termination {
    run_observed(
        scheme,
        ctl,
        &mut super::observer::NoObserver,
        &CancelToken::new(),
    )
}

/// [`run_quiet`] with an observer and a cancellation token.
pub fn run_observed<S: Scheme>(
    scheme: &mut S,
    ctl: &Control,
    obs: &mut dyn Observer,
    cancel: &CancelToken,
) -> Termination {
    let info = RunInfo {
        case: String::new(),
        fluid_particles: 0,
        boundary_particles: 0,
        method: String::new(),
        t_end: ctl.t_end,
        max_steps: ctl.max_steps,
        residual_names: Vec::new(),
    };
    run(scheme, &info, ctl, obs, cancel).0
}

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
/// Without `from` the run starts at the scheme's [`Scheme::clock`], with the first output time
/// the first multiple of the snapshot interval after it.
///
/// Snapshots at output times are taken only when an observer wants them
/// ([`Observer::wants_snapshot`]); the first and the last are always delivered.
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
            let (time, step) = scheme.clock();
            snap = scheme.snapshot();
            snap.step = step;
            snap.time = time;
            obs.on_snapshot(&snap);
            RunnerState {
                time,
                step,
                next_out: ctl.snapshot_interval.map(|iv| first_output_after(time, iv)),
                first_dt: None,
                residual: f64::NAN,
                r0: None,
                last_snap_step: step,
            }
        }
    };
    let marching = scheme.stepping() == Stepping::March;
    // Time rules do not apply to iterations (their time never moves).
    let t_end = ctl.t_end.filter(|_| marching);
    let snapshot_interval = ctl.snapshot_interval.filter(|_| marching);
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
        if let Some(te) = t_end {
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
            let what = if marching { "step" } else { "iteration" };
            break end(
                Status::Completed,
                Some(format!(
                    "{what} budget of {} {what}s reached (residual {residual:.3e})",
                    ctl.max_steps
                )),
                step,
                t,
                residual,
            );
        }
        let (mut dt, mut limit) = scheme.stable_dt();
        let first = *first_dt.get_or_insert(dt);
        if marching && (!dt.is_finite() || dt <= 0.0 || dt < ctl.dt_collapse_fraction * first) {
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
        if let Some(te) = t_end {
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
        let by_steps =
            snapshot_interval.is_none() && ctl.snapshot_every > 0 && step % ctl.snapshot_every == 0;
        if let (true, Some(no), Some(iv)) = (hits_output, next_out, snapshot_interval) {
            next_out = Some(no + iv);
        }
        if (hits_output || by_steps) && obs.wants_snapshot() {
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
                    Some(if marching {
                        format!("residual {residual:.3e} below tolerance {tol:e}")
                    } else {
                        format!(
                            "residual {residual:.3e} below tolerance {tol:e} after {step} iterations"
                        )
                    }),
                    step,
                    t,
                    residual,
                );
            }
        }
        if let Some(te) = t_end {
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
    let mut term = term;
    if let Some(r) = scheme.finish() {
        term.residual = r;
    }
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

/// The first output time k·`interval` (k ≥ 1) after `time` (within the loop's time slack), s.
fn first_output_after(time: f64, interval: f64) -> f64 {
    let mut k = (time / interval).floor().max(0.0) + 1.0;
    while k > 1.0 && (k - 1.0) * interval > time * (1.0 + TIME_EPS) {
        k -= 1.0;
    }
    while k * interval <= time * (1.0 + TIME_EPS) {
        k += 1.0;
    }
    k * interval
}

/// Fraction done: time-bounded runs by time, steady runs by the log of the residual drop.
fn progress(t: f64, step: u64, residual: f64, r0: Option<f64>, ctl: &Control) -> f64 {
    let mut p = step as f64 / ctl.max_steps as f64;
    if let Some(te) = ctl.t_end.filter(|te| *te > 0.0 && te.is_finite()) {
        p = p.max(t / te);
    }
    if let (Some(tol), Some(r0)) = (ctl.steady_tolerance, r0) {
        if residual.is_finite() && residual > 0.0 && r0 > tol {
            p = p.max((r0 / residual).ln() / (r0 / tol).ln());
        }
    }
    p.clamp(0.0, 1.0)
}
