//! Durability with real server processes (`tait serve` children on the same data folder):
//! finished jobs and their results survive a restart, queued jobs run after it, and a job that
//! was running when the server stopped — `kill -9` at any step, or `SIGTERM` — resumes from
//! its newest valid checkpoint and ends with a `final.json` and `residuals.csv` bit-identical
//! to an uninterrupted run's (same build, same thread count); a truncated or byte-flipped newest
//! checkpoint falls back to the previous one; a WebSocket client following the job across the
//! restarts sees it through to `end`.

mod common;

use common::*;
use futures_util::StreamExt;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tait::service::model::JobStatus;
use tait::service::store::{JobRecord, Store};
use tokio_tungstenite::tungstenite::Message;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn finished_jobs_survive_a_graceful_restart_and_queued_jobs_run_after_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.max_concurrent_jobs = 1;
    let s = TestServer::start(cfg.clone()).await;
    let done = s.submit(&heat_plate()).await;
    s.wait_status(&done, "successful", Duration::from_secs(30))
        .await;
    let mut long = long_case();
    long["output"]["checkpoint_interval"] = 0.05.into();
    let long = s.submit(&long).await;
    s.wait_for(&long, Duration::from_secs(30), |v| {
        v["metrics"]["step"].as_u64().unwrap_or(0) > 0
    })
    .await;
    let queued = s.submit(&heat_plate()).await;
    s.shutdown().await;

    let s = TestServer::start(cfg).await;
    let v = s.get_json(&format!("/jobs/{done}")).await;
    assert_eq!(v["status"], "successful");
    let fin = s.get(&format!("/jobs/{done}/results/final.json")).await;
    assert_eq!(fin.status(), 200);
    // The job cut short by the shutdown checkpointed as it stopped and resumes first, from
    // there (not from step 0); dismiss it so the queued one gets its turn.
    let v = s
        .wait_for(&long, Duration::from_secs(30), |v| {
            v["message"]
                .as_str()
                .is_some_and(|m| m.starts_with("resumed at step "))
        })
        .await;
    assert_eq!(v["status"], "running");
    let at: u64 = v["message"].as_str().unwrap()["resumed at step ".len()..]
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(at > 0, "{v}");
    s.http
        .delete(s.url(&format!("/jobs/{long}")))
        .send()
        .await
        .unwrap();
    s.wait_status(&queued, "successful", Duration::from_secs(30))
        .await;
    let list = s.get_json("/jobs").await;
    assert_eq!(list["numberMatched"], 3);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_left_running_without_a_checkpoint_starts_again() {
    let dir = tempfile::tempdir().unwrap();
    let id = uuid::Uuid::new_v4();
    let jobdir = dir.path().join("jobs").join(id.to_string());
    {
        // What a server killed before the job's first checkpoint leaves: a `running` record
        // and a partial folder.
        let store = Store::open(&dir.path().join("tait.sqlite")).unwrap();
        let mut r = JobRecord::new(
            id,
            "heat_plate".into(),
            heat_plate().to_string(),
            chrono::Utc::now(),
        );
        store.insert(&r).unwrap();
        r.status = JobStatus::Running;
        r.started = Some(chrono::Utc::now());
        store.update(&r).unwrap();
        std::fs::create_dir_all(&jobdir).unwrap();
        std::fs::write(jobdir.join("residuals.csv"), "half a row,").unwrap();
    }
    let s = TestServer::start(config(dir.path())).await;
    let v = s
        .wait_status(&id.to_string(), "successful", Duration::from_secs(30))
        .await;
    assert_eq!(v["status"], "successful");
    // The partial file was replaced by the new run's.
    let csv = std::fs::read_to_string(jobdir.join("residuals.csv")).unwrap();
    assert!(csv.starts_with("step,"), "{csv}");
    let summary: Value =
        serde_json::from_slice(&std::fs::read(jobdir.join("summary.json")).unwrap()).unwrap();
    // Started afresh: no resume recorded (an empty list is left out).
    assert!(summary["provenance"].is_object(), "{summary}");
    assert!(
        summary["provenance"]["resumed"]
            .as_array()
            .is_none_or(|a| a.is_empty()),
        "{summary}"
    );
}

/// The shipped cavity (the full fluid scheme: continuity, δ-SPH, shifting, Adami walls with the
/// moving lid) at 20², long enough (a few thousand steps) to be killed at three points, with a
/// checkpoint every 50 ms of wall time.
fn cavity() -> Value {
    let mut v: Value =
        serde_json::from_str(tait::cases::shipped::shipped("lid_driven_cavity").unwrap()).unwrap();
    v["name"] = "restart_cavity".into();
    v["resolution"] = json!({ "nx": 20 });
    v["run"]["t_end"] = 6.0.into();
    v["output"] = json!({
        "snapshot_interval": 0.5, "residual_every": 20, "checkpoint_interval": 0.05
    });
    v
}

