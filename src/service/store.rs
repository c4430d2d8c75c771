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

/// The message of a job that was running when the server stopped without shutting down.
pub const INTERRUPTED: &str = "interrupted by server restart";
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
];

const COLUMNS: &str = "id, case_name, case_json, status, message, created, started, finished, updated, progress, metrics, owner";

fn ts(t: &DateTime<Utc>) -> String {
    t.to_rfc3339()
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
            &format!("INSERT INTO jobs ({COLUMNS}) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)"),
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
            ],
        )?;
        Ok(())
    }

    /// Writes everything but the case.
    pub fn update(&self, r: &JobRecord) -> Result<(), StoreError> {
        self.conn().execute(
            "UPDATE jobs SET status = ?2, message = ?3, started = ?4, finished = ?5, updated = ?6,
             progress = ?7, metrics = ?8 WHERE id = ?1",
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

    /// Jobs with one of `statuses` (all if empty) and, if given, of `owner`, newest first, and
    /// how many match in all.
    pub fn list(
        &self,
        statuses: &[JobStatus],
        owner: Option<&str>,
        limit: u64,
        offset: u64,
    ) -> Result<(Vec<JobRecord>, u64), StoreError> {
        let mut conds = vec!["(?1 IS NULL OR owner = ?1)".to_owned()];
        if !statuses.is_empty() {
            let list: Vec<String> = statuses
                .iter()
                .map(|s| format!("'{}'", s.as_str()))
                .collect();
            conds.push(format!("status IN ({})", list.join(", ")));
        }
        let filter = format!("WHERE {}", conds.join(" AND "));
        let conn = self.conn();
        let total: i64 = conn.query_row(
            &format!("SELECT COUNT(*) FROM jobs {filter}"),
            params![owner],
            |r| r.get(0),
        )?;
        let mut stmt = conn.prepare(&format!(
            "SELECT {COLUMNS} FROM jobs {filter} ORDER BY n DESC LIMIT ?2 OFFSET ?3"
        ))?;
        let rows = stmt
            .query_map(params![owner, limit as i64, offset as i64], raw)?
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

    /// After a start: jobs left `running` by a server that died are marked `failed`
    /// ([`INTERRUPTED`]); jobs dismissed while running whose stop was never recorded are
    /// finalised (their folders are for the caller to delete); the `accepted` jobs are returned,
    /// oldest first, to queue again.
    pub fn recover(&self, now: DateTime<Utc>) -> Result<Recovered, StoreError> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        let interrupted = tx.execute(
            "UPDATE jobs SET status = 'failed', message = ?1, finished = ?2, updated = ?2
             WHERE status = 'running'",
            params![INTERRUPTED, ts(&now)],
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
    /// Jobs that were running, now `failed`.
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
        let (list, total) = s.list(&[], None, 10, 0).unwrap();
        assert_eq!(total, 2);
        assert_eq!(list[0].id, b.id);
        let (list, total) = s.list(&[JobStatus::Accepted], None, 10, 0).unwrap();
        assert_eq!((list.len(), total), (1, 1));
        let rec = s.recover(Utc::now()).unwrap();
        assert_eq!(rec.interrupted, 1);
        assert_eq!(rec.queued.len(), 1);
        let b = s.get(b.id).unwrap().unwrap();
        assert_eq!(b.status, JobStatus::Failed);
        assert_eq!(b.message.as_deref(), Some(INTERRUPTED));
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
        let (list, total) = s.list(&[], None, 10, 0).unwrap();
        assert_eq!(total, 1);
        assert_eq!(list[0].owner, None);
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
