//! The WebSocket stream against a real server with a real client (tokio-tungstenite): message
//! order, residual history, snapshots (JSON and binary), resumption with `?since=`, `reset`,
//! and (ignored by default, a measurement) a stalled client not slowing the solver.

mod common;

use common::*;
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(s: &TestServer, path: &str) -> Ws {
    let (ws, _) = tokio_tungstenite::connect_async(s.ws_url(path))
        .await
        .expect("ws connect");
    ws
}

/// A received message: its JSON (the header, for binary frames) and, for binary frames, the
/// f32 arrays.
struct Msg {
    v: Value,
    arrays: Option<Vec<Vec<f32>>>,
}

fn decode(m: Message) -> Option<Msg> {
    match m {
        Message::Text(t) => Some(Msg {
            v: serde_json::from_str(t.as_str()).expect("JSON message"),
            arrays: None,
        }),
        Message::Binary(b) => {
            let h = u32::from_le_bytes(b[0..4].try_into().unwrap()) as usize;
            assert_eq!((4 + h) % 4, 0, "arrays are 4-byte aligned");
            let v: Value = serde_json::from_slice(&b[4..4 + h]).expect("binary header");
            let n = v["data"]["count"].as_u64().unwrap() as usize;
            let k = v["data"]["arrays"].as_array().unwrap().len();
            assert_eq!(b.len(), 4 + h + 4 * n * k, "frame length");
            let body = &b[4 + h..];
            let arrays = (0..k)
                .map(|a| {
                    (0..n)
                        .map(|i| {
                            let o = 4 * (a * n + i);
                            f32::from_le_bytes(body[o..o + 4].try_into().unwrap())
                        })
                        .collect()
                })
                .collect();
            Some(Msg {
                v,
                arrays: Some(arrays),
            })
        }
        _ => None,
    }
}

