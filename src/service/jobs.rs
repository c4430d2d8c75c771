//! The job manager: a bounded queue, a fixed number of workers (jobs at once), live state of
//! queued and running jobs, dismissal, and recovery after a restart.
//!
//! Like meilisearch's task queue: a job record with enqueued/started/finished timestamps and a
//! status; the work runs off the async runtime (through an [`Executor`]); a panic becomes
//! `failed`, never a dead server.

use super::auth::Principal;
use super::executor::{ExecOutcome, ExecRequest, Executor};
use super::hub::{Hub, Kind};
use super::model::{JobStatus, Link, Metrics, Particles, StatusInfo};
use super::observe::{StreamObserver, Taps};
use super::problem::{Kind as P, Problem};
use super::store::{JobRecord, Store, StoreError, DISMISSED};
use crate::cases::Case;
use crate::run::{RunStatus, Summary};
use crate::sph::observer::CancelToken;
use crate::sph::snapshot::Snapshot;
use chrono::Utc;
use serde_json::{json, Value};
use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;
use tokio::sync::{watch, Notify};
use uuid::Uuid;

/// Ended jobs whose stream hub stays in memory (for `?since=` after the end).
const KEEP_ENDED: usize = 64;
/// The message of a job a shutdown stopped, to resume after the next start.
pub const REQUEUED: &str =
    "queued again: the server shut down while it ran; resumes from its checkpoint";
/// `Retry-After` sent with `queue-full`, s.
pub const RETRY_AFTER_SECONDS: u64 = 5;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// How long a cancelled run gets to return before its worker slot is freed without it (every
/// unit of work is bounded, so this is a backstop, not the normal path).
pub const ABANDON_AFTER: Duration = Duration::from_secs(10);

/// A queued, running or recently ended job.
pub struct LiveJob {
    pub id: Uuid,
    case: Mutex<Option<Case>>,
    record: Mutex<JobRecord>,
    cancel: CancelToken,
    /// Turns `true` with `cancel`, for the worker waiting on the run.
    stopping: watch::Sender<bool>,
    /// The submitting token's id (fixed; kept outside the record so the queue can be scanned
    /// without taking record locks: `dismiss` holds a record lock while it takes the queue's).
    owner: Option<String>,
    /// The submitting token's cap on its running jobs.
    max_running: Option<u32>,
    pub hub: Arc<Hub>,
}

impl LiveJob {
    fn new(record: JobRecord, case: Case, max_running: Option<u32>) -> Arc<Self> {
        let hub = Arc::new(Hub::new(record.id));
        hub.publish_status(to_value(&status_info(&record)));
        let owner = record.owner.clone();
        Arc::new(Self {
            id: record.id,
            case: Mutex::new(Some(case)),
            record: Mutex::new(record),
            cancel: CancelToken::new(),
            stopping: watch::channel(false).0,
            owner,
            max_running,
            hub,
        })
    }

    fn stop(&self) {
        self.cancel.cancel();
        self.stopping.send_replace(true);
    }

    fn owner(&self) -> Option<&str> {
        self.owner.as_deref()
    }

    pub fn record(&self) -> JobRecord {
        lock(&self.record).clone()
    }
}

fn to_value<T: serde::Serialize>(v: &T) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

/// The status info of a record, with its links.
pub fn status_info(r: &JobRecord) -> StatusInfo {
    let base = format!("/jobs/{}", r.id);
    let mut links = vec![
        Link::new(
            base.clone(),
            "self",
            "application/json",
            "this job's status",
        ),
        Link::new(
            format!("{base}/stream"),
            "monitor",
            "application/json",
            "live stream (WebSocket; see api/ws-protocol.md)",
        ),
    ];
    if matches!(r.status, JobStatus::Successful | JobStatus::Failed) {
        links.push(Link::new(
            format!("{base}/results"),
            "http://www.opengis.net/def/rel/ogc/1.0/results",
            "application/json",
            "result files",
        ));
    }
    StatusInfo {
        job_id: r.id,
        kind: "process".to_owned(),
        process_id: "tait-sph".to_owned(),
        case: r.case_name.clone(),
        status: r.status,
        message: r.message.clone(),
        created: super::model::rfc3339(r.created),
        started: r.started.map(super::model::rfc3339),
        finished: r.finished.map(super::model::rfc3339),
        updated: super::model::rfc3339(r.updated),
        progress: r.progress,
        metrics: r.metrics.clone(),
        provenance: r.provenance.clone(),
        links,
    }
}

pub struct JobManager {
    store: Store,
    jobs_dir: PathBuf,
    executor: Arc<dyn Executor>,
    /// Limits every run gets.
    budget: crate::run::Budget,
    queue_capacity: usize,
    queue: Mutex<VecDeque<Arc<LiveJob>>>,
    wake: Notify,
    live: Mutex<HashMap<Uuid, Arc<LiveJob>>>,
    ended: Mutex<VecDeque<Uuid>>,
    running: AtomicUsize,
    /// Running jobs by owner (token id), for per-token limits.
    running_by_owner: Mutex<HashMap<String, u32>>,
    idle: Notify,
    shutting_down: AtomicBool,
    /// Set on shutdown before the running jobs are cancelled ([`ExecRequest::detach`]).
    detach: CancelToken,
    particle_steps_total: AtomicU64,
}

