//! One case, one results folder: builds the scene a case describes, runs it with the caller's
//! observer plus the file writers, scores the final state against the case's reference solution
//! and writes the results contract:
//!
//! * `summary.json` — [`Summary`];
//! * `final.json` — the final particle state (`x`, `y`, `kind`, fields);
//! * `residuals.csv` — the residual history (step, time, dt, residuals…);
//! * `<case>.pvd` + `snapshots/<case>_NNNNN.vtu` — the VTK time series of the fluid (ParaView,
//!   pyvista, meshio), `<case>_boundary.pvd` + `snapshots/<case>_boundary_NNNNN.vtu` that of the
//!   walls and ghosts;
//! * `case.json` — the case as run (its SHA-256 is in the summary's [`Provenance`]).
//!
//! Used by the CLI and the service alike.

pub mod bench;
pub mod checkpoint;
pub mod events;
pub mod fluid;
pub mod heat;
pub mod live;
pub mod provenance;
pub mod stress;
pub mod suite;
pub mod throughput;
pub mod validate;

use crate::cases::model::Physics;
use crate::cases::Case;
use crate::io::csv::CsvAppender;
use crate::io::vtk::{write_vtu, PvdAppender};
use crate::io::{json, IoError};
use crate::sph::checkpoint::{Checkpoint, Moment};
use crate::sph::observer::{
    CancelToken, Observer, Observers, Resumed, RunInfo, StepReport, Termination,
};
use crate::sph::snapshot::{ParticleKind, Snapshot};
pub use checkpoint::Start;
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

/// How a run ended, as `summary.json` says it (`"converged"`, …; results contract) and as the
/// job store maps it: the runner's [`crate::sph::observer::Status`] plus `stopped`, a run ended
/// early on request whose results are kept ([`CancelToken::stop_and_keep`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// The steady-state residual fell below the case's tolerance.
    Converged,
    /// The run reached its end time or step budget.
    Completed,
    /// Ended early on request, results and checkpoint kept.
    Stopped,
    /// The state became unphysical (NaN, escape, density blow-up, Δt collapse).
    Diverged,
    /// Cancelled (dismissed, interrupted, shut down): not a result.
    Cancelled,
    /// Could not go on (a budget, a setup error).
    Failed,
}

impl RunStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Converged => "converged",
            RunStatus::Completed => "completed",
            RunStatus::Stopped => STOPPED,
            RunStatus::Diverged => "diverged",
            RunStatus::Cancelled => "cancelled",
            RunStatus::Failed => "failed",
        }
    }

    /// Ran to its end by its own stop rule (converged or completed).
    pub fn ran_to_end(self) -> bool {
        matches!(self, RunStatus::Converged | RunStatus::Completed)
    }

    /// A result to keep: ran to its end, or stopped on request.
    pub fn is_result(self) -> bool {
        self.ran_to_end() || self == RunStatus::Stopped
    }
}

impl From<crate::sph::observer::Status> for RunStatus {
    fn from(s: crate::sph::observer::Status) -> Self {
        use crate::sph::observer::Status as S;
        match s {
            S::Converged => RunStatus::Converged,
            S::Completed => RunStatus::Completed,
            S::Diverged => RunStatus::Diverged,
            S::Cancelled => RunStatus::Cancelled,
            S::Failed => RunStatus::Failed,
        }
    }
}

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq<&str> for RunStatus {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<RunStatus> for &str {
    fn eq(&self, other: &RunStatus) -> bool {
        *self == other.as_str()
    }
}

/// `summary.json` (results contract: other tools read these names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub case: String,
    /// `converged | completed | stopped | diverged | cancelled | failed` (`stopped`: ended early
    /// on request, results kept; see [`STOPPED`]).
    pub status: RunStatus,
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
    /// Checkpoints this session of the run wrote (a resumed run counts its own); absent when
    /// checkpoints were off. Depends on wall time, unlike everything above but `wall_seconds`,
    /// `particle_steps_per_second` and `provenance`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoints_written: Option<u64>,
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

/// Where the results go, the limits the run must respect, and where it starts from.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub budget: Budget,
    pub start: Start,
}

