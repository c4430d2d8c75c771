//! The OpenAPI 3.1 document, generated from the handlers (utoipa) with the case schema
//! (`tait::cases::case_schema`) merged in as `#/components/schemas/Case`. Checked in at
//! `api/openapi.json`; `tests/api_jobs.rs` fails when the file is stale
//! (`TAIT_UPDATE_API=1 cargo test --test api_jobs openapi` rewrites it).

use super::model::{
    CaseEntry, CaseList, JobList, JobStatus, Link, Metrics, Particles, ResultFile, ResultList,
    StatusInfo,
};
use super::problem::{FieldProblem, Problem};
use super::{api, processes};
use serde_json::{json, Value};
use utoipa::OpenApi;

#[derive(OpenApi)]
#[openapi(
    info(
        title = "Tait",
        description = "Runs Smoothed Particle Hydrodynamics simulations as jobs. OGC API – Processes – Part 1: Core (one process, tait-sph; job list; dismiss); deviations in api/README.md. Live stream: GET /jobs/{id}/stream (WebSocket, api/ws-protocol.md).",
        license(name = "MIT OR Apache-2.0")
    ),
    paths(
        api::landing, api::conformance, api::healthz, api::metrics, api::openapi_json,
        api::list_cases, api::get_case, api::check_case,
        api::create_job, api::list_jobs, api::get_job, api::dismiss_job, api::stop_job,
        api::continue_job,
        api::list_results, api::get_result,
        super::replay::list_snapshots, super::replay::get_snapshot,
        super::web::app_file,
        super::sweeps::create_sweep, super::sweeps::list_sweeps, super::sweeps::get_sweep,
        super::sweeps::dismiss_sweep, super::sweeps::get_table,
        processes::list_processes, processes::describe_process, processes::execute,
    ),
    components(schemas(
        StatusInfo, JobStatus, Metrics, Particles, Link, JobList, ResultFile, ResultList,
        CaseEntry, CaseList, Problem, FieldProblem,
        super::replay::SnapshotEntry, super::replay::SnapshotList,
        super::sweeps::SweepInfo, super::sweeps::MemberInfo, super::sweeps::Table,
    )),
    tags(
        (name = "processes", description = "OGC API – Processes: the process list, its description, execution"),
        (name = "jobs", description = "Submit, follow and dismiss simulation jobs"),
        (name = "results", description = "Result files of finished jobs"),
        (name = "sweeps", description = "Many jobs as one request: a list of cases, or one field over a list of values; one combined status and results table"),
        (name = "cases", description = "Shipped cases and validation"),
        (name = "service", description = "Health, metrics, API description"),
    )
)]
struct ApiDoc;

/// Rewrites `#/$defs/X` references to `#/components/schemas/X`.
fn rewrite_refs(v: &mut Value) {
    match v {
        Value::Object(m) => {
            if let Some(Value::String(r)) = m.get_mut("$ref") {
                if let Some(name) = r.strip_prefix("#/$defs/") {
                    *r = format!("#/components/schemas/{name}");
                }
            }
            m.values_mut().for_each(rewrite_refs);
        }
        Value::Array(a) => a.iter_mut().for_each(rewrite_refs),
        _ => {}
    }
}

