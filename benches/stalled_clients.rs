//! Stalled WebSocket clients (issue #15): does a crowd of stream clients that never read slow
//! the solver down or hold memory?
//!
//! A real `tait serve` child (`TAIT_MAX_CONCURRENT_JOBS=1`) runs the shipped
//! `lid_driven_cavity` at `resolution.nx` 30, `output.vtk` false and `run.t_end` = `--t-end`
//! (default 3 s simulated: ≈ 10 s of wall time on this shared 2-core machine, 880 steps per simulated second), alternating
//! A: no stream client, B: `--clients` N (default 1000) clients on
//! `/jobs/{id}/stream?format=binary` that complete the handshake and then never read (4 KiB
//! socket receive buffer), for `--repeats` R (default 3) A/B pairs.
//!
//! So every client is attached before the measured job starts, each run first submits a gate
//! job (the same case at a quarter of `t_end`) that holds the only worker; the measured job
//! waits in the queue while the clients connect (a warning is printed if it started first).
//!
//! Per job: `wall_seconds` from its `summary.json`; server CPU seconds (utime + stime of
//! `/proc/PID/stat`, in clock ticks of 1/100 s — `USER_HZ` is 100 on Linux x86-64 and arm64)
//! from the measured job's start to its end; server RSS (`VmRSS`) idle before the run, the peak
//! while it runs (sampled every 50 ms), and 5 s after the clients disconnected (and once more 25 s
//! after the last run, past two heap-trim periods). Prints every run,
//! the medians and the ratios stalled/none.
//!
//! File descriptors: N clients need N descriptors here and N in the server; the bench checks
//! the soft `RLIMIT_NOFILE` (`/proc/self/limits`, inherited by the server) and stops with a hint
//! (`bash -c 'ulimit -n 65536; cargo bench --bench stalled_clients'`) if it is too low.

#[path = "../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use fuzz_support::{rss_mib, simple, Outcome, ServerProcess};
use serde_json::Value;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

const TIMEOUT: Duration = Duration::from_secs(10);

struct Args {
    clients: usize,
    repeats: usize,
    t_end: f64,
}

fn args() -> Args {
    let mut a = Args {
        clients: 1000,
        repeats: 3,
        t_end: 3.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut val = |name: &str| -> String {
            it.next().unwrap_or_else(|| {
                eprintln!("{name} needs a value");
                std::process::exit(2)
            })
        };
        let bad = |name: &str| -> ! {
            eprintln!("{name}: not a number");
            std::process::exit(2)
        };
        match k.as_str() {
            "--clients" => {
                a.clients = val("--clients")
                    .parse()
                    .unwrap_or_else(|_| bad("--clients"))
            }
            "--repeats" => {
                a.repeats = val("--repeats")
                    .parse()
                    .unwrap_or_else(|_| bad("--repeats"))
            }
            "--t-end" => a.t_end = val("--t-end").parse().unwrap_or_else(|_| bad("--t-end")),
            "--bench" => {}
            o => {
                eprintln!("unknown argument {o:?} (--clients N --repeats R --t-end SECONDS)");
                std::process::exit(2)
            }
        }
    }
    a
}

fn get_json(addr: SocketAddr, path: &str) -> Value {
    match simple(addr, "GET", path, None, TIMEOUT) {
        Outcome::Response(r) if r.status == 200 => {
            serde_json::from_slice(&r.body).unwrap_or_else(|e| panic!("GET {path}: {e}"))
        }
        o => panic!("GET {path}: {o:?}"),
    }
}

fn submit(addr: SocketAddr, case: &Value) -> String {
    let body = case.to_string();
    match simple(addr, "POST", "/jobs", Some(body.as_bytes()), TIMEOUT) {
        Outcome::Response(r) if r.status == 201 => serde_json::from_slice::<Value>(&r.body)
            .ok()
            .and_then(|v| v["jobID"].as_str().map(str::to_owned))
            .expect("jobID"),
        o => panic!("POST /jobs: {o:?}"),
    }
}

