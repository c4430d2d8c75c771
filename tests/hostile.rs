//! The service against its worst clients, each defect of issue #15 reproduced on a real
//! `tait serve` child process and shown fixed: a dismissed job that kept its worker, SIGTERM that
//! did not stop the server, stream clients that got no `end`, idle and half-sent connections
//! held forever, a connection flood, and the smaller ones (a URL with invalid UTF-8 answered in
//! text/plain, stream parameters accepted silently, a text/plain body taken as a case).

mod common;

use common::*;
use futures_util::StreamExt;
use serde_json::Value;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;

fn client() -> reqwest::Client {
    reqwest::Client::new()
}

async fn get_json(base: &ChildServer, path: &str) -> Value {
    let r = client().get(base.url(path)).send().await.expect("GET");
    assert!(r.status().is_success(), "GET {path}: {}", r.status());
    r.json().await.unwrap()
}

async fn submit(s: &ChildServer, case: &Value) -> String {
    s.submit(&client(), case).await
}

async fn wait_for(
    s: &ChildServer,
    id: &str,
    timeout: Duration,
    pred: impl Fn(&Value) -> bool,
) -> Value {
    s.wait_until(&client(), id, timeout, pred).await
}

async fn running_gauge(s: &ChildServer) -> u64 {
    let m = client()
        .get(s.url("/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    m.lines()
        .find_map(|l| l.strip_prefix("tait_jobs_running "))
        .and_then(|v| v.trim().parse().ok())
        .expect("tait_jobs_running in /metrics")
}

/// Defect: `DELETE` answered 200 but the job kept its worker slot and its record stayed
/// "stopping" with `finished` null. Now the worker is free, the record final and the folder gone
/// within a few seconds, and the next job runs on the same (only) worker.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dismissing_a_running_job_frees_its_worker_and_finalises_its_record() {
    let dir = tempfile::tempdir().unwrap();
    let s = ChildServer::spawn(dir.path(), &[("TAIT_MAX_CONCURRENT_JOBS", "1")]);
    let id = submit(&s, &long_case()).await;
    wait_for(&s, &id, Duration::from_secs(30), |v| {
        v["status"] == "running"
    })
    .await;
    let r = client()
        .delete(s.url(&format!("/jobs/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    // One step of this march is microseconds; 10 s is the bound the issue sets for "stops".
    let v = wait_for(&s, &id, Duration::from_secs(10), |v| {
        v["status"] == "dismissed" && v["finished"].is_string()
    })
    .await;
    assert_eq!(v["message"], tait::service::store::DISMISSED);
    assert_eq!(running_gauge(&s).await, 0);
    assert!(!dir.path().join("jobs").join(&id).exists());
    let next = submit(&s, &heat_plate()).await;
    wait_for(&s, &next, Duration::from_secs(30), |v| {
        v["status"] == "successful"
    })
    .await;
}

/// Reads a stream until it closes; the message types seen.
async fn drain_types(
    mut ws: tokio_tungstenite::WebSocketStream<
        tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>,
    >,
) -> Vec<String> {
    let mut types = Vec::new();
    while let Ok(Some(m)) = tokio::time::timeout(Duration::from_secs(20), ws.next()).await {
        match m {
            Ok(Message::Text(t)) => {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                types.push(v["type"].as_str().unwrap_or("").to_owned());
            }
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    types
}

/// Defects: `SIGTERM` did not stop a server whose job was wedged (it needed `kill -9`), and on a
/// graceful stop 2 of 7 stream clients got no `end`. Now the process exits within 10 s and every
/// client — of the running job and of the queued one — gets `end` before the close.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_stops_within_ten_seconds_and_every_stream_client_gets_end() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = ChildServer::spawn(dir.path(), &[("TAIT_MAX_CONCURRENT_JOBS", "1")]);
    let running = submit(&s, &long_case()).await;
    wait_for(&s, &running, Duration::from_secs(30), |v| {
        v["status"] == "running"
    })
    .await;
    let queued = submit(&s, &long_case()).await;
    let mut readers = Vec::new();
    for i in 0..7 {
        let id = if i < 4 { &running } else { &queued };
        let url = format!("ws://{}/jobs/{id}/stream", s.addr);
        let (ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
        readers.push(tokio::spawn(drain_types(ws)));
    }
    // Let every client get its preamble before the stop.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let t0 = Instant::now();
    s.signal("TERM");
    let status = s.wait_exit(Duration::from_secs(10));
    assert!(
        status.is_some(),
        "still running 10 s after SIGTERM; stderr: {}",
        s.stderr.lock().unwrap()
    );
    assert!(status.unwrap().success());
    for r in readers {
        let types = r.await.unwrap();
        assert!(
            types.iter().any(|t| t == "end"),
            "a client got no end: {types:?}"
        );
    }
    eprintln!("stopped in {:?}", t0.elapsed());
}

/// Defect: sockets that sent half a request line, or nothing, stayed open for good (20 000 of
/// them exhausted the file limit). Now each is closed once the header-read or idle timeout
/// passes, and `/healthz` answers all along.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_and_half_sent_connections_are_closed_and_healthz_keeps_answering() {
    let dir = tempfile::tempdir().unwrap();
    let s = ChildServer::spawn(
        dir.path(),
        &[
            ("TAIT_HEADER_READ_TIMEOUT", "1"),
            ("TAIT_IDLE_TIMEOUT", "2"),
        ],
    );
    let mut socks = Vec::new();
    for i in 0..200 {
        let mut c = TcpStream::connect(s.addr).await.unwrap();
        if i % 2 == 0 {
            c.write_all(b"GET /heal").await.unwrap();
        }
        socks.push(c);
    }
    let h = client().get(s.url("/healthz")).send().await.unwrap();
    assert_eq!(h.status(), 200);
    // Every socket is closed by the server: a read returns EOF (or a reset), well within the
    // 2 s idle timeout plus scheduling slack.
    let t0 = Instant::now();
    for mut c in socks {
        let mut buf = [0u8; 1024];
        let r = tokio::time::timeout(Duration::from_secs(6), async {
            loop {
                match c.read(&mut buf).await {
                    Ok(0) | Err(_) => return,
                    // A 408 for the half request is fine; then EOF.
                    Ok(_) => continue,
                }
            }
        })
        .await;
        assert!(
            r.is_ok(),
            "a socket was still open after {:?}",
            t0.elapsed()
        );
    }
    let h = client().get(s.url("/healthz")).send().await.unwrap();
    assert_eq!(h.status(), 200);
}

async fn raw(addr: SocketAddr, request: &[u8]) -> String {
    let mut c = TcpStream::connect(addr).await.unwrap();
    c.write_all(request).await.unwrap();
    let mut out = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(5), c.read_to_end(&mut out)).await;
    String::from_utf8_lossy(&out).into_owned()
}

/// Defect: a flood of connections exhausted the file limit and `/healthz` stopped answering.
/// Now a client over its cap is answered `503` problem+json at once while another client is
/// served.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_over_its_connection_cap_gets_503_and_others_are_served() {
    let dir = tempfile::tempdir().unwrap();
    let s = ChildServer::spawn(
        dir.path(),
        &[
            ("TAIT_MAX_CONNECTIONS_PER_CLIENT", "20"),
            ("TAIT_MAX_CONNECTIONS", "100"),
            ("TAIT_IDLE_TIMEOUT", "30"),
            ("TAIT_HEADER_READ_TIMEOUT", "30"),
        ],
    );
    let mut held = Vec::new();
    for _ in 0..20 {
        held.push(TcpStream::connect(s.addr).await.unwrap());
    }
    // Give the accept loop time to count them.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let over = raw(s.addr, b"GET /healthz HTTP/1.1\r\nhost: x\r\n\r\n").await;
    assert!(over.starts_with("HTTP/1.1 503"), "{over}");
    assert!(over.contains("application/problem+json"), "{over}");
    // Another address of the loopback range is another client.
    let sock = tokio::net::TcpSocket::new_v4().unwrap();
    sock.bind("127.0.0.2:0".parse().unwrap()).unwrap();
    let mut c = sock.connect(s.addr).await.unwrap();
    c.write_all(b"GET /healthz HTTP/1.1\r\nhost: x\r\nconnection: close\r\n\r\n")
        .await
        .unwrap();
    let mut out = Vec::new();
    tokio::time::timeout(Duration::from_secs(5), c.read_to_end(&mut out))
        .await
        .unwrap()
        .unwrap();
    assert!(String::from_utf8_lossy(&out).starts_with("HTTP/1.1 200"));
    drop(held);
}

/// Defects: a URL with invalid UTF-8 got a `text/plain` 400; the stream accepted
/// `max_points=0`, `100001` and `fields=nope` silently; a `text/plain` body was taken as a case.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_paths_parameters_and_media_types_are_named_problems() {
    let dir = tempfile::tempdir().unwrap();
    let s = ChildServer::spawn(dir.path(), &[]);
    let r = raw(
        s.addr,
        b"GET /jobs/%ff%fe HTTP/1.1\r\nhost: x\r\nconnection: close\r\n\r\n",
    )
    .await;
    assert!(r.starts_with("HTTP/1.1 4"), "{r}");
    assert!(r.contains("application/problem+json"), "{r}");

    let id = submit(&s, &heat_plate()).await;
    for (q, needle) in [
        ("max_points=0", "max_points"),
        ("max_points=100001", "max_points"),
        ("fields=nope", "nope"),
        ("format=xml", "format"),
    ] {
        let r = client()
            .get(s.url(&format!("/jobs/{id}/stream?{q}")))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 400, "{q}");
        let v: Value = r.json().await.unwrap();
        assert!(v["detail"].as_str().unwrap().contains(needle), "{q}: {v}");
    }
    let r = client()
        .post(s.url("/jobs"))
        .header("content-type", "text/plain")
        .body(heat_plate().to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 415);
    assert_eq!(
        r.headers()["content-type"].to_str().unwrap(),
        "application/problem+json"
    );
}

async fn post_json(s: &ChildServer, path: &str, body: &Value) -> (u16, Value) {
    let r = client()
        .post(s.url(path))
        .header("content-type", "application/json")
        .body(body.to_string())
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap_or(Value::Null))
}

