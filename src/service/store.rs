//! Durable job records in an embedded SQLite file (`DATA/tait.sqlite`, WAL mode).
//!
//! The store holds what a restart needs: each job's case, status, timestamps, message and last
//! metrics. Live progress stays in memory; the record is written at every status change. Calls
//! are short and synchronous behind a mutex (a row per job, no scans on the hot path).

use super::model::{JobStatus, Metrics};
use chrono::{DateTime, Utc};
use rusqlite::{params, Connection, OptionalExtension, Row};
use std::path::Path;
use std::sync::Mutex;
use uuid::Uuid;

/// The message of a job that was running when the server stopped, queued again to resume from
/// its newest checkpoint (or start again without one).
pub const RESUMING: &str =
    "queued again after a server restart; resumes from its latest checkpoint";
/// The message of a dismissed job once it has stopped and its files are gone.
pub const DISMISSED: &str = "dismissed; its result files were deleted";

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("job store: {0}")]
    Sqlite(#[from] rusqlite::Error),
    #[error("job store: the database has schema version {found}, this build knows up to {known}; run a newer Tait")]
    NewerSchema { found: usize, known: usize },
    #[error("job store: corrupt record {id}: {message}")]
    Corrupt { id: String, message: String },
}

/// One job, as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: Uuid,
    pub case_name: String,
    /// The case as submitted (normalised by serde), JSON.
    pub case_json: String,
    pub status: JobStatus,
    pub message: Option<String>,
    pub created: DateTime<Utc>,
    pub started: Option<DateTime<Utc>>,
    pub finished: Option<DateTime<Utc>>,
    pub updated: DateTime<Utc>,
    /// Percent, 0–100.
    pub progress: u8,
    pub metrics: Option<Metrics>,
    /// The id of the token that submitted the job (`None`: submitted without authentication).
    pub owner: Option<String>,
    /// The job this one continues from (its end state or last checkpoint), if any.
    pub continues: Option<Uuid>,
    /// What computed the result (`summary.json`'s `provenance`), once the run has a summary.
    pub provenance: Option<crate::run::Provenance>,
}

impl JobRecord {
    pub fn new(id: Uuid, case_name: String, case_json: String, now: DateTime<Utc>) -> Self {
        Self {
            id,
            case_name,
            case_json,
            status: JobStatus::Accepted,
            message: Some("queued".to_owned()),
            created: now,
            started: None,
            finished: None,
            updated: now,
            progress: 0,
            metrics: None,
            owner: None,
            continues: None,
            provenance: None,
        }
    }
}

/// Which jobs [`Store::list`] returns (OGC API – Processes, job list, /req/job-list/*). Every
/// field narrows the list; the default keeps every job. Build it with `..Default::default()`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JobFilter {
    /// Jobs with one of these statuses (any if empty).
    pub statuses: Vec<JobStatus>,
    /// Jobs of one of these processes (any if empty). Every job here runs
    /// [`PROCESS_ID`](super::model::PROCESS_ID).
    pub process_ids: Vec<String>,
    /// Jobs of one of these types (any if empty); every job here is of type `process`.
    pub job_types: Vec<String>,
    /// Jobs created at or after this instant (compared at millisecond precision).
    pub created_from: Option<DateTime<Utc>>,
    /// Jobs created at or before this instant.
    pub created_to: Option<DateTime<Utc>>,
    /// Jobs that ran at least this long, s: `finished − started`, or `now − started` for a
    /// running job (/req/job-list/duration-response). A job that never started, or has stopped
    /// without a `finished` time yet, has no duration and is left out when either bound is set.
    pub min_duration: Option<f64>,
    /// Jobs that ran at most this long, s.
    pub max_duration: Option<f64>,
    /// Jobs submitted with this token id (any if `None`): a token that does not see every job.
    pub owner: Option<String>,
}