impl RunOptions {
    /// Results in `out_dir`, no budget, a fresh start.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            budget: Budget::default(),
            start: Start::Fresh,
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
    /// WCSPH fluid in 3D (more neighbours and pair records per particle).
    Fluid3,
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
    /// | fluid (WCSPH) | `lid_driven_cavity` 100/200 | 11 236 / 42 436 | 32 152 / 67 432 KiB | 1 158 B, 19.9 MB |
    /// | fluid, 3D     | `beltrami` 24/40     | 13 824 / 64 000 | 40 748 / 125 384 KiB | 1 727 B, 17.9 MB |
    /// | fluid, 3D     | `hydrostatic_tank_3d` 24/40 | 24 300 / 90 988 | 50 744 / 160 016 KiB | 1 678 B, 11.2 MB |
    ///
    /// (Fluid rows measured 2026-12-22, after the neighbour lists were stored once: the half
    /// lists of ~70 neighbours a fluid particle dominate.) The figures below round these up. A
    /// whole run can peak above its first steps (what grows is not yet traced): the 3D dam
    /// break, 309 371 particles, peaked at 430 MB after 2 steps and 515 MB (503 344 KiB,
    /// 1 666 B a particle) over its 234, under the 3D figure's 608 MB.
    fn memory(self) -> (u64, u64) {
        match self {
            Scheme::HeatDirect => MEM_HEAT_DIRECT,
            Scheme::HeatMarch => MEM_HEAT_MARCH,
            Scheme::Fluid => MEM_FLUID,
            Scheme::Fluid3 => MEM_FLUID_3D,
        }
    }

    /// Estimated wall time on the 2-core reference machine, s, of `inner` particle-steps of
    /// the stepped particles (fluid; heat: the inner particles, its boundary is not stepped)
    /// and `wall` particle-steps of wall particles: `check`'s figure, and Slurm's time limit
    /// (3× it). The rates, particle-steps/s, measured on 2 threads:
    ///
    /// | scheme   | inner  | walls  | measured as |
    /// |----------|--------|--------|-------------|
    /// | heat     | 4·10⁷  | –      | the explicit conduction step (one sparse mat-vec); also charged per CG iteration (not measured separately) |
    /// | fluid 2D | 1·10⁶  | 1·10⁶  | the 50×50 cavity: 3 844 particles (walls included) × 22 000 steps in 85 s |
    /// | fluid 3D | 3.5·10⁵ | 1.6·10⁶ | `beltrami` 32³, no walls: 2.88·10⁷ in 79 s (3.6·10⁵/s); then walls from `hydrostatic_tank_3d` 20³ (8 000 + 7 548 × 7 092 steps in 190 s: 1.65·10⁶/s) and `dam_break_column_3d` (1 600 + 11 568 × 1 907 in 21 s: 1.76·10⁶/s) |
    ///
    /// Counting 3D walls at the fluid's rate put the 3D dam break (`bench_dam_break_3d`, 58 %
    /// walls with the four layers it had then) at 2.3× its measured time; with their own rate
    /// the estimate is ~1.25× it. In 2D the measured rate counts walls as fluid, as it was
    /// measured.
    pub(crate) fn seconds(self, inner: f64, wall: f64) -> f64 {
        let (inner_rate, wall_rate) = match self {
            Scheme::HeatDirect | Scheme::HeatMarch => (4e7, f64::INFINITY),
            Scheme::Fluid => (1.0e6, 1.0e6),
            Scheme::Fluid3 => (3.5e5, 1.6e6),
        };
        inner / inner_rate + wall / wall_rate
    }

    /// The fluid scheme of a domain with `dim` coordinates.
    pub(crate) fn fluid(dim: usize) -> Self {
        if dim == 3 {
            Scheme::Fluid3
        } else {
            Scheme::Fluid
        }
    }

    /// (scalar fields in a snapshot, whether it carries a velocity vector, residual columns).
    fn output_shape(self) -> (u64, bool, u64) {
        match self {
            Scheme::HeatDirect | Scheme::HeatMarch => (1, false, 4),
            Scheme::Fluid | Scheme::Fluid3 => {
                (4, true, 3 + crate::sph::fluid::RESIDUAL_NAMES.len() as u64)
            }
        }
    }
}

