//! The service's wire types (status info, metrics, links, listings), shaped after OGC API –
//! Processes' `statusInfo`.

use chrono::{DateTime, SecondsFormat, Utc};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use utoipa::ToSchema;
use uuid::Uuid;

/// The one process this server offers (OGC API – Processes `processID`): run a case.
pub const PROCESS_ID: &str = "tait-sph";

/// A job's state (OGC `statusCode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
    /// Queued, not started.
    Accepted,
    Running,
    /// Converged or completed; results are complete.
    Successful,
    /// Diverged, could not be set up, panicked, or was interrupted by a restart.
    Failed,
    /// Cancelled by `DELETE /jobs/{id}`; its files are deleted.
    Dismissed,
}

impl JobStatus {
    pub const ALL: [JobStatus; 5] = [
        JobStatus::Accepted,
        JobStatus::Running,
        JobStatus::Successful,
        JobStatus::Failed,
        JobStatus::Dismissed,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Accepted => "accepted",
            JobStatus::Running => "running",
            JobStatus::Successful => "successful",
            JobStatus::Failed => "failed",
            JobStatus::Dismissed => "dismissed",
        }
    }

    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            JobStatus::Successful | JobStatus::Failed | JobStatus::Dismissed
        )
    }
}

impl std::fmt::Display for JobStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for JobStatus {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        JobStatus::ALL
            .into_iter()
            .find(|j| j.as_str() == s)
            .ok_or_else(|| {
                format!("unknown status {s:?}; expected accepted, running, successful, failed or dismissed")
            })
    }
}

/// Particle counts.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct Particles {
    /// Moving/inner particles.
    pub fluid: u64,
    /// Walls and ghosts.
    pub boundary: u64,
}

/// Live figures of a job (the latest the solver reported; at most ~0.1 s old).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct Metrics {
    /// Steps (or solver iterations) done.
    pub step: u64,
    /// Simulated time, s.
    pub simulated_time: f64,
    /// Last time step, s (0 for direct steady solves).
    pub dt: f64,
    /// The stability limit that set Δt (`conduction`, `cfl`, `viscous`, `force`, `output`,
    /// `end`; `steady` for direct solves).
    pub dt_limit: String,
    /// Latest residuals by name (dimensionless).
    pub residuals: BTreeMap<String, f64>,
    /// Throughput, particle-steps per wall-clock second.
    pub particle_steps_per_second: f64,
    /// Estimated wall time left, s (null when unknown).
    pub eta_seconds: Option<f64>,
    pub particles: Particles,
}

/// A link (OGC/RFC 8288 style).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Link {
    /// Path on this server (resolve against the server's base URL).
    pub href: String,
    pub rel: String,
    #[serde(rename = "type")]
    pub media_type: String,
    pub title: String,
}

impl Link {
    pub fn new(href: String, rel: &str, media_type: &str, title: &str) -> Self {
        Self {
            href,
            rel: rel.to_owned(),
            media_type: media_type.to_owned(),
            title: title.to_owned(),
        }
    }
}

/// Status info of a job (OGC `statusInfo`, plus `case` and `metrics`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct StatusInfo {
    #[serde(rename = "jobID")]
    pub job_id: Uuid,
    /// Always `process`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Always `tait-sph` (the one process this server offers).
    #[serde(rename = "processID")]
    pub process_id: String,
    /// The case's `name`.
    pub case: String,
    pub status: JobStatus,
    /// Why the job is in its state (the solver's reason, the error, …).
    pub message: Option<String>,
    /// RFC 3339.
    pub created: String,
    pub started: Option<String>,
    pub finished: Option<String>,
    pub updated: String,
    /// Percent done, 0–100.
    pub progress: u8,
    pub metrics: Option<Metrics>,
    /// What computed the result, as in `summary.json`: Tait version and git commit, SHA-256 of
    /// the case as run, threads, CPU, OS, start and end (RFC 3339 UTC), resumes, what it
    /// continued from. Present once the run has a summary (a finished, failed or stopped run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub provenance: Option<crate::run::Provenance>,
    pub links: Vec<Link>,
}

/// A page of jobs, newest first.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct JobList {
    pub jobs: Vec<StatusInfo>,
    /// Jobs matching the filter, over all pages.
    #[serde(rename = "numberMatched")]
    pub number_matched: u64,
    /// `next` / `prev` page links.
    pub links: Vec<Link>,
}

/// One downloadable result file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ResultFile {
    /// Path inside the results folder, e.g. `final.json`, `snapshots/heat_plate_00000.vtu`.
    pub name: String,
    pub href: String,
    /// Media type.
    #[serde(rename = "type")]
    pub media_type: String,
    /// Bytes.
    pub size: u64,
}

/// The results of a job.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct ResultList {
    #[serde(rename = "jobID")]
    pub job_id: Uuid,
    pub status: JobStatus,
    pub files: Vec<ResultFile>,
}

/// A shipped case.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct CaseEntry {
    pub name: String,
    pub description: Option<String>,
    pub href: String,
}

/// The shipped cases.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
pub struct CaseList {
    pub cases: Vec<CaseEntry>,
}

/// RFC 3339 with milliseconds, UTC.
pub fn rfc3339(t: DateTime<Utc>) -> String {
    t.to_rfc3339_opts(SecondsFormat::Millis, true)
}

/// Media type of a result file, by extension.
pub fn media_type(name: &str) -> &'static str {
    match name.rsplit('.').next().unwrap_or("") {
        "json" => "application/json",
        "csv" => "text/csv",
        // VTK XML files (UnstructuredGrid, Collection): XML with no registered type of their own.
        "vtu" | "pvd" => "application/xml",
        "txt" | "log" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}