async fn next(ws: &mut Ws, timeout: Duration) -> Option<Msg> {
    loop {
        match tokio::time::timeout(timeout, ws.next())
            .await
            .expect("message in time")
        {
            None => return None,
            Some(Err(e)) => panic!("ws error: {e}"),
            Some(Ok(m)) => {
                if matches!(m, Message::Close(_)) {
                    return None;
                }
                if let Some(d) = decode(m) {
                    return Some(d);
                }
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn heat_plate_streams_to_end_and_its_results_match_a_local_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let id = s.submit(&heat_plate()).await;
    let mut ws = connect(&s, &format!("/jobs/{id}/stream")).await;
    let mut seqs = Vec::new();
    let mut residuals = Vec::new();
    let mut snapshots = 0;
    let mut kinds = Vec::new();
    let mut end = None;
    while let Some(m) = next(&mut ws, Duration::from_secs(30)).await {
        let v = m.v;
        assert_eq!(v["job"], id.as_str());
        seqs.push(v["seq"].as_u64().unwrap());
        let kind = v["type"].as_str().unwrap().to_owned();
        match kind.as_str() {
            "residuals" => {
                let cols = v["data"]["columns"].as_array().unwrap();
                assert_eq!(cols[0], "step");
                for r in v["data"]["rows"].as_array().unwrap() {
                    residuals.push(r[3].as_f64().unwrap());
                }
            }
            "snapshot" => {
                snapshots += 1;
                let n = v["data"]["count"].as_u64().unwrap() as usize;
                assert_eq!(v["data"]["x"].as_array().unwrap().len(), n);
                assert_eq!(v["data"]["fields"]["T"].as_array().unwrap().len(), n);
                assert_eq!(v["data"]["units"]["T"], "degC");
                // 2D messages are as before issue #14: no z.
                assert!(v["data"].get("z").is_none() && v["data"]["units"].get("z").is_none());
            }
            "end" => end = Some(v.clone()),
            _ => {}
        }
        kinds.push(kind);
    }
    assert_eq!(kinds[0], "status", "{kinds:?}");
    assert!(
        seqs.windows(2).all(|w| w[0] < w[1]),
        "seq strictly increasing: {seqs:?}"
    );
    assert!(residuals.len() >= 2, "residual history present");
    assert!(
        residuals.last().unwrap() < &(residuals[0] * 1e-3),
        "residuals fall: {residuals:?}"
    );
    assert!(snapshots >= 1);
    let end = end.expect("end message");
    assert_eq!(kinds.last().unwrap(), "end");
    assert_eq!(end["data"]["status"], "successful");

    let info = s.get_json(&format!("/jobs/{id}")).await;
    assert_eq!(info["status"], "successful");

    // Downloads, scored the way the CLI run scores itself.
    let fin = s
        .get(&format!("/jobs/{id}/results/final.json"))
        .await
        .bytes()
        .await
        .unwrap();
    let pvd = s.get(&format!("/jobs/{id}/results/heat_plate.pvd")).await;
    assert_eq!(pvd.status(), 200);
    assert!(pvd.text().await.unwrap().contains("<Collection"));
    let got = dir.path().join("downloaded_final.json");
    std::fs::write(&got, &fin).unwrap();
    let snap = tait::io::json::read_final_json(&got).unwrap();
    let case = tait::cases::parse_case(&heat_plate().to_string()).unwrap();
    let tait::cases::model::Physics::Heat(spec) = &case.physics else {
        panic!()
    };
    let dx = tait::cases::build::spacing(&case);
    let errors = tait::cases::reference::heat_plate::score(&case, spec, &snap, true, dx);
    let local_dir = tempfile::tempdir().unwrap();
    let local = tait::run::run_case(
        &case,
        &tait::run::RunOptions::new(local_dir.path()),
        &mut tait::sph::observer::NoObserver,
        &tait::sph::observer::CancelToken::new(),
    )
    .unwrap();
    let rms = errors["rms_T"];
    assert!(rms <= 0.05, "RMS error {rms} °C");
    assert!(
        (rms - local.errors["rms_T"]).abs() <= 1e-9 * rms.max(1e-12),
        "{rms} vs {}",
        local.errors["rms_T"]
    );
}

/// A 3D job's JSON snapshots carry `z` (one per point, `units.z` m) beside x and y, and the last
/// one's positions are the final state's (`final.json`, as f32: the stream's precision).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_3d_job_streams_z_in_its_json_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let mut cube: Value =
        serde_json::from_str(tait::cases::shipped::shipped("heat_cube").unwrap()).unwrap();
    cube["resolution"]["nx"] = 6.into();
    let id = s.submit(&cube).await;
    let mut ws = connect(&s, &format!("/jobs/{id}/stream")).await;
    let mut last = None;
    while let Some(m) = next(&mut ws, Duration::from_secs(30)).await {
        if m.v["type"] == "snapshot" {
            let d = &m.v["data"];
            let n = d["count"].as_u64().unwrap() as usize;
            for axis in ["x", "y", "z"] {
                assert_eq!(d[axis].as_array().map(Vec::len), Some(n), "{axis}");
                assert_eq!(d["units"][axis], "m");
            }
            last = Some(d.clone());
        }
    }
    let last = last.expect("a snapshot");
    let info = s.get_json(&format!("/jobs/{id}")).await;
    assert_eq!(info["status"], "successful");
    let fin = s
        .get(&format!("/jobs/{id}/results/final.json"))
        .await
        .bytes()
        .await
        .unwrap();
    let got = dir.path().join("final.json");
    std::fs::write(&got, &fin).unwrap();
    let snap = tait::io::json::read_final_json(&got).unwrap();
    assert_eq!(last["count"].as_u64().unwrap() as usize, snap.len());
    for (axis, want) in [("x", &snap.x), ("y", &snap.y), ("z", &snap.z)] {
        let got: Vec<f32> = last[axis]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let want: Vec<f32> = want.iter().map(|&v| v as f32).collect();
        assert_eq!(got, want, "{axis} of the last snapshot vs final.json");
    }
    // Not a plane: the cube's inner particles span its depth.
    let zs = &snap.z;
    let (lo, hi) = zs
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &z| (a.min(z), b.max(z)));
    assert!(hi - lo > 0.5, "z spans {lo}..{hi}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn live_stream_has_binary_snapshots_subscriptions_resumption_and_reset() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let id = s.submit(&long_case()).await;
    let mut ws = connect(
        &s,
        &format!("/jobs/{id}/stream?format=binary&max_points=100&fields=T"),
    )
    .await;
    let mut last = 0;
    let mut progress = 0;
    let mut binary = None;
    let t0 = Instant::now();
    while progress < 3 || binary.is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no live progress and snapshot"
        );
        let m = next(&mut ws, Duration::from_secs(10))
            .await
            .expect("open stream");
        let seq = m.v["seq"].as_u64().unwrap();
        assert!(seq > last);
        last = seq;
        match m.v["type"].as_str().unwrap() {
            "progress" => {
                progress += 1;
                assert!(m.v["data"]["metrics"]["step"].as_u64().is_some());
            }
            "snapshot" => {
                let arrays = m.arrays.expect("binary frame");
                let d = &m.v["data"];
                assert!(d["count"].as_u64().unwrap() <= 100);
                assert!(
                    d["total"].as_u64().unwrap() >= 6400,
                    "all particles, ghosts included"
                );
                let names: Vec<&str> = d["arrays"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|a| a["name"].as_str().unwrap())
                    .collect();
                assert_eq!(names, ["x", "y", "T", "kind"]);
                assert!(
                    arrays[0].iter().all(|x| (-0.5..=1.5).contains(x)),
                    "x of plate and ghost particles"
                );
                binary = Some(d.clone());
            }
            _ => {}
        }
    }
    // Switch to JSON with a smaller budget: the latest snapshot comes right back. The message
    // is padded to 20 KiB of JSON whitespace, five times the server's 4 KiB WebSocket read
    // buffer (`ws::stream`): a client message longer than the buffer still arrives whole.
    let subscribe = json!({"type": "subscribe", "format": "json", "max_points": 50}).to_string();
    ws.send(Message::text(format!(
        "{}{subscribe}",
        " ".repeat(20 << 10)
    )))
    .await
    .unwrap();
    // Frames the server had already sent before it read the subscribe message may still be
    // binary; the first JSON snapshot must follow within a few frames and honour the new budget.
    let mut in_flight = 0;
    loop {
        let m = next(&mut ws, Duration::from_secs(10)).await.unwrap();
        let seq = m.v["seq"].as_u64().unwrap();
        assert!(seq > last);
        last = seq;
        if m.v["type"] == "snapshot" {
            if m.arrays.is_some() {
                in_flight += 1;
                assert!(
                    in_flight <= 3,
                    "still binary snapshots after subscribing to JSON"
                );
                continue;
            }
            assert!(m.v["data"]["count"].as_u64().unwrap() <= 50);
            break;
        }
    }
    drop(ws);

    // Resume: nothing before `since`, no reset.
    let mut ws = connect(&s, &format!("/jobs/{id}/stream?since={last}")).await;
    let m = next(&mut ws, Duration::from_secs(10)).await.unwrap();
    assert_ne!(m.v["type"], "reset");
    assert!(m.v["seq"].as_u64().unwrap() > last);
    drop(ws);

    // A sequence number the buffer does not hold: reset, then the current state.
    let mut ws = connect(&s, &format!("/jobs/{id}/stream?since=999999999")).await;
    let m = next(&mut ws, Duration::from_secs(10)).await.unwrap();
    assert_eq!(m.v["type"], "reset");
    let m = next(&mut ws, Duration::from_secs(10)).await.unwrap();
    assert_eq!(m.v["type"], "status");
    assert_eq!(m.v["data"]["status"], "running");

    // Dismissing ends the stream with status and end.
    s.http
        .delete(s.url(&format!("/jobs/{id}")))
        .send()
        .await
        .unwrap();
    let mut saw_dismissed = false;
    let mut ended = false;
    while let Some(m) = next(&mut ws, Duration::from_secs(10)).await {
        if m.v["type"] == "status" && m.v["data"]["status"] == "dismissed" {
            saw_dismissed = true;
        }
        if m.v["type"] == "end" {
            ended = true;
            assert_eq!(m.v["data"]["status"], "dismissed");
        }
    }
    assert!(saw_dismissed && ended);

    // An ended job still answers: status, history, end.
    let mut ws = connect(&s, &format!("/jobs/{id}/stream")).await;
    let mut kinds = Vec::new();
    while let Some(m) = next(&mut ws, Duration::from_secs(10)).await {
        kinds.push(m.v["type"].as_str().unwrap().to_owned());
    }
    assert_eq!(kinds.first().map(String::as_str), Some("status"));
    assert_eq!(kinds.last().map(String::as_str), Some("end"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stream_of_an_unknown_job_is_a_404_problem() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let r = s
        .get("/jobs/00000000-0000-0000-0000-000000000000/stream")
        .await;
    assert_eq!(r.status(), 404);
    let v: Value = r.json().await.unwrap();
    assert!(v["type"].as_str().unwrap().ends_with("no-such-job"));
    let err = tokio_tungstenite::connect_async(s.ws_url("/jobs/nope/stream")).await;
    assert!(err.is_err());
}

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|n| n.parse().ok()))
        })
        .unwrap_or(0)
}

