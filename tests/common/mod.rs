//! Helpers shared by the service tests: a real server on a loopback port with a temporary data
//! folder, a real HTTP client, polling with timeouts (never fixed sleeps as synchronisation).
#![allow(dead_code)]

use serde_json::Value;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tait::service::{Executor, LocalExecutor, ServeConfig, Server};

pub fn config(dir: &Path) -> ServeConfig {
    ServeConfig {
        addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        data_dir: dir.to_path_buf(),
        max_concurrent_jobs: 2,
        queue_capacity: 8,
        max_particles: 200_000,
        max_body_bytes: 64 * 1024,
        // Test machines' disks may be small: keep only 16 MiB free (the 507 test sets more).
        min_free_bytes: 16 << 20,
        ..ServeConfig::default()
    }
}

pub struct TestServer {
    server: Option<Server>,
    pub base: String,
    pub http: reqwest::Client,
}

impl Drop for TestServer {
    /// A failing test must not leave a long job running (the runtime waits for it on drop).
    fn drop(&mut self) {
        if let Some(s) = &self.server {
            s.manager().stop_all();
        }
    }
}

impl TestServer {
    pub async fn start(config: ServeConfig) -> Self {
        Self::start_with(config, Arc::new(LocalExecutor::default())).await
    }

    pub async fn start_with(config: ServeConfig, exec: Arc<dyn Executor>) -> Self {
        let server = Server::start(config, exec).await.expect("server starts");
        let base = format!("http://{}", server.addr());
        Self {
            server: Some(server),
            base,
            http: reqwest::Client::new(),
        }
    }

    pub fn addr(&self) -> SocketAddr {
        self.server.as_ref().unwrap().addr()
    }

