//! The numerical-stability stress suite behind `tait stress` (issue 5, section 6): shipped fluid
//! cases pushed past their comfortable settings — larger time steps, long runs, perturbed starts,
//! high Reynolds numbers, the seed's parameters — each ending with the divergence detector's
//! verdict (status + reason naming step, particle and cause) and a check that nothing non-finite
//! reached the results files.
//!
//! A report, not a pass/fail suite: a divergence is a result. The one hard rule is that no run
//! writes NaN (or `null`, JSON's NaN) into its output; [`StressReport::nan_free`] says whether
//! that held.

use super::suite::{PlannedRow, RowObserver, SuiteProgress};
use super::{run_case, RunError, RunOptions, Summary};
use crate::cases::fluid::InitialJitter;
use crate::cases::model::Physics;
use crate::cases::{parse_case, shipped::shipped, Case};
use crate::io::{json, IoError};
use crate::sph::kernel::KernelKind;
use crate::sph::observer::{CancelToken, NoObserver, Observer, Observers, RunInfo, StepReport};
use crate::sph::snapshot::{ParticleKind, Snapshot};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why the stress suite could not produce its report (a diverging run is not an error).
#[derive(Debug, thiserror::Error)]
pub enum StressError {
    #[error("no shipped case {0}")]
    NoCase(String),
    #[error("{case}: {message}")]
    Case { case: String, message: String },
    #[error("{label}: {source}")]
    Run {
        label: String,
        #[source]
        source: RunError,
    },
    #[error("reading {path}: {message}")]
    Read { path: PathBuf, message: String },
    #[error("writing the report: {0}")]
    Io(#[from] IoError),
}

/// What to run and where.
#[derive(Debug, Clone)]
pub struct StressOptions {
    /// Shorter variants (CI-sized): fewer factors, 10⁴-step long run, one jitter seed.
    pub quick: bool,
    /// Only this scenario group ([`GROUPS`]), or else the runs whose case name or edits contain
    /// this.
    pub only: Option<String>,
    /// Results folder: one sub-folder per run, plus `stress.json` and `stress.md`.
    pub out: PathBuf,
}

/// The scenario groups, in report order.
pub const GROUPS: [&str; 5] = ["cfl", "long", "jitter", "high_re", "seed"];

/// Time-step factors of the CFL sweep, in order; the sweep of a case stops at its first
/// divergence at a factor ≥ 1. (`run.dt_factor` scales the CFL 0.25, viscous 0.125 and force
/// 0.25 coefficients.)
pub const CFL_FACTORS: [f64; 9] = [0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0];
const CFL_FACTORS_QUICK: [f64; 4] = [1.0, 2.0, 4.0, 8.0];

/// Steps of the long cavity run (full / quick).
pub const LONG_STEPS: u64 = 1_000_000;
const LONG_STEPS_QUICK: u64 = 10_000;

/// Jitter of the perturbed starts, fraction of dx.
pub const JITTER_FRACTION: f64 = 0.1;

/// The end window of a jittered comparison: the last 20 % of the simulated time. An error's
/// "band" is its range over the snapshots in this window.
pub const BAND_FROM: f64 = 0.8;

/// Snapshots per run in the jitter scenario (so the end window holds 9).
const JITTER_SNAPSHOTS: f64 = 40.0;

/// One run of the suite.
#[derive(Debug, Clone, Serialize)]
pub struct StressRow {
    /// Scenario group ([`GROUPS`]).
    pub scenario: String,
    /// The shipped case it starts from.
    pub case: String,
    /// The edits applied to it, human-readable.
    pub edits: String,
    /// `run.dt_factor` (1 when not set).
    pub dt_factor: f64,
    pub fluid_particles: usize,
    pub boundary_particles: usize,
    pub steps: u64,
    /// s.
    pub simulated_time: f64,
    pub wall_seconds: f64,
    /// The divergence detector's verdict: `completed | converged | diverged | cancelled`.
    pub status: String,
    /// Why the run stopped (step, particle, cause for a divergence).
    pub reason: Option<String>,
    /// Errors against the case's reference (`summary.errors`), fractions unless named otherwise.
    pub errors: BTreeMap<String, f64>,
    /// max |ρ/ρ₀ − 1| over fluid particles, sampled every `output.residual_every` steps
    /// (the detector itself checks every step against its bound 0.2).
    pub max_density_deviation: f64,
    /// Kinetic energy (J per metre of depth) statistics over the run, when sampled.
    pub kinetic_energy: Option<KeStats>,
    /// Fields of `summary.json`, `final.json` or `residuals.csv` holding NaN/∞/`null` (empty
    /// when the output is clean).
    pub non_finite_output: Vec<String>,
    /// Scenario-specific finding (jitter difference, KE drift…).
    pub note: String,
    /// Jitter scenario: each error's range over the last 20 % of the run ([`BAND_FROM`]).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub bands: BTreeMap<String, Band>,
    /// Results folder of the run.
    pub dir: PathBuf,
}

/// Kinetic energy over a run, J/m (2D: per unit depth).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct KeStats {
    /// Mean over the last 10 % of the samples.
    pub mean_last: f64,
    /// Mean over the 10 % of samples before those.
    pub mean_previous: f64,
    /// (mean_last − mean_previous) / mean_previous: drift over a tenth of the run.
    pub drift: f64,
    /// Largest |KE − mean_last| / mean_last over the last 10 %: fluctuation about the mean.
    pub fluctuation: f64,
    /// Samples taken.
    pub samples: usize,
}