async fn timed_run(s: &TestServer, stalled: usize) -> (f64, u64) {
    let mut case = budget_case(30_000);
    case["output"]["snapshot_every"] = 20.into();
    case["output"]["residual_every"] = 1.into();
    let id = s.submit(&case).await;
    // Stalled clients: connected, never reading; binary full-size snapshots to fill buffers fast.
    let mut idle = Vec::new();
    for _ in 0..stalled {
        idle.push(connect(s, &format!("/jobs/{id}/stream?max_points=100000")).await);
    }
    let rss0 = rss_kib();
    let mut peak = rss0;
    let t0 = Instant::now();
    loop {
        let v = s.get_json(&format!("/jobs/{id}")).await;
        peak = peak.max(rss_kib());
        if v["status"] == "successful" {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(600));
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let summary = s
        .get_json(&format!("/jobs/{id}/results/summary.json"))
        .await;
    drop(idle);
    (
        summary["wall_seconds"].as_f64().unwrap(),
        peak.saturating_sub(rss0),
    )
}

/// Measurement, not a unit test: `cargo test --release --test ws_stream -- --ignored --nocapture`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore]
async fn stalled_clients_do_not_slow_the_solver_by_more_than_5_percent() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.max_concurrent_jobs = 1;
    let s = TestServer::start(cfg).await;
    // Warm-up, then alternate to spread machine noise over both.
    timed_run(&s, 0).await;
    let (mut base, mut stalled, mut grow) = (Vec::new(), Vec::new(), 0);
    for _ in 0..3 {
        base.push(timed_run(&s, 0).await.0);
        let (t, g) = timed_run(&s, 4).await;
        stalled.push(t);
        grow = grow.max(g);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v[v.len() / 2]
    };
    let (b, st) = (med(&mut base), med(&mut stalled));
    println!("job wall time: {b:.3} s alone, {st:.3} s with 4 stalled clients ({:+.1} %); RSS growth during a run ≤ {} MiB", 100.0 * (st / b - 1.0), grow / 1024);
    assert!(
        st <= b * 1.05,
        "stalled clients slowed the job: {b:.3} s → {st:.3} s"
    );
    assert!(grow < 256 * 1024, "memory grew by {grow} KiB");
}

