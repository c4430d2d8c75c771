//! Runs jobs on a Slurm cluster: each job is an `sbatch` of the same CLI a user would run
//! (`tait run CASE --out DIR --events …`), the results folder on a file system shared with the
//! nodes. Progress comes from the worker itself — the run's event log
//! ([`crate::run::events`]), followed and played into the job's observer, so the stream and the
//! browser view are those of a local job — and Slurm's own state (`scontrol show job`) is the
//! liveness check. Nothing here schedules: Slurm does (issue #16; docs/slurm.md).
//!
//! Per job, under `{data}/slurm/{job}/` (shared too): `job.sh` (the batch script), `case.json`
//! (the submitted case), `job_id` (Slurm's id, written once `sbatch` answered: what a restarted
//! server re-attaches by), `events.jsonl` and `live/snapshot.json` (the run's events), and
//! `slurm-{id}.out` (the batch output, appended across requeues). When the job ends, the batch
//! output is copied into the results folder as `slurm.log` and the folder is removed.
//!
//! How each ending maps (see [`outcome`]): a run whose last session wrote its `end` and its
//! `summary.json` is that summary, whatever exit code Slurm saw (a diverged run exits 1); a
//! `cancelled` summary or a `CANCELLED` job nobody here asked to stop is a failure naming it;
//! `FAILED`, `TIMEOUT`, `OUT_OF_MEMORY`, `NODE_FAIL`, `PREEMPTED`, … without a summary are
//! failures with Slurm's state, reason and exit code and the batch output's last lines. A job
//! Slurm requeues (preemption, `scontrol requeue`, a node failure) runs `job.sh` again, which
//! resumes from the newest checkpoint in the results folder.

use super::config::SlurmConfig;
use super::executor::{ExecFuture, ExecOutcome, ExecRequest, Executor};
use crate::run::events::{EventFollower, Replay};
use crate::run::{Start, Summary};
use crate::sph::observer::Observer;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use uuid::Uuid;

/// How long one `sbatch`/`scontrol`/`scancel` call may take before it is killed.
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(30);
/// How long Slurm may be unreachable before a followed job is given up as failed.
pub const UNREACHABLE_FOR: Duration = Duration::from_secs(300);
/// How long a job may take to end after `scancel` before the executor stops waiting.
pub const CANCEL_WAIT: Duration = Duration::from_secs(8);
/// Bytes of the event log read per look (one look is bounded; a backlog takes several).
const EVENT_BYTES: u64 = 4 << 20;
/// The batch output's last bytes quoted in a failure's message.
const OUT_TAIL: u64 = 600;

/// The [`Executor`] that hands jobs to Slurm.
#[derive(Clone)]
pub struct SlurmExecutor {
    cfg: SlurmConfig,
    /// `{data}/slurm`.
    work: PathBuf,
    /// The `tait` binary the batch script runs.
    tait: PathBuf,
}

/// Slurm's view of a job (`scontrol show job -o`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobState {
    /// `PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, `CANCELLED`, `TIMEOUT`, …
    pub state: String,
    pub reason: String,
    pub exit_code: String,
    pub restarts: u32,
}

impl JobState {
    /// Whether the job is over for good (a requeued job passes through `REQUEUED`/`PENDING`,
    /// not these).
    pub fn is_final(&self) -> bool {
        matches!(
            self.state.as_str(),
            "COMPLETED"
                | "FAILED"
                | "CANCELLED"
                | "TIMEOUT"
                | "OUT_OF_MEMORY"
                | "NODE_FAIL"
                | "BOOT_FAIL"
                | "DEADLINE"
                | "PREEMPTED"
                | "REVOKED"
                | "SPECIAL_EXIT"
        )
    }

    /// "FAILED (reason NonZeroExitCode, exit code 1:0)".
    pub fn describe(&self) -> String {
        let mut s = self.state.clone();
        let mut parts = Vec::new();
        if !self.reason.is_empty() && self.reason != "None" {
            parts.push(format!("reason {}", self.reason));
        }
        if !self.exit_code.is_empty() {
            parts.push(format!("exit code {}", self.exit_code));
        }
        if self.restarts > 0 {
            parts.push(format!("requeued {} time(s)", self.restarts));
        }
        if !parts.is_empty() {
            s.push_str(&format!(" ({})", parts.join(", ")));
        }
        s
    }
}

