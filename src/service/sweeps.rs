//! Sweeps: many jobs submitted as one request — a list of cases, or one case with a list of
//! values for one field (the resolution ladder of a convergence study, a Reynolds-number
//! ladder) — fanned out over the executor like any jobs, tracked as a group: one combined
//! status, and one table of every member's figures from its `summary.json` (issue #16).
//!
//! A sweep is a view over its jobs: each member is an ordinary job (its own status, stream,
//! results, dismissal), and the sweep record only lists them, so nothing about running them
//! differs from `POST /jobs`. The whole sweep is accepted or refused: every member is checked
//! first (a bad one is named by its path, `cases[3].…` or `vary.values[2]`), and the queue must
//! hold all of them.

use super::api::{disk_has_room, parse_submitted, within_disk_budget};
use super::auth::Principal;
use super::model::{rfc3339, JobStatus, Link};
use super::problem::{FieldProblem, Kind as P, Problem};
pub use super::store::{Member, SweepRecord};
use super::AppState;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};
use chrono::Utc;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use uuid::Uuid;

/// Members a sweep may have at most (the queue's capacity bounds it too).
pub const MAX_MEMBERS: usize = 1000;

/// A member's line in a sweep's status.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "camelCase")]
pub struct MemberInfo {
    #[serde(rename = "jobID")]
    pub job_id: Uuid,
    pub case: String,
    #[schema(value_type = Object)]
    pub value: Value,
    pub status: JobStatus,
    pub message: Option<String>,
    pub progress: u8,
}

/// A sweep's combined status.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "camelCase")]
pub struct SweepInfo {
    #[serde(rename = "sweepID")]
    pub sweep_id: Uuid,
    pub name: String,
    pub field: Option<String>,
    /// `accepted` (none started), `running` (some queued or running), else `successful` (all
    /// were), `failed` (any failed) or `dismissed`.
    pub status: JobStatus,
    pub created: String,
    /// Members by status.
    pub counts: BTreeMap<String, u64>,
    /// Mean of the members' progress, percent.
    pub progress: u8,
    pub jobs: Vec<MemberInfo>,
    pub links: Vec<Link>,
}

/// The combined status of members in these states.
pub fn combined(statuses: &[JobStatus]) -> JobStatus {
    use JobStatus as S;
    if statuses.contains(&S::Running) {
        S::Running
    } else if statuses.contains(&S::Accepted) {
        if statuses.iter().all(|s| *s == S::Accepted) {
            S::Accepted
        } else {
            S::Running
        }
    } else if statuses.iter().all(|s| *s == S::Successful) {
        S::Successful
    } else if statuses.contains(&S::Failed) {
        S::Failed
    } else {
        S::Dismissed
    }
}

/// Sets the field at dotted `path` (`resolution.nx`, `physics.fluid.viscosity`) in `case`,
/// creating objects on the way; `Err` names where the path leaves the document's objects.
pub fn set_path(case: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let mut at = case;
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(format!(
            "{path:?} is not a dotted field path like resolution.nx"
        ));
    }
    for (i, k) in keys.iter().enumerate() {
        let Value::Object(map) = at else {
            return Err(format!("{} is not an object", keys[..i].join(".")));
        };
        if i + 1 == keys.len() {
            map.insert((*k).to_owned(), value);
            return Ok(());
        }
        at = map
            .entry((*k).to_owned())
            .or_insert_with(|| Value::Object(Default::default()));
    }
    Ok(())
}

fn bad(path: &str, message: String) -> Problem {
    Problem::new(P::InvalidCase, format!("{path}: {message}")).with_errors(vec![FieldProblem {
        path: path.to_owned(),
        message,
    }])
}

/// A sweep request read: its name, the varied field, and each member's case (JSON) with its
/// value of that field.
struct Expanded {
    name: String,
    field: Option<String>,
    members: Vec<(Value, Value)>,
}

