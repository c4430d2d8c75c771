//! Stored snapshots replay: `GET /jobs/{id}/snapshots` lists the job's VTK series and
//! `GET /jobs/{id}/snapshots/{index}` answers one frame in the stream's binary layout, equal to
//! the `.vtu` (f32 of the f64 values); a bad index is a 404, a bad budget a 400; tokens guard it
//! like the results.

mod common;

use common::*;
use serde_json::{json, Value};
use std::path::Path;
use std::time::Duration;
use tait::io::vtk::{read_pvd, read_vtu};
use tait::sph::snapshot::ParticleKind;

/// Decodes one binary frame: header JSON and the f32 arrays by name.
fn decode(b: &[u8]) -> (Value, Vec<(String, Vec<f32>)>) {
    let h = u32::from_le_bytes(b[0..4].try_into().unwrap()) as usize;
    assert_eq!((4 + h) % 4, 0);
    let v: Value = serde_json::from_slice(&b[4..4 + h]).expect("header");
    let n = v["data"]["count"].as_u64().unwrap() as usize;
    let names: Vec<String> = v["data"]["arrays"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(b.len(), 4 + h + 4 * n * names.len(), "frame length");
    let body = &b[4 + h..];
    let arrays = names
        .into_iter()
        .enumerate()
        .map(|(a, name)| {
            let vals = (0..n)
                .map(|i| {
                    let o = 4 * (a * n + i);
                    f32::from_le_bytes(body[o..o + 4].try_into().unwrap())
                })
                .collect();
            (name, vals)
        })
        .collect();
    (v, arrays)
}

/// Every frame of a finished job equals its `.vtu` (as f32), and the list matches its `.pvd`.
async fn check_job(s: &TestServer, id: &str, job_dir: &Path, pvd: &str) -> usize {
    let list = s.get_json(&format!("/jobs/{id}/snapshots")).await;
    let list = list["snapshots"].as_array().expect("snapshots").clone();
    let entries = read_pvd(&job_dir.join(pvd)).expect("the job's .pvd");
    let bpvd = job_dir.join(pvd.replace(".pvd", "_boundary.pvd"));
    let boundary = bpvd
        .is_file()
        .then(|| read_pvd(&bpvd).expect("the boundary .pvd"));
    if let Some(b) = &boundary {
        assert_eq!(b.len(), entries.len(), "a boundary file per fluid file");
    }
    assert_eq!(list.len(), entries.len(), "one entry per .pvd DataSet");
    assert!(!list.is_empty());
    for (i, (e, (time, file))) in list.iter().zip(&entries).enumerate() {
        assert_eq!(e["index"], i);
        assert_eq!(e["time"].as_f64().unwrap(), *time);
        assert_eq!(e["href"], format!("/jobs/{id}/snapshots/{i}"));
        let mut vtu = read_vtu(&job_dir.join(file), ParticleKind::Fluid).expect("vtu");
        // A split output's walls (`<case>_boundary.pvd`) come in the same frame, after the
        // fluid, marked kind 1; a field the walls lack is NaN there.
        if let Some(b) = &boundary {
            let bvtu = read_vtu(&job_dir.join(&b[i].1), ParticleKind::Boundary).expect("vtu");
            let nb = bvtu.len();
            for f in &mut vtu.fields {
                match bvtu.fields.iter().find(|g| g.name == f.name) {
                    Some(g) => f.values.extend_from_slice(&g.values),
                    None => f.values.extend(std::iter::repeat_n(f64::NAN, nb)),
                }
            }
            vtu.x.extend(&bvtu.x);
            vtu.y.extend(&bvtu.y);
            vtu.z.extend(&bvtu.z);
            vtu.kind.extend(&bvtu.kind);
        }
        assert_eq!(e["step"].as_u64().unwrap(), vtu.step);
        let r = s.get(e["href"].as_str().unwrap()).await;
        assert_eq!(r.status(), 200);
        assert_eq!(r.headers()["content-type"], "application/octet-stream");
        let (v, arrays) = decode(&r.bytes().await.unwrap());
        assert_eq!(v["type"], "snapshot");
        assert_eq!(v["data"]["step"].as_u64().unwrap(), vtu.step);
        assert_eq!(v["data"]["count"].as_u64().unwrap() as usize, vtu.len());
        assert_eq!(v["data"]["total"].as_u64().unwrap() as usize, vtu.len());
        let get = |n: &str| &arrays.iter().find(|(a, _)| a == n).expect(n).1;
        let same = |a: &[f32], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(&x, &y)| x.to_bits() == (y as f32).to_bits() || (x.is_nan() && y.is_nan()))
        };
        assert!(
            same(get("x"), &vtu.x) && same(get("y"), &vtu.y),
            "positions"
        );
        // A 3D job's frames carry z right after y; a 2D job's have none.
        let names: Vec<&str> = arrays.iter().map(|(a, _)| a.as_str()).collect();
        if vtu.is_3d() {
            assert_eq!(&names[..3], ["x", "y", "z"]);
            assert!(same(get("z"), &vtu.z), "z");
        } else {
            assert!(!names.contains(&"z"), "a 2D frame has no z: {names:?}");
        }
        for f in &vtu.fields {
            assert!(same(get(&f.name), &f.values), "field {}", f.name);
        }
        let kinds: Vec<f64> = vtu
            .kind
            .iter()
            .map(|k| if *k == ParticleKind::Fluid { 0.0 } else { 1.0 })
            .collect();
        assert!(same(get("kind"), &kinds), "kind");
        assert!(
            kinds.contains(&1.0) && kinds.contains(&0.0),
            "walls and fluid"
        );
    }
    // Decimated like the stream, a subset of fields; bad requests named.
    let r = s
        .get(&format!("/jobs/{id}/snapshots/0?max_points=10"))
        .await;
    assert_eq!(r.status(), 200);
    let (v, _) = decode(&r.bytes().await.unwrap());
    assert_eq!(v["data"]["count"], 10);
    for bad in [
        format!("{}", list.len()),
        "99999".into(),
        "abc".into(),
        "-1".into(),
    ] {
        let r = s.get(&format!("/jobs/{id}/snapshots/{bad}")).await;
        assert_eq!(r.status(), 404, "index {bad}");
        let p: Value = r.json().await.unwrap();
        assert_eq!(p["type"], "urn:tait:problem:no-such-result");
    }
    for bad in [
        "max_points=0",
        "max_points=100001",
        "max_points=x",
        "fields=nope",
    ] {
        let r = s.get(&format!("/jobs/{id}/snapshots/0?{bad}")).await;
        assert_eq!(r.status(), 400, "{bad}");
        let p: Value = r.json().await.unwrap();
        assert_eq!(p["type"], "urn:tait:problem:invalid-parameter");
        let name = bad.split('=').next().unwrap();
        assert!(p["detail"].as_str().unwrap().contains(name), "{p}");
    }
    list.len()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[cfg_attr(debug_assertions, ignore)]