impl JobFilter {
    /// The SQL `WHERE` clause (empty for no filter) and its parameters, in order.
    fn sql(&self, now: DateTime<Utc>) -> (String, Vec<rusqlite::types::Value>) {
        use rusqlite::types::Value as V;
        let mut clauses: Vec<String> = Vec::new();
        let mut args: Vec<V> = Vec::new();
        let placeholders = |n: usize| vec!["?"; n].join(", ");
        if !self.statuses.is_empty() {
            clauses.push(format!("status IN ({})", placeholders(self.statuses.len())));
            args.extend(self.statuses.iter().map(|s| V::Text(s.as_str().to_owned())));
        }
        // Process and type are the same for every job (no column yet): the clause is constant,
        // but bound like the others so a per-job column can replace the first argument.
        if !self.process_ids.is_empty() {
            clauses.push(format!("? IN ({})", placeholders(self.process_ids.len())));
            args.push(V::Text(super::model::PROCESS_ID.to_owned()));
            args.extend(self.process_ids.iter().map(|p| V::Text(p.clone())));
        }
        if !self.job_types.is_empty() {
            clauses.push(format!("? IN ({})", placeholders(self.job_types.len())));
            args.push(V::Text("process".to_owned()));
            args.extend(self.job_types.iter().map(|p| V::Text(p.clone())));
        }
        if let Some(o) = &self.owner {
            clauses.push("owner = ?".to_owned());
            args.push(V::Text(o.clone()));
        }
        if let Some(t) = self.created_from {
            clauses.push("julianday(created) >= julianday(?)".to_owned());
            args.push(V::Text(ts(&t)));
        }
        if let Some(t) = self.created_to {
            clauses.push("julianday(created) <= julianday(?)".to_owned());
            args.push(V::Text(ts(&t)));
        }
        // Seconds; NULL (so never matching) when the job has no complete duration. Rounded to
        // the millisecond the times are stored at: a difference of julianday doubles is off by
        // ~1e-5 s, enough to drop a job of exactly `maxDuration` or `minDuration` seconds.
        const DURATION: &str = "ROUND(((CASE WHEN status = 'running' THEN julianday(?) \
                                ELSE julianday(finished) END) - julianday(started)) * 86400000.0) \
                                / 1000.0";
        for (bound, op) in [(self.min_duration, ">="), (self.max_duration, "<=")] {
            if let Some(d) = bound {
                clauses.push(format!("{DURATION} {op} ?"));
                args.push(V::Text(ts(&now)));
                args.push(V::Real(d));
            }
        }
        if clauses.is_empty() {
            (String::new(), args)
        } else {
            (format!("WHERE {}", clauses.join(" AND ")), args)
        }
    }
}

pub struct Store {
    conn: Mutex<Connection>,
}

/// Schema migrations, applied in order inside one transaction each; `PRAGMA user_version` holds
/// how many have run. Never edit a released step: add one.
const MIGRATIONS: &[&str] = &[
    // 1: job records (the schema before migrations existed; `IF NOT EXISTS` adopts it).
    "CREATE TABLE IF NOT EXISTS jobs (
        n         INTEGER PRIMARY KEY AUTOINCREMENT,
        id        TEXT NOT NULL UNIQUE,
        case_name TEXT NOT NULL,
        case_json TEXT NOT NULL,
        status    TEXT NOT NULL,
        message   TEXT,
        created   TEXT NOT NULL,
        started   TEXT,
        finished  TEXT,
        updated   TEXT NOT NULL,
        progress  INTEGER NOT NULL DEFAULT 0,
        metrics   TEXT
    );
    CREATE INDEX IF NOT EXISTS jobs_status ON jobs(status);",
    // 2: API tokens (stored as SHA-256 digests) and each job's owner (a token id; NULL when the
    // job was submitted without authentication).
    "CREATE TABLE tokens (
        id          TEXT PRIMARY KEY,
        name        TEXT NOT NULL,
        digest      TEXT NOT NULL UNIQUE,
        admin       INTEGER NOT NULL DEFAULT 0,
        max_running INTEGER,
        max_queued  INTEGER,
        created     TEXT NOT NULL,
        revoked     TEXT
    );
    ALTER TABLE jobs ADD COLUMN owner TEXT;
    CREATE INDEX jobs_owner ON jobs(owner);",
    // 3: the job a continuation starts from (`POST /jobs/{id}/continue`).
    "ALTER TABLE jobs ADD COLUMN continues TEXT;",
    // 4: the provenance of a finished run (summary.json's), shown in its status info.
    "ALTER TABLE jobs ADD COLUMN provenance TEXT;",
    // 5: sweeps (`POST /sweeps`): a name, the varied field and the member jobs with their
    // values (JSON `[{"job": id, "value": v}, …]`); the jobs themselves are ordinary rows.
    "CREATE TABLE sweeps (
        n       INTEGER PRIMARY KEY AUTOINCREMENT,
        id      TEXT NOT NULL UNIQUE,
        name    TEXT NOT NULL,
        owner   TEXT,
        created TEXT NOT NULL,
        field   TEXT,
        members TEXT NOT NULL
    );
    CREATE INDEX sweeps_owner ON sweeps(owner);",
];

