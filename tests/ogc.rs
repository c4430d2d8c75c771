//! OGC API – Processes – Part 1: Core against a real server on a loopback port: landing page and
//! conformance, the process list and description, execution (the same job as `POST /jobs`),
//! bad execute requests named by path, unknown processes, and the job-list filters.

mod common;

use chrono::{DateTime, Utc};
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const OGC_EXC: &str = "http://www.opengis.net/def/exceptions/ogcapi-processes-1/1.0/";

fn hrefs_by_rel(v: &Value) -> Vec<(String, String)> {
    v["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            (
                l["rel"].as_str().unwrap().to_owned(),
                l["href"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

fn href(v: &Value, rel: &str) -> Option<String> {
    hrefs_by_rel(v)
        .into_iter()
        .find(|(r, _)| r == rel)
        .map(|(_, h)| h)
}

async fn jobs<Q: serde::Serialize + ?Sized>(s: &TestServer, query: &Q) -> reqwest::Response {
    s.http
        .get(s.url("/jobs"))
        .query(query)
        .send()
        .await
        .unwrap()
}

/// The job ids a filtered job list returns, newest first.
async fn job_ids<Q: serde::Serialize + std::fmt::Debug + ?Sized>(
    s: &TestServer,
    query: &Q,
) -> Vec<String> {
    let r = jobs(s, query).await;
    assert_eq!(r.status(), 200, "{query:?}");
    let v: Value = r.json().await.unwrap();
    let ids: Vec<String> = v["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["jobID"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(v["numberMatched"], ids.len(), "{query:?}: {v}");
    ids
}

async fn execute(s: &TestServer, body: &Value, prefer: Option<&str>) -> reqwest::Response {
    let mut r = s
        .http
        .post(s.url("/processes/tait-sph/execution"))
        .header("content-type", "application/json")
        .body(body.to_string());
    if let Some(p) = prefer {
        r = r.header("prefer", p);
    }
    r.send().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn landing_page_links_every_required_resource_and_each_link_answers() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let landing = s.get_json("/").await;
    for (rel, want) in [
        ("self", "/"),
        ("service-desc", "/openapi.json"),
        (
            "http://www.opengis.net/def/rel/ogc/1.0/conformance",
            "/conformance",
        ),
        (
            "http://www.opengis.net/def/rel/ogc/1.0/processes",
            "/processes",
        ),
        ("http://www.opengis.net/def/rel/ogc/1.0/job-list", "/jobs"),
    ] {
        assert_eq!(href(&landing, rel).as_deref(), Some(want), "{rel}");
    }
    // service-doc is not served, so not linked.
    assert_eq!(href(&landing, "service-doc"), None);
    for (rel, h) in hrefs_by_rel(&landing) {
        assert_eq!(s.get(&h).await.status(), 200, "{rel} -> {h}");
    }
    let conf = s.get_json("/conformance").await;
    let classes: Vec<&str> = conf["conformsTo"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    let base = "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/";
    for c in [
        "core",
        "ogc-process-description",
        "json",
        "job-list",
        "dismiss",
    ] {
        assert!(classes.contains(&format!("{base}{c}").as_str()), "{c}");
    }
    // Not implemented, so not claimed: no HTML, OpenAPI 3.1 rather than 3.0, no callbacks.
    for c in ["html", "oas30", "callback"] {
        assert!(!classes.contains(&format!("{base}{c}").as_str()), "{c}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn process_list_and_description_describe_tait_sph_with_the_case_schema() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let list = s.get_json("/processes").await;
    assert_eq!(href(&list, "self").as_deref(), Some("/processes"));
    let procs = list["processes"].as_array().unwrap();
    assert_eq!(procs.len(), 1);
    let p = &procs[0];
    assert_eq!(p["id"], "tait-sph");
    assert_eq!(p["title"], "Run an SPH case");
    assert_eq!(p["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(p["jobControlOptions"], json!(["async-execute", "dismiss"]));
    assert_eq!(p["outputTransmission"], json!(["reference"]));
    assert_eq!(href(p, "self").as_deref(), Some("/processes/tait-sph"));
    assert_eq!(
        href(p, "http://www.opengis.net/def/rel/ogc/1.0/execute").as_deref(),
        Some("/processes/tait-sph/execution")
    );
    assert_eq!(
        s.get_json("/processes?limit=1").await["processes"],
        list["processes"]
    );
    for bad in ["0", "10001", "x"] {
        let v = problem(
            s.get(&format!("/processes?limit={bad}")).await,
            400,
            "invalid-parameter",
        )
        .await;
        assert_eq!(v["errors"][0]["path"], "limit");
    }

    let d = s.get_json("/processes/tait-sph").await;
    for k in [
        "id",
        "version",
        "title",
        "jobControlOptions",
        "outputTransmission",
    ] {
        assert_eq!(d[k], p[k], "{k}");
    }
    let input = &d["inputs"]["case"];
    assert_eq!(
        (input["minOccurs"].clone(), input["maxOccurs"].clone()),
        (json!(1), json!(1))
    );
    // The input's schema is the case schema, the same as the checked-in api/case.schema.json.
    assert_eq!(input["schema"], tait::cases::case_schema());
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("api/case.schema.json");
    let checked_in: Value = serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
    assert_eq!(input["schema"], checked_in);
    assert_eq!(d["inputs"].as_object().unwrap().len(), 1);
    let outputs: Vec<&str> = d["outputs"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(outputs.len(), 5, "{outputs:?}");
    for o in d["outputs"].as_object().unwrap().values() {
        assert_eq!(o["schema"]["type"], "string");
        assert!(o["schema"]["contentMediaType"].is_string());
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_process_is_ogc_no_such_process() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let body = json!({ "inputs": { "case": heat_plate() } });
    let kind = format!("{OGC_EXC}no-such-process");
    let v = problem(s.get("/processes/nope").await, 404, "no-such-process").await;
    assert_eq!(v["type"], kind);
    assert_eq!(v["instance"], "/processes/nope");
    let r = s.post("/processes/nope/execution", body.to_string()).await;
    assert_eq!(problem(r, 404, "no-such-process").await["type"], kind);
    // Nothing was queued.
    assert_eq!(s.get_json("/jobs").await["numberMatched"], 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn execute_creates_the_same_job_as_post_jobs_and_answers_201_with_location() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let case = heat_plate();
    let via_jobs = s.submit(&case).await;

    let r = execute(
        &s,
        &json!({ "inputs": { "case": case } }),
        Some("respond-async"),
    )
    .await;
    assert_eq!(r.status(), 201);
    assert_eq!(r.headers()["preference-applied"], "respond-async");
    let location = r.headers()["location"].to_str().unwrap().to_owned();
    let info: Value = r.json().await.unwrap();
    let id = info["jobID"].as_str().unwrap().to_owned();
    assert_eq!(location, format!("/jobs/{id}"));
    assert_eq!(info["type"], "process");
    assert_eq!(info["processID"], "tait-sph");
    assert_eq!(info["status"], "accepted");
    assert_eq!(info["case"], "heat_plate");

    // A qualified value, and no Prefer header: an async-only process still answers
    // asynchronously (/req/core/process-execute-default-execution-mode), without
    // Preference-Applied.
    let qualified = json!({
        "inputs": { "case": { "value": case, "mediaType": "application/json" } },
        "outputs": { "summary": { "transmissionMode": "reference" } },
        "response": "document",
    });
    let r = execute(&s, &qualified, None).await;
    assert_eq!(r.status(), 201);
    assert!(r.headers().get("preference-applied").is_none());
    let id2 = r.json::<Value>().await.unwrap()["jobID"]
        .as_str()
        .unwrap()
        .to_owned();

    let desc = s.get_json("/processes/tait-sph").await;
    let mut finals = Vec::new();
    for j in [&via_jobs, &id, &id2] {
        s.wait_status(j, "successful", Duration::from_secs(120))
            .await;
        let files = s.get_json(&format!("/jobs/{j}/results")).await;
        let names: Vec<&str> = files["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["name"].as_str().unwrap())
            .collect();
        // Every described output is a file of the results folder.
        for (out, d) in desc["outputs"].as_object().unwrap() {
            let file = d["title"].as_str().unwrap().replace("{case}", "heat_plate");
            assert!(
                names.contains(&file.as_str()),
                "output {out}: {file} not in {names:?}"
            );
        }
        let case_json = s
            .get(&format!("/jobs/{j}/results/case.json"))
            .await
            .text()
            .await
            .unwrap();
        let fin = s.get_json(&format!("/jobs/{j}/results/final.json")).await;
        finals.push((case_json, fin));
    }
    // The same job: the case as run is the same, byte for byte; so are the particles laid
    // out, and the temperatures agree to 1e-6 °C (the steady solve stops at a 1e-9 residual;
    // jobs running side by side may split the solver's sums differently, so exact equality
    // of the last bits is not promised).
    for (case_json, fin) in &finals[1..] {
        assert_eq!(case_json, &finals[0].0);
        let (p, p0) = (&fin["particles"], &finals[0].1["particles"]);
        assert_eq!(p["x"], p0["x"]);
        assert_eq!(p["y"], p0["y"]);
        let (t, t0) = (p["T"].as_array().unwrap(), p0["T"].as_array().unwrap());
        assert_eq!(t.len(), t0.len());
        for (a, b) in t.iter().zip(t0) {
            assert!((a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-6);
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_execute_requests_name_the_member_at_fault_and_queue_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let case = heat_plate();
    let mut bad_case = case.clone();
    bad_case["physics"]["heat"]["material"]["conductivity"] = json!(-1.0);
    let mut unknown_field = case.clone();
    unknown_field["bogus"] = json!(1);
    let mut huge = case.clone();
    huge["resolution"] = json!({ "nx": 2000 });

    let r = s.post("/processes/tait-sph/execution", "{not json").await;
    problem(r, 400, "malformed-json").await;

    for (body, status, kind, path) in [
        (json!([]), 400, "invalid-execute-request", "(root)"),
        (json!({}), 400, "invalid-execute-request", "inputs"),
        (
            json!({ "inputs": [] }),
            400,
            "invalid-execute-request",
            "inputs",
        ),
        (
            json!({ "inputs": {} }),
            400,
            "invalid-execute-request",
            "inputs.case",
        ),
        (
            json!({ "inputs": { "case": 3 } }),
            400,
            "invalid-execute-request",
            "inputs.case",
        ),
        (
            json!({ "inputs": { "case": [case] } }),
            400,
            "invalid-execute-request",
            "inputs.case",
        ),
        (
            json!({ "inputs": { "case": { "href": "http://example.com/case.json" } } }),
            400,
            "invalid-execute-request",
            "inputs.case",
        ),
        (
            json!({ "inputs": { "case": { "value": case, "mediaType": "text/csv" } } }),
            400,
            "invalid-execute-request",
            "inputs.case.mediaType",
        ),
        (
            json!({ "inputs": { "case": case, "mesh": 1 } }),
            400,
            "invalid-execute-request",
            "inputs.mesh",
        ),
        (
            json!({ "inputs": { "case": case }, "outputs": { "movie": {} } }),
            400,
            "invalid-execute-request",
            "outputs.movie",
        ),
        (
            json!({ "inputs": { "case": case }, "outputs": { "final": { "transmissionMode": "value" } } }),
            400,
            "invalid-execute-request",
            "outputs.final.transmissionMode",
        ),
        (
            json!({ "inputs": { "case": case }, "response": "sync" }),
            400,
            "invalid-execute-request",
            "response",
        ),
        (
            json!({ "inputs": { "case": case }, "subscriber": { "successUri": "http://example.com/" } }),
            400,
            "invalid-execute-request",
            "subscriber",
        ),
        (
            json!({ "inputs": { "case": case }, "mode": "async" }),
            400,
            "invalid-execute-request",
            "mode",
        ),
        (
            json!({ "inputs": { "case": bad_case } }),
            422,
            "invalid-case",
            "inputs.case.physics.heat.material.conductivity",
        ),
        (
            json!({ "inputs": { "case": { "value": bad_case } } }),
            422,
            "invalid-case",
            "inputs.case.value.physics.heat.material.conductivity",
        ),
        (
            json!({ "inputs": { "case": unknown_field } }),
            422,
            "invalid-case",
            "inputs.case.bogus",
        ),
        (
            json!({ "inputs": { "case": huge } }),
            422,
            "too-many-particles",
            "inputs.case.resolution",
        ),
    ] {
        let r = execute(&s, &body, Some("respond-async")).await;
        let v = problem(r, status, kind).await;
        assert_eq!(v["errors"][0]["path"], path, "{body}: {v}");
        let detail = v["detail"].as_str().unwrap();
        assert!(detail.starts_with(&format!("{path}: ")), "{detail}");
        // Positions would point into the re-encoded case, not into what the client sent.
        assert!(!detail.contains(" at line "), "{detail}");
    }
    assert_eq!(s.get_json("/jobs").await["numberMatched"], 0);
}

fn created(info: &Value) -> DateTime<Utc> {
    DateTime::parse_from_rfc3339(info["created"].as_str().unwrap())
        .unwrap()
        .with_timezone(&Utc)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn job_list_filters_by_created_duration_process_and_type_and_links_keep_them() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let a = s.submit(&heat_plate()).await;
    let a_info = s
        .wait_status(&a, "successful", Duration::from_secs(120))
        .await;
    // b is created at a later millisecond than a (created is shown to the millisecond).
    while Utc::now() <= created(&a_info) + chrono::Duration::milliseconds(2) {
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let b = s.submit(&heat_plate()).await;
    let b_info = s
        .wait_status(&b, "successful", Duration::from_secs(120))
        .await;
    let (ta, tb) = (
        a_info["created"].as_str().unwrap(),
        b_info["created"].as_str().unwrap(),
    );
    assert!(created(&a_info) < created(&b_info));

    // datetime on `created`, bounds included.
    assert_eq!(
        job_ids(&s, &[("datetime", &format!("{tb}/.."))]).await,
        vec![b.clone()]
    );
    assert_eq!(
        job_ids(&s, &[("datetime", &format!("/{tb}"))]).await,
        vec![b.clone(), a.clone()]
    );
    assert_eq!(
        job_ids(&s, &[("datetime", &format!("../{ta}"))]).await,
        vec![a.clone()]
    );
    assert_eq!(job_ids(&s, &[("datetime", ta)]).await, vec![a.clone()]);
    assert_eq!(
        job_ids(&s, &[("datetime", &format!("{ta}/{tb}"))]).await,
        vec![b.clone(), a.clone()]
    );
    // The same instant in another offset.
    let ta_plus2 = (created(&a_info) + chrono::Duration::hours(2))
        .format("%Y-%m-%dT%H:%M:%S%.3f+02:00")
        .to_string();
    assert_eq!(
        job_ids(&s, &[("datetime", &ta_plus2)]).await,
        vec![a.clone()]
    );
    // Before both.
    let before = (created(&a_info) - chrono::Duration::seconds(1)).to_rfc3339();
    assert!(job_ids(&s, &[("datetime", &format!("../{before}"))])
        .await
        .is_empty());

    // processID and type: every job here is a `process` job of `tait-sph`.
    assert_eq!(
        job_ids(&s, &[("processID", "tait-sph")]).await,
        vec![b.clone(), a.clone()]
    );
    assert_eq!(
        job_ids(&s, &[("processID", "other"), ("processID", "tait-sph")]).await,
        vec![b.clone(), a.clone()]
    );
    assert!(job_ids(&s, &[("processID", "other")]).await.is_empty());
    assert_eq!(
        job_ids(&s, &[("type", "process")]).await,
        vec![b.clone(), a.clone()]
    );
    assert!(job_ids(&s, &[("type", "wps")]).await.is_empty());

    // Duration: the heat plate solves directly in milliseconds. A long job that has been
    // running for over a second is the only one with minDuration=1, and the only one
    // maxDuration=1 leaves out.
    let long = s.submit(&long_case()).await;
    s.wait_status(&long, "running", Duration::from_secs(60))
        .await;
    let t0 = std::time::Instant::now();
    while job_ids(&s, &[("minDuration", "1")]).await != vec![long.clone()] {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "long job never reached 1 s"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(
        job_ids(&s, &[("maxDuration", "1")]).await,
        vec![b.clone(), a.clone()]
    );
    assert_eq!(
        job_ids(&s, &[("minDuration", "0")]).await,
        vec![long.clone(), b.clone(), a.clone()]
    );
    assert_eq!(
        job_ids(&s, &[("minDuration", "0"), ("status", "successful")]).await,
        vec![b.clone(), a.clone()]
    );
    // A queued job has no duration: left out whenever a duration bound is given.
    let queued_a = s.submit(&long_case()).await;
    let queued_b = s.submit(&long_case()).await;
    let queued = s.submit(&long_case()).await;
    s.wait_status(&queued, "accepted", Duration::from_secs(5))
        .await;
    let with_duration = job_ids(&s, &[("minDuration", "0")]).await;
    assert!(!with_duration.contains(&queued), "{with_duration:?}");
    for j in [&long, &queued_a, &queued_b, &queued] {
        s.http
            .delete(s.url(&format!("/jobs/{j}")))
            .send()
            .await
            .unwrap();
    }

    // `self` always; paging links keep every filter.
    let v = s.get_json("/jobs").await;
    assert_eq!(href(&v, "self").as_deref(), Some("/jobs?limit=50&offset=0"));
    let q = [
        ("datetime", format!("{ta}/{tb}")),
        ("status", "successful".to_owned()),
        ("limit", "1".to_owned()),
    ];
    let first: Value = s
        .http
        .get(s.url("/jobs"))
        .query(&q)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(first["jobs"][0]["jobID"], b.as_str());
    assert_eq!(first["numberMatched"], 2);
    let next = href(&first, "next").unwrap();
    let second = s.get_json(&next).await;
    assert_eq!(second["jobs"][0]["jobID"], a.as_str());
    assert_eq!(second["numberMatched"], 2, "the filter was lost: {next}");
    assert_eq!(href(&second, "self").unwrap(), next);
    assert_eq!(href(&second, "next"), None);
    let prev = href(&second, "prev").unwrap();
    assert_eq!(href(&s.get_json(&prev).await, "self").unwrap(), prev);
    assert_eq!(href(&first, "self").unwrap(), prev);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_job_list_parameters_are_400_naming_the_parameter() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    for (query, name) in [
        (vec![("datetime", "yesterday")], "datetime"),
        (vec![("datetime", "../..")], "datetime"),
        (
            vec![("datetime", "2026-01-02T00:00:00Z/2026-01-01T00:00:00Z")],
            "datetime",
        ),
        (vec![("minDuration", "-1")], "minDuration"),
        (vec![("maxDuration", "ten")], "maxDuration"),
        (
            vec![("minDuration", "5"), ("maxDuration", "1")],
            "minDuration",
        ),
        (vec![("status", "done")], "status"),
        (vec![("limit", "0")], "limit"),
        (vec![("limit", "1"), ("limit", "2")], "limit"),
    ] {
        let v = problem(jobs(&s, &query).await, 400, "invalid-parameter").await;
        assert_eq!(v["errors"][0]["path"], name, "{query:?}: {v}");
    }
}
