//! The web app served from the binary: `/app/{file}` with content types, `no-cache` and ETags,
//! `/` as HTML for browsers and the unchanged JSON landing page for everyone else.

mod common;

use common::*;
use serde_json::Value;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_app_is_served_with_content_types_etags_and_a_csp() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    for (file, ty) in [
        ("app.js", "text/javascript; charset=utf-8"),
        ("snapshot.js", "text/javascript; charset=utf-8"),
        ("style.css", "text/css; charset=utf-8"),
        ("index.html", "text/html; charset=utf-8"),
        ("case.schema.json", "application/json"),
    ] {
        let r = s.get(&format!("/app/{file}")).await;
        assert_eq!(r.status(), 200, "{file}");
        assert_eq!(r.headers()["content-type"], ty, "{file}");
        assert_eq!(r.headers()["cache-control"], "no-cache");
        let etag = r.headers()["etag"].to_str().unwrap().to_owned();
        let body = r.bytes().await.unwrap();
        let disk = if file == "case.schema.json" {
            std::fs::read("api/case.schema.json").unwrap()
        } else {
            std::fs::read(format!("web/{file}")).unwrap()
        };
        assert_eq!(body.as_ref(), disk.as_slice(), "{file} as on disk");
        let r = s
            .http
            .get(s.url(&format!("/app/{file}")))
            .header("if-none-match", &etag)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 304, "{file} with its ETag");
        assert!(r.bytes().await.unwrap().is_empty());
        let r = s
            .http
            .get(s.url(&format!("/app/{file}")))
            .header("if-none-match", "\"other\"")
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
    }
    let r = s.get("/app/nope.js").await;
    assert_eq!(r.status(), 404);
    assert_eq!(
        r.json::<Value>().await.unwrap()["type"],
        "urn:tait:problem:not-found"
    );

    // `/`: HTML for a browser, with the CSP; JSON for the rest, exactly as before.
    let r = s
        .http
        .get(s.url("/"))
        .header(
            "accept",
            "text/html,application/xhtml+xml,application/xml;q=0.9,*/*;q=0.8",
        )
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "text/html; charset=utf-8");
    let csp = r.headers()["content-security-policy"]
        .to_str()
        .unwrap()
        .to_owned();
    assert!(csp.contains("default-src 'self'") && csp.contains("connect-src 'self' ws: wss:"));
    assert!(r.text().await.unwrap().contains("/app/app.js"));
    let plain = s.get_json("/").await;
    for accept in ["application/json", "*/*", "application/json, text/html"] {
        let r = s
            .http
            .get(s.url("/"))
            .header("accept", accept)
            .send()
            .await
            .unwrap();
        assert!(r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("application/json"));
        assert_eq!(r.json::<Value>().await.unwrap(), plain, "{accept}");
    }
    assert_eq!(plain["title"], "Tait");
    assert_eq!(plain["links"].as_array().unwrap().len(), 6);
}
