//! The Slurm executor against a real one-node Slurm cluster (`tests/slurm/slurm-up.sh`, which
//! `.ci/run` starts and stops): real `tait serve` processes with `TAIT_EXECUTOR=slurm`, jobs
//! submitted over REST, run by `sbatch` on the node, followed through their event logs.
//!
//! What it shows (issue #16): a heat-plate and a cavity job end `successful` with `final.json`
//! bit-identical to a local run's (same build, same thread count) and stream progress and
//! residuals over the WebSocket as local jobs do; a dismissed job is `scancel`led and reported
//! `dismissed`; a stopped one ends `successful` with its results (`SIGUSR1` on the node); a
//! job `scancel`led behind the server's back is `failed` naming it; a job Slurm
//! requeues (`scontrol requeue`) resumes from its checkpoint to the same result; a server
//! restarted mid-run re-attaches to the job Slurm kept running and loses nothing; a job that
//! fails under Slurm without results is `failed` with Slurm's state and its output's tail; a
//! sweep of ten finishes whole with one table while the server answers.
//!
//! Skipped, saying so (`SKIPPED: …` on stdout and stderr), only when no cluster is up:
//! `SLURM_CONF` unset or `scontrol ping` failing.

mod common;

use common::*;
use futures_util::StreamExt;
use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

/// Why the cluster cannot be used, if it cannot.
fn missing() -> Option<String> {
    let Ok(conf) = std::env::var("SLURM_CONF") else {
        return Some(
            "SLURM_CONF is not set (start a cluster: bash tests/slurm/slurm-up.sh DIR, then export the SLURM_CONF it prints)"
                .to_owned(),
        );
    };
    match Command::new("scontrol").arg("ping").output() {
        Ok(o) if o.status.success() => None,
        Ok(o) => Some(format!(
            "scontrol ping failed with SLURM_CONF={conf}: {}",
            String::from_utf8_lossy(&o.stdout).trim()
        )),
        Err(e) => Some(format!("scontrol: {e}")),
    }
}

/// Every server here runs its solver on two threads: locally RAYON_NUM_THREADS, on the node
/// the two CPUs each job is granted (`--slurm-cpus 2`), so results can be compared bit for bit.
fn slurm_env() -> Vec<(&'static str, &'static str)> {
    vec![
        ("TAIT_EXECUTOR", "slurm"),
        ("TAIT_SLURM_CPUS", "2"),
        ("TAIT_SLURM_POLL", "0.5"),
        ("TAIT_SHUTDOWN_GRACE", "5"),
    ]
}
const LOCAL_ENV: &[(&str, &str)] = &[("RAYON_NUM_THREADS", "2")];

/// Simulated time of the cavity that Slurm requeues mid-run, s. The test must see two periodic
/// checkpoints (0.2 s apart) and requeue before the run ends, when the periodic ones are pruned:
/// the 20² cavity to t = 3 s took 0.5 s on Slurm (2026-12-24) and once ended unseen; to t = 20 s
/// it runs several seconds.
const REQUEUE_T_END: f64 = 20.0;

/// The shipped cavity at 20², to `t_end` s of simulated time, checkpointed every 0.2 s of wall
/// time.
fn cavity(t_end: f64) -> Value {
    let mut v: Value =
        serde_json::from_str(tait::cases::shipped::shipped("lid_driven_cavity").unwrap()).unwrap();
    v["name"] = "slurm_cavity".into();
    v["resolution"] = json!({ "nx": 20 });
    v["run"]["t_end"] = t_end.into();
    v["output"] = json!({
        "snapshot_interval": 0.5, "residual_every": 20, "checkpoint_interval": 0.2
    });
    v
}

struct Client {
    http: reqwest::Client,
}

impl Client {
    async fn wait(
        &self,
        s: &ChildServer,
        id: &str,
        timeout: Duration,
        pred: impl Fn(&Value) -> bool,
    ) -> Value {
        s.wait_until(&self.http, id, timeout, pred).await
    }

    async fn file(&self, s: &ChildServer, id: &str, name: &str) -> Vec<u8> {
        s.file(&self.http, id, name).await
    }

    /// Submits `case` and waits until it has taken a step: the job id.
    async fn started(&self, s: &ChildServer, case: &Value) -> String {
        let id = s.submit(&self.http, case).await;
        self.wait(s, &id, Duration::from_secs(120), |v| {
            v["metrics"]["step"].as_u64().unwrap_or(0) > 0
        })
        .await;
        id
    }