/// Removes the temporary files of dead writers ([`crate::io::atomic::remove_stale_temps`]) in
/// every job folder under `jobs_dir`, except the folders of jobs for which `runs_elsewhere` holds:
/// another process (a Slurm job that outlived this server) may be writing there right now, and
/// its temporary file is a write in flight, not debris. Such a job sweeps its own folder when it
/// resumes. Returns how many files were deleted.
fn remove_stale_temps_of_jobs(
    jobs_dir: &Path,
    runs_elsewhere: impl Fn(Uuid) -> bool,
) -> std::io::Result<usize> {
    let mut removed = 0;
    for entry in std::fs::read_dir(jobs_dir)? {
        let entry = entry?;
        if !entry.file_type()?.is_dir() {
            continue;
        }
        let id = entry
            .file_name()
            .to_str()
            .and_then(|n| Uuid::parse_str(n).ok());
        if id.is_some_and(&runs_elsewhere) {
            continue;
        }
        removed += crate::io::atomic::remove_stale_temps(&entry.path())?;
    }
    Ok(removed)
}

impl JobManager {
    /// Opens the store under `data_dir`, recovers from an unclean stop (running → failed,
    /// accepted → queued again) and starts `workers` workers. Call inside a tokio runtime.
    pub fn start(
        data_dir: &Path,
        workers: usize,
        queue_capacity: usize,
        budget: crate::run::Budget,
        executor: Arc<dyn Executor>,
    ) -> Result<Arc<Self>, StoreError> {
        let jobs_dir = data_dir.join("jobs");
        std::fs::create_dir_all(&jobs_dir).map_err(|e| {
            StoreError::Sqlite(rusqlite::Error::InvalidPath(
                format!("{}: {e}", jobs_dir.display()).into(),
            ))
        })?;
        let store = Store::open(&data_dir.join("tait.sqlite"))?;
        // Temporary files of writers that died mid-write (a crash, kill -9) are never finished;
        // those of a job still running elsewhere (on Slurm) are writes in flight and stay.
        match remove_stale_temps_of_jobs(&jobs_dir, |id| executor.runs_elsewhere(id)) {
            Ok(0) => {}
            Ok(n) => tracing::info!(
                "removed {n} stale temporary file(s) under {}",
                jobs_dir.display()
            ),
            Err(e) => tracing::warn!("looking for stale temporary files: {e}"),
        }
        let rec = store.recover(Utc::now())?;
        if rec.interrupted > 0 {
            tracing::warn!(
                "{} job(s) were running when the server stopped; queued again to resume from their latest checkpoints",
                rec.interrupted
            );
        }
        for id in &rec.dismissed {
            let dir = jobs_dir.join(id.to_string());
            if let Err(e) = std::fs::remove_dir_all(&dir) {
                if e.kind() != std::io::ErrorKind::NotFound {
                    tracing::warn!("removing {}: {e}", dir.display());
                }
            }
        }
        let queued = rec.queued;
        let mgr = Arc::new(Self {
            store,
            jobs_dir,
            executor,
            budget,
            queue_capacity,
            queue: Mutex::new(VecDeque::new()),
            wake: Notify::new(),
            live: Mutex::new(HashMap::new()),
            ended: Mutex::new(VecDeque::new()),
            running: AtomicUsize::new(0),
            running_by_owner: Mutex::new(HashMap::new()),
            idle: Notify::new(),
            shutting_down: AtomicBool::new(false),
            detach: CancelToken::new(),
            particle_steps_total: AtomicU64::new(0),
        });
        for rec in queued {
            match crate::cases::parse_case(&rec.case_json) {
                Ok(case) => {
                    let limit = rec
                        .owner
                        .as_deref()
                        .and_then(|o| mgr.store.token_by_id(o).ok().flatten())
                        .and_then(|t| t.max_running);
                    let job = LiveJob::new(rec, case, limit);
                    lock(&mgr.live).insert(job.id, job.clone());
                    lock(&mgr.queue).push_back(job);
                }
                Err(e) => {
                    let mut rec = rec;
                    rec.status = JobStatus::Failed;
                    rec.message = Some(format!("the stored case no longer parses: {e}"));
                    rec.finished = Some(Utc::now());
                    rec.updated = Utc::now();
                    let _ = mgr.store.update(&rec);
                }
            }
        }
        for _ in 0..workers.max(1) {
            tokio::spawn(mgr.clone().worker());
        }
        Ok(mgr)
    }

    /// The job store (records, tokens).
    pub fn store(&self) -> &Store {
        &self.store
    }

    /// The results folder of job `id`.
    pub fn job_dir(&self, id: Uuid) -> PathBuf {
        self.jobs_dir.join(id.to_string())
    }

