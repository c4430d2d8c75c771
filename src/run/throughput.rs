//! `tait bench throughput`: cost of one full fluid step against N, threads and memory.
//!
//! Each size runs in its own child process of the same binary (`--single NX`, hidden), so its
//! peak resident memory (`VmHWM` in `/proc/self/status`) belongs to that size alone. The child
//! builds the scene once, then for every thread count (a rayon pool of exactly that size) warms
//! up and times a fixed number of steps, `repeat` times, the thread counts interleaved so that a
//! change in machine load hits them alike; the parent takes medians, fits the cost slope and
//! writes `throughput.{csv,json,svg}`.
//!
//! A step here is the run loop's ([`runner::run_quiet`]) with no observer and residual sampling
//! off: the stable Δt (a pass over the particles), the integrator's step (neighbour search,
//! every physics pass, the wall update) and the divergence check. A case run adds residual
//! sampling every `output.residual_every` steps and the observers' reports.

use crate::cases::Case;
use crate::sph::fluid::{Compiled, FluidSim};
use crate::sph::observer::Status;
use crate::sph::runner;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// DualSPHysics' 2D dam break (dp = 0.01 m, t = 0 → 0.05 s, CFL 0.2): particles (fluid and
/// boundary), steps, and particle-steps/s at 1 and 2 threads, as quoted in issue 5.
pub const DUALSPHYSICS_PARTICLES: f64 = 21_001.0;
pub const DUALSPHYSICS_STEPS: f64 = 1_571.0;
pub const DUALSPHYSICS_T_END: f64 = 0.05;
pub const DUALSPHYSICS_RATE: [(usize, f64); 2] = [(1, 1.06e6), (2, 1.46e6)];

/// What one child process is asked to measure.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SingleSpec {
    /// Particles across the domain (`None`: the case's own resolution).
    pub nx: Option<u32>,
    pub threads: Vec<usize>,
    pub repeat: usize,
    /// Particle-steps per timed repetition; the step count is this over N (at least 3).
    pub particle_steps: f64,
    /// Run from t = 0 to the case's `run.t_end` (rebuilt for every repetition) instead of a
    /// fixed number of steps.
    pub to_end: bool,
}

/// The timings of one thread count in one child.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ThreadTiming {
    pub threads: usize,
    pub warmup_steps: u64,
    /// Steps per timed repetition (the last repetition's, for `to_end`).
    pub steps: u64,
    /// Wall time of each repetition, s.
    pub seconds: Vec<f64>,
    /// Median over repetitions of the wall time per step, s.
    pub median_seconds_per_step: f64,
}

/// What a child process reports (one JSON line on stdout).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SingleResult {
    pub case: String,
    pub nx: Option<u32>,
    pub fluid: usize,
    pub boundary: usize,
    /// The case's `run.t_end`, s.
    pub t_end: Option<f64>,
    /// Peak resident set (VmHWM) once the scene is built and before the first step, KiB.
    pub hwm_after_build_kib: u64,
    /// Peak resident set at the end of the child, KiB.
    pub hwm_kib: u64,
    pub timings: Vec<ThreadTiming>,
}

impl SingleResult {
    pub fn particles(&self) -> usize {
        self.fluid + self.boundary
    }
}

/// The value in KiB of a `Key:   123 kB` line of `/proc/<pid>/status`.
pub fn parse_status_kib(status: &str, key: &str) -> Option<u64> {
    status.lines().find_map(|l| {
        let rest = l.strip_prefix(key)?.strip_prefix(':')?;
        let mut it = rest.split_whitespace();
        let v: u64 = it.next()?.parse().ok()?;
        match it.next() {
            Some("kB") | None => Some(v),
            _ => None,
        }
    })
}

/// This process's peak resident set, KiB (0 where /proc is not available).
pub fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| parse_status_kib(&s, "VmHWM"))
        .unwrap_or(0)
}