/// Parses one line of `scontrol show job -o ID`.
pub fn parse_scontrol(line: &str) -> Option<JobState> {
    let field = |name: &str| {
        line.split_whitespace()
            .find_map(|kv| kv.strip_prefix(name)?.strip_prefix('='))
            .map(str::to_owned)
    };
    Some(JobState {
        state: field("JobState")?,
        reason: field("Reason").unwrap_or_default(),
        exit_code: field("ExitCode").unwrap_or_default(),
        restarts: field("Restarts").and_then(|r| r.parse().ok()).unwrap_or(0),
    })
}

/// `'…'` for `sh`, whatever the path holds.
fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// Runs `cmd` to its end within [`COMMAND_TIMEOUT`] (killed otherwise): stdout, or an error
/// naming the command and quoting its stderr.
fn run_command(mut cmd: Command) -> Result<String, String> {
    let name = format!("{:?}", cmd.get_program());
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("{name}: {e}"))?;
    // Readers on their own threads, so a chatty command cannot fill a pipe and stall.
    let mut out = child.stdout.take();
    let mut err = child.stderr.take();
    let out_t = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(o) = out.as_mut() {
            let _ = o.take(1 << 20).read_to_string(&mut s);
        }
        s
    });
    let err_t = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(e) = err.as_mut() {
            let _ = e.take(1 << 16).read_to_string(&mut s);
        }
        s
    });
    let deadline = Instant::now() + COMMAND_TIMEOUT;
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Ok(s),
            Ok(None) if Instant::now() >= deadline => {
                let _ = child.kill();
                let _ = child.wait();
                break Err(format!(
                    "{name} did not answer within {} s",
                    COMMAND_TIMEOUT.as_secs()
                ));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => break Err(format!("{name}: {e}")),
        }
    };
    let stdout = out_t.join().unwrap_or_default();
    let stderr = err_t.join().unwrap_or_default();
    let status = status?;
    if status.success() {
        Ok(stdout)
    } else {
        Err(format!("{name} {status}: {}", stderr.trim()))
    }
}

/// The last bytes of a text file, for a failure's message.
fn tail(path: &Path, bytes: u64) -> String {
    use std::io::{Seek, SeekFrom};
    let Ok(mut f) = std::fs::File::open(path) else {
        return String::new();
    };
    let len = f.metadata().map_or(0, |m| m.len());
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(bytes)));
    let mut buf = Vec::new();
    let _ = f.read_to_end(&mut buf);
    String::from_utf8_lossy(&buf).trim().to_owned()
}

/// What a job ended as, from what it left: the last session's `end` and `summary.json`, or
/// else Slurm's final state. `asked`: this server cancelled or stopped it.
pub fn outcome(
    id: &str,
    ended: bool,
    summary: Option<Summary>,
    state: Option<&JobState>,
    asked: bool,
    out_tail: &str,
) -> ExecOutcome {
    let where_ = if out_tail.is_empty() {
        String::new()
    } else {
        format!("; its output ends: {out_tail}")
    };
    match (ended, summary) {
        (true, Some(s)) if s.status == crate::run::RunStatus::Cancelled && !asked => ExecOutcome::Error(format!(
            "Slurm job {id} was interrupted outside Tait (SIGINT) at step {} and ended {}",
            s.steps,
            state.map_or("gone".to_owned(), JobState::describe)
        )),
        (true, Some(s)) => ExecOutcome::Finished(Box::new(s)),
        _ => match state {
            Some(st) if st.state == "CANCELLED" && !asked => ExecOutcome::Error(format!(
                "Slurm job {id} was cancelled outside Tait (scancel, or an administrator): {}{where_}",
                st.describe()
            )),
            Some(st) if st.state == "CANCELLED" => {
                ExecOutcome::Error(format!("Slurm job {id} was cancelled: {}", st.describe()))
            }
            Some(st) => ExecOutcome::Error(format!(
                "Slurm job {id} ended {} without writing its results{where_}",
                st.describe()
            )),
            None => ExecOutcome::Error(format!(
                "Slurm job {id} is no longer known to Slurm and left no results{where_}"
            )),
        },
    }
}

impl SlurmExecutor {
    /// An executor keeping its per-job folders under `{data_dir}/slurm`.
    pub fn new(cfg: SlurmConfig, data_dir: &Path) -> Result<Self, String> {
        let tait = match &cfg.tait {
            Some(t) => t.clone(),
            None => std::env::current_exe().map_err(|e| format!("this binary's path: {e}"))?,
        };
        let work = std::path::absolute(data_dir.join("slurm"))
            .map_err(|e| format!("{}: {e}", data_dir.display()))?;
        std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
        Ok(Self { cfg, work, tait })
    }

