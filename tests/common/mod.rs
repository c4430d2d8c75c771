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
