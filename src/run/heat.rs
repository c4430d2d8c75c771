//! Heat cases: build the conduction scene, choose how to solve it, score it.
//!
//! The plan is chosen once, before any step: a case that asks only for the steady state is solved
//! directly (conjugate gradient on the assembled SPH operator) unless it says `"march"` or its
//! operator is not symmetric (Brookshaw's form with non-uniform conductivity), in which case it is
//! marched with explicit Euler until the residual falls below the tolerance.

use super::{CheckReport, Outcome, ParticleCounts, RunError};
use crate::cases::build::{heat_setup, spacing};
use crate::cases::heat::HeatSpec;
use crate::cases::model::{Case, SteadySolver, StopRule};
use crate::cases::reference::heat_plate;
use crate::sph::checkpoint::{Checkpoint, Resume, SchemeState};
use crate::sph::heat::HeatProblem;
use crate::sph::observer::{CancelToken, Observer};
use crate::sph::runner;
use std::f64::consts::PI;
use std::path::Path;

/// Default fraction of the explicit-Euler limit a heat step takes.
pub const HEAT_DT_FACTOR: f64 = 0.9;

/// Steps `check` assumes for a conjugate-gradient solve: CG needs ~√κ·ln(2/tol) iterations;
/// the SPH Laplacian's condition number grows like (L/dx)².
pub(crate) fn cg_iterations(n_across: f64, tol: f64) -> u64 {
    (n_across * (2.0 / tol).ln() / 2.0).ceil() as u64
}

fn build(case: &Case, spec: &HeatSpec) -> Result<HeatProblem, RunError> {
    HeatProblem::new(
        heat_setup(case, spec),
        case.run.dt_factor.unwrap_or(HEAT_DT_FACTOR),
    )
    .map_err(|e| RunError::Setup(e.to_string()))
}

fn direct(case: &Case, p: &HeatProblem) -> bool {
    case.run.stop == StopRule::Steady
        && case.run.steady_solver == SteadySolver::Direct
        && p.is_symmetric()
}

fn method(case: &Case, spec: &HeatSpec, p: &HeatProblem) -> String {
    let op = format!(
        "SPH conduction ({}, {} walls, {} h/dx={})",
        spec.laplacian.as_str(),
        spec.walls.as_str(),
        case.kernel.kind.name(),
        case.kernel.h_over_dx
    );
    if direct(case, p) {
        format!("steady heat: conjugate gradient on the {op}")
    } else {
        format!("heat: explicit Euler on the {op}")
    }
}

pub fn check(case: &Case, spec: &HeatSpec) -> Result<CheckReport, RunError> {
    let p = build(case, spec)?;
    let n = p.len();
    let across = case.domain.length_scale() / spacing(case);
    let alpha = spec.material.diffusivity();
    let steps = if direct(case, &p) {
        cg_iterations(across, case.run.steady_tolerance)
    } else {
        let t = match (case.run.stop, case.run.t_end) {
            (StopRule::Time, Some(t)) => t,
            (StopRule::Steady, te) => {
                // The slowest mode decays like exp(−απ²(1/a² + 1/b²)t).
                let (a, b) = (case.domain.width(), case.domain.height());
                let lambda = alpha * PI * PI * (1.0 / (a * a) + 1.0 / (b * b));
                let t = (1.0 / case.run.steady_tolerance).ln() / lambda;
                te.map_or(t, |te| te.min(t))
            }
            (StopRule::Time, None) => 0.0,
        };
        ((t / p.dt()).ceil() as u64).min(case.run.max_steps)
    };
    let ps = n as f64 * steps as f64;
    let total = n + p.boundary_len();
    let scheme = if direct(case, &p) {
        super::Scheme::HeatDirect
    } else {
        super::Scheme::HeatMarch
    };
    let (snaps, rows) = super::output_counts(case, steps, direct(case, &p));
    Ok(CheckReport {
        case: case.name.clone(),
        method: method(case, spec, &p),
        particles: ParticleCounts {
            fluid: n,
            boundary: p.boundary_len(),
        },
        particles_total: total,
        estimated_memory_bytes: super::memory_bytes(scheme, total as u64),
        estimated_output_bytes: super::output_bytes(
            scheme,
            &case.output,
            total as u64,
            snaps,
            rows,
        ),
        dt: if direct(case, &p) { 0.0 } else { p.dt() },
        dt_limit: if direct(case, &p) {
            "steady"
        } else {
            "conduction"
        }
        .to_owned(),
        estimated_steps: steps,
        estimated_particle_steps: ps,
        estimated_seconds: scheme.seconds(ps, 0.0),
    })
}

