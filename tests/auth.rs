//! Authentication and authorisation on a real server child process, with tokens made by the
//! real `tait token create`: once a token exists every route but `/healthz` needs one; a token
//! sees and dismisses only its own jobs, an admin all; the stream takes `?access_token=` (what a
//! browser can send); per-token queue limits; a non-loopback address is refused without tokens.

mod common;

use common::*;
use futures_util::StreamExt;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;

fn token(dir: &Path, args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tait"))
        .args(["token", "create", "--data"])
        .arg(dir)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t = String::from_utf8(out.stdout).unwrap().trim().to_owned();
    assert!(t.starts_with("tait_"), "{t}");
    t
}

struct As<'a> {
    s: &'a ChildServer,
    token: Option<&'a str>,
}

impl As<'_> {
    fn req(&self, m: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        let r = reqwest::Client::new().request(m, self.s.url(path));
        match self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }
    async fn status(&self, m: reqwest::Method, path: &str) -> u16 {
        self.req(m, path).send().await.unwrap().status().as_u16()
    }
    async fn submit(&self, case: &Value) -> reqwest::Response {
        self.req(reqwest::Method::POST, "/jobs")
            .header("content-type", "application/json")
            .body(case.to_string())
            .send()
            .await
            .unwrap()
    }
    async fn json(&self, path: &str) -> Value {
        let r = self.req(reqwest::Method::GET, path).send().await.unwrap();
        assert!(r.status().is_success(), "{path}: {}", r.status());
        r.json().await.unwrap()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tokens_guard_every_route_and_each_sees_only_its_own_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let alice = token(dir.path(), &["--name", "alice", "--max-queued", "1"]);
    let bob = token(dir.path(), &["--name", "bob"]);
    let admin = token(dir.path(), &["--name", "ops", "--admin"]);
    let s = ChildServer::spawn(dir.path(), &[("TAIT_MAX_CONCURRENT_JOBS", "1")]);
    let anon = As { s: &s, token: None };
    let a = As {
        s: &s,
        token: Some(&alice),
    };
    let b = As {
        s: &s,
        token: Some(&bob),
    };
    let root = As {
        s: &s,
        token: Some(&admin),
    };

    // No token: only /healthz answers; the 401 says how to authenticate.
    assert_eq!(anon.status(reqwest::Method::GET, "/healthz").await, 200);
    for path in ["/", "/jobs", "/cases", "/openapi.json", "/metrics"] {
        let r = anon.req(reqwest::Method::GET, path).send().await.unwrap();
        assert_eq!(r.status(), 401, "{path}");
        assert!(r.headers()["www-authenticate"]
            .to_str()
            .unwrap()
            .starts_with("Bearer"));
        assert_eq!(r.headers()["content-type"], "application/problem+json");
    }
    let wrong = As {
        s: &s,
        token: Some("tait_0000"),
    };
    assert_eq!(wrong.status(reqwest::Method::GET, "/jobs").await, 401);

    // Alice's job is hers: Bob cannot see, stream or dismiss it (404, as if it did not exist).
    let r = a.submit(&long_case()).await;
    assert_eq!(r.status(), 201);
    let job = r.json::<Value>().await.unwrap()["jobID"]
        .as_str()
        .unwrap()
        .to_owned();
    let path = format!("/jobs/{job}");
    assert_eq!(b.status(reqwest::Method::GET, &path).await, 404);
    assert_eq!(b.status(reqwest::Method::DELETE, &path).await, 404);
    assert_eq!(
        b.status(reqwest::Method::GET, &format!("{path}/stream"))
            .await,
        404
    );
    assert_eq!(b.json("/jobs").await["numberMatched"], 0);
    assert_eq!(a.json("/jobs").await["numberMatched"], 1);
    assert_eq!(root.json("/jobs").await["numberMatched"], 1);
    assert_eq!(a.json(&path).await["jobID"], job.as_str());

    // Alice may queue one job: her first runs, the second waits, a third is refused (429).
    let mut st = a.json(&path).await;
    for _ in 0..300 {
        if st["status"] == "running" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
        st = a.json(&path).await;
    }
    assert_eq!(st["status"], "running");
    assert_eq!(a.submit(&heat_plate()).await.status(), 201);
    let r = a.submit(&heat_plate()).await;
    assert_eq!(r.status(), 429);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["type"], "urn:tait:problem:quota-exceeded");

    // A browser's WebSocket cannot send headers: the token goes in the query.
    let url = format!("ws://{}/jobs/{job}/stream?access_token={alice}", s.addr);
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let first = tokio::time::timeout(Duration::from_secs(10), ws.next())
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    let Message::Text(t) = first else {
        panic!("{first:?}")
    };
    let v: Value = serde_json::from_str(t.as_str()).unwrap();
    assert_eq!(v["type"], "status");
    let url = format!("ws://{}/jobs/{job}/stream?access_token={bob}", s.addr);
    assert!(tokio_tungstenite::connect_async(url).await.is_err());

    // The admin may dismiss anyone's job.
    assert_eq!(root.status(reqwest::Method::DELETE, &path).await, 200);
}

#[test]
fn a_public_address_without_tokens_is_refused_unless_insecure() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tait"))
        .args(["serve", "--addr", "0.0.0.0:0", "--data"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--insecure") && err.contains("token"), "{err}");
    // With --insecure it starts (and is stopped at once).
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_tait"))
        .args(["serve", "--insecure", "--addr", "0.0.0.0:0", "--data"])
        .arg(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    use std::io::BufRead;
    std::io::BufReader::new(c.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("listening on http://0.0.0.0:"), "{line}");
    let _ = c.kill();
    let _ = c.wait();
}
