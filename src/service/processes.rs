//! OGC API – Processes – Part 1: Core (OGC 18-062r2) on top of the job manager: the process
//! list, the description of the one process this server offers ([`PROCESS_ID`], run a case),
//! its execution, and the job-list query (`/req/job-list/*`). Deviations: `api/README.md`.
//!
//! Execution is asynchronous only (`jobControlOptions: ["async-execute", "dismiss"]`): per
//! /req/core/process-execute-default-execution-mode and …-auto-execution-mode a server answers
//! asynchronously, whatever the `Prefer` header says, when the process description allows only
//! asynchronous execution. So every valid execute request answers `201 Created`, `Location:
//! /jobs/{id}` and the status info, exactly as `POST /jobs` does, and `Preference-Applied:
//! respond-async` when the client asked for it (/rec/core/process-execute-preference-applied).

use super::api::parse_submitted;
use super::auth::Principal;
use super::model::{Link, StatusInfo, PROCESS_ID};
use super::problem::{FieldProblem, Kind as P, Problem};
use super::store::JobFilter;
use super::AppState;
use crate::service::model::JobStatus;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Extension, Path, Query, State};
use axum::http::{HeaderMap, HeaderValue};
use axum::response::Response;
use axum::Json;
use chrono::{DateTime, Utc};
use serde_json::{json, Map, Value};

/// The outputs of the process: the files of the results folder (`src/run/mod.rs`), by id.
/// (id, file, media type, description).
pub const OUTPUTS: [(&str, &str, &str, &str); 5] = [
    ("summary", "summary.json", "application/json",
        "Run summary: status (converged/completed/diverged/cancelled/failed), reason, steps, simulated time (s), wall time (s), particle counts, residual, errors against the case's reference solution, particle-steps per second"),
    ("final", "final.json", "application/json",
        "Final particle state: time (s) and per-particle x, y (m), kind, and the fields (T in °C for heat; vx, vy in m/s, rho in kg/m³, p in Pa for fluids)"),
    ("residuals", "residuals.csv", "text/csv",
        "Residual history: step, time (s), dt (s) and the case's dimensionless residuals"),
    ("case", "case.json", "application/json", "The case as run (normalised)"),
    ("vtk", "{case}.pvd", "application/xml",
        "VTK XML time series for ParaView (only when the case's output.vtk is true): the fluid in {case}.pvd and snapshots/{case}_NNNNN.vtu, walls and ghosts in {case}_boundary.pvd and snapshots/{case}_boundary_NNNNN.vtu"),
];

fn no_such_process(id: &str) -> Problem {
    Problem::new(
        P::NoSuchProcess,
        format!("no process {id:?}; this server offers {PROCESS_ID:?} (see /processes)"),
    )
    .with_instance(format!("/processes/{id}"))
}

fn link(href: impl Into<String>, rel: &str, title: &str) -> Link {
    Link::new(href.into(), rel, "application/json", title)
}

/// The process summary (processSummary.yaml).
fn summary() -> Value {
    json!({
        "id": PROCESS_ID,
        "version": env!("CARGO_PKG_VERSION"),
        "title": "Run an SPH case",
        "description": "Runs a Smoothed Particle Hydrodynamics case (heat conduction or weakly-compressible flow) described by one JSON document, and scores it against the case's reference solution. The results are the files of the results folder.",
        "keywords": ["SPH", "smoothed particle hydrodynamics", "simulation", "heat conduction", "CFD"],
        "jobControlOptions": ["async-execute", "dismiss"],
        "outputTransmission": ["reference"],
        "links": [
            link(format!("/processes/{PROCESS_ID}"), "self", "process description"),
            link(format!("/processes/{PROCESS_ID}/execution"), "http://www.opengis.net/def/rel/ogc/1.0/execute", "execute (POST)"),
            link(format!("/jobs?processID={PROCESS_ID}"), "http://www.opengis.net/def/rel/ogc/1.0/job-list", "jobs of this process"),
        ],
    })
}

