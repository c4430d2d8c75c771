//! An adversarial HTTP client for `tait serve`, shared by `tests/http_fuzz.rs` (a short run) and
//! `benches/http_fuzz.rs` (≥ 10⁵ inputs). No fuzzing library: a seeded SplitMix64 generator
//! builds raw HTTP/1.1 requests byte by byte — so malformed framing is really sent — and they go
//! over `std::net::TcpStream` to a real `tait serve` child process.
//!
//! The oracle ([`run`]):
//! - no 5xx, except `503 queue-full` on `POST /jobs` (the designed back-pressure, a problem
//!   document with `Retry-After`);
//! - a well-framed request is always answered (never closed or reset without a response); on a
//!   keep-alive connection the server may close after an answer (RFC 9112 §9.3.1), so a request
//!   that finds it closed is retried once on a fresh connection and counted as an exception;
//! - every 4xx to a well-framed request is `application/problem+json`. Counted in
//!   [`FuzzReport::exceptions`] instead, never hidden: hyper's bare 4xx to requests it rejects
//!   before routing (ill-framed, or over its limits: 414 / 431), and the [`KNOWN`] defects;
//! - every request is answered or its connection closed within [`REQUEST_BOUND`];
//! - after every [`HEALTH_EVERY`] inputs the process is alive and `GET /healthz` answers 200
//!   within [`HEALTH_BOUND`];
//! - at the end the server's stderr contains no `panicked`.
//!
//! Jobs: the server runs with [`SERVER_ENV`] (`TAIT_MAX_CONCURRENT_JOBS=1`,
//! `TAIT_QUEUE_CAPACITY=4`, a 64 KiB body limit, 20 000 particles, one rayon thread), the cases
//! the generator starts from are shrunk ([`shrink`]: nx 8, `max_steps` 20, `t_end` 0.01 s, no
//! VTK), and every job a fuzz input creates is dismissed at once with `DELETE /jobs/{id}`.
#![allow(dead_code)]

use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a request may take to be answered (or its connection closed). Generous: the machine
/// is shared by several compilers, and the slowest legitimate request (a case check of a
/// ≤ 20 000-particle case) takes milliseconds.
pub const REQUEST_BOUND: Duration = Duration::from_secs(5);
/// `GET /healthz` must answer within this (the issue's liveness bound).
pub const HEALTH_BOUND: Duration = Duration::from_secs(1);
/// Inputs between liveness checks.
pub const HEALTH_EVERY: u64 = 1000;
/// The body limit the fuzzed server runs with (`TAIT_MAX_BODY_BYTES`), small so oversized
/// bodies stay cheap to send 10⁵ times.
pub const BODY_LIMIT: usize = 64 * 1024;
/// Bare 4xx answers to well-framed requests that are known, reported and not yet fixed: they are
/// counted in [`FuzzReport::exceptions`] under `KNOWN`, not as violations, so the run still
/// finds everything else. Remove an entry once its fix lands.
pub struct Known {
    pub status: u16,
    pub content_type: &'static str,
    pub body_prefix: &'static str,
    pub why: &'static str,
}

/// Both entries found by the first runs (axum's text/plain `Path` rejection of invalid UTF-8,
/// and ServeFile's bare 416) were fixed by the problem+json mapper (`service::edge`); the
/// list stays for the next finding.
pub const KNOWN: &[Known] = &[];

/// Violations kept in full (the rest are only counted).
const MAX_KEPT: usize = 40;

// ---------------------------------------------------------------------------------------------
// PRNG

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, statistically sound for test generation, and
/// the same sequence on every platform.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    /// The generator for input `index` of a run with `seed`: every input is reproducible on its
    /// own (`--seed S --only INDEX`).
    pub fn for_input(seed: u64, index: u64) -> Self {
        let mut r = Rng(seed ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03));
        r.next_u64();
        r
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`; the modulo bias is irrelevant here).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + self.below(hi - lo + 1)
    }
    pub fn chance(&mut self, p: f64) -> bool {
        ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64) < p
    }
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

// ---------------------------------------------------------------------------------------------
// The server under test

/// A `tait serve` child process on a loopback port with a temporary data folder; killed on
/// drop (also when a test panics).
pub struct ServerProcess {
    child: Child,
    pub addr: SocketAddr,
    pub pid: u32,
    stderr_path: PathBuf,
    // Held so the server's stdout stays open, and the folder lives as long as the server.
    _stdout: BufReader<ChildStdout>,
    _dir: tempfile::TempDir,
}

impl ServerProcess {
    /// Starts `tait serve --addr 127.0.0.1:0 --data TMP` with `env`, and waits for its
    /// `listening on http://ADDR` line.
    pub fn start(env: &[(&str, &str)]) -> Result<ServerProcess, String> {
        let dir = tempfile::tempdir().map_err(|e| format!("tempdir: {e}"))?;
        let stderr_path = dir.path().join("server.stderr");
        let stderr = std::fs::File::create(&stderr_path).map_err(|e| format!("stderr: {e}"))?;
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_tait"));
        cmd.args(["serve", "--addr", "127.0.0.1:0", "--data"])
            .arg(dir.path().join("data"))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(stderr));
        for (k, v) in env {
            cmd.env(k, v);
        }
        let mut child = cmd.spawn().map_err(|e| format!("spawn tait: {e}"))?;
        let pid = child.id();
        let stdout = child.stdout.take().ok_or("no stdout")?;
        let mut stdout = BufReader::new(stdout);
        let mut line = String::new();
        let read = stdout.read_line(&mut line);
        let addr = line
            .trim()
            .strip_prefix("listening on http://")
            .and_then(|a| a.parse().ok());
        match (read, addr) {
            (Ok(_), Some(addr)) => Ok(ServerProcess {
                child,
                addr,
                pid,
                stderr_path,
                _stdout: stdout,
                _dir: dir,
            }),
            (r, _) => {
                let _ = child.kill();
                let _ = child.wait();
                let err = std::fs::read_to_string(&stderr_path).unwrap_or_default();
                Err(format!("server did not start ({r:?}, {line:?}): {err}"))
            }
        }
    }

    /// Whether the process is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    /// Lines of stderr that report a panic.
    pub fn panics(&self) -> Vec<String> {
        self.stderr()
            .lines()
            .filter(|l| l.contains("panicked"))
            .map(str::to_owned)
            .collect()
    }
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

// ---------------------------------------------------------------------------------------------
// A raw HTTP/1.1 client

