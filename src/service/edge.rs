//! Layers at the HTTP edge: every error as problem+json, the request timeout, CORS, the JSON
//! media-type check, and handing freed heap back to the OS after load.

use super::problem::{Kind as P, Problem};
use super::AppState;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::time::Duration;
use tokio::sync::watch;
use tower_http::cors::{AllowOrigin, CorsLayer};

/// Bytes of a non-problem error body kept as the problem's `detail`.
const DETAIL_BYTES: usize = 4096;

fn kind_for(status: StatusCode) -> P {
    match status.as_u16() {
        401 => P::Unauthorized,
        404 => P::NotFound,
        405 => P::MethodNotAllowed,
        408 => P::RequestTimeout,
        413 => P::PayloadTooLarge,
        415 => P::UnsupportedMediaType,
        429 => P::QuotaExceeded,
        503 => P::Busy,
        s if (400..500).contains(&s) => P::BadRequest,
        _ => P::Internal,
    }
}

/// Turns any error response that is not problem+json (axum's extractor rejections are
/// `text/plain`: a path with invalid UTF-8, a bad query string, a Range the file cannot satisfy)
/// into one with the same status and headers, its text as the `detail`.
pub async fn problem_everywhere(req: Request, next: Next) -> Response {
    let path = req.uri().path().to_owned();
    let resp = next.run(req).await;
    let status = resp.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return resp;
    }
    let is_problem = resp
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/problem+json"));
    if is_problem {
        return resp;
    }
    let (parts, body) = resp.into_parts();
    let bytes = axum::body::to_bytes(body, DETAIL_BYTES)
        .await
        .unwrap_or_default();
    let text = String::from_utf8_lossy(&bytes).trim().to_owned();
    let detail = if text.is_empty() {
        status
            .canonical_reason()
            .unwrap_or("request failed")
            .to_owned()
    } else {
        text
    };
    let mut p = Problem::new(kind_for(status), detail).with_instance(path);
    p.status = status.as_u16();
    let mut out = p.into_response();
    *out.status_mut() = status;
    for (k, v) in parts.headers.iter() {
        if k != header::CONTENT_TYPE && k != header::CONTENT_LENGTH {
            out.headers_mut().insert(k.clone(), v.clone());
        }
    }
    out
}

/// Answers `408` when a request (reading its body and running its handler) takes longer than
/// the configured timeout. A WebSocket upgrade and a file download finish their handler at
/// once; the stream and the body that follow are governed by the connection's idle timeout.
pub async fn request_timeout(State(st): State<AppState>, req: Request, next: Next) -> Response {
    let limit = st.config.request_timeout;
    match tokio::time::timeout(limit, next.run(req)).await {
        Ok(r) => r,
        Err(_) => Problem::new(
            P::RequestTimeout,
            format!(
                "the request did not complete within {} s",
                limit.as_secs_f64()
            ),
        )
        .into_response(),
    }
}

/// Requires a JSON body (`application/json` or any `+json` type).
pub fn require_json(headers: &HeaderMap) -> Result<(), Problem> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
    {
        return Ok(());
    }
    let got = if ct.is_empty() {
        "no Content-Type".to_owned()
    } else {
        format!("Content-Type {ct:?}")
    };
    Err(Problem::new(
        P::UnsupportedMediaType,
        format!("the body must be a JSON document sent as application/json, got {got}"),
    ))
}

/// CORS from the configured origins: none (no headers), `*`, or a list.
pub fn cors(origins: &[String]) -> CorsLayer {
    let origins: Vec<&str> = origins
        .iter()
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .collect();
    if origins.is_empty() {
        return CorsLayer::new();
    }
    let base = CorsLayer::new()
        .allow_methods([Method::GET, Method::POST, Method::DELETE])
        .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE])
        .expose_headers([header::LOCATION, header::RETRY_AFTER])
        .max_age(Duration::from_secs(600));
    if origins.contains(&"*") {
        return base.allow_origin(AllowOrigin::any());
    }
    let list: Vec<HeaderValue> = origins
        .iter()
        .filter_map(|o| HeaderValue::from_str(o).ok())
        .collect();
    base.allow_origin(list)
}

/// Every 10 s, returns freed heap pages to the OS (glibc keeps them otherwise: after a burst of
/// connections or checks the resident size would stay at its peak).
pub async fn trim_heap_periodically(mut stop: watch::Receiver<bool>) {
    loop {
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_secs(10)) => {}
            _ = super::listen::stopped(&mut stop) => return,
        }
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: malloc_trim takes no pointers; it only walks glibc's own arenas.
        unsafe {
            libc::malloc_trim(0);
        }
    }
}
