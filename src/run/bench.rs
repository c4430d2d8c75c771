//! Measurements kept in the repository (`tait bench …`): medians of repeated runs, side by side
//! in one process, so ratios are meaningful on a noisy machine.

use super::suite::{PlannedRow, RowObserver, SuiteProgress};
use super::{run_case, RunOptions, Summary};
use crate::cases::model::SteadySolver;
use crate::cases::{parse_case, shipped::shipped};
use crate::sph::observer::{CancelToken, NoObserver};
use std::path::Path;

/// One line of the steady-heat comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SteadyHeatRow {
    pub nx: u32,
    pub particles: usize,
    pub direct_seconds: f64,
    pub direct_iterations: u64,
    pub march_seconds: f64,
    pub march_steps: u64,
    /// max |T_direct − T_march| over inner particles, °C.
    pub max_difference: f64,
    pub rms_error_direct: f64,
    pub rms_error_march: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The heat plate solved directly (CG) and by marching to the same tolerance, at each `nx`,
/// `repeat` times each (interleaved), reporting medians.
pub fn steady_heat(
    sizes: &[u32],
    repeat: usize,
    out: &Path,
    progress: &mut dyn SuiteProgress,
) -> Result<Vec<SteadyHeatRow>, String> {
    let json = shipped("heat_plate").ok_or("heat_plate is not shipped")?;
    let repeat = repeat.max(1);
    let mut cases = Vec::new();
    for &nx in sizes {
        let mut base = parse_case(json).map_err(|e| e.to_string())?;
        base.resolution.nx = Some(nx);
        base.output.vtk = false;
        base.output.residual_every = 1000;
        let mut march = base.clone();
        march.run.steady_solver = SteadySolver::March;
        cases.push((nx, base, march));
    }
    // The march dominates a row's cost.
    let plan: Vec<PlannedRow> = cases
        .iter()
        .map(|(nx, _, march)| PlannedRow::of_case(format!("heat plate {nx}²"), march, repeat))
        .collect();
    progress.planned(&plan);
    let mut rows = Vec::new();
    for (k, (nx, base, march)) in cases.into_iter().enumerate() {
        progress.row_started(k);
        let (mut td, mut tm) = (Vec::new(), Vec::new());
        let mut last: Option<(Summary, Summary)> = None;
        for r in 0..repeat {
            let mut go = |c: &crate::cases::Case, sub: &str, part: usize| {
                run_case(
                    c,
                    &RunOptions::new(out.join(format!("{}_{nx}_{sub}", c.name))),
                    &mut RowObserver::part(progress, k, part, 2 * repeat),
                    &CancelToken::new(),
                )
                .map_err(|e| e.to_string())
            };
            let d = go(&base, "direct", 2 * r)?;
            let m = go(&march, "march", 2 * r + 1)?;
            td.push(d.wall_seconds);
            tm.push(m.wall_seconds);
            last = Some((d, m));
        }
        progress.row_finished(k);
        let Some((d, m)) = last else { continue };
        let read = |sub: &str| {
            crate::io::json::read_final_json(
                &out.join(format!("heat_plate_{nx}_{sub}"))
                    .join("final.json"),
            )
            .map_err(|e| e.to_string())
        };
        let (fd, fm) = (read("direct")?, read("march")?);
        let (a, b) = (
            fd.field("T").ok_or("no T")?.values.clone(),
            fm.field("T").ok_or("no T")?.values.clone(),
        );
        let max_difference = (0..d.particles.fluid)
            .map(|i| (a[i] - b[i]).abs())
            .fold(0.0, f64::max);
        rows.push(SteadyHeatRow {
            nx,
            particles: d.particles.fluid,
            direct_seconds: median(td),
            direct_iterations: d.steps,
            march_seconds: median(tm),
            march_steps: m.steps,
            max_difference,
            rms_error_direct: d.errors.get("rms_T").copied().unwrap_or(f64::NAN),
            rms_error_march: m.errors.get("rms_T").copied().unwrap_or(f64::NAN),
        });
    }
    Ok(rows)
}

/// One point of the run-time-against-error sweep.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AccuracyRow {
    pub case: String,
    /// Particles across the domain.
    pub n: u32,
    pub fluid_particles: usize,
    pub boundary_particles: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    /// Name of the error in `summary.errors`.
    pub error_name: String,
    pub error: f64,
    pub status: String,
}

