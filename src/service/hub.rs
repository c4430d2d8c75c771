//! Per-job message hub behind the WebSocket stream: assigns `seq`, keeps a bounded replay buffer
//! for `?since=SEQ`, a bounded (decimating) residual history, the latest status, end and
//! snapshot, and fans live messages out on a `broadcast` ring (a slow client lags, it never
//! holds the sender back).

use serde::Serialize;
use serde_json::{json, Value};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};
use tokio::sync::broadcast;
use uuid::Uuid;

use crate::sph::snapshot::Snapshot;
/// Message text, shared by every client (cloning it is a reference count, never a copy).
pub use axum::extract::ws::Utf8Bytes;

/// Messages kept for `?since=` resumption.
pub const REPLAY_CAPACITY: usize = 1024;
/// Messages a subscriber may fall behind before it is told it `lagged`.
pub const BROADCAST_CAPACITY: usize = 256;
/// Rows of residual history kept; beyond, every other row is dropped and the stride doubles.
pub const HISTORY_CAPACITY: usize = 4096;

/// Message types of the stream protocol (`api/ws-protocol.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    Status,
    Progress,
    Residuals,
    Snapshot,
    Log,
    Lagged,
    Reset,
    End,
    Score,
}

impl Kind {
    /// Messages a client is always sent, even after lagging.
    pub fn must_deliver(self) -> bool {
        matches!(self, Kind::Status | Kind::End)
    }
}

/// A published message. Snapshot entries carry no text: each client renders the latest frame
/// with its own fields, point budget and format.
#[derive(Debug)]
pub struct Entry {
    pub seq: u64,
    pub kind: Kind,
    pub text: Utf8Bytes,
}

/// Distinct encodings of one snapshot kept (clients with the same fields, point budget and
/// format share one; a client with unusual settings beyond this many is encoded for itself).
pub const ENCODINGS_PER_FRAME: usize = 8;

/// A particle snapshot as published (already capped to the server's largest point budget).
#[derive(Debug)]
pub struct SnapFrame {
    pub seq: u64,
    pub snap: Arc<Snapshot>,
    /// Particles in the full snapshot, before any decimation.
    pub total: usize,
    /// Encoded messages by client settings: a snapshot is encoded once per distinct setting,
    /// however many clients receive it.
    cache: Mutex<Vec<(String, axum::extract::ws::Message)>>,
}

impl SnapFrame {
    pub fn new(seq: u64, snap: Arc<Snapshot>, total: usize) -> Self {
        Self {
            seq,
            snap,
            total,
            cache: Mutex::new(Vec::new()),
        }
    }

    /// The message for `key`, encoded by `make` the first time only.
    pub fn encoded(
        &self,
        key: String,
        make: impl FnOnce() -> axum::extract::ws::Message,
    ) -> axum::extract::ws::Message {
        if let Some((_, m)) = self.cache().iter().find(|(k, _)| *k == key) {
            return m.clone();
        }
        let m = make();
        let mut c = self.cache();
        if c.len() < ENCODINGS_PER_FRAME && !c.iter().any(|(k, _)| *k == key) {
            c.push((key, m.clone()));
        }
        m
    }

    fn cache(&self) -> MutexGuard<'_, Vec<(String, axum::extract::ws::Message)>> {
        self.cache.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Encodings held (for tests).
    pub fn encodings(&self) -> usize {
        self.cache().len()
    }
}

/// What a subscriber is to send.
#[derive(Debug, Clone)]
pub enum Out {
    Text {
        seq: u64,
        kind: Kind,
        text: Utf8Bytes,
    },
    Snapshot {
        seq: u64,
        frame: Arc<SnapFrame>,
    },
}

impl Out {
    pub fn seq(&self) -> u64 {
        match self {
            Out::Text { seq, .. } | Out::Snapshot { seq, .. } => *seq,
        }
    }
    pub fn is_end(&self) -> bool {
        matches!(
            self,
            Out::Text {
                kind: Kind::End,
                ..
            }
        )
    }
}