impl KeStats {
    /// From KE samples in time order (None with fewer than 20).
    pub fn from_samples(ke: &[f64]) -> Option<Self> {
        let n = ke.len();
        if n < 20 {
            return None;
        }
        let w = n / 10;
        let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
        let last = &ke[n - w..];
        let prev = &ke[n - 2 * w..n - w];
        let (ml, mp) = (mean(last), mean(prev));
        let fluctuation = last
            .iter()
            .map(|k| (k - ml).abs() / ml.abs().max(f64::MIN_POSITIVE))
            .fold(0.0, f64::max);
        Some(Self {
            mean_last: ml,
            mean_previous: mp,
            drift: (ml - mp) / mp.abs().max(f64::MIN_POSITIVE),
            fluctuation,
            samples: n,
        })
    }
}

/// Largest stable factor of one case's CFL sweep.
#[derive(Debug, Clone, Serialize)]
pub struct CflResult {
    pub case: String,
    /// Largest factor that completed (the sweep stops at the first divergence at a factor ≥ 1).
    pub largest_stable: Option<f64>,
    /// Smallest factor that diverged (None: every factor tried completed).
    pub first_diverged: Option<f64>,
    /// The detector's reason at `first_diverged`.
    pub reason: Option<String>,
}

/// A perturbed start against the unperturbed one, per seed and error name.
///
/// "Same answer": the error's mean over the last 20 % of simulated time (9 snapshots) differs
/// between the jittered and the unjittered run by at most half the larger of the two runs' own
/// ranges over that window. The particle flow's error wanders within that range by itself (the
/// cavity's final-state error at 25² moves by ~1.3 % of U with the time it is scored at,
/// README), so a jittered mean that close is indistinguishable from the unjittered answer; a
/// single final value would compare two draws of that noise.
#[derive(Debug, Clone, Serialize)]
pub struct JitterResult {
    pub case: String,
    pub seed: u64,
    pub error: String,
    /// Window-mean error of the unjittered and of the jittered run (fractions).
    pub unjittered: f64,
    pub jittered: f64,
    /// Final-state errors (fractions).
    pub unjittered_final: f64,
    pub jittered_final: f64,
    /// |jittered − unjittered| (window means).
    pub difference: f64,
    /// ½ max(range unjittered, range jittered) over the window.
    pub tolerance: f64,
    /// Both runs completed and `difference ≤ tolerance`.
    pub same_answer: bool,
}

/// The whole report (`stress.json`).
#[derive(Debug, Clone, Serialize)]
pub struct StressReport {
    pub quick: bool,
    pub rows: Vec<StressRow>,
    pub cfl: Vec<CflResult>,
    pub jitter: Vec<JitterResult>,
    /// No run wrote a non-finite value into its output.
    pub nan_free: bool,
}

/// Samples kinetic energy and density deviation from the residual history the runner reports,
/// the density deviation of every snapshot (the final, possibly diverged, state included), and —
/// when `case` is set — the reference errors of every snapshot.
#[derive(Default)]
struct Sampler {
    ke_index: Option<usize>,
    dev_index: Option<usize>,
    ke: Vec<f64>,
    max_dev: f64,
    rho0: f64,
    case: Option<Case>,
    scores: Vec<(f64, BTreeMap<String, f64>)>,
}

impl Sampler {
    /// Keeps the largest deviation; a NaN, once seen, stays (never hidden by max()).
    fn keep_dev(&mut self, d: f64) {
        if !self.max_dev.is_nan() && (d.is_nan() || d > self.max_dev) {
            self.max_dev = d;
        }
    }
}

impl Observer for Sampler {
    fn on_start(&mut self, info: &RunInfo) {
        let find = |n: &str| info.residual_names.iter().position(|s| s == n);
        self.ke_index = find("kinetic_energy");
        self.dev_index = find("density_deviation");
    }
    fn on_step(&mut self, r: &StepReport) {
        if !r.record {
            return;
        }
        if let Some(k) = self.ke_index.and_then(|i| r.residuals.get(i)) {
            self.ke.push(*k);
        }
        if let Some(d) = self.dev_index.and_then(|i| r.residuals.get(i)).copied() {
            self.keep_dev(d);
        }
    }
    fn wants_snapshot(&self) -> bool {
        self.case.is_some()
    }
    fn on_snapshot(&mut self, snap: &Snapshot) {
        if let Some(rho) = snap.field("rho") {
            let d = (0..snap.len())
                .filter(|&i| snap.kind[i] == ParticleKind::Fluid)
                .map(|i| (rho.values[i] / self.rho0 - 1.0).abs())
                .fold(0.0, |m: f64, d| {
                    if d.is_nan() || m.is_nan() {
                        f64::NAN
                    } else {
                        m.max(d)
                    }
                });
            self.keep_dev(d);
        }
        if let Some(case) = &self.case {
            self.scores.push((snap.time, snapshot_errors(case, snap)));
        }
    }
}

