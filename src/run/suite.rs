//! Progress of a suite of runs (`tait validate`, `tait stress`, `tait bench`): the rows are
//! planned with their estimated cost before the first one starts, then each row reports its
//! start, its progress (the run's own fraction done) and its end. The CLI turns this into a
//! progress bar with an ETA; the run layer knows nothing of terminals.
//!
//! Costs are in particle-steps ([`super::check`]'s estimate: particles × steps, the steps
//! bounded by the case's `t_end / Δt` and `max_steps`), so an ETA weighs a 10⁶-particle-step
//! row ten times a 10⁵ one.

use super::check;
use crate::cases::Case;
use crate::sph::observer::{Observer, StepReport};

/// A row of a suite, planned before it runs.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRow {
    /// What the row is (case and edits).
    pub label: String,
    /// Estimated cost, particle-steps (at least 1, so every row moves the bar).
    pub particle_steps: f64,
    /// Estimated wall time on 2 cores, s (the estimate `tait check` prints).
    pub seconds: f64,
}

impl PlannedRow {
    /// The row that runs `case` `runs` times (a benchmark's repetitions), costed by
    /// [`check`]; a case that cannot be checked costs one particle-step.
    pub fn of_case(label: impl Into<String>, case: &Case, runs: usize) -> Self {
        let (ps, s) = check(case).map_or((1.0, 0.0), |r| {
            (r.estimated_particle_steps, r.estimated_seconds)
        });
        let runs = runs.max(1) as f64;
        Self {
            label: label.into(),
            particle_steps: (ps * runs).max(1.0),
            seconds: s * runs,
        }
    }
}

/// Receives a suite's progress. Every hook has a no-op default.
pub trait SuiteProgress {
    /// The whole suite, before the first row starts.
    fn planned(&mut self, _rows: &[PlannedRow]) {}
    /// Row `index` of the plan starts.
    fn row_started(&mut self, _index: usize) {}
    /// Row `index` is this far done, 0–1 (its run's own progress; a row of several runs
    /// reports the fraction over all of them).
    fn row_progress(&mut self, _index: usize, _fraction: f64) {}
    /// Row `index` ended (whatever its verdict).
    fn row_finished(&mut self, _index: usize) {}
    /// Row `index` will not run (a sweep ended early, a filter left it out after planning).
    fn row_skipped(&mut self, _index: usize) {}
}

/// No progress.
pub struct Silent;
impl SuiteProgress for Silent {}

/// An observer that reports a run's progress as row `index`'s, scaled into its part
/// `[part, part + 1) / parts` when the row is several runs (a benchmark's repetitions).
pub struct RowObserver<'a> {
    progress: &'a mut dyn SuiteProgress,
    index: usize,
    part: usize,
    parts: usize,
}

impl<'a> RowObserver<'a> {
    pub fn new(progress: &'a mut dyn SuiteProgress, index: usize) -> Self {
        Self::part(progress, index, 0, 1)
    }

    /// Run `part` of `parts` of row `index`.
    pub fn part(
        progress: &'a mut dyn SuiteProgress,
        index: usize,
        part: usize,
        parts: usize,
    ) -> Self {
        Self {
            progress,
            index,
            part,
            parts: parts.max(1),
        }
    }
}

impl Observer for RowObserver<'_> {
    fn on_step(&mut self, r: &StepReport) {
        let f = (self.part as f64 + r.progress.clamp(0.0, 1.0)) / self.parts as f64;
        self.progress.row_progress(self.index, f);
    }
}

/// Where a suite is: the cost-weighted fraction done and the ETA, from the plan and the rows'
/// reports (what a progress display shows; tested without a terminal).
#[derive(Debug, Clone, Default)]
pub struct Tally {
    cost: Vec<f64>,
    done: Vec<f64>,
    skipped: Vec<bool>,
    /// The row running now.
    pub current: Option<usize>,
}

impl Tally {
    pub fn new(rows: &[PlannedRow]) -> Self {
        Self {
            cost: rows.iter().map(|r| r.particle_steps).collect(),
            done: vec![0.0; rows.len()],
            skipped: vec![false; rows.len()],
            current: None,
        }
    }

    pub fn started(&mut self, i: usize) {
        self.current = Some(i);
    }

    pub fn progress(&mut self, i: usize, f: f64) {
        if let Some(d) = self.done.get_mut(i) {
            *d = f.clamp(0.0, 1.0).max(*d);
        }
    }