/// Residual history, bounded by decimation.
#[derive(Debug, Default)]
struct History {
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
    stride: u64,
    seen: u64,
}

impl History {
    fn push(&mut self, row: Vec<f64>) {
        // A row not after the last one: the run resumed from a checkpoint (a Slurm requeue)
        // and runs those steps again; they replace the ones the lost session reported.
        if let (Some(&step), Some(last)) = (row.first(), self.rows.last()) {
            if last.first().is_some_and(|&l| step <= l) {
                self.rows.retain(|r| r.first().is_some_and(|&s| s < step));
            }
        }
        let stride = self.stride.max(1);
        self.seen += 1;
        if (self.seen - 1) % stride != 0 {
            return;
        }
        self.rows.push(row);
        if self.rows.len() >= HISTORY_CAPACITY {
            let mut i = 0;
            self.rows.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            self.stride = stride * 2;
        }
    }
}

struct Inner {
    next_seq: u64,
    replay: VecDeque<Arc<Entry>>,
    history: History,
    status: Value,
    end: Option<Value>,
    snapshot: Option<Arc<SnapFrame>>,
    /// The latest `score` data.
    score: Option<Value>,
}

pub struct Hub {
    job: Uuid,
    inner: Mutex<Inner>,
    tx: broadcast::Sender<Arc<Entry>>,
}

/// What a new subscriber gets: messages to send first, then the live receiver.
pub struct Subscription {
    pub preamble: Vec<Out>,
    pub rx: broadcast::Receiver<Arc<Entry>>,
}

/// Renders a protocol message.
pub fn render(job: Uuid, kind: Kind, seq: u64, data: &Value) -> String {
    json!({ "type": kind, "job": job, "seq": seq, "data": data }).to_string()
}

impl Hub {
    pub fn new(job: Uuid) -> Self {
        Self {
            job,
            inner: Mutex::new(Inner {
                next_seq: first_seq(),
                replay: VecDeque::new(),
                history: History::default(),
                status: Value::Null,
                end: None,
                snapshot: None,
                score: None,
            }),
            tx: broadcast::channel(BROADCAST_CAPACITY).0,
        }
    }