/// The full OpenAPI document.
pub fn document() -> Value {
    let mut doc = serde_json::to_value(ApiDoc::openapi()).unwrap_or(Value::Null);
    doc["info"]["version"] = json!(env!("CARGO_PKG_VERSION"));
    let mut case = crate::cases::case_schema();
    rewrite_refs(&mut case);
    let schemas = &mut doc["components"]["schemas"];
    if let Some(Value::Object(defs)) = case.as_object_mut().and_then(|c| c.remove("$defs")) {
        for (name, s) in defs {
            assert!(
                schemas.get(&name).is_none(),
                "case schema type {name} clashes with an API type"
            );
            schemas[name] = s;
        }
    }
    if let Some(c) = case.as_object_mut() {
        c.remove("$schema");
    }
    schemas["Case"] = case;
    for path in ["/jobs", "/cases/check"] {
        doc["paths"][path]["post"]["requestBody"]["content"]["application/json"]["schema"] =
            json!({ "$ref": "#/components/schemas/Case" });
    }
    // The execute request of OGC API – Processes (execute.yaml) for the one input, `case`.
    doc["paths"]["/processes/{processID}/execution"]["post"]["requestBody"]["content"]
        ["application/json"]["schema"] = json!({
        "type": "object",
        "required": ["inputs"],
        "additionalProperties": false,
        "properties": {
            "inputs": {
                "type": "object",
                "required": ["case"],
                "additionalProperties": false,
                "properties": {
                    "case": {
                        "oneOf": [
                            { "$ref": "#/components/schemas/Case" },
                            {
                                "type": "object",
                                "description": "A qualified value",
                                "required": ["value"],
                                "properties": {
                                    "value": { "$ref": "#/components/schemas/Case" },
                                    "mediaType": { "type": "string", "enum": ["application/json"] },
                                    "encoding": { "type": "string" },
                                    "schema": {}
                                },
                                "additionalProperties": false
                            }
                        ]
                    }
                }
            },
            "outputs": {
                "type": "object",
                "description": "Outputs to return (all are produced anyway)",
                "propertyNames": { "enum": processes::OUTPUTS.iter().map(|o| o.0).collect::<Vec<_>>() },
                "additionalProperties": {
                    "type": "object",
                    "properties": {
                        "format": { "type": "object" },
                        "transmissionMode": { "type": "string", "enum": ["reference"] }
                    }
                }
            },
            "response": { "type": "string", "enum": ["raw", "document"] }
        }
    });
    doc["paths"]["/cases/{name}"]["get"]["responses"]["200"]["content"]["application/json"]
        ["schema"] = json!({ "$ref": "#/components/schemas/Case" });
    // The WebSocket stream cannot be described by OpenAPI beyond its upgrade request.
    doc["paths"]["/jobs/{id}/stream"] = json!({
        "get": {
            "tags": ["jobs"],
            "summary": "Live stream of a job (WebSocket upgrade; protocol in api/ws-protocol.md)",
            "operationId": "stream",
            "parameters": [
                { "name": "id", "in": "path", "required": true, "schema": { "type": "string", "format": "uuid" } },
                { "name": "since", "in": "query", "required": false, "description": "Resume after this sequence number", "schema": { "type": "integer", "minimum": 0 } },
                { "name": "max_points", "in": "query", "required": false, "description": "Snapshot point budget (default 5000, at most 100000)", "schema": { "type": "integer", "minimum": 1 } },
                { "name": "fields", "in": "query", "required": false, "description": "Comma-separated snapshot fields (default all)", "schema": { "type": "string" } },
                { "name": "format", "in": "query", "required": false, "description": "Snapshot encoding", "schema": { "type": "string", "enum": ["json", "binary"] } }
            ],
            "responses": {
                "101": { "description": "Switching to the WebSocket protocol" },
                "404": { "description": "No such job", "content": { "application/problem+json": { "schema": { "$ref": "#/components/schemas/Problem" } } } }
            }
        }
    });
    edge_responses(&mut doc);
    doc
}

/// What the edge (`service::edge`, `service::auth`, `service::listen`) answers for any
/// operation, before or around its handler: the bearer-token scheme and its 401, the request
/// timeout's 408, 415 for a body that is not JSON, 429 for a token's job quota, 503 at the
/// connection cap or while stopping.
fn edge_responses(doc: &mut Value) {
    let problem = |d: &str| {
        json!({ "description": d, "content": { "application/problem+json": {
            "schema": { "$ref": "#/components/schemas/Problem" } } } })
    };
    doc["components"]["securitySchemes"]["bearer"] = json!({
        "type": "http",
        "scheme": "bearer",
        "description": "An API token (`tait token create`), as `Authorization: Bearer TOKEN` or `?access_token=TOKEN`. Needed only when the server has tokens (or TAIT_ADMIN_TOKEN); without, every request is anonymous."
    });
    let Some(paths) = doc["paths"].as_object_mut() else {
        return;
    };
    for (path, item) in paths.iter_mut() {
        let Some(ops) = item.as_object_mut() else {
            continue;
        };
        for (method, op) in ops.iter_mut() {
            let has_body = op.get("requestBody").is_some();
            let responses = &mut op["responses"];
            let mut add = |code: &str, v: Value| {
                if responses.get(code).is_none() {
                    responses[code] = v;
                }
            };
            if path != "/healthz" {
                add("401", problem("An API token is needed, or the one sent is unknown or revoked (`WWW-Authenticate` says which)"));
            }
            add(
                "408",
                problem("The request (body and handler) took longer than the request timeout"),
            );
            add("503", problem("The server is at its connection cap (in all or for this client address), or stopping"));
            if method == "post" && has_body {
                add("415", problem("The body is not `application/json`"));
            }
            if method == "post" && (path == "/jobs" || path.ends_with("/execution")) {
                add(
                    "429",
                    problem("This token's limit of running or queued jobs is reached"),
                );
            }
            if path != "/healthz" {
                op["security"] = json!([{ "bearer": [] }, {}]);
            }
        }
    }
}

/// The document as checked in: pretty JSON with a final newline.
pub fn document_text() -> String {
    let mut s = serde_json::to_string_pretty(&document()).unwrap_or_default();
    s.push('\n');
    s
}
