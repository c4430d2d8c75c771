//! Authentication and authorisation: bearer tokens (RFC 6750).
//!
//! A token is `tait_` followed by 64 hex digits (256 random bits from the OS). Only its SHA-256
//! digest is stored (table `tokens`), so a leaked database leaks no usable token; a fast hash is
//! enough for secrets this long (nothing to brute-force). A token's public id is the first 12 hex
//! digits of its digest.
//!
//! While no token exists the server is open (loopback only, unless `--insecure`). Once one exists,
//! every route but `/healthz`, the web app's files (`/app/…`) and its page at `/` (a request
//! preferring `text/html`) needs one, sent as `Authorization: Bearer TOKEN` or, where a browser
//! cannot set headers (WebSocket, download links), as the `access_token` query parameter (RFC 6750
//! §2.3). A token sees and dismisses only the jobs it submitted; an admin token sees all. Per-token
//! limits cap its running and queued jobs.

use super::problem::{Kind as P, Problem};
use super::store::{ts, Store, StoreError};
use super::AppState;
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use chrono::{DateTime, Utc};
use rusqlite::{params, OptionalExtension};
use serde::Serialize;

/// Prefix of every token (makes them recognisable to secret scanners).
pub const TOKEN_PREFIX: &str = "tait_";

/// A token as stored (never the secret itself).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TokenInfo {
    pub id: String,
    pub name: String,
    pub admin: bool,
    /// Jobs of this token that may run at once (`None`: only the server's limit).
    pub max_running: Option<u32>,
    /// Jobs of this token that may wait in the queue (`None`: only the server's limit).
    pub max_queued: Option<u32>,
    pub created: DateTime<Utc>,
    pub revoked: Option<DateTime<Utc>>,
}

/// Who is calling: a token, or anyone (the server has no tokens).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Principal {
    token: Option<TokenInfo>,
}

impl Principal {
    /// The caller of a server without tokens: may do everything.
    pub fn anonymous() -> Self {
        Self { token: None }
    }

    pub fn token(info: TokenInfo) -> Self {
        Self { token: Some(info) }
    }

    /// The owner id recorded on the jobs this caller submits.
    pub fn owner(&self) -> Option<&str> {
        self.token.as_ref().map(|t| t.id.as_str())
    }

    /// Whether this caller sees every job.
    pub fn sees_all(&self) -> bool {
        self.token.as_ref().is_none_or(|t| t.admin)
    }

    /// Whether this caller may see (and dismiss) a job owned by `owner`.
    pub fn may_see(&self, owner: Option<&str>) -> bool {
        self.sees_all() || (owner.is_some() && owner == self.owner())
    }

    pub fn info(&self) -> Option<&TokenInfo> {
        self.token.as_ref()
    }
}

/// Why a token operation failed.
#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("the operating system's random source failed: {0}")]
    Random(String),
    #[error("no token {0:?}")]
    NoSuchToken(String),
}

impl From<rusqlite::Error> for AuthError {
    fn from(e: rusqlite::Error) -> Self {
        AuthError::Store(StoreError::Sqlite(e))
    }
}

/// The stored digest of a token: SHA-256, hex.
pub fn digest(token: &str) -> String {
    crate::run::provenance::sha256_hex(token.as_bytes())
}

/// A fresh token secret.
pub fn new_secret() -> Result<String, AuthError> {
    let mut buf = [0u8; 32];
    getrandom::fill(&mut buf).map_err(|e| AuthError::Random(e.to_string()))?;
    let hex: String = buf.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("{TOKEN_PREFIX}{hex}"))
}

fn parse_ts(s: &str) -> DateTime<Utc> {
    DateTime::parse_from_rfc3339(s)
        .map(|t| t.with_timezone(&Utc))
        .unwrap_or_default()
}

type TokenRow = (
    String,
    String,
    i64,
    Option<i64>,
    Option<i64>,
    String,
    Option<String>,
);

fn token_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<TokenRow> {
    Ok((
        r.get(0)?,
        r.get(1)?,
        r.get(2)?,
        r.get(3)?,
        r.get(4)?,
        r.get(5)?,
        r.get(6)?,
    ))
}