/// Least-squares slope of ln y against ln x (`None` with fewer than two distinct x).
pub fn loglog_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The median over repetitions of `fewest[r] / this[r]`: each repetition's time at the fewest
/// threads over the same repetition's time at this row's count. The two run back to back in
/// one repetition, so a drift of the host's speed between repetitions hits both alike, where
/// the ratio of the two medians can pair a fast repetition with a slow one. NaN without a
/// common repetition.
fn median_paired_ratio(fewest: &[f64], this: &[f64]) -> f64 {
    median(fewest.iter().zip(this).map(|(f, t)| f / t).collect())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

fn sized(case: &Case, nx: Option<u32>) -> Case {
    let mut c = case.clone();
    if let Some(n) = nx {
        c.resolution.nx = Some(n);
        c.resolution.dx = None;
    }
    c
}

/// Drives `sim` through the run loop ([`runner::run_quiet`]) for `more` steps or to `t_end`, s:
/// what a run does per step with its observers and residual sampling left out.
/// Returns the steps taken; a run that ends any other way is an error naming why.
fn drive<const D: usize>(
    sim: &mut FluidSim<D>,
    more: Option<u64>,
    t_end: Option<f64>,
) -> Result<u64, String>
where
    FluidSim<D>: Compiled<D>,
{
    let before = sim.steps();
    let to_step = more.map(|n| before + n);
    let ctl = runner::Control {
        t_end,
        max_steps: to_step.unwrap_or(u64::MAX),
        snapshot_every: 0,
        ..runner::Control::default()
    };
    let term = runner::run_quiet(sim, &ctl);
    if term.status != Status::Completed || to_step.is_some_and(|n| term.steps != n) {
        return Err(format!(
            "stopped at step {}: {:?} {}",
            term.steps,
            term.status,
            term.reason.unwrap_or_default()
        ));
    }
    Ok(term.steps - before)
}

/// The child's measurement (runs in the `--single` process; `log` goes to stderr), in the
/// case's dimension.
pub fn measure_single(
    case: &Case,
    spec: &SingleSpec,
    log: impl FnMut(&str),
) -> Result<SingleResult, String> {
    match case.domain.dim() {
        3 => measure_single_in::<3>(case, spec, log),
        _ => measure_single_in::<2>(case, spec, log),
    }
}

fn measure_single_in<const D: usize>(
    case: &Case,
    spec: &SingleSpec,
    mut log: impl FnMut(&str),
) -> Result<SingleResult, String>
where
    FluidSim<D>: Compiled<D>,
{
    let c = sized(case, spec.nx);
    // Residual sampling off (an interval no step count reaches): the timed loop is the step.
    let build = || {
        super::fluid::build_sim_in::<D>(&c)
            .map(|mut sim| {
                sim.configure_residuals(u64::MAX, 1.0);
                sim
            })
            .map_err(|e| e.to_string())
    };
    let mut sim = build()?;
    let (fluid, boundary) = (sim.fluid_count(), sim.boundary_count());
    let n = (fluid + boundary).max(1);
    let hwm_after_build_kib = peak_rss_kib();
    let pools = spec
        .threads
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| format!("thread pool of {t}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let steps = ((spec.particle_steps / n as f64).round() as u64).max(3);
    let warmup = (steps / 5).max(2);
    let mut timings: Vec<ThreadTiming> = spec
        .threads
        .iter()
        .map(|&t| ThreadTiming {
            threads: t,
            warmup_steps: if spec.to_end { 0 } else { warmup },
            steps: if spec.to_end { 0 } else { steps },
            seconds: Vec::new(),
            median_seconds_per_step: f64::NAN,
        })
        .collect();
    if !spec.to_end {
        for (pool, tm) in pools.iter().zip(&mut timings) {
            pool.install(|| drive(&mut sim, Some(warmup), None))?;
            log(&format!(
                "{}: {n} particles, {} threads: warmed up ({warmup} steps)",
                c.name, tm.threads
            ));
        }
    }
    let t_end = c.run.t_end;
    if spec.to_end && t_end.is_none() {
        return Err(format!("{}: --to-end needs run.t_end", c.name));
    }
    let mut per_step: Vec<Vec<f64>> = vec![Vec::new(); pools.len()];
    for r in 0..spec.repeat.max(1) {
        for (k, (pool, tm)) in pools.iter().zip(&mut timings).enumerate() {
            let (secs, taken) = if spec.to_end {
                let te = t_end.unwrap_or(0.0);
                let mut fresh = build()?;
                pool.install(|| {
                    // Build-time work (first neighbour search) is not part of the run's steps.
                    let started = Instant::now();
                    let taken = drive(&mut fresh, None, Some(te))?;
                    Ok::<_, String>((started.elapsed().as_secs_f64(), taken))
                })?
            } else {
                pool.install(|| {
                    let started = Instant::now();
                    drive(&mut sim, Some(steps), None)?;
                    Ok::<_, String>((started.elapsed().as_secs_f64(), steps))
                })?
            };
            tm.steps = taken;
            tm.seconds.push(secs);
            per_step[k].push(secs / taken.max(1) as f64);
            log(&format!(
                "{}: {n} particles, {} threads, repetition {}: {taken} steps in {secs:.3} s ({:.1} ns per particle-step)",
                c.name,
                tm.threads,
                r + 1,
                secs / (taken.max(1) * n as u64) as f64 * 1e9
            ));
        }
    }
    for (tm, v) in timings.iter_mut().zip(per_step) {
        tm.median_seconds_per_step = median(v);
    }
    Ok(SingleResult {
        case: c.name.clone(),
        nx: spec.nx,
        fluid,
        boundary,
        t_end: c.run.t_end,
        hwm_after_build_kib,
        hwm_kib: peak_rss_kib(),
        timings,
    })
}

/// One row of the report: one size at one thread count.
#[derive(Debug, Clone, Serialize)]
pub struct ThroughputRow {
    pub case: String,
    pub nx: Option<u32>,
    pub fluid: usize,
    pub boundary: usize,
    pub threads: usize,
    pub steps: u64,
    pub repeats: usize,
    pub median_seconds_per_step: f64,
    /// Per particle (fluid + boundary), ns.
    pub ns_per_particle_step: f64,
    /// (fluid + boundary) particles × steps / s.
    pub particle_steps_per_second: f64,
    /// Median time per step at the row's smallest thread count over this row's.
    pub speedup_vs_fewest_threads: f64,
    /// The same speed-up repetition by repetition, their median ([`median_paired_ratio`]).
    pub median_paired_speedup: f64,
    /// Peak resident set of the size's child process, KiB, and that over N, bytes/particle.
    pub hwm_kib: u64,
    pub hwm_bytes_per_particle: f64,
    /// (HWM(N) − HWM(N₀)) / (N − N₀), N₀ the sweep's smallest size, bytes/particle.
    pub marginal_bytes_per_particle: f64,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct ThroughputReport {
    pub rows: Vec<ThroughputRow>,
    /// Least-squares slope of ln(time per step) against ln N, per thread count.
    pub slopes: Vec<(usize, f64)>,
    /// The DualSPHysics-replica dam break, if it ran.
    pub dam_break: Vec<DamBreakRow>,
}

/// The dam break against DualSPHysics' figures.
#[derive(Debug, Clone, Serialize)]
pub struct DamBreakRow {
    pub case: String,
    pub fluid: usize,
    pub boundary: usize,
    pub threads: usize,
    /// Steps from t = 0 to t_end (DualSPHysics: 1 571).
    pub steps: u64,
    /// Median wall time from t = 0 to t_end, s.
    pub wall_seconds: f64,
    /// (fluid + boundary) × steps / wall s, counted as DualSPHysics counts (its 21 001 include
    /// its boundary particles).
    pub particle_steps_per_second: f64,
    /// fluid × steps / wall s.
    pub fluid_particle_steps_per_second: f64,
    /// particle_steps_per_second over DualSPHysics' figure at this thread count.
    pub rate_ratio: f64,
    /// DualSPHysics' implied wall time (21 001 × 1 571 / its rate, scaled by t_end / 0.05 s
    /// when the case ends elsewhere) over ours: the same physical problem, end to end.
    pub time_to_solution_ratio: f64,
}

/// Turns the children's results into the report.
pub fn report(sizes: &[SingleResult], dam: Option<&SingleResult>) -> ThroughputReport {
    let mut rows = Vec::new();
    let base = sizes.iter().min_by_key(|s| s.particles());
    for s in sizes {
        let n = s.particles() as f64;
        let fewest = s.timings.iter().min_by_key(|t| t.threads);
        let marginal = match base {
            Some(b) if b.particles() < s.particles() => {
                (s.hwm_kib as f64 - b.hwm_kib as f64) * 1024.0 / (n - b.particles() as f64)
            }
            _ => f64::NAN,
        };
        for t in &s.timings {
            let sps = t.median_seconds_per_step;
            rows.push(ThroughputRow {
                case: s.case.clone(),
                nx: s.nx,
                fluid: s.fluid,
                boundary: s.boundary,
                threads: t.threads,
                steps: t.steps,
                repeats: t.seconds.len(),
                median_seconds_per_step: sps,
                ns_per_particle_step: sps / n * 1e9,
                particle_steps_per_second: n / sps,
                speedup_vs_fewest_threads: fewest
                    .map_or(f64::NAN, |f| f.median_seconds_per_step / sps),
                median_paired_speedup: fewest
                    .map_or(f64::NAN, |f| median_paired_ratio(&f.seconds, &t.seconds)),
                hwm_kib: s.hwm_kib,
                hwm_bytes_per_particle: s.hwm_kib as f64 * 1024.0 / n,
                marginal_bytes_per_particle: marginal,
            });
        }
    }
    let mut threads: Vec<usize> = rows.iter().map(|r| r.threads).collect();
    threads.sort_unstable();
    threads.dedup();
    let slopes = threads
        .iter()
        .filter_map(|&t| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.threads == t)
                .map(|r| ((r.fluid + r.boundary) as f64, r.median_seconds_per_step))
                .collect();
            loglog_slope(&pts).map(|s| (t, s))
        })
        .collect();
    let dam_break = dam
        .map(|d| {
            let n = d.particles() as f64;
            d.timings
                .iter()
                .map(|t| {
                    let wall = t.median_seconds_per_step * t.steps as f64;
                    let rate = n * t.steps as f64 / wall;
                    let theirs = DUALSPHYSICS_RATE
                        .iter()
                        .find(|(k, _)| *k == t.threads)
                        .map_or(f64::NAN, |(_, r)| *r);
                    DamBreakRow {
                        case: d.case.clone(),
                        fluid: d.fluid,
                        boundary: d.boundary,
                        threads: t.threads,
                        steps: t.steps,
                        wall_seconds: wall,
                        particle_steps_per_second: rate,
                        fluid_particle_steps_per_second: d.fluid as f64 * t.steps as f64 / wall,
                        rate_ratio: rate / theirs,
                        time_to_solution_ratio: DUALSPHYSICS_PARTICLES * DUALSPHYSICS_STEPS
                            / theirs
                            * d.t_end.map_or(f64::NAN, |t| t / DUALSPHYSICS_T_END)
                            / wall,
                    }
                })
                .collect()
        })
        .unwrap_or_default();
    ThroughputReport {
        rows,
        slopes,
        dam_break,
    }
}

/// Writes `throughput.csv` (one row per size and thread count, then the dam-break rows),
/// `throughput.json` (the report and the children's raw timings) and `throughput.svg` (time per
/// step against N, log–log) under `out`.
pub fn write(
    out: &std::path::Path,
    rep: &ThroughputReport,
    raw: &[SingleResult],
) -> Result<(), crate::io::IoError> {
    let mut lines: Vec<(String, Vec<f64>)> = rep
        .rows
        .iter()
        .map(|r| {
            (
                r.case.clone(),
                vec![
                    r.nx.map_or(f64::NAN, f64::from),
                    r.fluid as f64,
                    r.boundary as f64,
                    r.threads as f64,
                    r.steps as f64,
                    r.median_seconds_per_step,
                    r.ns_per_particle_step,
                    r.particle_steps_per_second,
                    r.speedup_vs_fewest_threads,
                    r.median_paired_speedup,
                    r.hwm_kib as f64,
                    r.hwm_bytes_per_particle,
                    r.marginal_bytes_per_particle,
                ],
            )
        })
        .collect();
    for d in &rep.dam_break {
        let n = (d.fluid + d.boundary) as f64;
        lines.push((
            d.case.clone(),
            vec![
                f64::NAN,
                d.fluid as f64,
                d.boundary as f64,
                d.threads as f64,
                d.steps as f64,
                d.wall_seconds / d.steps as f64,
                d.wall_seconds / d.steps as f64 / n * 1e9,
                d.particle_steps_per_second,
                f64::NAN,
                f64::NAN,
                f64::NAN,
                f64::NAN,
                f64::NAN,
            ],
        ));
    }
    crate::io::csv::write_csv_labeled(
        &out.join("throughput.csv"),
        &[
            "case",
            "nx",
            "fluid",
            "boundary",
            "threads",
            "steps",
            "median_seconds_per_step",
            "ns_per_particle_step",
            "particle_steps_per_second",
            "speedup_vs_fewest_threads",
            "median_paired_speedup",
            "hwm_kib",
            "hwm_bytes_per_particle",
            "marginal_bytes_per_particle",
        ],
        lines,
    )?;
    #[derive(Serialize)]
    struct Doc<'a> {
        report: &'a ThroughputReport,
        raw: &'a [SingleResult],
    }
    crate::io::json::write_json(&out.join("throughput.json"), &Doc { report: rep, raw })?;
    let mut series: Vec<crate::io::plot::Series> = Vec::new();
    for r in &rep.rows {
        let label = format!("{} threads", r.threads);
        let p = ((r.fluid + r.boundary) as f64, r.median_seconds_per_step);
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push(p),
            None => series.push(crate::io::plot::Series {
                label,
                points: vec![p],
            }),
        }
    }
    crate::io::plot::write_loglog_svg(
        &out.join("throughput.svg"),
        "One fluid step against N",
        "particles N",
        "wall time per step, s",
        &series,
    )
}

