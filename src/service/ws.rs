//! `GET /jobs/{id}/stream`: the live WebSocket stream (protocol: `api/ws-protocol.md`).
//!
//! Each client has its own task reading the job's [`Hub`]. Sending to a stalled client blocks
//! that task only; the hub's `broadcast` ring overwrites what the client has not taken, and the
//! client is told it `lagged` (then sent the `status`/`end` it missed and the latest snapshot).

use super::api::job_id;
use super::auth::Principal;
use super::hub::{render, Entry, Hub, Kind, Out, SnapFrame, Subscription};
use super::jobs::status_info;
use super::model::JobStatus;
use super::observe::{decimate, SNAPSHOT_CAP};
use super::problem::{Kind as P, Problem};
use super::AppState;
use crate::sph::snapshot::{ParticleKind, Snapshot};
use axum::extract::rejection::QueryRejection;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Extension, Path, Query, State};
use axum::response::Response;
use serde::Deserialize;
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, watch};
use tokio::time::Instant;
use uuid::Uuid;

/// Default snapshot point budget.
pub const DEFAULT_MAX_POINTS: usize = 5000;

/// Query of the stream; the same settings can be changed later with a `subscribe` message.
#[derive(Debug, Deserialize, Default)]
pub struct StreamQuery {
    /// Resume after this sequence number.
    pub since: Option<u64>,
    pub max_points: Option<usize>,
    /// Comma-separated field names (default all).
    pub fields: Option<String>,
    /// `json` (default) or `binary`.
    pub format: Option<String>,
}

/// What a client asked for.
#[derive(Debug, Clone)]
struct Opts {
    fields: Option<Vec<String>>,
    max_points: usize,
    binary: bool,
    /// The fields this job's snapshots have.
    known: &'static [&'static str],
}

impl Opts {
    /// Identifies the encoding of a snapshot for these settings.
    fn key(&self, seq: u64) -> String {
        format!(
            "{seq}|{}|{}|{:?}",
            self.max_points, self.binary, self.fields
        )
    }
}

/// A client → server message.
#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum ClientMsg {
    Subscribe {
        fields: Option<Vec<String>>,
        max_points: Option<usize>,
        format: Option<String>,
    },
}

fn parse_format(f: Option<&str>) -> Result<Option<bool>, String> {
    match f {
        None => Ok(None),
        Some("json") => Ok(Some(false)),
        Some("binary") => Ok(Some(true)),
        Some(o) => Err(format!(
            "format: expected \"json\" or \"binary\", got {o:?}"
        )),
    }
}

/// The snapshot fields a job's stream can carry, from its case.
fn known_fields(case_json: &str) -> &'static [&'static str] {
    let physics = serde_json::from_str::<Value>(case_json)
        .ok()
        .and_then(|v| v.get("physics").cloned());
    match physics {
        Some(p) if p.get("heat").is_some() => &["T"],
        _ => &["vx", "vy", "rho", "p"],
    }
}

/// Checks a client's settings: a bad value is named, never clamped or ignored.
fn check_opts(
    fields: Option<&[String]>,
    max_points: Option<usize>,
    known: &[&str],
) -> Result<(), String> {
    if let Some(m) = max_points {
        if !(1..=SNAPSHOT_CAP).contains(&m) {
            return Err(format!(
                "max_points: must be within 1..={SNAPSHOT_CAP}, got {m}"
            ));
        }
    }
    if let Some(f) = fields {
        if let Some(bad) = f.iter().find(|f| !known.contains(&f.as_str())) {
            return Err(format!(
                "fields: this job's snapshots have no field {bad:?}; they have {}",
                known.join(", ")
            ));
        }
    }
    Ok(())
}