fn token_info(r: TokenRow) -> TokenInfo {
    let (id, name, admin, max_running, max_queued, created, revoked) = r;
    TokenInfo {
        id,
        name,
        admin: admin != 0,
        max_running: max_running.and_then(|v| u32::try_from(v).ok()),
        max_queued: max_queued.and_then(|v| u32::try_from(v).ok()),
        created: parse_ts(&created),
        revoked: revoked.as_deref().map(parse_ts),
    }
}

const TOKEN_COLUMNS: &str = "id, name, admin, max_running, max_queued, created, revoked";

/// What a new token may do.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NewToken {
    pub name: String,
    pub admin: bool,
    pub max_running: Option<u32>,
    pub max_queued: Option<u32>,
}

impl Store {
    /// Stores `secret` (its digest) as a token; returns its info. Storing the same secret twice
    /// returns the existing token.
    pub fn add_token(&self, secret: &str, t: &NewToken) -> Result<TokenInfo, AuthError> {
        let d = digest(secret);
        let id = d[..12].to_owned();
        self.conn().execute(
            "INSERT OR IGNORE INTO tokens (id, name, digest, admin, max_running, max_queued, created)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![
                id,
                t.name,
                d,
                t.admin as i64,
                t.max_running.map(i64::from),
                t.max_queued.map(i64::from),
                ts(&Utc::now()),
            ],
        )?;
        self.token_by_id(&id)?
            .ok_or_else(|| AuthError::NoSuchToken(id.clone()))
    }

    /// Creates a new token; returns the secret (shown once) and its info.
    pub fn create_token(&self, t: &NewToken) -> Result<(String, TokenInfo), AuthError> {
        let secret = new_secret()?;
        let info = self.add_token(&secret, t)?;
        Ok((secret, info))
    }

    pub fn token_by_id(&self, id: &str) -> Result<Option<TokenInfo>, AuthError> {
        Ok(self
            .conn()
            .query_row(
                &format!("SELECT {TOKEN_COLUMNS} FROM tokens WHERE id = ?1"),
                params![id],
                token_row,
            )
            .optional()?
            .map(token_info))
    }

    /// The live (not revoked) token whose secret is `secret`.
    pub fn authenticate(&self, secret: &str) -> Result<Option<TokenInfo>, AuthError> {
        Ok(self
            .conn()
            .query_row(
                &format!(
                    "SELECT {TOKEN_COLUMNS} FROM tokens WHERE digest = ?1 AND revoked IS NULL"
                ),
                params![digest(secret)],
                token_row,
            )
            .optional()?
            .map(token_info))
    }

    /// Whether any live token exists (then every route but `/healthz` needs one).
    pub fn auth_required(&self) -> Result<bool, AuthError> {
        Ok(self.conn().query_row(
            "SELECT EXISTS(SELECT 1 FROM tokens WHERE revoked IS NULL)",
            [],
            |r| r.get::<_, bool>(0),
        )?)
    }

    pub fn tokens(&self) -> Result<Vec<TokenInfo>, AuthError> {
        let conn = self.conn();
        let mut stmt = conn.prepare(&format!(
            "SELECT {TOKEN_COLUMNS} FROM tokens ORDER BY created"
        ))?;
        let rows = stmt
            .query_map([], token_row)?
            .collect::<Result<Vec<_>, _>>()?;
        Ok(rows.into_iter().map(token_info).collect())
    }

    /// Revokes token `id` (its jobs stay; only an admin sees them from then on).
    pub fn revoke_token(&self, id: &str) -> Result<(), AuthError> {
        let n = self.conn().execute(
            "UPDATE tokens SET revoked = ?2 WHERE id = ?1 AND revoked IS NULL",
            params![id, ts(&Utc::now())],
        )?;
        if n == 0 {
            return Err(AuthError::NoSuchToken(id.to_owned()));
        }
        Ok(())
    }
}

/// The token a request carries: `Authorization: Bearer …`, else `?access_token=…`.
fn presented(req: &Request) -> Result<Option<String>, Problem> {
    if let Some(v) = req.headers().get(header::AUTHORIZATION) {
        let v = v.to_str().unwrap_or("");
        let (scheme, rest) = v.split_once(' ').unwrap_or((v, ""));
        if !scheme.eq_ignore_ascii_case("bearer") || rest.trim().is_empty() {
            return Err(unauthorized(
                "the Authorization header must be `Bearer TOKEN`",
                "invalid_request",
            ));
        }
        return Ok(Some(rest.trim().to_owned()));
    }
    let q = req.uri().query().unwrap_or("");
    for pair in q.split('&') {
        if let Some(v) = pair.strip_prefix("access_token=") {
            return Ok(Some(v.to_owned()));
        }
    }
    Ok(None)
}