    fn live(&self, id: Uuid) -> Option<Arc<LiveJob>> {
        lock(&self.live).get(&id).cloned()
    }

    /// The stream hub of a job still in memory.
    pub fn hub(&self, id: Uuid) -> Option<Arc<Hub>> {
        self.live(id).map(|j| j.hub.clone())
    }

    /// Queues `case` for `who`.
    pub fn submit(&self, case: Case, who: &Principal) -> Result<StatusInfo, Problem> {
        self.submit_job(case, who, None)
    }

    /// Queues `case` as a continuation of job `source`: it starts from that job's end state
    /// (its `checkpoints/final.tait`, or the checkpoint a stop wrote) instead of the case's
    /// initial state. `source` must be `successful` and still have that checkpoint, and `case`
    /// may differ from its case only in the fields a continuation may change (a later `t_end`,
    /// a tighter `steady_tolerance`, the output settings, …); a `409` or a `422` naming the
    /// field otherwise.
    pub fn continue_job(
        &self,
        source: &JobRecord,
        case: Case,
        who: &Principal,
    ) -> Result<StatusInfo, Problem> {
        let id = source.id;
        let instance = format!("/jobs/{id}/continue");
        if source.status != JobStatus::Successful {
            return Err(Problem::new(
                P::JobConflict,
                format!(
                    "job {id} is {}; only a successful job (completed, converged or stopped) can be continued",
                    source.status
                ),
            )
            .with_instance(instance));
        }
        if crate::run::checkpoint::continuation_source(&self.job_dir(id)).is_none() {
            return Err(Problem::new(
                P::JobConflict,
                format!("job {id} has no end-state checkpoint to continue from (it ran with output.checkpoint_interval null, or its files were deleted)"),
            )
            .with_instance(instance));
        }
        let earlier = crate::cases::parse_case(&source.case_json).map_err(Problem::internal)?;
        if let Some(path) = crate::run::checkpoint::continuation_difference(&earlier, &case) {
            let message = format!(
                "differs from job {id}'s case; a continuation may change only name, description, \
                 run.stop, run.t_end, run.steady_tolerance, run.max_steps and the output settings \
                 other than residual_every"
            );
            return Err(Problem::new(P::InvalidCase, format!("{path}: {message}"))
                .with_instance(instance)
                .with_errors(vec![super::problem::FieldProblem { path, message }]));
        }
        let reached = source.metrics.as_ref().map_or(0.0, |m| m.simulated_time);
        if let Some(te) = case.run.t_end.filter(|&te| te <= reached) {
            let message = format!(
                "must be later than {reached} s, the time job {id} ended at (got {te}); a continuation runs on from there"
            );
            return Err(
                Problem::new(P::InvalidCase, format!("run.t_end: {message}"))
                    .with_instance(instance)
                    .with_errors(vec![super::problem::FieldProblem {
                        path: "run.t_end".to_owned(),
                        message,
                    }]),
            );
        }
        self.submit_job(case, who, Some(id))
    }

    fn submit_job(
        &self,
        case: Case,
        who: &Principal,
        continues: Option<Uuid>,
    ) -> Result<StatusInfo, Problem> {
        let mut infos = self.enqueue(vec![(case, continues)], who)?;
        infos
            .pop()
            .ok_or_else(|| Problem::internal("no job queued"))
    }

    /// Queues every case of a sweep for `who`, all or none: the queue (and the token's queued
    /// limit) must hold them all.
    pub fn submit_all(
        &self,
        cases: Vec<Case>,
        who: &Principal,
    ) -> Result<Vec<StatusInfo>, Problem> {
        self.enqueue(cases.into_iter().map(|c| (c, None)).collect(), who)
    }

    fn enqueue(
        &self,
        cases: Vec<(Case, Option<Uuid>)>,
        who: &Principal,
    ) -> Result<Vec<StatusInfo>, Problem> {
        let jsons = cases
            .iter()
            .map(|(c, _)| serde_json::to_string(c).map_err(Problem::internal))
            .collect::<Result<Vec<_>, _>>()?;
        let n = cases.len();
        let owner = who.owner().map(str::to_owned);
        let token = who.info();
        let mut q = lock(&self.queue);
        if let (Some(o), Some(limit)) = (&owner, token.and_then(|t| t.max_queued)) {
            let queued = q.iter().filter(|j| j.owner() == Some(o.as_str())).count();
            if (queued + n) as u64 > u64::from(limit) {
                return Err(Problem::new(
                    P::QuotaExceeded,
                    if n == 1 {
                        format!("this token has {queued} jobs waiting, its limit; wait for one to start or dismiss one")
                    } else {
                        format!("this token has {queued} jobs waiting and may have {limit}: {n} more do not fit; wait for some to start or dismiss some")
                    },
                )
                .retry_after(RETRY_AFTER_SECONDS));
            }
        }
        if self.shutting_down.load(Ordering::SeqCst) {
            return Err(Problem::new(P::QueueFull, "the server is shutting down")
                .retry_after(RETRY_AFTER_SECONDS));
        }
        if q.len() + n > self.queue_capacity {
            return Err(Problem::new(
                P::QueueFull,
                if n == 1 {
                    format!(
                        "{} jobs are waiting, the queue's capacity; try again later",
                        q.len()
                    )
                } else {
                    format!(
                        "{} jobs are waiting and the queue holds {}: the {n} jobs do not fit; try again later",
                        q.len(),
                        self.queue_capacity
                    )
                },
            )
            .retry_after(RETRY_AFTER_SECONDS));
        }
        let mut infos = Vec::with_capacity(n);
        for ((case, continues), case_json) in cases.into_iter().zip(jsons) {
            let mut rec = JobRecord::new(Uuid::new_v4(), case.name.clone(), case_json, Utc::now());
            rec.owner.clone_from(&owner);
            rec.continues = continues;
            self.store.insert(&rec).map_err(Problem::internal)?;
            infos.push(status_info(&rec));
            let job = LiveJob::new(rec, case, token.and_then(|t| t.max_running));
            lock(&self.live).insert(job.id, job.clone());
            q.push_back(job);
        }
        drop(q);
        for _ in 0..n {
            self.wake.notify_one();
        }
        Ok(infos)
    }