/// One member of a sweep, as stored.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Member {
    pub job: Uuid,
    /// The varied field's value (`null` for a sweep given as a list of cases).
    pub value: serde_json::Value,
}

/// A sweep, as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRecord {
    pub id: Uuid,
    pub name: String,
    pub owner: Option<String>,
    pub created: DateTime<Utc>,
    /// The varied field's path, e.g. `resolution.nx` (`None` for a list of cases).
    pub field: Option<String>,
    pub members: Vec<Member>,
}

const COLUMNS: &str = "id, case_name, case_json, status, message, created, started, finished, updated, progress, metrics, owner, continues, provenance";

/// Timestamps are stored as the API shows them (RFC 3339, UTC, milliseconds), so a `datetime`
/// filter compares exactly the instants a client has seen. Rows written before this rule
/// (nanoseconds, `+00:00`) still parse; SQLite's `julianday` rounds them to the millisecond.
pub(crate) fn ts(t: &DateTime<Utc>) -> String {
    super::model::rfc3339(*t)
}

fn parse_ts(id: &str, s: Option<String>) -> Result<Option<DateTime<Utc>>, StoreError> {
    s.map(|s| {
        DateTime::parse_from_rfc3339(&s)
            .map(|t| t.with_timezone(&Utc))
            .map_err(|e| StoreError::Corrupt {
                id: id.to_owned(),
                message: format!("timestamp {s:?}: {e}"),
            })
    })
    .transpose()
}

type RawRow = (
    String,
    String,
    String,
    String,
    Option<String>,
    String,
    Option<String>,
    Option<String>,
    String,
    i64,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
);

fn raw(r: &Row<'_>) -> rusqlite::Result<RawRow> {
    Ok((
        r.get(0)?,
        r.get(1)?,
        r.get(2)?,
        r.get(3)?,
        r.get(4)?,
        r.get(5)?,
        r.get(6)?,
        r.get(7)?,
        r.get(8)?,
        r.get(9)?,
        r.get(10)?,
        r.get(11)?,
        r.get(12)?,
        r.get(13)?,
    ))
}

fn record(raw: RawRow) -> Result<JobRecord, StoreError> {
    let (
        id,
        case_name,
        case_json,
        status,
        message,
        created,
        started,
        finished,
        updated,
        progress,
        metrics,
        owner,
        continues,
        provenance,
    ) = raw;
    let corrupt = |m: String| StoreError::Corrupt {
        id: id.clone(),
        message: m,
    };
    Ok(JobRecord {
        id: Uuid::parse_str(&id).map_err(|e| corrupt(e.to_string()))?,
        status: status.parse().map_err(corrupt)?,
        created: parse_ts(&id, Some(created))?.unwrap_or_default(),
        started: parse_ts(&id, started)?,
        finished: parse_ts(&id, finished)?,
        updated: parse_ts(&id, Some(updated))?.unwrap_or_default(),
        progress: progress.clamp(0, 100) as u8,
        metrics: metrics.and_then(|m| serde_json::from_str(&m).ok()),
        case_name,
        case_json,
        message,
        owner,
        continues: continues.and_then(|c| Uuid::parse_str(&c).ok()),
        provenance: provenance.and_then(|p| serde_json::from_str(&p).ok()),
    })
}

/// The schema version this build writes.
pub const SCHEMA_VERSION: usize = MIGRATIONS.len();

/// Brings the database up to [`SCHEMA_VERSION`]; refuses one written by a newer build.
fn migrate(conn: &mut Connection) -> Result<(), StoreError> {
    let have: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0))?;
    let have = usize::try_from(have).unwrap_or(usize::MAX);
    if have > SCHEMA_VERSION {
        return Err(StoreError::NewerSchema {
            found: have,
            known: SCHEMA_VERSION,
        });
    }
    for (i, step) in MIGRATIONS.iter().enumerate().skip(have) {
        let tx = conn.transaction()?;
        tx.execute_batch(step)?;
        tx.pragma_update(None, "user_version", (i + 1) as i64)?;
        tx.commit()?;
        tracing::info!("job store: schema migrated to version {}", i + 1);
    }
    Ok(())
}