fn unauthorized(detail: &str, error: &str) -> Problem {
    let mut p = Problem::new(P::Unauthorized, detail);
    p.www_authenticate = Some(format!("Bearer realm=\"tait\", error=\"{error}\""));
    p
}

/// Middleware: finds the caller and stores a [`Principal`] in the request's extensions, or
/// answers 401.
pub async fn authenticate(State(st): State<AppState>, mut req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let open = path == "/healthz"
        || path.starts_with("/app/")
        || (path == "/" && super::web::prefers_html(req.headers()));
    if open {
        req.extensions_mut().insert(Principal::anonymous());
        return next.run(req).await;
    }
    let token = match presented(&req) {
        Ok(t) => t,
        Err(p) => return p.into_response(),
    };
    let principal = match resolve(&st, token).await {
        Ok(p) => p,
        Err(p) => return p.into_response(),
    };
    req.extensions_mut().insert(principal);
    let mut resp = next.run(req).await;
    resp.headers_mut()
        .entry(header::VARY)
        .or_insert(HeaderValue::from_static("authorization"));
    resp
}

async fn resolve(st: &AppState, token: Option<String>) -> Result<Principal, Problem> {
    let mgr = st.mgr.clone();
    tokio::task::spawn_blocking(move || {
        let store = mgr.store();
        if !store.auth_required().map_err(Problem::internal)? {
            return Ok(Principal::anonymous());
        }
        let Some(token) = token else {
            return Err(unauthorized(
                "this server needs an API token: send `Authorization: Bearer TOKEN` (or `?access_token=TOKEN` where headers cannot be set)",
                "invalid_request",
            ));
        };
        match store.authenticate(&token).map_err(Problem::internal)? {
            Some(info) => Ok(Principal::token(info)),
            None => Err(unauthorized(
                "the token is not valid (unknown or revoked)",
                "invalid_token",
            )),
        }
    })
    .await
    .map_err(Problem::internal)?
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_stored_hashed_authenticate_and_revoke() {
        let dir = tempfile::tempdir().unwrap();
        let s = Store::open(&dir.path().join("t.sqlite")).unwrap();
        assert!(!s.auth_required().unwrap());
        let (secret, info) = s
            .create_token(&NewToken {
                name: "alice".into(),
                max_queued: Some(3),
                ..NewToken::default()
            })
            .unwrap();
        assert!(secret.starts_with(TOKEN_PREFIX) && secret.len() == TOKEN_PREFIX.len() + 64);
        assert!(s.auth_required().unwrap());
        assert_eq!(s.authenticate(&secret).unwrap(), Some(info.clone()));
        assert_eq!(s.authenticate("tait_nope").unwrap(), None);
        // The secret itself is nowhere in the database file.
        drop(s);
        let bytes = std::fs::read(dir.path().join("t.sqlite")).unwrap();
        let wal = std::fs::read(dir.path().join("t.sqlite-wal")).unwrap_or_default();
        for b in [&bytes, &wal] {
            assert!(!b.windows(secret.len()).any(|w| w == secret.as_bytes()));
        }
        let s = Store::open(&dir.path().join("t.sqlite")).unwrap();
        s.revoke_token(&info.id).unwrap();
        assert_eq!(s.authenticate(&secret).unwrap(), None);
        assert!(!s.auth_required().unwrap());
    }

    #[test]
    fn a_token_sees_its_own_jobs_and_an_admin_all() {
        let t = |admin| TokenInfo {
            id: "abc".into(),
            name: "n".into(),
            admin,
            max_running: None,
            max_queued: None,
            created: Utc::now(),
            revoked: None,
        };
        let user = Principal::token(t(false));
        assert!(user.may_see(Some("abc")));
        assert!(!user.may_see(Some("def")));
        assert!(!user.may_see(None));
        assert!(Principal::token(t(true)).may_see(Some("def")));
        assert!(Principal::anonymous().may_see(None));
    }
}