/// Errors of one snapshot against the case's reference: Ghia's profiles (the run's own final-state
/// scoring), or for Taylor–Green the peak speed against U·exp(−8π²νt/L²) *at that time*
/// (`peak_speed_rel`; the case's `peak_speed_decay_rel` is the maximum of it over time).
/// Fractions.
pub fn snapshot_errors(case: &Case, snap: &Snapshot) -> BTreeMap<String, f64> {
    let Physics::Fluid(f) = &case.physics else {
        return BTreeMap::new();
    };
    if f.reference.cavity_table().is_some() {
        return super::score_steady(case, snap).unwrap_or_default();
    }
    let mut e = BTreeMap::new();
    if f.reference == crate::cases::fluid::FluidReference::TaylorGreen {
        if let (Some(vx), Some(vy)) = (snap.field("vx"), snap.field("vy")) {
            let peak = (0..snap.len())
                .filter(|&i| snap.kind[i] == ParticleKind::Fluid)
                .map(|i| vx.values[i].hypot(vy.values[i]))
                .fold(0.0, f64::max);
            let exact = crate::cases::reference::taylor_green::peak_speed(
                f.reference_velocity,
                f.viscosity,
                case.domain.width(),
                snap.time,
            );
            e.insert("peak_speed_rel".to_owned(), (peak / exact - 1.0).abs());
        }
    }
    e
}

/// Per error name: (min, max) over the snapshots at t ≥ `from`, and the value of the last
/// snapshot.
fn bands(scores: &[(f64, BTreeMap<String, f64>)], from: f64) -> BTreeMap<String, Band> {
    let mut b: BTreeMap<String, Band> = BTreeMap::new();
    for (t, e) in scores.iter().filter(|(t, _)| *t >= from) {
        for (k, v) in e {
            let band = b.entry(k.clone()).or_insert(Band {
                min: f64::INFINITY,
                max: f64::NEG_INFINITY,
                mean: 0.0,
                samples: 0,
                last: f64::NAN,
                last_time: f64::NAN,
            });
            band.min = band.min.min(*v);
            band.max = band.max.max(*v);
            band.mean += *v;
            band.samples += 1;
            band.last = *v;
            band.last_time = *t;
        }
    }
    for band in b.values_mut() {
        band.mean /= band.samples.max(1) as f64;
    }
    b
}

/// An error's range over the end of a run (fractions).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Band {
    pub min: f64,
    pub max: f64,
    /// Mean over the window's snapshots.
    pub mean: f64,
    pub samples: usize,
    /// At the last snapshot (the final state).
    pub last: f64,
    /// s.
    pub last_time: f64,
}

impl Band {
    pub fn width(&self) -> f64 {
        self.max - self.min
    }
}

/// A planned run.
struct Plan {
    scenario: &'static str,
    case: Case,
    base: &'static str,
    edits: String,
}

fn load(name: &'static str) -> Result<Case, StressError> {
    let json = shipped(name).ok_or_else(|| StressError::NoCase(name.to_owned()))?;
    parse_case(json).map_err(|e| StressError::Case {
        case: name.to_owned(),
        message: e.to_string(),
    })
}

/// Edits that every stress run shares: no VTK, residuals sampled every `every` steps.
fn quiet(c: &mut Case, every: u64) {
    c.output.vtk = false;
    c.output.residual_every = every;
}

fn nx(c: &mut Case, n: u32) {
    c.resolution.nx = Some(n);
    c.resolution.dx = None;
}

fn fluid(c: &mut Case) -> Option<&mut crate::cases::fluid::FluidSpec> {
    match &mut c.physics {
        Physics::Fluid(f) => Some(f),
        Physics::Heat(_) => None,
    }
}

/// The CFL sweep's coarse variant of each shipped fluid case (minutes in all).
fn cfl_cases(quick: bool) -> Result<Vec<(&'static str, Case, String)>, StressError> {
    let mut v = Vec::new();
    let mut add = |name: &'static str, edit: &dyn Fn(&mut Case), what: String| {
        let mut c = load(name)?;
        edit(&mut c);
        v.push((name, c, what));
        Ok::<(), StressError>(())
    };
    let tq = |full: f64, q: f64| if quick { q } else { full };
    let t = tq(2.0, 1.0);
    add(
        "lid_driven_cavity",
        &|c| {
            nx(c, 25);
            c.run.t_end = Some(t);
        },
        format!("25², t = {t} s"),
    )?;
    let t = tq(2.0, 0.5);
    add(
        "lid_driven_cavity_re1000",
        &|c| {
            nx(c, 50);
            c.run.t_end = Some(t);
        },
        format!("50², t = {t} s"),
    )?;
    let t = tq(2000.0, 500.0);
    add(
        "lid_driven_cavity_seed",
        &|c| c.run.t_end = Some(t),
        format!("20², t = {t} s"),
    )?;
    let t = tq(1.0, 0.2);
    for name in ["poiseuille", "couette"] {
        add(name, &|c| c.run.t_end = Some(t), format!("t = {t} s"))?;
    }
    let t = tq(2.0, 0.5);
    add(
        "taylor_green",
        &|c| {
            nx(c, 25);
            c.run.t_end = Some(t);
        },
        format!("25², t = {t} s"),
    )?;
    let t = tq(2.0, 0.5);
    add(
        "hydrostatic_tank",
        &|c| c.run.t_end = Some(t),
        format!("20², t = {t} s"),
    )?;
    let t = tq(0.7, 0.3);
    add(
        "dam_break",
        &|c| {
            nx(c, 100);
            c.run.t_end = Some(t);
        },
        format!("column 20×40, t = {t} s"),
    )?;
    let t = tq(0.6, 0.2);
    add(
        "bench_dam_break",
        &|c| {
            nx(c, 100);
            c.run.t_end = Some(t);
        },
        format!("column 25×50, t = {t} s"),
    )?;
    Ok(v)
}

