//! Stop-and-keep and continue-a-finished-job over HTTP (issue #13), against a real server: a
//! stopped job is `successful` with its results downloadable and its summary saying when it
//! stopped; a continuation of it to the original end time gives the `final.json` of a run that
//! was never stopped; a continuation may not change the physics (422 naming the field); a
//! nearly full data disk refuses new jobs with 507.

mod common;

use common::*;
use serde_json::{json, Value};
use std::time::Duration;

/// The shipped cavity at 20² to t = 6 s (a few thousand steps): long enough to stop half-way.
fn cavity(t_end: f64) -> Value {
    let mut v: Value =
        serde_json::from_str(tait::cases::shipped::shipped("lid_driven_cavity").unwrap()).unwrap();
    v["name"] = "stop_cavity".into();
    v["resolution"] = json!({ "nx": 20 });
    v["run"]["t_end"] = t_end.into();
    v["output"] = json!({ "snapshot_interval": 1.0, "residual_every": 50 });
    v
}

async fn bytes(s: &TestServer, path: &str) -> Vec<u8> {
    let r = s.get(path).await;
    assert_eq!(r.status(), 200, "{path}");
    r.bytes().await.unwrap().to_vec()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stopped_job_keeps_its_results_and_continues_to_the_uninterrupted_result() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.max_concurrent_jobs = 1;
    let s = TestServer::start(cfg).await;
    // The reference: the same case, never stopped.
    let straight = s.submit(&cavity(6.0)).await;
    s.wait_status(&straight, "successful", Duration::from_secs(600))
        .await;
    let want = bytes(&s, &format!("/jobs/{straight}/results/final.json")).await;

    let id = s.submit(&cavity(6.0)).await;
    // A job that is not running cannot be stopped, nor one still running continued.
    let r = s.post(&format!("/jobs/{straight}/stop"), "").await;
    problem(r, 409, "job-conflict").await;
    s.wait_for(&id, Duration::from_secs(60), |v| {
        v["metrics"]["step"].as_u64().unwrap_or(0) > 200
    })
    .await;
    let r = s
        .post(&format!("/jobs/{id}/continue"), cavity(6.0).to_string())
        .await;
    problem(r, 409, "job-conflict").await;
    let r = s.post(&format!("/jobs/{id}/stop"), "").await;
    assert_eq!(r.status(), 202);
    let v = s
        .wait_status(&id, "successful", Duration::from_secs(30))
        .await;
    let message = v["message"].as_str().unwrap();
    assert!(message.starts_with("stopped by request at step "), "{v}");
    let summary: Value = s
        .get_json(&format!("/jobs/{id}/results/summary.json"))
        .await;
    assert_eq!(summary["status"], "stopped");
    let stopped_at = summary["steps"].as_u64().unwrap();
    let t_stop = summary["simulated_time"].as_f64().unwrap();
    assert!(t_stop > 0.0 && t_stop < 6.0, "{summary}");
    // Its errors at that point are scored, and its files download.
    assert!(summary["errors"].as_object().is_some_and(|e| !e.is_empty()));
    bytes(&s, &format!("/jobs/{id}/results/final.json")).await;
    bytes(&s, &format!("/jobs/{id}/results/residuals.csv")).await;

    // A continuation may change the stop rule and the output, not the physics.
    let mut bad = cavity(6.0);
    bad["physics"]["fluid"]["viscosity"] = 0.02.into();
    let r = s
        .post(&format!("/jobs/{id}/continue"), bad.to_string())
        .await;
    let p = problem(r, 422, "invalid-case").await;
    assert_eq!(p["errors"][0]["path"], "physics.fluid.viscosity", "{p}");

    // Nor end before the state it starts from.
    let r = s
        .post(
            &format!("/jobs/{id}/continue"),
            cavity(t_stop / 2.0).to_string(),
        )
        .await;
    let p = problem(r, 422, "invalid-case").await;
    assert_eq!(p["errors"][0]["path"], "run.t_end", "{p}");

    let mut next = cavity(6.0);
    next["name"] = "stop_cavity_continued".into();
    let r = s
        .post(&format!("/jobs/{id}/continue"), next.to_string())
        .await;
    assert_eq!(r.status(), 201);
    let cont = r.json::<Value>().await.unwrap()["jobID"]
        .as_str()
        .unwrap()
        .to_owned();
    s.wait_status(&cont, "successful", Duration::from_secs(600))
        .await;
    let summary: Value = s
        .get_json(&format!("/jobs/{cont}/results/summary.json"))
        .await;
    assert_eq!(summary["status"], "completed");
    let from = &summary["provenance"]["continued_from"];
    assert_eq!(from["source"], format!("job {id}"));
    assert_eq!(from["step"], stopped_at);
    // Stopped at step N and continued: the same end state, bit for bit, as never stopping.
    let got = bytes(&s, &format!("/jobs/{cont}/results/final.json")).await;
    assert!(
        got == want,
        "the continued final.json differs from the straight run's"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_nearly_full_data_disk_refuses_new_jobs_with_507() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    // More free space than any disk has: the check (statvfs on the data folder) always fails.
    cfg.min_free_bytes = u64::MAX;
    let s = TestServer::start(cfg).await;
    let r = s.post("/jobs", heat_plate().to_string()).await;
    assert!(r.headers().contains_key("retry-after"));
    let p = problem(r, 507, "disk-full").await;
    assert!(p["detail"].as_str().unwrap().contains("free"), "{p}");
    let r = s
        .post(
            "/processes/tait-sph/execution",
            json!({ "inputs": { "case": heat_plate() } }).to_string(),
        )
        .await;
    problem(r, 507, "disk-full").await;
    assert_eq!(s.get_json("/jobs").await["numberMatched"], 0);
}