    /// Runs `case` to `successful` on `s`: its final.json and summary.json.
    async fn run(&self, s: &ChildServer, case: &Value) -> (Vec<u8>, Value) {
        let id = s.submit(&self.http, case).await;
        let v = self
            .wait(s, &id, Duration::from_secs(600), |v| {
                v["status"] != "accepted" && v["status"] != "running"
            })
            .await;
        assert_eq!(v["status"], "successful", "{v}");
        let summary = serde_json::from_slice(&self.file(s, &id, "summary.json").await).unwrap();
        (self.file(s, &id, "final.json").await, summary)
    }
}

/// Slurm's id of job `id` (what the executor recorded), once it has one.
async fn slurm_id(data: &Path, id: &str) -> String {
    let f = data.join("slurm").join(id).join("job_id");
    let t0 = Instant::now();
    loop {
        if let Ok(s) = std::fs::read_to_string(&f) {
            if !s.trim().is_empty() {
                return s.trim().to_owned();
            }
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no {}", f.display());
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Slurm's state of its job `sid` (`JobState=` of `scontrol show job`).
fn slurm_state(sid: &str) -> String {
    let o = Command::new("scontrol")
        .args(["show", "job", "-o", sid])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout).to_string();
    s.split_whitespace()
        .find_map(|kv| kv.strip_prefix("JobState="))
        .unwrap_or("")
        .to_owned()
}

fn slurm(args: &[&str]) {
    let o = Command::new(args[0]).args(&args[1..]).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// What a WebSocket client saw of a job, to its `end`.
#[derive(Default, Debug)]
struct Seen {
    progress: usize,
    rows: usize,
    snapshots: usize,
    logs: Vec<String>,
    end: Value,
}

/// Follows job `id`'s stream to its end.
async fn follow(s: &ChildServer, id: &str) -> Seen {
    let url = s
        .url(&format!("/jobs/{id}/stream"))
        .replace("http://", "ws://");
    let (mut ws, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
    let mut seen = Seen::default();
    let deadline = Instant::now() + Duration::from_secs(600);
    while let Ok(Some(Ok(m))) = tokio::time::timeout_at(deadline.into(), ws.next()).await {
        let v: Value = match m {
            Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
            Message::Binary(b) => {
                let h = u32::from_le_bytes(b[0..4].try_into().unwrap()) as usize;
                serde_json::from_slice(&b[4..4 + h]).unwrap()
            }
            Message::Close(_) => break,
            _ => continue,
        };
        match v["type"].as_str().unwrap_or("") {
            "progress" => seen.progress += 1,
            "residuals" => seen.rows += v["data"]["rows"].as_array().map_or(0, Vec::len),
            "snapshot" => seen.snapshots += 1,
            "log" => seen
                .logs
                .push(v["data"]["message"].as_str().unwrap_or("").to_owned()),
            "end" => {
                seen.end = v["data"].clone();
                break;
            }
            _ => {}
        }
    }
    seen
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(debug_assertions, ignore)]
async fn jobs_run_on_slurm_as_they_run_locally() {
    if let Some(why) = missing() {
        eprintln!("SKIPPED: the Slurm tests: {why}");
        println!("SKIPPED: the Slurm tests: {why}");
        return;
    }
    let c = Client {
        http: reqwest::Client::new(),
    };
    // The reference: the same cases on the in-process executor.
    let local_dir = tempfile::tempdir().unwrap();
    let local = ChildServer::spawn(local_dir.path(), LOCAL_ENV);
    let (heat_ref, heat_sum) = c.run(&local, &heat_plate()).await;
    let (cavity_ref, cavity_sum) = c.run(&local, &cavity(3.0)).await;
    let (requeue_ref, _) = c.run(&local, &cavity(REQUEUE_T_END)).await;
    drop(local);

    let dir = tempfile::tempdir().unwrap();
    let data = dir.path();
    let s = ChildServer::spawn(data, &slurm_env());

    // Heat plate and cavity through sbatch: streamed like local jobs, the same bits.
    let heat = s.submit(&c.http, &heat_plate()).await;
    let cav = s.submit(&c.http, &cavity(3.0)).await;
    let (seen_heat, seen_cav) = tokio::join!(follow(&s, &heat), follow(&s, &cav));
    for (name, id, seen) in [("heat", &heat, &seen_heat), ("cavity", &cav, &seen_cav)] {
        assert_eq!(seen.end["status"], "successful", "{name}: {seen:?}");
        // Run by Slurm: its batch output (tait run's closing lines) is in the results.
        let log = String::from_utf8(c.file(&s, id, "slurm.log").await).unwrap();
        assert!(log.contains("results in"), "{name} slurm.log: {log}");
    }
    // Progress is throttled to one message per 100 ms of wall time (`PROGRESS_INTERVAL`), so
    // its count is the machine's speed, not the run's: at least one proves it is relayed (the
    // run once sent 4, faster than the 5 this asked for). Rows (every 20 steps) and snapshots
    // (every 0.5 s of simulated time) are the run's own.
    assert!(
        seen_cav.progress >= 1 && seen_cav.rows >= 20 && seen_cav.snapshots >= 1,
        "the cavity streamed {} progress messages, {} residual rows, {} snapshots",
        seen_cav.progress,
        seen_cav.rows,
        seen_cav.snapshots
    );
    assert_eq!(
        c.file(&s, &heat, "final.json").await,
        heat_ref,
        "heat plate final.json"
    );
    assert_eq!(
        c.file(&s, &cav, "final.json").await,
        cavity_ref,
        "cavity final.json"
    );
    let sum: Value = serde_json::from_slice(&c.file(&s, &cav, "summary.json").await).unwrap();
    assert_eq!(sum["steps"], cavity_sum["steps"]);
    assert_eq!(sum["errors"], cavity_sum["errors"]);
    assert_eq!(
        sum["provenance"]["threads"], 2,
        "the run used the 2 CPUs Slurm granted"
    );
    let heat_s: Value = serde_json::from_slice(&c.file(&s, &heat, "summary.json").await).unwrap();
    assert_eq!(heat_s["errors"], heat_sum["errors"]);
    assert!(
        !data.join("slurm").join(&cav).exists(),
        "the job's Slurm folder is removed"
    );

    // Dismissed: scancel'led, reported dismissed.
    let long = c.started(&s, &long_case()).await;
    let sid = slurm_id(data, &long).await;
    let r = c
        .http
        .delete(s.url(&format!("/jobs/{long}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let v = c
        .wait(&s, &long, Duration::from_secs(30), |v| {
            v["status"] == "dismissed" && v["finished"].is_string()
        })
        .await;
    assert_eq!(v["status"], "dismissed");
    let t0 = Instant::now();
    while slurm_state(&sid) != "CANCELLED" {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "Slurm job {sid} is {}",
            slurm_state(&sid)
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }

    // Stopped and kept: the run on the node gets SIGUSR1, writes its results and a checkpoint.
    let long = c.started(&s, &long_case()).await;
    let r = c
        .http
        .post(s.url(&format!("/jobs/{long}/stop")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let v = c
        .wait(&s, &long, Duration::from_secs(60), |v| {
            v["status"] != "accepted" && v["status"] != "running"
        })
        .await;
    assert_eq!(v["status"], "successful", "{v}");
    let sum: Value = serde_json::from_slice(&c.file(&s, &long, "summary.json").await).unwrap();
    assert_eq!(sum["status"], "stopped", "{sum}");

    // scancel behind the server's back: failed, naming it.
    let long = c.started(&s, &long_case()).await;
    let sid = slurm_id(data, &long).await;
    slurm(&["scancel", &sid]);
    let v = c
        .wait(&s, &long, Duration::from_secs(60), |v| {
            v["status"] == "failed"
        })
        .await;
    let msg = v["message"].as_str().unwrap();
    assert!(
        msg.contains(&format!("Slurm job {sid} was cancelled outside Tait")),
        "{msg}"
    );

    // Requeued by Slurm mid-run: resumes from its checkpoint to the uninterrupted result.
    let cav = s.submit(&c.http, &cavity(REQUEUE_T_END)).await;
    let sid = slurm_id(data, &cav).await;
    let ck = data.join("jobs").join(&cav).join("checkpoints");
    let t0 = Instant::now();
    while tait::io::checkpoint::list(&ck).map_or(0, |l| l.len()) < 2 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no checkpoints in {}",
            ck.display()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    slurm(&["scontrol", "requeue", &sid]);
    let v = c
        .wait(&s, &cav, Duration::from_secs(300), |v| {
            v["status"] != "accepted" && v["status"] != "running"
        })
        .await;
    assert_eq!(v["status"], "successful", "{v}");
    assert_eq!(
        c.file(&s, &cav, "final.json").await,
        requeue_ref,
        "requeued cavity final.json"
    );
    let sum: Value = serde_json::from_slice(&c.file(&s, &cav, "summary.json").await).unwrap();
    let resumed = sum["provenance"]["resumed"].as_array().map_or(0, Vec::len);
    assert!(
        resumed >= 1,
        "the requeued run resumed from a checkpoint: {sum}"
    );

    // The server restarted mid-run: the new one re-attaches to the job Slurm kept running.
    let cav = c.started(&s, &cavity(3.0)).await;
    let sid = slurm_id(data, &cav).await;
    let mut s = s;
    s.signal("TERM");
    assert!(
        s.wait_exit(Duration::from_secs(20)).is_some(),
        "the server stops"
    );
    let state = slurm_state(&sid);
    assert!(
        matches!(state.as_str(), "RUNNING" | "COMPLETING" | "COMPLETED"),
        "Slurm job {sid} went on without the server: {state}"
    );
    drop(s);
    let s = ChildServer::spawn(data, &slurm_env());
    let seen = follow(&s, &cav).await;
    assert_eq!(seen.end["status"], "successful", "{seen:?}");
    // Re-attached, not submitted again: Slurm ran exactly one job for it, to its end.
    assert_eq!(slurm_state(&sid), "COMPLETED");
    let name = format!("tait-{}", &cav[..8]);
    let o = Command::new("squeue")
        .args(["-h", "-t", "all", "-n", &name, "-o", "%i"])
        .output()
        .unwrap();
    let ids = String::from_utf8_lossy(&o.stdout).trim().to_owned();
    assert_eq!(ids, sid, "Slurm jobs named {name}");
    assert_eq!(
        c.file(&s, &cav, "final.json").await,
        cavity_ref,
        "re-attached cavity final.json"
    );
    let sum: Value = serde_json::from_slice(&c.file(&s, &cav, "summary.json").await).unwrap();
    assert!(
        sum["provenance"]["resumed"]
            .as_array()
            .is_none_or(Vec::is_empty),
        "the job ran through on Slurm, never restarted: {sum}"
    );

    // A job that fails under Slurm without results (here: the nodes cannot find the binary)
    // is failed with Slurm's state and the batch output's last lines.
    let bad_dir = tempfile::tempdir().unwrap();
    let mut env = slurm_env();
    env.push(("TAIT_SLURM_TAIT", "/nonexistent/tait"));
    let bad = ChildServer::spawn(bad_dir.path(), &env);
    let id = bad.submit(&c.http, &heat_plate()).await;
    let v = c
        .wait(&bad, &id, Duration::from_secs(60), |v| {
            v["status"] != "accepted" && v["status"] != "running"
        })
        .await;
    assert_eq!(v["status"], "failed", "{v}");
    let msg = v["message"].as_str().unwrap();
    assert!(
        msg.contains("ended FAILED")
            && msg.contains("exit code 127")
            && msg.contains("/nonexistent/tait"),
        "{msg}"
    );
    drop(bad);

    // A sweep of ten submitted at once: all finish on Slurm, none lost, one table, while the
    // server answers.
    let mut plate = heat_plate();
    plate["output"] = json!({ "vtk": false });
    let body = json!({ "case": plate, "vary": { "field": "resolution.nx", "values": [8, 9, 10, 11, 12, 13, 14, 15, 16, 17] } });
    let r = c
        .http
        .post(s.url("/sweeps"))
        .header("content-type", "application/json")
        .body(body.to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let sweep = r.json::<Value>().await.unwrap()["sweepID"]
        .as_str()
        .unwrap()
        .to_owned();
    let t0 = Instant::now();
    let done = loop {
        let h = c.http.get(s.url("/healthz")).send().await.unwrap();
        assert_eq!(h.status(), 200);
        let v: Value = c
            .http
            .get(s.url(&format!("/sweeps/{sweep}")))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if !matches!(v["status"].as_str(), Some("accepted" | "running")) {
            break v;
        }
        assert!(t0.elapsed() < Duration::from_secs(600), "sweep stuck: {v}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    assert_eq!(done["status"], "successful", "{done}");
    assert_eq!(done["counts"]["successful"], 10, "{done}");
    let t: Value = c
        .http
        .get(s.url(&format!("/sweeps/{sweep}/table")))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let rows = t["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 10);
    assert!(
        rows.iter().all(|r| r[4] == "converged"),
        "every member converged: {t}"
    );
}