/// The members' cases (as JSON) and varied values, from a request body.
fn expand(body: &Value) -> Result<Expanded, Problem> {
    let Value::Object(o) = body else {
        return Err(bad("", "a sweep is an object: {\"cases\": [...]} or {\"case\": ..., \"vary\": {\"field\": ..., \"values\": [...]}}".into()));
    };
    for k in o.keys() {
        if !matches!(k.as_str(), "name" | "cases" | "case" | "vary") {
            return Err(bad(
                k,
                "unknown field; a sweep has name, cases, or case and vary".into(),
            ));
        }
    }
    let name = match o.get("name") {
        None => None,
        Some(Value::String(s)) if !s.trim().is_empty() && s.len() <= 200 => Some(s.clone()),
        Some(v) => {
            return Err(bad(
                "name",
                format!("must be a non-empty string of at most 200 bytes, got {v}"),
            ))
        }
    };
    let shipped = |v: &Value, path: &str| -> Result<Value, Problem> {
        match v {
            Value::String(n) => crate::cases::shipped::shipped(n)
                .and_then(|t| serde_json::from_str(t).ok())
                .ok_or_else(|| {
                    bad(
                        path,
                        format!("no shipped case named {n:?} (GET /cases lists them)"),
                    )
                }),
            Value::Object(_) => Ok(v.clone()),
            other => Err(bad(
                path,
                format!("must be a case object or a shipped case's name, got {other}"),
            )),
        }
    };
    let (field, members) = match (o.get("cases"), o.get("case"), o.get("vary")) {
        (Some(Value::Array(cs)), None, None) => {
            let m = cs
                .iter()
                .enumerate()
                .map(|(i, c)| Ok((shipped(c, &format!("cases[{i}]"))?, Value::Null)))
                .collect::<Result<Vec<_>, Problem>>()?;
            (None, m)
        }
        (Some(_), None, None) => return Err(bad("cases", "must be an array of cases".into())),
        (None, Some(c), Some(vary)) => {
            let base = shipped(c, "case")?;
            let field = vary
                .get("field")
                .and_then(Value::as_str)
                .ok_or_else(|| bad("vary.field", "must be a dotted field path, e.g. resolution.nx".into()))?
                .to_owned();
            let values = vary
                .get("values")
                .and_then(Value::as_array)
                .ok_or_else(|| bad("vary.values", "must be an array of values for vary.field".into()))?;
            if let Some(Value::Object(v)) = Some(vary) {
                if let Some(k) = v.keys().find(|k| !matches!(k.as_str(), "field" | "values")) {
                    return Err(bad(&format!("vary.{k}"), "unknown field; vary has field and values".into()));
                }
            }
            let mut m = Vec::with_capacity(values.len());
            for (i, v) in values.iter().enumerate() {
                let mut c = base.clone();
                set_path(&mut c, &field, v.clone())
                    .map_err(|e| bad(&format!("vary.values[{i}]"), e))?;
                m.push((c, v.clone()));
            }
            (Some(field), m)
        }
        (None, Some(_), None) => return Err(bad("vary", "is required with case (or give cases, a list)".into())),
        _ => {
            return Err(bad(
                "",
                "give either cases (a list of cases) or case and vary (one case, one field, a list of values)".into(),
            ))
        }
    };
    if members.is_empty() || members.len() > MAX_MEMBERS {
        let path = if field.is_some() {
            "vary.values"
        } else {
            "cases"
        };
        return Err(bad(
            path,
            format!(
                "must have 1 to {MAX_MEMBERS} members, got {}",
                members.len()
            ),
        ));
    }
    let name = name.unwrap_or_else(|| match &field {
        Some(f) => format!(
            "{} over {f}",
            members[0]
                .0
                .get("name")
                .and_then(Value::as_str)
                .unwrap_or("case")
        ),
        None => format!("{} cases", members.len()),
    });
    Ok(Expanded {
        name,
        field,
        members,
    })
}