    /// Graceful shutdown.
    pub async fn shutdown(mut self) {
        self.server.take().unwrap().shutdown().await.unwrap();
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    pub fn ws_url(&self, path: &str) -> String {
        format!("ws://{}{}", self.addr(), path)
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.http.get(self.url(path)).send().await.expect("GET")
    }

    pub async fn get_json(&self, path: &str) -> Value {
        let r = self.get(path).await;
        assert!(r.status().is_success(), "GET {path}: {}", r.status());
        r.json().await.expect("JSON")
    }

    pub async fn post(&self, path: &str, body: impl Into<reqwest::Body>) -> reqwest::Response {
        self.http
            .post(self.url(path))
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .expect("POST")
    }

    /// Submits `case`; returns the job id.
    pub async fn submit(&self, case: &Value) -> String {
        let r = self.post("/jobs", case.to_string()).await;
        assert_eq!(r.status(), 201, "POST /jobs");
        let v: Value = r.json().await.unwrap();
        v["jobID"].as_str().unwrap().to_owned()
    }

    /// Polls the job until `pred(status info)` holds, or panics after `timeout`.
    pub async fn wait_for(
        &self,
        id: &str,
        timeout: Duration,
        pred: impl Fn(&Value) -> bool,
    ) -> Value {
        let t0 = Instant::now();
        loop {
            let v = self.get_json(&format!("/jobs/{id}")).await;
            if pred(&v) {
                return v;
            }
            assert!(
                t0.elapsed() < timeout,
                "job {id} did not get there in {timeout:?}: {v}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    pub async fn wait_status(&self, id: &str, status: &str, timeout: Duration) -> Value {
        self.wait_for(id, timeout, |v| v["status"] == status).await
    }
}

/// The shipped heat plate (solved directly in milliseconds).
pub fn heat_plate() -> Value {
    serde_json::from_str(tait::cases::shipped::shipped("heat_plate").unwrap()).unwrap()
}

/// A heat plate that marches for a long time (minutes), with frequent snapshots.
pub fn long_case() -> Value {
    let mut c = heat_plate();
    c["name"] = "long_plate".into();
    c["resolution"] = serde_json::json!({ "nx": 80 });
    c["run"] = serde_json::json!({
        "stop": "steady", "steady_solver": "march", "steady_tolerance": 1e-12,
        "max_steps": 10_000_000u64
    });
    c["output"] = serde_json::json!({ "residual_every": 10, "snapshot_every": 200, "vtk": false });
    c
}

/// A march with a fixed step budget (a few seconds of work), for timing.
pub fn budget_case(steps: u64) -> Value {
    let mut c = long_case();
    c["name"] = "budget_plate".into();
    c["run"]["max_steps"] = steps.into();
    c
}

/// A real `tait serve` child process on a loopback port (killed when dropped).
pub struct ChildServer {
    pub child: std::process::Child,
    pub addr: SocketAddr,
    pub base: String,
    /// What the server printed on stderr, collected by a reader thread.
    pub stderr: Arc<std::sync::Mutex<String>>,
}

impl ChildServer {
    /// Starts `tait serve --addr 127.0.0.1:0 --data DIR` with `env` set, and waits for its
    /// `listening on` line.
    pub fn spawn(dir: &Path, env: &[(&str, &str)]) -> Self {
        use std::io::{BufRead, BufReader, Read};
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_tait"));
        cmd.args(["serve", "--addr", "127.0.0.1:0", "--data"])
            .arg(dir)
            .env("RUST_LOG", "warn")
            .env("TAIT_MIN_FREE_BYTES", (16u64 << 20).to_string())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .stdin(std::process::Stdio::null());
        for (k, v) in env {
            cmd.env(k, v);
        }
        let mut child = cmd.spawn().expect("tait serve starts");
        let stderr = Arc::new(std::sync::Mutex::new(String::new()));
        let mut err = child.stderr.take().unwrap();
        let sink = stderr.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = err.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .unwrap()
                    .push_str(&String::from_utf8_lossy(&buf[..n]));
            }
        });
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).expect("a line on stdout");
        let addr: SocketAddr = line
            .trim()
            .strip_prefix("listening on http://")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .parse()
            .unwrap();
        std::thread::spawn(move || {
            let mut sink = String::new();
            let _ = out.read_to_string(&mut sink);
        });
        Self {
            child,
            base: format!("http://{addr}"),
            addr,
            stderr,
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Sends `signal` (e.g. `libc::SIGTERM`) to the server.
    pub fn signal(&self, signal: &str) {
        let ok = std::process::Command::new("kill")
            .args([&format!("-{signal}"), &self.pid().to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -{signal}");
    }

    /// Waits up to `timeout` for the process to exit; its exit status, or `None`.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(s) = self.child.try_wait().unwrap() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for ChildServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Asserts `r` is an RFC 9457 problem with this status and a `type` ending in `kind`; its body.
pub async fn problem(r: reqwest::Response, status: u16, kind: &str) -> Value {
    assert_eq!(r.status().as_u16(), status);
    assert_eq!(
        r.headers()["content-type"].to_str().unwrap(),
        "application/problem+json"
    );
    let v: Value = r.json().await.unwrap();
    assert!(
        v["type"].as_str().unwrap().ends_with(kind),
        "expected problem type {kind}, got {v}"
    );
    assert_eq!(v["status"], status);
    v
}

impl ChildServer {
    /// Submits `case` with `http`; the job id.
    pub async fn submit(&self, http: &reqwest::Client, case: &Value) -> String {
        let r = http
            .post(self.url("/jobs"))
            .header("content-type", "application/json")
            .body(case.to_string())
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 201, "POST /jobs");
        r.json::<Value>().await.unwrap()["jobID"]
            .as_str()
            .unwrap()
            .to_owned()
    }
}

impl ChildServer {
    /// `GET /jobs/{id}` with `http`.
    pub async fn status(&self, http: &reqwest::Client, id: &str) -> Value {
        http.get(self.url(&format!("/jobs/{id}")))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap()
    }

    /// Polls job `id` until `pred(status info)` holds, or panics after `timeout` with the last
    /// status and what the server printed on stderr.
    pub async fn wait_until(
        &self,
        http: &reqwest::Client,
        id: &str,
        timeout: Duration,
        pred: impl Fn(&Value) -> bool,
    ) -> Value {
        let t0 = Instant::now();
        loop {
            let v = self.status(http, id).await;
            if pred(&v) {
                return v;
            }
            assert!(
                t0.elapsed() < timeout,
                "job {id} did not get there in {timeout:?}; last status {v}\nserver stderr:\n{}",
                self.stderr.lock().unwrap()
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Downloads result file `name` of job `id` (asserting `200`).
    pub async fn file(&self, http: &reqwest::Client, id: &str, name: &str) -> Vec<u8> {
        let r = http
            .get(self.url(&format!("/jobs/{id}/results/{name}")))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{name}");
        r.bytes().await.unwrap().to_vec()
    }
}
