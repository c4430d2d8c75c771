//! Progress displays of the command line: one run's (`tait run`) and a suite's (`tait
//! validate`, `tait stress`, `tait bench`): an indicatif bar with an ETA on a terminal, a plain
//! line every few seconds otherwise (CI logs), nothing with `--quiet`.

use crate::run::suite::{duration, plan_line, PlannedRow, SuiteProgress, Tally};
use crate::sph::observer::{Observer, RunInfo, StepReport, Termination};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// One run's progress (`tait run`): a terminal progress bar (indicatif), or plain log lines
/// every few seconds when stderr is not a terminal; nothing with `--quiet` but errors.
pub struct Progress {
    bar: Option<ProgressBar>,
    last_log: Instant,
    names: Vec<String>,
    quiet: bool,
}

impl Progress {
    pub fn new(quiet: bool) -> Self {
        Self {
            bar: None,
            last_log: Instant::now(),
            names: Vec::new(),
            quiet,
        }
    }

    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

impl Observer for Progress {
    fn on_start(&mut self, info: &RunInfo) {
        self.names = info.residual_names.clone();
        if self.quiet {
            return;
        }
        eprintln!(
            "{}: {} ({} + {} particles)",
            info.case, info.method, info.fluid_particles, info.boundary_particles
        );
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {percent:>3}% | {msg} | ETA {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.enable_steady_tick(Duration::from_millis(250));
            self.bar = Some(bar);
        }
    }

    fn on_step(&mut self, r: &StepReport) {
        if self.quiet {
            return;
        }
        // The message is formatted only when it is shown (10 Hz on a terminal, every 2 s in a
        // log), so a step costs no allocation here.
        let every = if self.bar.is_some() {
            Duration::from_millis(100)
        } else {
            Duration::from_secs(2)
        };
        if self.last_log.elapsed() < every {
            return;
        }
        self.last_log = Instant::now();
        let res = r.residuals.first().copied().unwrap_or(f64::NAN);
        let msg = format!(
            "step {} t={:.4e}s dt={:.2e}s ({}) residual {:.3e}",
            r.step, r.time, r.dt, r.dt_limit, res
        );
        if let Some(b) = &self.bar {
            b.set_position((r.progress * 1000.0) as u64);
            b.set_message(msg);
        } else {
            eprintln!("{:5.1}% {msg}", r.progress * 100.0);
        }
    }

    fn on_log(&mut self, message: &str) {
        match &self.bar {
            Some(b) => b.println(message),
            None => eprintln!("{message}"),
        }
    }

    fn on_end(&mut self, end: &Termination) {
        self.finish();
        if self.quiet {
            return;
        }
        eprintln!(
            "{}{}",
            end.status,
            end.reason
                .as_deref()
                .map(|r| format!(": {r}"))
                .unwrap_or_default()
        );
    }
}

/// A suite's progress: the plan's cost before it starts, then the row running, how far it and
/// the suite are (weighted by the rows' estimated particle-steps) and the ETA.
pub struct SuiteBar {
    what: String,
    quiet: bool,
    plan: Vec<PlannedRow>,
    tally: Tally,
    bar: Option<ProgressBar>,
    started: Instant,
    last: Option<Instant>,
    finished: bool,
}

/// Plain-log lines at most this often (a terminal bar redraws at 10 Hz).
const LOG_EVERY: Duration = Duration::from_secs(5);

impl SuiteBar {
    /// `what`: the command, as the user typed it ("stress --quick").
    pub fn new(what: impl Into<String>, quiet: bool) -> Self {
        // Made now (drawn from the plan on), so that `printer` can hand out a handle before
        // the suite starts.
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::hidden();
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            what: what.into(),
            quiet,
            plan: Vec::new(),
            tally: Tally::default(),
            bar,
            started: Instant::now(),
            last: None,
            finished: false,
        }
    }

    /// Clears the bar and says how long the suite took (once; dropping the bar does it too).
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
        if !std::mem::replace(&mut self.finished, true) && !self.quiet && !self.plan.is_empty() {
            eprintln!(
                "{}: done in {}",
                self.what,
                duration(self.started.elapsed().as_secs_f64())
            );
        }
    }

    /// The status line: row, its progress, the suite's, the ETA.
    fn line(&self) -> String {
        let (live, finished) = self.tally.rows();
        let elapsed = self.started.elapsed().as_secs_f64();
        let f = self.tally.fraction();
        let eta = match self.tally.eta(elapsed) {
            Some(s) => duration(s),
            // Nothing measured yet: the plan's own estimate of what is left.
            None => format!(
                "~{} (estimate)",
                duration(self.plan.iter().map(|r| r.seconds).sum())
            ),
        };
        let row = self
            .tally
            .current
            .and_then(|i| self.plan.get(i))
            .map_or(String::new(), |r| r.label.clone());
        format!(
            "[{}/{live}] {row} · {:.0} % done, {} elapsed, ETA {eta}",
            (finished + 1).min(live),
            100.0 * f,
            duration(elapsed)
        )
    }

    fn update(&mut self, force: bool) {
        if self.quiet {
            return;
        }
        let every = if self.bar.is_some() {
            Duration::from_millis(100)
        } else {
            LOG_EVERY
        };
        // A plain log gets a line every few seconds, not one per row (rows can be short).
        let force = force && self.bar.is_some();
        if !force && self.last.is_some_and(|t| t.elapsed() < every) {
            return;
        }
        self.last = Some(Instant::now());
        let line = self.line();
        match &self.bar {
            Some(b) => {
                b.set_position((self.tally.fraction() * 10_000.0) as u64);
                b.set_message(line);
            }
            None => eprintln!("{}: {line}", self.what),
        }
    }
}

/// Prints result lines (the suite's table rows) on stdout without tearing the bar.
#[derive(Clone)]
pub struct Printer(Option<ProgressBar>);

impl Printer {
    pub fn line(&self, line: &str) {
        match &self.0 {
            Some(b) => b.suspend(|| println!("{line}")),
            None => println!("{line}"),
        }
    }
}

impl SuiteBar {
    pub fn printer(&self) -> Printer {
        Printer(self.bar.clone())
    }
}

impl Drop for SuiteBar {
    fn drop(&mut self) {
        self.finish();
    }
}

impl SuiteProgress for SuiteBar {
    fn planned(&mut self, rows: &[PlannedRow]) {
        self.plan = rows.to_vec();
        self.tally = Tally::new(rows);
        self.started = Instant::now();
        if self.quiet {
            return;
        }
        eprintln!("{}: {}", self.what, plan_line(rows));
        if let Some(bar) = &self.bar {
            bar.set_length(10_000);
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            bar.enable_steady_tick(Duration::from_millis(250));
        }
    }

    fn row_started(&mut self, index: usize) {
        self.tally.started(index);
        self.update(true);
    }

    fn row_progress(&mut self, index: usize, fraction: f64) {
        self.tally.progress(index, fraction);
        self.update(false);
    }

    fn row_finished(&mut self, index: usize) {
        self.tally.finished(index);
        self.update(false);
    }

    fn row_skipped(&mut self, index: usize) {
        self.tally.skipped(index);
    }
}
