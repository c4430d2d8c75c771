//! Checkpoints of a run in its results folder (`checkpoints/`): how a run starts ([`Start`]),
//! the record each checkpoint file holds ([`Record`]), the writer thread that puts them on disk
//! off the solver's thread ([`Writer`]), and finding the one to resume from.
//!
//! The solver's thread pays for one copy of the state ([`crate::sph::runner::run_from`] builds
//! the [`Checkpoint`]); encoding, the checksum, the fsyncs and the rename happen on the writer
//! thread. While a write is in flight no new periodic checkpoint is started. Before a checkpoint
//! is written, `residuals.csv` is flushed (solver thread) and fsynced (writer thread), so a
//! checkpoint never refers to rows a power cut could lose; snapshots and the `.pvd` are fsynced
//! as they are written.
//!
//! File format: [`crate::io::checkpoint`].

use crate::cases::model::StopRule;
use crate::cases::Case;
use crate::io::checkpoint as ckpt;
use crate::io::IoError;
use crate::sph::checkpoint::{Checkpoint, Moment};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// The checkpoint folder inside a results folder.
pub const DIR: &str = "checkpoints";

/// Periodic checkpoints kept while a run goes: the newest two, so a damaged newest one (a
/// power cut mid-write on a file system that tears renames) still leaves one to resume from.
pub const KEEP: usize = 2;

/// How a run starts.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum Start {
    /// From the case's initial state, in an empty (or fresh) folder.
    #[default]
    Fresh,
    /// From the newest valid checkpoint in the results folder, continuing its files
    /// (`residuals.csv` and the snapshot series are cut back to the checkpoint's step); from the
    /// initial state in an emptied folder when there is none.
    Resume,
    /// From another run's checkpoint file (its end state, `checkpoints/final.tait`, or a periodic
    /// one), into a new folder, under a case that may differ from that run's only in
    /// [`continuation_key`]'s free fields (a later `t_end`, a tighter tolerance, …). `source`
    /// names the earlier run in the provenance.
    Continue { checkpoint: PathBuf, source: String },
}

/// What a checkpoint file holds (the payload of [`crate::io::checkpoint`]'s format). Generic
/// over the checkpoint so it is written from a reference and read into an owned value.
#[derive(Debug, Serialize, Deserialize)]
pub struct Record<C> {
    /// The Tait version that wrote it.
    pub tait_version: String,
    /// SHA-256 of the `case.json` the run was started with.
    pub case_sha256: String,
    /// [`continuation_key`] of that case.
    pub case_key: String,
    /// Wall time the run had taken up to this checkpoint, s, over all its sessions.
    pub wall_seconds: f64,
    /// The run's provenance so far, as JSON (start time, earlier resumes, continued from).
    pub provenance: String,
    pub checkpoint: C,
}

/// The record as read back.
pub type Loaded = Record<Checkpoint>;

/// A digest of the case with the fields a continuation may change blanked out: its name and
/// description, the stop rule and its numbers (`run.stop`, `t_end`, `steady_tolerance`,
/// `max_steps`) and the output settings other than `residual_every` (which the fluid residual
/// sampler's state depends on). Everything that shapes the scene or its numerics must match.
pub fn continuation_key(case: &Case) -> String {
    let json = serde_json::to_vec(&continuation_free(case)).unwrap_or_default();
    super::provenance::sha256_hex(&json)
}

/// `case` with the fields a continuation may change blanked.
fn continuation_free(case: &Case) -> Case {
    let mut c = case.clone();
    c.name.clear();
    c.description = None;
    c.run.stop = StopRule::Time;
    c.run.t_end = None;
    c.run.steady_tolerance = 0.0;
    c.run.max_steps = 0;
    c.output.snapshot_interval = None;
    c.output.snapshot_every = 0;
    c.output.vtk = true;
    c.output.checkpoint_interval = None;
    c.output.keep_checkpoints = false;
    c
}

