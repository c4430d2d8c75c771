//! CORS is off unless origins are configured; then a browser's preflight from a listed origin
//! is answered, and an unlisted origin gets no allow header.

mod common;

use common::*;

async fn preflight(s: &TestServer, origin: &str) -> reqwest::Response {
    s.http
        .request(reqwest::Method::OPTIONS, s.url("/jobs"))
        .header("origin", origin)
        .header("access-control-request-method", "POST")
        .header(
            "access-control-request-headers",
            "authorization, content-type",
        )
        .send()
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cors_answers_listed_origins_only_and_is_off_by_default() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let r = preflight(&s, "https://viewer.example").await;
    assert!(r.headers().get("access-control-allow-origin").is_none());
    s.shutdown().await;

    let mut cfg = config(dir.path());
    cfg.cors_origins = vec!["https://viewer.example".into()];
    let s = TestServer::start(cfg).await;
    let r = preflight(&s, "https://viewer.example").await;
    assert_eq!(
        r.headers()["access-control-allow-origin"],
        "https://viewer.example"
    );
    let allowed = r.headers()["access-control-allow-headers"]
        .to_str()
        .unwrap()
        .to_ascii_lowercase();
    assert!(allowed.contains("authorization"), "{allowed}");
    let r = preflight(&s, "https://elsewhere.example").await;
    assert!(r.headers().get("access-control-allow-origin").is_none());
    // A simple request from the listed origin carries the header too.
    let r = s
        .http
        .get(s.url("/cases"))
        .header("origin", "https://viewer.example")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(
        r.headers()["access-control-allow-origin"],
        "https://viewer.example"
    );
    s.shutdown().await;
}