/// (bytes per particle, fixed bytes) of peak resident memory; see [`Scheme::memory`].
const MEM_HEAT_DIRECT: (u64, u64) = (800, 8_000_000);
const MEM_HEAT_MARCH: (u64, u64) = (800, 8_500_000);
const MEM_FLUID: (u64, u64) = (1250, 21_000_000);
const MEM_FLUID_3D: (u64, u64) = (1900, 20_000_000);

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
///
/// With checkpoints on (`output.checkpoint_interval`), three checkpoint files on top: the two
/// periodic ones kept while the run goes and the one being written (or, at the end, the end
/// state before the periodic ones are pruned). Measured with `tait run` on the 20² cavity
/// (676 particles): 146 216 bytes, 216 per particle (258 on the 100² Re = 1000 cavity); on the
/// marched heat plate, 7 111 bytes, 10.5 per particle (see docs/benchmarks.md, "Checkpoints").
pub(crate) fn output_bytes(
    scheme: Scheme,
    output: &crate::cases::model::OutputSpec,
    particles: u64,
    snapshots: u64,
    rows: u64,
) -> u64 {
    let vtk = output.vtk;
    let (fields, velocity, cols) = scheme.output_shape();
    let b64 = |bytes_per: u64| 4 * (8 + particles.saturating_mul(bytes_per)).div_ceil(3) + 120;
    // Two files per snapshot (the fluid and the boundary series), so two headers and two
    // base64 paddings; the arrays add up to the particles' once.
    let vtu = 2 * 2048
        + fields * b64(8)
        + b64(4)
        + if velocity { b64(24) } else { 0 }
        + b64(24)
        + 2 * b64(8)
        + b64(1);
    let snaps = if vtk {
        snapshots.saturating_mul(vtu + 200)
    } else {
        0
    };
    let final_json = particles.saturating_mul((2 + fields) * NUMBER_BYTES + 2) + 256;
    let residuals = rows.saturating_mul(cols * NUMBER_BYTES);
    let checkpoints = if output.checkpoint_interval.is_some() {
        3 * checkpoint_bytes(scheme, particles)
    } else {
        0
    };
    snaps
        .saturating_add(final_json)
        .saturating_add(residuals)
        .saturating_add(checkpoints)
        .saturating_add(4096)
}

/// Estimated size of one checkpoint file of `particles` particles, bytes: per particle 260
/// for a fluid (positions, velocities, density, the integrator's previous level, the wall
/// state: 216 measured on the 20² cavity, 258 on the 100² Re = 1000 cavity with
/// `tait bench checkpoint`), 380 for a 3D fluid (378–379 measured on `beltrami` at 24³ and 40³,
/// 315 on the walled 3D tank), 16 for the marched heat plate (10.5 measured), plus 2 KiB of
/// header, runner and observer state. The direct heat solve takes none.
pub(crate) fn checkpoint_bytes(scheme: Scheme, particles: u64) -> u64 {
    let per = match scheme {
        Scheme::HeatDirect => return 0,
        Scheme::HeatMarch => 16,
        Scheme::Fluid => 260,
        Scheme::Fluid3 => 380,
    };
    particles.saturating_mul(per).saturating_add(2048)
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
            Scheme::fluid(case.domain.dim()),
            case.run.max_steps,
        ),
    };
    let total = (particles.fluid as u64).saturating_add(particles.boundary as u64);
    let (snaps, rows) = output_counts(case, steps, scheme == Scheme::HeatDirect);
    Estimate {
        particles,
        particles_total: total,
        estimated_memory_bytes: memory_bytes(scheme, total),
        estimated_output_bytes: output_bytes(scheme, &case.output, total, snaps, rows),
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
    steady_score(case, snap).map(|(errors, _)| errors)
}

/// [`score_steady`]'s errors and the profile rows behind them (Ghia's centre lines; none for
/// the heat plate, whose errors are over all scored particles).
pub(crate) fn steady_score(
    case: &Case,
    snap: &Snapshot,
) -> Result<
    (
        BTreeMap<String, f64>,
        Vec<crate::cases::reference::ProfileRow>,
    ),
    RunError,