    pub fn finished(&mut self, i: usize) {
        if let Some(d) = self.done.get_mut(i) {
            *d = 1.0;
        }
    }

    pub fn skipped(&mut self, i: usize) {
        if let Some(s) = self.skipped.get_mut(i) {
            *s = true;
        }
    }

    /// Rows that will run, and of them those finished.
    pub fn rows(&self) -> (usize, usize) {
        let live = self.skipped.iter().filter(|&&s| !s).count();
        let finished = (0..self.done.len())
            .filter(|&i| !self.skipped[i] && self.done[i] >= 1.0)
            .count();
        (live, finished)
    }

    /// Cost-weighted fraction of the suite done, 0–1 (skipped rows leave the total).
    pub fn fraction(&self) -> f64 {
        let (mut total, mut done) = (0.0, 0.0);
        for i in 0..self.cost.len() {
            if self.skipped[i] {
                continue;
            }
            total += self.cost[i];
            done += self.cost[i] * self.done[i];
        }
        if total > 0.0 {
            done / total
        } else {
            1.0
        }
    }

    /// Seconds left, from the rate so far (`elapsed` s for the fraction done); `None` until
    /// something is done.
    pub fn eta(&self, elapsed: f64) -> Option<f64> {
        let f = self.fraction();
        (f > 0.0 && f.is_finite()).then(|| elapsed * (1.0 - f) / f)
    }
}

/// "1 h 02 min", "3 min 05 s", "42 s".
pub fn duration(seconds: f64) -> String {
    if !seconds.is_finite() || seconds < 0.0 {
        return "?".to_owned();
    }
    let s = seconds.round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

/// The one-line cost of a plan, printed before a suite starts:
/// "12 runs, ~3.4e8 particle-steps, ~2 min 10 s estimated on 2 cores".
pub fn plan_line(rows: &[PlannedRow]) -> String {
    let ps: f64 = rows.iter().map(|r| r.particle_steps).sum();
    let s: f64 = rows.iter().map(|r| r.seconds).sum();
    format!(
        "{} run{}, ~{ps:.1e} particle-steps, ~{} estimated on 2 cores",
        rows.len(),
        if rows.len() == 1 { "" } else { "s" },
        duration(s)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(ps: f64) -> PlannedRow {
        PlannedRow {
            label: String::new(),
            particle_steps: ps,
            seconds: 0.0,
        }
    }

    #[test]
    fn the_fraction_weighs_rows_by_cost_and_skipped_rows_leave_the_total() {
        let mut t = Tally::new(&[row(1.0), row(3.0), row(4.0)]);
        assert_eq!(t.fraction(), 0.0);
        assert_eq!(t.eta(10.0), None);
        t.finished(0);
        assert_eq!(t.fraction(), 1.0 / 8.0);
        // Done 1/8 in 10 s: 70 s left at that rate.
        assert_eq!(t.eta(10.0), Some(70.0));
        t.progress(1, 0.5);
        assert_eq!(t.fraction(), 2.5 / 8.0);
        // A run's progress never goes back (a resumed residual, a second pass).
        t.progress(1, 0.25);
        assert_eq!(t.fraction(), 2.5 / 8.0);
        t.skipped(2);
        assert_eq!(t.fraction(), 2.5 / 4.0);
        assert_eq!(t.rows(), (2, 1));
        t.finished(1);
        assert_eq!(t.fraction(), 1.0);
        assert_eq!(t.eta(5.0), Some(0.0));
    }

    #[test]
    fn a_row_of_several_runs_reports_over_all_of_them() {
        struct Rec(Vec<f64>);
        impl SuiteProgress for Rec {
            fn row_progress(&mut self, _: usize, f: f64) {
                self.0.push(f);
            }
        }
        let mut rec = Rec(Vec::new());
        let report = |p: f64| StepReport {
            step: 1,
            time: 0.0,
            dt: 0.0,
            dt_limit: "cfl",
            progress: p,
            residuals: &[],
            record: false,
        };
        RowObserver::part(&mut rec, 0, 1, 4).on_step(&report(0.5));
        RowObserver::part(&mut rec, 0, 3, 4).on_step(&report(1.0));
        assert_eq!(rec.0, vec![1.5 / 4.0, 1.0]);
    }

    #[test]
    fn durations_read_as_people_write_them() {
        assert_eq!(duration(42.4), "42 s");
        assert_eq!(duration(185.0), "3 min 05 s");
        assert_eq!(duration(3720.0), "1 h 02 min");
        assert_eq!(duration(f64::NAN), "?");
    }
}