/// A case swept over resolutions, scored by one of its errors.
pub struct Sweep {
    pub case: &'static str,
    pub error: &'static str,
    pub sizes: &'static [u32],
}

/// The default sweep: every case with a reference solution (`n` is the case's `nx`: particles
/// across the domain's width — for the channels the width is 1/5 of the height, so 4/8/16 across
/// x are 30/40/80 across the channel). A size that fails to build or run is a row with status
/// `failed: …`, and the sweep goes on.
pub fn default_sweeps() -> Vec<Sweep> {
    vec![
        Sweep {
            case: "heat_plate",
            error: "rms_T",
            sizes: &[25, 50, 100, 200],
        },
        Sweep {
            case: "lid_driven_cavity",
            error: "ghia_u_rel_l2",
            sizes: &[25, 35, 50, 100],
        },
        Sweep {
            case: "taylor_green",
            error: "peak_speed_decay_rel",
            sizes: &[25, 50, 100],
        },
        Sweep {
            case: "poiseuille",
            error: "steady_linf_rel",
            // The periodic x period must hold two kernel supports (6 dx for the quintic at
            // h = dx), so 6 across x is the coarsest.
            sizes: &[6, 8, 16],
        },
    ]
}

/// Runs each sweep (optionally only those whose case contains `only`), reporting each row as it
/// finishes, and writes `accuracy.csv`, `accuracy.json` and `accuracy.svg` under `out`; the runs'
/// results folders go under `runs`.
pub fn accuracy(
    sweeps: &[Sweep],
    only: Option<&str>,
    out: &Path,
    runs: &Path,
    progress: &mut dyn SuiteProgress,
    mut on_row: impl FnMut(&AccuracyRow),
) -> Result<Vec<AccuracyRow>, String> {
    let mut planned = Vec::new();
    for sw in sweeps {
        if only.is_some_and(|o| !sw.case.contains(o)) {
            continue;
        }
        let json = shipped(sw.case).ok_or_else(|| format!("no shipped case {}", sw.case))?;
        for &n in sw.sizes {
            let mut c = parse_case(json).map_err(|e| e.to_string())?;
            c.resolution.nx = Some(n);
            c.resolution.dx = None;
            c.output.vtk = false;
            planned.push((sw, n, c));
        }
    }
    let plan: Vec<PlannedRow> = planned
        .iter()
        .map(|(sw, n, c)| PlannedRow::of_case(format!("{} n = {n}", sw.case), c, 1))
        .collect();
    progress.planned(&plan);
    let mut rows = Vec::new();
    for (k, (sw, n, c)) in planned.into_iter().enumerate() {
        progress.row_started(k);
        let result = run_case(
            &c,
            &RunOptions::new(runs.join(format!("{}_{n}", c.name))),
            &mut RowObserver::new(progress, k),
            &CancelToken::new(),
        );
        progress.row_finished(k);
        let s = match result {
            Ok(s) => s,
            Err(e) => {
                let row = AccuracyRow {
                    case: sw.case.to_owned(),
                    n,
                    fluid_particles: 0,
                    boundary_particles: 0,
                    steps: 0,
                    wall_seconds: f64::NAN,
                    particle_steps_per_second: f64::NAN,
                    error_name: sw.error.to_owned(),
                    error: f64::NAN,
                    status: format!("failed: {e}"),
                };
                on_row(&row);
                rows.push(row);
                continue;
            }
        };
        let row = AccuracyRow {
            case: sw.case.to_owned(),
            n,
            fluid_particles: s.particles.fluid,
            boundary_particles: s.particles.boundary,
            steps: s.steps,
            wall_seconds: s.wall_seconds,
            particle_steps_per_second: s.particle_steps_per_second,
            error_name: sw.error.to_owned(),
            error: s.errors.get(sw.error).copied().unwrap_or(f64::NAN),
            status: s.status.to_string(),
        };
        on_row(&row);
        rows.push(row);
    }
    let io = |e: crate::io::IoError| e.to_string();
    crate::io::csv::write_csv_labeled(
        &out.join("accuracy.csv"),
        &[
            "case",
            "n",
            "fluid_particles",
            "boundary_particles",
            "steps",
            "wall_seconds",
            "particle_steps_per_second",
            "error",
        ],
        rows.iter().map(|r| {
            (
                r.case.clone(),
                vec![
                    r.n as f64,
                    r.fluid_particles as f64,
                    r.boundary_particles as f64,
                    r.steps as f64,
                    r.wall_seconds,
                    r.particle_steps_per_second,
                    r.error,
                ],
            )
        }),
    )
    .map_err(io)?;
    crate::io::json::write_json(&out.join("accuracy.json"), &rows).map_err(io)?;
    let mut series: Vec<crate::io::plot::Series> = Vec::new();
    // Failed rows (no time, no error) stay in the CSV/JSON and out of the log–log plot.
    for r in rows
        .iter()
        .filter(|r| r.error.is_finite() && r.wall_seconds > 0.0)
    {
        let label = format!("Tait {} ({})", r.case, r.error_name);
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push((r.wall_seconds, r.error)),
            None => series.push(crate::io::plot::Series {
                label,
                points: vec![(r.wall_seconds, r.error)],
            }),
        }
    }
    crate::io::plot::write_loglog_svg(
        &out.join("accuracy.svg"),
        "Run time against error",
        "wall time, s (2 cores)",
        "error (case's measure)",
        &series,
    )
    .map_err(io)?;
    Ok(rows)
}