/// Runs the heat case, from `resume` = (a checkpoint, whether it starts a new folder) when
/// given (marched runs only: a direct steady solve takes no checkpoints).
pub fn run(
    case: &Case,
    spec: &HeatSpec,
    _dir: &Path,
    obs: &mut dyn Observer,
    cancel: &CancelToken,
    resume: Option<(Checkpoint, bool)>,
) -> Result<Outcome, RunError> {
    let mut p = build(case, spec)?;
    let particles = ParticleCounts {
        fluid: p.len(),
        boundary: p.boundary_len(),
    };
    let method = method(case, spec, &p);
    let info = super::run_info(case, particles, &method, vec!["dTdt_max".to_owned()]);
    if !p.is_symmetric() && case.run.stop == StopRule::Steady {
        obs.on_log("operator is not symmetric (non-uniform conductivity with Brookshaw's form): marching to steady state instead of conjugate gradient");
    }
    let ctl = super::control(case);
    let (termination, last) = if direct(case, &p) {
        runner::run(&mut p.steady_solve(), &info, &ctl, obs, cancel)
    } else {
        let from = match resume {
            None => None,
            Some((ck, first_snapshot)) => {
                p.restore_state(match ck.scheme {
                    SchemeState::Heat(s) => s,
                    other => {
                        return Err(RunError::Setup(format!(
                            "a heat case cannot continue a {} checkpoint",
                            other.kind()
                        )))
                    }
                })
                .map_err(|e| RunError::Setup(format!("resuming from the checkpoint: {e}")))?;
                Some(Resume {
                    state: ck.runner,
                    first_snapshot,
                })
            }
        };
        runner::run_from(&mut p, &info, &ctl, obs, cancel, from)
    };
    let errors = errors(case, spec, &last);
    Ok(Outcome {
        termination,
        last,
        particles,
        method,
        errors,
        events: std::collections::BTreeMap::new(),
    })
}

/// The errors of a heat state against the plate's exact solution, as the summary reports them:
/// steady for `run.stop = steady`, else the transient at the state's time (°C, see
/// [`heat_plate::score`]); for a 3D case, the cube's steady series
/// ([`crate::cases::reference::heat_cube::score`]). The live score ([`super::live::live_score`]) calls this too.
pub(crate) fn errors(
    case: &Case,
    spec: &HeatSpec,
    snap: &crate::sph::snapshot::Snapshot,
) -> std::collections::BTreeMap<String, f64> {
    if case.domain.dim() == 3 {
        return crate::cases::reference::heat_cube::score(case, spec, snap);
    }
    let steady = case.run.stop == StopRule::Steady;
    heat_plate::score(case, spec, snap, steady, spacing(case))
}

/// The particle counts [`crate::cases::build::heat_setup`] produces, without laying anything
/// out: the lattice's rows × columns (× planes in 3D; or the seed layout's n × m inner and
/// 2(n + m) wall particles), and for antisymmetric ghosts, per inner particle one mirror per wall
/// within the kernel's reach and one image per pair (in 3D, triple) of them. The rows, columns
/// and planes within reach are counted with the builder's own comparisons, O(reach/dx) work,
/// O(1) memory.
pub(crate) fn count_particles(case: &Case, spec: &HeatSpec) -> ParticleCounts {
    use crate::cases::heat::WallTreatment;
    let d = case.domain;
    match spec.walls {
        WallTreatment::Seed => {
            let n = case.resolution.nx.unwrap_or(20) as u64;
            let dx = d.width() / (n as f64 + 1.0);
            let m = ((d.height() / dx).round() as u64).saturating_sub(1).max(1);
            ParticleCounts {
                fluid: n.saturating_mul(m) as usize,
                boundary: (2 * (n + m)) as usize,
            }
        }
        WallTreatment::AntisymmetricGhosts => {
            let dx = spacing(case);
            let depth =
                case.kernel.kind.support() * crate::cases::build::smoothing_length(case, dx);
            // Rows (columns, planes) whose centre is within `depth` of the low / high wall, with
            // the expressions `lattice` and `mirror_ghosts` evaluate.
            let near = |n: u64, lo: f64, hi: f64| -> u64 {
                let mut c = 0;
                let mut j = 0;
                while j < n && (lo + (j as f64 + 0.5) * dx) - lo < depth {
                    c += 1;
                    j += 1;
                }
                let mut j = n;
                while j > 0 && hi - (lo + ((j - 1) as f64 + 0.5) * dx) < depth {
                    c += 1;
                    j -= 1;
                }
                c
            };
            // The images of a particle are every combination of "itself or its mirror across
            // a wall within reach" per axis, so the particles with their images number
            // Π_axes (n + near) and the ghosts that minus the Π n particles themselves.
            let (mut all, mut inner) = (1u64, 1u64);
            for k in 0..d.dim() {
                let n = ((d.max[k] - d.min[k]) / dx).round().max(0.0) as u64;
                all = all.saturating_mul(n.saturating_add(near(n, d.min[k], d.max[k])));
                inner = inner.saturating_mul(n);
            }
            ParticleCounts {
                fluid: inner as usize,
                boundary: (all - inner) as usize,
            }
        }
    }
}
