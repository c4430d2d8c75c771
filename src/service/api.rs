//! REST handlers (OGC API – Processes shaped; deviations in `api/README.md`).

use super::auth::Principal;
use super::model::{
    media_type, CaseEntry, CaseList, JobList, JobStatus, ResultFile, ResultList, StatusInfo,
};
use super::problem::{Kind as P, Problem};
use super::AppState;
use crate::cases::{parse_case, Case};
use axum::body::{Body, Bytes};
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Extension, Path, Query, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use serde_json::{json, Value};
use std::path::{Component, PathBuf};
use tower::ServiceExt;
use utoipa::IntoParams;
use uuid::Uuid;

/// The path of a job, parsed; anything that is not a UUID is simply no job.
pub fn job_id(s: &str) -> Result<Uuid, Problem> {
    Uuid::parse_str(s).map_err(|_| {
        Problem::new(P::NoSuchJob, format!("no job {s:?}")).with_instance(format!("/jobs/{s}"))
    })
}

fn no_such_job(id: Uuid) -> Problem {
    Problem::new(P::NoSuchJob, format!("no job {id}")).with_instance(format!("/jobs/{id}"))
}

/// A body that could not be read: too large (413) or broken (400).
pub(super) fn body_problem(r: BytesRejection) -> Problem {
    if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
        Problem::new(P::PayloadTooLarge, r.body_text())
    } else {
        Problem::new(P::MalformedJson, r.body_text())
    }
}

/// Parses and validates a submitted case, and checks it against this server's limits from
/// its numbers alone (no particle is laid out): particles, fluid and boundary, and the output
/// it may write. The output figure bounds unknown step counts by the case's `max_steps`, so a
/// case over the disk budget by that figure is checked again with the scene built (see
/// [`within_disk_budget`]) before it is refused.
pub fn parse_submitted(body: &[u8], max_particles: u64) -> Result<Case, Problem> {
    let text = std::str::from_utf8(body)
        .map_err(|e| Problem::new(P::MalformedJson, format!("the body is not UTF-8: {e}")))?;
    // Well-formed JSON first: a broken document is a 400 even where serde would have stopped
    // earlier at a type mismatch.
    if let Err(e) = serde_json::from_str::<serde::de::IgnoredAny>(text) {
        return Err(Problem::new(P::MalformedJson, format!("invalid JSON: {e}")));
    }
    // The text is well-formed JSON, so every error from here on is about the case (serde_json
    // calls some shape errors "syntax", e.g. a second key in an externally tagged enum).
    let case = parse_case(text).map_err(|e| {
        Problem::new(P::InvalidCase, e.to_string())
            .with_errors(e.field_errors().into_iter().map(Into::into).collect())
    })?;
    let est = crate::run::estimate(&case);
    if est.particles_total > max_particles {
        let message = format!(
            "lays out {} particles ({} fluid + {} boundary), more than this server's limit of {max_particles}",
            est.particles_total, est.particles.fluid, est.particles.boundary
        );
        return Err(
            Problem::new(P::TooManyParticles, format!("resolution: {message}")).with_errors(vec![
                super::problem::FieldProblem {
                    path: "resolution".to_owned(),
                    message,
                },
            ]),
        );
    }
    Ok(case)
}

fn mb(b: u64) -> String {
    format!("{:.1} MB", b as f64 / 1e6)
}

/// Refuses a case whose results would exceed the per-job disk budget: first by the cheap
/// estimate; if that is over, by the check's figure (the scene built, so the step count comes
/// from the real Δt), taking a check slot. The run enforces the budget too.
pub async fn within_disk_budget(st: &AppState, case: &Case) -> Result<(), Problem> {
    let limit = st.config.max_job_bytes;
    if crate::run::estimate(case).estimated_output_bytes <= limit {
        return Ok(());
    }
    let report = checked(st, case.clone()).await?;
    if report.estimated_output_bytes <= limit {
        return Ok(());
    }
    let message = format!(
        "would write about {} at its output settings, more than this server's per-job budget of {}; raise output.snapshot_interval or output.snapshot_every, or set output.vtk to false",
        mb(report.estimated_output_bytes),
        mb(limit)
    );
    Err(
        Problem::new(P::OverBudget, format!("output: {message}")).with_errors(vec![
            super::problem::FieldProblem {
                path: "output".to_owned(),
                message,
            },
        ]),
    )
}