    /// Job `job`'s folder.
    pub fn dir(&self, job: Uuid) -> PathBuf {
        self.work.join(job.to_string())
    }

    fn tool(&self, name: &str) -> Command {
        match &self.cfg.bin {
            Some(b) => Command::new(b.join(name)),
            None => Command::new(name),
        }
    }

    /// Slurm's state of job `id`; `Ok(None)` once Slurm no longer knows it.
    pub fn state(&self, id: &str) -> Result<Option<JobState>, String> {
        let mut c = self.tool("scontrol");
        c.args(["show", "job", "-o", id]);
        match run_command(c) {
            Ok(out) => Ok(out.lines().find_map(parse_scontrol)),
            Err(e) if e.contains("Invalid job id") => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn scancel(&self, id: &str, signal: Option<&str>) -> Result<(), String> {
        let mut c = self.tool("scancel");
        if let Some(s) = signal {
            // The batch step is `tait run` itself (the script `exec`s it).
            c.args(["--batch", "--signal", s]);
        }
        c.arg(id);
        run_command(c).map(|_| ())
    }

    /// What a job asks Slurm for: CPUs, memory (MB) and time (minutes).
    fn resources(&self, req: &ExecRequest) -> (u32, u64, u64) {
        let cpus = self.cfg.cpus;
        let est = crate::run::estimate(&req.case);
        let mem = (est.estimated_memory_bytes as f64 * 1.5 / 1e6) as u64 + 256;
        // The cost estimate is for 2 cores; the run scales about linearly with cores there.
        let minutes = match crate::run::check(&req.case) {
            Ok(r) => (3.0 * r.estimated_seconds * 2.0 / f64::from(cpus.max(1)) / 60.0) as u64 + 10,
            Err(_) => self.cfg.max_minutes,
        };
        (
            cpus,
            mem.clamp(256, self.cfg.max_mem_mb),
            minutes.clamp(1, self.cfg.max_minutes),
        )
    }

    /// Writes the job's folder and script and submits it: Slurm's job id.
    fn submit(&self, req: &ExecRequest) -> Result<String, String> {
        let dir = self.dir(req.job);
        match std::fs::remove_dir_all(&dir) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("emptying {}: {e}", dir.display())),
        }
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let case = dir.join("case.json");
        crate::io::json::write_json(&case, &req.case).map_err(|e| e.to_string())?;
        let out = std::path::absolute(&req.out_dir)
            .map_err(|e| format!("{}: {e}", req.out_dir.display()))?;
        let events = dir.join("events.jsonl");
        let started = dir.join("started");
        let tait = quote(&self.tait);
        let common = format!(
            "--threads \"${{SLURM_CPUS_PER_TASK:-1}}\" --events {}{}",
            quote(&events),
            req.budget
                .max_output_bytes
                .map(|b| format!(" --max-bytes {b}"))
                .unwrap_or_default()
        );
        // A first session starts as the manager said; any later one (Slurm requeued the job)
        // resumes from the newest checkpoint in the results folder (or starts again if none).
        let first = match &req.start {
            Start::Fresh => format!(
                "{tait} -q run {} --out {} {common}",
                quote(&case),
                quote(&out)
            ),
            Start::Resume => format!(
                "{tait} -q run {} --resume {} {common}",
                quote(&case),
                quote(&out)
            ),
            Start::Continue { checkpoint, .. } => {
                let from = checkpoint
                    .parent()
                    .and_then(Path::parent)
                    .ok_or_else(|| format!("{}: not in a results folder", checkpoint.display()))?;
                format!(
                    "{tait} -q run {} --out {} --continue-from {} {common}",
                    quote(&case),
                    quote(&out),
                    quote(&std::path::absolute(from).map_err(|e| e.to_string())?)
                )
            }
        };
        let again = format!(
            "{tait} -q run {} --resume {} {common}",
            quote(&case),
            quote(&out)
        );
        let script = format!(
            "#!/bin/sh\n\
             # Tait job {job}, written by the server's Slurm executor (src/service/slurm.rs).\n\
             if [ -e {started} ]; then\n  exec {again}\nfi\n\
             : > {started}\n\
             exec {first}\n",
            job = req.job,
            started = quote(&started),
        );
        let script_path = dir.join("job.sh");
        crate::io::atomic::write_atomic(&script_path, script.as_bytes())
            .map_err(|e| format!("{}: {e}", script_path.display()))?;
        let (cpus, mem, minutes) = self.resources(req);
        let mut c = self.tool("sbatch");
        c.arg("--parsable")
            .arg(format!("--job-name=tait-{}", &req.job.to_string()[..8]))
            .arg(format!("--chdir={}", dir.display()))
            .arg(format!("--output={}", dir.join("slurm-%j.out").display()))
            .arg("--open-mode=append")
            .arg("--ntasks=1")
            .arg(format!("--cpus-per-task={cpus}"))
            .arg(format!("--mem={mem}M"))
            .arg(format!("--time={minutes}"))
            .arg("--requeue")
            // The server's environment (its tokens) stays on the server.
            .arg("--export=NONE");
        if let Some(p) = &self.cfg.partition {
            c.arg(format!("--partition={p}"));
        }
        c.arg(&script_path);
        let out = run_command(c).map_err(|e| format!("sbatch refused the job: {e}"))?;
        // `--parsable`: "ID" or "ID;cluster".
        let id = out
            .trim()
            .split(';')
            .next()
            .filter(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .ok_or_else(|| format!("sbatch answered {out:?}, not a job id"))?
            .to_owned();
        if let Err(e) = crate::io::atomic::write_atomic(&dir.join("job_id"), id.as_bytes()) {
            // Unrecorded, it could never be followed again: better not to run it at all.
            let _ = self.scancel(&id, None);
            return Err(format!(
                "recording Slurm job {id}: {e} (the job was cancelled)"
            ));
        }
        Ok(id)
    }

    /// Submits (or re-attaches to) the job and follows it to its end. Blocking.
    fn follow(&self, req: ExecRequest) -> ExecOutcome {
        let dir = self.dir(req.job);
        let (id, attached) = match std::fs::read_to_string(dir.join("job_id")) {
            Ok(id) if !id.trim().is_empty() => (id.trim().to_owned(), true),
            _ => match self.submit(&req) {
                Ok(id) => (id, false),
                Err(e) => return ExecOutcome::Error(e),
            },
        };
        let ExecRequest {
            mut observer,
            cancel,
            detach,
            out_dir,
            ..
        } = req;
        observer.on_log(&if attached {
            format!("following Slurm job {id} again (submitted before the server restarted)")
        } else {
            format!("submitted to Slurm as job {id}")
        });
        let mut follower = EventFollower::new(dir.join("events.jsonl"));
        let mut replay = Replay::new();
        let events_every = self.cfg.poll / 5;
        let mut next_state = Instant::now();
        let mut last_ok = Instant::now();
        let mut asked: Option<Instant> = None;
        let mut last_state: Option<JobState> = None;
        let mut reported = String::new();
        let final_state = loop {
            if read(&mut follower, &mut replay, &mut *observer) && replay.ended().is_some() {
                // The run has said its last: look at Slurm now rather than at the next poll.
                next_state = Instant::now();
            }
            if detach.is_cancelled() {
                return ExecOutcome::Detached(format!(
                    "the server stopped; Slurm job {id} runs on and is followed again at the next start"
                ));
            }
            if cancel.is_cancelled() && asked.is_none() {
                let signal = cancel.keep_requested().then_some("USR1");
                if let Err(e) = self.scancel(&id, signal) {
                    observer.on_log(&format!("scancel {id}: {e}"));
                    // A job that is not running yet cannot take the signal: cancel it.
                    if signal.is_some() {
                        let _ = self.scancel(&id, None);
                    }
                }
                asked = Some(Instant::now());
            }
            if asked.is_some_and(|t| t.elapsed() > CANCEL_WAIT + ABANDON_MARGIN)
                && !cancel.keep_requested()
            {
                break last_state;
            }
            if Instant::now() >= next_state {
                next_state = Instant::now() + self.cfg.poll;
                match self.state(&id) {
                    Ok(st) => {
                        last_ok = Instant::now();
                        if let Some(s) = &st {
                            if s.state != reported {
                                reported.clone_from(&s.state);
                                observer.on_log(&format!("Slurm job {id}: {}", s.describe()));
                            }
                        }
                        match st {
                            Some(s) if s.is_final() => break Some(s),
                            None => break last_state,
                            s => last_state = s,
                        }
                    }
                    Err(e) if last_ok.elapsed() > UNREACHABLE_FOR => {
                        let _ = self.scancel(&id, None);
                        return ExecOutcome::Error(format!(
                            "Slurm did not answer for {} s about job {id}: {e}",
                            UNREACHABLE_FOR.as_secs()
                        ));
                    }
                    Err(_) => {}
                }
            }
            std::thread::sleep(events_every.max(Duration::from_millis(20)));
        };
        // The run's last lines (written before it exited).
        while read(&mut follower, &mut replay, &mut *observer) {}
        let ended = replay.ended().is_some();
        let summary = std::fs::read(out_dir.join("summary.json"))
            .ok()
            .and_then(|b| serde_json::from_slice::<Summary>(&b).ok());
        let out_file = dir.join(format!("slurm-{id}.out"));
        let out_tail = tail(&out_file, OUT_TAIL);
        let result = outcome(
            &id,
            ended,
            summary,
            final_state.as_ref(),
            asked.is_some(),
            &out_tail,
        );
        drop(observer);
        // The batch output goes with the results; the job's folder has done its work.
        if out_dir.is_dir() {
            let _ = std::fs::copy(&out_file, out_dir.join("slurm.log"));
        }
        if let Err(e) = std::fs::remove_dir_all(&dir) {
            tracing::warn!("removing {}: {e}", dir.display());
        }
        result
    }
}

/// Plays the events written since the last look; whether there were any.
fn read(follower: &mut EventFollower, replay: &mut Replay, obs: &mut dyn Observer) -> bool {
    match follower.poll(EVENT_BYTES) {
        Ok(ev) if !ev.is_empty() => {
            replay.play(ev, obs, follower);
            true
        }
        _ => false,
    }
}

/// Past [`CANCEL_WAIT`], how much longer a cancelled job is waited for (it is reported
/// cancelled either way; the manager abandons a run 10 s after cancelling it).
const ABANDON_MARGIN: Duration = Duration::from_secs(1);

impl Executor for SlurmExecutor {
    fn execute(&self, req: ExecRequest) -> ExecFuture {
        let me = self.clone();
        Box::pin(async move {
            match tokio::task::spawn_blocking(move || me.follow(req)).await {
                Ok(o) => o,
                Err(e) => ExecOutcome::Error(format!("following the Slurm job failed: {e}")),
            }
        })
    }