/// The process description (process.yaml): the summary, one input `case` whose schema is the
/// case's JSON Schema (`api/case.schema.json`), and one output per file of the results folder.
pub fn description() -> Value {
    let mut d = summary();
    d["inputs"] = json!({
        "case": {
            "title": "Case",
            "description": "The case document (the format of cases/*.json; GET /cases/{name} gives the shipped ones). Inline, as the input's value or as a qualified value {\"value\": CASE}; not by reference.",
            "minOccurs": 1,
            "maxOccurs": 1,
            "schema": crate::cases::case_schema(),
        }
    });
    let outputs: Map<String, Value> = OUTPUTS
        .iter()
        .map(|(id, file, media, what)| {
            (
                (*id).to_owned(),
                json!({
                    "title": file,
                    "description": format!("{what}. Listed by GET /jobs/{{jobID}}/results, downloaded from GET /jobs/{{jobID}}/results/{file}."),
                    "schema": { "type": "string", "contentMediaType": media },
                }),
            )
        })
        .collect();
    d["outputs"] = Value::Object(outputs);
    d
}

/// The query parameters of `GET /processes`, by name, each value as given.
type Pairs = Vec<(String, String)>;

fn invalid(param: &str, message: impl Into<String>) -> Problem {
    let message = message.into();
    Problem::new(P::InvalidParameter, format!("{param}: {message}")).with_errors(vec![
        FieldProblem {
            path: param.to_owned(),
            message,
        },
    ])
}

/// The one value of a single-valued parameter.
fn single<'a>(pairs: &'a Pairs, name: &str) -> Result<Option<&'a str>, Problem> {
    let mut it = pairs.iter().filter(|(k, _)| k == name);
    let first = it.next().map(|(_, v)| v.as_str());
    if it.next().is_some() {
        return Err(invalid(name, "given more than once"));
    }
    Ok(first)
}

/// Every value of an array parameter: repeated (`status=a&status=b`, OpenAPI's default
/// `form`/`explode`) or comma-separated (`status=a,b`), blanks dropped.
fn many(pairs: &Pairs, name: &str) -> Vec<String> {
    pairs
        .iter()
        .filter(|(k, _)| k == name)
        .flat_map(|(_, v)| v.split(','))
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_owned)
        .collect()
}

fn integer(
    pairs: &Pairs,
    name: &str,
    range: std::ops::RangeInclusive<u64>,
) -> Result<Option<u64>, Problem> {
    let Some(v) = single(pairs, name)? else {
        return Ok(None);
    };
    let n: u64 = v
        .trim()
        .parse()
        .map_err(|_| invalid(name, format!("must be an integer, got {v:?}")))?;
    if !range.contains(&n) {
        return Err(invalid(
            name,
            format!(
                "must be within {}..={}, got {n}",
                range.start(),
                range.end()
            ),
        ));
    }
    Ok(Some(n))
}

fn query_pairs(q: Result<Query<Pairs>, QueryRejection>) -> Result<Pairs, Problem> {
    q.map(|Query(p)| p)
        .map_err(|e| Problem::new(P::InvalidParameter, e.body_text()))
}