async fn stored_snapshots_replay_as_stream_frames() {
    let dir = tempfile::tempdir().unwrap();
    let s = TestServer::start(config(dir.path())).await;
    let heat = s.submit(&heat_plate()).await;
    let mut c: Value =
        serde_json::from_str(tait::cases::shipped::shipped("lid_driven_cavity").unwrap()).unwrap();
    c["resolution"]["nx"] = 16.into();
    c["run"]["t_end"] = 0.3.into();
    c["output"] = json!({ "snapshot_interval": 0.1, "residual_every": 100, "vtk": true });
    let cav = s.submit(&c).await;
    let mut novtk = heat_plate();
    novtk["output"]["vtk"] = false.into();
    let plain = s.submit(&novtk).await;
    let mut cube: Value =
        serde_json::from_str(tait::cases::shipped::shipped("heat_cube").unwrap()).unwrap();
    cube["resolution"]["nx"] = 6.into();
    let cube = s.submit(&cube).await;
    for id in [&heat, &cav, &plain, &cube] {
        s.wait_status(id, "successful", Duration::from_secs(120))
            .await;
    }
    let jobs = dir.path().join("jobs");
    assert!(check_job(&s, &heat, &jobs.join(&heat), "heat_plate.pvd").await >= 1);
    assert!(check_job(&s, &cav, &jobs.join(&cav), "lid_driven_cavity.pvd").await >= 3);
    assert!(check_job(&s, &cube, &jobs.join(&cube), "heat_cube.pvd").await >= 1);
    // Without VTK output: an empty list.
    assert_eq!(
        s.get_json(&format!("/jobs/{plain}/snapshots")).await,
        json!({ "snapshots": [] })
    );
    let r = s.get(&format!("/jobs/{plain}/snapshots/0")).await;
    assert_eq!(r.status(), 404);
    // Unknown job.
    let r = s
        .get("/jobs/00000000-0000-0000-0000-000000000000/snapshots")
        .await;
    assert_eq!(r.status(), 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stored_snapshots_need_a_token_like_results() {
    let dir = tempfile::tempdir().unwrap();
    let token = format!("tait_{}", "ab".repeat(32));
    let mut cfg = config(dir.path());
    cfg.admin_token = Some(token.clone());
    let s = TestServer::start(cfg).await;
    let auth = format!("Bearer {token}");
    let r = s
        .http
        .post(s.url("/jobs"))
        .header("content-type", "application/json")
        .header("authorization", &auth)
        .body(heat_plate().to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let id = r.json::<Value>().await.unwrap()["jobID"]
        .as_str()
        .unwrap()
        .to_owned();
    let t0 = std::time::Instant::now();
    loop {
        let v: Value = s
            .http
            .get(s.url(&format!("/jobs/{id}")))
            .header("authorization", &auth)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if v["status"] == "successful" {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "{v}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    for path in [
        format!("/jobs/{id}/snapshots"),
        format!("/jobs/{id}/snapshots/0"),
        format!("/jobs/{id}/results"),
    ] {
        assert_eq!(s.get(&path).await.status(), 401, "{path} without a token");
        let r = s
            .http
            .get(s.url(&path))
            .header("authorization", &auth)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{path} with the token");
        let r = s
            .http
            .get(s.url(&format!("{path}?access_token={token}")))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{path} with ?access_token=");
    }
    // The web app and its page load without one; the JSON landing page does not.
    assert_eq!(s.get("/app/app.js").await.status(), 200);
    let r = s
        .http
        .get(s.url("/"))
        .header("accept", "text/html,application/xhtml+xml,*/*;q=0.8")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/html"));
    assert!(r.headers()["content-security-policy"]
        .to_str()
        .unwrap()
        .contains("default-src 'self'"));
    assert_eq!(s.get("/").await.status(), 401);
}