/// Follows a job's binary stream from the start to `end`: the last snapshot's `kind` counts
/// (fluid, boundary), the last `score` before `end`, the `end` message.
async fn follow_scores(s: &TestServer, id: &str) -> ((usize, usize), Option<Value>, Value) {
    let mut ws = connect(
        s,
        &format!("/jobs/{id}/stream?format=binary&max_points=100000"),
    )
    .await;
    let mut kinds = None;
    let mut score = None;
    let mut end = None;
    while let Some(m) = next(&mut ws, Duration::from_secs(60)).await {
        match m.v["type"].as_str().unwrap() {
            "snapshot" => {
                let d = &m.v["data"];
                let names: Vec<&str> = d["arrays"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|a| a["name"].as_str().unwrap())
                    .collect();
                assert_eq!(names.last(), Some(&"kind"), "kind comes after the fields");
                assert_eq!(
                    d["count"], d["total"],
                    "the snapshot is under max_points: no decimation"
                );
                let k = m.arrays.unwrap().pop().unwrap();
                assert!(k.iter().all(|&c| c == 0.0 || c == 1.0), "kind is 0 or 1");
                let fluid = k.iter().filter(|&&c| c == 0.0).count();
                kinds = Some((fluid, k.len() - fluid));
            }
            "score" => {
                assert!(end.is_none(), "no score after end");
                score = Some(m.v["data"].clone());
            }
            "end" => end = Some(m.v["data"].clone()),
            _ => {}
        }
    }
    (kinds.expect("a snapshot"), score, end.expect("end"))
}