    fn runs_elsewhere(&self, job: Uuid) -> bool {
        self.dir(job).join("job_id").exists()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_scontrol_one_liner() {
        let line = "JobId=12 JobName=tait-1 UserId=root(0) JobState=FAILED Reason=NonZeroExitCode \
                    Dependency=(null) Requeue=1 Restarts=2 BatchFlag=1 ExitCode=1:0 RunTime=00:00:03";
        let s = parse_scontrol(line).expect("parses");
        assert_eq!(s.state, "FAILED");
        assert_eq!(s.reason, "NonZeroExitCode");
        assert_eq!(s.exit_code, "1:0");
        assert_eq!(s.restarts, 2);
        assert!(s.is_final());
        assert_eq!(
            s.describe(),
            "FAILED (reason NonZeroExitCode, exit code 1:0, requeued 2 time(s))"
        );
        assert!(parse_scontrol("slurm_load_jobs error: Invalid job id specified").is_none());
        for running in [
            "PENDING",
            "RUNNING",
            "REQUEUED",
            "COMPLETING",
            "CONFIGURING",
        ] {
            let s = parse_scontrol(&format!("JobId=1 JobState={running} Reason=None")).unwrap();
            assert!(!s.is_final(), "{running} is not final");
        }
    }

    #[test]
    fn quotes_any_path_for_sh() {
        assert_eq!(quote(Path::new("/a b/c")), "'/a b/c'");
        assert_eq!(quote(Path::new("/it's")), r"'/it'\''s'");
    }

    #[test]
    fn an_outside_cancel_is_a_failure_naming_it() {
        let st = JobState {
            state: "CANCELLED".into(),
            reason: "None".into(),
            exit_code: "0:15".into(),
            restarts: 0,
        };
        match outcome("7", false, None, Some(&st), false, "") {
            ExecOutcome::Error(m) => assert!(m.contains("cancelled outside Tait"), "{m}"),
            o => panic!("{o:?}"),
        }
        match outcome("7", false, None, Some(&st), true, "") {
            ExecOutcome::Error(m) => assert!(m.contains("was cancelled"), "{m}"),
            o => panic!("{o:?}"),
        }
        let timeout = JobState {
            state: "TIMEOUT".into(),
            ..st
        };
        match outcome(
            "7",
            false,
            None,
            Some(&timeout),
            false,
            "slurmstepd: CANCELLED DUE TO TIME LIMIT",
        ) {
            ExecOutcome::Error(m) => {
                assert!(m.contains("TIMEOUT") && m.contains("TIME LIMIT"), "{m}")
            }
            o => panic!("{o:?}"),
        }
    }
}
