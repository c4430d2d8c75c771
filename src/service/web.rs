//! The browser front end (`web/`), embedded in the binary and served at `/app/{file}`, with the
//! page shell at `/` for browsers (`Accept` preferring `text/html`). Static files need no API
//! token (the page must load to ask for one); see [`super::auth::authenticate`].

use super::problem::{Kind as P, Problem};
use axum::extract::Path;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use std::sync::OnceLock;

/// Every file of `web/` (flat), plus the case schema the client-side Check validates against.
/// `tests/web_files.rs`-style check: [`tests::the_list_is_every_file_of_web`].
pub const FILES: &[(&str, &str)] = &[
    ("README.md", include_str!("../../web/README.md")),
    ("api.js", include_str!("../../web/api.js")),
    ("app.js", include_str!("../../web/app.js")),
    ("index.html", include_str!("../../web/index.html")),
    ("joblist.js", include_str!("../../web/joblist.js")),
    ("jobpage.js", include_str!("../../web/jobpage.js")),
    ("particles.js", include_str!("../../web/particles.js")),
    ("plots.js", include_str!("../../web/plots.js")),
    ("schema.js", include_str!("../../web/schema.js")),
    ("snapshot.js", include_str!("../../web/snapshot.js")),
    ("stream.js", include_str!("../../web/stream.js")),
    ("style.css", include_str!("../../web/style.css")),
    ("submit.js", include_str!("../../web/submit.js")),
    ("util.js", include_str!("../../web/util.js")),
];

/// Served at `/app/case.schema.json` (not a file of `web/`).
pub const CASE_SCHEMA: (&str, &str) = (
    "case.schema.json",
    include_str!("../../api/case.schema.json"),
);

/// The page's Content-Security-Policy: scripts and everything else from this origin only (the
/// app has no inline script), the stream over `ws:`/`wss:`; styles from this origin and the
/// `style` attributes the app's DOM builder sets on a few elements (`'unsafe-inline'` for
/// styles only: without it the browser drops them and the narrow layout overflows).
pub const CSP: &str = "default-src 'self'; style-src 'self' 'unsafe-inline'; connect-src 'self' ws: wss:; img-src 'self' data: blob:; \
                       object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'";

/// The content type of a served file, by extension.
pub fn content_type(name: &str) -> &'static str {
    match name.rsplit_once('.').map(|(_, e)| e) {
        Some("js") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("html") => "text/html; charset=utf-8",
        Some("json") => "application/json",
        Some("md") => "text/markdown; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// (name, text, strong ETag) of every served file; the ETag is the SHA-256 of the content.
fn table() -> &'static [(&'static str, &'static str, String)] {
    static T: OnceLock<Vec<(&'static str, &'static str, String)>> = OnceLock::new();
    T.get_or_init(|| {
        FILES
            .iter()
            .chain(std::iter::once(&CASE_SCHEMA))
            .map(|&(n, t)| {
                let d = crate::run::provenance::sha256_hex(t.as_bytes());
                (n, t, format!("\"{}\"", &d[..32]))
            })
            .collect()
    })
}

/// Whether the request's `If-None-Match` names `etag` (or `*`).
fn not_modified(headers: &HeaderMap, etag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|t| t.trim().trim_start_matches("W/"))
        .any(|t| t == etag || t == "*")
}

/// The response for one embedded file: 200 with the body, or 304 when the client has it.
fn serve(name: &str, headers: &HeaderMap) -> Option<Response> {
    let (n, text, etag) = table().iter().find(|(n, _, _)| *n == name)?;
    let mut h = HeaderMap::new();
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    if let Ok(v) = HeaderValue::from_str(etag) {
        h.insert(header::ETAG, v);
    }
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    if n.ends_with(".html") {
        h.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(CSP),
        );
    }
    if not_modified(headers, etag) {
        return Some((StatusCode::NOT_MODIFIED, h).into_response());
    }
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(content_type(n)),
    );
    Some((StatusCode::OK, h, *text).into_response())
}