/// The last score's errors are bit-equal to `summary.json`'s: the same scoring function on the
/// same final state (the observer scores the full f64 snapshot the runner hands it before
/// `on_end`, the summary scores the state the run returns), and both go through serde_json's
/// round-trip float formatting.
fn assert_score_equals_summary(score: &Value, summary: &Value) {
    let errors = summary["errors"].as_object().expect("summary errors");
    assert!(!errors.is_empty());
    assert_eq!(
        score["errors"]
            .as_object()
            .unwrap()
            .keys()
            .collect::<Vec<_>>(),
        errors.keys().collect::<Vec<_>>(),
        "the same error names"
    );
    for (k, v) in errors {
        assert_eq!(
            score["errors"][k].as_f64().unwrap().to_bits(),
            v.as_f64().unwrap().to_bits(),
            "{k}: score {} vs summary {v}",
            score["errors"][k]
        );
    }
    assert_eq!(score["step"], summary["steps"], "the final state is scored");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(debug_assertions, ignore)]
async fn cavity_streams_kind_and_a_live_score_whose_last_equals_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let mut c: Value =
        serde_json::from_str(tait::cases::shipped::shipped("lid_driven_cavity").unwrap()).unwrap();
    c["resolution"]["nx"] = 20.into();
    c["run"]["t_end"] = 1.0.into();
    c["output"] = json!({ "snapshot_interval": 0.1, "residual_every": 100, "vtk": false });
    let id = s.submit(&c).await;
    let ((fluid, boundary), score, end) = follow_scores(&s, &id).await;
    assert_eq!(end["status"], "successful", "{end}");
    let summary = &end["summary"];
    assert_eq!(
        fluid as u64,
        summary["particles"]["fluid"].as_u64().unwrap()
    );
    assert_eq!(
        boundary as u64,
        summary["particles"]["boundary"].as_u64().unwrap()
    );
    let score = score.expect("a score message before end");
    assert_score_equals_summary(&score, summary);
    let profiles = score["profiles"].as_array().unwrap();
    let names: Vec<&str> = profiles
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["u_vs_y", "v_vs_x"]);
    for p in profiles {
        assert_eq!(p["reference"].as_array().unwrap().len(), 15, "Ghia's table");
        assert_eq!(p["sampled"].as_array().unwrap().len(), 15);
        assert!(p["reference_label"].as_str().unwrap().contains("Ghia"));
    }

    // A client connecting after the end gets the score after the snapshot, before `end`.
    let mut ws = connect(&s, &format!("/jobs/{id}/stream")).await;
    let mut order = Vec::new();
    while let Some(m) = next(&mut ws, Duration::from_secs(10)).await {
        let t = m.v["type"].as_str().unwrap().to_owned();
        if t == "score" {
            assert_score_equals_summary(&m.v["data"], summary);
        }
        order.push(t);
    }
    let pos = |t: &str| order.iter().position(|o| o == t).expect(t);
    assert!(
        pos("snapshot") < pos("score") && pos("score") < pos("end"),
        "{order:?}"
    );

    // The cost of one live score at this size (what the solver thread pays at most once a second).
    let job_dir = dir.path().join("jobs").join(&id);
    let state = tait::io::json::read_final_json(&job_dir.join("final.json")).unwrap();
    let case = tait::cases::parse_case(&c.to_string()).unwrap();
    let t0 = Instant::now();
    let runs = 20;
    for _ in 0..runs {
        assert!(tait::run::live::live_score(&case, &state).is_some());
    }
    eprintln!(
        "live_score: {:.3} ms per call on {} particles (cavity 20×20)",
        t0.elapsed().as_secs_f64() * 1e3 / runs as f64,
        state.len()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn heat_plate_streams_kind_and_a_score_equal_to_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let id = s.submit(&heat_plate()).await;
    let ((fluid, boundary), score, end) = follow_scores(&s, &id).await;
    assert_eq!(end["status"], "successful", "{end}");
    let summary = &end["summary"];
    assert_eq!(
        fluid as u64,
        summary["particles"]["fluid"].as_u64().unwrap()
    );
    assert_eq!(
        boundary as u64,
        summary["particles"]["boundary"].as_u64().unwrap()
    );
    let score = score.expect("a score message before end");
    assert_score_equals_summary(&score, summary);
    let p = &score["profiles"][0];
    assert_eq!(p["name"], "T_vs_d");
    let sampled = p["sampled"].as_array().unwrap();
    assert!(sampled.len() >= 10, "{p}");
    assert_eq!(p["reference"].as_array().unwrap().len(), sampled.len());
}