pub async fn stream(
    State(st): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<String>,
    q: Result<Query<StreamQuery>, QueryRejection>,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Result<Response, Problem> {
    let id = job_id(&id)?;
    let Query(q) = q.map_err(|e| Problem::new(P::InvalidParameter, e.body_text()))?;
    let rec = super::api::visible_record(&st, &who, id)?;
    let binary = parse_format(q.format.as_deref())
        .map_err(|e| Problem::new(P::InvalidParameter, e))?
        .unwrap_or(false);
    let fields: Option<Vec<String>> = q.fields.as_deref().map(|f| {
        f.split(',')
            .map(|s| s.trim().to_owned())
            .filter(|s| !s.is_empty())
            .collect()
    });
    let known = known_fields(&rec.case_json);
    check_opts(fields.as_deref(), q.max_points, known)
        .map_err(|e| Problem::new(P::InvalidParameter, e))?;
    let opts = Opts {
        fields,
        max_points: q.max_points.unwrap_or(DEFAULT_MAX_POINTS),
        binary,
        known,
    };
    let hub = match st.mgr.hub(id) {
        Some(h) => h,
        None => {
            let dir = st.mgr.job_dir(id);
            tokio::task::spawn_blocking(move || ended_hub(&rec, &dir))
                .await
                .map_err(Problem::internal)?
        }
    };
    let ws = ws.map_err(|e| {
        Problem::new(
            P::InvalidParameter,
            format!("expected a WebSocket upgrade: {}", e.body_text()),
        )
    })?;
    let shutdown = st.shutdown.clone();
    let ping = st.config.ws_ping_interval;
    Ok(ws
        // Clients send only short control messages. tungstenite zeroes its whole free read
        // capacity before every read attempt, and every client is polled for input each time
        // a message wakes it: at the 128 KiB default, 1 000 clients memset 128 MB per message
        // (13 % of the server's CPU in the stalled-clients bench, perf). 4 KiB costs 32×
        // less; a longer message still arrives (the buffer grows up to max_message_size).
        .read_buffer_size(4 << 10)
        // A stalled client holds at most this much beside the socket's own buffer; its writes
        // then wait (and the connection's idle timeout ends them), never the solver.
        .write_buffer_size(64 << 10)
        .max_write_buffer_size(1 << 20)
        .max_message_size(64 << 10)
        .on_upgrade(move |socket| client(socket, hub, q.since, opts, shutdown, ping)))
}

/// The score of a finished run's final state: the profiles of [`crate::run::live::live_score`]
/// and the errors of its `summary.json` when it has one (they are the run's own figures: for a
/// transient reference the maximum over the run's snapshots, for a stopped run its state at the
/// stop), so the last `score` of any finished job is its summary's.
pub fn final_score(
    case: &crate::cases::Case,
    last: &crate::sph::snapshot::Snapshot,
    dir: &std::path::Path,
) -> Option<crate::run::live::LiveScore> {
    let mut sc = crate::run::live::live_score(case, last)?;
    let summary = std::fs::read(dir.join("summary.json"))
        .ok()
        .and_then(|b| serde_json::from_slice::<crate::run::Summary>(&b).ok());
    if let Some(s) = summary {
        if !s.errors.is_empty() {
            sc.errors = s.errors;
        }
        // `final.json` does not record its step; the summary does.
        sc.step = s.steps;
        sc.time = s.simulated_time;
    }
    Some(sc)
}

/// A hub for a job that is no longer in memory (ended before a restart, or evicted): status,
/// the residual history from `residuals.csv`, the final state from `final.json`, `end`.
fn ended_hub(rec: &super::store::JobRecord, dir: &std::path::Path) -> Arc<Hub> {
    let hub = Arc::new(Hub::new(rec.id));
    let info = status_info(rec);
    hub.publish_status(serde_json::to_value(&info).unwrap_or(Value::Null));
    if !matches!(rec.status, JobStatus::Dismissed) {
        if let Some((header, rows)) = residual_rows(&dir.join("residuals.csv")) {
            hub.set_columns(header);
            if !rows.is_empty() {
                hub.publish_rows(rows);
            }
        }
        if let Ok(snap) = crate::io::json::read_final_json(&dir.join("final.json")) {
            let total = snap.len();
            let score = crate::cases::parse_case(&rec.case_json)
                .ok()
                .and_then(|case| final_score(&case, &snap, dir));
            let snap = if total > SNAPSHOT_CAP {
                decimate(&snap, SNAPSHOT_CAP, None)
            } else {
                snap
            };
            hub.publish_snapshot(Arc::new(snap), total);
            if let Some(sc) = score {
                hub.publish_score(serde_json::to_value(&sc).unwrap_or(Value::Null));
            }
        }
    }
    if rec.status.is_terminal() {
        let summary: Value = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(Value::Null);
        hub.publish_end(json!({ "status": rec.status, "message": rec.message, "requeued": false, "summary": summary }));
    }
    hub
}

/// The header and rows of a results folder's `residuals.csv` (`step, time, dt, residuals…`), as
/// the stream's history holds them; a cell that does not parse is NaN.
pub(crate) fn residual_rows(path: &std::path::Path) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let (header, rows) = crate::io::csv::read_csv(path).ok()?;
    let rows = rows
        .iter()
        .map(|r| {
            r.iter()
                .map(|c| c.trim().parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    Some((header, rows))
}

/// The stream's code of a particle kind: 0 fluid, 1 boundary (walls, ghosts).
pub fn kind_code(k: ParticleKind) -> f32 {
    match k {
        ParticleKind::Fluid => 0.0,
        ParticleKind::Boundary => 1.0,
    }
}

/// Renders the latest snapshot for one client, JSON or binary.
fn snapshot_message(job: Uuid, seq: u64, frame: &SnapFrame, opts: &Opts) -> Message {
    let s = decimate(&frame.snap, opts.max_points, opts.fields.as_deref());
    if opts.binary {
        return Message::Binary(encode_binary(job, seq, &s, frame.total).into());
    }
    let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let mut fields = serde_json::Map::new();
    let mut units = serde_json::Map::new();
    units.insert("x".into(), "m".into());
    units.insert("y".into(), "m".into());
    if s.is_3d() {
        units.insert("z".into(), "m".into());
    }
    for f in &s.fields {
        fields.insert(f.name.clone(), json!(f32s(&f.values)));
        units.insert(f.name.clone(), json!(f.unit));
    }
    let kind: Vec<u8> = s.kind.iter().map(|&k| kind_code(k) as u8).collect();
    let mut data = json!({
        "step": s.step, "time": s.time, "count": s.len(), "total": frame.total,
        "x": f32s(&s.x), "y": f32s(&s.y), "fields": fields, "units": units, "kind": kind,
    });
    // A 3D state's third coordinate; 2D messages are unchanged.
    if s.is_3d() {
        data["z"] = json!(f32s(&s.z));
    }
    Message::Text(render(job, Kind::Snapshot, seq, &data).into())
}

/// One binary snapshot frame (layout: `api/ws-protocol.md`) of `s`, `total` particles before
/// decimation: the stream's frames and `GET /jobs/{id}/snapshots/{index}` share it.
pub fn encode_binary(job: Uuid, seq: u64, s: &Snapshot, total: usize) -> Vec<u8> {
    let mut arrays = vec![
        json!({"name": "x", "unit": "m"}),
        json!({"name": "y", "unit": "m"}),
    ];
    // A 3D state's z follows y; 2D frames are unchanged.
    let z: &[f64] = if s.is_3d() { &s.z } else { &[] };
    if s.is_3d() {
        arrays.push(json!({"name": "z", "unit": "m"}));
    }
    arrays.extend(
        s.fields
            .iter()
            .map(|f| json!({"name": f.name, "unit": f.unit})),
    );
    arrays.push(json!({"name": "kind", "unit": "1"}));
    let data = json!({
        "step": s.step, "time": s.time, "count": s.len(), "total": total,
        "encoding": "f32le", "arrays": arrays,
    });
    let mut header = render(job, Kind::Snapshot, seq, &data).into_bytes();
    // Pad the header with spaces so the arrays start on a 4-byte boundary.
    while (4 + header.len()) % 4 != 0 {
        header.push(b' ');
    }
    let n = s.len();
    let mut buf = Vec::with_capacity(4 + header.len() + 4 * n * (4 + s.fields.len()));
    buf.extend_from_slice(&(header.len() as u32).to_le_bytes());
    buf.extend_from_slice(&header);
    for v in [&s.x[..], &s.y[..], z]
        .into_iter()
        .chain(s.fields.iter().map(|f| &f.values[..]))
    {
        for &x in v.iter() {
            buf.extend_from_slice(&(x as f32).to_le_bytes());
        }
    }
    for &k in &s.kind {
        buf.extend_from_slice(&kind_code(k).to_le_bytes());
    }
    buf
}

async fn send(
    socket: &mut WebSocket,
    job: Uuid,
    out: &Out,
    opts: &Opts,
) -> Result<(), axum::Error> {
    let msg = match out {
        Out::Text { text, .. } => Message::Text(text.clone()),
        Out::Snapshot { seq, frame } => {
            frame.encoded(opts.key(*seq), || snapshot_message(job, *seq, frame, opts))
        }
    };
    socket.send(msg).await
}

async fn close(socket: &mut WebSocket, code: u16, reason: &str) {
    let _ = socket
        .send(Message::Close(Some(CloseFrame {
            code,
            reason: reason.to_owned().into(),
        })))
        .await;
}

/// A broadcast entry as this client sends it (`None`: a snapshot that is no longer the latest).
fn to_out(e: &Entry, hub: &Hub) -> Option<Out> {
    match e.kind {
        Kind::Snapshot => hub
            .latest_snapshot()
            .filter(|f| f.seq == e.seq)
            .map(|frame| Out::Snapshot { seq: e.seq, frame }),
        kind => Some(Out::Text {
            seq: e.seq,
            kind,
            text: e.text.clone(),
        }),
    }
}

async fn client(
    mut socket: WebSocket,
    hub: Arc<Hub>,
    since: Option<u64>,
    mut opts: Opts,
    mut shutdown: watch::Receiver<bool>,
    ping_every: Duration,
) {
    let job = hub.job();
    let Subscription { preamble, mut rx } = hub.subscribe(since);
    let mut last_sent = 0u64;
    for out in preamble {
        if send(&mut socket, job, &out, &opts).await.is_err() {
            return;
        }
        last_sent = out.seq();
        if out.is_end() {
            close(&mut socket, 1000, "job ended").await;
            return;
        }
    }
    let mut ping = tokio::time::interval_at(Instant::now() + ping_every, ping_every);
    let mut heard = Instant::now();
    loop {
        tokio::select! {
            incoming = socket.recv() => {
                heard = Instant::now();
                match incoming {
                Some(Ok(Message::Text(t))) => {
                    let reply = match serde_json::from_str::<ClientMsg>(t.as_str()) {
                        Ok(ClientMsg::Subscribe { fields, max_points, format }) => {
                            match parse_format(format.as_deref())
                                .and_then(|b| check_opts(fields.as_deref(), max_points, opts.known).map(|()| b))
                            {
                                Ok(b) => {
                                    if let Some(b) = b { opts.binary = b; }
                                    if let Some(m) = max_points { opts.max_points = m; }
                                    if fields.is_some() { opts.fields = fields; }
                                    None
                                }
                                Err(e) => Some(e),
                            }
                        }
                        Err(e) => Some(format!("ignored a client message: {e}")),
                    };
                    let seq = hub.alloc_seq();
                    let out = match reply {
                        Some(message) => Out::Text { seq, kind: Kind::Log, text: render(job, Kind::Log, seq, &json!({ "message": message, "level": "warn" })).into() },
                        None => match hub.latest_snapshot() {
                            Some(frame) => Out::Snapshot { seq, frame },
                            None => continue,
                        },
                    };
                    if send(&mut socket, job, &out, &opts).await.is_err() { return; }
                    last_sent = seq;
                }
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => {}
            }},
            _ = ping.tick() => {
                if heard.elapsed() > 2 * ping_every {
                    close(&mut socket, 1001, "no answer to pings").await;
                    return;
                }
                if socket.send(Message::Ping(Default::default())).await.is_err() { return; }
            }
            r = rx.recv() => match r {
                Ok(e) => {
                    if e.seq <= last_sent { continue; }
                    let Some(out) = to_out(&e, &hub) else { continue };
                    if send(&mut socket, job, &out, &opts).await.is_err() { return; }
                    last_sent = out.seq();
                    if out.is_end() {
                        close(&mut socket, 1000, "job ended").await;
                        return;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(missed)) => {
                    let mut ended = false;
                    for out in hub.catch_up(last_sent) {
                        if send(&mut socket, job, &out, &opts).await.is_err() { return; }
                        ended |= out.is_end();
                    }
                    if ended {
                        close(&mut socket, 1000, "job ended").await;
                        return;
                    }
                    let seq = hub.alloc_seq();
                    let text = render(job, Kind::Lagged, seq, &json!({
                        "missed": missed, "source": "client",
                        "reason": "this connection read too slowly; messages were skipped (status, end and the latest snapshot were re-sent)",
                    }));
                    if send(&mut socket, job, &Out::Text { seq, kind: Kind::Lagged, text: text.into() }, &opts).await.is_err() { return; }
                    last_sent = seq;
                }
                Err(broadcast::error::RecvError::Closed) => return,
            },
            _ = super::listen::stopped(&mut shutdown) => {
                shutdown_end(&mut socket, &hub, &mut rx, last_sent, &opts).await;
                return;
            }
        }
    }
}

/// A graceful stop: forwards what the job published last (its own `end` when it was requeued),
/// else sends an `end` that says the server is stopping, then closes with 1001.
async fn shutdown_end(
    socket: &mut WebSocket,
    hub: &Hub,
    rx: &mut broadcast::Receiver<Arc<Entry>>,
    mut last_sent: u64,
    opts: &Opts,
) {
    let job = hub.job();
    let mut ended = false;
    while let Ok(e) = rx.try_recv() {
        if e.seq <= last_sent {
            continue;
        }
        if let Some(out) = to_out(&e, hub) {
            if send(socket, job, &out, opts).await.is_err() {
                return;
            }
            last_sent = out.seq();
            ended |= out.is_end();
        }
    }
    if !ended {
        let seq = hub.alloc_seq();
        let status = hub.status().get("status").cloned().unwrap_or(Value::Null);
        let text = render(
            job,
            Kind::End,
            seq,
            &json!({
                "status": status,
                "message": "the server is shutting down; the job carries on after it restarts (reconnect with ?since=)",
                "requeued": matches!(status.as_str(), Some("accepted" | "running")),
                "shutdown": true,
                "summary": null,
            }),
        );
        let out = Out::Text {
            seq,
            kind: Kind::End,
            text: text.into(),
        };
        if send(socket, job, &out, opts).await.is_err() {
            return;
        }
    }
    close(socket, 1001, "server shutting down").await;
}