    /// A job's record, live if it is in memory.
    pub fn record(&self, id: Uuid) -> Result<Option<JobRecord>, Problem> {
        if let Some(j) = self.live(id) {
            return Ok(Some(j.record()));
        }
        self.store.get(id).map_err(Problem::internal)
    }

    pub fn info(&self, id: Uuid) -> Result<Option<StatusInfo>, Problem> {
        Ok(self.record(id)?.map(|r| status_info(&r)))
    }

    /// A page of jobs, newest first, and how many match in all.
    pub fn list(
        &self,
        filter: &super::store::JobFilter,
        who: &Principal,
        limit: u64,
        offset: u64,
    ) -> Result<(Vec<StatusInfo>, u64), Problem> {
        let mut filter = filter.clone();
        if !who.sees_all() {
            // A token sees its own jobs only ("" matches none: every token has an id).
            filter.owner = Some(who.owner().unwrap_or("").to_owned());
        }
        let (recs, total) = self
            .store
            .list(&filter, limit, offset)
            .map_err(Problem::internal)?;
        let live = lock(&self.live);
        let infos = recs
            .into_iter()
            .map(|r| match live.get(&r.id) {
                Some(j) => status_info(&j.record()),
                None => status_info(&r),
            })
            .collect();
        Ok((infos, total))
    }

    fn save(&self, r: &JobRecord) {
        if let Err(e) = self.store.update(r) {
            tracing::error!("saving job {}: {e}", r.id);
        }
    }

    fn remove_files(&self, id: Uuid) {
        let dir = self.job_dir(id);
        if dir.exists() {
            if let Err(e) = std::fs::remove_dir_all(&dir) {
                tracing::warn!("removing {}: {e}", dir.display());
            }
        }
    }

    /// Dismisses a job: a queued one never runs, a running one is cancelled (it stops within one
    /// step) and its files are deleted once it has stopped; a finished one has its files deleted.
    /// The record stays, `dismissed`.
    pub fn dismiss(&self, id: Uuid) -> Result<Option<StatusInfo>, Problem> {
        let now = Utc::now();
        if let Some(job) = self.live(id) {
            let mut r = lock(&job.record);
            let was = r.status;
            if was == JobStatus::Dismissed {
                return Ok(Some(status_info(&r)));
            }
            r.status = JobStatus::Dismissed;
            r.updated = now;
            match was {
                JobStatus::Accepted => {
                    lock(&self.queue).retain(|j| j.id != id);
                    r.message = Some("dismissed before it started".to_owned());
                    r.finished = Some(now);
                }
                JobStatus::Running => {
                    job.stop();
                    r.message = Some("dismissed while running; stopping".to_owned());
                }
                _ => {
                    r.message = Some(DISMISSED.to_owned());
                    self.remove_files(id);
                }
            }
            self.save(&r);
            let info = status_info(&r);
            drop(r);
            job.hub.publish_status(to_value(&info));
            if was == JobStatus::Accepted {
                job.hub.publish_end(json!({ "status": JobStatus::Dismissed, "message": info.message, "summary": null }));
                self.retire(id);
            }
            return Ok(Some(info));
        }
        let Some(mut r) = self.store.get(id).map_err(Problem::internal)? else {
            return Ok(None);
        };
        if r.status != JobStatus::Dismissed {
            r.status = JobStatus::Dismissed;
            r.updated = now;
            r.finished.get_or_insert(now);
            r.message = Some(DISMISSED.to_owned());
            self.remove_files(id);
            self.save(&r);
        }
        Ok(Some(status_info(&r)))
    }