/// Every reference the issue names streams a live score whose last, on the final state,
/// equals the summary's figures bit for bit — the transient ones too (the maximum over the
/// output snapshots, which the stream's scorer records whether or not it scores them): the
/// channel flows' steady and transient L∞, Taylor–Green's decay, the dam break's front against
/// Martin & Moyce, the hydrostatic bottom pressure; each with its profile in its units.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(debug_assertions, ignore)]
async fn every_reference_streams_a_live_score_whose_last_equals_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    // (shipped case, nx, t_end, the profile the score must carry and its axis unit)
    let cases = [
        ("poiseuille", 8, 0.3, Some(("u_vs_y", "m"))),
        ("couette", 8, 0.3, Some(("u_vs_y", "m"))),
        ("taylor_green", 16, 0.3, None),
        ("dam_break", 50, 0.3, Some(("front_vs_T", "1"))),
        ("hydrostatic_tank", 10, 1.0, Some(("p_vs_y", "m"))),
    ];
    for (name, nx, t_end, profile) in cases {
        let mut c: Value =
            serde_json::from_str(tait::cases::shipped::shipped(name).unwrap()).unwrap();
        c["resolution"] = json!({ "nx": nx });
        c["run"]["t_end"] = t_end.into();
        c["output"]["vtk"] = false.into();
        let id = s.submit(&c).await;
        let (_, score, end) = follow_scores(&s, &id).await;
        assert_eq!(end["status"], "successful", "{name}: {end}");
        let score = score.unwrap_or_else(|| panic!("{name}: a score message before end"));
        assert_score_equals_summary(&score, &end["summary"]);
        if let Some((pname, unit)) = profile {
            let p = score["profiles"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["name"] == pname)
                .unwrap_or_else(|| panic!("{name}: no {pname} profile in {score}"));
            assert_eq!(p["axis_unit"], unit, "{name}");
            assert!(!p["sampled"].as_array().unwrap().is_empty(), "{name}");
            assert!(!p["reference_label"].as_str().unwrap().is_empty(), "{name}");
        }
    }
}