/// Refuses new work with `507 disk-full` while the data disk has less than
/// `TAIT_MIN_FREE_BYTES` free (what `statvfs` reports available to this user).
pub fn disk_has_room(st: &AppState) -> Result<(), Problem> {
    let min = st.config.min_free_bytes;
    if min == 0 {
        return Ok(());
    }
    match free_bytes(&st.config.data_dir) {
        Some(free) if free < min => Err(Problem::new(
            P::DiskFull,
            format!(
                "the server's data disk has {} free, less than the {} it keeps free (TAIT_MIN_FREE_BYTES); no new jobs until results are downloaded and dismissed",
                mb(free),
                mb(min)
            ),
        )
        .retry_after(60)),
        _ => Ok(()),
    }
}

/// Bytes available to this user on the file system holding `path` (`None` if unknown).
fn free_bytes(path: &std::path::Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    let mut st = std::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: `c` is a NUL-terminated path and `st` a writable statvfs; statvfs only writes it.
    let rc = unsafe { libc::statvfs(c.as_ptr(), st.as_mut_ptr()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so it filled `st`.
    let st = unsafe { st.assume_init() };
    #[allow(clippy::unnecessary_cast)] // the field types differ between platforms
    Some((st.f_bavail as u64).saturating_mul(st.f_frsize as u64))
}

/// Runs [`crate::run::check`] in a check slot, off the async threads.
async fn checked(st: &AppState, case: Case) -> Result<crate::run::CheckReport, Problem> {
    // A check builds the scene (about a kilobyte per particle): only so many at once. The
    // permit moves into the blocking task, so a client that gives up frees it only when the
    // (bounded) build is over.
    let permit = st
        .checks
        .clone()
        .acquire_owned()
        .await
        .map_err(|_| Problem::new(P::Busy, "the server is shutting down"))?;
    tokio::task::spawn_blocking(move || {
        let _permit = permit;
        std::panic::catch_unwind(|| crate::run::check(&case))
            .map_err(|p| super::executor::panic_message(&*p))
    })
    .await
    .map_err(Problem::internal)?
    .map_err(|p| Problem::new(P::CaseNotRunnable, format!("the check panicked: {p}")))?
    .map_err(|e| Problem::new(P::CaseNotRunnable, e.to_string()))
}

/// Submit a case: the job is queued and runs as soon as a worker is free.
#[utoipa::path(post, path = "/jobs", tag = "jobs",
    request_body(content = Object, description = "A case (the schema of `cases/*.json`)", content_type = "application/json"),
    responses(
        (status = 201, description = "Queued", body = StatusInfo,
            headers(("Location" = String, description = "/jobs/{id}"))),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid case, too many particles, or over a budget (particles, memory, output bytes; `/cases/check` reports them)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Queue full (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 507, description = "The data disk is nearly full (`TAIT_MIN_FREE_BYTES`; see Retry-After)", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_job(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, Problem> {
    super::edge::require_json(&headers)?;
    let body = body.map_err(body_problem)?;
    let case = parse_submitted(&body, st.config.max_particles)?;
    disk_has_room(&st)?;
    within_disk_budget(&st, &case).await?;
    let info = st.mgr.submit(case, &who)?;
    Ok(created(info))
}

/// `201 Created` with the new job's status info and `Location: /jobs/{id}`.
pub fn created(info: StatusInfo) -> Response {
    let location = format!("/jobs/{}", info.job_id);
    let mut resp = (StatusCode::CREATED, Json(info)).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        resp.headers_mut().insert(header::LOCATION, v);
    }
    resp
}

/// Query of `GET /jobs` (OGC API – Processes job list, /req/job-list/*; parsed by
/// [`JobListQuery`](super::processes::JobListQuery), this struct documents it).
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)]
pub struct ListQuery {
    /// Jobs of these processes (repeated or comma-separated); every job here is `tait-sph`.
    #[serde(rename = "processID")]
    pub process_id: Option<String>,
    /// Jobs of these types (repeated or comma-separated); every job here is `process`.
    #[serde(rename = "type")]
    pub job_type: Option<String>,
    /// Statuses to keep (repeated or comma-separated: `accepted,running`); all if absent.
    pub status: Option<String>,
    /// `created` at an instant or within an interval: RFC 3339 `T`, `A/B`, `../B`, `A/..`
    /// (bounds included, millisecond precision).
    pub datetime: Option<String>,
    /// Jobs that ran at least this long, s (`finished − started`; `now − started` while
    /// running; jobs that never started are left out).
    #[serde(rename = "minDuration")]
    pub min_duration: Option<f64>,
    /// Jobs that ran at most this long, s.
    #[serde(rename = "maxDuration")]
    pub max_duration: Option<f64>,
    /// Page size, 1–1000 (default 50).
    pub limit: Option<u64>,
    /// Jobs to skip (default 0).
    pub offset: Option<u64>,
}

/// List jobs, newest first, filtered (OGC job list); `self`/`next`/`prev` links keep the filters.
#[utoipa::path(get, path = "/jobs", tag = "jobs", params(ListQuery),
    responses(
        (status = 200, description = "A page of jobs", body = JobList),
        (status = 400, description = "Invalid parameter (named in `errors[0].path`)", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_jobs(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    q: Result<Query<Vec<(String, String)>>, QueryRejection>,
) -> Result<Json<JobList>, Problem> {
    let Query(pairs) = q.map_err(|e| Problem::new(P::InvalidParameter, e.body_text()))?;
    let q = super::processes::JobListQuery::parse(&pairs)?;
    let (jobs, total) = st.mgr.list(&q.filter, &who, q.limit, q.offset)?;
    Ok(Json(JobList {
        jobs,
        number_matched: total,
        links: q.links(total),
    }))
}

/// A job's status info.
#[utoipa::path(get, path = "/jobs/{id}", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses(
        (status = 200, description = "Status info", body = StatusInfo),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_job(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
) -> Result<Json<StatusInfo>, Problem> {
    let id = job_id(&id)?;
    let rec = visible_record(&st, &who, id)?;
    Ok(Json(super::jobs::status_info(&rec)))
}

/// The record of job `id` if `who` may see it; a job of another token is simply not there (404,
/// so ids cannot be probed).
pub fn visible_record(
    st: &AppState,
    who: &Principal,
    id: Uuid,
) -> Result<super::store::JobRecord, Problem> {
    st.mgr
        .record(id)?
        .filter(|r| who.may_see(r.owner.as_deref()))
        .ok_or_else(|| no_such_job(id))
}

/// Dismiss a job: a queued job never runs, a running one stops within one step; its result
/// files are deleted, the record stays (`dismissed`).
#[utoipa::path(delete, path = "/jobs/{id}", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses(
        (status = 200, description = "Dismissed", body = StatusInfo),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn dismiss_job(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
) -> Result<Json<StatusInfo>, Problem> {
    let id = job_id(&id)?;
    visible_record(&st, &who, id)?;
    st.mgr.dismiss(id)?.map(Json).ok_or_else(|| no_such_job(id))
}

/// Stop a running job early and keep its results: it ends at its next step, writes a
/// checkpoint and its results (`summary.json` status `stopped`, with the step, time and errors
/// at that point) and becomes `successful`; it can then be continued.
#[utoipa::path(post, path = "/jobs/{id}/stop", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses(
        (status = 202, description = "Stopping: the status info (`running` until the run has stopped)", body = StatusInfo),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job is not running", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn stop_job(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    let id = job_id(&id)?;
    visible_record(&st, &who, id)?;
    let info = st.mgr.stop(id)?.ok_or_else(|| no_such_job(id))?;
    Ok((StatusCode::ACCEPTED, Json(info)).into_response())
}

/// Submit a job that continues a successful job from its end state (or the checkpoint its stop
/// wrote), under a case that may differ from that job's only in name, description, `run.stop`,
/// `run.t_end`, `run.steady_tolerance`, `run.max_steps` and the output settings other than
/// `residual_every` — a later `t_end` or a tighter tolerance.
#[utoipa::path(post, path = "/jobs/{id}/continue", tag = "jobs",
    params(("id" = Uuid, Path, description = "The job to continue")),
    request_body(content = Object, description = "The case to run on (the schema of `cases/*.json`)", content_type = "application/json"),
    responses(
        (status = 201, description = "Queued", body = StatusInfo,
            headers(("Location" = String, description = "/jobs/{new id}"))),
        (status = 404, description = "No such job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job is not successful, or has no end-state checkpoint", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid case, or one that differs from the job's in a field a continuation may not change (named in `errors[0].path`)", body = Problem, content_type = "application/problem+json"),
        (status = 507, description = "The data disk is nearly full", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn continue_job(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, Problem> {
    let id = job_id(&id)?;
    let source = visible_record(&st, &who, id)?;
    super::edge::require_json(&headers)?;
    let body = body.map_err(body_problem)?;
    let case = parse_submitted(&body, st.config.max_particles)?;
    disk_has_room(&st)?;
    within_disk_budget(&st, &case).await?;
    let info = st.mgr.continue_job(&source, case, &who)?;
    Ok(created(info))
}

fn not_ready(id: Uuid, status: JobStatus) -> Problem {
    let detail = match status {
        JobStatus::Dismissed => format!("job {id} was dismissed; its files were deleted"),
        s => format!("job {id} is {s}; results are available once it is successful or failed"),
    };
    Problem::new(P::ResultNotReady, detail).with_instance(format!("/jobs/{id}/results"))
}

/// Lists the files under `dir` (recursively), skipping hidden and temporary files.
fn list_files(dir: &std::path::Path, id: Uuid) -> Vec<ResultFile> {
    fn walk(base: &std::path::Path, rel: &str, out: &mut Vec<(String, u64)>) {
        let Ok(rd) = std::fs::read_dir(base.join(rel)) else {
            return;
        };
        let mut entries: Vec<_> = rd.flatten().collect();
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue;
            }
            let path = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            match e.file_type() {
                Ok(t) if t.is_dir() => walk(base, &path, out),
                Ok(t) if t.is_file() => {
                    out.push((path, e.metadata().map(|m| m.len()).unwrap_or(0)))
                }
                _ => {}
            }
        }
    }
    let mut files = Vec::new();
    walk(dir, "", &mut files);
    files
        .into_iter()
        .map(|(name, size)| ResultFile {
            href: format!("/jobs/{id}/results/{name}"),
            media_type: media_type(&name).to_owned(),
            name,
            size,
        })
        .collect()
}

async fn finished_job_dir(
    st: &AppState,
    who: &Principal,
    id: Uuid,
) -> Result<(JobStatus, PathBuf), Problem> {
    let rec = visible_record(st, who, id)?;
    match rec.status {
        JobStatus::Successful | JobStatus::Failed => Ok((rec.status, st.mgr.job_dir(id))),
        s => Err(not_ready(id, s)),
    }
}

/// The result files of a finished job.
#[utoipa::path(get, path = "/jobs/{id}/results", tag = "results",
    params(("id" = Uuid, Path, description = "Job id")),
    responses(
        (status = 200, description = "Result files", body = ResultList),
        (status = 404, description = "No such job, or results not ready", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_results(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
) -> Result<Json<ResultList>, Problem> {
    let id = job_id(&id)?;
    let (status, dir) = finished_job_dir(&st, &who, id).await?;
    let files = tokio::task::spawn_blocking(move || list_files(&dir, id))
        .await
        .map_err(Problem::internal)?;
    Ok(Json(ResultList {
        job_id: id,
        status,
        files,
    }))
}

/// `file` resolved inside `dir`, or `None` if it could name anything outside it (`..`,
/// absolute paths, hidden files, symlinks leading out).
pub fn safe_path(dir: &std::path::Path, file: &str) -> Option<PathBuf> {
    if file.is_empty() || file.contains('\\') || file.contains('\0') {
        return None;
    }
    let rel = std::path::Path::new(file);
    let mut out = dir.to_path_buf();
    for c in rel.components() {
        match c {
            Component::Normal(s) if !s.to_string_lossy().starts_with('.') => out.push(s),
            _ => return None,
        }
    }
    let real = out.canonicalize().ok()?;
    let base = dir.canonicalize().ok()?;
    (real.starts_with(&base) && real.is_file()).then_some(real)
}

/// Download one result file (supports `Range`).
#[utoipa::path(get, path = "/jobs/{id}/results/{file}", tag = "results",
    params(("id" = Uuid, Path, description = "Job id"),
           ("file" = String, Path, description = "File name from the results list, e.g. `final.json` or `snapshots/heat_plate_00000.vtu`")),
    responses(
        (status = 200, description = "The file"),
        (status = 206, description = "Part of the file (Range)"),
        (status = 404, description = "No such job or file, or results not ready", body = Problem, content_type = "application/problem+json"),
        (status = 416, description = "Range not satisfiable"),
    ))]
pub async fn get_result(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path((id, file)): Path<(String, String)>,
    req: Request,
) -> Result<Response, Problem> {
    let id = job_id(&id)?;
    let (_, dir) = finished_job_dir(&st, &who, id).await?;
    let missing = || {
        Problem::new(
            P::NoSuchResult,
            format!("job {id} has no result file {file:?}"),
        )
        .with_instance(format!("/jobs/{id}/results/{file}"))
    };
    let path = {
        let file = file.clone();
        tokio::task::spawn_blocking(move || safe_path(&dir, &file))
            .await
            .map_err(Problem::internal)?
    }
    .ok_or_else(missing)?;
    let resp = tower_http::services::ServeFile::new(&path)
        .oneshot(req)
        .await
        .map_err(Problem::internal)?;
    let mut resp = resp.map(Body::new);
    if resp.status().is_success() {
        resp.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(media_type(&file)),
        );
    }
    Ok(resp)
}

/// The cases shipped with the server.
#[utoipa::path(get, path = "/cases", tag = "cases",
    responses((status = 200, description = "Shipped cases", body = CaseList)))]
pub async fn list_cases() -> Json<CaseList> {
    let cases = crate::cases::shipped::SHIPPED
        .iter()
        .map(|(name, text)| CaseEntry {
            name: (*name).to_owned(),
            description: serde_json::from_str::<Value>(text).ok().and_then(|v| {
                v.get("description")
                    .and_then(|d| d.as_str())
                    .map(str::to_owned)
            }),
            href: format!("/cases/{name}"),
        })
        .collect();
    Json(CaseList { cases })
}

/// One shipped case, ready to edit and submit.
#[utoipa::path(get, path = "/cases/{name}", tag = "cases",
    params(("name" = String, Path, description = "Case name, e.g. `heat_plate`")),
    responses(
        (status = 200, description = "The case", content_type = "application/json", body = Object),
        (status = 404, description = "No such case", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_case(Path(name): Path<String>) -> Result<Response, Problem> {
    let text = crate::cases::shipped::shipped(&name).ok_or_else(|| {
        Problem::new(
            P::NoSuchCase,
            format!("no shipped case {name:?}; see /cases"),
        )
    })?;
    Ok(([(header::CONTENT_TYPE, "application/json")], text).into_response())
}

/// Validate a case and estimate its cost without running it.
#[utoipa::path(post, path = "/cases/check", tag = "cases",
    request_body(content = Object, description = "A case", content_type = "application/json"),
    responses(
        (status = 200, description = "Particle counts, Δt, estimated steps and cost", body = Object),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid case, too many particles, or a case the solver cannot set up", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn check_case(
    State(st): State<AppState>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Json<Value>, Problem> {
    super::edge::require_json(&headers)?;
    let body = body.map_err(body_problem)?;
    let case = parse_submitted(&body, st.config.max_particles)?;
    let report = checked(&st, case).await?;
    let mut v = serde_json::to_value(&report).map_err(Problem::internal)?;
    v["limits"] = json!({
        "max_particles": st.config.max_particles,
        "max_job_bytes": st.config.max_job_bytes,
        "within": report.particles_total as u64 <= st.config.max_particles
            && report.estimated_output_bytes <= st.config.max_job_bytes,
    });
    Ok(Json(v))
}

/// Liveness.
#[utoipa::path(get, path = "/healthz", tag = "service",
    responses((status = 200, description = "The server is up", body = Object)))]
pub async fn healthz() -> Json<Value> {
    Json(json!({ "status": "ok" }))
}

/// Prometheus metrics: jobs by status, queue depth, running jobs, solver throughput.
#[utoipa::path(get, path = "/metrics", tag = "service",
    responses((status = 200, description = "Prometheus text format", content_type = "text/plain", body = String)))]
pub async fn metrics(State(st): State<AppState>) -> Result<Response, Problem> {
    let counts = st.mgr.counts()?;
    let mut s = String::new();
    s.push_str("# HELP tait_jobs Jobs in the store by status.\n# TYPE tait_jobs gauge\n");
    for status in JobStatus::ALL {
        let n = counts
            .iter()
            .find(|(k, _)| *k == status)
            .map_or(0, |(_, n)| *n);
        s.push_str(&format!("tait_jobs{{status=\"{status}\"}} {n}\n"));
    }
    s.push_str(&format!(
        "# HELP tait_queue_depth Jobs waiting for a worker.\n# TYPE tait_queue_depth gauge\ntait_queue_depth {}\n",
        st.mgr.queue_depth()
    ));
    s.push_str(&format!(
        "# HELP tait_queue_capacity Jobs the queue holds.\n# TYPE tait_queue_capacity gauge\ntait_queue_capacity {}\n",
        st.config.queue_capacity
    ));
    s.push_str(&format!(
        "# HELP tait_jobs_running Jobs running now.\n# TYPE tait_jobs_running gauge\ntait_jobs_running {}\n",
        st.mgr.running()
    ));
    s.push_str(&format!(
        "# HELP tait_solver_particle_steps_per_second Throughput of the running jobs.\n# TYPE tait_solver_particle_steps_per_second gauge\ntait_solver_particle_steps_per_second {}\n",
        st.mgr.throughput()
    ));
    s.push_str(&format!(
        "# HELP tait_solver_particle_steps_total Particle-steps of jobs finished since the server started.\n# TYPE tait_solver_particle_steps_total counter\ntait_solver_particle_steps_total {}\n",
        st.mgr.particle_steps_total()
    ));
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], s).into_response())
}