    /// Stops a running job early and keeps what it has done: the run ends at its next step,
    /// writes a checkpoint and its results (`summary.json` status `stopped`, with the step, the
    /// time and the errors at that point), and the job becomes `successful` — its results
    /// downloadable, and it can be continued. A job that is not running is a `409`.
    pub fn stop(&self, id: Uuid) -> Result<Option<StatusInfo>, Problem> {
        let Some(job) = self.live(id) else {
            let Some(r) = self.store.get(id).map_err(Problem::internal)? else {
                return Ok(None);
            };
            return Err(not_running(id, r.status));
        };
        let mut r = lock(&job.record);
        if r.status != JobStatus::Running {
            return Err(not_running(id, r.status));
        }
        job.cancel.stop_and_keep();
        job.stopping.send_replace(true);
        r.message = Some("stopping on request; its results are kept".to_owned());
        r.updated = Utc::now();
        self.save(&r);
        let info = status_info(&r);
        drop(r);
        job.hub.publish_status(to_value(&info));
        Ok(Some(info))
    }

    /// Jobs waiting to run.
    pub fn queue_depth(&self) -> usize {
        lock(&self.queue).len()
    }

    /// Jobs running now.
    pub fn running(&self) -> usize {
        self.running.load(Ordering::SeqCst)
    }

    /// Jobs by status, from the store.
    pub fn counts(&self) -> Result<Vec<(JobStatus, u64)>, Problem> {
        self.store.counts().map_err(Problem::internal)
    }

    /// Particle-steps done by finished runs since the server started.
    pub fn particle_steps_total(&self) -> u64 {
        self.particle_steps_total.load(Ordering::Relaxed)
    }

    /// Current throughput of the running jobs, particle-steps/s.
    pub fn throughput(&self) -> f64 {
        lock(&self.live)
            .values()
            .map(|j| j.record())
            .filter(|r| r.status == JobStatus::Running)
            .filter_map(|r| r.metrics.map(|m| m.particle_steps_per_second))
            .sum()
    }

    /// Stops taking jobs, cancels the running ones (they go back to `accepted` and run again
    /// after a restart) and waits up to `grace` for them to stop. A run still going after that is
    /// left behind: its record is put back in the queue for the next start and its stream gets
    /// `end` (requeued), so nothing waits on it.
    pub async fn shutdown(&self, grace: Duration) {
        self.stop_all();
        // Idle workers exit.
        self.wake.notify_waiters();
        let _ = tokio::time::timeout(grace, async {
            loop {
                let idle = self.idle.notified();
                if self.running() == 0 {
                    break;
                }
                idle.await;
            }
        })
        .await;
        let stuck: Vec<Arc<LiveJob>> = lock(&self.live)
            .values()
            .filter(|j| lock(&j.record).status == JobStatus::Running)
            .cloned()
            .collect();
        for job in stuck {
            tracing::warn!(
                "job {} did not stop within {grace:?}; queued again for the next start",
                job.id
            );
            let mut r = lock(&job.record);
            r.status = JobStatus::Accepted;
            r.updated = Utc::now();
            r.message = Some(REQUEUED.to_owned());
            self.save(&r);
            let info = status_info(&r);
            drop(r);
            job.hub.publish_status(to_value(&info));
            job.hub.publish_end(json!({
                "status": info.status, "message": info.message, "requeued": true, "summary": null,
            }));
        }
    }

    /// Stops taking jobs and cancels the running ones, without waiting (they are queued again,
    /// as in [`JobManager::shutdown`]).
    pub fn stop_all(&self) {
        self.shutting_down.store(true, Ordering::SeqCst);
        self.detach.cancel();
        for j in lock(&self.live).values() {
            if lock(&j.record).status == JobStatus::Running {
                j.stop();
            }
        }
    }

    /// The first queued job whose owner is below its running limit.
    fn next_job(&self) -> Option<Arc<LiveJob>> {
        let mut q = lock(&self.queue);
        let by_owner = lock(&self.running_by_owner);
        let i = q.iter().position(|j| match (j.owner(), j.max_running) {
            (Some(o), Some(limit)) => by_owner.get(o).copied().unwrap_or(0) < limit,
            _ => true,
        })?;
        q.remove(i)
    }

    async fn worker(self: Arc<Self>) {
        loop {
            let wake = self.wake.notified();
            if self.shutting_down.load(Ordering::SeqCst) {
                return;
            }
            match self.next_job() {
                Some(job) => self.run(job).await,
                None => wake.await,
            }
        }
    }

    /// Moves a job to the ended list, evicting the oldest ended ones from memory.
    fn retire(&self, id: Uuid) {
        let mut ended = lock(&self.ended);
        ended.push_back(id);
        while ended.len() > KEEP_ENDED {
            if let Some(old) = ended.pop_front() {
                lock(&self.live).remove(&old);
            }
        }
    }