/// The first field (a JSON path such as `physics.fluid.viscosity`) in which `next` differs from
/// `earlier` beyond what a continuation may change; `None` when `next` may continue a run of
/// `earlier` (their [`continuation_key`]s are equal).
pub fn continuation_difference(earlier: &Case, next: &Case) -> Option<String> {
    fn first_diff(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Option<String> {
        use serde_json::Value as V;
        let join = |k: &str| {
            if path.is_empty() {
                k.to_owned()
            } else {
                format!("{path}.{k}")
            }
        };
        match (a, b) {
            (V::Object(x), V::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => first_diff(p, q, &join(k)),
                    _ => Some(join(k)),
                })
            }
            (V::Array(x), V::Array(y)) if x.len() == y.len() => x
                .iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (p, q))| first_diff(p, q, &format!("{path}[{i}]"))),
            _ if a == b => None,
            _ => Some(if path.is_empty() {
                "(the case)".to_owned()
            } else {
                path.to_owned()
            }),
        }
    }
    let a = serde_json::to_value(continuation_free(earlier)).ok()?;
    let b = serde_json::to_value(continuation_free(next)).ok()?;
    first_diff(&a, &b, "")
}

/// The checkpoint a continuation of the run in results folder `dir` starts from: its end state
/// (`checkpoints/final.tait`) when it ran to the end, else its newest periodic checkpoint (a
/// stopped run's is written at the stop).
pub fn continuation_source(dir: &Path) -> Option<PathBuf> {
    let d = dir.join(DIR);
    let end = d.join(ckpt::FINAL_NAME);
    if end.is_file() {
        return Some(end);
    }
    ckpt::list(&d).ok()?.pop().map(|(_, p)| p)
}

/// Whether results folder `dir` holds any periodic checkpoint (a run to resume).
pub fn has_checkpoints(dir: &Path) -> bool {
    ckpt::list(&dir.join(DIR)).is_ok_and(|l| !l.is_empty())
}

/// Reads one checkpoint file.
pub fn load_file(path: &Path) -> Result<Loaded, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::read(path, e))?;
    ckpt::decode(path, &bytes)
}

/// The newest valid periodic checkpoint of the results folder `dir`, and what was skipped
/// (damaged or of another format version) on the way.
pub fn load_latest(dir: &Path) -> Result<ckpt::Found<Loaded>, IoError> {
    ckpt::load_latest::<Loaded>(&dir.join(DIR))
}

/// What the writer thread reports back.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct WriterReport {
    /// Checkpoints written.
    pub written: u64,
    /// Bytes the checkpoint folder holds now.
    pub bytes_on_disk: u64,
    /// Size of the last checkpoint, bytes.
    pub last_bytes: u64,
    /// Time the last one took on the writer thread (encode, checksum, fsyncs, rename), s.
    pub last_seconds: f64,
    /// Writes that failed, and the first failure.
    pub failures: u64,
    pub first_error: Option<String>,
}

/// One checkpoint to write.
struct Job {
    record: Record<Arc<Checkpoint>>,
    /// Files to fsync before the checkpoint is written (the residual log).
    sync: Vec<std::fs::File>,
}

/// The thread that writes checkpoints, one at a time, in order.
pub(crate) struct Writer {
    tx: Option<SyncSender<Job>>,
    handle: Option<JoinHandle<()>>,
    busy: Arc<AtomicBool>,
    report: Arc<Mutex<WriterReport>>,
}

impl Writer {
    /// A writer into `results/checkpoints`; `keep_all` keeps the periodic checkpoints after a
    /// successful end (else only `final.tait` stays).
    pub(crate) fn start(results: &Path, keep_all: bool) -> Self {
        let dir = results.join(DIR);
        let (tx, rx) = sync_channel::<Job>(2);
        let busy = Arc::new(AtomicBool::new(false));
        let report = Arc::new(Mutex::new(WriterReport::default()));
        let (b, r, d) = (busy.clone(), report.clone(), dir);
        let handle = std::thread::Builder::new()
            .name("tait-checkpoint".to_owned())
            .spawn(move || {
                for job in rx {
                    let t0 = Instant::now();
                    let result = write_job(&d, job, keep_all);
                    let mut rep = r.lock().unwrap_or_else(|e| e.into_inner());
                    match result {
                        Ok(bytes) => {
                            rep.written += 1;
                            rep.last_bytes = bytes;
                            rep.last_seconds = t0.elapsed().as_secs_f64();
                        }
                        Err(e) => {
                            rep.failures += 1;
                            rep.first_error.get_or_insert(e);
                        }
                    }
                    rep.bytes_on_disk = folder_bytes(&d);
                    drop(rep);
                    b.store(false, Ordering::Release);
                }
            })
            .ok();
        Self {
            tx: handle.as_ref().map(|_| tx),
            handle,
            busy,
            report,
        }
    }