/// The child servers all run with the same thread count: resume is exact on the same count.
const ENV: &[(&str, &str)] = &[("RAYON_NUM_THREADS", "2"), ("TAIT_SHUTDOWN_GRACE", "20")];

struct Client {
    http: reqwest::Client,
}

impl Client {
    async fn submit(&self, s: &ChildServer, case: &Value) -> String {
        s.submit(&self.http, case).await
    }

    /// Waits for `pred`; a job that fails on the way fails the test at once.
    async fn wait(
        &self,
        s: &ChildServer,
        id: &str,
        timeout: Duration,
        pred: impl Fn(&Value) -> bool,
    ) -> Value {
        let v = s
            .wait_until(&self.http, id, timeout, |v| {
                pred(v) || v["status"] == "failed"
            })
            .await;
        assert_ne!(v["status"], "failed", "{v}");
        v
    }

    async fn file(&self, s: &ChildServer, id: &str, name: &str) -> Vec<u8> {
        s.file(&self.http, id, name).await
    }
}

/// A job's periodic checkpoints, oldest first, as (step, path).
fn checkpoints(dir: &Path, id: &str) -> Vec<(u64, PathBuf)> {
    tait::io::checkpoint::list(&dir.join("jobs").join(id).join("checkpoints")).unwrap()
}