    async fn run(&self, job: Arc<LiveJob>) {
        let now = Utc::now();
        let info = {
            let mut r = lock(&job.record);
            if r.status != JobStatus::Accepted {
                return;
            }
            r.status = JobStatus::Running;
            // A job resumed after a restart keeps the time it first started.
            r.started.get_or_insert(now);
            r.updated = now;
            r.message = Some("running".to_owned());
            self.save(&r);
            status_info(&r)
        };
        let owner = job.owner().map(str::to_owned);
        self.running.fetch_add(1, Ordering::SeqCst);
        if let Some(o) = &owner {
            *lock(&self.running_by_owner).entry(o.clone()).or_insert(0) += 1;
        }
        job.hub.publish_status(to_value(&info));
        let dir = self.job_dir(job.id);
        let start = self.start_of(&job.record(), &dir);
        let case = lock(&job.case).take();
        let outcome = match (start, std::fs::create_dir_all(&dir), case) {
            (Err(e), _, _) => ExecOutcome::Error(e),
            (_, Err(e), _) => ExecOutcome::Error(format!("creating {}: {e}", dir.display())),
            (_, _, None) => ExecOutcome::Error("the job's case is gone".to_owned()),
            (Ok(start), Ok(()), Some(case)) => {
                let (observer, taps) = StreamObserver::new(Some(case.clone()));
                let pump = tokio::spawn(pump(taps, job.clone(), dir.clone()));
                let mut exec = self.executor.execute(ExecRequest {
                    job: job.id,
                    case,
                    out_dir: dir.clone(),
                    observer: Box::new(observer),
                    cancel: job.cancel.clone(),
                    budget: self.budget,
                    start,
                    detach: self.detach.clone(),
                });
                let mut stopping = job.stopping.subscribe();
                let abandoned = async move {
                    let _ = stopping.wait_for(|s| *s).await;
                    tokio::time::sleep(ABANDON_AFTER).await;
                };
                let done = tokio::select! {
                    o = &mut exec => Some(o),
                    _ = abandoned => None,
                };
                match done {
                    Some(o) => {
                        let _ = pump.await;
                        o
                    }
                    None => {
                        // The run ignored its cancel token for ABANDON_AFTER: free the slot now;
                        // whatever it leaves is removed when it does return.
                        pump.abort();
                        let dismissed = lock(&job.record).status == JobStatus::Dismissed;
                        let dir = dir.clone();
                        tokio::spawn(async move {
                            let _ = exec.await;
                            if dismissed {
                                let _ = tokio::fs::remove_dir_all(&dir).await;
                            }
                        });
                        ExecOutcome::Error(format!(
                            "the run did not stop within {} s of being cancelled and was abandoned",
                            ABANDON_AFTER.as_secs()
                        ))
                    }
                }
            }
        };
        // A run stopped on request was not scored at its stop (the solver returns at once);
        // its final score comes from its files, off the solver thread, before `end`.
        if let ExecOutcome::Finished(s) = &outcome {
            if s.status == RunStatus::Stopped && lock(&job.record).status == JobStatus::Running {
                let case = crate::cases::parse_case(&job.record().case_json).ok();
                let dir = self.job_dir(job.id);
                let score = tokio::task::spawn_blocking(move || {
                    let last = crate::io::json::read_final_json(&dir.join("final.json")).ok()?;
                    super::ws::final_score(&case?, &last, &dir)
                })
                .await
                .ok()
                .flatten();
                if let Some(sc) = score {
                    job.hub.publish_score(to_value(&sc));
                }
            }
        }
        self.finish(&job, outcome);
        self.running.fetch_sub(1, Ordering::SeqCst);
        if let Some(o) = &owner {
            let mut by_owner = lock(&self.running_by_owner);
            if let Some(n) = by_owner.get_mut(o) {
                *n = n.saturating_sub(1);
                if *n == 0 {
                    by_owner.remove(o);
                }
            }
        }
        self.idle.notify_waiters();
        // A job held back by its owner's running limit may go now.
        self.wake.notify_waiters();
    }

    /// Where job `r`'s run starts. A folder with checkpoints is a run the server stopped
    /// (restart, shutdown, crash): it resumes from the newest valid one. Otherwise the folder
    /// is emptied and the run starts afresh, or from the job it continues.
    fn start_of(&self, r: &JobRecord, dir: &Path) -> Result<crate::run::Start, String> {
        use crate::run::checkpoint::{continuation_source, has_checkpoints};
        if self.executor.runs_elsewhere(r.id) {
            // Submitted before a restart and perhaps still running: the folder is the run's.
            return Ok(crate::run::Start::Resume);
        }
        if has_checkpoints(dir) {
            return Ok(crate::run::Start::Resume);
        }
        if let Err(e) = std::fs::remove_dir_all(dir) {
            if e.kind() != std::io::ErrorKind::NotFound {
                return Err(format!("emptying {}: {e}", dir.display()));
            }
        }
        match r.continues {
            None => Ok(crate::run::Start::Fresh),
            Some(src) => match continuation_source(&self.job_dir(src)) {
                Some(checkpoint) => Ok(crate::run::Start::Continue {
                    checkpoint,
                    source: format!("job {src}"),
                }),
                None => Err(format!(
                    "job {src}, which this job continues, has no end-state checkpoint any more (dismissed?)"
                )),
            },
        }
    }

