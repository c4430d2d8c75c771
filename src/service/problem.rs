//! Every error is an RFC 9457 `application/problem+json` document with a stable `type`.
//!
//! The types OGC API – Processes defines (`no-such-process`, `no-such-job`, `result-not-ready`)
//! use OGC's URIs;
//! the others are `urn:tait:problem:{slug}`. Clients should match on `type`, never on `title` or
//! `detail`.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

/// The OGC exception URI prefix (OGC API – Processes – Part 1, §7.x "exceptions").
pub const OGC_EXCEPTIONS: &str = "http://www.opengis.net/def/exceptions/ogcapi-processes-1/1.0/";

/// One invalid field of a case.
#[derive(Debug, Clone, Serialize, ToSchema, PartialEq)]
pub struct FieldProblem {
    /// JSON path of the field, e.g. `physics.heat.material.conductivity`.
    pub path: String,
    /// What is wrong with it, with the offending value.
    pub message: String,
}

/// An RFC 9457 problem document.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Problem {
    /// Stable identifier of the kind of problem.
    #[serde(rename = "type")]
    pub kind: String,
    /// Short, human-readable summary of the kind.
    pub title: String,
    /// HTTP status code.
    pub status: u16,
    /// What happened this time.
    pub detail: String,
    /// The request path the problem is about.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    /// Invalid fields (`invalid-case`, `too-many-particles`, `invalid-execute-request`,
    /// `invalid-parameter`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<FieldProblem>,
    /// Seconds to wait before retrying (also sent as `Retry-After`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub retry_after: Option<u64>,
    /// Sent as the `WWW-Authenticate` header of a 401 (not part of the body).
    #[serde(skip)]
    pub www_authenticate: Option<String>,
}

/// Stable problem kinds: (slug, HTTP status, title).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    MalformedJson,
    InvalidExecuteRequest,
    InvalidCase,
    TooManyParticles,
    CaseNotRunnable,
    NoSuchProcess,
    NoSuchJob,
    NoSuchCase,
    ResultNotReady,
    NoSuchResult,
    PayloadTooLarge,
    QueueFull,
    InvalidParameter,
    NotFound,
    MethodNotAllowed,
    Unauthorized,
    QuotaExceeded,
    UnsupportedMediaType,
    RequestTimeout,
    Busy,
    OverBudget,
    JobConflict,
    DiskFull,
    BadRequest,
    Internal,
}

impl Kind {
    pub const ALL: [Kind; 25] = [
        Kind::MalformedJson,
        Kind::InvalidExecuteRequest,
        Kind::InvalidCase,
        Kind::TooManyParticles,
        Kind::CaseNotRunnable,
        Kind::NoSuchProcess,
        Kind::NoSuchJob,
        Kind::NoSuchCase,
        Kind::ResultNotReady,
        Kind::NoSuchResult,
        Kind::PayloadTooLarge,
        Kind::QueueFull,
        Kind::InvalidParameter,
        Kind::NotFound,
        Kind::MethodNotAllowed,
        Kind::Unauthorized,
        Kind::QuotaExceeded,
        Kind::UnsupportedMediaType,
        Kind::RequestTimeout,
        Kind::Busy,
        Kind::OverBudget,
        Kind::JobConflict,
        Kind::DiskFull,
        Kind::BadRequest,
        Kind::Internal,
    ];