impl Store {
    /// Opens (creating if needed) the store at `path`.
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        let mut conn = Connection::open(path)?;
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        migrate(&mut conn)?;
        Ok(Self {
            conn: Mutex::new(conn),
        })
    }

    pub(crate) fn conn(&self) -> std::sync::MutexGuard<'_, Connection> {
        // A panic while holding the lock cannot leave SQLite inconsistent (it has its own
        // transactions), so a poisoned lock is still usable.
        self.conn.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn insert(&self, r: &JobRecord) -> Result<(), StoreError> {
        self.conn().execute(
            &format!("INSERT INTO jobs ({COLUMNS}) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)"),
            params![
                r.id.to_string(),
                r.case_name,
                r.case_json,
                r.status.as_str(),
                r.message,
                ts(&r.created),
                r.started.as_ref().map(ts),
                r.finished.as_ref().map(ts),
                ts(&r.updated),
                r.progress as i64,
                r.metrics.as_ref().and_then(|m| serde_json::to_string(m).ok()),
                r.owner,
                r.continues.map(|c| c.to_string()),
                r.provenance.as_ref().and_then(|p| serde_json::to_string(p).ok()),
            ],
        )?;
        Ok(())
    }

    /// Writes everything but the case.
    pub fn update(&self, r: &JobRecord) -> Result<(), StoreError> {
        self.conn().execute(
            "UPDATE jobs SET status = ?2, message = ?3, started = ?4, finished = ?5, updated = ?6,
             progress = ?7, metrics = ?8, provenance = ?9 WHERE id = ?1",
            params![
                r.id.to_string(),
                r.status.as_str(),
                r.message,
                r.started.as_ref().map(ts),
                r.finished.as_ref().map(ts),
                ts(&r.updated),
                r.progress as i64,
                r.metrics
                    .as_ref()
                    .and_then(|m| serde_json::to_string(m).ok()),
                r.provenance
                    .as_ref()
                    .and_then(|p| serde_json::to_string(p).ok()),
            ],
        )?;
        Ok(())
    }

    pub fn get(&self, id: Uuid) -> Result<Option<JobRecord>, StoreError> {
        let raw = self
            .conn()
            .query_row(
                &format!("SELECT {COLUMNS} FROM jobs WHERE id = ?1"),
                params![id.to_string()],
                raw,
            )
            .optional()?;
        raw.map(record).transpose()
    }

    /// Jobs that pass `filter`, newest first, and how many pass in all.
    pub fn list(
        &self,
        filter: &JobFilter,
        limit: u64,
        offset: u64,
    ) -> Result<(Vec<JobRecord>, u64), StoreError> {
        let (clause, args) = filter.sql(Utc::now());
        let conn = self.conn();
        let total: i64 = conn.query_row(
            &format!("SELECT COUNT(*) FROM jobs {clause}"),
            rusqlite::params_from_iter(args.iter()),
            |r| r.get(0),
        )?;
        let mut stmt = conn.prepare(&format!(
            "SELECT {COLUMNS} FROM jobs {clause} ORDER BY n DESC LIMIT ? OFFSET ?"
        ))?;
        let page = [
            rusqlite::types::Value::Integer(limit.min(i64::MAX as u64) as i64),
            rusqlite::types::Value::Integer(offset.min(i64::MAX as u64) as i64),
        ];
        let rows = stmt
            .query_map(rusqlite::params_from_iter(args.iter().chain(&page)), raw)?
            .collect::<Result<Vec<_>, _>>()?;
        drop(stmt);
        drop(conn);
        let jobs = rows.into_iter().map(record).collect::<Result<_, _>>()?;
        Ok((jobs, total as u64))
    }

    /// Jobs by status.
    pub fn counts(&self) -> Result<Vec<(JobStatus, u64)>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare("SELECT status, COUNT(*) FROM jobs GROUP BY status")?;
        let rows = stmt
            .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?
            .collect::<Result<Vec<_>, _>>()?;
        Ok(rows
            .into_iter()
            .filter_map(|(s, n)| s.parse().ok().map(|s| (s, n as u64)))
            .collect())
    }

    /// After a start: jobs left `running` by a server that stopped are queued again
    /// ([`RESUMING`]: the manager resumes each from its newest valid checkpoint); jobs dismissed while running whose stop was never recorded are
    /// finalised (their folders are for the caller to delete); the `accepted` jobs are returned,
    /// oldest first, to queue again.
    pub fn recover(&self, now: DateTime<Utc>) -> Result<Recovered, StoreError> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        let interrupted = tx.execute(
            "UPDATE jobs SET status = 'accepted', message = ?1, updated = ?2
             WHERE status = 'running'",
            params![RESUMING, ts(&now)],
        )?;
        let dismissed = {
            let mut stmt =
                tx.prepare("SELECT id FROM jobs WHERE status = 'dismissed' AND finished IS NULL")?;
            let ids = stmt
                .query_map([], |r| r.get::<_, String>(0))?
                .collect::<Result<Vec<_>, _>>()?;
            ids.iter().filter_map(|s| Uuid::parse_str(s).ok()).collect()
        };
        tx.execute(
            "UPDATE jobs SET finished = ?1, updated = ?1, message = ?2
             WHERE status = 'dismissed' AND finished IS NULL",
            params![ts(&now), DISMISSED],
        )?;
        let rows = {
            let mut stmt = tx.prepare(&format!(
                "SELECT {COLUMNS} FROM jobs WHERE status = 'accepted' ORDER BY n ASC"
            ))?;
            let rows = stmt.query_map([], raw)?.collect::<Result<Vec<_>, _>>()?;
            rows
        };
        tx.commit()?;
        drop(conn);
        let queued = rows.into_iter().map(record).collect::<Result<_, _>>()?;
        Ok(Recovered {
            interrupted,
            dismissed,
            queued,
        })
    }
}