/// Waits (polling the folder) until job `id` has a checkpoint at step `step` or later.
async fn checkpoint_past(dir: &Path, id: &str, step: u64) {
    let t0 = Instant::now();
    while checkpoints(dir, id).last().is_none_or(|(s, _)| *s < step) {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no checkpoint past step {step}"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// Runs the cavity uninterrupted on `s`: its final.json, residuals.csv and step count.
async fn reference(c: &Client, s: &ChildServer) -> (Vec<u8>, Vec<u8>, u64) {
    let id = c.submit(s, &cavity()).await;
    c.wait(s, &id, Duration::from_secs(600), |v| {
        v["status"] == "successful"
    })
    .await;
    let summary: Value = serde_json::from_slice(&c.file(s, &id, "summary.json").await).unwrap();
    assert_eq!(summary["status"], "completed");
    (
        c.file(s, &id, "final.json").await,
        c.file(s, &id, "residuals.csv").await,
        summary["steps"].as_u64().unwrap(),
    )
}

/// Damage done to the newest checkpoint while the server is down.
#[derive(Clone, Copy, Debug)]
enum Damage {
    None,
    Truncate,
    FlipByte,
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_killed_three_times_resumes_to_the_uninterrupted_result() {
    let dir = tempfile::tempdir().unwrap();
    let c = Client {
        http: reqwest::Client::new(),
    };
    let mut s = ChildServer::spawn(dir.path(), ENV);
    let (want_final, want_csv, steps) = reference(&c, &s).await;
    let id = c.submit(&s, &cavity()).await;
    let mut resumed_at = Vec::new();
    for (k, damage) in [
        (1, Damage::Truncate),
        (2, Damage::FlipByte),
        (3, Damage::None),
    ] {
        checkpoint_past(dir.path(), &id, steps * k / 4).await;
        s.child.kill().unwrap(); // SIGKILL: no shutdown, no last checkpoint
        s.child.wait().unwrap();
        let jobdir = dir.path().join("jobs").join(&id);
        assert!(
            !jobdir.join("summary.json").exists(),
            "the run ended before the kill"
        );
        let list = checkpoints(dir.path(), &id);
        let (newest, path) = list.last().cloned().unwrap();
        let expect = match damage {
            Damage::None => newest,
            Damage::Truncate => {
                let len = std::fs::metadata(&path).unwrap().len();
                std::fs::OpenOptions::new()
                    .write(true)
                    .open(&path)
                    .unwrap()
                    .set_len(len / 2)
                    .unwrap();
                list[list.len() - 2].0
            }
            Damage::FlipByte => {
                let mut b = std::fs::read(&path).unwrap();
                let i = b.len() - 100;
                b[i] ^= 0x10;
                std::fs::write(&path, b).unwrap();
                list[list.len() - 2].0
            }
        };
        s = ChildServer::spawn(dir.path(), ENV);
        let prefix = format!("resumed at step {expect},");
        let v = c
            .wait(&s, &id, Duration::from_secs(60), |v| {
                v["message"]
                    .as_str()
                    .is_some_and(|m| m.starts_with(&prefix))
            })
            .await;
        let message = v["message"].as_str().unwrap();
        match damage {
            Damage::None => assert!(!message.contains("skipped"), "{message}"),
            _ => assert!(message.contains("skipped"), "{message}"),
        }
        resumed_at.push(expect);
    }
    c.wait(&s, &id, Duration::from_secs(600), |v| {
        v["status"] == "successful"
    })
    .await;
    assert!(
        c.file(&s, &id, "final.json").await == want_final,
        "final.json differs from the uninterrupted run's"
    );
    assert!(
        c.file(&s, &id, "residuals.csv").await == want_csv,
        "residuals.csv differs from the uninterrupted run's (rows lost or doubled)"
    );
    let summary: Value = serde_json::from_slice(&c.file(&s, &id, "summary.json").await).unwrap();
    assert_eq!(summary["steps"], steps);
    let got: Vec<u64> = summary["provenance"]["resumed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["step"].as_u64().unwrap())
        .collect();
    assert_eq!(got, resumed_at);
    // Periodic checkpoints go once the job has succeeded; its end state stays (to continue).
    let ck = dir.path().join("jobs").join(&id).join("checkpoints");
    assert!(checkpoints(dir.path(), &id).is_empty());
    assert!(ck.join("final.tait").is_file());
}

/// What [`follow`] saw.
struct Followed {
    /// The `end` that was not a shutdown's.
    end: Value,
    /// `reset`s that opened a reconnection.
    resets: usize,
    /// The step of the first residual row sent on the last connection.
    last_history_from: Option<f64>,
}

/// Follows job `id`'s stream across server restarts (the address is read from `base` at each
/// connection), reconnecting with `?since=` the last `seq` seen, until an `end` that is not a
/// shutdown's.
async fn follow(base: Arc<Mutex<String>>, id: String) -> Followed {
    let deadline = Instant::now() + Duration::from_secs(600);
    let mut last: Option<u64> = None;
    let mut resets = 0;
    loop {
        assert!(Instant::now() < deadline, "the stream never ended");
        let url = {
            let b = base.lock().unwrap().replace("http://", "ws://");
            match last {
                Some(s) => format!("{b}/jobs/{id}/stream?since={s}"),
                None => format!("{b}/jobs/{id}/stream"),
            }
        };
        let Ok((mut ws, _)) = tokio_tungstenite::connect_async(&url).await else {
            tokio::time::sleep(Duration::from_millis(20)).await;
            continue;
        };
        let reconnect = last.is_some();
        let mut first = true;
        let mut history_from = None;
        while let Some(Ok(m)) = ws.next().await {
            let v: Value = match m {
                Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
                Message::Binary(b) => {
                    let h = u32::from_le_bytes(b[0..4].try_into().unwrap()) as usize;
                    serde_json::from_slice(&b[4..4 + h]).unwrap()
                }
                Message::Close(_) => break,
                _ => continue,
            };
            if let Some(seq) = v["seq"].as_u64() {
                assert!(last.is_none_or(|l| seq > l), "seq went back: {v}");
                last = Some(seq);
            }
            if first && reconnect && v["type"] == "reset" {
                resets += 1;
            }
            first = false;
            // The first rows this connection gets: the history, or (connected before the job
            // resumed) the rows the resume puts back.
            if v["type"] == "residuals" && history_from.is_none() {
                history_from = v["data"]["rows"][0][0].as_f64();
            }
            if v["type"] == "end" {
                let d = &v["data"];
                if d["requeued"] != true && d["shutdown"] != true {
                    return Followed {
                        end: d.clone(),
                        resets,
                        last_history_from: history_from,
                    };
                }
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_twice_resumes_exactly_and_a_stream_client_sees_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let c = Client {
        http: reqwest::Client::new(),
    };
    let mut s = ChildServer::spawn(dir.path(), ENV);
    let (want_final, _, steps) = reference(&c, &s).await;
    let id = c.submit(&s, &cavity()).await;
    let base = Arc::new(Mutex::new(s.base.clone()));
    let follower = tokio::spawn(follow(base.clone(), id.clone()));
    for k in [1, 2] {
        checkpoint_past(dir.path(), &id, steps * k / 3).await;
        s.signal("TERM");
        let code = s.wait_exit(Duration::from_secs(30)).expect("stops");
        assert!(code.success(), "{code:?}");
        // The run stopped as cancelled (results so far, for diagnosis) and wrote a checkpoint
        // at the step it stopped at.
        let jobdir = dir.path().join("jobs").join(&id);
        let summary: Value =
            serde_json::from_slice(&std::fs::read(jobdir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "cancelled", "{summary}");
        let newest = checkpoints(dir.path(), &id).last().unwrap().0;
        s = ChildServer::spawn(dir.path(), ENV);
        *base.lock().unwrap() = s.base.clone();
        let prefix = format!("resumed at step {newest},");
        c.wait(&s, &id, Duration::from_secs(60), |v| {
            v["message"]
                .as_str()
                .is_some_and(|m| m.starts_with(&prefix))
        })
        .await;
    }
    let seen = tokio::time::timeout(Duration::from_secs(600), follower)
        .await
        .expect("the follower ends")
        .unwrap();
    let end = &seen.end;
    assert_eq!(end["status"], "successful", "{end}");
    assert_eq!(end["summary"]["status"], "completed");
    // Each restart's numbering is new: the follower's `since=` got `reset`, then the state —
    // with the residual history from the run's first row (step 20), not from the resume.
    assert_eq!(seen.resets, 2);
    assert_eq!(seen.last_history_from, Some(20.0));
    assert!(c.file(&s, &id, "final.json").await == want_final);
}