/// What [`plan`] times the planned path against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum PlanBaseline {
    /// Every optional term computed with the scene's zero coefficients
    /// ([`crate::sph::fluid::Plan::all_terms`]).
    AllTerms,
    /// The planned terms, but the symplectic drift's continuity sweep finding its pairs itself
    /// instead of reading the momentum sweep's ([`FluidSim::without_pair_cache`](crate::sph::fluid::FluidSim::without_pair_cache)).
    NoPairCache,
}

impl PlanBaseline {
    pub fn name(self) -> &'static str {
        match self {
            Self::AllTerms => "all-terms",
            Self::NoPairCache => "no-pair-cache",
        }
    }
}

/// One line of the planned-against-baseline comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PlanRow {
    pub case: String,
    /// The planned scheme, as the run reports it.
    pub planned: String,
    pub particles: usize,
    pub steps: u64,
    /// Median wall time of the planned path, s.
    pub planned_seconds: f64,
    /// What the planned path ran against.
    pub baseline: PlanBaseline,
    /// Median wall time of the baseline path, s.
    pub baseline_seconds: f64,
    /// baseline / planned.
    pub speedup: f64,
    /// Largest difference of any position or field between the two final states (0: the
    /// extra terms added exact zeros, or the cache changed no bit).
    pub max_difference: f64,
}

/// Times `steps` steps of each fluid case on the planned path and on the `baseline` path,
/// alternating (`repeat` runs each, medians), and checks both end in the same state.
pub fn plan(
    cases: &[String],
    steps: u64,
    repeat: usize,
    baseline: PlanBaseline,
    progress: &mut dyn SuiteProgress,
) -> Result<Vec<PlanRow>, String> {
    use std::time::Instant;
    let repeat = repeat.max(1);
    let loaded = cases
        .iter()
        .map(|name| {
            let mut c = load_or_file(name)?;
            c.run.max_steps = steps;
            Ok((name, c))
        })
        .collect::<Result<Vec<_>, String>>()?;
    let costs: Vec<PlannedRow> = loaded
        .iter()
        .map(|(name, c)| PlannedRow::of_case(name.as_str(), c, 2 * repeat))
        .collect();
    progress.planned(&costs);
    let mut rows = Vec::new();
    for (k, (name, case)) in loaded.into_iter().enumerate() {
        progress.row_started(k);
        // The case's own residual sampling, exactly `steps` steps, no stop rule, no output.
        let ctl = crate::sph::runner::Control {
            t_end: None,
            steady_tolerance: None,
            max_steps: steps,
            snapshot_interval: None,
            snapshot_every: 0,
            ..super::control(&case)
        };
        let (mut tp, mut ta) = (Vec::new(), Vec::new());
        let mut finals = [None, None];
        let mut planned = String::new();
        let mut particles = 0;
        for r in 0..repeat {
            for (slot, all) in [false, true].into_iter().enumerate() {
                let mut sim = super::fluid::build_sim(&case).map_err(|e| e.to_string())?;
                if let crate::cases::model::Physics::Fluid(spec) = &case.physics {
                    sim.configure_residuals(case.output.residual_every, spec.reference_velocity);
                }
                if all {
                    match baseline {
                        PlanBaseline::AllTerms => sim.use_all_terms(),
                        PlanBaseline::NoPairCache => sim.without_pair_cache(),
                    }
                } else {
                    planned = sim.plan().describe(sim.params());
                    particles = sim.fluid_count() + sim.boundary_count();
                }
                let started = Instant::now();
                let mut obs = RowObserver::part(progress, k, 2 * r + slot, 2 * repeat);
                let info = super::run_info(
                    &case,
                    super::ParticleCounts {
                        fluid: sim.fluid_count(),
                        boundary: sim.boundary_count(),
                    },
                    &planned,
                    crate::sph::fluid::RESIDUAL_NAMES
                        .iter()
                        .map(|s| s.to_string())
                        .collect(),
                );
                let (term, _) =
                    crate::sph::runner::run(&mut sim, &info, &ctl, &mut obs, &CancelToken::new());
                let secs = started.elapsed().as_secs_f64();
                if term.steps != steps {
                    return Err(format!(
                        "{name}: stopped after {} of {steps} steps: {:?} {}",
                        term.steps,
                        term.status,
                        term.reason.unwrap_or_default()
                    ));
                }
                if all { &mut ta } else { &mut tp }.push(secs);
                finals[slot] = Some(sim.snapshot(sim.steps(), sim.time()));
            }
        }
        progress.row_finished(k);
        let (Some(a), Some(b)) = (&finals[0], &finals[1]) else {
            return Err("no run".into());
        };
        let diff = a.max_difference(b);
        let (p, al) = (median(tp), median(ta));
        rows.push(PlanRow {
            case: case.name.clone(),
            planned,
            particles,
            steps,
            planned_seconds: p,
            baseline,
            baseline_seconds: al,
            speedup: al / p,
            max_difference: diff,
        });
    }
    Ok(rows)
}