/// A response head (and body, when it was delimited).
#[derive(Debug, Clone)]
pub struct Response {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Response {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
    pub fn is_problem(&self) -> bool {
        self.header("content-type")
            .is_some_and(|c| c.starts_with("application/problem+json"))
    }
}

/// What came back for one request.
#[derive(Debug, Clone)]
pub enum Outcome {
    Response(Response),
    /// EOF before a complete response head.
    Closed,
    /// A connection error before a complete response head (reset, refused).
    Reset(String),
    /// Nothing within the deadline.
    Timeout,
}

impl Outcome {
    fn key(&self) -> String {
        match self {
            Outcome::Response(r) => r.status.to_string(),
            Outcome::Closed => "closed".into(),
            Outcome::Reset(_) => "reset".into(),
            Outcome::Timeout => "timeout".into(),
        }
    }
}

/// A connection with its unread bytes (for keep-alive).
pub struct Conn {
    stream: TcpStream,
    buf: Vec<u8>,
}

impl Conn {
    pub fn open(addr: SocketAddr, timeout: Duration) -> std::io::Result<Conn> {
        let stream = TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_nodelay(true)?;
        stream.set_write_timeout(Some(timeout))?;
        Ok(Conn {
            stream,
            buf: Vec::new(),
        })
    }

    /// Sends `bytes` (from a second thread when large, so a server that answers before it
    /// has read everything is still heard) and reads one response until `deadline`.
    /// `half_close` shuts the write side after sending (for requests that end mid-message, so
    /// the server sees EOF rather than waiting for bytes that never come).
    pub fn exchange(
        &mut self,
        bytes: &[u8],
        head: bool,
        half_close: bool,
        deadline: Instant,
    ) -> Outcome {
        if bytes.len() <= 16 * 1024 {
            if let Err(e) = self.stream.write_all(bytes) {
                // Read anyway: the server may have answered and closed.
                let o = self.read_response(head, deadline);
                return match o {
                    Outcome::Response(_) => o,
                    _ => Outcome::Reset(format!("write: {e}")),
                };
            }
            if half_close {
                let _ = self.stream.shutdown(Shutdown::Write);
            }
            return self.read_response(head, deadline);
        }
        let Ok(mut w) = self.stream.try_clone() else {
            return Outcome::Reset("try_clone".into());
        };
        std::thread::scope(|s| {
            s.spawn(move || {
                let _ = w.write_all(bytes);
                if half_close {
                    let _ = w.shutdown(Shutdown::Write);
                }
            });
            let o = self.read_response(head, deadline);
            // The writer may be stuck on a full socket buffer: unblock it.
            if !matches!(o, Outcome::Response(_)) {
                let _ = self.stream.shutdown(Shutdown::Both);
            }
            o
        })
    }

    /// Reads more bytes into the buffer; `Ok(0)` at EOF.
    fn fill(&mut self, deadline: Instant) -> Result<usize, Outcome> {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(Outcome::Timeout);
        }
        let _ = self.stream.set_read_timeout(Some(left));
        let mut chunk = [0u8; 16 * 1024];
        match self.stream.read(&mut chunk) {
            Ok(n) => {
                self.buf.extend_from_slice(&chunk[..n]);
                Ok(n)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Err(Outcome::Timeout)
            }
            Err(e) => Err(Outcome::Reset(e.to_string())),
        }
    }

    /// Reads one final response (skipping `100 Continue` and other interim 1xx but 101).
    pub fn read_response(&mut self, head: bool, deadline: Instant) -> Outcome {
        loop {
            let o = self.read_one(head, deadline);
            match &o {
                Outcome::Response(r) if (100..200).contains(&r.status) && r.status != 101 => {}
                _ => return o,
            }
        }
    }

    fn read_one(&mut self, head: bool, deadline: Instant) -> Outcome {
        // The head.
        let end = loop {
            if let Some(i) = find(&self.buf, b"\r\n\r\n") {
                break i + 4;
            }
            if self.buf.len() > 1 << 20 {
                return Outcome::Reset("response head over 1 MiB".into());
            }
            match self.fill(deadline) {
                Ok(0) => return Outcome::Closed,
                Ok(_) => {}
                Err(o) => return o,
            }
        };
        let head_text = String::from_utf8_lossy(&self.buf[..end]).into_owned();
        self.buf.drain(..end);
        let mut lines = head_text.split("\r\n");
        let status_line = lines.next().unwrap_or_default();
        let status = status_line
            .split(' ')
            .nth(1)
            .and_then(|s| s.parse::<u16>().ok());
        let Some(status) = status else {
            return Outcome::Reset(format!("bad status line {status_line:?}"));
        };
        let headers: Vec<(String, String)> = lines
            .filter_map(|l| l.split_once(':'))
            .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
            .collect();
        let mut resp = Response {
            status,
            headers,
            body: Vec::new(),
        };
        // The body, where it is delimited (a 101 hands the connection to WebSocket).
        if head || status < 200 || status == 204 || status == 304 {
            return Outcome::Response(resp);
        }
        let chunked = resp
            .header("transfer-encoding")
            .is_some_and(|t| t.to_ascii_lowercase().contains("chunked"));
        if chunked {
            loop {
                let line_end = loop {
                    if let Some(i) = find(&self.buf, b"\r\n") {
                        break i;
                    }
                    match self.fill(deadline) {
                        Ok(0) | Err(_) => return Outcome::Response(resp),
                        Ok(_) => {}
                    }
                };
                let size_text = String::from_utf8_lossy(&self.buf[..line_end]).into_owned();
                let size =
                    usize::from_str_radix(size_text.split(';').next().unwrap_or("").trim(), 16)
                        .unwrap_or(0);
                self.buf.drain(..line_end + 2);
                while self.buf.len() < size + 2 {
                    match self.fill(deadline) {
                        Ok(0) | Err(_) => return Outcome::Response(resp),
                        Ok(_) => {}
                    }
                }
                resp.body.extend_from_slice(&self.buf[..size]);
                self.buf.drain(..size + 2);
                if size == 0 {
                    return Outcome::Response(resp);
                }
            }
        }
        if let Some(n) = resp
            .header("content-length")
            .and_then(|v| v.parse::<usize>().ok())
        {
            while self.buf.len() < n {
                match self.fill(deadline) {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {}
                }
            }
            let n = n.min(self.buf.len());
            resp.body = self.buf.drain(..n).collect();
        }
        Outcome::Response(resp)
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// VmRSS of process `pid`, MiB (NaN if it cannot be read).
pub fn rss_mib(pid: u32) -> f64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

/// The bytes of one well-framed HTTP/1.1 request: a JSON `body` with its length, and
/// `connection: close` when `close`.
fn frame(addr: SocketAddr, method: &str, path: &str, body: Option<&[u8]>, close: bool) -> Vec<u8> {
    let mut req = format!("{method} {path} HTTP/1.1\r\nhost: {addr}\r\n");
    if close {
        req.push_str("connection: close\r\n");
    }
    if let Some(b) = body {
        req.push_str(&format!(
            "content-type: application/json\r\ncontent-length: {}\r\n",
            b.len()
        ));
    }
    req.push_str("\r\n");
    let mut bytes = req.into_bytes();
    if let Some(b) = body {
        bytes.extend_from_slice(b);
    }
    bytes
}

/// One well-formed request on a fresh connection (set-up and liveness checks).
pub fn simple(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&[u8]>,
    timeout: Duration,
) -> Outcome {
    let bytes = frame(addr, method, path, body, true);
    let deadline = Instant::now() + timeout;
    match Conn::open(addr, timeout) {
        Ok(mut c) => c.exchange(&bytes, method == "HEAD", false, deadline),
        Err(e) => Outcome::Reset(format!("connect: {e}")),
    }
}

fn simple_json(addr: SocketAddr, method: &str, path: &str, body: Option<&[u8]>) -> Option<Value> {
    match simple(addr, method, path, body, REQUEST_BOUND) {
        Outcome::Response(r) if (200..300).contains(&r.status) => {
            serde_json::from_slice(&r.body).ok()
        }
        _ => None,
    }
}

// ---------------------------------------------------------------------------------------------
// The generator

/// A fuzz input: one request, or several well-framed ones on a keep-alive connection.
#[derive(Debug, Clone)]
pub struct Input {
    pub requests: Vec<Request>,
}

/// One raw request and what the oracle may expect of it.
#[derive(Debug, Clone)]
pub struct Request {
    pub bytes: Vec<u8>,
    /// Valid HTTP/1.1 framing: it must be answered.
    pub well_framed: bool,
    /// Over a size limit of the HTTP layer (request-target > 64 KiB, a header > 60 kB, more
    /// than 100 headers): hyper answers before routing, so without a problem document.
    pub limit: bool,
    /// HEAD: the response has no body.
    pub head: bool,
    /// HTTP/1.0 (no keep-alive: the server closes after answering).
    pub http10: bool,
    /// Ends mid-message: the client shuts its write side after sending.
    pub half_close: bool,
    /// `POST /jobs` (where `503 queue-full` is the designed answer to a full queue).
    pub submits: bool,
    /// What the generator did, for the report.
    pub label: String,
}

/// What the generator knows about the server: shipped cases (shrunk), the routes of
/// `api/openapi.json`, and ids of real jobs.
pub struct Corpus {
    pub cases: Vec<(String, Value)>,
    pub routes: Vec<(String, Vec<String>)>,
    /// A finished job whose result files exist (for results/Range inputs).
    pub done_job: String,
    pub result_files: Vec<String>,
}

/// The routes and methods in `api/openapi.json`.
pub fn openapi_routes() -> Vec<(String, Vec<String>)> {
    let doc: Value = serde_json::from_str(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/api/openapi.json"
    )))
    .expect("api/openapi.json is JSON");
    doc["paths"]
        .as_object()
        .expect("paths")
        .iter()
        .map(|(p, ops)| {
            let methods = ops
                .as_object()
                .map(|o| o.keys().map(|m| m.to_ascii_uppercase()).collect())
                .unwrap_or_default();
            (p.clone(), methods)
        })
        .collect()
}

