//! Where a job runs. The manager only knows this trait; the in-process [`LocalExecutor`] runs
//! the solver on a blocking thread (its parallel loops use the shared rayon pool), never on the
//! async runtime's threads. [`super::slurm::SlurmExecutor`] implements the same trait by
//! handing each job to Slurm and following its event log.

use crate::cases::Case;
use crate::run::{run_case, RunError, RunOptions, Summary};
use crate::sph::observer::{CancelToken, Observer};
use std::future::Future;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::pin::Pin;
use uuid::Uuid;

/// One job to execute.
pub struct ExecRequest {
    pub job: Uuid,
    pub case: Case,
    /// The job's results folder (exists, empty).
    pub out_dir: PathBuf,
    /// Receives the run's progress; dropped when the run is over.
    pub observer: Box<dyn Observer + Send>,
    /// Checked by the solver every step.
    pub cancel: CancelToken,
    /// The limits the run must stay within (the server's per-job disk budget).
    pub budget: crate::run::Budget,
    /// Where the run starts: afresh, from the folder's newest checkpoint (a job that was
    /// running when the server stopped), or from another job's (a continuation).
    pub start: crate::run::Start,
    /// Set when the server shuts down, before `cancel`: an executor whose runs live outside
    /// this process leaves them running and returns [`ExecOutcome::Detached`] (the next start
    /// re-attaches); an in-process one ignores it and obeys `cancel`.
    pub detach: CancelToken,
}

/// How an execution ended.
#[derive(Debug)]
pub enum ExecOutcome {
    /// The run ended and wrote its results (its own status may still be `diverged`, …).
    Finished(Box<Summary>),
    /// The run could not start or write its results.
    Error(String),
    /// The solver panicked; the message.
    Panicked(String),
    /// The server is shutting down and the run goes on elsewhere; the message says where.
    Detached(String),
}

pub type ExecFuture = Pin<Box<dyn Future<Output = ExecOutcome> + Send>>;

/// Runs jobs.
pub trait Executor: Send + Sync + 'static {
    fn execute(&self, req: ExecRequest) -> ExecFuture;

    /// Whether job `job` may still be running outside this process (submitted before a
    /// restart): its results folder must then be left as it is, and [`Executor::execute`]
    /// re-attaches to the run instead of starting one.
    fn runs_elsewhere(&self, _job: Uuid) -> bool {
        false
    }
}

/// The function a [`LocalExecutor`] calls: [`run_case`] in production; tests may pass another.
pub type RunFn =
    fn(&Case, &RunOptions, &mut dyn Observer, &CancelToken) -> Result<Summary, RunError>;

/// Runs jobs in this process, each on a blocking thread.
#[derive(Clone, Copy)]
pub struct LocalExecutor {
    run: RunFn,
}

impl Default for LocalExecutor {
    fn default() -> Self {
        Self { run: run_case }
    }
}

impl LocalExecutor {
    /// An executor that calls `run` instead of [`run_case`] (to test failures and panics).
    pub fn with_run_fn(run: RunFn) -> Self {
        Self { run }
    }
}

/// The text of a panic payload.
pub fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".to_owned()
    }
}

impl Executor for LocalExecutor {
    fn execute(&self, req: ExecRequest) -> ExecFuture {
        let run = self.run;
        Box::pin(async move {
            let task = tokio::task::spawn_blocking(move || {
                let ExecRequest {
                    case,
                    out_dir,
                    mut observer,
                    cancel,
                    budget,
                    start,
                    ..
                } = req;
                let opts = RunOptions {
                    budget,
                    start,
                    ..RunOptions::new(out_dir)
                };
                let r = catch_unwind(AssertUnwindSafe(|| {
                    run(&case, &opts, &mut *observer, &cancel)
                }));
                drop(observer);
                match r {
                    Ok(Ok(summary)) => ExecOutcome::Finished(Box::new(summary)),
                    Ok(Err(e)) => ExecOutcome::Error(e.to_string()),
                    Err(p) => ExecOutcome::Panicked(panic_message(&*p)),
                }
            });
            match task.await {
                Ok(o) => o,
                Err(e) if e.is_panic() => ExecOutcome::Panicked(panic_message(&*e.into_panic())),
                Err(e) => ExecOutcome::Error(format!("the job's thread was lost: {e}")),
            }
        })
    }
}
