//! One case, one results folder: builds the scene a case describes, runs it with the caller's
//! observer plus the file writers, scores the final state against the case's reference solution
//! and writes the results contract:
//!
//! * `summary.json` — [`Summary`];
//! * `final.json` — the final particle state (`x`, `y`, `kind`, fields);
//! * `residuals.csv` — the residual history (step, time, dt, residuals…);
//! * `<case>.pvd` + `snapshots/<case>_NNNNN.vtu` — the VTK time series (ParaView, pyvista, meshio);
//! * `case.json` — the case as run (its SHA-256 is in the summary's [`Provenance`]).
//!
//! Used by the CLI and the service alike.

pub mod bench;
pub mod fluid;
pub mod heat;
pub mod provenance;
pub mod stress;
pub mod throughput;
pub mod validate;

use crate::cases::model::Physics;
use crate::cases::Case;
use crate::io::csv::CsvAppender;
use crate::io::vtk::{write_vtu, PvdAppender};
use crate::io::{json, IoError};
use crate::sph::observer::{CancelToken, Observer, Observers, RunInfo, StepReport, Termination};
use crate::sph::snapshot::Snapshot;
pub use provenance::Provenance;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a run could not produce results (the numerics' own failures are a [`Termination`]).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("writing results: {0}")]
    Io(#[from] IoError),
    #[error("building the scene: {0}")]
    Setup(String),
}

/// Particle counts, in the results contract's terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParticleCounts {
    /// Moving/inner particles of any physics.
    pub fluid: usize,
    /// Walls, ghosts and fixed particles.
    pub boundary: usize,
}

/// `summary.json` (results contract: other tools read these names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub case: String,
    /// `converged | completed | diverged | cancelled | failed`.
    pub status: String,
    pub reason: Option<String>,
    pub steps: u64,
    /// s.
    pub simulated_time: f64,
    pub wall_seconds: f64,
    pub particles: ParticleCounts,
    /// Final steady-state residual (dimensionless).
    pub residual: f64,
    /// Errors against the case's reference solution, in the units the name states.
    pub errors: BTreeMap<String, f64>,
    pub particle_steps_per_second: f64,
    /// How the case was solved.
    pub method: String,
    /// Corrections the solver made on the way, by name (e.g. `wall_guard_reflections`: fluid
    /// particles mirrored back inside Adami walls; `seed_wall_reflections`: the seed walls'
    /// reflections). Absent when there were none.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub events: BTreeMap<String, u64>,
    /// What computed this result, from which case, where and when. Always written; absent only
    /// in folders written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
}

/// What a case will cost, without running it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckReport {
    pub case: String,
    pub method: String,
    pub particles: ParticleCounts,
    /// First time step, s (0 for direct steady solves).
    pub dt: f64,
    /// The stability limit that sets it.
    pub dt_limit: String,
    /// Estimated steps (or solver iterations).
    pub estimated_steps: u64,
    /// Estimated particle-steps, the cost measure.
    pub estimated_particle_steps: f64,
    /// Estimated wall time on 2 cores, s (a rough figure from the measured throughput).
    pub estimated_seconds: f64,
    /// Every particle the scene holds: fluid (inner) plus boundary (walls, ghosts, fixed).
    pub particles_total: usize,
    /// Estimated peak resident memory of the run, bytes ([`memory_bytes`]).
    pub estimated_memory_bytes: u64,
    /// Estimated size of the results folder, bytes ([`output_bytes`]).
    pub estimated_output_bytes: u64,
}

/// What a case will cost, from its numbers alone: no particle is laid out, O(1) memory
/// ([`estimate`]). Particle counts are exact; memory and output are upper-bound estimates
/// (the step count is not known without the scene's Δt, so the case's `max_steps` bounds it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub particles: ParticleCounts,
    /// Fluid plus boundary particles.
    pub particles_total: u64,
    /// Estimated peak resident memory, bytes.
    pub estimated_memory_bytes: u64,
    /// Estimated size of the results folder at most, bytes.
    pub estimated_output_bytes: u64,
}