/// Between output times the stream still shows the particles move: a run with one output
/// snapshot at its start and one at its end sends live ones (about one a second) in between,
/// and its results hold only the output ones.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(debug_assertions, ignore)]
async fn particles_stream_between_output_times() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let mut c = long_case();
    c["run"]["max_steps"] = 40_000u64.into();
    c["output"] = json!({ "residual_every": 1000, "snapshot_every": 10_000_000u64, "vtk": true });
    let id = s.submit(&c).await;
    let mut ws = connect(&s, &format!("/jobs/{id}/stream")).await;
    let mut steps = Vec::new();
    let t0 = Instant::now();
    while let Some(m) = next(&mut ws, Duration::from_secs(60)).await {
        match m.v["type"].as_str().unwrap() {
            "snapshot" => steps.push(m.v["data"]["step"].as_u64().unwrap()),
            "end" => break,
            _ => {}
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let end = s
        .wait_status(&id, "successful", Duration::from_secs(10))
        .await;
    let last = end["metrics"]["step"].as_u64().unwrap();
    let between = steps.iter().filter(|&&st| st > 0 && st < last).count();
    // About one live snapshot a second: at least two over a run of several seconds (loose:
    // the pump may coalesce frames; it says the view moves at all), at most one a second.
    assert!(
        wall >= 3.0,
        "the run took {wall:.1} s: too short to show live frames"
    );
    assert!(
        between >= 2,
        "{between} snapshots between step 0 and {last} over {wall:.1} s: {steps:?}"
    );
    assert!(
        between as f64 <= wall + 2.0,
        "{between} live snapshots in {wall:.1} s"
    );
    let pvd =
        std::fs::read_to_string(dir.path().join("jobs").join(&id).join("long_plate.pvd")).unwrap();
    assert_eq!(
        pvd.matches("<DataSet").count(),
        2,
        "only the output snapshots are written: {pvd}"
    );
}

/// A run stopped on request (`POST /jobs/{id}/stop`) ends its stream with a `score` equal to
/// its summary's errors (scored from its files after it stopped, before `end`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(debug_assertions, ignore)]
async fn a_stopped_run_ends_with_a_score_equal_to_its_summary() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let mut c: Value =
        serde_json::from_str(tait::cases::shipped::shipped("lid_driven_cavity").unwrap()).unwrap();
    c["resolution"]["nx"] = 20.into();
    c["run"]["t_end"] = 100.0.into();
    c["output"] = json!({ "snapshot_interval": 0.5, "residual_every": 100, "vtk": false });
    let id = s.submit(&c).await;
    s.wait_for(&id, Duration::from_secs(60), |v| {
        v["metrics"]["step"].as_u64().unwrap_or(0) > 200
    })
    .await;
    let follower = {
        let (s2, id2) = (&s, id.clone());
        async move { follow_scores(s2, &id2).await }
    };
    let stop = async {
        tokio::time::sleep(Duration::from_millis(300)).await;
        let r = s.post(&format!("/jobs/{id}/stop"), "").await;
        assert_eq!(r.status(), 202);
    };
    let ((_, _), score, end) = {
        let (f, ()) = tokio::join!(follower, stop);
        (f.0, f.1, f.2)
    };
    assert_eq!(end["status"], "successful", "{end}");
    assert_eq!(end["summary"]["status"], "stopped");
    let score = score.expect("a score before end");
    assert_score_equals_summary(&score, &end["summary"]);
}