> {
    let dx = crate::cases::build::spacing(case);
    match &case.physics {
        Physics::Heat(spec) if case.domain.dim() == 3 => Ok((
            crate::cases::reference::heat_cube::score_steady(case, spec, snap),
            Vec::new(),
        )),
        Physics::Heat(spec) => Ok((
            crate::cases::reference::heat_plate::score(case, spec, snap, true, dx),
            Vec::new(),
        )),
        Physics::Fluid(spec) => match fluid::cavity_score(case, spec, snap) {
            Some(scored) => Ok(scored),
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
/// `summary.json` says why it stopped. The disk budget covers everything the run writes as it
/// goes (`case.json`, `residuals.csv`, snapshots, `.pvd`, checkpoints); `final.json` and
/// `summary.json` come on top of it (together about one more snapshot), written even when the
/// budget is spent.
///
/// [`RunOptions::start`] says whether the run starts afresh, resumes from the folder's newest
/// valid checkpoint, or continues another run's ([`checkpoint::Start`]). A resumed run's
/// `final.json` is bit-identical to the uninterrupted run's on the same thread count.
pub fn run_case(
    case: &Case,
    opts: &RunOptions,
    observer: &mut dyn Observer,
    cancel: &CancelToken,
) -> Result<Summary, RunError> {
    let dir = &opts.out_dir;
    let create = |dir: &PathBuf| {
        std::fs::create_dir_all(dir).map_err(|source| IoError::CreateDir {
            path: dir.clone(),
            source,
        })
    };
    create(dir)?;
    // Where the run starts from: a checkpoint record, its file, and for a continuation the
    // earlier run's name.
    let mut skipped = Vec::new();
    let (from, source) = match &opts.start {
        Start::Fresh => (None, None),
        Start::Resume => {
            // Temporary files of writers killed mid-write are never finished.
            let _ = crate::io::atomic::remove_stale_temps(dir);
            let found = checkpoint::load_latest(dir)?;
            skipped = found.skipped.iter().map(|(_, e)| e.to_string()).collect();
            let got = found.newest;
            if got.is_none() {
                // Nothing to resume: whatever an earlier attempt left goes, the run starts afresh.
                std::fs::remove_dir_all(dir).map_err(|source| IoError::Write {
                    path: dir.clone(),
                    source,
                })?;
                create(dir)?;
            }
            (got, None)
        }
        Start::Continue { checkpoint, source } => {
            let rec = checkpoint::load_file(checkpoint)?;
            (Some((rec, checkpoint.clone())), Some(source.clone()))
        }
    };
    let case_json = dir.join("case.json");
    json::write_json(&case_json, case)?;
    // The digest is of the bytes on disk, so `sha256sum case.json` reproduces it.
    let case_bytes = std::fs::read(&case_json).map_err(|source| IoError::Read {
        path: case_json.clone(),
        source,
    })?;
    let case_sha256 = provenance::sha256_hex(&case_bytes);
    let case_key = checkpoint::continuation_key(case);
    let mut provenance = Provenance::start(&case_bytes);
    if let Some((rec, path)) = &from {
        let at = rec.checkpoint.runner;
        if source.is_none() {
            if rec.case_sha256 != case_sha256 {
                return Err(RunError::Setup(format!(
                    "{} was written for another case (case.json SHA-256 {}, this one {case_sha256}); \
                     resume with the case it was started with",
                    path.display(),
                    rec.case_sha256
                )));
            }
            if let Ok(p) = serde_json::from_str::<Provenance>(&rec.provenance) {
                provenance = Provenance {
                    threads: provenance.threads,
                    ..p
                };
            }
            provenance.resumed.push(provenance::ResumePoint {
                step: at.step,
                time: at.time,
                at: Provenance::now(),
            });
        } else {
            if rec.case_key != case_key {
                return Err(RunError::Setup(format!(
                    "{} belongs to a case that differs from this one in more than the fields a \
                     continuation may change (name, description, run.stop, run.t_end, \
                     run.steady_tolerance, run.max_steps, and the output settings other than \
                     residual_every)",
                    path.display()
                )));
            }
            provenance.continued_from = Some(provenance::ContinuedFrom {
                source: source.clone().unwrap_or_default(),
                case_sha256: rec.case_sha256.clone(),
                step: at.step,
                time: at.time,
            });
        }
        let mut message = format!(
            "{} at step {}, t = {} s, from {}",
            if source.is_some() {
                "continued"
            } else {
                "resumed"
            },
            at.step,
            at.time,
            path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned()
            )
        );
        for s in &skipped {
            message.push_str(&format!("; skipped {s}"));
        }
        observer.on_resume(&Resumed {
            step: at.step,
            time: at.time,
            message,
            continuation: source.is_some(),
        });
    } else {
        for s in &skipped {
            observer.on_log(&format!("no checkpoint to resume from; skipped {s}"));
        }
    }
    let token = cancel.child();
    let mut files = FileObserver::new(dir, &case.name, case.output.vtk, opts.budget, &token);
    if let (Some((rec, _)), None) = (&from, &source) {
        let st = rec
            .checkpoint
            .observer(FILES_STATE)
            .and_then(|j| serde_json::from_str::<FilesState>(j).ok())
            .ok_or_else(|| RunError::Setup("the checkpoint has no file-writer state".to_owned()))?;
        files.resume_from(st)?;
    }
    // case.json is rewritten by a resume: counted once.
    if source.is_some() || from.is_none() {
        files.written += file_len(&case_json);
    }
    if let Some(iv) = case.output.checkpoint_interval {
        files.checkpoints = Some(CheckpointPlan {
            writer: checkpoint::Writer::start(dir, case.output.keep_checkpoints),
            interval: std::time::Duration::from_secs_f64(iv.clamp(0.0, 1e9)),
            case_sha256: case_sha256.clone(),
            case_key,
            provenance: serde_json::to_string(&provenance).unwrap_or_default(),
        });
    }
    let resume = from.map(|(rec, _)| (rec.checkpoint, source.is_some()));
    let outcome = {
        let mut fan = Observers::new();
        fan.push(&mut files).push(observer);
        match &case.physics {
            Physics::Heat(spec) => heat::run(case, spec, dir, &mut fan, &token, resume),
            Physics::Fluid(spec) => fluid::run(case, spec, dir, &mut fan, &token, resume),
        }
    };
    let wall = files.wall_seconds();
    let report = files.finish()?;
    let mut outcome = outcome?;
    if let Some(r) = &report {
        if r.failures > 0 {
            outcome
                .events
                .insert("checkpoint_write_failures".to_owned(), r.failures);
        }
    }
    json::write_final_json(&dir.join("final.json"), &outcome.last)?;
    let t = &outcome.termination;
    // A stop asked for with `CancelToken::stop_and_keep` ends the run like a cancel; it is
    // reported `stopped`, a result the caller keeps (and may continue from its checkpoint).
    let (status, reason) =
        if t.status == crate::sph::observer::Status::Cancelled && cancel.keep_requested() {
            (
                RunStatus::Stopped,
                Some(format!(
                    "stopped by request at step {}, t = {} s",
                    t.steps, t.time
                )),
            )
        } else {
            (RunStatus::from(t.status), t.reason.clone())
        };
    let summary = Summary {
        case: case.name.clone(),
        status,
        reason,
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
        checkpoints_written: report.as_ref().map(|r| r.written),
    };
    json::write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

/// The boundary series' infix: `{case}_boundary.pvd`, `snapshots/{case}_boundary_NNNNN.vtu`.
pub const BOUNDARY_SERIES: &str = "boundary";

/// `summary.json`'s status of a run ended early by [`CancelToken::stop_and_keep`]: its files
/// and its checkpoint are a result, kept (the service reports the job `successful`).
pub const STOPPED: &str = "stopped";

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

/// What the file writer must know to carry on after a resume (a checkpoint's `files` entry).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct FilesState {
    /// Snapshots written (the next one's number).
    count: usize,
    /// Bytes written, checkpoints aside.
    written: u64,
    last_snapshot: u64,
    last_entry: Option<(f64, u64)>,
    /// Length of `residuals.csv`, bytes (its rows up to the checkpoint).
    csv_len: u64,
    /// The `.pvd`'s closing-tag offset and entry count.
    pvd: Option<(u64, usize)>,
    /// The same for the boundary series' `{case}_boundary.pvd` (absent: no boundary particles,
    /// or a checkpoint from before the series were split).
    #[serde(default)]
    boundary_pvd: Option<(u64, usize)>,
    /// Wall time of the run up to the checkpoint, s.
    wall_seconds: f64,
}

/// The checkpoint settings of a run and the facts every record carries.
struct CheckpointPlan {
    writer: checkpoint::Writer,
    /// Wall time between periodic checkpoints.
    interval: std::time::Duration,
    case_sha256: String,
    case_key: String,
    provenance: String,
}

/// Writes snapshots (VTK: the fluid series `{case}.pvd` and, when the case has walls or ghosts, the
/// boundary series `{case}_boundary.pvd`, so ParaView's default view is the fluid and its colour
/// map spans the physical range), the residual history and checkpoints as the run goes,
/// counting the bytes, and enforces the run's [`Budget`] (checkpoints count towards the disk
/// budget). The first write error of a result file is kept and reported at the end (the solver
/// is never interrupted by a full disk); a failed checkpoint is counted in the summary's events
/// (`checkpoint_write_failures`) and does not fail the run.
struct FileObserver {
    dir: PathBuf,
    name: String,
    vtk: bool,
    pvd: Option<PvdAppender>,
    /// The boundary series, when the case has boundary particles.
    boundary_pvd: Option<PvdAppender>,
    residuals: Option<CsvAppender>,
    /// A handle on `residuals.csv` for the checkpoint writer's fsync.
    residuals_sync: Option<std::fs::File>,
    names: Vec<String>,
    error: Option<IoError>,
    count: usize,
    /// Bytes written so far, checkpoints aside.
    written: u64,
    /// Size of the last snapshot file, bytes: what the next one is expected to take.
    last_snapshot: u64,
    /// `.pvd` timestep and step of the last entry ([`pvd_timestep`]).
    last_entry: Option<(f64, u64)>,
    budget: Budget,
    started: Instant,
    /// Wall time of earlier sessions of this run (before a resume), s.
    wall_before: f64,
    token: CancelToken,
    /// A budget ran out: nothing more is written.
    spent: bool,
    checkpoints: Option<CheckpointPlan>,
    last_checkpoint: Instant,
    /// The state to continue from, until `on_start` reopens the files.
    resume: Option<FilesState>,
}

impl FileObserver {
    fn new(dir: &Path, name: &str, vtk: bool, budget: Budget, token: &CancelToken) -> Self {
        Self {
            dir: dir.to_owned(),
            name: name.to_owned(),
            vtk,
            pvd: None,
            boundary_pvd: None,
            residuals: None,
            residuals_sync: None,
            names: Vec::new(),
            error: None,
            count: 0,
            written: 0,
            last_snapshot: 0,
            last_entry: None,
            budget,
            started: Instant::now(),
            wall_before: 0.0,
            token: token.clone(),
            spent: false,
            checkpoints: None,
            last_checkpoint: Instant::now(),
            resume: None,
        }
    }

    /// Continues a run from a checkpoint's `files` state: `on_start` reopens `residuals.csv`
    /// and the `.pvd` cut back to it; snapshots numbered from `count` on are deleted now.
    fn resume_from(&mut self, st: FilesState) -> Result<(), IoError> {
        let snaps = self.dir.join("snapshots");
        if let Ok(rd) = std::fs::read_dir(&snaps) {
            let prefix = format!("{}_", self.name);
            let boundary = format!("{}_{BOUNDARY_SERIES}_", self.name);
            for e in rd.flatten() {
                let name = e.file_name();
                let Some(k) = name
                    .to_str()
                    .and_then(|n| {
                        n.strip_prefix(&boundary)
                            .or_else(|| n.strip_prefix(&prefix))
                    })
                    .and_then(|n| n.strip_suffix(".vtu"))
                    .and_then(|n| n.parse::<usize>().ok())
                else {
                    continue;
                };
                if k >= st.count {
                    std::fs::remove_file(e.path()).map_err(|source| IoError::Write {
                        path: e.path(),
                        source,
                    })?;
                }
            }
        }
        self.count = st.count;
        self.written = st.written;
        self.last_snapshot = st.last_snapshot;
        self.last_entry = st.last_entry;
        self.wall_before = st.wall_seconds;
        self.resume = Some(st);
        Ok(())
    }

    /// Wall time of the run so far, over all its sessions, s.
    fn wall_seconds(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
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

    /// Bytes the checkpoint folder holds.
    fn checkpoint_bytes(&self) -> u64 {
        self.checkpoints
            .as_ref()
            .map_or(0, |c| c.writer.report().bytes_on_disk)
    }

    /// Checks the budget after step `step` (or before a write of `next` more bytes).
    fn check(&mut self, step: u64, next: u64) {
        if self.spent {
            return;
        }
        let b = self.budget;
        if let Some(limit) = b.max_output_bytes {
            let on_disk = self.written.saturating_add(self.checkpoint_bytes());
            if on_disk.saturating_add(next) > limit {
                let what = if next > 0 {
                    format!(
                        "{} written, the next file would add {}",
                        mb(on_disk),
                        mb(next)
                    )
                } else {
                    format!("{} written", mb(on_disk))
                };
                return self.fail(format!("disk budget exceeded: {what}, limit {}", mb(limit)));
            }
        }
        if let Some(limit) = b.max_steps {
            if step >= limit {
                return self.fail(format!("step budget exceeded: limit {limit} steps"));
            }
        }
        if let (Some(limit), true) = (b.max_wall_seconds, step > 0) {
            let wall = self.wall_seconds();
            if wall > limit {
                self.fail(format!(
                    "wall-time budget exceeded: {wall:.1} s, limit {limit} s"
                ));
            }
        }
    }

    /// Flushes the residual log and waits for the checkpoint writer; the first write error of a
    /// result file, else what the checkpoint writer reported.
    fn finish(mut self) -> Result<Option<checkpoint::WriterReport>, IoError> {
        if let Some(mut r) = self.residuals.take() {
            let res = r.flush();
            self.keep(res);
        }
        let report = self.checkpoints.take().map(|c| c.writer.finish());
        match self.error {
            Some(e) => Err(e),
            None => Ok(report),
        }
    }
}

impl Observer for FileObserver {
    fn on_start(&mut self, info: &RunInfo) {
        self.names = info.residual_names.clone();
        let mut header: Vec<&str> = vec!["step", "time", "dt"];
        header.extend(self.names.iter().map(|s| s.as_str()));
        let csv_path = self.dir.join("residuals.csv");
        let pvd_path = self.dir.join(format!("{}.pvd", self.name));
        let resume = self.resume.take();
        let r = match &resume {
            Some(st) => CsvAppender::reopen(&csv_path, &header, st.csv_len),
            None => CsvAppender::create(&csv_path, &header),
        };
        self.residuals = self.keep(r);
        if let Some(csv) = &self.residuals {
            if resume.is_none() {
                self.written += csv.bytes_written();
            }
            let h = csv.sync_handle();
            self.residuals_sync = self.keep(h);
        }
        if self.vtk {
            let r = match resume.as_ref().and_then(|st| st.pvd) {
                Some((tail, entries)) => PvdAppender::reopen(&pvd_path, tail, entries),
                None => PvdAppender::create(&pvd_path),
            };
            self.pvd = self.keep(r);
            if let (Some(p), None) = (&self.pvd, &resume) {
                self.written += p.file_len();
            }
            let path = self
                .dir
                .join(format!("{}_{BOUNDARY_SERIES}.pvd", self.name));
            let r = match &resume {
                Some(st) => st
                    .boundary_pvd
                    .map(|(tail, entries)| PvdAppender::reopen(&path, tail, entries)),
                None => (info.boundary_particles > 0).then(|| PvdAppender::create(&path)),
            };
            if let Some(r) = r {
                self.boundary_pvd = self.keep(r);
                if let (Some(p), None) = (&self.boundary_pvd, &resume) {
                    self.written += p.file_len();
                }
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

    /// Every output time (the default), VTK or not: it is when residuals.csv is flushed.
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
        let boundary_file = format!(
            "snapshots/{}_{BOUNDARY_SERIES}_{:05}.vtu",
            self.name, self.count
        );
        let boundary_path = self.dir.join(&boundary_file);
        // Without a boundary series (no boundary particles) the snapshot is the fluid.
        let r = if self.boundary_pvd.is_some() {
            write_vtu(&path, &snap.of_kind(ParticleKind::Fluid))
                .and_then(|()| write_vtu(&boundary_path, &snap.of_kind(ParticleKind::Boundary)))
        } else {
            write_vtu(&path, snap)
        };
        if self.keep(r).is_some() {
            self.count += 1;
            self.last_snapshot = file_len(&path);
            if self.boundary_pvd.is_some() {
                self.last_snapshot += file_len(&boundary_path);
            }
            self.written += self.last_snapshot;
            self.last_entry = Some((timestep, snap.step));
            for (series, file) in [
                (&mut self.pvd, &file),
                (&mut self.boundary_pvd, &boundary_file),
            ] {
                if let Some(pvd) = series {
                    match pvd.append(timestep, file) {
                        Ok(n) => self.written += n,
                        Err(e) => {
                            self.error.get_or_insert(e);
                        }
                    }
                }
            }
        }
        self.check(snap.step, 0);
    }

    fn wants_checkpoint(&self, moment: Moment) -> bool {
        let Some(c) = &self.checkpoints else {
            return false;
        };
        match moment {
            Moment::Interval => {
                !self.spent && !c.writer.busy() && self.last_checkpoint.elapsed() >= c.interval
            }
            Moment::Cancelled | Moment::End => true,
        }
    }

    fn save_state(&self, out: &mut Vec<(String, String)>) {
        let st = FilesState {
            count: self.count,
            written: self.written,
            last_snapshot: self.last_snapshot,
            last_entry: self.last_entry,
            csv_len: self.residuals.as_ref().map_or(0, |c| c.bytes_written()),
            pvd: self.pvd.as_ref().map(|p| (p.tail_at(), p.len())),
            boundary_pvd: self.boundary_pvd.as_ref().map(|p| (p.tail_at(), p.len())),
            wall_seconds: self.wall_seconds(),
        };
        if let Ok(json) = serde_json::to_string(&st) {
            out.push((FILES_STATE.to_owned(), json));
        }
    }

    fn on_checkpoint(&mut self, ck: &std::sync::Arc<Checkpoint>) {
        if self.checkpoints.is_none() {
            return;
        }
        // The rows the checkpoint counts must be in the file before it is written.
        if let Some(mut csv) = self.residuals.take() {
            let r = csv.flush();
            self.keep(r);
            self.residuals = Some(csv);
        }
        // A checkpoint that would cross the disk budget is not written (the run stops).
        let next = self
            .checkpoints
            .as_ref()
            .map_or(0, |c| c.writer.report().last_bytes);
        self.check(ck.runner.step, next);
        if self.spent && ck.moment == Moment::Interval {
            return;
        }
        let sync: Vec<std::fs::File> = self
            .residuals_sync
            .as_ref()
            .and_then(|f| f.try_clone().ok())
            .into_iter()
            .collect();
        let wall = self.wall_seconds();
        if let Some(c) = &self.checkpoints {
            c.writer.send(
                checkpoint::Record {
                    tait_version: env!("CARGO_PKG_VERSION").to_owned(),
                    case_sha256: c.case_sha256.clone(),
                    case_key: c.case_key.clone(),
                    wall_seconds: wall,
                    provenance: c.provenance.clone(),
                    checkpoint: ck.clone(),
                },
                sync,
            );
        }
        self.last_checkpoint = Instant::now();
    }
}

/// The name the file writer's state has in a checkpoint.
const FILES_STATE: &str = "files";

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