/// Submit a sweep: every member is checked, then all are queued at once (or none).
#[utoipa::path(post, path = "/sweeps", tag = "sweeps",
    request_body(content = Object, description = "`{\"name\"?, \"cases\": [case | shipped name, …]}` or `{\"name\"?, \"case\": case | shipped name, \"vary\": {\"field\": \"resolution.nx\", \"values\": [20, 40, 80]}}`", content_type = "application/json"),
    responses(
        (status = 201, description = "Queued: the sweep's status", body = SweepInfo,
            headers(("Location" = String, description = "/sweeps/{id}"))),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A member is invalid or over a limit; `errors[].path` names it (`cases[3].resolution`, `vary.values[2]: …`)", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "The queue cannot hold every member (see Retry-After)", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_sweep(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, Problem> {
    super::edge::require_json(&headers)?;
    let body = body.map_err(super::api::body_problem)?;
    let doc: Value = serde_json::from_slice(&body)
        .map_err(|e| Problem::new(P::MalformedJson, format!("invalid JSON: {e}")))?;
    let Expanded {
        name,
        field,
        members,
    } = expand(&doc)?;
    let mut cases = Vec::with_capacity(members.len());
    for (i, (c, _)) in members.iter().enumerate() {
        let at = match &field {
            Some(_) => format!("vary.values[{i}]"),
            None => format!("cases[{i}]"),
        };
        let bytes = serde_json::to_vec(c).map_err(Problem::internal)?;
        let prefix = |mut p: Problem| {
            p.detail = format!("{at}: {}", p.detail);
            for e in &mut p.errors {
                e.path = format!("{at}.{}", e.path);
            }
            p
        };
        let case = parse_submitted(&bytes, st.config.max_particles).map_err(prefix)?;
        within_disk_budget(&st, &case).await.map_err(prefix)?;
        cases.push(case);
    }
    disk_has_room(&st)?;
    let infos = st.mgr.submit_all(cases, &who)?;
    let rec = SweepRecord {
        id: Uuid::new_v4(),
        name,
        owner: who.owner().map(str::to_owned),
        created: Utc::now(),
        field,
        members: infos
            .iter()
            .zip(members)
            .map(|(i, (_, value))| Member {
                job: i.job_id,
                value,
            })
            .collect(),
    };
    st.mgr
        .store()
        .insert_sweep(&rec)
        .map_err(Problem::internal)?;
    let info = sweep_info(&st, &rec)?;
    let location = format!("/sweeps/{}", rec.id);
    let mut resp = (StatusCode::CREATED, Json(info)).into_response();
    if let Ok(v) = location.parse() {
        resp.headers_mut().insert(header::LOCATION, v);
    }
    Ok(resp)
}

fn sweep_info(st: &AppState, rec: &SweepRecord) -> Result<SweepInfo, Problem> {
    let mut jobs = Vec::with_capacity(rec.members.len());
    for m in &rec.members {
        let r = st.mgr.record(m.job)?;
        jobs.push(match r {
            Some(r) => MemberInfo {
                job_id: m.job,
                case: r.case_name,
                value: m.value.clone(),
                status: r.status,
                message: r.message,
                progress: r.progress,
            },
            // Never expected (jobs are not deleted); shown rather than hidden.
            None => MemberInfo {
                job_id: m.job,
                case: String::new(),
                value: m.value.clone(),
                status: JobStatus::Failed,
                message: Some("the job's record is missing".to_owned()),
                progress: 0,
            },
        });
    }
    let statuses: Vec<JobStatus> = jobs.iter().map(|j| j.status).collect();
    let mut counts = BTreeMap::new();
    for s in &statuses {
        *counts.entry(s.to_string()).or_insert(0) += 1;
    }
    let progress =
        (jobs.iter().map(|j| u64::from(j.progress)).sum::<u64>() / jobs.len().max(1) as u64) as u8;
    let base = format!("/sweeps/{}", rec.id);
    Ok(SweepInfo {
        sweep_id: rec.id,
        name: rec.name.clone(),
        field: rec.field.clone(),
        status: combined(&statuses),
        created: rfc3339(rec.created),
        counts,
        progress,
        jobs,
        links: vec![
            Link::new(
                base.clone(),
                "self",
                "application/json",
                "this sweep's status",
            ),
            Link::new(
                format!("{base}/table"),
                "describedby",
                "application/json",
                "every member's figures (?f=csv for CSV)",
            ),
        ],
    })
}

fn visible_sweep(st: &AppState, who: &Principal, id: &str) -> Result<SweepRecord, Problem> {
    let not_found = || Problem::new(P::NotFound, format!("no sweep {id}"));
    let id = Uuid::parse_str(id).map_err(|_| not_found())?;
    st.mgr
        .store()
        .get_sweep(id)
        .map_err(Problem::internal)?
        .filter(|r| who.may_see(r.owner.as_deref()))
        .ok_or_else(not_found)
}

/// A sweep's combined status and its members.
#[utoipa::path(get, path = "/sweeps/{id}", tag = "sweeps",
    params(("id" = Uuid, Path, description = "Sweep id")),
    responses(
        (status = 200, description = "The sweep", body = SweepInfo),
        (status = 404, description = "No such sweep", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_sweep(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
) -> Result<Json<SweepInfo>, Problem> {
    let rec = visible_sweep(&st, &who, &id)?;
    Ok(Json(sweep_info(&st, &rec)?))
}

/// The sweeps, newest first (at most 100).
#[utoipa::path(get, path = "/sweeps", tag = "sweeps",
    responses((status = 200, description = "`{\"sweeps\": [SweepInfo…]}`", body = Object)))]