/// The report as markdown tables.
pub fn markdown(rep: &ThroughputReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "| case | nx | particles | threads | steps × repeats | s per step | ns per particle-step | particle-steps/s | speed-up | speed-up, median pair | peak RSS MiB | bytes/particle (HWM/N) | bytes/particle (marginal) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &rep.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} × {} | {:.3e} | {:.1} | {:.3e} | {:.2}× | {:.2}× | {:.1} | {:.0} | {:.0} |",
            r.case,
            r.nx.map_or("-".to_owned(), |n| n.to_string()),
            r.fluid + r.boundary,
            r.threads,
            r.steps,
            r.repeats,
            r.median_seconds_per_step,
            r.ns_per_particle_step,
            r.particle_steps_per_second,
            r.speedup_vs_fewest_threads,
            r.median_paired_speedup,
            r.hwm_kib as f64 / 1024.0,
            r.hwm_bytes_per_particle,
            r.marginal_bytes_per_particle
        );
    }
    let _ = writeln!(s);
    for (t, sl) in &rep.slopes {
        let _ = writeln!(
            s,
            "slope of ln(time per step) against ln N at {t} thread(s): {sl:.3} (target 1.0 ± 0.1)"
        );
    }
    if !rep.dam_break.is_empty() {
        let _ = writeln!(s);
        let _ = writeln!(s, "| case | particles (fluid + boundary) | threads | steps to t_end (DualSPHysics 1 571) | wall s | particle-steps/s (all) | fluid particle-steps/s | ÷ DualSPHysics rate | DualSPHysics time ÷ ours |");
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        for d in &rep.dam_break {
            let _ = writeln!(
                s,
                "| {} | {} + {} | {} | {} | {:.2} | {:.3e} | {:.3e} | {:.2}× | {:.2}× |",
                d.case,
                d.fluid,
                d.boundary,
                d.threads,
                d.steps,
                d.wall_seconds,
                d.particle_steps_per_second,
                d.fluid_particle_steps_per_second,
                d.rate_ratio,
                d.time_to_solution_ratio
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_rss_is_read_from_a_proc_status_text() {
        let status =
            "Name:\ttait\nVmPeak:\t  123456 kB\nVmHWM:\t   20480 kB\nVmRSS:\t   10240 kB\n";
        assert_eq!(parse_status_kib(status, "VmHWM"), Some(20480));
        assert_eq!(parse_status_kib(status, "VmRSS"), Some(10240));
        assert_eq!(parse_status_kib(status, "VmSwap"), None);
        // A key that is a prefix of another is not confused with it.
        assert_eq!(parse_status_kib("VmHWMx:\t5 kB\n", "VmHWM"), None);
    }

    #[test]
    fn paired_speedup_is_the_median_of_the_per_repetition_ratios() {
        // Brute force: every ratio by hand, sorted, the middle one. A host that slows by 2×
        // in the second repetition, between its 1-thread and its 2-thread run, at a true
        // speed-up of 2.5×: the pairs are 2.5, 1.25, 2.5 (median 2.5), while the ratio of the
        // medians (10 / 8 = 1.25) pairs a fast 1-thread run with a slow 2-thread one.
        let one = [10.0, 10.0, 20.0];
        let two = [4.0, 8.0, 8.0];
        assert_eq!(median_paired_ratio(&one, &two), 2.5);
        assert_eq!(median(one.to_vec()) / median(two.to_vec()), 1.25);
        let one = [6.0, 9.0, 3.0];
        let two = [2.0, 2.0, 2.0];
        // Ratios 3, 4.5, 1.5: the median is 3 (exact in binary floating point).
        assert_eq!(median_paired_ratio(&one, &two), 3.0);
        // Even count: the mean of the middle two ratios (2 and 4).
        assert_eq!(
            median_paired_ratio(&[2.0, 8.0, 1.0, 9.0], &[1.0, 2.0, 1.0, 1.0]),
            3.0
        );
        assert!(median_paired_ratio(&[], &[]).is_nan());
        // A row against itself: exactly 1.
        let r = report(
            &[SingleResult {
                case: "box".into(),
                nx: Some(10),
                fluid: 100,
                boundary: 0,
                t_end: None,
                hwm_after_build_kib: 1,
                hwm_kib: 1,
                timings: vec![
                    ThreadTiming {
                        threads: 1,
                        warmup_steps: 2,
                        steps: 10,
                        seconds: one.to_vec(),
                        median_seconds_per_step: 0.6,
                    },
                    ThreadTiming {
                        threads: 2,
                        warmup_steps: 2,
                        steps: 10,
                        seconds: two.to_vec(),
                        median_seconds_per_step: 0.2,
                    },
                ],
            }],
            None,
        );
        assert_eq!(r.rows[0].median_paired_speedup, 1.0);
        assert_eq!(r.rows[1].median_paired_speedup, 3.0);
        // The ratio of the medians is another figure (0.6 / 0.2 here, by construction).
        assert!((r.rows[1].speedup_vs_fewest_threads - 3.0).abs() < 1e-12);
    }

    #[test]
    fn loglog_slope_recovers_a_power_law_exponent() {
        let pts: Vec<(f64, f64)> = [1e3, 1e4, 1e5, 1e6]
            .iter()
            .map(|&n: &f64| (n, 2.5e-7 * n.powf(1.07)))
            .collect();
        let s = loglog_slope(&pts).expect("a slope");
        assert!((s - 1.07).abs() < 1e-12, "slope {s}");
        assert_eq!(loglog_slope(&pts[..1]), None);
    }
}
