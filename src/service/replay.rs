//! Stored snapshots of a finished job, for replay in the browser: `GET /jobs/{id}/snapshots`
//! (the job's VTK time series) and `GET /jobs/{id}/snapshots/{index}` (one of them as a binary
//! frame in the stream's layout, `api/ws-protocol.md`).
//!
//! The series is the job's `<case>.pvd`. When VTK output is split into `<case>.pvd` (fluid)
//! and `<case>_boundary.pvd` (walls, ghosts), the fluid series is listed and each frame merges
//! the boundary file at the same index, its particles marked `kind` 1.

use super::api::{job_id, visible_record};
use super::auth::Principal;
use super::model::JobStatus;
use super::observe::{decimate, SNAPSHOT_CAP};
use super::problem::{Kind as P, Problem};
use super::AppState;
use crate::io::vtk::{read_pvd, read_vtu, vtu_step};
use crate::sph::snapshot::{ParticleKind, Snapshot};
use axum::extract::rejection::QueryRejection;
use axum::extract::{Extension, Path, Query, State};
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use std::path::{Path as FsPath, PathBuf};
use utoipa::{IntoParams, ToSchema};
use uuid::Uuid;

/// Largest `.vtu` read for a frame, bytes (a 100 000-particle fluid snapshot is ≈ 10 MB).
pub const MAX_VTU_BYTES: u64 = 256 << 20;

/// One stored snapshot.
#[derive(Debug, Clone, Serialize, ToSchema, PartialEq)]
pub struct SnapshotEntry {
    /// Position in the series, from 0.
    pub index: usize,
    pub step: u64,
    /// Simulated time, s (the `.pvd` timestep).
    pub time: f64,
    /// `GET` this for the frame.
    pub href: String,
}

/// `GET /jobs/{id}/snapshots`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SnapshotList {
    pub snapshots: Vec<SnapshotEntry>,
}

/// Query of one frame.
#[derive(Debug, Deserialize, IntoParams)]
pub struct FrameQuery {
    /// Point budget, 1–100 000 (default 100 000); particles are decimated evenly, as in the
    /// stream.
    pub max_points: Option<usize>,
    /// Comma-separated fields (default all).
    pub fields: Option<String>,
}

/// The fluid series `.pvd` of a results folder and, if present, the boundary one.
fn series(dir: &FsPath) -> Option<(PathBuf, Option<PathBuf>)> {
    let mut pvds: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "pvd"))
        .collect();
    pvds.sort();
    let fluid = pvds
        .iter()
        .find(|p| {
            !p.file_stem()
                .is_some_and(|s| s.to_string_lossy().ends_with("_boundary"))
        })?
        .clone();
    let stem = fluid.file_stem()?.to_string_lossy().into_owned();
    let boundary = dir.join(format!("{stem}_boundary.pvd"));
    Some((fluid, boundary.is_file().then_some(boundary)))
}

/// The entries of a job's series (empty without VTK output).
fn list(dir: &FsPath, id: Uuid) -> Result<Vec<SnapshotEntry>, String> {
    let Some((pvd, _)) = series(dir) else {
        return Ok(Vec::new());
    };
    let entries = read_pvd(&pvd).map_err(|e| e.to_string())?;
    Ok(entries
        .into_iter()
        .enumerate()
        .map(|(index, (time, file))| SnapshotEntry {
            index,
            step: crate::service::api::safe_path(dir, &file)
                .and_then(|p| vtu_step(&p).ok())
                .unwrap_or(0),
            time,
            href: format!("/jobs/{id}/snapshots/{index}"),
        })
        .collect())
}

/// Reads one `.vtu` of the series, refusing files over [`MAX_VTU_BYTES`].
fn read_one(dir: &FsPath, file: &str, kind: ParticleKind) -> Result<Snapshot, String> {
    let path = crate::service::api::safe_path(dir, file)
        .ok_or_else(|| format!("the series names a missing file {file:?}"))?;
    let len = std::fs::metadata(&path).map_err(|e| e.to_string())?.len();
    if len > MAX_VTU_BYTES {
        return Err(format!(
            "{file} is {len} bytes, over the {MAX_VTU_BYTES}-byte limit"
        ));
    }
    read_vtu(&path, kind).map_err(|e| e.to_string())
}

/// Appends `b`'s particles to `a`; a field `b` lacks is NaN there. If either is 3D the merged
/// one is (a file read back as 2D lies in the plane z = 0).
fn merge(mut a: Snapshot, b: Snapshot) -> Snapshot {
    let (na, nb) = (a.len(), b.len());
    if a.is_3d() || b.is_3d() {
        a.z.resize(na, 0.0);
        a.z.extend((0..nb).map(|i| b.z_of(i)));
    }
    for f in &mut a.fields {
        match b.field(&f.name) {
            Some(g) => f.values.extend_from_slice(&g.values),
            None => f.values.extend(std::iter::repeat_n(f64::NAN, nb)),
        }
    }
    a.x.extend(b.x);
    a.y.extend(b.y);
    a.kind.extend(b.kind);
    a
}