/// Limits a run must stay within; a run that would pass one stops at its next step with status
/// `failed` and a reason naming the limit. `Default`: no limits.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Budget {
    /// Bytes the results folder may take (the snapshot that would cross it is not written;
    /// `final.json` and `summary.json` are always written on top, see [`run_case`]).
    pub max_output_bytes: Option<u64>,
    /// Steps (or solver iterations) the run may take.
    pub max_steps: Option<u64>,
    /// Wall time the run may take, s.
    pub max_wall_seconds: Option<f64>,
}

/// Where the results go, and the limits the run must respect.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub budget: Budget,
}

impl RunOptions {
    /// Results in `out_dir`, no budget.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            budget: Budget::default(),
        }
    }
}

/// The scheme a case runs, for the cost model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scheme {
    /// Steady heat, conjugate gradient on the assembled operator.
    HeatDirect,
    /// Heat, explicit Euler.
    HeatMarch,
    /// WCSPH fluid.
    Fluid,
}

impl Scheme {
    /// Peak resident bytes per particle (fluid + boundary) and the fixed part: the line through
    /// two sizes of each scheme, measured (2026-12-16, 2 threads) as "Maximum resident set size"
    /// of `/usr/bin/time -v tait run CASE.json --out DIR --threads 2`, the cases being the shipped
    /// ones at another `resolution.nx` with `run.max_steps` = 20 (snapshots at start and end):
    ///
    /// | scheme        | case, nx             | particles | max RSS   | → per particle, fixed |
    /// |---------------|----------------------|-----------|-----------|-----------------------|
    /// | heat, direct  | `heat_plate` 200/400 | 42 436 / 164 836 | 40 548 / 135 628 KiB | 795 B, 7.8 MB |
    /// | heat, march   | same, `"march"`      | 42 436 / 164 836 | 40 836 / 135 844 KiB | 795 B, 8.1 MB |
    /// | fluid (WCSPH) | `lid_driven_cavity` 100/200 | 11 236 / 42 436 | 31 392 / 90 052 KiB | 1 925 B, 10.5 MB |
    ///
    /// The figures below round these up (a longer run adds nothing per particle: the arrays are
    /// allocated before the first step, `tests/no_alloc.rs`).
    fn memory(self) -> (u64, u64) {
        match self {
            Scheme::HeatDirect => MEM_HEAT_DIRECT,
            Scheme::HeatMarch => MEM_HEAT_MARCH,
            Scheme::Fluid => MEM_FLUID,
        }
    }

    /// (scalar fields in a snapshot, whether it carries a velocity vector, residual columns).
    fn output_shape(self) -> (u64, bool, u64) {
        match self {
            Scheme::HeatDirect | Scheme::HeatMarch => (1, false, 4),
            Scheme::Fluid => (4, true, 3 + crate::sph::fluid::RESIDUAL_NAMES.len() as u64),
        }
    }
}

/// (bytes per particle, fixed bytes) of peak resident memory; see [`Scheme::memory`].
const MEM_HEAT_DIRECT: (u64, u64) = (800, 8_000_000);
const MEM_HEAT_MARCH: (u64, u64) = (800, 8_500_000);
const MEM_FLUID: (u64, u64) = (1950, 11_000_000);

/// Estimated peak resident memory of a run of `particles` (fluid + boundary), bytes.
pub(crate) fn memory_bytes(scheme: Scheme, particles: u64) -> u64 {
    let (per, fixed) = scheme.memory();
    particles.saturating_mul(per).saturating_add(fixed)
}

/// Average text length of a number in `final.json` and `residuals.csv`, bytes including the
/// separator (shortest round-trip form, ≤ 24 characters). Measured on the runs above: final.json
/// 32.9 bytes per heat particle (x, y, kind, T: ≈ 10 per number early on, longer once T is
/// developed) and 111 per fluid particle (≈ 18 per number); residuals.csv ≈ 14.5 per number.
const NUMBER_BYTES: u64 = 14;