/// Defects: `t_end = 1e12` with `snapshot_interval = 1e-12` wrote 3.6 MB/s until the disk was
/// full, `POST /cases/check` did not report the output size, and the particle limit counted
/// fluid particles only. Now the check reports particles (all), memory and output bytes, such a
/// case is refused before it runs naming `output`, and the limit counts the walls too.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn budgets_are_reported_and_checked_before_a_job_runs() {
    let dir = tempfile::tempdir().unwrap();
    let s = ChildServer::spawn(dir.path(), &[("TAIT_MAX_JOB_BYTES", "100000000")]);
    let mut flood = heat_plate();
    flood["run"] = serde_json::json!({ "stop": "time", "t_end": 1e12 });
    flood["output"] = serde_json::json!({ "snapshot_interval": 1e-12, "vtk": true });
    let (st, v) = post_json(&s, "/cases/check", &flood).await;
    assert_eq!(st, 200, "{v}");
    assert!(
        v["estimated_output_bytes"].as_u64().unwrap() > 100_000_000,
        "{v}"
    );
    assert_eq!(v["limits"]["within"], false);
    assert_eq!(v["particles_total"], 400 + 276);
    assert!(v["estimated_memory_bytes"].as_u64().unwrap() > 0);
    let (st, v) = post_json(&s, "/jobs", &flood).await;
    assert_eq!(st, 422, "{v}");
    assert_eq!(v["type"], "urn:tait:problem:over-budget");
    assert_eq!(v["errors"][0]["path"], "output");
    // The shipped plate is well within it.
    let (st, v) = post_json(&s, "/cases/check", &heat_plate()).await;
    assert_eq!(st, 200);
    assert_eq!(v["limits"]["within"], true);
    drop(s);

    // 400 inner particles pass a limit of 450; with the 276 ghosts the case does not.
    let s = ChildServer::spawn(dir.path(), &[("TAIT_MAX_PARTICLES", "450")]);
    let (st, v) = post_json(&s, "/jobs", &heat_plate()).await;
    assert_eq!(st, 422, "{v}");
    assert_eq!(v["type"], "urn:tait:problem:too-many-particles");
    assert!(
        v["detail"].as_str().unwrap().contains("276 boundary"),
        "{v}"
    );
}