pub async fn list_sweeps(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
) -> Result<Json<Value>, Problem> {
    let owner = (!who.sees_all()).then(|| who.owner().unwrap_or("").to_owned());
    let recs = st
        .mgr
        .store()
        .list_sweeps(owner.as_deref(), 100)
        .map_err(Problem::internal)?;
    let infos = recs
        .iter()
        .map(|r| sweep_info(&st, r))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Json(serde_json::json!({ "sweeps": infos })))
}

/// Dismiss every member of a sweep (as `DELETE /jobs/{id}` each).
#[utoipa::path(delete, path = "/sweeps/{id}", tag = "sweeps",
    params(("id" = Uuid, Path, description = "Sweep id")),
    responses(
        (status = 200, description = "Dismissed: the sweep's status", body = SweepInfo),
        (status = 404, description = "No such sweep", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn dismiss_sweep(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
) -> Result<Json<SweepInfo>, Problem> {
    let rec = visible_sweep(&st, &who, &id)?;
    for m in &rec.members {
        st.mgr.dismiss(m.job)?;
    }
    Ok(Json(sweep_info(&st, &rec)?))
}

/// The combined results table: one row per member, from its `summary.json` once it has one.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Table {
    pub columns: Vec<String>,
    /// One row per member, in the sweep's order; a cell is `null` where the member has no
    /// figure (not finished, or no such error).
    #[schema(value_type = Vec<Vec<Object>>)]
    pub rows: Vec<Vec<Value>>,
}

/// The table of members' figures: fixed columns, then every error name any member reports.
pub fn table(members: &[(MemberInfo, Option<crate::run::Summary>)], field: Option<&str>) -> Table {
    let errors: BTreeSet<String> = members
        .iter()
        .filter_map(|(_, s)| s.as_ref())
        .flat_map(|s| s.errors.keys().cloned())
        .collect();
    let mut columns: Vec<String> = [
        "jobID",
        "case",
        field.unwrap_or("value"),
        "status",
        "summary_status",
        "steps",
        "simulated_time",
        "wall_seconds",
        "particles",
        "particle_steps_per_second",
    ]
    .into_iter()
    .map(str::to_owned)
    .collect();
    columns.extend(errors.iter().cloned());
    let rows = members
        .iter()
        .map(|(m, s)| {
            let mut row = vec![
                Value::from(m.job_id.to_string()),
                Value::from(m.case.clone()),
                m.value.clone(),
                Value::from(m.status.to_string()),
            ];
            match s {
                Some(s) => {
                    row.extend([
                        Value::from(s.status.as_str()),
                        Value::from(s.steps),
                        Value::from(s.simulated_time),
                        Value::from(s.wall_seconds),
                        Value::from((s.particles.fluid + s.particles.boundary) as u64),
                        Value::from(s.particle_steps_per_second),
                    ]);
                    row.extend(
                        errors
                            .iter()
                            .map(|e| s.errors.get(e).map_or(Value::Null, |&v| Value::from(v))),
                    );
                }
                None => row.extend(std::iter::repeat_n(Value::Null, 6 + errors.len())),
            }
            row
        })
        .collect();
    Table { columns, rows }
}

/// RFC 4180 CSV of a table (numbers as JSON prints them, empty cells for `null`).
pub fn csv(t: &Table) -> String {
    let cell = |v: &Value| match v {
        Value::Null => String::new(),
        Value::String(s) if s.contains([',', '"', '\n']) => {
            format!("\"{}\"", s.replace('"', "\"\""))
        }
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let mut out = t.columns.join(",");
    out.push('\n');
    for r in &t.rows {
        out.push_str(&r.iter().map(cell).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    out
}

#[derive(Debug, Deserialize)]
pub struct TableQuery {
    f: Option<String>,
}

/// A sweep's combined results table, as JSON, or CSV with `?f=csv`.
#[utoipa::path(get, path = "/sweeps/{id}/table", tag = "sweeps",
    params(("id" = Uuid, Path, description = "Sweep id"), ("f" = Option<String>, Query, description = "`csv` for CSV")),
    responses(
        (status = 200, description = "The table", body = Table),
        (status = 404, description = "No such sweep", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_table(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
    Query(q): Query<TableQuery>,
) -> Result<Response, Problem> {
    let rec = visible_sweep(&st, &who, &id)?;
    let info = sweep_info(&st, &rec)?;
    let dirs: Vec<_> = info.jobs.iter().map(|m| st.mgr.job_dir(m.job_id)).collect();
    let ended: Vec<bool> = info
        .jobs
        .iter()
        .map(|m| matches!(m.status, JobStatus::Successful | JobStatus::Failed))
        .collect();
    // The summaries are read off the async threads (a sweep may have a thousand members).
    let summaries = tokio::task::spawn_blocking(move || {
        dirs.iter()
            .zip(ended)
            .map(|(d, ended)| {
                ended
                    .then(|| std::fs::read(d.join("summary.json")).ok())
                    .flatten()
                    .and_then(|b| serde_json::from_slice::<crate::run::Summary>(&b).ok())
            })
            .collect::<Vec<_>>()
    })
    .await
    .map_err(Problem::internal)?;
    let t = table(
        &info.jobs.into_iter().zip(summaries).collect::<Vec<_>>(),
        rec.field.as_deref(),
    );
    match q.f.as_deref() {
        None | Some("json") => Ok(Json(t).into_response()),
        Some("csv") => {
            Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv(&t)).into_response())
        }
        Some(other) => Err(Problem::new(
            P::InvalidParameter,
            format!("f: must be json or csv, got {other:?}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn combined_status_follows_the_members() {
        use JobStatus as S;
        assert_eq!(combined(&[S::Accepted, S::Accepted]), S::Accepted);
        assert_eq!(combined(&[S::Accepted, S::Successful]), S::Running);
        assert_eq!(combined(&[S::Running, S::Failed]), S::Running);
        assert_eq!(combined(&[S::Successful, S::Successful]), S::Successful);
        assert_eq!(
            combined(&[S::Successful, S::Failed, S::Dismissed]),
            S::Failed
        );
        assert_eq!(combined(&[S::Successful, S::Dismissed]), S::Dismissed);
    }

    #[test]
    fn a_vary_sweep_sets_the_field_in_every_member() {
        let Expanded {
            name,
            field,
            members: m,
        } = expand(&json!({
            "case": "heat_plate", "vary": { "field": "resolution.nx", "values": [10, 20, 40] }
        }))
        .unwrap();
        assert_eq!(field.as_deref(), Some("resolution.nx"));
        assert_eq!(name, "heat_plate over resolution.nx");
        let nx: Vec<_> = m
            .iter()
            .map(|(c, _)| c["resolution"]["nx"].clone())
            .collect();
        assert_eq!(nx, [json!(10), json!(20), json!(40)]);
        assert_eq!(m[2].1, json!(40));
    }

    #[test]
    fn bad_requests_name_the_field() {
        let path = |v: Value| match expand(&v) {
            Err(p) => p.errors[0].path.clone(),
            Ok(_) => panic!("{v} expanded"),
        };
        assert_eq!(
            path(json!({ "cases": [ "heat_plate", "no_such_case" ] })),
            "cases[1]"
        );
        assert_eq!(path(json!({ "case": "heat_plate" })), "vary");
        assert_eq!(
            path(json!({ "case": "heat_plate", "vary": { "field": "name.x", "values": [1] } })),
            "vary.values[0]"
        );
        assert_eq!(
            path(json!({ "case": "heat_plate", "vary": { "field": "a", "values": [] } })),
            "vary.values"
        );
        assert_eq!(path(json!({ "cases": [], "extra": 1 })), "extra");
    }

    #[test]
    fn the_table_has_a_column_per_error_and_csv_quotes() {
        let m = MemberInfo {
            job_id: Uuid::nil(),
            case: "a,b".into(),
            value: json!(20),
            status: JobStatus::Accepted,
            message: None,
            progress: 0,
        };
        let t = table(&[(m, None)], Some("resolution.nx"));
        assert_eq!(t.columns[2], "resolution.nx");
        assert_eq!(t.rows[0].len(), t.columns.len());
        let c = csv(&t);
        assert!(
            c.lines().nth(1).unwrap().contains("\"a,b\",20,accepted,,"),
            "{c}"
        );
    }
}