    pub fn job(&self) -> Uuid {
        self.job
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn push(&self, g: &mut Inner, kind: Kind, text: String) -> u64 {
        let seq = g.next_seq;
        g.next_seq += 1;
        let e = Arc::new(Entry {
            seq,
            kind,
            text: text.into(),
        });
        if g.replay.len() >= REPLAY_CAPACITY {
            g.replay.pop_front();
        }
        g.replay.push_back(e.clone());
        // No receivers is fine.
        let _ = self.tx.send(e);
        seq
    }

    fn publish_locked(&self, g: &mut Inner, kind: Kind, data: &Value) -> u64 {
        let seq = g.next_seq;
        let text = render(self.job, kind, seq, data);
        self.push(g, kind, text)
    }

    /// Publishes a `progress`, `log` or `lagged` message.
    pub fn publish(&self, kind: Kind, data: &Value) -> u64 {
        let mut g = self.lock();
        self.publish_locked(&mut g, kind, data)
    }

    /// Publishes a `status` message (the job's status info) and remembers it.
    pub fn publish_status(&self, info: Value) -> u64 {
        let mut g = self.lock();
        let seq = self.publish_locked(&mut g, Kind::Status, &info);
        g.status = info;
        seq
    }

    /// Publishes `end`; later subscribers get it right after the history.
    pub fn publish_end(&self, data: Value) -> u64 {
        let mut g = self.lock();
        let seq = self.publish_locked(&mut g, Kind::End, &data);
        g.end = Some(data);
        seq
    }

    /// The latest status info published.
    pub fn status(&self) -> Value {
        self.lock().status.clone()
    }

    pub fn is_ended(&self) -> bool {
        self.lock().end.is_some()
    }

    /// Sets the residual history's column names (`step`, `time`, `dt`, residual names…).
    pub fn set_columns(&self, columns: Vec<String>) {
        self.lock().history.columns = columns;
    }

    /// Appends residual rows to the history and publishes them as one `residuals` message.
    pub fn publish_rows(&self, rows: Vec<Vec<f64>>) -> u64 {
        let mut g = self.lock();
        let data = json!({ "columns": g.history.columns, "rows": rows });
        for r in rows {
            g.history.push(r);
        }
        self.publish_locked(&mut g, Kind::Residuals, &data)
    }

    /// Makes `snap` the latest snapshot and announces it.
    pub fn publish_snapshot(&self, snap: Arc<Snapshot>, total: usize) -> u64 {
        let mut g = self.lock();
        let seq = g.next_seq;
        g.snapshot = Some(Arc::new(SnapFrame::new(seq, snap, total)));
        self.push(&mut g, Kind::Snapshot, String::new())
    }

    /// Publishes a `score` message (the live error against the reference) and remembers it:
    /// a new subscriber gets the latest right after the snapshot.
    pub fn publish_score(&self, data: Value) -> u64 {
        let mut g = self.lock();
        let seq = self.publish_locked(&mut g, Kind::Score, &data);
        g.score = Some(data);
        seq
    }

    pub fn latest_snapshot(&self) -> Option<Arc<SnapFrame>> {
        self.lock().snapshot.clone()
    }

    /// A fresh sequence number for a message sent to one client only.
    pub fn alloc_seq(&self) -> u64 {
        let mut g = self.lock();
        g.next_seq += 1;
        g.next_seq - 1
    }

    /// Highest sequence number handed out so far.
    pub fn last_seq(&self) -> u64 {
        self.lock().next_seq - 1
    }

    fn synth(&self, g: &mut Inner, kind: Kind, data: &Value) -> Out {
        let seq = g.next_seq;
        g.next_seq += 1;
        Out::Text {
            seq,
            kind,
            text: render(self.job, kind, seq, data).into(),
        }
    }

    /// Subscribes. With `since` inside the replay buffer the missed messages are replayed
    /// (older snapshots skipped, only the latest is sent); otherwise (`since` absent, too old
    /// or from the future) the client gets `reset` (if it asked for `since`), the current
    /// status, the residual history, the latest snapshot and, for an ended job, `end`.
    pub fn subscribe(&self, since: Option<u64>) -> Subscription {
        let mut g = self.lock();
        let rx = self.tx.subscribe();
        let latest = g.snapshot.clone();
        let oldest = g.replay.front().map_or(g.next_seq, |e| e.seq);
        let covered = since.is_some_and(|s| s < g.next_seq && s + 1 >= oldest);
        let mut preamble = Vec::new();
        if covered {
            let s = since.unwrap_or(0);
            for e in g.replay.iter().filter(|e| e.seq > s) {
                match e.kind {
                    Kind::Snapshot => {
                        if let Some(f) = latest.as_ref().filter(|f| f.seq == e.seq) {
                            preamble.push(Out::Snapshot {
                                seq: e.seq,
                                frame: f.clone(),
                            });
                        }
                    }
                    kind => preamble.push(Out::Text {
                        seq: e.seq,
                        kind,
                        text: e.text.clone(),
                    }),
                }
            }
            return Subscription { preamble, rx };
        }
        if let Some(s) = since {
            let data = json!({
                "since": s,
                "oldest": oldest,
                "reason": "the requested sequence number is no longer (or not yet) in the replay buffer; the current state follows",
            });
            preamble.push(self.synth(&mut g, Kind::Reset, &data));
        }
        let status = g.status.clone();
        preamble.push(self.synth(&mut g, Kind::Status, &status));
        if !g.history.rows.is_empty() {
            let data =
                json!({ "columns": g.history.columns, "rows": g.history.rows, "history": true });
            preamble.push(self.synth(&mut g, Kind::Residuals, &data));
        }
        if let Some(f) = latest {
            let seq = g.next_seq;
            g.next_seq += 1;
            preamble.push(Out::Snapshot { seq, frame: f });
        }
        if let Some(score) = g.score.clone() {
            preamble.push(self.synth(&mut g, Kind::Score, &score));
        }
        if let Some(end) = g.end.clone() {
            preamble.push(self.synth(&mut g, Kind::End, &end));
        }
        Subscription { preamble, rx }
    }

    /// After a client lagged: the `status`/`end` messages published after `after`, and the
    /// latest snapshot if it is newer.
    pub fn catch_up(&self, after: u64) -> Vec<Out> {
        let g = self.lock();
        let mut out: Vec<Out> = g
            .replay
            .iter()
            .filter(|e| e.seq > after && e.kind.must_deliver())
            .map(|e| Out::Text {
                seq: e.seq,
                kind: e.kind,
                text: e.text.clone(),
            })
            .collect();
        if let Some(f) = g.snapshot.as_ref().filter(|f| f.seq > after) {
            out.push(Out::Snapshot {
                seq: f.seq,
                frame: f.clone(),
            });
            out.sort_by_key(|o| o.seq());
        }
        // `end` is the last message a job publishes, so it is always still in the replay buffer.
        out
    }
}

/// The first `seq` of every hub this process makes: its start time in milliseconds since the
/// Unix epoch, times 1000. A server started later numbers from higher up, so a `?since=` from
/// before a restart is never taken for a message of the new process (it is older than the
/// buffer: `reset`). Below 2⁵³ until the year 2255, so JavaScript clients read it exactly; a
/// hub would need more than 1000 messages per millisecond of the server's uptime to reach the
/// next start's numbers.
fn first_seq() -> u64 {
    static FIRST: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *FIRST.get_or_init(|| {
        let ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64);
        ms.saturating_mul(1000).max(1)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_resent_after_a_resume_replace_the_lost_sessions() {
        let mut h = History::default();
        for step in [0.0, 10.0, 20.0, 30.0, 40.0] {
            h.push(vec![step, 1.0]);
        }
        // Resumed from the checkpoint at step 20: steps 20… are run again.
        for step in [20.0, 30.0] {
            h.push(vec![step, 2.0]);
        }
        let steps: Vec<(f64, f64)> = h.rows.iter().map(|r| (r[0], r[1])).collect();
        assert_eq!(steps, [(0.0, 1.0), (10.0, 1.0), (20.0, 2.0), (30.0, 2.0)]);
    }

    #[test]
    fn replay_resumes_after_since_and_resets_when_too_old() {
        let hub = Hub::new(Uuid::nil());
        hub.publish_status(json!({"status": "running"}));
        for i in 0..(REPLAY_CAPACITY as u64 + 10) {
            hub.publish(Kind::Progress, &json!({ "step": i }));
        }
        let last = hub.last_seq();
        let sub = hub.subscribe(Some(last - 3));
        let seqs: Vec<u64> = sub.preamble.iter().map(|o| o.seq()).collect();
        assert_eq!(seqs, vec![last - 2, last - 1, last]);
        let sub = hub.subscribe(Some(1));
        assert!(matches!(
            &sub.preamble[0],
            Out::Text {
                kind: Kind::Reset,
                ..
            }
        ));
        assert!(matches!(
            &sub.preamble[1],
            Out::Text {
                kind: Kind::Status,
                ..
            }
        ));
        assert!(sub.preamble.windows(2).all(|w| w[0].seq() < w[1].seq()));
    }

    #[test]
    fn history_stays_bounded() {
        let hub = Hub::new(Uuid::nil());
        for i in 0..100_000 {
            hub.publish_rows(vec![vec![i as f64, 0.0, 0.0, 1.0]]);
        }
        let g = hub.lock();
        assert!(g.history.rows.len() < HISTORY_CAPACITY);
        assert!(g.history.rows.len() > HISTORY_CAPACITY / 4);
        assert_eq!(g.history.rows[0][0], 0.0);
    }
}