/// Defect: a heat plate stopped at `t_end = 1e-4` s printed `completed`, then never finished
/// scoring (the transient series needed ~1/t terms). Now it is scored and ends `successful`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plate_stopped_at_a_tiny_time_is_scored_and_succeeds() {
    let dir = tempfile::tempdir().unwrap();
    let s = ChildServer::spawn(dir.path(), &[]);
    let mut c = heat_plate();
    c["run"] = serde_json::json!({ "stop": "time", "t_end": 1e-4 });
    let id = submit(&s, &c).await;
    // The run is a handful of steps; scoring is bounded (≤ 600 terms per point).
    wait_for(&s, &id, Duration::from_secs(30), |v| {
        v["status"] == "successful"
    })
    .await;
    let summary = get_json(&s, &format!("/jobs/{id}/results/summary.json")).await;
    assert!(summary["errors"]["rms_T"].as_f64().unwrap().is_finite());
}

/// Defect: a `.pvd` temp file left by a killed writer stayed for good. Now temp files of dead
/// processes are removed when the server starts (finished files are kept).
#[test]
fn stale_temp_files_are_removed_at_start() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir
        .path()
        .join("jobs")
        .join(uuid::Uuid::new_v4().to_string());
    std::fs::create_dir_all(job.join("snapshots")).unwrap();
    let stale = [
        job.join(".heat_plate.pvd.tmp-999999-0"),
        job.join("snapshots")
            .join(".heat_plate_00001.vtu.tmp-999998-3"),
    ];
    for f in &stale {
        std::fs::write(f, b"half").unwrap();
    }
    std::fs::write(job.join("final.json"), b"{}").unwrap();
    let _s = ChildServer::spawn(dir.path(), &[]);
    for f in &stale {
        assert!(!f.exists(), "{} is still there", f.display());
    }
    assert!(job.join("final.json").exists());
}