    pub fn slug(self) -> &'static str {
        match self {
            Kind::MalformedJson => "malformed-json",
            Kind::InvalidExecuteRequest => "invalid-execute-request",
            Kind::InvalidCase => "invalid-case",
            Kind::TooManyParticles => "too-many-particles",
            Kind::CaseNotRunnable => "case-not-runnable",
            Kind::NoSuchProcess => "no-such-process",
            Kind::NoSuchJob => "no-such-job",
            Kind::NoSuchCase => "no-such-case",
            Kind::ResultNotReady => "result-not-ready",
            Kind::NoSuchResult => "no-such-result",
            Kind::PayloadTooLarge => "payload-too-large",
            Kind::QueueFull => "queue-full",
            Kind::InvalidParameter => "invalid-parameter",
            Kind::NotFound => "not-found",
            Kind::MethodNotAllowed => "method-not-allowed",
            Kind::Unauthorized => "unauthorized",
            Kind::QuotaExceeded => "quota-exceeded",
            Kind::UnsupportedMediaType => "unsupported-media-type",
            Kind::RequestTimeout => "request-timeout",
            Kind::Busy => "busy",
            Kind::OverBudget => "over-budget",
            Kind::JobConflict => "job-conflict",
            Kind::DiskFull => "disk-full",
            Kind::BadRequest => "bad-request",
            Kind::Internal => "internal",
        }
    }

    pub fn status(self) -> StatusCode {
        match self {
            Kind::MalformedJson
            | Kind::InvalidParameter
            | Kind::BadRequest
            | Kind::InvalidExecuteRequest => StatusCode::BAD_REQUEST,
            Kind::Unauthorized => StatusCode::UNAUTHORIZED,
            Kind::QuotaExceeded => StatusCode::TOO_MANY_REQUESTS,
            Kind::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Kind::RequestTimeout => StatusCode::REQUEST_TIMEOUT,
            Kind::Busy => StatusCode::SERVICE_UNAVAILABLE,
            Kind::InvalidCase
            | Kind::TooManyParticles
            | Kind::CaseNotRunnable
            | Kind::OverBudget => StatusCode::UNPROCESSABLE_ENTITY,
            Kind::NoSuchProcess
            | Kind::NoSuchJob
            | Kind::NoSuchCase
            | Kind::ResultNotReady
            | Kind::NoSuchResult
            | Kind::NotFound => StatusCode::NOT_FOUND,
            Kind::PayloadTooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            Kind::QueueFull => StatusCode::SERVICE_UNAVAILABLE,
            Kind::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            Kind::JobConflict => StatusCode::CONFLICT,
            Kind::DiskFull => StatusCode::INSUFFICIENT_STORAGE,
            Kind::Internal => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    pub fn title(self) -> &'static str {
        match self {
            Kind::MalformedJson => "The body is not well-formed JSON",
            Kind::InvalidExecuteRequest => "The execute request does not fit the process",
            Kind::InvalidCase => "The case is invalid",
            Kind::TooManyParticles => "The case lays out more particles than this server allows",
            Kind::CaseNotRunnable => "The case cannot be set up",
            Kind::NoSuchProcess => "No such process",
            Kind::NoSuchJob => "No such job",
            Kind::NoSuchCase => "No such shipped case",
            Kind::ResultNotReady => "The job's results are not ready",
            Kind::NoSuchResult => "No such result file",
            Kind::PayloadTooLarge => "The request body is too large",
            Kind::QueueFull => "The job queue is full",
            Kind::InvalidParameter => "A query parameter is invalid",
            Kind::NotFound => "No such resource",
            Kind::MethodNotAllowed => "Method not allowed on this resource",
            Kind::Unauthorized => "An API token is needed",
            Kind::QuotaExceeded => "This token's job limit is reached",
            Kind::UnsupportedMediaType => "The body's media type is not accepted here",
            Kind::RequestTimeout => "The request took too long",
            Kind::Busy => "The server is busy",
            Kind::OverBudget => "The case would exceed this server's budget",
            Kind::JobConflict => "The job is not in a state that allows this",
            Kind::DiskFull => "The server's data disk is nearly full",
            Kind::BadRequest => "The request is malformed",
            Kind::Internal => "Internal server error",
        }
    }

    /// The stable `type` URI.
    pub fn uri(self) -> String {
        match self {
            Kind::NoSuchProcess | Kind::NoSuchJob | Kind::ResultNotReady => {
                format!("{OGC_EXCEPTIONS}{}", self.slug())
            }
            _ => format!("urn:tait:problem:{}", self.slug()),
        }
    }
}

impl Problem {
    pub fn new(kind: Kind, detail: impl Into<String>) -> Self {
        Self {
            kind: kind.uri(),
            title: kind.title().to_owned(),
            status: kind.status().as_u16(),
            detail: detail.into(),
            instance: None,
            errors: Vec::new(),
            retry_after: None,
            www_authenticate: None,
        }
    }

    pub fn with_errors(mut self, errors: Vec<FieldProblem>) -> Self {
        self.errors = errors;
        self
    }

    pub fn with_instance(mut self, path: impl Into<String>) -> Self {
        self.instance = Some(path.into());
        self
    }

    pub fn retry_after(mut self, seconds: u64) -> Self {
        self.retry_after = Some(seconds);
        self
    }

    pub fn internal(e: impl std::fmt::Display) -> Self {
        tracing::error!("internal error: {e}");
        Self::new(Kind::Internal, e.to_string())
    }
}

impl IntoResponse for Problem {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let body = serde_json::to_vec(&self).unwrap_or_default();
        let mut resp = (status, body).into_response();
        let h = resp.headers_mut();
        h.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if let Some(s) = self.retry_after {
            h.insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        if let Some(v) = self
            .www_authenticate
            .as_deref()
            .and_then(|v| HeaderValue::from_str(v).ok())
        {
            h.insert(header::WWW_AUTHENTICATE, v);
        }
        resp
    }
}

impl From<crate::cases::FieldError> for FieldProblem {
    fn from(e: crate::cases::FieldError) -> Self {
        Self {
            path: e.path,
            message: e.message,
        }
    }
}