fn load(name: &str) -> Result<crate::cases::Case, String> {
    let text = shipped(name).ok_or_else(|| format!("no shipped case named {name}"))?;
    parse_case(text).map_err(|e| format!("{name}: {e}"))
}

/// What [`checkpoint`] measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CheckpointRow {
    pub case: String,
    /// Fluid + boundary particles.
    pub particles: usize,
    /// Steps of each timed run.
    pub steps: u64,
    /// Size of one checkpoint file, bytes, and per particle.
    pub checkpoint_bytes: u64,
    pub bytes_per_particle: f64,
    /// Median time to encode, checksum and write one atomically (temp, fsync, rename, fsync of
    /// the folder), s: the writer thread's work.
    pub write_seconds: f64,
    /// Median time to read, verify and decode one, s.
    pub read_seconds: f64,
    /// Median wall time of a resume: build the scene, load the checkpoint, restore the state,
    /// and end at once (a continuation to the checkpoint's own time), s.
    pub resume_seconds: f64,
    /// Medians of the timed runs without checkpoints and with one every `interval` s, s.
    pub off_seconds: f64,
    pub on_seconds: f64,
    pub interval: f64,
    /// Checkpoints the run with them wrote (median run).
    pub written: u64,
    /// (on − off) / written: what one checkpoint costs the run, copy and the writer thread's
    /// share of the cores together, s.
    pub cost_per_checkpoint: f64,
    /// That cost as a fraction of run time at one checkpoint every 60 s (the default).
    pub overhead_at_60s: f64,
}