/// What [`Store::recover`] found.
#[derive(Debug)]
pub struct Recovered {
    /// Jobs that were running, now `accepted` again (and among `queued`).
    pub interrupted: usize,
    /// Jobs dismissed while running whose stop had not been recorded: finalised now.
    pub dismissed: Vec<Uuid>,
    /// Jobs to queue again, oldest first.
    pub queued: Vec<JobRecord>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_and_list_newest_first() {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(&dir.path().join("t.sqlite")).unwrap();
        let now = Utc::now();
        let a = JobRecord::new(Uuid::new_v4(), "a".into(), "{}".into(), now);
        let mut b = JobRecord::new(Uuid::new_v4(), "b".into(), "{}".into(), now);
        s.insert(&a).unwrap();
        s.insert(&b).unwrap();
        b.status = JobStatus::Running;
        b.metrics = Some(Metrics {
            step: 3,
            ..Metrics::default()
        });
        s.update(&b).unwrap();
        let got = s.get(b.id).unwrap().unwrap();
        assert_eq!(got.status, JobStatus::Running);
        assert_eq!(got.metrics.unwrap().step, 3);
        let (list, total) = s.list(&JobFilter::default(), 10, 0).unwrap();
        assert_eq!(total, 2);
        assert_eq!(list[0].id, b.id);
        let accepted = JobFilter {
            statuses: vec![JobStatus::Accepted],
            ..Default::default()
        };
        let (list, total) = s.list(&accepted, 10, 0).unwrap();
        assert_eq!((list.len(), total), (1, 1));
        let rec = s.recover(Utc::now()).unwrap();
        assert_eq!(rec.interrupted, 1);
        // Both come back to the queue, oldest first: the running one resumes.
        assert_eq!(rec.queued.len(), 2);
        assert_eq!(rec.queued[1].id, b.id);
        let b = s.get(b.id).unwrap().unwrap();
        assert_eq!(b.status, JobStatus::Accepted);
        assert_eq!(b.message.as_deref(), Some(RESUMING));
    }

    /// Five jobs one second apart: `a` ran 10 s, `b` 2 s, `c` has been running for an hour,
    /// `d` is queued, `e` was dismissed before it started (finished, never started).
    fn five_jobs(s: &Store) -> (DateTime<Utc>, [Uuid; 5]) {
        use chrono::Duration;
        let t0 = DateTime::parse_from_rfc3339("2026-01-02T03:04:05.678Z")
            .unwrap()
            .with_timezone(&Utc);
        let at = |k: i64| t0 + Duration::seconds(k);
        let mut ids = [Uuid::nil(); 5];
        for (k, id) in ids.iter_mut().enumerate() {
            *id = Uuid::new_v4();
            let mut r = JobRecord::new(*id, format!("j{k}"), "{}".into(), at(k as i64));
            match k {
                0 => {
                    r.status = JobStatus::Successful;
                    r.started = Some(at(0));
                    r.finished = Some(at(10));
                }
                1 => {
                    r.status = JobStatus::Failed;
                    r.started = Some(at(1));
                    r.finished = Some(at(3));
                }
                2 => {
                    r.status = JobStatus::Running;
                    r.started = Some(Utc::now() - Duration::hours(1));
                }
                3 => {}
                _ => {
                    r.status = JobStatus::Dismissed;
                    r.finished = Some(at(4));
                }
            }
            s.insert(&r).unwrap();
        }
        (t0, ids)
    }