/// The OpenAPI document of this API.
#[utoipa::path(get, path = "/openapi.json", tag = "service",
    responses((status = 200, description = "OpenAPI 3.1", body = Object)))]
pub async fn openapi_json() -> Json<Value> {
    Json(super::openapi::document())
}

/// Landing page (OGC API – Processes /req/core/landingpage-success): JSON links to the API, or,
/// for a browser (`Accept` preferring `text/html`), the web app's page (no API token needed).
#[utoipa::path(get, path = "/", tag = "service",
    responses((status = 200, description = "Links to the API (JSON); the web app's `index.html` when `Accept` prefers `text/html`", body = Object)))]
pub async fn landing(headers: HeaderMap) -> Response {
    if super::web::prefers_html(&headers) {
        return super::web::index(&headers);
    }
    let mut resp = landing_json().into_response();
    resp.headers_mut().insert(
        header::VARY,
        HeaderValue::from_static("accept, authorization"),
    );
    resp
}

fn landing_json() -> Json<Value> {
    Json(json!({
        "title": "Tait",
        "description": "Runs Smoothed Particle Hydrodynamics simulations",
        "links": [
            { "href": "/", "rel": "self", "type": "application/json", "title": "This document" },
            { "href": "/openapi.json", "rel": "service-desc", "type": "application/vnd.oai.openapi+json;version=3.1", "title": "API definition" },
            { "href": "/conformance", "rel": "http://www.opengis.net/def/rel/ogc/1.0/conformance", "type": "application/json", "title": "Conformance" },
            { "href": "/processes", "rel": "http://www.opengis.net/def/rel/ogc/1.0/processes", "type": "application/json", "title": "Processes" },
            { "href": "/jobs", "rel": "http://www.opengis.net/def/rel/ogc/1.0/job-list", "type": "application/json", "title": "Jobs" },
            { "href": "/cases", "rel": "data", "type": "application/json", "title": "Shipped cases" },
        ]
    }))
}

/// Conformance classes this API implements (with the deviations listed in `api/README.md`).
/// Not claimed: `html`, `oas30` (the API definition is OpenAPI 3.1), `callback`.
#[utoipa::path(get, path = "/conformance", tag = "service",
    responses((status = 200, description = "Conformance classes", body = Object)))]
pub async fn conformance() -> Json<Value> {
    Json(json!({
        "conformsTo": [
            "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/core",
            "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/ogc-process-description",
            "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/json",
            "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/job-list",
            "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/dismiss",
        ]
    }))
}

pub async fn not_found(uri: Uri) -> Problem {
    Problem::new(P::NotFound, format!("no resource at {}", uri.path()))
        .with_instance(uri.path().to_owned())
}

pub async fn method_not_allowed(uri: Uri) -> Problem {
    Problem::new(
        P::MethodNotAllowed,
        format!("method not allowed on {}", uri.path()),
    )
    .with_instance(uri.path().to_owned())
}
