//! Sweeps on the in-process executor, through a real server: ten members submitted in one
//! request all finish, none lost, with one combined status and one results table whose every
//! row equals its job's own `summary.json`, while the server keeps answering; a bad member is
//! named by its path and nothing is queued; a sweep that does not fit the queue is refused
//! whole. (`tests/slurm.rs` runs a sweep on Slurm.)

mod common;

use common::*;
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// A steady heat plate solved by marching at `nx`: a second or less of work each.
fn ladder(values: &[u64]) -> Value {
    let mut c = heat_plate();
    c["run"] = json!({ "stop": "steady", "steady_solver": "march", "steady_tolerance": 1e-6 });
    c["output"] = json!({ "residual_every": 50, "vtk": false });
    json!({ "name": "plate ladder", "case": c, "vary": { "field": "resolution.nx", "values": values } })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_of_ten_finishes_whole_with_one_table() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.queue_capacity = 16;
    let s = TestServer::start(cfg).await;
    let values: Vec<u64> = (0..10).map(|i| 8 + 2 * i).collect();
    let r = s.post("/sweeps", ladder(&values).to_string()).await;
    assert_eq!(r.status(), 201);
    let loc = r.headers()["location"].to_str().unwrap().to_owned();
    let v: Value = r.json().await.unwrap();
    let id = v["sweepID"].as_str().unwrap().to_owned();
    assert_eq!(loc, format!("/sweeps/{id}"));
    assert_eq!(v["jobs"].as_array().unwrap().len(), 10);
    assert_eq!(v["field"], "resolution.nx");

    // The server answers while the sweep runs: every request gets its answer, and the
    // slowest is well within the request timeout (not a speed claim: a liveness one).
    let t0 = Instant::now();
    let mut slowest = Duration::ZERO;
    let done = loop {
        let t = Instant::now();
        let h = s.get("/healthz").await;
        assert_eq!(h.status(), 200);
        let v = s.get_json(&format!("/sweeps/{id}")).await;
        slowest = slowest.max(t.elapsed());
        if !matches!(v["status"].as_str(), Some("accepted" | "running")) {
            break v;
        }
        assert!(t0.elapsed() < Duration::from_secs(300), "sweep stuck: {v}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert!(
        slowest < Duration::from_secs(5),
        "a request took {slowest:?}"
    );
    assert_eq!(done["status"], "successful", "{done}");
    assert_eq!(done["counts"]["successful"], 10);
    assert_eq!(done["progress"], 100);

    let t = s.get_json(&format!("/sweeps/{id}/table")).await;
    let cols: Vec<&str> = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(&cols[..4], ["jobID", "case", "resolution.nx", "status"]);
    let rows = t["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 10);
    let col = |name: &str| cols.iter().position(|c| *c == name).unwrap();
    for (row, nx) in rows.iter().zip(&values) {
        assert_eq!(row[2], json!(nx));
        let job = row[0].as_str().unwrap();
        let sum = s
            .get_json(&format!("/jobs/{job}/results/summary.json"))
            .await;
        assert_eq!(row[col("steps")], sum["steps"]);
        assert_eq!(row[col("summary_status")], sum["status"]);
        for (k, v) in sum["errors"].as_object().unwrap() {
            assert_eq!(&row[col(k)], v, "{k} of nx = {nx}");
        }
    }
    let csv = s.get(&format!("/sweeps/{id}/table?f=csv")).await;
    assert_eq!(csv.headers()["content-type"], "text/csv; charset=utf-8");
    let csv = csv.text().await.unwrap();
    assert_eq!(csv.lines().count(), 11, "{csv}");
    assert!(csv.starts_with("jobID,case,resolution.nx,status,"));
    let list = s.get_json("/sweeps").await;
    assert_eq!(list["sweeps"][0]["sweepID"], id.as_str());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bad_member_or_a_full_queue_refuses_the_whole_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.queue_capacity = 4;
    let s = TestServer::start(cfg).await;
    // nx = 0 is not a resolution: named at its member's path.
    let r = s.post("/sweeps", ladder(&[10, 0, 12]).to_string()).await;
    let p = problem(r, 422, "invalid-case").await;
    let path = p["errors"][0]["path"].as_str().unwrap();
    assert!(path.starts_with("vary.values[1]."), "{p}");
    // A list of cases: the second is named.
    let body = json!({ "cases": ["heat_plate", { "name": "x" }] });
    let p = problem(
        s.post("/sweeps", body.to_string()).await,
        422,
        "invalid-case",
    )
    .await;
    assert!(
        p["errors"][0]["path"]
            .as_str()
            .unwrap()
            .starts_with("cases[1]"),
        "{p}"
    );
    // Five members do not fit a queue of four: refused whole.
    let r = s
        .post("/sweeps", ladder(&[8, 9, 10, 11, 12]).to_string())
        .await;
    problem(r, 503, "queue-full").await;
    let jobs = s.get_json("/jobs").await;
    assert_eq!(jobs["numberMatched"], 0, "nothing was queued: {jobs}");
    // Unknown sweep: 404.
    problem(
        s.get(&format!("/sweeps/{}", uuid::Uuid::new_v4())).await,
        404,
        "not-found",
    )
    .await;
}