    fn ids(s: &Store, f: &JobFilter) -> Vec<Uuid> {
        let (list, total) = s.list(f, 100, 0).unwrap();
        assert_eq!(total as usize, list.len(), "{f:?}");
        let mut v: Vec<Uuid> = list.into_iter().map(|r| r.id).collect();
        v.reverse(); // oldest first, like `five_jobs`
        v
    }

    #[test]
    fn created_filter_keeps_jobs_inside_the_interval_bounds_included() {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(&dir.path().join("t.sqlite")).unwrap();
        let (t0, [a, b, c, d, e]) = five_jobs(&s);
        let sec = |k: i64| Some(t0 + chrono::Duration::seconds(k));
        let f = |from, to| JobFilter {
            created_from: from,
            created_to: to,
            ..Default::default()
        };
        assert_eq!(ids(&s, &f(sec(1), None)), vec![b, c, d, e]);
        assert_eq!(ids(&s, &f(None, sec(1))), vec![a, b]);
        assert_eq!(ids(&s, &f(sec(1), sec(3))), vec![b, c, d]);
        // An instant is the interval [t, t]: the job created at that millisecond.
        assert_eq!(ids(&s, &f(sec(2), sec(2))), vec![c]);
        // One millisecond off either side of an instant misses it.
        let ms = chrono::Duration::milliseconds(1);
        assert_eq!(
            ids(&s, &f(Some(t0 + ms), Some(t0 + ms))),
            Vec::<Uuid>::new()
        );
        assert_eq!(ids(&s, &f(Some(t0 - ms), Some(t0))), vec![a]);
    }

    #[test]
    fn duration_filter_uses_finished_or_now_minus_started_and_skips_jobs_without_one() {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(&dir.path().join("t.sqlite")).unwrap();
        let (_, [a, b, c, _d, _e]) = five_jobs(&s);
        let f = |min, max| JobFilter {
            min_duration: min,
            max_duration: max,
            ..Default::default()
        };
        // a: 10 s, b: 2 s, c: ~3600 s and counting; d, e never started.
        assert_eq!(ids(&s, &f(Some(5.0), None)), vec![a, c]);
        assert_eq!(ids(&s, &f(None, Some(5.0))), vec![b]);
        assert_eq!(ids(&s, &f(Some(2.0), Some(10.0))), vec![a, b]);
        assert_eq!(ids(&s, &f(Some(3500.0), Some(7200.0))), vec![c]);
        assert_eq!(ids(&s, &f(Some(0.0), None)), vec![a, b, c]);
        let failed_long = JobFilter {
            statuses: vec![JobStatus::Failed, JobStatus::Successful],
            min_duration: Some(5.0),
            ..Default::default()
        };
        assert_eq!(ids(&s, &failed_long), vec![a]);
    }

    #[test]
    fn process_and_type_filters_match_the_one_process() {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(&dir.path().join("t.sqlite")).unwrap();
        let (_, all) = five_jobs(&s);
        let by = |p: &[&str], t: &[&str]| JobFilter {
            process_ids: p.iter().map(|s| s.to_string()).collect(),
            job_types: t.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        };
        assert_eq!(ids(&s, &by(&["other", "tait-sph"], &[])), all.to_vec());
        assert_eq!(ids(&s, &by(&["other"], &[])), Vec::<Uuid>::new());
        assert_eq!(ids(&s, &by(&[], &["process"])), all.to_vec());
        assert_eq!(ids(&s, &by(&[], &["wps"])), Vec::<Uuid>::new());
        // Filters combine; paging counts every match.
        let f = JobFilter {
            process_ids: vec!["tait-sph".into()],
            statuses: vec![JobStatus::Accepted, JobStatus::Dismissed],
            ..Default::default()
        };
        let (page, total) = s.list(&f, 1, 1).unwrap();
        assert_eq!((page.len(), total), (1, 2));
        assert_eq!(page[0].id, all[3]);
    }
}

