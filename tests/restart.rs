//! Durability: after a restart on the same data folder, finished jobs and their results are
//! still listed, queued jobs run, and a job that was running when the process died (`kill -9`,
//! a real child process) is `failed` with "interrupted by server restart".

mod common;

use common::*;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use tait::service::model::JobStatus;
use tait::service::store::{JobRecord, Store, INTERRUPTED};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn finished_jobs_survive_a_graceful_restart_and_queued_jobs_run_after_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.max_concurrent_jobs = 1;
    let s = TestServer::start(cfg.clone()).await;
    let done = s.submit(&heat_plate()).await;
    s.wait_status(&done, "successful", Duration::from_secs(30))
        .await;
    let long = s.submit(&long_case()).await;
    s.wait_status(&long, "running", Duration::from_secs(20))
        .await;
    let queued = s.submit(&heat_plate()).await;
    s.shutdown().await;

    let s = TestServer::start(cfg).await;
    let v = s.get_json(&format!("/jobs/{done}")).await;
    assert_eq!(v["status"], "successful");
    let res = s.get_json(&format!("/jobs/{done}/results")).await;
    assert!(res["files"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f["name"] == "final.json"));
    let fin = s.get(&format!("/jobs/{done}/results/final.json")).await;
    assert_eq!(fin.status(), 200);
    // The job cut short by the shutdown was queued again and runs first; dismiss it so the
    // queued one gets its turn.
    s.wait_status(&long, "running", Duration::from_secs(20))
        .await;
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
async fn a_job_left_running_by_a_dead_server_is_failed_on_start() {
    let dir = tempfile::tempdir().unwrap();
    let id = uuid::Uuid::new_v4();
    {
        // What a killed server leaves behind: a `running` record and a partial folder.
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
        std::fs::create_dir_all(dir.path().join("jobs").join(id.to_string())).unwrap();
        std::fs::write(
            dir.path()
                .join("jobs")
                .join(id.to_string())
                .join("residuals.csv"),
            "step,time,dt,dTdt_max\n",
        )
        .unwrap();
    }
    let s = TestServer::start(config(dir.path())).await;
    let v = s.get_json(&format!("/jobs/{id}")).await;
    assert_eq!(v["status"], "failed");
    assert_eq!(v["message"], INTERRUPTED);
    assert!(v["finished"].is_string());
    // Its partial files are listed for diagnosis; no summary.json, so nothing looks finished.
    let res = s.get_json(&format!("/jobs/{id}/results")).await;
    let names: Vec<&str> = res["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["residuals.csv"]);
}

/// Kills the child server if the test fails half-way.
struct Guard(Child);
impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts this test binary again as a server process (see [`child_server`]) and waits for its
/// `listening on http://ADDR` line.
fn spawn_server(dir: &std::path::Path) -> (Guard, String) {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new(exe)
        .args([
            "--ignored",
            "--exact",
            "child_server",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("TAIT_TEST_CHILD_DATA", dir)
        .env("TAIT_ADDR", "127.0.0.1:0")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let guard = Guard(child);
    let mut lines = BufReader::new(stdout).lines();
    let base = loop {
        let line = lines.next().expect("child prints its address").unwrap();
        // libtest prints "test child_server ... " before it on the same line.
        if let Some(i) = line.find("listening on http://") {
            break line[i + "listening on ".len()..].trim().to_owned();
        }
    };
    // Keep draining stdout so the child never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    (guard, base)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_during_a_run_leaves_finished_jobs_intact_and_the_running_one_failed() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, base) = spawn_server(dir.path());
    let http = reqwest::Client::new();
    let submit = |case: Value| {
        let http = http.clone();
        let base = base.clone();
        async move {
            let r = http
                .post(format!("{base}/jobs"))
                .header("content-type", "application/json")
                .body(case.to_string())
                .send()
                .await
                .unwrap();
            assert_eq!(r.status(), 201);
            r.json::<Value>().await.unwrap()["jobID"]
                .as_str()
                .unwrap()
                .to_owned()
        }
    };
    let status = |id: String| {
        let http = http.clone();
        let base = base.clone();
        async move {
            http.get(format!("{base}/jobs/{id}"))
                .send()
                .await
                .unwrap()
                .json::<Value>()
                .await
                .unwrap()
        }
    };
    let done = submit(heat_plate()).await;
    let t0 = std::time::Instant::now();
    while status(done.clone()).await["status"] != "successful" {
        assert!(t0.elapsed() < Duration::from_secs(30));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let running = submit(long_case()).await;
    let t0 = std::time::Instant::now();
    while status(running.clone()).await["metrics"]["step"]
        .as_u64()
        .unwrap_or(0)
        == 0
    {
        assert!(t0.elapsed() < Duration::from_secs(30));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    child.0.kill().unwrap(); // SIGKILL
    child.0.wait().unwrap();

    let s = TestServer::start(config(dir.path())).await;
    let v = s.get_json(&format!("/jobs/{running}")).await;
    assert_eq!(v["status"], "failed");
    assert_eq!(v["message"], INTERRUPTED);
    let v = s.get_json(&format!("/jobs/{done}")).await;
    assert_eq!(v["status"], "successful");
    let summary = s
        .get_json(&format!("/jobs/{done}/results/summary.json"))
        .await;
    assert_eq!(summary["status"], "converged");
    // No half-written file of the killed run passes for a finished one.
    let jobdir = dir.path().join("jobs").join(&running);
    assert!(!jobdir.join("summary.json").exists());
}

/// Not a test: the server process of the `kill -9` test (runs only when that test starts it).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore]
async fn child_server() {
    let Some(dir) = std::env::var_os("TAIT_TEST_CHILD_DATA") else {
        return;
    };
    let mut cfg = tait::service::ServeConfig::from_env().unwrap();
    cfg.data_dir = dir.into();
    tait::service::serve(cfg).await.unwrap();
}