/// Estimated size of a results folder, bytes: `snapshots` VTU files of `particles` each (exact
/// base64 sizes of the arrays [`crate::io::vtk::write_vtu`] writes, plus 2 KiB of XML: 70.7
/// bytes per heat particle, 134.8 per fluid particle, as measured on the runs of
/// [`Scheme::memory`]: 3 000 020 bytes for 42 436 heat particles), one
/// `final.json` (x, y, kind and the fields as text), `rows` residual rows, and 4 KiB for
/// `case.json`, `summary.json` and the `.pvd`'s fixed part (plus 100 bytes per entry).
pub(crate) fn output_bytes(
    scheme: Scheme,
    vtk: bool,
    particles: u64,
    snapshots: u64,
    rows: u64,
) -> u64 {
    let (fields, velocity, cols) = scheme.output_shape();
    let b64 = |bytes_per: u64| 4 * (8 + particles.saturating_mul(bytes_per)).div_ceil(3) + 120;
    let vtu = 2048
        + fields * b64(8)
        + b64(4)
        + if velocity { b64(24) } else { 0 }
        + b64(24)
        + 2 * b64(8)
        + b64(1);
    let snaps = if vtk {
        snapshots.saturating_mul(vtu + 100)
    } else {
        0
    };
    let final_json = particles.saturating_mul((2 + fields) * NUMBER_BYTES + 2) + 256;
    let residuals = rows.saturating_mul(cols * NUMBER_BYTES);
    snaps
        .saturating_add(final_json)
        .saturating_add(residuals)
        .saturating_add(4096)
}

/// Snapshots and residual rows a run of `steps` steps writes under the case's output rules
/// (the runner's: one at t = 0, one per interval or per `snapshot_every` steps, one at the end).
pub(crate) fn output_counts(case: &Case, steps: u64, direct: bool) -> (u64, u64) {
    let o = &case.output;
    let rows = steps / o.residual_every.max(1);
    if direct {
        return (2, rows);
    }
    let periodic = match (o.snapshot_interval, case.run.t_end) {
        (Some(iv), Some(te)) if iv > 0.0 && te.is_finite() => {
            let n = (te / iv).ceil();
            if n.is_finite() && n < steps as f64 {
                n as u64
            } else {
                steps
            }
        }
        (Some(_), _) => steps,
        (None, _) if o.snapshot_every > 0 => steps / o.snapshot_every,
        (None, _) => 0,
    };
    (periodic.saturating_add(2), rows)
}

/// The cheap estimate: particle counts from the geometry and the wall layers, memory and
/// output bytes, without laying out a single particle (so a service can refuse a 10⁷-particle
/// case before allocating anything). The counts equal the built scene's (the test
/// `estimate_counts_equal_the_built_scenes` checks every shipped case).
pub fn estimate(case: &Case) -> Estimate {
    let (particles, scheme, steps) = match &case.physics {
        Physics::Heat(spec) => {
            let direct = case.run.stop == crate::cases::model::StopRule::Steady
                && case.run.steady_solver == crate::cases::model::SteadySolver::Direct;
            let scheme = if direct {
                Scheme::HeatDirect
            } else {
                Scheme::HeatMarch
            };
            let steps = if direct {
                let across = case.domain.length_scale() / crate::cases::build::spacing(case);
                heat::cg_iterations(across, case.run.steady_tolerance).min(case.run.max_steps)
            } else {
                case.run.max_steps
            };
            (heat::count_particles(case, spec), scheme, steps)
        }
        Physics::Fluid(spec) => (
            fluid::count_particles(case, spec),
            Scheme::Fluid,
            case.run.max_steps,
        ),
    };
    let total = (particles.fluid as u64).saturating_add(particles.boundary as u64);
    let (snaps, rows) = output_counts(case, steps, scheme == Scheme::HeatDirect);
    Estimate {
        particles,
        particles_total: total,
        estimated_memory_bytes: memory_bytes(scheme, total),
        estimated_output_bytes: output_bytes(scheme, case.output.vtk, total, snaps, rows),
    }
}

