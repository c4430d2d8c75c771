//! The backstops behind "every unit of work is bounded": a run that ignores its cancel token
//! (what a wedged scoring series did) no longer holds its worker after a dismissal, nor the
//! server after a stop; and a snapshot is encoded once however many clients watch it.

mod common;

use common::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tait::cases::Case;
use tait::run::{RunError, RunOptions, Summary};
use tait::service::jobs::ABANDON_AFTER;
use tait::service::LocalExecutor;
use tait::sph::observer::{CancelToken, Observer};

/// Lets the stubborn runs of a test return (so the test's runtime does not wait on them).
static RELEASE: AtomicBool = AtomicBool::new(false);

/// A run that never looks at its cancel token.
fn stubborn(
    _: &Case,
    _: &RunOptions,
    _: &mut dyn Observer,
    _: &CancelToken,
) -> Result<Summary, RunError> {
    let t0 = Instant::now();
    while !RELEASE.load(Ordering::SeqCst) && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    Err(RunError::Setup("released".into()))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_that_ignores_cancel_is_abandoned_its_worker_freed_and_the_stop_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(dir.path());
    cfg.max_concurrent_jobs = 1;
    cfg.shutdown_grace = Duration::from_secs(1);
    let s = TestServer::start_with(cfg, Arc::new(LocalExecutor::with_run_fn(stubborn))).await;
    let a = s.submit(&heat_plate()).await;
    s.wait_status(&a, "running", Duration::from_secs(10)).await;
    let t0 = Instant::now();
    let r = s
        .http
        .delete(s.url(&format!("/jobs/{a}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let v = s
        .wait_for(&a, ABANDON_AFTER + Duration::from_secs(5), |v| {
            v["finished"].is_string()
        })
        .await;
    assert_eq!(v["status"], "dismissed");
    assert!(t0.elapsed() >= ABANDON_AFTER, "abandoned before the grace");
    // The only worker is free: the next job starts (and is just as stubborn).
    let b = s.submit(&heat_plate()).await;
    s.wait_status(&b, "running", Duration::from_secs(10)).await;
    // A graceful stop does not wait for it beyond the grace (1 s) plus the drain (2 s).
    let t0 = Instant::now();
    s.shutdown().await;
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "stop took {:?}",
        t0.elapsed()
    );
    RELEASE.store(true, Ordering::SeqCst);
    // The job that would not stop is queued again for the next start.
    let store = tait::service::store::Store::open(&dir.path().join("tait.sqlite")).unwrap();
    let rec = store.get(b.parse().unwrap()).unwrap().unwrap();
    assert_eq!(rec.status.as_str(), "accepted");
}

#[test]
fn a_snapshot_is_encoded_once_for_any_number_of_clients_with_the_same_settings() {
    use tait::service::hub::SnapFrame;
    use tait::sph::snapshot::{Field, ParticleKind, Snapshot};
    let snap = Snapshot {
        step: 1,
        time: 0.5,
        x: vec![0.0, 1.0],
        y: vec![0.0, 1.0],
        z: Vec::new(),
        kind: vec![ParticleKind::Fluid; 2],
        fields: vec![Field::new("T", "degC", vec![1.0, 2.0])],
    };
    let frame = SnapFrame::new(7, Arc::new(snap), 2);
    let mut encoded = 0;
    for _ in 0..1000 {
        frame.encoded("settings-a".into(), || {
            encoded += 1;
            axum::extract::ws::Message::Text("a".into())
        });
    }
    assert_eq!(encoded, 1);
    frame.encoded("settings-b".into(), || {
        encoded += 1;
        axum::extract::ws::Message::Text("b".into())
    });
    assert_eq!((encoded, frame.encodings()), (2, 2));
}