/// Cuts a case down so a job made from it runs for milliseconds.
pub fn shrink(mut case: Value) -> Value {
    case["resolution"] = serde_json::json!({ "nx": 8 });
    if let Some(run) = case.get_mut("run").and_then(Value::as_object_mut) {
        run.insert("max_steps".into(), 20.into());
        if run.contains_key("t_end") {
            run.insert("t_end".into(), 0.01.into());
        }
    }
    if let Some(out) = case.get_mut("output").and_then(Value::as_object_mut) {
        out.insert("vtk".into(), false.into());
    }
    case
}

impl Corpus {
    /// Fetches the shipped cases from the server and runs one tiny job to completion.
    pub fn load(addr: SocketAddr) -> Result<Corpus, String> {
        let list = simple_json(addr, "GET", "/cases", None).ok_or("GET /cases")?;
        let mut cases = Vec::new();
        for c in list["cases"].as_array().ok_or("cases")? {
            let name = c["name"].as_str().ok_or("name")?.to_owned();
            let case = simple_json(addr, "GET", &format!("/cases/{name}"), None)
                .ok_or_else(|| format!("GET /cases/{name}"))?;
            cases.push((name, shrink(case)));
        }
        let plate = cases
            .iter()
            .find(|(n, _)| n == "heat_plate")
            .ok_or("no heat_plate")?
            .1
            .to_string();
        let info = simple_json(addr, "POST", "/jobs", Some(plate.as_bytes())).ok_or("POST")?;
        let id = info["jobID"].as_str().ok_or("jobID")?.to_owned();
        let t0 = Instant::now();
        loop {
            let s = simple_json(addr, "GET", &format!("/jobs/{id}"), None).ok_or("GET job")?;
            if s["status"] == "successful" {
                break;
            }
            if t0.elapsed() > Duration::from_secs(60) {
                return Err(format!("set-up job did not finish: {s}"));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let files =
            simple_json(addr, "GET", &format!("/jobs/{id}/results"), None).ok_or("GET results")?;
        let result_files = files["files"]
            .as_array()
            .map(|fs| {
                fs.iter()
                    .filter_map(|f| f["name"].as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default();
        Ok(Corpus {
            cases,
            routes: openapi_routes(),
            done_job: id,
            result_files,
        })
    }
}

/// A JSON tree whose leaves may be any text, so the generator can write what `serde_json::Value`
/// cannot hold (1e309, duplicate keys, 10⁴ levels of nesting).
#[derive(Debug, Clone)]
enum J {
    Raw(String),
    Arr(Vec<J>),
    Obj(Vec<(String, J)>),
}

impl J {
    fn from(v: &Value) -> J {
        match v {
            Value::Array(a) => J::Arr(a.iter().map(J::from).collect()),
            Value::Object(o) => J::Obj(o.iter().map(|(k, v)| (k.clone(), J::from(v))).collect()),
            other => J::Raw(other.to_string()),
        }
    }
    fn emit(&self, out: &mut String) {
        match self {
            J::Raw(s) => out.push_str(s),
            J::Arr(a) => {
                out.push('[');
                for (i, v) in a.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    v.emit(out);
                }
                out.push(']');
            }
            J::Obj(o) => {
                out.push('{');
                for (i, (k, v)) in o.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    out.push_str(&Value::String(k.clone()).to_string());
                    out.push(':');
                    v.emit(out);
                }
                out.push('}');
            }
        }
    }
    /// Number of nodes (for choosing one uniformly).
    fn count(&self) -> usize {
        1 + match self {
            J::Raw(_) => 0,
            J::Arr(a) => a.iter().map(J::count).sum(),
            J::Obj(o) => o.iter().map(|(_, v)| v.count()).sum(),
        }
    }
    /// The node at pre-order position `i` (`i < self.count()`).
    fn nth(&mut self, i: usize) -> &mut J {
        fn go<'a>(j: &'a mut J, i: &mut usize) -> Option<&'a mut J> {
            if *i == 0 {
                return Some(j);
            }
            *i -= 1;
            match j {
                J::Raw(_) => None,
                J::Arr(a) => a.iter_mut().find_map(|v| go(v, i)),
                J::Obj(o) => o.iter_mut().find_map(|(_, v)| go(v, i)),
            }
        }
        let mut k = i;
        go(self, &mut k).expect("index below the node count")
    }
}

const NUMBERS: &[&str] = &[
    "1e308",
    "-1e308",
    "1e309",
    "-0",
    "-0.0",
    "5e-324",
    "1e-400",
    "0",
    "-1",
    "123456789012345678901234567890",
    "18446744073709551616",
    "-9223372036854775809",
    "\"NaN\"",
    "\"Infinity\"",
    "\"-inf\"",
    "\"1e3\"",
    "NaN",
    "Infinity",
    "0x10",
    "1.",
    ".5",
    "01",
    "1e",
];

fn random_scalar(r: &mut Rng) -> J {
    J::Raw(match r.below(8) {
        0 => "null".into(),
        1 => "true".into(),
        2 => "\"\"".into(),
        3 => "[]".into(),
        4 => "{}".into(),
        5 => format!("\"{}\"", "x".repeat(r.range(1, 40))),
        6 => "\"\\u0000\\ud800\"".into(),
        _ => r.pick(NUMBERS).to_string(),
    })
}

/// A case body, mutated structurally (0–3 times) and then perhaps textually.
fn body_json(r: &mut Rng, corpus: &Corpus) -> (Vec<u8>, String) {
    let (name, case) = r.pick(&corpus.cases);
    let mut j = J::from(case);
    let mut what = vec![name.clone()];
    for _ in 0..r.below(4) {
        let n = j.count();
        let node = j.nth(r.below(n));
        match r.below(8) {
            0 => {
                if let J::Obj(o) = node {
                    if !o.is_empty() {
                        let k = r.below(o.len());
                        what.push(format!("drop {}", o[k].0));
                        o.remove(k);
                    }
                }
            }
            1 => {
                if let J::Obj(o) = node {
                    if !o.is_empty() {
                        let k = r.below(o.len());
                        let mut dup = o[k].clone();
                        if r.chance(0.5) {
                            dup.1 = random_scalar(r);
                        }
                        what.push(format!("dup {}", dup.0));
                        o.push(dup);
                    }
                }
            }
            2 | 3 => {
                what.push("retype".into());
                *node = random_scalar(r);
            }
            4 => {
                what.push("number".into());
                *node = J::Raw(r.pick(NUMBERS).to_string());
            }
            5 => {
                let depth = if r.chance(0.5) {
                    10_000
                } else {
                    r.range(100, 2000)
                };
                what.push(format!("nest {depth}"));
                *node = J::Raw(if r.chance(0.5) {
                    format!("{}{}", "[".repeat(depth), "]".repeat(depth))
                } else {
                    format!("{}1{}", "{\"a\":".repeat(depth), "}".repeat(depth))
                });
            }
            6 => {
                let n = r.range(1000, 12_000);
                what.push(format!("array {n}"));
                let item = r
                    .pick(&["0", "1e308", "null", "[0,0]", "\"x\""])
                    .to_string();
                *node = J::Raw(format!("[{}]", vec![item; n].join(",")));
            }
            _ => {
                if let J::Obj(o) = node {
                    what.push("unknown field".into());
                    o.push((format!("zz{}", r.below(100)), random_scalar(r)));
                }
            }
        }
    }
    let mut s = String::new();
    j.emit(&mut s);
    let mut b = s.into_bytes();
    if r.chance(0.3) {
        match r.below(5) {
            0 => {
                let at = r.below(b.len());
                b.truncate(at);
                what.push(format!("truncate {at}"));
            }
            1 => {
                for _ in 0..r.range(1, 4) {
                    let at = r.below(b.len() + 1);
                    let bad = *r.pick(&[0xffu8, 0xfe, 0xc0, 0x80, 0xed]);
                    b.insert(at, bad);
                }
                what.push("non-utf8".into());
            }
            2 => {
                let n = r.range(BODY_LIMIT + 1, 3 * BODY_LIMIT);
                b.resize(n, b' ');
                what.push(format!("oversize {n}"));
            }
            3 => {
                let at = r.below(b.len());
                b[at] ^= 1 << r.below(8);
                what.push("bitflip".into());
            }
            _ => {
                b = r
                    .pick(&["", "null", "[]", "1", "\"s\"", "{", "{}", "\u{feff}{}"])
                    .as_bytes()
                    .to_vec();
                what.push("tiny".into());
            }
        }
    }
    (b, what.join(","))
}

/// A path segment for a route parameter: real values and hostile ones.
fn segment(r: &mut Rng, param: &str, corpus: &Corpus) -> String {
    let hostile: &[&str] = &[
        "",
        "..",
        ".",
        "%2e%2e",
        "%ff%fe",
        "%00",
        "%E2%98%83",
        "%C0%AF",
        "%",
        "%zz",
        "%2F",
        "-1",
        "0",
        "00000000-0000-0000-0000-000000000000",
        "ffffffff-ffff-ffff-ffff-ffffffffffff",
        "not-a-uuid",
        "%7B%7D",
        "..%2F..%2Ftait.sqlite",
    ];
    match r.below(10) {
        0..=3 => match param {
            "id" => {
                if r.chance(0.5) {
                    corpus.done_job.clone()
                } else {
                    format!(
                        "{:08x}-{:04x}-4{:03x}-8{:03x}-{:012x}",
                        r.next_u64() as u32,
                        r.next_u64() as u16,
                        r.next_u64() as u16 & 0xfff,
                        r.next_u64() as u16 & 0xfff,
                        r.next_u64() & 0xffff_ffff_ffff
                    )
                }
            }
            "name" => r.pick(&corpus.cases).0.clone(),
            _ => {
                if corpus.result_files.is_empty() || r.chance(0.3) {
                    r.pick(&[
                        "summary.json",
                        "final.json",
                        "../../tait.sqlite",
                        "..%2F..%2Ftait.sqlite",
                        "%2e%2e/%2e%2e/tait.sqlite",
                        ".hidden",
                        "a//b",
                        "/etc/passwd",
                        "snapshots/",
                        "snapshots/../final.json",
                        "final.json%00.txt",
                        "final.json/",
                    ])
                    .to_string()
                } else {
                    r.pick(&corpus.result_files).clone()
                }
            }
        },
        4 => corpus.done_job.to_uppercase().replace('-', ""),
        5 => "a".repeat(r.pick(&[300usize, 10_000, 70_000]).to_owned()),
        6 => {
            // Random bytes, percent-encoded.
            (0..r.range(1, 40))
                .map(|_| format!("%{:02X}", r.below(256)))
                .collect()
        }
        _ => r.pick(hostile).to_string(),
    }
}

const QUERY_PARAMS: &[&str] = &[
    "status",
    "limit",
    "offset",
    "since",
    "max_points",
    "fields",
    "format",
];
const QUERY_VALUES: &[&str] = &[
    "",
    "-1",
    "0",
    "1",
    "50",
    "1000",
    "1001",
    "100000",
    "100001",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999999",
    "1e3",
    "1.5",
    "-0",
    "NaN",
    "abc",
    "%ff%fe",
    "%00",
    "accepted,running",
    "successful",
    "bogus",
    ",,,",
    "json",
    "binary",
    "T,vx,vy",
    "T,T,T,T",
    "+1",
    "%2B1",
    "true",
];

fn query(r: &mut Rng) -> String {
    let n = r.range(1, 5);
    let mut parts = Vec::new();
    for _ in 0..n {
        let k = if r.chance(0.9) {
            r.pick(QUERY_PARAMS).to_string()
        } else {
            r.pick(&["", "x", "limit[]", "%ff", "a=b=c"]).to_string()
        };
        let v = if r.chance(0.1) {
            "9".repeat(r.pick(&[30usize, 10_000]).to_owned())
        } else {
            r.pick(QUERY_VALUES).to_string()
        };
        parts.push(if r.chance(0.05) {
            k
        } else {
            format!("{k}={v}")
        });
    }
    // Repeats of one parameter.
    if r.chance(0.1) {
        let p = parts[0].clone();
        parts.push(p);
    }
    parts.join(if r.chance(0.95) { "&" } else { ";" })
}

fn path(r: &mut Rng, corpus: &Corpus) -> (String, String, bool) {
    // (route template, target, submits-capable)
    let (tmpl, _) = r.pick(&corpus.routes).clone();
    let mut out = String::new();
    for part in tmpl.split('/').skip(1) {
        out.push('/');
        if let Some(p) = part.strip_prefix('{').and_then(|p| p.strip_suffix('}')) {
            out.push_str(&segment(r, p, corpus));
        } else {
            out.push_str(part);
        }
    }
    if out.is_empty() {
        out.push('/');
    }
    if r.chance(0.2) {
        out = match r.below(8) {
            0 => format!("{out}/"),
            1 => out.replacen('/', "//", 1),
            2 => format!("{out}/.."),
            3 => format!("/.{out}"),
            4 => out.to_uppercase(),
            5 => format!("{out}%2F"),
            6 => format!("/x/..{out}"),
            _ => format!("{out}#frag"),
        };
    }
    let wants_query =
        r.chance(0.4) || tmpl == "/jobs" || tmpl.ends_with("/stream") && r.chance(0.7);
    if wants_query && r.chance(0.8) {
        out = format!("{out}?{}", query(r));
    }
    (tmpl, out, true)
}

/// A full request.
fn request(r: &mut Rng, corpus: &Corpus, addr: SocketAddr) -> Request {
    let mut well = true;
    let mut label = Vec::new();
    let (tmpl, mut target, _) = path(r, corpus);
    // hyper refuses request-targets over 64 KiB (414) before any handler runs.
    let mut limit = target.len() > 65_000;
    // The method: mostly one the route has.
    let method: Vec<u8> = match r.below(20) {
        0..=11 => {
            let ms = corpus
                .routes
                .iter()
                .find(|(p, _)| *p == tmpl)
                .map(|(_, m)| m.clone())
                .unwrap_or_default();
            if ms.is_empty() {
                b"GET".to_vec()
            } else {
                r.pick(&ms).as_bytes().to_vec()
            }
        }
        12..=17 => r
            .pick(&["GET", "POST", "PUT", "DELETE", "PATCH", "OPTIONS", "HEAD"])
            .as_bytes()
            .to_vec(),
        18 => r
            .pick(&["get", "FOO", "TRACE", "M-SEARCH", "PROPFIND"])
            .as_bytes()
            .to_vec(),
        _ => {
            well = false;
            label.push("bad-method");
            r.pick(&[
                &b"G\x00T"[..],
                b"",
                b"GE T",
                b"\xff\xfe",
                b"GET\t",
                b"(GET)",
            ])
            .to_vec()
        }
    };
    let head = method == b"HEAD";
    let submits = method == b"POST" && target.starts_with("/jobs") && !target[5..].starts_with('/');
    let mut target_bytes = target.clone().into_bytes();
    if r.chance(0.04) {
        well = false;
        label.push("raw-target-bytes");
        let at = r.range(1, target_bytes.len());
        let junk: &[u8] = r.pick::<&[u8]>(&[
            &b"\x00"[..],
            b" ",
            b"\xff\xfe",
            "\u{2603}".as_bytes(),
            b"\r",
            b"\x7f",
        ]);
        target_bytes.splice(at..at, junk.iter().copied());
    } else if r.chance(0.02) {
        target = r
            .pick(&["*", "http://example.com/healthz", "healthz", "//", "/%"])
            .to_string();
        target_bytes = target.clone().into_bytes();
        label.push("odd-target");
    }
    let version: &[u8] = if r.chance(0.97) {
        b"HTTP/1.1"
    } else {
        let v = *r.pick(&[&b"HTTP/1.0"[..], b"HTTP/9.9", b"HTTP/1", b"http/1.1", b""]);
        if v != b"HTTP/1.0" {
            well = false;
            label.push("bad-version");
        }
        v
    };

    // Headers.
    let mut headers: Vec<(Vec<u8>, Vec<u8>)> = Vec::new();
    if r.chance(0.97) {
        headers.push((b"host".to_vec(), addr.to_string().into_bytes()));
    }
    // The body.
    let wants_body = method == b"POST" || method == b"PUT" || method == b"PATCH" || r.chance(0.05);
    let (mut body, what) = if wants_body {
        if r.chance(0.85) {
            body_json(r, corpus)
        } else {
            let n = r.range(0, 200);
            (
                (0..n).map(|_| r.below(256) as u8).collect(),
                "random bytes".into(),
            )
        }
    } else {
        (Vec::new(), String::new())
    };
    if !what.is_empty() {
        label.push("body");
    }
    if wants_body || r.chance(0.2) {
        let ct = *r.pick(&[
            "application/json",
            "application/json",
            "application/json; charset=utf-8",
            "APPLICATION/JSON",
            "text/plain",
            "application/x-www-form-urlencoded",
            "multipart/form-data; boundary=x",
            "",
            "application/problem+json",
            "application/json; charset=latin1",
            ";;;",
        ]);
        if r.chance(0.9) {
            headers.push((b"content-type".to_vec(), ct.as_bytes().to_vec()));
        }
    }
    if r.chance(0.3) {
        let a = *r.pick(&[
            "*/*",
            "application/json",
            "application/problem+json",
            "text/html",
            "application/json;q=0",
            "image/png, */*;q=0.1",
        ]);
        headers.push((b"accept".to_vec(), a.as_bytes().to_vec()));
        if r.chance(0.05) {
            // A control character is not allowed in a field value (RFC 9110 §5.5).
            well = false;
            label.push("ctl-in-header");
            headers.push((b"accept".to_vec(), b"\x01".to_vec()));
        }
    }
    if tmpl.contains("results") && r.chance(0.5) || r.chance(0.03) {
        let many: String = (0..200).map(|i| format!("{i}-{i},")).collect();
        let ranges = [
            "bytes=0-10",
            "bytes=-5",
            "bytes=10-5",
            "bytes=0-",
            "bytes=99999999999999999999-",
            "bytes=-0",
            "bytes=",
            "bytes=0-0,-1",
            "pages=1",
            "bytes=a-b",
            "bytes=18446744073709551615-18446744073709551615",
            &format!("bytes={many}"),
        ];
        let v = r.pick(&ranges).to_string();
        headers.push((b"range".to_vec(), v.into_bytes()));
        label.push("range");
    }
    if tmpl.ends_with("/stream") && r.chance(0.5) {
        let key = if r.chance(0.8) {
            "dGhlIHNhbXBsZSBub25jZQ=="
        } else {
            *r.pick(&["", "x", "====", "dGhlIHNhbXBsZSBub25jZQ"])
        };
        headers.push((b"connection".to_vec(), b"Upgrade".to_vec()));
        headers.push((b"upgrade".to_vec(), b"websocket".to_vec()));
        headers.push((
            b"sec-websocket-version".to_vec(),
            r.pick(&["13", "8", "", "99"]).as_bytes().to_vec(),
        ));
        headers.push((b"sec-websocket-key".to_vec(), key.as_bytes().to_vec()));
        label.push("ws-upgrade");
    }
    if r.chance(0.02) {
        headers.push((b"expect".to_vec(), b"100-continue".to_vec()));
    }
    if r.chance(0.03) {
        // Huge headers: transport limits, not part of the API.
        let n = *r.pick(&[8_000usize, 60_000, 500_000]);
        headers.push((b"x-big".to_vec(), vec![b'a'; n]));
        label.push("huge-header");
        limit |= n > 60_000;
    }
    if r.chance(0.01) {
        for i in 0..r.range(50, 300) {
            headers.push((format!("x-h{i}").into_bytes(), b"1".to_vec()));
        }
        label.push("many-headers");
        limit = true;
    }
    if r.chance(0.02) {
        well = false;
        label.push("bad-header");
        let h: &[u8] = r.pick::<&[u8]>(&[
            &b"x-nul: a\x00b"[..],
            b"no-colon",
            b" leading: space",
            b"x-crlf: a\rb",
            b"\xff: \xfe",
            b"x: \xff\xfe",
        ]);
        headers.push((h.to_vec(), Vec::new()));
    }

    // Framing of the body.
    let mut half_close = false;
    let mut framing: Vec<u8> = Vec::new();
    let mode = if body.is_empty() && !wants_body {
        if r.chance(0.05) {
            5
        } else {
            0
        }
    } else {
        r.below(20)
    };
    match mode {
        0..=13 => {
            framing.extend_from_slice(format!("content-length: {}\r\n", body.len()).as_bytes())
        }
        14 | 15 => {
            // Valid chunked — in HTTP/1.1 only: an HTTP/1.0 message with Transfer-Encoding
            // has faulty framing (RFC 9112 §6.1), and hyper rightly answers 400.
            if version == b"HTTP/1.0" {
                well = false;
                half_close = true;
            }
            framing.extend_from_slice(b"transfer-encoding: chunked\r\n");
            let mut out = Vec::new();
            for chunk in body.chunks(r.range(1, 4096).max(1)) {
                out.extend_from_slice(format!("{:x}\r\n", chunk.len()).as_bytes());
                out.extend_from_slice(chunk);
                out.extend_from_slice(b"\r\n");
            }
            out.extend_from_slice(b"0\r\n\r\n");
            body = out;
            label.push("chunked");
        }
        16 => {
            well = false;
            half_close = true;
            framing.extend_from_slice(b"transfer-encoding: chunked\r\n");
            let bad: &[u8] = r.pick::<&[u8]>(&[
                &b"zz\r\nabc\r\n0\r\n\r\n"[..],
                b"5\r\nab\r\n0\r\n\r\n",
                b"ffffffffffffffffff\r\n",
                b"3\r\nabc",
                b"-1\r\n\r\n",
                b"3;x=\x00\r\nabc\r\n0\r\n\r\n",
            ]);
            body = bad.to_vec();
            label.push("bad-chunks");
        }
        17 => {
            well = false;
            half_close = true;
            framing.extend_from_slice(
                format!(
                    "content-length: {}\r\ncontent-length: {}\r\n",
                    body.len(),
                    body.len() + 7
                )
                .as_bytes(),
            );
            label.push("dup-content-length");
        }
        18 => {
            well = false;
            half_close = true;
            framing
                .extend_from_slice(format!("content-length: {}\r\n", body.len() + 100).as_bytes());
            label.push("short-body");
        }
        19 => {
            well = false;
            half_close = true;
            framing.extend_from_slice(
                format!(
                    "content-length: {}\r\ntransfer-encoding: chunked\r\n",
                    body.len()
                )
                .as_bytes(),
            );
            label.push("cl-and-te");
        }
        _ => {
            // A body without any length (HTTP/1.1: no body; the bytes are the next request).
            well = false;
            half_close = true;
            body = b"GET /healthz HTTP/1.1\r\n\r\n".to_vec();
            label.push("undelimited");
        }
    }

    let mut bytes = Vec::with_capacity(body.len() + 512);
    bytes.extend_from_slice(&method);
    bytes.push(b' ');
    bytes.extend_from_slice(&target_bytes);
    if !version.is_empty() {
        bytes.push(b' ');
        bytes.extend_from_slice(version);
    }
    bytes.extend_from_slice(b"\r\n");
    for (k, v) in &headers {
        bytes.extend_from_slice(k);
        if !v.is_empty() || !k.contains(&b':') {
            bytes.extend_from_slice(b": ");
            bytes.extend_from_slice(v);
        }
        bytes.extend_from_slice(b"\r\n");
    }
    bytes.extend_from_slice(&framing);
    bytes.extend_from_slice(b"\r\n");
    bytes.extend_from_slice(&body);
    if !well && !half_close {
        half_close = true;
    }
    Request {
        bytes,
        well_framed: well,
        limit,
        head,
        http10: version == b"HTTP/1.0",
        half_close,
        submits,
        label: format!(
            "{} {} [{}] {}",
            String::from_utf8_lossy(&method),
            excerpt(target.as_bytes(), 80),
            label.join(" "),
            what
        ),
    }
}

/// Input `index` of the run with `seed`.
pub fn input(seed: u64, index: u64, corpus: &Corpus, addr: SocketAddr) -> Input {
    let mut r = Rng::for_input(seed, index);
    if index % 100 == 50 {
        // Every 100th input submits a shrunk shipped case unmutated, so the run always
        // exercises job creation and dismissal: the random submissions are mutated, framed
        // oddly or aimed at the wrong method most of the time, and whether any of them yields
        // a valid job otherwise depended on how many cases the shipped list holds.
        let (name, case) = r.pick(&corpus.cases);
        let body = case.to_string().into_bytes();
        let bytes = frame(addr, "POST", "/jobs", Some(&body), false);
        return Input {
            requests: vec![Request {
                bytes,
                well_framed: true,
                limit: false,
                head: false,
                http10: false,
                half_close: false,
                submits: true,
                label: format!("POST /jobs [clean submission] {name}"),
            }],
        };
    }
    if r.chance(0.03) {
        // Raw garbage, half a request line, or nothing: never a valid request.
        let bytes: Vec<u8> = match r.below(4) {
            0 => (0..r.range(1, 300)).map(|_| r.below(256) as u8).collect(),
            1 => b"GET /heal".to_vec(),
            2 => Vec::new(),
            _ => b"\r\n\r\n\r\n".to_vec(),
        };
        return Input {
            requests: vec![Request {
                label: format!("garbage {}", excerpt(&bytes, 40)),
                bytes,
                well_framed: false,
                limit: false,
                head: false,
                http10: false,
                half_close: true,
                submits: false,
            }],
        };
    }
    let n = if r.chance(0.2) { r.range(2, 4) } else { 1 };
    let mut requests = Vec::new();
    while requests.len() < n {
        let q = request(&mut r, corpus, addr);
        // Only well-framed requests share a connection (after an ill-framed one the stream
        // position is undefined), and only the last may end the message early.
        if n == 1 || (q.well_framed && !q.half_close) {
            requests.push(q);
        }
    }
    Input { requests }
}

/// `bytes` as printable text, cut at `max` bytes.
pub fn excerpt(bytes: &[u8], max: usize) -> String {
    let cut = &bytes[..bytes.len().min(max)];
    let mut s: String = cut
        .iter()
        .flat_map(|&b| std::ascii::escape_default(b))
        .map(char::from)
        .collect();
    if bytes.len() > max {
        s.push_str(&format!("…(+{} bytes)", bytes.len() - max));
    }
    s
}

// ---------------------------------------------------------------------------------------------
// The run

#[derive(Debug, Clone)]
pub struct Options {
    pub inputs: u64,
    pub seed: u64,
    /// Run only this input (a reproduction).
    pub only: Option<u64>,
    /// Print progress every this many inputs (0: never).
    pub progress_every: u64,
}

#[derive(Debug, Clone)]
pub struct Violation {
    pub index: u64,
    pub what: String,
    pub request: String,
}

#[derive(Debug, Default)]
pub struct FuzzReport {
    pub seed: u64,
    pub inputs: u64,
    pub requests: u64,
    pub elapsed: Duration,
    /// Status code (or `closed` / `reset` / `timeout`) → count, well-framed requests.
    pub well: BTreeMap<String, u64>,
    /// The same for ill-framed requests.
    pub ill: BTreeMap<String, u64>,
    /// Tolerated oddities (bare 4xx from the HTTP parser, …) → (count, an example).
    pub exceptions: BTreeMap<String, (u64, String)>,
    pub violations: Vec<Violation>,
    pub violation_count: u64,
    pub jobs_created: u64,
    pub jobs_dismissed: u64,
    pub slowest: Duration,
    pub slowest_label: String,
}

impl FuzzReport {
    fn violate(&mut self, index: u64, what: String, request: &Request) {
        self.violation_count += 1;
        if self.violations.len() < MAX_KEPT {
            self.violations.push(Violation {
                index,
                what,
                request: format!("{} | {}", request.label, excerpt(&request.bytes, 300)),
            });
        }
    }
    fn except(&mut self, key: String, example: String) {
        let e = self.exceptions.entry(key).or_insert((0, example));
        e.0 += 1;
    }