/// Builds the scene without running it and estimates the cost.
pub fn check(case: &Case) -> Result<CheckReport, RunError> {
    match &case.physics {
        Physics::Heat(spec) => heat::check(case, spec),
        Physics::Fluid(spec) => fluid::check(case, spec),
    }
}

/// Scores a final state against the case's steady reference (heat plate series, Ghia's cavity
/// tables), with the same code a run uses: for comparing peers' outputs like for like.
pub fn score_steady(case: &Case, snap: &Snapshot) -> Result<BTreeMap<String, f64>, RunError> {
    let dx = crate::cases::build::spacing(case);
    match &case.physics {
        Physics::Heat(spec) => Ok(crate::cases::reference::heat_plate::score(
            case, spec, snap, true, dx,
        )),
        Physics::Fluid(spec) => match spec.reference.ghia() {
            Some(re) => {
                let d = case.domain;
                Ok(crate::cases::reference::ghia1982::score(
                    snap,
                    d.min,
                    d.width(),
                    spec.reference_velocity,
                    dx,
                    re,
                )
                .0)
            }
            None => Err(RunError::Setup(format!(
                "no steady reference to score against ({:?})",
                spec.reference
            ))),
        },
    }
}

/// Scores a peer's states with Tait's code: a transient reference takes the max over all
/// `states`, each at its own time, as a run does over its snapshots (Taylor–Green's peak-speed
/// decay; the dam break's front against Martin & Moyce, [`fluid::dam_break_score`]); a steady
/// reference scores the one final state ([`score_steady`]).
pub fn score_states(case: &Case, states: &[Snapshot]) -> Result<BTreeMap<String, f64>, RunError> {
    use crate::cases::fluid::FluidReference;
    match &case.physics {
        Physics::Fluid(spec) if spec.reference == FluidReference::TaylorGreen => {
            let (u, nu, l) = (spec.reference_velocity, spec.viscosity, case.domain.width());
            let mut worst: Option<f64> = None;
            for s in states {
                let e = fluid::taylor_green_error(s, u, nu, l).ok_or_else(|| {
                    RunError::Setup(format!("state at t = {} has no vx/vy fields", s.time))
                })?;
                worst = Some(worst.map_or(e, |w: f64| w.max(e)));
            }
            let worst = worst.ok_or_else(|| RunError::Setup("no states to score".to_owned()))?;
            Ok(BTreeMap::from([("peak_speed_decay_rel".to_owned(), worst)]))
        }
        Physics::Fluid(spec) if spec.reference == FluidReference::MartinMoyce => {
            if states.is_empty() {
                return Err(RunError::Setup("no states to score".to_owned()));
            }
            Ok(fluid::dam_break_score(
                &fluid::FrontScale::of(case, spec),
                states,
            ))
        }
        _ => match states {
            [one] => score_steady(case, one),
            _ => Err(RunError::Setup(format!(
                "a steady reference scores one final state, got {} files",
                states.len()
            ))),
        },
    }
}

/// The runner's stop and output rules, as the case states them.
pub(crate) fn control(case: &Case) -> crate::sph::runner::Control {
    let steady = case.run.stop == crate::cases::model::StopRule::Steady;
    crate::sph::runner::Control {
        t_end: case.run.t_end,
        steady_tolerance: steady.then_some(case.run.steady_tolerance),
        max_steps: case.run.max_steps,
        snapshot_interval: case.output.snapshot_interval,
        snapshot_every: case.output.snapshot_every,
        residual_every: case.output.residual_every,
        ..crate::sph::runner::Control::default()
    }
}

/// The facts a run announces to its observers before the first step.
pub(crate) fn run_info(
    case: &Case,
    particles: ParticleCounts,
    method: &str,
    residual_names: Vec<String>,
) -> RunInfo {
    RunInfo {
        case: case.name.clone(),
        fluid_particles: particles.fluid,
        boundary_particles: particles.boundary,
        method: method.to_owned(),
        t_end: case.run.t_end,
        max_steps: case.run.max_steps,
        residual_names,
    }
}

