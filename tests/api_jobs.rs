//! The REST API against a real server on a loopback port: job life cycle, results download with
//! Range, dismissal, every bad input's status and problem type, the OpenAPI file.

mod common;

use common::*;
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tait::service::LocalExecutor;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn heat_plate_job_runs_to_successful_with_downloadable_results() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let r = s.post("/jobs", heat_plate().to_string()).await;
    assert_eq!(r.status(), 201);
    let loc = r.headers()["location"].to_str().unwrap().to_owned();
    let info: Value = r.json().await.unwrap();
    let id = info["jobID"].as_str().unwrap().to_owned();
    assert_eq!(loc, format!("/jobs/{id}"));
    assert_eq!(info["status"], "accepted");
    assert!(info["links"]
        .as_array()
        .unwrap()
        .iter()
        .any(|l| l["rel"] == "monitor"));

    let done = s
        .wait_status(&id, "successful", Duration::from_secs(30))
        .await;
    assert_eq!(done["progress"], 100);
    for k in ["created", "started", "finished", "updated"] {
        chrono::DateTime::parse_from_rfc3339(done[k].as_str().unwrap()).expect(k);
    }
    assert!(done["metrics"]["step"].as_u64().unwrap() > 0);
    assert!(done["metrics"]["particles"]["fluid"].as_u64().unwrap() == 400);

    let res = s.get_json(&format!("/jobs/{id}/results")).await;
    let files = res["files"].as_array().unwrap();
    let names: Vec<&str> = files.iter().map(|f| f["name"].as_str().unwrap()).collect();
    for want in [
        "summary.json",
        "final.json",
        "residuals.csv",
        "heat_plate.pvd",
        "case.json",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    assert!(names
        .iter()
        .any(|n| n.starts_with("snapshots/") && n.ends_with(".vtu")));
    let vtu = files
        .iter()
        .find(|f| f["name"].as_str().unwrap().ends_with(".vtu"))
        .unwrap();
    assert_eq!(vtu["type"], "application/xml");

    let r = s.get(&format!("/jobs/{id}/results/summary.json")).await;
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/json");
    let summary: Value = r.json().await.unwrap();
    assert_eq!(summary["status"], "converged");
    // The status info carries the summary's provenance, whose digest is the SHA-256 of the
    // case.json served beside it.
    assert!(summary["provenance"].is_object());
    assert_eq!(done["provenance"], summary["provenance"]);
    let case = s.get(&format!("/jobs/{id}/results/case.json")).await;
    let digest = tait::run::provenance::sha256_hex(&case.bytes().await.unwrap());
    assert_eq!(done["provenance"]["case_sha256"], digest.as_str());
    // Also in the list.
    let list = s.get_json("/jobs").await;
    let row = list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["jobID"] == id.as_str())
        .unwrap();
    assert_eq!(row["provenance"], summary["provenance"]);

    // Range support.
    let size = files.iter().find(|f| f["name"] == "final.json").unwrap()["size"]
        .as_u64()
        .unwrap();
    let r = s
        .http
        .get(s.url(&format!("/jobs/{id}/results/final.json")))
        .header("range", "bytes=0-9")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 206);
    assert_eq!(
        r.headers()["content-range"].to_str().unwrap(),
        format!("bytes 0-9/{size}")
    );
    assert_eq!(r.bytes().await.unwrap().len(), 10);

    let list = s.get_json("/jobs?status=successful").await;
    assert_eq!(list["numberMatched"], 1);
    assert_eq!(list["jobs"][0]["jobID"], id.as_str());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dismissing_a_running_job_stops_it_within_a_second_and_deletes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let id = s.submit(&long_case()).await;
    s.wait_for(&id, Duration::from_secs(20), |v| {
        v["status"] == "running" && v["metrics"]["step"].as_u64().unwrap_or(0) > 0
    })
    .await;
    let t0 = Instant::now();
    let r = s
        .http
        .delete(s.url(&format!("/jobs/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["status"], "dismissed");
    // Stopped: `finished` is set once the solver has returned.
    s.wait_for(&id, Duration::from_secs(1), |v| {
        v["status"] == "dismissed" && v["finished"].is_string()
    })
    .await;
    assert!(t0.elapsed() < Duration::from_secs(1));
    assert!(
        !dir.path().join("jobs").join(&id).exists(),
        "files of a dismissed job are deleted"
    );
    let r = s.get(&format!("/jobs/{id}/results")).await;
    problem(r, 404, "result-not-ready").await;
    // The server keeps serving.
    assert_eq!(s.get("/healthz").await.status(), 200);
    let id2 = s.submit(&heat_plate()).await;
    s.wait_status(&id2, "successful", Duration::from_secs(30))
        .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dismissing_a_queued_job_means_it_never_runs() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.max_concurrent_jobs = 1;
    let s = TestServer::start(cfg).await;
    let a = s.submit(&long_case()).await;
    let b = s.submit(&heat_plate()).await;
    s.wait_status(&a, "running", Duration::from_secs(20)).await;
    let r = s
        .http
        .delete(s.url(&format!("/jobs/{b}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let r = s
        .http
        .delete(s.url(&format!("/jobs/{a}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    s.wait_for(&a, Duration::from_secs(2), |v| v["finished"].is_string())
        .await;
    let v = s.get_json(&format!("/jobs/{b}")).await;
    assert_eq!(v["status"], "dismissed");
    assert!(v["started"].is_null());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_inputs_get_their_status_and_problem_type() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.max_concurrent_jobs = 1;
    cfg.queue_capacity = 1;
    cfg.max_particles = 10_000;
    let s = TestServer::start(cfg).await;

    problem(s.post("/jobs", "{not json").await, 400, "malformed-json").await;
    problem(s.post("/cases/check", "[1, 2").await, 400, "malformed-json").await;

    let mut bad = heat_plate();
    bad["physics"]["heat"]["material"]["conductivity"] = json!(-1.0);
    let v = problem(s.post("/jobs", bad.to_string()).await, 422, "invalid-case").await;
    assert_eq!(v["errors"][0]["path"], "physics.heat.material.conductivity");
    assert!(v["errors"][0]["message"].as_str().unwrap().contains("-1"));

    let mut unknown = heat_plate();
    unknown["physics"]["heat"]["colour"] = json!("red");
    let v = problem(
        s.post("/jobs", unknown.to_string()).await,
        422,
        "invalid-case",
    )
    .await;
    assert!(
        v["errors"][0]["path"]
            .as_str()
            .unwrap()
            .starts_with("physics"),
        "{v}"
    );

    // Well-formed JSON of the wrong shape is a 422, whatever serde calls the error.
    let mut two_physics = heat_plate();
    two_physics["physics"]["fluid"] = json!({});
    let v = problem(
        s.post("/jobs", two_physics.to_string()).await,
        422,
        "invalid-case",
    )
    .await;
    assert!(
        v["errors"][0]["path"]
            .as_str()
            .unwrap()
            .starts_with("physics"),
        "{v}"
    );

    let mut wrong_type = heat_plate();
    wrong_type["resolution"]["nx"] = json!("twenty");
    let v = problem(
        s.post("/jobs", wrong_type.to_string()).await,
        422,
        "invalid-case",
    )
    .await;
    assert_eq!(v["errors"][0]["path"], "resolution.nx");

    let mut big = heat_plate();
    big["resolution"] = json!({ "nx": 200 });
    let v = problem(
        s.post("/jobs", big.to_string()).await,
        422,
        "too-many-particles",
    )
    .await;
    assert_eq!(v["errors"][0]["path"], "resolution");

    let huge = format!("{{\"name\": \"{}\"}}", "x".repeat(100 * 1024));
    problem(s.post("/jobs", huge).await, 413, "payload-too-large").await;

    problem(
        s.get("/jobs/00000000-0000-0000-0000-000000000000").await,
        404,
        "no-such-job",
    )
    .await;
    problem(s.get("/jobs/not-a-uuid").await, 404, "no-such-job").await;
    problem(
        s.http
            .delete(s.url("/jobs/00000000-0000-0000-0000-000000000000"))
            .send()
            .await
            .unwrap(),
        404,
        "no-such-job",
    )
    .await;
    problem(
        s.get("/jobs/00000000-0000-0000-0000-000000000000/results")
            .await,
        404,
        "no-such-job",
    )
    .await;
    problem(s.get("/jobs?limit=0").await, 400, "invalid-parameter").await;
    problem(
        s.get("/jobs?status=sleeping").await,
        400,
        "invalid-parameter",
    )
    .await;
    problem(s.get("/no/such/route").await, 404, "not-found").await;
    problem(s.get("/cases/nope").await, 404, "no-such-case").await;
    problem(
        s.http.put(s.url("/jobs")).send().await.unwrap(),
        405,
        "method-not-allowed",
    )
    .await;

    // Queue full: one running, one queued, the third is refused with Retry-After.
    let a = s.submit(&long_case_small()).await;
    s.wait_status(&a, "running", Duration::from_secs(20)).await;
    let _b = s.submit(&long_case_small()).await;
    let r = s.post("/jobs", long_case_small().to_string()).await;
    assert!(r.headers().contains_key("retry-after"));
    problem(r, 503, "queue-full").await;
    problem(
        s.get(&format!("/jobs/{a}/results")).await,
        404,
        "result-not-ready",
    )
    .await;
    problem(
        s.get(&format!("/jobs/{a}/results/final.json")).await,
        404,
        "result-not-ready",
    )
    .await;
    assert_eq!(s.get("/healthz").await.status(), 200);
}

/// A long march within a 10 000-particle limit.
fn long_case_small() -> Value {
    let mut c = long_case();
    c["resolution"] = json!({ "nx": 40 });
    c
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn result_downloads_cannot_leave_the_job_folder() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let id = s.submit(&heat_plate()).await;
    s.wait_status(&id, "successful", Duration::from_secs(30))
        .await;
    std::fs::write(dir.path().join("secret.txt"), "secret").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(
        dir.path().join("secret.txt"),
        dir.path().join("jobs").join(&id).join("link.txt"),
    )
    .unwrap();
    for evil in [
        "..%2F..%2Ftait.sqlite",
        "%2E%2E/%2E%2E/secret.txt",
        "snapshots/..%2F..%2F..%2Fsecret.txt",
        "%2Fetc%2Fpasswd",
        "link.txt",
        ".summary.json.tmp",
        "snapshots",
        "nope.json",
        "..%5C..%5Csecret.txt",
    ] {
        let r = s.get(&format!("/jobs/{id}/results/{evil}")).await;
        // The client may normalise `%2E%2E` away (then the path names no job): 404 either way.
        assert_eq!(r.status(), 404, "{evil}");
        let body = r.text().await.unwrap();
        assert!(
            !body.contains("secret\n") && body.contains("\"type\""),
            "{evil}: {body}"
        );
    }
    // Raw requests, not normalised by any client.
    for evil in [
        "../../secret.txt",
        "..%2F..%2Fsecret.txt",
        "/etc/passwd",
        "snapshots/../../../secret.txt",
    ] {
        let (status, body) = raw_get(s.addr(), &format!("/jobs/{id}/results/{evil}")).await;
        assert!(status.starts_with("HTTP/1.1 4"), "{evil}: {status}");
        assert!(
            !body.contains("secret\n") && body.contains("problem"),
            "{evil}: {body}"
        );
    }
    let res = s.get_json(&format!("/jobs/{id}/results")).await;
    // A symlink is not a result file.
    assert!(!res.to_string().contains("link.txt"));
}

/// The first shipped fluid case.
fn fluid_case() -> Value {
    tait::cases::shipped::SHIPPED
        .iter()
        .map(|(_, text)| serde_json::from_str::<Value>(text).unwrap())
        .find(|c| c["physics"].get("fluid").is_some())
        .expect("a shipped fluid case")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fluid_case_is_checked_and_runs_as_a_job() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let fluid = fluid_case();
    let r = s.post("/cases/check", fluid.to_string()).await;
    if r.status() == 422 {
        // A build whose fluid solver cannot set the case up: a 422, and a failed job.
        problem(r, 422, "case-not-runnable").await;
        let id = s.submit(&fluid).await;
        s.wait_status(&id, "failed", Duration::from_secs(10)).await;
        return;
    }
    assert_eq!(r.status(), 200);
    let report: Value = r.json().await.unwrap();
    assert!(report["particles"]["fluid"].as_u64().unwrap() > 0);
    let id = s.submit(&fluid).await;
    let v = s
        .wait_for(&id, Duration::from_secs(60), |v| {
            v["status"] != "accepted" && v["metrics"]["step"].as_u64().unwrap_or(0) > 0
                || v["status"] == "successful"
                || v["status"] == "failed"
        })
        .await;
    assert_ne!(v["status"], "failed", "{v}");
    s.http
        .delete(s.url(&format!("/jobs/{id}")))
        .send()
        .await
        .unwrap();
    s.wait_for(&id, Duration::from_secs(2), |v| v["finished"].is_string())
        .await;
}

fn setup_failing_run(
    _: &tait::cases::Case,
    _: &tait::run::RunOptions,
    _: &mut dyn tait::sph::observer::Observer,
    _: &tait::sph::observer::CancelToken,
) -> Result<tait::run::Summary, tait::run::RunError> {
    Err(tait::run::RunError::Setup(
        "no solver for this physics".to_owned(),
    ))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_case_the_solver_cannot_set_up_is_a_failed_job_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start_with(
        config(dir.path()),
        Arc::new(LocalExecutor::with_run_fn(setup_failing_run)),
    )
    .await;
    let id = s.submit(&heat_plate()).await;
    let v = s.wait_status(&id, "failed", Duration::from_secs(10)).await;
    assert!(
        v["message"]
            .as_str()
            .unwrap()
            .contains("no solver for this physics"),
        "{v}"
    );
    assert_eq!(s.get("/healthz").await.status(), 200);
}

fn panicking_run(
    _: &tait::cases::Case,
    _: &tait::run::RunOptions,
    _: &mut dyn tait::sph::observer::Observer,
    _: &tait::sph::observer::CancelToken,
) -> Result<tait::run::Summary, tait::run::RunError> {
    panic!("kernel exploded at particle 7")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panic_in_a_job_marks_it_failed_and_the_server_lives_on() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start_with(
        config(dir.path()),
        Arc::new(LocalExecutor::with_run_fn(panicking_run)),
    )
    .await;
    let id = s.submit(&heat_plate()).await;
    let v = s.wait_status(&id, "failed", Duration::from_secs(10)).await;
    assert!(v["message"]
        .as_str()
        .unwrap()
        .contains("kernel exploded at particle 7"));
    let id2 = s.submit(&heat_plate()).await;
    s.wait_status(&id2, "failed", Duration::from_secs(10)).await;
    assert_eq!(s.get("/healthz").await.status(), 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cases_check_metrics_and_listing() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let cases = s.get_json("/cases").await;
    let names: Vec<&str> = cases["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"heat_plate") && names.contains(&"heat_plate_seed"));
    let case = s
        .get(cases["cases"][0]["href"].as_str().unwrap())
        .await
        .text()
        .await
        .unwrap();
    let r = s.post("/cases/check", case.clone()).await;
    assert_eq!(r.status(), 200);
    let report: Value = r.json().await.unwrap();
    assert!(report["particles"]["fluid"].as_u64().unwrap() > 0);
    assert!(report["estimated_steps"].as_u64().is_some());

    let mut ids = Vec::new();
    for _ in 0..3 {
        ids.push(
            s.post("/jobs", case.clone())
                .await
                .json::<Value>()
                .await
                .unwrap()["jobID"]
                .as_str()
                .unwrap()
                .to_owned(),
        );
    }
    for id in &ids {
        s.wait_status(id, "successful", Duration::from_secs(30))
            .await;
    }
    let page = s.get_json("/jobs?limit=2").await;
    assert_eq!(page["numberMatched"], 3);
    assert_eq!(page["jobs"].as_array().unwrap().len(), 2);
    assert_eq!(page["jobs"][0]["jobID"], ids[2].as_str(), "newest first");
    assert!(page["links"]
        .as_array()
        .unwrap()
        .iter()
        .any(|l| l["rel"] == "next"));
    let page2 = s.get_json("/jobs?limit=2&offset=2").await;
    assert_eq!(page2["jobs"][0]["jobID"], ids[0].as_str());

    let m = s.get("/metrics").await;
    assert!(m.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/plain"));
    let m = m.text().await.unwrap();
    assert!(m.contains("tait_jobs{status=\"successful\"} 3"), "{m}");
    assert!(m.contains("tait_queue_depth 0"));
    assert!(m.contains("tait_solver_particle_steps_total"));
    assert!(s.get_json("/").await["links"].is_array());
}

#[test]
fn openapi_json_is_up_to_date() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("api/openapi.json");
    let fresh = tait::service::openapi::document_text();
    if std::env::var_os("TAIT_UPDATE_API").is_some() {
        std::fs::write(&path, &fresh).unwrap();
        return;
    }
    let stored = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        stored == fresh,
        "api/openapi.json is stale: run `TAIT_UPDATE_API=1 cargo test --test api_jobs openapi`"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn served_openapi_matches_the_checked_in_file_and_names_every_route() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let doc = s.get_json("/openapi.json").await;
    assert_eq!(doc, tait::service::openapi::document());
    for p in [
        "/jobs",
        "/jobs/{id}",
        "/jobs/{id}/results",
        "/jobs/{id}/results/{file}",
        "/jobs/{id}/stream",
        "/cases",
        "/cases/{name}",
        "/cases/check",
        "/healthz",
        "/metrics",
    ] {
        assert!(doc["paths"][p].is_object(), "{p} missing");
    }
    assert!(doc["components"]["schemas"]["Case"].is_object());
}

/// A GET sent byte for byte, so no client normalises the path.
async fn raw_get(addr: std::net::SocketAddr, path: &str) -> (String, String) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut c = tokio::net::TcpStream::connect(addr).await.unwrap();
    c.write_all(format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").as_bytes())
        .await
        .unwrap();
    let mut buf = String::new();
    c.read_to_string(&mut buf).await.unwrap();
    let status = buf.lines().next().unwrap_or("").to_owned();
    (status, buf)
}