/// The Re = 100 cavity with the transport-velocity scheme it shipped with before (Adami et al.
/// 2013: summation density, background pressure ρ₀c₀², no δ-SPH or shifting) and `kernel` at
/// h = `h_over_dx`·dx — the scheme the older rows of docs/stability.md were measured with.
fn tvf_cavity(c: &mut Case, kernel: KernelKind, h_over_dx: f64) {
    c.kernel.kind = kernel;
    c.kernel.h_over_dx = h_over_dx;
    if let Some(f) = fluid(c) {
        f.density_form = crate::cases::fluid::DensityForm::Summation;
        f.transport_velocity = true;
        f.delta_sph = 0.0;
        f.shifting = 0.0;
        f.closed_volume = false;
    }
}

/// An edit of a shipped case.
type CaseEdit = fn(&mut Case);

/// The cavity schemes the long and high-Re runs compare: as shipped, and the transport-velocity
/// scheme with quintic h = dx (as shipped before) and with Wendland C2 h = 1.5dx.
fn cavity_schemes() -> [(CaseEdit, &'static str); 3] {
    [
        (
            |_| {},
            "as shipped (continuity + δ-SPH + shifting, Wendland C2 h = 1.5dx)",
        ),
        (
            |c| tvf_cavity(c, KernelKind::Quintic, 1.0),
            "quintic h = dx (TVF, as shipped before)",
        ),
        (
            |c| tvf_cavity(c, KernelKind::WendlandC2, 1.5),
            "Wendland C2 h = 1.5dx (TVF)",
        ),
    ]
}

/// The long cavity runs at Re = 100 at 25²: the shipped scheme (continuity + δ-SPH + shifting,
/// Wendland C2 h = 1.5dx), the transport-velocity scheme with quintic h = dx and with Wendland
/// C2 h = 1.5dx, and the seed's cavity with its reflecting walls.
fn long_runs(quick: bool) -> Result<Vec<Plan>, StressError> {
    let steps = if quick { LONG_STEPS_QUICK } else { LONG_STEPS };
    let mut v = Vec::new();
    for (edit, what) in cavity_schemes() {
        let mut c = load("lid_driven_cavity")?;
        nx(&mut c, 25);
        edit(&mut c);
        // The step budget ends the run; t_end only has to lie beyond it (Δt ≤ 1.4e-3 s at 25²).
        c.run.t_end = Some(1.0e9);
        c.run.max_steps = steps;
        c.output.snapshot_interval = Some(100.0);
        quiet(&mut c, 100);
        v.push(Plan {
            scenario: "long",
            case: c,
            base: "lid_driven_cavity",
            edits: format!("Re = 100, 25², {what}, {steps} steps"),
        });
    }
    // The seed's walls (fixed boundary particles + reflection) at Re = 100, as shipped (20²,
    // c₀ = 10U, Δt = 0.148 s): whether a wall that reflects holds where the Adami wall leaks.
    let mut c = load("lid_driven_cavity_seed")?;
    c.run.t_end = Some(1.0e12);
    c.run.max_steps = steps;
    c.output.snapshot_interval = Some(10_000.0);
    quiet(&mut c, 100);
    v.push(Plan {
        scenario: "long",
        case: c,
        base: "lid_driven_cavity_seed",
        edits: format!("Re = 100, 20², the seed's walls, c₀ = 10U, {steps} steps"),
    });
    Ok(v)
}

/// Per case: the unjittered run first, then one per seed.
fn jitter_plans(quick: bool) -> Result<Vec<Vec<Plan>>, StressError> {
    let seeds: &[u64] = if quick { &[1] } else { &[1, 2, 3] };
    let mut out = Vec::new();
    for (name, t) in [("lid_driven_cavity", 10.0), ("taylor_green", 2.0)] {
        let t = if quick { t / 4.0 } else { t };
        let mut plans = Vec::new();
        for seed in std::iter::once(None).chain(seeds.iter().copied().map(Some)) {
            let mut c = load(name)?;
            nx(&mut c, 25);
            c.run.t_end = Some(t);
            c.output.snapshot_interval = Some(t / JITTER_SNAPSHOTS);
            quiet(&mut c, 10);
            let edits = match seed {
                None => format!("25², t = {t} s, unjittered"),
                Some(s) => {
                    if let Some(f) = fluid(&mut c) {
                        f.initial_jitter = Some(InitialJitter {
                            fraction: JITTER_FRACTION,
                            seed: s,
                        });
                    }
                    format!("25², t = {t} s, jitter ±{JITTER_FRACTION}·dx seed {s}")
                }
            };
            plans.push(Plan {
                scenario: "jitter",
                case: c,
                base: name,
                edits,
            });
        }
        out.push(plans);
    }
    Ok(out)
}

fn high_re(quick: bool) -> Result<Vec<Plan>, StressError> {
    let t = if quick { 1.0 } else { 5.0 };
    let mut v = Vec::new();
    // Re = 1000 as shipped (and as the coarse validation runs it), and with the
    // transport-velocity scheme it shipped with before in both kernels.
    for (edit, what) in cavity_schemes() {
        let mut c = load("lid_driven_cavity_re1000")?;
        nx(&mut c, 50);
        edit(&mut c);
        c.run.t_end = Some(t);
        quiet(&mut c, 10);
        v.push(Plan {
            scenario: "high_re",
            case: c,
            base: "lid_driven_cavity_re1000",
            edits: format!("Re = 1000, 50², {what}, t = {t} s"),
        });
    }
    let mut c = load("lid_driven_cavity_re1000")?;
    nx(&mut c, 50);
    c.run.t_end = Some(t);
    c.name = "lid_driven_cavity_re5000".to_owned();
    if let Some(f) = fluid(&mut c) {
        // ν = U L / Re; Ghia's tables in Tait stop at Re = 1000, so no reference.
        f.viscosity = 1.0 / 5000.0;
        f.reference = crate::cases::fluid::FluidReference::None;
    }
    quiet(&mut c, 10);
    v.push(Plan {
        scenario: "high_re",
        case: c,
        base: "lid_driven_cavity_re1000",
        edits: format!(
            "Re = 5000 (ν = 2e-4), 50², the shipped Re = 1000 scheme, t = {t} s, no reference"
        ),
    });
    let t = if quick { 0.5 } else { 2.0 };
    let mut c = load("taylor_green")?;
    nx(&mut c, 50);
    c.run.t_end = Some(t);
    c.name = "taylor_green_re1000".to_owned();
    if let Some(f) = fluid(&mut c) {
        f.viscosity = 1.0 / 1000.0;
    }
    quiet(&mut c, 10);
    v.push(Plan {
        scenario: "high_re",
        case: c,
        base: "taylor_green",
        edits: format!("Re = 1000 (ν = 1e-3), 50², t = {t} s"),
    });
    Ok(v)
}

/// The seed report's B, Pa.
pub const SEED_B: f64 = 85_000.0;

fn seed_plans(quick: bool) -> Result<Vec<Plan>, StressError> {
    let mut v = Vec::new();
    // As shipped (c₀ = 10U) but ten times longer: does the seed's wall treatment hold?
    let t = if quick { 2000.0 } else { 20_000.0 };
    let mut c = load("lid_driven_cavity_seed")?;
    c.run.t_end = Some(t);
    quiet(&mut c, 10);
    v.push(Plan {
        scenario: "seed",
        case: c,
        base: "lid_driven_cavity_seed",
        edits: format!("as shipped (c₀ = 10U), t = {t} s = {} L/U", t / 100.0),
    });
    // Without the δ-SPH 0.1 and α = 0.1 the shipped case adds "for stability".
    let mut c = load("lid_driven_cavity_seed")?;
    if let Some(f) = fluid(&mut c) {
        f.delta_sph = 0.0;
        f.artificial_viscosity = 0.0;
    }
    quiet(&mut c, 10);
    v.push(Plan {
        scenario: "seed",
        case: c,
        base: "lid_driven_cavity_seed",
        edits: "c₀ = 10U, no δ-SPH, no artificial viscosity, t = 2000 s".to_owned(),
    });
    // The seed's B with the sound speed it implies, c₀ = √(γB/ρ₀) = 24.4 m/s: Δt ≈ 6.7e-5 s, so
    // a step budget (steady state would need ~3·10⁷ steps).
    let steps = if quick { 20_000 } else { 200_000 };
    let mut c = load("lid_driven_cavity_seed")?;
    if let Some(f) = fluid(&mut c) {
        f.eos_stiffness = Some(SEED_B);
        f.sound_speed = Some((f.gamma * SEED_B / f.density).sqrt());
    }
    c.run.max_steps = steps;
    quiet(&mut c, 100);
    v.push(Plan {
        scenario: "seed",
        case: c,
        base: "lid_driven_cavity_seed",
        edits: format!("B = 85000 Pa, c₀ = √(γB/ρ₀) = 24.4 m/s, {steps} steps"),
    });
    // The seed's B with the seed's c₀ = 10U given beside it: the time step follows c₀ = 10U,
    // 2400× above the acoustic limit of the stiffness. (B given alone now implies its own c₀,
    // the row above; this pair has to be written out.) The divergence detector must name it;
    // the step budget bounds the row should it not.
    let mut c = load("lid_driven_cavity_seed")?;
    if let Some(f) = fluid(&mut c) {
        f.eos_stiffness = Some(SEED_B);
        f.sound_speed = Some(10.0 * f.reference_velocity);
    }
    c.run.max_steps = steps;
    quiet(&mut c, 10);
    v.push(Plan {
        scenario: "seed",
        case: c,
        base: "lid_driven_cavity_seed",
        edits: format!(
            "B = 85000 Pa with c₀ = 10U given (inconsistent), t = 2000 s or {steps} steps"
        ),
    });
    Ok(v)
}

/// Paths of non-finite values in a results folder's `summary.json`, `final.json` and
/// `residuals.csv` (JSON writes NaN/∞ as `null`; `reason` may be null legitimately).
pub fn non_finite_output(dir: &Path) -> Result<Vec<String>, StressError> {
    let mut bad = Vec::new();
    for file in ["summary.json", "final.json"] {
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).map_err(|e| StressError::Read {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| StressError::Read {
            path: path.clone(),
            message: e.to_string(),
        })?;
        walk(&v, file, &mut bad);
    }
    let path = dir.join("residuals.csv");
    if let Ok(text) = std::fs::read_to_string(&path) {
        for (line, row) in text.lines().enumerate().skip(1) {
            for (col, cell) in row.split(',').enumerate() {
                if !cell.trim().parse::<f64>().is_ok_and(f64::is_finite) {
                    bad.push(format!("residuals.csv:{}:{}", line + 1, col + 1));
                }
            }
        }
    }
    bad.truncate(20);
    Ok(bad)
}

fn walk(v: &serde_json::Value, path: &str, bad: &mut Vec<String>) {
    use serde_json::Value;
    match v {
        Value::Null => bad.push(path.to_owned()),
        Value::Number(n) => {
            if !n.as_f64().is_some_and(f64::is_finite) {
                bad.push(path.to_owned());
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                walk(x, &format!("{path}[{i}]"), bad);
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                if k == "reason" && x.is_null() {
                    continue;
                }
                walk(x, &format!("{path}.{k}"), bad);
            }
        }
        Value::Bool(_) | Value::String(_) => {}
    }
}

/// Runs one stress case into `dir` and measures it (what every row of the report is made of).
/// `score`: also score every snapshot against the reference and fill [`StressRow::bands`].
pub fn run_one(
    scenario: &str,
    base: &str,
    edits: &str,
    case: &Case,
    dir: &Path,
    score: bool,
) -> Result<StressRow, StressError> {
    run_in(
        Plan {
            scenario: "",
            case: case.clone(),
            base: "",
            edits: edits.to_owned(),
        },
        dir.to_owned(),
        score,
        &mut NoObserver,
    )
    .map(|mut r| {
        r.scenario = scenario.to_owned();
        r.case = base.to_owned();
        r
    })
}

fn run_plan(
    plan: Plan,
    index: usize,
    out: &Path,
    score: bool,
    extra: &mut dyn Observer,
) -> Result<StressRow, StressError> {
    let dir = out.join(format!("{index:03}_{}", plan.case.name));
    run_in(plan, dir, score, extra)
}

/// Runs `plan` into `dir`, with `extra` (progress) beside the sampler.
fn run_in(
    plan: Plan,
    dir: PathBuf,
    score: bool,
    extra: &mut dyn Observer,
) -> Result<StressRow, StressError> {
    let mut sampler = Sampler {
        rho0: match &plan.case.physics {
            Physics::Fluid(f) => f.density,
            Physics::Heat(_) => f64::NAN,
        },
        case: score.then(|| plan.case.clone()),
        ..Sampler::default()
    };
    let summary: Summary = run_case(
        &plan.case,
        &RunOptions::new(dir.clone()),
        Observers::new().push(&mut sampler).push(extra),
        &CancelToken::new(),
    )
    .map_err(|source| StressError::Run {
        label: format!("{} ({})", plan.base, plan.edits),
        source,
    })?;
    let non_finite_output = non_finite_output(&dir)?;
    Ok(StressRow {
        scenario: plan.scenario.to_owned(),
        case: plan.base.to_owned(),
        edits: plan.edits,
        dt_factor: plan.case.run.dt_factor.unwrap_or(1.0),
        fluid_particles: summary.particles.fluid,
        boundary_particles: summary.particles.boundary,
        steps: summary.steps,
        simulated_time: summary.simulated_time,
        wall_seconds: summary.wall_seconds,
        status: summary.status.to_string(),
        reason: summary.reason,
        errors: summary.errors,
        max_density_deviation: sampler.max_dev,
        kinetic_energy: KeStats::from_samples(&sampler.ke),
        non_finite_output,
        note: String::new(),
        bands: bands(
            &sampler.scores,
            BAND_FROM * plan.case.run.t_end.unwrap_or(f64::INFINITY),
        ),
        dir,
    })
}

fn stable(status: &str) -> bool {
    matches!(status, "completed" | "converged")
}

/// A unit of the plan: a CFL sweep over one case (ends early at a divergence), a long run, a
/// jittered comparison (the unjittered run first), or a single run.
enum Group {
    Cfl {
        name: &'static str,
        plans: Vec<Plan>,
    },
    Long(Plan),
    Jitter(Vec<Plan>),
    Single(Plan),
}

impl Group {
    fn plans(&self) -> Vec<&Plan> {
        match self {
            Group::Cfl { plans, .. } | Group::Jitter(plans) => plans.iter().collect(),
            Group::Long(p) | Group::Single(p) => vec![p],
        }
    }
}

/// Every run the options select, in report order, before any runs.
fn plan_stress(opts: &StressOptions) -> Result<Vec<Group>, StressError> {
    // A group name selects that group only; anything else matches case names and edits.
    let want = |group: &str, case: &str, edits: &str| match opts.only.as_deref() {
        None => true,
        Some(f) if GROUPS.contains(&f) => group == f,
        Some(f) => case.contains(f) || edits.contains(f),
    };
    let mut groups = Vec::new();
    let factors: &[f64] = if opts.quick {
        &CFL_FACTORS_QUICK
    } else {
        &CFL_FACTORS
    };
    for (name, case, what) in cfl_cases(opts.quick)? {
        if !want("cfl", name, &what) {
            continue;
        }
        let plans = factors
            .iter()
            .map(|&f| {
                let mut c = case.clone();
                c.run.dt_factor = Some(f);
                quiet(&mut c, 10);
                Plan {
                    scenario: "cfl",
                    case: c,
                    base: name,
                    edits: format!("{what}, dt_factor {f}"),
                }
            })
            .collect();
        groups.push(Group::Cfl { name, plans });
    }
    for long in long_runs(opts.quick)? {
        if want("long", long.base, &long.edits) {
            groups.push(Group::Long(long));
        }
    }
    for plans in jitter_plans(opts.quick)? {
        if plans.iter().any(|p| want("jitter", p.base, &p.edits)) {
            groups.push(Group::Jitter(plans));
        }
    }
    for plan in high_re(opts.quick)?
        .into_iter()
        .chain(seed_plans(opts.quick)?)
    {
        if want(plan.scenario, plan.base, &plan.edits) {
            groups.push(Group::Single(plan));
        }
    }
    Ok(groups)
}

/// The planned runs of `opts` (for checking what `--quick` costs without running it).
pub fn planned(opts: &StressOptions) -> Result<Vec<(String, Case)>, StressError> {
    Ok(plan_stress(opts)?
        .iter()
        .flat_map(|g| g.plans())
        .map(|p| {
            (
                format!("{} {} ({})", p.scenario, p.base, p.edits),
                p.case.clone(),
            )
        })
        .collect())
}

/// Compares a jittered run with its unjittered base over the end window; records each error's
/// comparison in `out` and returns the row's note.
fn compare_jitter(
    b: &StressRow,
    row: &StressRow,
    seed: u64,
    out: &mut Vec<JitterResult>,
) -> String {
    let ok = stable(&row.status) && stable(&b.status);
    let mut notes = Vec::new();
    for (name, bb) in &b.bands {
        let jb = row.bands.get(name);
        let jittered = jb.map_or(f64::NAN, |j| j.mean);
        let difference = (jittered - bb.mean).abs();
        let tolerance = 0.5 * bb.width().max(jb.map_or(0.0, Band::width));
        let same = ok && difference <= tolerance;
        notes.push(format!(
            "{name} end-window mean {:.2} % vs {:.2} % unjittered, |Δ| {:.2} % (½ range {:.2} %){}",
            100.0 * jittered,
            100.0 * bb.mean,
            100.0 * difference,
            100.0 * tolerance,
            if same { "" } else { " **differs**" }
        ));
        out.push(JitterResult {
            case: row.case.clone(),
            seed,
            error: name.clone(),
            unjittered: bb.mean,
            jittered,
            unjittered_final: bb.last,
            jittered_final: jb.map_or(f64::NAN, |j| j.last),
            difference,
            tolerance,
            same_answer: same,
        });
    }
    notes.join("; ")
}

/// Runs the suite, calling `on_row` after each run, and writes `stress.json` and `stress.md`
/// into `opts.out`. Every run is planned (and costed, for `progress`) before the first starts.
pub fn run_stress(
    opts: &StressOptions,
    progress: &mut dyn SuiteProgress,
    mut on_row: impl FnMut(&StressRow),
) -> Result<StressReport, StressError> {
    let plan = plan_stress(opts)?;
    let costs: Vec<PlannedRow> = plan
        .iter()
        .flat_map(|g| g.plans())
        .map(|p| PlannedRow::of_case(format!("{} ({})", p.base, p.edits), &p.case, 1))
        .collect();
    progress.planned(&costs);
    let out = &opts.out;
    let mut rows: Vec<StressRow> = Vec::new();
    let mut cfl = Vec::new();
    let mut jitter = Vec::new();
    // Row k of the plan, run with its progress reported.
    let next = std::cell::Cell::new(0usize);
    let run = |plan: Plan,
               rows: &mut Vec<StressRow>,
               progress: &mut dyn SuiteProgress,
               score: bool|
     -> Result<StressRow, StressError> {
        let k = next.get();
        next.set(k + 1);
        progress.row_started(k);
        let row = run_plan(
            plan,
            rows.len(),
            out,
            score,
            &mut RowObserver::new(progress, k),
        );
        progress.row_finished(k);
        row
    };
    let mut push = |row: StressRow, rows: &mut Vec<StressRow>| {
        on_row(&row);
        rows.push(row);
    };

    for group in plan {
        match group {
            Group::Cfl { name, plans } => {
                let mut res = CflResult {
                    case: name.to_owned(),
                    largest_stable: None,
                    first_diverged: None,
                    reason: None,
                };
                let mut plans = plans.into_iter();
                for plan in plans.by_ref() {
                    let f = plan.case.run.dt_factor.unwrap_or(1.0);
                    let row = run(plan, &mut rows, progress, false)?;
                    let ok = stable(&row.status);
                    if ok {
                        res.largest_stable = Some(f);
                    } else if res.first_diverged.is_none() {
                        res.first_diverged = Some(f);
                        res.reason.clone_from(&row.reason);
                    }
                    push(row, &mut rows);
                    // A divergence below the default factor does not end the sweep: the default
                    // is always tried (a shorter step is not always the luckier one,
                    // docs/stability.md).
                    if !ok && f >= 1.0 {
                        break;
                    }
                }
                for _ in plans {
                    progress.row_skipped(next.get());
                    next.set(next.get() + 1);
                }
                cfl.push(res);
            }
            Group::Long(plan) => {
                let mut row = run(plan, &mut rows, progress, false)?;
                if let Some(k) = row.kinetic_energy {
                    row.note = format!(
                        "KE last 10 % {:.4e} J/m vs previous 10 % {:.4e}: drift {:+.2e}, fluctuation {:.2e}",
                        k.mean_last, k.mean_previous, k.drift, k.fluctuation
                    );
                }
                push(row, &mut rows);
            }
            Group::Jitter(plans) => {
                let mut base: Option<StressRow> = None;
                for plan in plans {
                    let seed = match &plan.case.physics {
                        Physics::Fluid(f) => f.initial_jitter.map(|j| j.seed),
                        Physics::Heat(_) => None,
                    };
                    let mut row = run(plan, &mut rows, progress, true)?;
                    if let (Some(b), Some(seed)) = (&base, seed) {
                        row.note = compare_jitter(b, &row, seed, &mut jitter);
                    }
                    if seed.is_none() {
                        base = Some(row.clone());
                    }
                    push(row, &mut rows);
                }
            }
            Group::Single(plan) => {
                let row = run(plan, &mut rows, progress, false)?;
                push(row, &mut rows);
            }
        }
    }

    let nan_free = rows.iter().all(|r| r.non_finite_output.is_empty());
    let report = StressReport {
        quick: opts.quick,
        rows,
        cfl,
        jitter,
        nan_free,
    };
    json::write_json(&out.join("stress.json"), &report)?;
    crate::io::atomic::write_atomic(&out.join("stress.md"), markdown(&report).as_bytes())?;
    Ok(report)
}

/// The table header of [`row_markdown`].
pub const TABLE_HEADER: &str = "| scenario | case, edits | particles | steps | t (s) | wall (s) | verdict | error vs reference | max \\|ρ/ρ₀−1\\| | KE drift | NaN in output |\n|---|---|---|---|---|---|---|---|---|---|---|";

/// The errors of a row, compactly (`ghia_u_rel_l2 4.15 %`).
fn errors_cell(e: &BTreeMap<String, f64>) -> String {
    if e.is_empty() {
        return "—".to_owned();
    }
    e.iter()
        .map(|(k, v)| format!("{k} {:.3} %", 100.0 * v))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One markdown table line.
pub fn row_markdown(r: &StressRow) -> String {
    let verdict = match &r.reason {
        Some(why) => format!("{}: {}", r.status, why.replace('|', "\\|")),
        None => r.status.clone(),
    };
    let ke = r
        .kinetic_energy
        .filter(|_| r.scenario == "long")
        .map_or("—".to_owned(), |k| format!("{:+.2e}", k.drift));
    let nan = if r.non_finite_output.is_empty() {
        "no".to_owned()
    } else {
        format!("**yes**: {}", r.non_finite_output.join(", "))
    };
    let note = if r.note.is_empty() {
        String::new()
    } else {
        format!(" — {}", r.note)
    };
    format!(
        "| {} | {}: {}{} | {} + {} | {} | {:.4e} | {:.1} | {} | {} | {:.3e} | {} | {} |",
        r.scenario,
        r.case,
        r.edits,
        note,
        r.fluid_particles,
        r.boundary_particles,
        r.steps,
        r.simulated_time,
        r.wall_seconds,
        verdict,
        errors_cell(&r.errors),
        r.max_density_deviation,
        ke,
        nan
    )
}

/// `stress.md`: the table, then the sweep and jitter summaries.
pub fn markdown(r: &StressReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "# tait stress{}\n\n{TABLE_HEADER}\n",
        if r.quick { " --quick" } else { "" }
    ));
    for row in &r.rows {
        s.push_str(&row_markdown(row));
        s.push('\n');
    }
    if !r.cfl.is_empty() {
        s.push_str("\n## CFL sweep\n\n| case | largest stable dt_factor | smallest diverged | reason |\n|---|---|---|---|\n");
        for c in &r.cfl {
            s.push_str(&format!(
                "| {} | {} | {} | {} |\n",
                c.case,
                c.largest_stable
                    .map_or("none".to_owned(), |f| f.to_string()),
                c.first_diverged
                    .map_or("none tried diverged".to_owned(), |f| f.to_string()),
                c.reason.as_deref().unwrap_or("—").replace('|', "\\|")
            ));
        }
    }
    if !r.jitter.is_empty() {
        s.push_str("\n## Perturbed starts (±0.1·dx)\n\n| case | seed | error | unjittered (end-window mean / final) | jittered (mean / final) | \\|Δ mean\\| | tolerance (½ range) | same answer |\n|---|---|---|---|---|---|---|---|\n");
        for j in &r.jitter {
            s.push_str(&format!(
                "| {} | {} | {} | {:.3} % / {:.3} % | {:.3} % / {:.3} % | {:.3} % | {:.3} % | {} |\n",
                j.case,
                j.seed,
                j.error,
                100.0 * j.unjittered,
                100.0 * j.unjittered_final,
                100.0 * j.jittered,
                100.0 * j.jittered_final,
                100.0 * j.difference,
                100.0 * j.tolerance,
                if j.same_answer { "yes" } else { "**no**" }
            ));
        }
    }
    s.push_str(&format!(
        "\nNaN in any output: {}\n",
        if r.nan_free { "none" } else { "**yes**" }
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every case the suite would run passes the case checks (a variant that switches a scheme
    /// must switch off what the new scheme rejects, e.g. the TVF cavities' `closed_volume`).
    #[test]
    fn every_stress_case_is_a_valid_case() {
        let mut cases: Vec<(String, Case)> = Vec::new();
        for quick in [true, false] {
            for (name, c, what) in cfl_cases(quick).expect("cfl") {
                cases.push((format!("cfl {name} {what}"), c));
            }
            let plans = long_runs(quick)
                .expect("long")
                .into_iter()
                .chain(jitter_plans(quick).expect("jitter").into_iter().flatten())
                .chain(high_re(quick).expect("high_re"))
                .chain(seed_plans(quick).expect("seed"));
            for p in plans {
                cases.push((format!("{} {}", p.scenario, p.edits), p.case));
            }
        }
        assert!(cases.len() > 20, "{}", cases.len());
        for (what, c) in &cases {
            let errors = crate::cases::validate::validate(c);
            assert!(errors.is_empty(), "{what}: {errors:?}");
        }
    }
}