    /// Whether a write is in flight.
    pub(crate) fn busy(&self) -> bool {
        self.busy.load(Ordering::Acquire)
    }

    /// Hands a checkpoint to the thread (blocking only if two are already queued, which the
    /// `busy` check prevents for periodic ones).
    pub(crate) fn send(&self, record: Record<Arc<Checkpoint>>, sync: Vec<std::fs::File>) {
        if let Some(tx) = &self.tx {
            self.busy.store(true, Ordering::Release);
            if tx.send(Job { record, sync }).is_err() {
                self.busy.store(false, Ordering::Release);
            }
        }
    }

    pub(crate) fn report(&self) -> WriterReport {
        self.report
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Waits for every queued checkpoint to be written; returns the final report.
    pub(crate) fn finish(mut self) -> WriterReport {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        self.report()
    }
}

/// Writes one checkpoint; returns its size.
fn write_job(dir: &Path, job: Job, keep_all: bool) -> Result<u64, String> {
    for f in &job.sync {
        f.sync_data()
            .map_err(|e| format!("syncing the residual log: {e}"))?;
    }
    let Job { record, .. } = job;
    let moment = record.checkpoint.moment;
    let step = record.checkpoint.runner.step;
    let view = Record {
        tait_version: record.tait_version,
        case_sha256: record.case_sha256,
        case_key: record.case_key,
        wall_seconds: record.wall_seconds,
        provenance: record.provenance,
        checkpoint: &*record.checkpoint,
    };
    // Streamed into the file: the state is not encoded in memory beside itself.
    let len = match moment {
        Moment::End => {
            let len =
                ckpt::write_at(&dir.join(ckpt::FINAL_NAME), &view).map_err(|e| e.to_string())?;
            if !keep_all {
                ckpt::prune(dir, 0).map_err(|e| e.to_string())?;
            }
            len
        }
        Moment::Interval | Moment::Cancelled => {
            ckpt::write(dir, step, &view, KEEP)
                .map_err(|e| e.to_string())?
                .1
        }
    };
    Ok(len)
}

/// Bytes of the files in `dir` (0 if it cannot be read).
pub(crate) fn folder_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir).map_or(0, |rd| {
        rd.filter_map(|e| e.ok())
            .filter_map(|e| e.metadata().ok())
            .filter(|m| m.is_file())
            .map(|m| m.len())
            .sum()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cavity() -> Case {
        crate::cases::parse_case(include_str!("../../cases/lid_driven_cavity.json")).unwrap()
    }

    /// The fields a continuation may change leave the key alone; any other field changes it and
    /// is the one named.
    #[test]
    fn continuation_names_the_field_that_differs() {
        let a = cavity();
        let mut later = a.clone();
        later.name = "longer".into();
        later.run.t_end = Some(20.0);
        later.output.checkpoint_interval = None;
        assert_eq!(continuation_key(&a), continuation_key(&later));
        assert_eq!(continuation_difference(&a, &later), None);
        let mut other = a.clone();
        other.resolution.nx = Some(51);
        assert_ne!(continuation_key(&a), continuation_key(&other));
        assert_eq!(
            continuation_difference(&a, &other).as_deref(),
            Some("resolution.nx")
        );
        let mut other = a.clone();
        other.output.residual_every = 7;
        assert_eq!(
            continuation_difference(&a, &other).as_deref(),
            Some("output.residual_every")
        );
    }
}