fn status(addr: SocketAddr, id: &str) -> String {
    get_json(addr, &format!("/jobs/{id}"))["status"]
        .as_str()
        .unwrap_or("?")
        .to_owned()
}

/// utime + stime of `pid`, seconds (fields 14 and 15 of `/proc/PID/stat`, after the `)` that
/// ends the command name).
fn cpu_seconds(pid: u32) -> f64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let rest = s.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    // `rest` starts at field 3 (state), so utime (14) is f[11] and stime (15) f[12].
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
    ticks / 100.0
}

fn soft_nofile() -> Option<u64> {
    std::fs::read_to_string("/proc/self/limits")
        .ok()?
        .lines()
        .find(|l| l.starts_with("Max open files"))?
        .split_whitespace()
        .nth(3)?
        .parse()
        .ok()
}

type Client = tokio_tungstenite::WebSocketStream<tokio::net::TcpStream>;

/// Connects `n` clients that will never read (the streams are held, never polled).
async fn connect_stalled(addr: SocketAddr, id: &str, n: usize) -> Vec<Client> {
    let url = format!("ws://{addr}/jobs/{id}/stream?format=binary");
    let mut clients = Vec::with_capacity(n);
    // 100 handshakes at a time: below the listen backlog.
    for start in (0..n).step_by(100) {
        let mut tasks = Vec::new();
        for _ in start..(start + 100).min(n) {
            let url = url.clone();
            tasks.push(tokio::spawn(async move {
                let sock = tokio::net::TcpSocket::new_v4().ok()?;
                // A small receive window, so the server's writes back up quickly. Linux
                // doubles it and enforces a minimum; it is a request, not a guarantee.
                let _ = sock.set_recv_buffer_size(4096);
                let stream = sock.connect(addr).await.ok()?;
                tokio_tungstenite::client_async(url, stream)
                    .await
                    .ok()
                    .map(|(ws, _)| ws)
            }));
        }
        for t in tasks {
            if let Ok(Some(ws)) = t.await {
                clients.push(ws);
            }
        }
    }
    clients
}

#[derive(Debug, Clone, Copy)]
struct RunResult {
    wall: f64,
    cpu: f64,
    rss_idle: f64,
    rss_peak: f64,
    rss_after: f64,
}