/// Snapshot `index` of the series: `Ok(None)` when there is no such index.
fn frame(dir: &FsPath, index: usize) -> Result<Option<Snapshot>, String> {
    let Some((pvd, boundary)) = series(dir) else {
        return Ok(None);
    };
    let entries = read_pvd(&pvd).map_err(|e| e.to_string())?;
    let Some((time, file)) = entries.get(index) else {
        return Ok(None);
    };
    let mut snap = read_one(dir, file, ParticleKind::Fluid)?;
    if let Some(bpvd) = boundary {
        let b = read_pvd(&bpvd).map_err(|e| e.to_string())?;
        if let Some((_, bfile)) = b.get(index) {
            snap = merge(snap, read_one(dir, bfile, ParticleKind::Boundary)?);
        }
    }
    snap.time = *time;
    Ok(Some(snap))
}

/// A finished job's results folder (as for `/results`: 404 while it runs, or not visible).
fn job_dir(st: &AppState, who: &Principal, id: Uuid) -> Result<PathBuf, Problem> {
    let rec = visible_record(st, who, id)?;
    match rec.status {
        JobStatus::Successful | JobStatus::Failed => Ok(st.mgr.job_dir(id)),
        s => Err(Problem::new(
            P::ResultNotReady,
            format!("job {id} is {s}; its snapshots are listed once it has finished"),
        )
        .with_instance(format!("/jobs/{id}/snapshots"))),
    }
}

/// The stored snapshots of a finished job (its VTK series; empty without `output.vtk`).
#[utoipa::path(get, path = "/jobs/{id}/snapshots", tag = "results",
    params(("id" = Uuid, Path, description = "Job id")),
    responses(
        (status = 200, description = "The job's stored snapshots, in time order (empty without VTK output)", body = SnapshotList),
        (status = 404, description = "No such job, or not finished", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn list_snapshots(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
) -> Result<Json<SnapshotList>, Problem> {
    let id = job_id(&id)?;
    let dir = job_dir(&st, &who, id)?;
    let snapshots = tokio::task::spawn_blocking(move || list(&dir, id))
        .await
        .map_err(Problem::internal)?
        .map_err(Problem::internal)?;
    Ok(Json(SnapshotList { snapshots }))
}

/// One stored snapshot as a binary frame in exactly the stream's layout (`api/ws-protocol.md`).
#[utoipa::path(get, path = "/jobs/{id}/snapshots/{index}", tag = "results",
    params(("id" = Uuid, Path, description = "Job id"),
           ("index" = usize, Path, description = "`index` from the snapshot list"),
           FrameQuery),
    responses(
        (status = 200, description = "One binary snapshot frame", content_type = "application/octet-stream"),
        (status = 400, description = "A bad query parameter (named)", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "No such job, not finished, or no such index", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_snapshot(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path((id, index)): Path<(String, String)>,
    q: Result<Query<FrameQuery>, QueryRejection>,
) -> Result<Response, Problem> {
    let id = job_id(&id)?;
    let Query(q) = q.map_err(|e| Problem::new(P::InvalidParameter, e.body_text()))?;
    let dir = job_dir(&st, &who, id)?;
    let missing = || {
        Problem::new(
            P::NoSuchResult,
            format!("job {id} has no stored snapshot {index:?} (see /jobs/{id}/snapshots)"),
        )
        .with_instance(format!("/jobs/{id}/snapshots/{index}"))
    };
    let i: usize = index.parse().map_err(|_| missing())?;
    let max_points = q.max_points.unwrap_or(SNAPSHOT_CAP);
    if !(1..=SNAPSHOT_CAP).contains(&max_points) {
        return Err(Problem::new(
            P::InvalidParameter,
            format!("max_points: must be within 1..={SNAPSHOT_CAP}, got {max_points}"),
        ));
    }
    let fields: Option<Vec<String>> = q.fields.as_deref().map(|f| {
        f.split(',')
            .map(|s| s.trim().to_owned())
            .filter(|s| !s.is_empty())
            .collect()
    });
    let snap = tokio::task::spawn_blocking(move || frame(&dir, i))
        .await
        .map_err(Problem::internal)?
        .map_err(Problem::internal)?
        .ok_or_else(missing)?;
    if let Some(f) = &fields {
        if let Some(bad) = f.iter().find(|f| snap.field(f).is_none()) {
            let have: Vec<&str> = snap.fields.iter().map(|f| f.name.as_str()).collect();
            return Err(Problem::new(
                P::InvalidParameter,
                format!(
                    "fields: this snapshot has no field {bad:?}; it has {}",
                    have.join(", ")
                ),
            ));
        }
    }
    let total = snap.len();
    let s = decimate(&snap, max_points, fields.as_deref());
    let body = super::ws::encode_binary(id, 0, &s, total);
    Ok((
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/octet-stream"),
        )],
        body,
    )
        .into_response())
}