#[cfg(test)]
mod migration_tests {
    use super::*;

    /// A database written before migrations existed (user_version 0, the old jobs table) is
    /// adopted and migrated, keeping its rows; one from a newer build is refused.
    #[test]
    fn an_old_database_is_migrated_and_a_newer_one_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.sqlite");
        {
            let c = Connection::open(&path).unwrap();
            c.execute_batch(MIGRATIONS[0]).unwrap();
            c.execute(
                "INSERT INTO jobs (id, case_name, case_json, status, created, updated)
                 VALUES (?1, 'a', '{}', 'successful', ?2, ?2)",
                params![Uuid::new_v4().to_string(), ts(&Utc::now())],
            )
            .unwrap();
        }
        let s = Store::open(&path).unwrap();
        let (list, total) = s.list(&JobFilter::default(), 10, 0).unwrap();
        assert_eq!(total, 1);
        assert_eq!(list[0].owner, None);
        assert_eq!(list[0].continues, None);
        // Migration 3's column holds a continuation's source.
        let mut c = JobRecord::new(Uuid::new_v4(), "c".into(), "{}".into(), Utc::now());
        c.continues = Some(list[0].id);
        s.insert(&c).unwrap();
        assert_eq!(s.get(c.id).unwrap().unwrap().continues, Some(list[0].id));
        let v: i64 = s
            .conn()
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .unwrap();
        assert_eq!(v as usize, SCHEMA_VERSION);
        drop(s);
        // Opening again is a no-op.
        Store::open(&path).unwrap();
        Connection::open(&path)
            .unwrap()
            .pragma_update(None, "user_version", 99)
            .unwrap();
        assert!(matches!(
            Store::open(&path),
            Err(StoreError::NewerSchema { found: 99, .. })
        ));
    }
}

impl Store {
    pub fn insert_sweep(&self, r: &SweepRecord) -> Result<(), StoreError> {
        let members = serde_json::to_string(&r.members).map_err(|e| StoreError::Corrupt {
            id: r.id.to_string(),
            message: e.to_string(),
        })?;
        self.conn().execute(
            "INSERT INTO sweeps (id, name, owner, created, field, members) VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![r.id.to_string(), r.name, r.owner, ts(&r.created), r.field, members],
        )?;
        Ok(())
    }

    fn sweep_rows(
        &self,
        sql: &str,
        args: &[&dyn rusqlite::ToSql],
    ) -> Result<Vec<SweepRecord>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare(sql)?;
        let rows = stmt
            .query_map(args, |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, Option<String>>(2)?,
                    r.get::<_, String>(3)?,
                    r.get::<_, Option<String>>(4)?,
                    r.get::<_, String>(5)?,
                ))
            })?
            .collect::<Result<Vec<_>, _>>()?;
        rows.into_iter()
            .map(|(id, name, owner, created, field, members)| {
                let corrupt = |message: String| StoreError::Corrupt {
                    id: id.clone(),
                    message,
                };
                Ok(SweepRecord {
                    id: Uuid::parse_str(&id).map_err(|e| corrupt(e.to_string()))?,
                    created: parse_ts(&id, Some(created))?
                        .ok_or_else(|| corrupt("no created time".into()))?,
                    members: serde_json::from_str(&members).map_err(|e| corrupt(e.to_string()))?,
                    name,
                    owner,
                    field,
                })
            })
            .collect()
    }

    pub fn get_sweep(&self, id: Uuid) -> Result<Option<SweepRecord>, StoreError> {
        Ok(self
            .sweep_rows(
                "SELECT id, name, owner, created, field, members FROM sweeps WHERE id = ?1",
                &[&id.to_string()],
            )?
            .pop())
    }

    /// Sweeps, newest first; only `owner`'s when given.
    pub fn list_sweeps(
        &self,
        owner: Option<&str>,
        limit: u64,
    ) -> Result<Vec<SweepRecord>, StoreError> {
        let limit = limit as i64;
        match owner {
            Some(o) => self.sweep_rows(
                "SELECT id, name, owner, created, field, members FROM sweeps WHERE owner = ?1 ORDER BY n DESC LIMIT ?2",
                &[&o, &limit],
            ),
            None => self.sweep_rows(
                "SELECT id, name, owner, created, field, members FROM sweeps ORDER BY n DESC LIMIT ?1",
                &[&limit],
            ),
        }
    }
}
