//! One case, one results folder: builds the scene a case describes, runs it with the caller's
//! observer plus the file writers, scores the final state against the case's reference solution
//! and writes the results contract:
//!
//! * `summary.json` — [`Summary`];
//! * `final.json` — the final particle state (`x`, `y`, `kind`, fields);
//! * `residuals.csv` — the residual history (step, time, dt, residuals…);
//! * `<case>.pvd` + `snapshots/<case>_NNNNN.vtu` — the VTK time series (ParaView, pyvista, meshio);
//! * `case.json` — the case as run.
//!
//! Used by the CLI and the service alike.

pub mod bench;
pub mod fluid;
pub mod heat;
pub mod stress;
pub mod throughput;
pub mod validate;

use crate::cases::model::Physics;
use crate::cases::Case;
use crate::io::csv::CsvAppender;
use crate::io::vtk::{write_vtu, PvdCollection};
use crate::io::{json, IoError};
use crate::sph::observer::{CancelToken, Observer, Observers, RunInfo, StepReport, Termination};
use crate::sph::snapshot::Snapshot;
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
}

/// Where the results go.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out_dir: PathBuf,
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
    json::write_json(&dir.join("case.json"), case)?;
    let mut files = FileObserver::new(dir, &case.name, case.output.vtk);
    let started = Instant::now();
    let outcome = {
        let mut fan = Observers::new();
        fan.push(&mut files).push(observer);
        match &case.physics {
            Physics::Heat(spec) => heat::run(case, spec, dir, &mut fan, cancel),
            Physics::Fluid(spec) => fluid::run(case, spec, dir, &mut fan, cancel),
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
    };
    json::write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

/// Writes snapshots (VTK + `.pvd`) and the residual history as the run goes. The first write
/// error is kept and reported at the end (the solver is never interrupted by a full disk).
struct FileObserver {
    dir: PathBuf,
    name: String,
    vtk: bool,
    pvd: PvdCollection,
    residuals: Option<CsvAppender>,
    names: Vec<String>,
    error: Option<IoError>,
    count: usize,
}

impl FileObserver {
    fn new(dir: &Path, name: &str, vtk: bool) -> Self {
        Self {
            dir: dir.to_owned(),
            name: name.to_owned(),
            vtk,
            pvd: PvdCollection::new(),
            residuals: None,
            names: Vec::new(),
            error: None,
            count: 0,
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
    }

    fn on_step(&mut self, report: &StepReport) {
        if !report.record {
            return;
        }
        if let Some(mut csv) = self.residuals.take() {
            let mut row = vec![report.step as f64, report.time, report.dt];
            row.extend_from_slice(report.residuals);
            let r = csv.append(&row);
            self.keep(r);
            self.residuals = Some(csv);
        }
    }

    fn wants_snapshot(&self) -> bool {
        self.vtk
    }

    fn on_snapshot(&mut self, snap: &Snapshot) {
        if !self.vtk {
            return;
        }
        let file = format!("snapshots/{}_{:05}.vtu", self.name, self.count);
        self.count += 1;
        let r = write_vtu(&self.dir.join(&file), snap);
        if self.keep(r).is_some() {
            self.pvd.push(snap.time, file);
            let r = self.pvd.write(&self.dir.join(format!("{}.pvd", self.name)));
            self.keep(r);
        }
    }
}