    fn finish(&self, job: &LiveJob, outcome: ExecOutcome) {
        let now = Utc::now();
        let mut r = lock(&job.record);
        if r.status == JobStatus::Accepted {
            // Queued again by a shutdown that gave up waiting for this run.
            return;
        }
        let summary = match &outcome {
            ExecOutcome::Finished(s) => Some(s.clone()),
            _ => None,
        };
        if let Some(s) = &summary {
            self.particle_steps_total.fetch_add(
                (s.particles.fluid as u64).saturating_mul(s.steps),
                Ordering::Relaxed,
            );
            r.metrics = Some(final_metrics(r.metrics.take(), s));
            r.provenance.clone_from(&s.provenance);
        }
        let cancelled = summary
            .as_ref()
            .is_some_and(|s| s.status == RunStatus::Cancelled);
        let mut requeued = false;
        if r.status == JobStatus::Dismissed {
            r.message = Some(DISMISSED.to_owned());
            r.finished = Some(now);
            self.remove_files(job.id);
        } else if let ExecOutcome::Detached(why) = &outcome {
            // The run goes on without this server; the next start follows it again.
            r.status = JobStatus::Accepted;
            r.message = Some(why.clone());
            requeued = true;
        } else if cancelled && self.shutting_down.load(Ordering::SeqCst) {
            // Graceful shutdown: the run wrote a checkpoint as it stopped and resumes from it
            // after the restart; its files stay.
            r.status = JobStatus::Accepted;
            r.message = Some(REQUEUED.to_owned());
            requeued = true;
        } else {
            let (status, message) = match &outcome {
                ExecOutcome::Finished(s) => {
                    let why = || s.reason.clone().unwrap_or_else(|| s.status.to_string());
                    match s.status {
                        st if st.is_result() => (JobStatus::Successful, why()),
                        RunStatus::Cancelled => (JobStatus::Dismissed, why()),
                        _ => (JobStatus::Failed, why()),
                    }
                }
                ExecOutcome::Error(e) => (JobStatus::Failed, e.clone()),
                ExecOutcome::Panicked(p) => {
                    (JobStatus::Failed, format!("the solver panicked: {p}"))
                }
                // Handled above (queued again); listed so the match stays exhaustive.
                ExecOutcome::Detached(why) => (JobStatus::Accepted, why.clone()),
            };
            if status == JobStatus::Successful {
                r.progress = 100;
            }
            r.status = status;
            r.message = Some(message);
            r.finished = Some(now);
        }
        r.updated = now;
        self.save(&r);
        let info = status_info(&r);
        drop(r);
        job.hub.publish_status(to_value(&info));
        job.hub.publish_end(json!({
            "status": info.status,
            "message": info.message,
            "requeued": requeued,
            "summary": summary,
        }));
        self.retire(job.id);
    }
}

fn not_running(id: Uuid, status: JobStatus) -> Problem {
    Problem::new(
        P::JobConflict,
        format!("job {id} is {status}; only a running job can be stopped (dismiss a queued one)"),
    )
    .with_instance(format!("/jobs/{id}/stop"))
}

fn final_metrics(prev: Option<Metrics>, s: &Summary) -> Metrics {
    let mut m = prev.unwrap_or_default();
    m.step = s.steps;
    m.simulated_time = s.simulated_time;
    m.particle_steps_per_second = s.particle_steps_per_second;
    m.eta_seconds = Some(0.0);
    m.particles = Particles {
        fluid: s.particles.fluid as u64,
        boundary: s.particles.boundary as u64,
    };
    if s.residual.is_finite() {
        if let Some(first) = m.residuals.keys().next().cloned() {
            m.residuals.insert(first, s.residual);
        }
    }
    m
}