/// `GET /app/{file}`: a file of the web front end.
#[utoipa::path(get, path = "/app/{file}", tag = "service",
    params(("file" = String, Path, description = "A file of the web front end (`index.html`, `app.js`, …) or `case.schema.json`")),
    responses(
        (status = 200, description = "The file (`Cache-Control: no-cache`, `ETag`); no API token needed"),
        (status = 304, description = "Not modified (`If-None-Match`)"),
        (status = 404, description = "No such file", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn app_file(Path(file): Path<String>, headers: HeaderMap) -> Response {
    serve(&file, &headers).unwrap_or_else(|| {
        Problem::new(P::NotFound, format!("the web app has no file {file:?}"))
            .with_instance(format!("/app/{file}"))
            .into_response()
    })
}

/// The quality (0–1) the `Accept` header gives `media` (exact or `type/*` or `*/*` matches), and
/// the position of the matching entry; `None` when nothing matches.
fn quality(accept: &str, media: &str) -> Option<(f64, usize)> {
    let (ty, _) = media.split_once('/')?;
    let mut best: Option<(f64, usize, u8)> = None;
    for (i, entry) in accept.split(',').enumerate() {
        let mut parts = entry.split(';');
        let range = parts.next().unwrap_or("").trim().to_ascii_lowercase();
        let specificity = if range == media {
            2
        } else if range == format!("{ty}/*") {
            1
        } else if range == "*/*" {
            0
        } else {
            continue;
        };
        let q = parts
            .filter_map(|p| p.trim().strip_prefix("q=").map(str::to_owned))
            .find_map(|q| q.trim().parse::<f64>().ok())
            .unwrap_or(1.0);
        if best.is_none_or(|(_, _, s)| specificity > s) {
            best = Some((q, i, specificity));
        }
    }
    best.map(|(q, i, _)| (q, i))
}

/// Whether a request with these headers prefers the HTML page to the JSON landing page:
/// `text/html` ranks above `application/json` (by quality, then by order). No `Accept`, `*/*`
/// or `application/json` keep JSON.
pub fn prefers_html(headers: &HeaderMap) -> bool {
    let Some(accept) = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()) else {
        return false;
    };
    let Some((qh, ih)) = quality(accept, "text/html").filter(|(q, _)| *q > 0.0) else {
        return false;
    };
    // An explicit text/html beats a */* fallback for JSON at the same quality.
    let explicit_html = accept
        .split(',')
        .any(|e| e.split(';').next().unwrap_or("").trim() == "text/html");
    if !explicit_html {
        return false;
    }
    match quality(accept, "application/json") {
        None => true,
        Some((qj, ij)) => qh > qj || (qh == qj && ih < ij),
    }
}

/// The page shell for `GET /` when the client prefers HTML.
pub fn index(headers: &HeaderMap) -> Response {
    serve("index.html", headers).unwrap_or_else(|| StatusCode::NOT_FOUND.into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_list_is_every_file_of_web() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("web");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .expect("web/ exists")
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        on_disk.sort();
        let listed: Vec<String> = FILES.iter().map(|(n, _)| (*n).to_owned()).collect();
        assert_eq!(
            listed, on_disk,
            "src/service/web.rs FILES must list every file of web/"
        );
        for (n, t) in FILES {
            let disk = std::fs::read_to_string(dir.join(n)).expect("readable");
            assert_eq!(&disk, t, "{n} is embedded as it is on disk");
        }
    }

    #[test]
    fn browsers_get_html_and_api_clients_json() {
        let h = |a: &str| {
            let mut m = HeaderMap::new();
            m.insert(header::ACCEPT, HeaderValue::from_str(a).expect("ascii"));
            prefers_html(&m)
        };
        assert!(h(
            "text/html,application/xhtml+xml,application/xml;q=0.9,*/*;q=0.8"
        ));
        assert!(h("text/html"));
        assert!(!h("application/json"));
        assert!(!h("*/*"));
        assert!(!h("application/json, text/html"));
        assert!(h("application/json;q=0.5, text/html"));
        assert!(!h("text/html;q=0"));
        assert!(!prefers_html(&HeaderMap::new()));
    }

    #[test]
    fn the_page_has_no_inline_script_or_style() {
        let (_, html) = FILES
            .iter()
            .find(|(n, _)| *n == "index.html")
            .expect("index.html");
        assert!(
            !html.contains("<style"),
            "inline <style> is blocked by the CSP"
        );
        assert!(
            !html.contains(" style="),
            "style attributes are blocked by the CSP"
        );
        for tag in html.split("<script").skip(1) {
            assert!(
                tag.split('>').next().is_some_and(|a| a.contains("src=")),
                "inline <script> is blocked by the CSP"
            );
        }
        for (n, t) in FILES.iter().filter(|(n, _)| n.ends_with(".js")) {
            assert!(!t.contains("eval("), "{n}: eval is blocked by the CSP");
        }
    }
}