/// List the processes (one: `tait-sph`).
#[utoipa::path(get, path = "/processes", tag = "processes",
    params(("limit" = Option<u64>, Query, description = "At most this many processes, 1–10000 (default 10)")),
    responses(
        (status = 200, description = "Process list (OGC processList)", body = Object),
        (status = 400, description = "Invalid parameter", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_processes(
    q: Result<Query<Pairs>, QueryRejection>,
) -> Result<Json<Value>, Problem> {
    let pairs = query_pairs(q)?;
    let limit = integer(&pairs, "limit", 1..=10_000)?;
    let processes: Vec<Value> = std::iter::once(summary())
        .take(limit.unwrap_or(10) as usize)
        .collect();
    let self_href = match limit {
        Some(n) => format!("/processes?limit={n}"),
        None => "/processes".to_owned(),
    };
    Ok(Json(json!({
        "processes": processes,
        "links": [link(self_href, "self", "this document")],
    })))
}

/// Describe a process: its input (the case, with its JSON Schema) and outputs (result files).
#[utoipa::path(get, path = "/processes/{processID}", tag = "processes",
    params(("processID" = String, Path, description = "Process id: `tait-sph`")),
    responses(
        (status = 200, description = "Process description (OGC process)", body = Object),
        (status = 404, description = "No such process", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn describe_process(Path(id): Path<String>) -> Result<Json<Value>, Problem> {
    if id != PROCESS_ID {
        return Err(no_such_process(&id));
    }
    Ok(Json(description()))
}

/// A bad execute request, naming the member at fault.
fn bad_request(path: &str, message: impl Into<String>) -> Problem {
    let message = message.into();
    Problem::new(P::InvalidExecuteRequest, format!("{path}: {message}")).with_errors(vec![
        FieldProblem {
            path: path.to_owned(),
            message,
        },
    ])
}

/// Drops serde_json's " at line L column C" suffix: the position is in the case as re-encoded
/// from the execute request, not in anything the client sent.
fn strip_position(message: &str) -> &str {
    let Some(i) = message.rfind(" at line ") else {
        return message;
    };
    let tail = &message[i + " at line ".len()..];
    let mut words = tail.split(' ');
    let is_num =
        |w: Option<&str>| w.is_some_and(|w| !w.is_empty() && w.bytes().all(|b| b.is_ascii_digit()));
    if is_num(words.next())
        && words.next() == Some("column")
        && is_num(words.next())
        && words.next().is_none()
    {
        &message[..i]
    } else {
        message
    }
}

/// Re-roots the field paths of a case problem under `prefix` (`inputs.case` or
/// `inputs.case.value`), in `errors` and in `detail`.
fn under(prefix: &str, mut p: Problem) -> Problem {
    for e in &mut p.errors {
        e.path = if e.path.is_empty() || e.path == "(root)" {
            prefix.to_owned()
        } else {
            format!("{prefix}.{}", e.path)
        };
        e.message = strip_position(&e.message).to_owned();
    }
    p.detail = if p.errors.is_empty() {
        format!("{prefix}: {}", p.detail)
    } else {
        p.errors
            .iter()
            .map(|e| format!("{}: {}", e.path, e.message))
            .collect::<Vec<_>>()
            .join("; ")
    };
    p
}

/// The case of an execute request (execute.yaml) and the path it sits at; every other member
/// checked against what this process supports.
fn case_of(req: &Value) -> Result<(&Value, &'static str), Problem> {
    let Value::Object(req) = req else {
        return Err(bad_request(
            "(root)",
            "an execute request is a JSON object {\"inputs\": {\"case\": CASE}}",
        ));
    };
    for key in req.keys() {
        match key.as_str() {
            "inputs" | "outputs" | "response" => {}
            "subscriber" => {
                return Err(bad_request("subscriber", "callbacks are not supported; poll GET /jobs/{jobID} or follow its WebSocket stream"))
            }
            other => {
                return Err(bad_request(other, "unknown member; an execute request has inputs, outputs and response"))
            }
        }
    }
    match req.get("response") {
        None => {}
        Some(Value::String(s)) if s == "raw" || s == "document" => {}
        Some(v) => {
            return Err(bad_request(
                "response",
                format!("must be \"raw\" or \"document\", got {v}"),
            ))
        }
    }
    if let Some(outputs) = req.get("outputs") {
        let Value::Object(outputs) = outputs else {
            return Err(bad_request("outputs", "must be an object {output id: {…}}"));
        };
        for (id, o) in outputs {
            let path = format!("outputs.{id}");
            if !OUTPUTS.iter().any(|(k, ..)| k == id) {
                let known: Vec<&str> = OUTPUTS.iter().map(|(k, ..)| *k).collect();
                return Err(bad_request(
                    &path,
                    format!("no such output; the outputs are {}", known.join(", ")),
                ));
            }
            let Value::Object(o) = o else {
                return Err(bad_request(&path, "must be an object"));
            };
            match o.get("transmissionMode") {
                None => {}
                Some(Value::String(m)) if m == "reference" => {}
                Some(v) => {
                    return Err(bad_request(
                        &format!("{path}.transmissionMode"),
                        format!("only \"reference\" is supported (outputTransmission), got {v}"),
                    ))
                }
            }
        }
    }
    let Some(inputs) = req.get("inputs") else {
        return Err(bad_request("inputs", "required: {\"case\": CASE}"));
    };
    let Value::Object(inputs) = inputs else {
        return Err(bad_request("inputs", "must be an object {\"case\": CASE}"));
    };
    if let Some(other) = inputs.keys().find(|k| *k != "case") {
        return Err(bad_request(
            &format!("inputs.{other}"),
            "no such input; the only input is case",
        ));
    }
    let Some(case) = inputs.get("case") else {
        return Err(bad_request("inputs.case", "required: the case document"));
    };
    match case {
        Value::Object(m) if m.contains_key("href") => Err(bad_request(
            "inputs.case",
            "inputs by reference (a link) are not supported; send the case itself",
        )),
        // A qualified value (qualifiedInputValue.yaml). A case has no member `value`, so this
        // is never a bare case.
        Value::Object(m) if m.contains_key("value") => {
            if let Some(other) = m
                .keys()
                .find(|k| !["value", "mediaType", "encoding", "schema"].contains(&k.as_str()))
            {
                return Err(bad_request(
                    &format!("inputs.case.{other}"),
                    "unknown member of a qualified value",
                ));
            }
            match m.get("mediaType") {
                None => {}
                Some(Value::String(t)) if t == "application/json" => {}
                Some(v) => {
                    return Err(bad_request(
                        "inputs.case.mediaType",
                        format!("must be \"application/json\", got {v}"),
                    ))
                }
            }
            Ok((&m["value"], "inputs.case.value"))
        }
        Value::Object(_) => Ok((case, "inputs.case")),
        Value::Array(_) => Err(bad_request(
            "inputs.case",
            "takes exactly one case (maxOccurs 1), not an array",
        )),
        _ => Err(bad_request(
            "inputs.case",
            "must be a case document (a JSON object)",
        )),
    }
}

/// True when a `Prefer` header asks for `respond-async` (RFC 7240 §4.1).
fn prefers_async(headers: &HeaderMap) -> bool {
    headers
        .get_all("prefer")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| {
            p.split([';', '='])
                .next()
                .is_some_and(|t| t.trim().eq_ignore_ascii_case("respond-async"))
        })
}

/// Execute the process: queues the case as a job, exactly as `POST /jobs` does.
///
/// Always asynchronous (see the module documentation): `201`, `Location: /jobs/{id}`, status
/// info. The case is `inputs.case`, inline or as a qualified value `{"value": CASE}`; its
/// errors name their path from the request root (`inputs.case.physics.heat…`).
#[utoipa::path(post, path = "/processes/{processID}/execution", tag = "processes",
    params(
        ("processID" = String, Path, description = "Process id: `tait-sph`"),
        ("Prefer" = Option<String>, Header, description = "`respond-async` (honoured; the process runs asynchronously anyway)"),
    ),
    request_body(content = Object, description = "Execute request `{\"inputs\": {\"case\": CASE}, \"outputs\"?, \"response\"?}`", content_type = "application/json"),
    responses(
        (status = 201, description = "Job created", body = StatusInfo,
            headers(("Location" = String, description = "/jobs/{id}"),
                    ("Preference-Applied" = String, description = "`respond-async` when asked for"))),
        (status = 400, description = "Malformed JSON, or an execute request this process does not take (the member is named)", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such process", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid case, too many particles, or over a budget (paths under `inputs.case`)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Queue full (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 507, description = "The data disk is nearly full (`TAIT_MIN_FREE_BYTES`; see Retry-After)", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn execute(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, Problem> {
    if id != PROCESS_ID {
        return Err(no_such_process(&id));
    }
    super::edge::require_json(&headers)?;
    let body = body.map_err(super::api::body_problem)?;
    let req: Value = serde_json::from_slice(&body)
        .map_err(|e| Problem::new(P::MalformedJson, format!("invalid JSON: {e}")))?;
    let (case, at) = case_of(&req)?;
    let text = serde_json::to_vec(case).map_err(Problem::internal)?;
    let case = parse_submitted(&text, st.config.max_particles).map_err(|p| under(at, p))?;
    super::api::disk_has_room(&st)?;
    super::api::within_disk_budget(&st, &case)
        .await
        .map_err(|p| under(at, p))?;
    let info = st.mgr.submit(case, &who)?;
    let mut resp = super::api::created(info);
    if prefers_async(&headers) {
        resp.headers_mut().insert(
            "preference-applied",
            HeaderValue::from_static("respond-async"),
        );
    }
    Ok(resp)
}

/// A parsed `GET /jobs` query (/req/job-list/*).
#[derive(Debug, Clone, PartialEq)]
pub struct JobListQuery {
    pub filter: JobFilter,
    /// 1–1000, default 50.
    pub limit: u64,
    pub offset: u64,
    /// The filter parameters as understood, for the `self`/`next`/`prev` links.
    canonical: Vec<(&'static str, String)>,
}

/// RFC 3339 (§5.6) instant; a space before a numeric offset is taken as the `+` that an
/// unencoded query turns into a space (`…T00:00:00+01:00` sent as is).
fn instant(s: &str) -> Result<DateTime<Utc>, String> {
    let mut s = s.trim_start().to_owned();
    if s.len() > 6 && s.as_bytes()[s.len() - 6] == b' ' {
        s.replace_range(s.len() - 6..s.len() - 5, "+");
    }
    DateTime::parse_from_rfc3339(&s)
        .map(|t| t.with_timezone(&Utc))
        .map_err(|e| format!("{s:?} is not an RFC 3339 date-time ({e})"))
}

/// `datetime`: an instant, or an interval `a/b`, `../b`, `a/..` (`..` or empty = open).
/// A `datetime` filter: from, to (`None` = open).
type Interval = (Option<DateTime<Utc>>, Option<DateTime<Utc>>);

fn datetime(v: &str) -> Result<Interval, String> {
    let parts: Vec<&str> = v.split('/').collect();
    let open = |s: &str| s.trim().is_empty() || s.trim() == "..";
    match parts.as_slice() {
        [t] if !open(t) => {
            let t = instant(t)?;
            Ok((Some(t), Some(t)))
        }
        [a, b] if open(a) && open(b) => Err("an interval needs at least one end".to_owned()),
        [a, b] => {
            let from = if open(a) { None } else { Some(instant(a)?) };
            let to = if open(b) { None } else { Some(instant(b)?) };
            if let (Some(f), Some(t)) = (from, to) {
                if f > t {
                    return Err(format!("the interval ends before it starts ({v:?})"));
                }
            }
            Ok((from, to))
        }
        _ => Err(format!(
            "expected a date-time or an interval START/END, got {v:?}"
        )),
    }
}

fn seconds(pairs: &Pairs, name: &str) -> Result<Option<f64>, Problem> {
    let Some(v) = single(pairs, name)? else {
        return Ok(None);
    };
    match v.trim().parse::<f64>() {
        Ok(d) if d.is_finite() && d >= 0.0 => Ok(Some(d)),
        _ => Err(invalid(
            name,
            format!("must be a number of seconds ≥ 0, got {v:?}"),
        )),
    }
}

impl JobListQuery {
    /// Parses the query parameters of `GET /jobs`; a bad value is a 400 `invalid-parameter`
    /// naming the parameter. Unknown parameters are ignored.
    pub fn parse(pairs: &Pairs) -> Result<Self, Problem> {
        let mut filter = JobFilter::default();
        let mut canonical = Vec::new();
        for s in many(pairs, "status") {
            filter
                .statuses
                .push(s.parse::<JobStatus>().map_err(|e| invalid("status", e))?);
        }
        filter.process_ids = many(pairs, "processID");
        filter.job_types = many(pairs, "type");
        for (name, values) in [
            ("processID", &filter.process_ids),
            ("type", &filter.job_types),
        ] {
            if !values.is_empty() {
                canonical.push((name, values.join(",")));
            }
        }
        if !filter.statuses.is_empty() {
            let s: Vec<&str> = filter.statuses.iter().map(|s| s.as_str()).collect();
            canonical.push(("status", s.join(",")));
        }
        if let Some(v) = single(pairs, "datetime")? {
            (filter.created_from, filter.created_to) =
                datetime(v).map_err(|m| invalid("datetime", m))?;
            canonical.push(("datetime", v.to_owned()));
        }
        filter.min_duration = seconds(pairs, "minDuration")?;
        filter.max_duration = seconds(pairs, "maxDuration")?;
        if let (Some(lo), Some(hi)) = (filter.min_duration, filter.max_duration) {
            if lo > hi {
                return Err(invalid(
                    "minDuration",
                    format!("{lo} s is more than maxDuration {hi} s"),
                ));
            }
        }
        for (name, v) in [
            ("minDuration", filter.min_duration),
            ("maxDuration", filter.max_duration),
        ] {
            if let Some(v) = v {
                canonical.push((name, v.to_string()));
            }
        }
        Ok(Self {
            filter,
            limit: integer(pairs, "limit", 1..=1000)?.unwrap_or(50),
            offset: integer(pairs, "offset", 0..=u64::MAX)?.unwrap_or(0),
            canonical,
        })
    }

    fn href(&self, offset: u64) -> String {
        let mut q = format!("/jobs?limit={}&offset={offset}", self.limit);
        for (k, v) in &self.canonical {
            q.push('&');
            q.push_str(k);
            q.push('=');
            q.push_str(&encode(v));
        }
        q
    }

    /// `self`, and `next`/`prev` when there are more pages; every link keeps every filter.
    pub fn links(&self, total: u64) -> Vec<Link> {
        let mut links = vec![link(self.href(self.offset), "self", "this page")];
        if self.offset.saturating_add(self.limit) < total {
            links.push(link(
                self.href(self.offset + self.limit),
                "next",
                "next page",
            ));
        }
        if self.offset > 0 {
            links.push(link(
                self.href(self.offset.saturating_sub(self.limit)),
                "prev",
                "previous page",
            ));
        }
        links
    }
}

/// Percent-encodes a query value (RFC 3986 unreserved characters, `,` and `:` kept).
fn encode(v: &str) -> String {
    let mut out = String::with_capacity(v.len());
    for b in v.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~,:".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(s: &[(&str, &str)]) -> Pairs {
        s.iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    fn t(s: &str) -> Option<DateTime<Utc>> {
        Some(instant(s).unwrap())
    }

    #[test]
    fn datetime_takes_instants_and_open_or_closed_intervals() {
        let a = "2026-01-02T03:04:05Z";
        let b = "2026-01-02T04:04:05.5+01:00";
        assert_eq!(datetime(a).unwrap(), (t(a), t(a)));
        assert_eq!(datetime(&format!("{a}/{b}")).unwrap(), (t(a), t(b)));
        assert_eq!(datetime(&format!("../{b}")).unwrap(), (None, t(b)));
        assert_eq!(datetime(&format!("/{b}")).unwrap(), (None, t(b)));
        assert_eq!(datetime(&format!("{a}/..")).unwrap(), (t(a), None));
        assert_eq!(datetime(&format!("{a}/")).unwrap(), (t(a), None));
        // b is 03:04:05.5 UTC: half a second after a.
        assert_eq!(
            t(b).unwrap() - t(a).unwrap(),
            chrono::Duration::milliseconds(500)
        );
        // The `+` an unencoded query turns into a space.
        assert_eq!(t("2026-01-02T04:04:05 01:00"), t("2026-01-02T03:04:05Z"));
        for bad in [
            "",
            "..",
            "../..",
            "yesterday",
            "2026-01-02",
            &format!("{b}/{a}"),
            &format!("{a}/{b}/{a}"),
        ] {
            assert!(datetime(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn bad_job_list_parameters_are_named() {
        for (pairs, name) in [
            (q(&[("status", "running,done")]), "status"),
            (q(&[("datetime", "soon")]), "datetime"),
            (
                q(&[("datetime", "2026-01-02T03:04:05Z"), ("datetime", "..")]),
                "datetime",
            ),
            (q(&[("minDuration", "-1")]), "minDuration"),
            (q(&[("maxDuration", "NaN")]), "maxDuration"),
            (
                q(&[("minDuration", "10"), ("maxDuration", "5")]),
                "minDuration",
            ),
            (q(&[("limit", "0")]), "limit"),
            (q(&[("offset", "x")]), "offset"),
        ] {
            let p = JobListQuery::parse(&pairs).unwrap_err();
            assert_eq!(p.status, 400, "{pairs:?}");
            assert_eq!(p.errors[0].path, name, "{pairs:?}");
            assert!(p.detail.starts_with(&format!("{name}: ")), "{}", p.detail);
        }
    }

    #[test]
    fn array_parameters_may_repeat_or_use_commas_and_links_keep_every_filter() {
        let pairs = q(&[
            ("status", "running"),
            ("status", "successful,failed"),
            ("processID", "tait-sph"),
            ("type", "process"),
            ("datetime", "2026-01-02T03:04:05+01:00/.."),
            ("minDuration", "1.5"),
            ("maxDuration", "60"),
            ("limit", "2"),
            ("offset", "2"),
        ]);
        let jq = JobListQuery::parse(&pairs).unwrap();
        assert_eq!(
            jq.filter.statuses,
            vec![JobStatus::Running, JobStatus::Successful, JobStatus::Failed]
        );
        assert_eq!(jq.filter.created_from, t("2026-01-02T02:04:05Z"));
        assert_eq!(
            (jq.filter.min_duration, jq.filter.max_duration),
            (Some(1.5), Some(60.0))
        );
        let links = jq.links(10);
        let rels: Vec<&str> = links.iter().map(|l| l.rel.as_str()).collect();
        assert_eq!(rels, ["self", "next", "prev"]);
        let filters = "&processID=tait-sph&type=process&status=running,successful,failed\
                       &datetime=2026-01-02T03:04:05%2B01:00%2F..&minDuration=1.5&maxDuration=60";
        assert_eq!(links[0].href, format!("/jobs?limit=2&offset=2{filters}"));
        assert_eq!(links[1].href, format!("/jobs?limit=2&offset=4{filters}"));
        assert_eq!(links[2].href, format!("/jobs?limit=2&offset=0{filters}"));
        // Parsing a link's own query gives the same filter back.
        let back: Pairs = links[1].href["/jobs?".len()..]
            .split('&')
            .map(|kv| {
                let (k, v) = kv.split_once('=').unwrap();
                let v = v.replace("%2B", "+").replace("%2F", "/");
                (k.to_owned(), v)
            })
            .collect();
        let again = JobListQuery::parse(&back).unwrap();
        assert_eq!(again.filter, jq.filter);
        assert_eq!(again.offset, 4);
    }

    #[test]
    fn a_position_suffix_is_stripped_only_when_it_is_one() {
        assert_eq!(
            strip_position("unknown field `x` at line 1 column 42"),
            "unknown field `x`"
        );
        assert_eq!(
            strip_position("at line 3 column 4 is fine"),
            "at line 3 column 4 is fine"
        );
        assert_eq!(
            strip_position("ends at line one column 2"),
            "ends at line one column 2"
        );
    }

    #[test]
    fn prefer_respond_async_is_found_among_other_preferences() {
        let mut h = HeaderMap::new();
        assert!(!prefers_async(&h));
        h.append(
            "prefer",
            HeaderValue::from_static("return=minimal, Respond-Async; wait=10"),
        );
        assert!(prefers_async(&h));
        let mut h = HeaderMap::new();
        h.append("prefer", HeaderValue::from_static("respond-sync"));
        assert!(!prefers_async(&h));
    }

    #[test]
    fn every_output_is_a_results_folder_file_of_the_run_contract() {
        // src/run/mod.rs documents the results folder; each output names one of its files.
        let contract = include_str!("../run/mod.rs");
        for (id, file, ..) in OUTPUTS {
            let name = file.replace("{case}", "<case>");
            assert!(
                contract.contains(&format!("`{name}`")),
                "{id}: {name} not in the run contract"
            );
        }
    }
}