/// Moves the observer's events onto the job's hub (seq, replay, broadcast) and its metrics.
async fn pump(mut taps: Taps, job: Arc<LiveJob>, dir: PathBuf) {
    let hub = job.hub.clone();
    let mut last: Option<Arc<Snapshot>> = None;
    let publish_latest = |last: &mut Option<Arc<Snapshot>>, taps: &Taps| {
        let latest = taps.snapshots.borrow().clone();
        if let Some((s, total)) = latest {
            if !last.as_ref().is_some_and(|l| Arc::ptr_eq(l, &s)) {
                *last = Some(s.clone());
                hub.publish_snapshot(s, total);
            }
        }
    };
    let mut last_score: Option<Arc<crate::run::live::LiveScore>> = None;
    let publish_score = |last: &mut Option<Arc<crate::run::live::LiveScore>>, taps: &Taps| {
        let latest = taps.scores.borrow().clone();
        if let Some(sc) = latest {
            if !last.as_ref().is_some_and(|l| Arc::ptr_eq(l, &sc)) {
                *last = Some(sc.clone());
                hub.publish_score(to_value(&*sc));
            }
        }
    };
    let lagged = |taps: &Taps| {
        let d = taps.dropped.swap(0, Ordering::Relaxed);
        if d > 0 {
            hub.publish(
                Kind::Lagged,
                &json!({ "missed": d, "source": "solver", "reason": "the solver outpaced the stream; progress messages were dropped" }),
            );
        }
    };
    while let Some(ev) = taps.events.recv().await {
        match ev {
            super::observe::Event::Start(info) => {
                let mut cols = vec!["step".to_owned(), "time".to_owned(), "dt".to_owned()];
                cols.extend(info.residual_names.iter().cloned());
                hub.set_columns(cols);
                let mut r = lock(&job.record);
                let m = r.metrics.get_or_insert_with(Metrics::default);
                m.particles = Particles {
                    fluid: info.fluid_particles as u64,
                    boundary: info.boundary_particles as u64,
                };
                drop(r);
                hub.publish(
                    Kind::Log,
                    &json!({ "message": format!("started: {} ({} + {} particles)", info.method, info.fluid_particles, info.boundary_particles) }),
                );
            }
            super::observe::Event::Progress(m, p) => {
                let pct = (p * 100.0).clamp(0.0, 99.0) as u8;
                {
                    let mut r = lock(&job.record);
                    r.progress = pct;
                    r.metrics = Some(m.clone());
                    r.updated = Utc::now();
                }
                hub.publish(Kind::Progress, &json!({ "progress": pct, "metrics": m }));
            }
            super::observe::Event::Rows(rows) => {
                hub.publish_rows(rows);
            }
            super::observe::Event::Snapshot => publish_latest(&mut last, &taps),
            super::observe::Event::Score => {
                // The scored state's snapshot goes out first.
                publish_latest(&mut last, &taps);
                publish_score(&mut last_score, &taps);
            }
            super::observe::Event::Log(message) => {
                hub.publish(Kind::Log, &json!({ "message": message }));
            }
            super::observe::Event::Resumed {
                step,
                message,
                own_history,
            } => {
                // The stream's residual history goes back to step 0: the rows the earlier
                // sessions wrote, up to the checkpoint (read before or after the run cuts the
                // file back to it: the filter keeps the same rows; those rows were fsynced
                // before the checkpoint, and a row torn by a concurrent cut — fewer cells than
                // the header — is dropped).
                if own_history {
                    let csv = dir.join("residuals.csv");
                    let rows = tokio::task::spawn_blocking(move || super::ws::residual_rows(&csv))
                        .await
                        .ok()
                        .flatten();
                    if let Some((header, rows)) = rows {
                        let rows: Vec<Vec<f64>> = rows
                            .into_iter()
                            .filter(|r| {
                                r.len() == header.len()
                                    && r.first().is_some_and(|&s| s <= step as f64)
                            })
                            .collect();
                        hub.set_columns(header);
                        if !rows.is_empty() {
                            hub.publish_rows(rows);
                        }
                    }
                }
                // In the server log too: a skipped (damaged) checkpoint is named here.
                if message.contains("skipped") {
                    tracing::warn!("job {}: {message}", job.id);
                } else {
                    tracing::info!("job {}: {message}", job.id);
                }
                let info = {
                    let mut r = lock(&job.record);
                    r.message = Some(message.clone());
                    r.updated = Utc::now();
                    status_info(&r)
                };
                hub.publish(Kind::Log, &json!({ "message": message }));
                hub.publish_status(to_value(&info));
            }
        }
        lagged(&taps);
    }
    let rows = std::mem::take(&mut *lock(&taps.leftover));
    if !rows.is_empty() {
        hub.publish_rows(rows);
    }
    publish_latest(&mut last, &taps);
    publish_score(&mut last_score, &taps);
    lagged(&taps);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Defect (CI, stop 23): a server restarted while a Slurm job ran deleted that job's
    /// snapshot temporary file mid-write (another process's id looks like a dead writer's), and
    /// the job failed on its rename. The folders of jobs running elsewhere are now left alone.
    #[test]
    fn the_start_sweep_spares_the_folders_of_jobs_running_elsewhere() {
        let dir = tempfile::tempdir().unwrap();
        let (away, here) = (Uuid::new_v4(), Uuid::new_v4());
        let temp = |id: Uuid| {
            let snaps = dir.path().join(id.to_string()).join("snapshots");
            std::fs::create_dir_all(&snaps).unwrap();
            // A process id that is not this one: to the sweep, a dead writer's.
            let f = snaps.join(format!(".c_00001.vtu.tmp-{}-0", std::process::id() + 1));
            std::fs::write(&f, b"half").unwrap();
            f
        };
        let (in_flight, debris) = (temp(away), temp(here));
        // A stray file beside the job folders is not a job and is not swept into.
        std::fs::write(dir.path().join("notes.txt"), b"x").unwrap();
        let removed = remove_stale_temps_of_jobs(dir.path(), |id| id == away).unwrap();
        assert_eq!(removed, 1);
        assert!(
            in_flight.exists(),
            "the running job's write in flight was deleted"
        );
        assert!(
            !debris.exists(),
            "the dead writer's temporary file is still there"
        );
    }
}