/// Measures checkpoints on `name` (a shipped case or file) run for `t_end` simulated seconds:
/// size, write, read and resume time, and the overhead — `repeat` alternating runs without
/// checkpoints and with one every `interval` s of wall time (amplified from the default 60 s
/// so the difference stands above the noise; the overhead at 60 s is the per-checkpoint cost
/// over 60 s).
pub fn checkpoint(
    name: &str,
    t_end: f64,
    interval: f64,
    repeat: usize,
    work: &Path,
    progress: &mut dyn SuiteProgress,
) -> Result<CheckpointRow, String> {
    use std::time::Instant;
    let mut case = load_or_file(name)?;
    case.run.stop = crate::cases::model::StopRule::Time;
    case.run.t_end = Some(t_end);
    case.output.vtk = false;
    case.output.snapshot_interval = None;
    case.output.snapshot_every = 0;
    let repeat = repeat.max(1);
    // Rows: each repetition (a run without and one with checkpoints), then the reads, writes
    // and resumes.
    let mut costs: Vec<PlannedRow> = (0..repeat)
        .map(|r| PlannedRow::of_case(format!("{} run pair {}", case.name, r + 1), &case, 2))
        .collect();
    costs.push(PlannedRow {
        label: format!("{}: read, write, resume", case.name),
        particle_steps: 1.0,
        seconds: 0.0,
    });
    progress.planned(&costs);
    let run = |c: &crate::cases::Case,
               dir: &Path,
               start: super::Start,
               obs: &mut dyn crate::sph::observer::Observer| {
        let _ = std::fs::remove_dir_all(dir);
        let opts = RunOptions {
            start,
            ..RunOptions::new(dir)
        };
        run_case(c, &opts, obs, &CancelToken::new()).map_err(|e| e.to_string())
    };
    let (mut off, mut on, mut written) = (Vec::new(), Vec::new(), Vec::new());
    let (dir_off, dir_on) = (work.join("off"), work.join("on"));
    let mut steps = 0;
    let mut particles = 0;
    for r in 0..repeat {
        progress.row_started(r);
        let mut c = case.clone();
        c.output.checkpoint_interval = None;
        let mut obs = RowObserver::part(progress, r, 0, 2);
        let s: Summary = run(&c, &dir_off, super::Start::Fresh, &mut obs)?;
        off.push(s.wall_seconds);
        steps = s.steps;
        particles = s.particles.fluid + s.particles.boundary;
        c.output.checkpoint_interval = Some(interval);
        c.output.keep_checkpoints = true;
        let mut obs = RowObserver::part(progress, r, 1, 2);
        let s = run(&c, &dir_on, super::Start::Fresh, &mut obs)?;
        on.push(s.wall_seconds);
        written.push(s.checkpoints_written.unwrap_or(0) as f64);
        progress.row_finished(r);
    }
    progress.row_started(repeat);
    // The last run's newest periodic checkpoint: size, read, write, resume.
    let newest = crate::io::checkpoint::list(&dir_on.join(super::checkpoint::DIR))
        .map_err(|e| e.to_string())?
        .pop()
        .ok_or("the run with checkpoints wrote none: raise t_end or lower the interval")?
        .1;
    let bytes = std::fs::read(&newest).map_err(|e| e.to_string())?;
    let (mut reads, mut writes, mut resumes) = (Vec::new(), Vec::new(), Vec::new());
    let scratch = work.join("scratch");
    std::fs::create_dir_all(&scratch).map_err(|e| e.to_string())?;
    let mut at_time = 0.0;
    for k in 0..5 {
        let t0 = Instant::now();
        let rec = super::checkpoint::load_file(&newest).map_err(|e| e.to_string())?;
        reads.push(t0.elapsed().as_secs_f64());
        at_time = rec.checkpoint.runner.time;
        let t0 = Instant::now();
        crate::io::checkpoint::write(&scratch, k, &rec, 2).map_err(|e| e.to_string())?;
        writes.push(t0.elapsed().as_secs_f64());
    }
    for _ in 0..3 {
        let mut c = case.clone();
        c.run.t_end = Some(at_time);
        c.output.checkpoint_interval = None;
        let t0 = Instant::now();
        run(
            &c,
            &work.join("resumed"),
            super::Start::Continue {
                checkpoint: newest.clone(),
                source: "bench".into(),
            },
            &mut NoObserver,
        )?;
        resumes.push(t0.elapsed().as_secs_f64());
    }
    progress.row_finished(repeat);
    let (off_s, on_s, n) = (median(off), median(on), median(written));
    let cost = if n > 0.0 { (on_s - off_s) / n } else { 0.0 };
    Ok(CheckpointRow {
        case: case.name.clone(),
        particles,
        steps,
        checkpoint_bytes: bytes.len() as u64,
        bytes_per_particle: bytes.len() as f64 / particles.max(1) as f64,
        write_seconds: median(writes),
        read_seconds: median(reads),
        resume_seconds: median(resumes),
        off_seconds: off_s,
        on_seconds: on_s,
        interval,
        written: n as u64,
        cost_per_checkpoint: cost,
        overhead_at_60s: cost / 60.0,
    })
}

/// A shipped case by name, else a case file.
fn load_or_file(name: &str) -> Result<crate::cases::Case, String> {
    if shipped(name).is_some() {
        return load(name);
    }
    let text = std::fs::read_to_string(name).map_err(|e| format!("{name}: {e}"))?;
    parse_case(&text).map_err(|e| format!("{name}: {e}"))
}