/// The outcome of a scheme's run, handed back to [`run_case`] for scoring and writing.
pub struct Outcome {
    pub termination: Termination,
    pub last: Snapshot,
    pub particles: ParticleCounts,
    pub method: String,
    pub errors: BTreeMap<String, f64>,
    /// See [`Summary::events`].
    pub events: BTreeMap<String, u64>,
}

/// Runs `f` on a worker thread of the current rayon pool (the global one outside any
/// `install`), blocking until it returns; on a worker already, runs it in place.
///
/// A solver step makes a dozen parallel passes. Issued from a thread outside the pool, each
/// pass is handed to the pool and waited for through a lock and a wake-up (rayon's cold path,
/// microseconds each); from a worker, a pass runs inline on one thread and by work stealing on
/// several. Measured on the 50×50 cavity to t = 0.5 with one thread: see docs/benchmarks.md.
///
/// For a process running one job at a time (the CLI). Not for concurrent jobs sharing a pool:
/// a worker waiting inside one job's pass may steal another job's whole run and finish it
/// first, stalling the first job for as long (rayon's nested-blocking hazard); the service runs
/// each job on a blocking thread instead.
pub fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        f()
    } else {
        rayon::scope(|_| f())
    }
}

/// Runs `case`, writing the results folder; `observer` sees everything the files see.
///
/// With a [`Budget`], the file writer checks it after every step and fails the run (through a
/// child of `cancel`, so the caller's token is left alone) when a limit is passed: the run stops
/// at its next step with status `failed` and a reason naming the limit, and the folder stays a
/// valid result of the steps done — every snapshot written is complete and listed in the `.pvd`,
/// `residuals.csv` holds whole rows up to the stop, `final.json` is the state at the stop and
/// `summary.json` says why it stopped. The output budget covers everything the run writes as it
/// goes (`case.json`, `residuals.csv`, snapshots, `.pvd`); `final.json` and `summary.json` come
/// on top of it (together about one more snapshot), written even when the budget is spent.
pub fn run_case(
    case: &Case,
    opts: &RunOptions,
    observer: &mut dyn Observer,
    cancel: &CancelToken,
) -> Result<Summary, RunError> {
    let dir = &opts.out_dir;
    std::fs::create_dir_all(dir).map_err(|source| IoError::CreateDir {
        path: dir.clone(),
        source,
    })?;
    let case_json = dir.join("case.json");
    json::write_json(&case_json, case)?;
    // The digest is of the bytes on disk, so `sha256sum case.json` reproduces it.
    let case_bytes = std::fs::read(&case_json).map_err(|source| IoError::Read {
        path: case_json.clone(),
        source,
    })?;
    let mut provenance = Provenance::start(&case_bytes);
    let token = cancel.child();
    let mut files = FileObserver::new(dir, &case.name, case.output.vtk, opts.budget, &token);
    files.written += file_len(&case_json);
    let started = Instant::now();
    let outcome = {
        let mut fan = Observers::new();
        fan.push(&mut files).push(observer);
        match &case.physics {
            Physics::Heat(spec) => heat::run(case, spec, dir, &mut fan, &token),
            Physics::Fluid(spec) => fluid::run(case, spec, dir, &mut fan, &token),
        }
    };
    let wall = started.elapsed().as_secs_f64();
    files.finish()?;
    let outcome = outcome?;
    json::write_final_json(&dir.join("final.json"), &outcome.last)?;
    let t = &outcome.termination;
    let summary = Summary {
        case: case.name.clone(),
        status: t.status.as_str().to_owned(),
        reason: t.reason.clone(),
        steps: t.steps,
        simulated_time: t.time,
        wall_seconds: wall,
        particles: outcome.particles,
        residual: if t.residual.is_finite() {
            t.residual
        } else {
            f64::NAN
        },
        errors: outcome.errors,
        particle_steps_per_second: if wall > 0.0 {
            outcome.particles.fluid as f64 * t.steps as f64 / wall
        } else {
            0.0
        },
        method: outcome.method,
        events: outcome.events,
        provenance: {
            provenance.finish();
            Some(provenance)
        },
    };
    json::write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

/// Size of a file, bytes (0 if it cannot be read: the budget then undercounts, never fails).
fn file_len(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

/// `bytes` in MB (10⁶ bytes) with at most one decimal: "10 MB", "10.2 MB".
fn mb(bytes: u64) -> String {
    let v = (bytes as f64 / 1e5).round() / 10.0;
    format!("{v} MB")
}

/// The `.pvd` timestep of a snapshot at simulated `time` and `step`, after an entry at
/// `last` = (timestep, step): strictly increasing, so ParaView's time slider tells every state
/// apart. A marched run's snapshots are listed at their simulated time. A state at no later time
/// than the last entry — a direct steady solve, which does not march, reports its initial and
/// converged states both at t = 0 — is listed at the last entry's timestep plus the steps (solver
/// iterations) since it: the heat plate's converged state sits at its iteration count. The same
/// step again is the same state: `None`, not written twice. (Each `.vtu` keeps the physical time
/// in its `TimeValue`.)
fn pvd_timestep(last: Option<(f64, u64)>, time: f64, step: u64) -> Option<f64> {
    match last {
        None => Some(time),
        Some((_, s)) if step <= s => None,
        Some((t, _)) if time > t => Some(time),
        Some((t, s)) => Some(t + (step - s) as f64),
    }
}

/// Writes snapshots (VTK + `.pvd`) and the residual history as the run goes, counting the
/// bytes, and enforces the run's [`Budget`]. The first write error is kept and reported at the
/// end (the solver is never interrupted by a full disk).
struct FileObserver {
    dir: PathBuf,
    name: String,
    vtk: bool,
    pvd: Option<PvdAppender>,
    residuals: Option<CsvAppender>,
    names: Vec<String>,
    error: Option<IoError>,
    count: usize,
    /// Bytes written so far.
    written: u64,
    /// Size of the last snapshot file, bytes: what the next one is expected to take.
    last_snapshot: u64,
    /// `.pvd` timestep and step of the last entry ([`pvd_timestep`]).
    last_entry: Option<(f64, u64)>,
    budget: Budget,
    started: Instant,
    token: CancelToken,
    /// A budget ran out: nothing more is written.
    spent: bool,
}

impl FileObserver {
    fn new(dir: &Path, name: &str, vtk: bool, budget: Budget, token: &CancelToken) -> Self {
        Self {
            dir: dir.to_owned(),
            name: name.to_owned(),
            vtk,
            pvd: None,
            residuals: None,
            names: Vec::new(),
            error: None,
            count: 0,
            written: 0,
            last_snapshot: 0,
            last_entry: None,
            budget,
            started: Instant::now(),
            token: token.clone(),
            spent: false,
        }
    }

    fn keep<T>(&mut self, r: Result<T, IoError>) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                if self.error.is_none() {
                    self.error = Some(e);
                }
                None
            }
        }
    }

    /// Stops the run for `why`; the files so far are complete.
    fn fail(&mut self, why: String) {
        if !self.spent {
            self.spent = true;
            self.token
                .fail(format!("{why}; the results written so far are complete"));
        }
    }

    /// Checks the budget after step `step` (or before a write of `next` more bytes).
    fn check(&mut self, step: u64, next: u64) {
        if self.spent {
            return;
        }
        let b = self.budget;
        if let Some(limit) = b.max_output_bytes {
            if self.written.saturating_add(next) > limit {
                let what = if next > 0 {
                    format!(
                        "{} written, the next snapshot would add {}",
                        mb(self.written),
                        mb(next)
                    )
                } else {
                    format!("{} written", mb(self.written))
                };
                return self.fail(format!(
                    "output budget exceeded: {what}, limit {}",
                    mb(limit)
                ));
            }
        }
        if let Some(limit) = b.max_steps {
            if step >= limit {
                return self.fail(format!("step budget exceeded: limit {limit} steps"));
            }
        }
        if let (Some(limit), true) = (b.max_wall_seconds, step > 0) {
            let wall = self.started.elapsed().as_secs_f64();
            if wall > limit {
                self.fail(format!(
                    "wall-time budget exceeded: {wall:.1} s, limit {limit} s"
                ));
            }
        }
    }

    fn finish(mut self) -> Result<(), IoError> {
        if let Some(mut r) = self.residuals.take() {
            let res = r.flush();
            self.keep(res);
        }
        match self.error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Observer for FileObserver {
    fn on_start(&mut self, info: &RunInfo) {
        self.names = info.residual_names.clone();
        let mut header: Vec<&str> = vec!["step", "time", "dt"];
        header.extend(self.names.iter().map(|s| s.as_str()));
        let r = CsvAppender::create(&self.dir.join("residuals.csv"), &header);
        self.residuals = self.keep(r);
        if let Some(csv) = &self.residuals {
            self.written += csv.bytes_written();
        }
        if self.vtk {
            let r = PvdAppender::create(&self.dir.join(format!("{}.pvd", self.name)));
            self.pvd = self.keep(r);
            if let Some(p) = &self.pvd {
                self.written += p.file_len();
            }
        }
        self.check(0, 0);
    }

    fn on_step(&mut self, report: &StepReport) {
        if report.record && !self.spent {
            if let Some(mut csv) = self.residuals.take() {
                let mut row = vec![report.step as f64, report.time, report.dt];
                row.extend_from_slice(report.residuals);
                let r = csv.append(&row);
                if let Some(n) = self.keep(r) {
                    self.written += n;
                }
                self.residuals = Some(csv);
            }
        }
        self.check(report.step, 0);
    }

    fn wants_snapshot(&self) -> bool {
        self.vtk
    }

    fn on_snapshot(&mut self, snap: &Snapshot) {
        if let Some(mut csv) = self.residuals.take() {
            let r = csv.flush();
            self.keep(r);
            self.residuals = Some(csv);
        }
        if !self.vtk || self.spent {
            return;
        }
        let Some(timestep) = pvd_timestep(self.last_entry, snap.time, snap.step) else {
            return;
        };
        // The snapshot that would cross the output budget is not written.
        self.check(snap.step, self.last_snapshot);
        if self.spent {
            return;
        }
        let file = format!("snapshots/{}_{:05}.vtu", self.name, self.count);
        let path = self.dir.join(&file);
        let r = write_vtu(&path, snap);
        if self.keep(r).is_some() {
            self.count += 1;
            self.last_snapshot = file_len(&path);
            self.written += self.last_snapshot;
            self.last_entry = Some((timestep, snap.step));
            if let Some(mut pvd) = self.pvd.take() {
                let r = pvd.append(timestep, &file);
                if let Some(n) = self.keep(r) {
                    self.written += n;
                }
                self.pvd = Some(pvd);
            }
        }
        self.check(snap.step, 0);
    }
}

#[cfg(test)]
mod tests {
    use super::pvd_timestep;

    #[test]
    fn pvd_timesteps_increase_strictly_and_a_repeated_step_is_not_listed() {
        // Marched: simulated times.
        assert_eq!(pvd_timestep(None, 0.0, 0), Some(0.0));
        assert_eq!(pvd_timestep(Some((0.0, 0)), 0.5, 100), Some(0.5));
        // A direct steady solve: both states at t = 0; the converged one at its iterations.
        assert_eq!(pvd_timestep(Some((0.0, 0)), 0.0, 37), Some(37.0));
        // The same step again (a final snapshot that repeats the last periodic one).
        assert_eq!(pvd_timestep(Some((0.5, 100)), 0.5, 100), None);
    }
}