    pub fn summary(&self) -> String {
        let mut s = String::new();
        let secs = self.elapsed.as_secs_f64();
        s.push_str(&format!(
            "seed {}: {} inputs ({} requests) in {:.1} s = {:.0} inputs/s; {} jobs created, {} dismissed; slowest answer {:.3} s ({})\n",
            self.seed,
            self.inputs,
            self.requests,
            secs,
            self.inputs as f64 / secs.max(1e-9),
            self.jobs_created,
            self.jobs_dismissed,
            self.slowest.as_secs_f64(),
            self.slowest_label,
        ));
        s.push_str(&format!("well-framed: {:?}\n", self.well));
        s.push_str(&format!("ill-framed:  {:?}\n", self.ill));
        for (k, (n, ex)) in &self.exceptions {
            s.push_str(&format!("exception {k}: {n}× e.g. {ex}\n"));
        }
        s.push_str(&format!("violations: {}\n", self.violation_count));
        for v in &self.violations {
            s.push_str(&format!("  #{} {}\n      {}\n", v.index, v.what, v.request));
        }
        s
    }
}

/// The environment of the fuzzed server (see the module doc).
pub const SERVER_ENV: &[(&str, &str)] = &[
    ("TAIT_MAX_CONCURRENT_JOBS", "1"),
    ("TAIT_QUEUE_CAPACITY", "4"),
    ("TAIT_MAX_BODY_BYTES", "65536"),
    ("TAIT_MAX_PARTICLES", "20000"),
    ("RAYON_NUM_THREADS", "1"),
];

/// Starts a server and sends it `opts.inputs` inputs; the report lists every oracle violation.
pub fn run(opts: &Options) -> Result<FuzzReport, String> {
    let mut server = ServerProcess::start(SERVER_ENV)?;
    let addr = server.addr;
    let corpus = Corpus::load(addr)?;
    let mut rep = FuzzReport {
        seed: opts.seed,
        ..Default::default()
    };
    let t0 = Instant::now();
    let indices: Vec<u64> = match opts.only {
        Some(i) => vec![i],
        None => (0..opts.inputs).collect(),
    };
    for (n, &index) in indices.iter().enumerate() {
        let inp = input(opts.seed, index, &corpus, addr);
        let mut conn = match Conn::open(addr, REQUEST_BOUND) {
            Ok(c) => c,
            Err(e) => {
                let req = inp.requests[0].clone();
                rep.violate(index, format!("connect failed: {e}"), &req);
                continue;
            }
        };
        for (k, req) in inp.requests.iter().enumerate() {
            rep.requests += 1;
            let mut start = Instant::now();
            let mut out =
                conn.exchange(&req.bytes, req.head, req.half_close, start + REQUEST_BOUND);
            if k > 0 && matches!(out, Outcome::Closed | Outcome::Reset(_)) {
                // A server may close a persistent connection after any response (RFC 9112
                // §9.3.1; hyper does after a request whose body the handler left unread), and
                // clients retry on a fresh one. The retry must be answered like any request.
                rep.except(
                    "keep-alive connection closed after the previous answer; retried on a new connection".into(),
                    format!("{} after {}", req.label, inp.requests[k - 1].label),
                );
                conn = match Conn::open(addr, REQUEST_BOUND) {
                    Ok(c) => c,
                    Err(e) => {
                        rep.violate(index, format!("connect failed: {e}"), req);
                        break;
                    }
                };
                start = Instant::now();
                out = conn.exchange(&req.bytes, req.head, req.half_close, start + REQUEST_BOUND);
            }
            let took = start.elapsed();
            if opts.only.is_some() {
                eprintln!(
                    "request {}:\n{}\noutcome after {took:?}: {out:?}",
                    req.label,
                    excerpt(&req.bytes, 4000)
                );
            }
            if took > rep.slowest {
                rep.slowest = took;
                rep.slowest_label = req.label.clone();
            }
            let hist = if req.well_framed {
                &mut rep.well
            } else {
                &mut rep.ill
            };
            *hist.entry(out.key()).or_default() += 1;
            check(&mut rep, index, req, &out, addr);
            // The connection ends after an error, an upgrade, `connection: close` or HTTP/1.0.
            let keeps = matches!(&out, Outcome::Response(r)
                if (200..400).contains(&r.status)
                    && !r.header("connection").is_some_and(|c| c.eq_ignore_ascii_case("close"))
                    && !req.http10);
            if !keeps {
                break;
            }
        }
        drop(conn);
        let done = n as u64 + 1;
        if done % HEALTH_EVERY == 0 || done == indices.len() as u64 {
            liveness(&mut rep, &mut server, index)?;
        }
        if opts.progress_every > 0 && done % opts.progress_every == 0 {
            eprintln!(
                "{done} inputs, {:.0}/s, {} violations",
                done as f64 / t0.elapsed().as_secs_f64(),
                rep.violation_count
            );
        }
    }
    rep.inputs = indices.len() as u64;
    rep.elapsed = t0.elapsed();
    for p in server.panics() {
        rep.violation_count += 1;
        rep.violations.push(Violation {
            index: u64::MAX,
            what: "server stderr reports a panic".into(),
            request: p,
        });
    }
    Ok(rep)
}

fn liveness(rep: &mut FuzzReport, server: &mut ServerProcess, index: u64) -> Result<(), String> {
    let probe = Request {
        bytes: Vec::new(),
        well_framed: true,
        limit: false,
        head: false,
        http10: false,
        half_close: false,
        submits: false,
        label: "liveness GET /healthz".into(),
    };
    if !server.alive() {
        rep.violate(index, "the server process died".into(), &probe);
        return Err(format!(
            "server died after input {index}:\n{}",
            rep.summary()
        ));
    }
    let t = Instant::now();
    match simple(server.addr, "GET", "/healthz", None, HEALTH_BOUND) {
        Outcome::Response(r) if r.status == 200 => {}
        o => rep.violate(
            index,
            format!("GET /healthz after {:?}: {o:?}", t.elapsed()),
            &probe,
        ),
    }
    Ok(())
}

/// The oracle for one request.
fn check(rep: &mut FuzzReport, index: u64, req: &Request, out: &Outcome, addr: SocketAddr) {
    match out {
        Outcome::Timeout => rep.violate(
            index,
            format!("no answer and no close within {REQUEST_BOUND:?}"),
            req,
        ),
        Outcome::Closed | Outcome::Reset(_) if req.well_framed => rep.violate(
            index,
            format!("well-framed request not answered: {out:?}"),
            req,
        ),
        Outcome::Closed | Outcome::Reset(_) => {}
        Outcome::Response(r) => {
            if r.status == 201 && req.submits {
                rep.jobs_created += 1;
                let id = serde_json::from_slice::<Value>(&r.body)
                    .ok()
                    .and_then(|v| v["jobID"].as_str().map(str::to_owned));
                match id {
                    Some(id) => {
                        match simple(addr, "DELETE", &format!("/jobs/{id}"), None, REQUEST_BOUND) {
                            Outcome::Response(d) if d.status == 200 => rep.jobs_dismissed += 1,
                            o => rep.violate(
                                index,
                                format!("DELETE of the created job {id}: {o:?}"),
                                req,
                            ),
                        }
                    }
                    None => rep.violate(index, "201 without a jobID".into(), req),
                }
            }
            let body = excerpt(&r.body, 160);
            if r.status >= 500 {
                let queue_full = r.status == 503
                    && req.submits
                    && r.is_problem()
                    && String::from_utf8_lossy(&r.body).contains("queue-full");
                if queue_full {
                    rep.except(
                        "503 queue-full on POST /jobs (designed back-pressure)".into(),
                        body,
                    );
                } else {
                    rep.violate(index, format!("{} {body}", r.status), req);
                }
            } else if r.status >= 400 && !r.is_problem() {
                let ct = r.header("content-type").unwrap_or("none").to_owned();
                let text = String::from_utf8_lossy(&r.body);
                // A HEAD response has no body to recognise: its status and type must match.
                let known = KNOWN.iter().find(|k| {
                    r.status == k.status
                        && ct.starts_with(k.content_type)
                        && (text.starts_with(k.body_prefix) || req.head)
                });
                let kind = if !req.well_framed {
                    "an ill-framed"
                } else if req.limit {
                    "an over-limit"
                } else {
                    "a well-framed"
                };
                let key = format!("{} {ct} to {kind} request", r.status);
                if let Some(k) = known {
                    rep.except(
                        format!("KNOWN {key}: {}", k.why),
                        format!("{} → {body}", req.label),
                    );
                } else if req.well_framed && !req.limit {
                    rep.violate(index, format!("{key}: {body}"), req);
                } else {
                    rep.except(key, format!("{} → {body}", req.label));
                }
            }
        }
    }
}