fn one_run(
    rt: &tokio::runtime::Runtime,
    server: &ServerProcess,
    case: &Value,
    gate: &Value,
    clients: usize,
) -> RunResult {
    let addr = server.addr;
    let pid = server.pid;
    let rss_idle = rss_mib(pid);
    // The gate job only holds the worker; it finishes before the measured job starts.
    submit(addr, gate);
    let id = submit(addr, case);
    let t0 = Instant::now();
    let conns = if clients > 0 {
        let c = rt.block_on(connect_stalled(addr, &id, clients));
        let st = status(addr, &id);
        eprintln!(
            "  {} of {clients} clients connected in {:.2} s; the job is {st}",
            c.len(),
            t0.elapsed().as_secs_f64()
        );
        if st != "accepted" {
            eprintln!("  WARNING: the job started before every client was connected");
        }
        c
    } else {
        Vec::new()
    };
    // Wait for the start, then sample CPU and RSS until the end.
    let mut rss_peak = rss_mib(pid);
    let mut cpu0 = None;
    let end_status = loop {
        let st = status(addr, &id);
        rss_peak = rss_peak.max(rss_mib(pid));
        if cpu0.is_none() && st != "accepted" {
            cpu0 = Some(cpu_seconds(pid));
        }
        if st != "accepted" && st != "running" {
            break st;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let cpu = cpu_seconds(pid) - cpu0.unwrap_or(f64::NAN);
    assert_eq!(end_status, "successful", "job {id} ended {end_status}");
    let summary = get_json(addr, &format!("/jobs/{id}/results/summary.json"));
    let wall = summary["wall_seconds"].as_f64().unwrap_or(f64::NAN);
    drop(conns);
    std::thread::sleep(Duration::from_secs(5));
    let rss_after = rss_mib(pid);
    RunResult {
        wall,
        cpu,
        rss_idle,
        rss_peak,
        rss_after,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let a = args();
    let need = a.clients as u64 + 256;
    match soft_nofile() {
        Some(n) if n < need => {
            eprintln!(
                "the soft RLIMIT_NOFILE is {n}, {need} needed: run under `bash -c 'ulimit -n 65536; cargo bench --bench stalled_clients'`"
            );
            std::process::exit(2);
        }
        n => eprintln!("RLIMIT_NOFILE soft {n:?}"),
    }
    let server = ServerProcess::start(&[("TAIT_MAX_CONCURRENT_JOBS", "1"), ("RUST_LOG", "warn")])
        .unwrap_or_else(|e| panic!("{e}"));
    let mut case: Value = get_json(server.addr, "/cases/lid_driven_cavity");
    case["resolution"] = serde_json::json!({ "nx": 30 });
    case["run"]["t_end"] = a.t_end.into();
    case["output"]["vtk"] = false.into();
    let mut gate = case.clone();
    gate["run"]["t_end"] = (a.t_end / 4.0).into();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    println!(
        "stalled clients: cavity nx 30, t_end {} s, {} clients, {} repeats; server pid {}",
        a.t_end, a.clients, a.repeats, server.pid
    );
    println!("run  clients  wall_s  cpu_s  rss_idle_MiB  rss_peak_MiB  rss_after5s_MiB");
    // The fresh server's RSS: the reference for "memory back within 2x of idle" (a run's own
    // idle figure includes whatever earlier runs left behind).
    let baseline = rss_mib(server.pid);
    let (mut none, mut stalled) = (Vec::new(), Vec::new());
    for r in 0..a.repeats {
        for clients in [0, a.clients] {
            let res = one_run(&rt, &server, &case, &gate, clients);
            println!(
                "{r:>3}  {clients:>7}  {:>6.2}  {:>5.2}  {:>12.1}  {:>12.1}  {:>15.1}",
                res.wall, res.cpu, res.rss_idle, res.rss_peak, res.rss_after
            );
            if clients == 0 {
                none.push(res);
            } else {
                stalled.push(res);
            }
        }
    }
    let med = |v: &[RunResult], f: fn(&RunResult) -> f64| median(v.iter().map(f).collect());
    println!("median           wall_s  cpu_s  rss_idle_MiB  rss_peak_MiB  rss_after5s_MiB");
    for (name, v) in [("none", &none), ("stalled", &stalled)] {
        println!(
            "{name:<15}  {:>6.2}  {:>5.2}  {:>12.1}  {:>12.1}  {:>15.1}",
            med(v, |r| r.wall),
            med(v, |r| r.cpu),
            med(v, |r| r.rss_idle),
            med(v, |r| r.rss_peak),
            med(v, |r| r.rss_after)
        );
    }
    let wall_ratio = med(&stalled, |r| r.wall) / med(&none, |r| r.wall);
    let cpu_ratio = med(&stalled, |r| r.cpu) / med(&none, |r| r.cpu);
    let peak_ratio = med(&stalled, |r| r.rss_peak / r.rss_idle);
    let after_ratio = med(&stalled, |r| r.rss_after / r.rss_idle);
    let last_after = stalled.last().map_or(f64::NAN, |r| r.rss_after);
    println!(
        "stalled/none: wall {wall_ratio:.3}, cpu {cpu_ratio:.3}; stalled RSS peak/idle {peak_ratio:.2}, after/idle {after_ratio:.2} (medians of per-run ratios)"
    );
    println!(
        "fresh-server RSS {baseline:.1} MiB; after the last stalled run {last_after:.1} MiB = {:.2}x (goals: wall <= 1.05, RSS after <= 2x idle)",
        last_after / baseline
    );
    // The server returns freed heap to the OS every 10 s (`service::edge`, malloc_trim): one
    // more sample after two trim periods shows where memory settles once the load has ended.
    std::thread::sleep(Duration::from_secs(20));
    let settled = rss_mib(server.pid);
    println!(
        "25 s after the last stalled run: {settled:.1} MiB = {:.2}x the fresh server",
        settled / baseline
    );
}
