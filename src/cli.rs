//! The `tait` command line: run, check, list and validate cases; serve the HTTP API.

use crate::cases::{parse_case, shipped, Case};
use crate::run::{self, RunOptions};
use crate::sph::observer::CancelToken;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod progress;
use progress::{Progress, SuiteBar};

#[derive(Parser)]
#[command(
    name = "tait",
    version,
    about = "Smoothed Particle Hydrodynamics simulations as a service"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// No progress display (bars, ETA lines) on stderr; results and errors are still printed.
    #[arg(long, short, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case and write its results folder. Ctrl-C stops at the next step and writes a
    /// checkpoint and the results so far; `--resume` continues from there.
    Run(RunArgs),
    /// Validate a case and print what it will cost, without running it.
    Check {
        /// Case file, or the name of a shipped case.
        case: String,
    },
    /// List the shipped cases, or print one as JSON.
    Cases {
        /// Print this case's JSON.
        name: Option<String>,
    },
    /// Run the validation suite and print errors against the references.
    Validate {
        /// Full resolution (slow) instead of the coarse suite.
        #[arg(long)]
        full: bool,
        /// Only entries whose label or case name contains this.
        #[arg(long)]
        only: Option<String>,
        /// Where the runs' results go.
        #[arg(long, default_value = "runs/validate")]
        out: PathBuf,
        /// Print the runs and their estimated cost, and run nothing.
        #[arg(long)]
        plan: bool,
    },
    /// Run the numerical-stability stress suite (CFL sweep, long run, perturbed starts, high
    /// Reynolds, the seed's parameters) and print the report table; writes stress.json and
    /// stress.md into the results folder.
    Stress {
        /// Shorter variants (10⁴-step long run, fewer factors, one jitter seed).
        #[arg(long)]
        quick: bool,
        /// Only this scenario group (cfl, long, jitter, high_re, seed), or else only the runs
        /// whose case name or edits contain this.
        #[arg(long)]
        only: Option<String>,
        /// Where the runs' results and the report go.
        #[arg(long, default_value = "runs/stress")]
        out: PathBuf,
        /// Print the runs and their estimated cost, and run nothing.
        #[arg(long)]
        plan: bool,
    },
    /// Print the JSON Schema of case files.
    Schema,
    /// Serve the REST + WebSocket API (the main job). Every setting is a flag, else its
    /// environment variable, else the default shown.
    #[cfg(feature = "service")]
    Serve {
        #[command(flatten)]
        config: Box<crate::service::ServeConfig>,
    },
    /// API tokens: once one exists, every route but /healthz needs one.
    #[cfg(feature = "service")]
    Token {
        #[command(subcommand)]
        what: TokenCommand,
    },
    /// Score particle states (final.json shape, e.g. a peer's output converted by
    /// bench/peers/pysph_to_final_json.py) against a case's reference, with Tait's code: one
    /// final state for a steady reference (cavity: Ghia), or every output over time for
    /// Taylor–Green (the max of the peak-speed decay error over the files, as a run takes it
    /// over its snapshots).
    Score {
        /// The case the states belong to (file or shipped name).
        case: String,
        /// final.json-shaped files.
        #[arg(required = true, num_args = 1..)]
        files: Vec<PathBuf>,
    },
    /// Measurements: medians of repeated runs, side by side.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

/// `tait run`'s arguments.
#[derive(clap::Args)]
struct RunArgs {
    /// Case file, or the name of a shipped case (see `tait cases`); with `--resume`, the
    /// folder's own `case.json` is used when it is left out.
    #[arg(required_unless_present = "resume")]
    case: Option<String>,
    /// Results folder (created; existing files are replaced).
    #[arg(
        long,
        short,
        required_unless_present = "resume",
        conflicts_with = "resume"
    )]
    out: Option<PathBuf>,
    /// Continue the stopped run in this results folder from its newest valid checkpoint
    /// (its residuals and snapshots carry on; a run without one starts again).
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Start from the end state of the finished (or stopped) run in this results folder
    /// (its `checkpoints/final.tait`, else its newest checkpoint), e.g. with a later
    /// `run.t_end`; the case may differ from that run's only in its stop rule and output
    /// settings.
    #[arg(long = "continue-from", value_name = "DIR", conflicts_with = "resume")]
    continue_from: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Also append the run's events (start, progress, residual rows, snapshots, log,
    /// resume, end) to this file as JSON lines, for another process to follow (the
    /// service's view of a run on a cluster node); snapshots go to `live/snapshot.json`
    /// beside it.
    #[arg(long, value_name = "FILE")]
    events: Option<PathBuf>,
    /// Bytes the results folder may take; the run fails, naming the limit, at the step
    /// that would pass it (the service's per-job disk budget, for runs it hands out).
    #[arg(long, value_name = "BYTES")]
    max_bytes: Option<u64>,
}

#[cfg(feature = "service")]
#[derive(Subcommand)]
enum TokenCommand {
    /// Create a token and print it (once: only its SHA-256 digest is stored).
    Create {
        /// The server's data folder.
        #[arg(long, env = "TAIT_DATA", default_value = "tait-data")]
        data: PathBuf,
        /// Who or what the token is for.
        #[arg(long)]
        name: String,
        /// The token sees and dismisses every job, not only its own.
        #[arg(long)]
        admin: bool,
        /// Jobs of this token that may run at once.
        #[arg(long)]
        max_running: Option<u32>,
        /// Jobs of this token that may wait in the queue.
        #[arg(long)]
        max_queued: Option<u32>,
    },
    /// List the tokens (ids, names, limits; never the secrets).
    List {
        #[arg(long, env = "TAIT_DATA", default_value = "tait-data")]
        data: PathBuf,
    },
    /// Revoke a token by its id (its jobs stay; only admins see them from then on).
    Revoke {
        #[arg(long, env = "TAIT_DATA", default_value = "tait-data")]
        data: PathBuf,
        id: String,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The heat plate's steady state solved directly (conjugate gradient) vs time-marched.
    SteadyHeat {
        /// Particles across the plate.
        #[arg(long, value_delimiter = ',', default_value = "20,40,80")]
        nx: Vec<u32>,
        /// Runs of each variant (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        #[arg(long, default_value = "runs/bench")]
        out: PathBuf,
    },
    /// The planned path (only the terms a scene needs) against a baseline — the all-terms path,
    /// or the planned path without the pair cache — on scenes that need few terms: medians of
    /// alternating runs and the difference of their final states.
    Plan {
        /// Fluid cases to time (shipped names or case files).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "poiseuille,couette,hydrostatic_tank"
        )]
        cases: Vec<String>,
        /// Steps per run.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Runs of each path (the median is reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// The path the planned one is timed against: every optional term computed with zero
        /// coefficients, or the planned terms without the pair cache (the symplectic drift's
        /// continuity sweep finding its pairs itself).
        #[arg(long, default_value = "all-terms", value_parser = ["all-terms", "no-pair-cache"])]
        baseline: String,
    },
    /// Checkpoints: size per particle, write, read and resume time, and the overhead on a
    /// run (alternating runs without checkpoints and with one every --interval s; the
    /// overhead at the default 60 s follows from the cost of one).
    Checkpoint {
        /// Shipped case or case file.
        #[arg(long, default_value = "lid_driven_cavity_re1000")]
        case: String,
        /// Simulated time of each timed run, s.
        #[arg(long, default_value_t = 1.0)]
        t_end: f64,
        /// Checkpoint interval of the runs with checkpoints, s of wall time.
        #[arg(long, default_value_t = 1.0)]
        interval: f64,
        /// Runs of each variant (the median is reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Scratch folder (the runs' results).
        #[arg(long, default_value = "runs/bench-checkpoint")]
        out: PathBuf,
    },
    /// Run time against error: each reference case over a resolution sweep; writes
    /// accuracy.csv / .json / .svg.
    Accuracy {
        /// Only cases whose name contains this.
        #[arg(long)]
        only: Option<String>,
        #[arg(long, default_value = "docs/benchmarks")]
        out: PathBuf,
    },
    /// Cost of one full fluid step against N (a periodic Taylor–Green box by default), at each
    /// thread count, with each size's peak memory; then the DualSPHysics dam-break replica from
    /// t = 0 to its end. Writes throughput.csv / .json / .svg and prints markdown tables.
    Throughput {
        /// The case swept over N (file or shipped name; its `resolution.nx` is replaced).
        #[arg(long, default_value = "taylor_green")]
        case: String,
        /// Particles across the domain: 32, 100, 316, 1000 are N ≈ 10³ … 10⁶ for the box.
        #[arg(long, value_delimiter = ',', default_value = "32,100,316,1000")]
        nx: Vec<u32>,
        /// Rayon pool sizes, each measured in every repetition.
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Timed repetitions per size and thread count (the median is reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Particle-steps per timed repetition: steps = this / N, at least 3 (after a warm-up
        /// of a fifth as many, at least 2).
        #[arg(long, default_value_t = 2.0e6)]
        particle_steps: f64,
        /// The DualSPHysics replica run from t = 0 to its t_end at each thread count ("none" to
        /// skip).
        #[arg(long, default_value = "bench_dam_break")]
        dam_break: String,
        /// Full dam-break runs per thread count (the median is reported).
        #[arg(long, default_value_t = 1)]
        dam_repeat: usize,
        #[arg(long, default_value = "docs/benchmarks")]
        out: PathBuf,
        /// Internal: measure one size in this process (NX, 0 = the case's own) and print its
        /// result as one JSON line; the parent runs each size so in a child of its own.
        #[arg(long, hide = true)]
        single: Option<u32>,
        /// Internal, with --single: run from t = 0 to the case's t_end instead of fixed steps.
        #[arg(long, hide = true)]
        to_end: bool,
    },
}

/// Entry point of the `tait` binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let quiet = cli.quiet;
    match cli.command {
        Command::Run(args) => cmd_run(args, quiet),
        Command::Check { case } => cmd_check(&case),
        Command::Cases { name } => cmd_cases(name.as_deref()),
        // Solver work runs on a rayon worker, not the main thread (`run::on_worker`).
        Command::Validate {
            full,
            only,
            plan: true,
            ..
        } => match run::validate::planned(full, only.as_deref()) {
            Ok(rows) => print_plan(
                &rows
                    .iter()
                    .map(|(_, e, c)| run::suite::PlannedRow::of_case(e.label, c, 1))
                    .collect::<Vec<_>>(),
            ),
            Err(e) => fail(e),
        },
        Command::Validate {
            full, only, out, ..
        } => {
            let what = if full { "validate --full" } else { "validate" };
            let mut bar = SuiteBar::new(what, quiet);
            run::on_worker(|| cmd_validate(full, only.as_deref(), &out, &mut bar))
        }
        Command::Bench { what } => run::on_worker(|| cmd_bench(what, quiet)),
        Command::Stress {
            quick,
            only,
            out,
            plan: true,
        } => match run::stress::planned(&run::stress::StressOptions { quick, only, out }) {
            Ok(rows) => print_plan(
                &rows
                    .iter()
                    .map(|(label, c)| run::suite::PlannedRow::of_case(label.as_str(), c, 1))
                    .collect::<Vec<_>>(),
            ),
            Err(e) => fail(e),
        },
        Command::Stress {
            quick, only, out, ..
        } => {
            let what = if quick { "stress --quick" } else { "stress" };
            let mut bar = SuiteBar::new(what, quiet);
            run::on_worker(|| cmd_stress(quick, only, out, &mut bar))
        }
        #[cfg(feature = "service")]
        Command::Serve { config } => cmd_serve(*config),
        Command::Token { what } => cmd_token(what),
        Command::Score { case, files } => cmd_score(&case, &files),
        Command::Schema => {
            println!(
                "{}",
                serde_json::to_string_pretty(&crate::cases::case_schema()).unwrap_or_default()
            );
            ExitCode::SUCCESS
        }
    }
}

#[cfg(feature = "service")]
fn cmd_serve(cfg: crate::service::ServeConfig) -> ExitCode {
    if let Err(e) = cfg.validate() {
        return fail(e);
    }
    match crate::service::serve_blocking(cfg) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(feature = "service")]
fn cmd_token(what: TokenCommand) -> ExitCode {
    use crate::service::auth::NewToken;
    use crate::service::store::Store;
    let open = |data: &Path| -> Result<Store, String> {
        std::fs::create_dir_all(data).map_err(|e| format!("{}: {e}", data.display()))?;
        Store::open(&data.join("tait.sqlite")).map_err(|e| e.to_string())
    };
    let r = match what {
        TokenCommand::Create {
            data,
            name,
            admin,
            max_running,
            max_queued,
        } => open(&data).and_then(|s| {
            let (secret, info) = s
                .create_token(&NewToken {
                    name,
                    admin,
                    max_running,
                    max_queued,
                })
                .map_err(|e| e.to_string())?;
            eprintln!(
                "token {} ({}{}) created; it is shown only now:",
                info.id,
                info.name,
                if info.admin { ", admin" } else { "" }
            );
            println!("{secret}");
            Ok(())
        }),
        TokenCommand::List { data } => open(&data).and_then(|s| {
            for t in s.tokens().map_err(|e| e.to_string())? {
                println!(
                    "{}  {:<20} admin={} max_running={} max_queued={} created={}{}",
                    t.id,
                    t.name,
                    t.admin,
                    t.max_running.map_or("-".into(), |v| v.to_string()),
                    t.max_queued.map_or("-".into(), |v| v.to_string()),
                    t.created.to_rfc3339(),
                    t.revoked
                        .map(|r| format!(" revoked={}", r.to_rfc3339()))
                        .unwrap_or_default()
                );
            }
            Ok(())
        }),
        TokenCommand::Revoke { data, id } => {
            open(&data).and_then(|s| s.revoke_token(&id).map_err(|e| e.to_string()))
        }
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(e),
    }
}

fn cmd_score(arg: &str, files: &[PathBuf]) -> ExitCode {
    let case = match load(arg) {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    let mut snaps = Vec::with_capacity(files.len());
    for f in files {
        match crate::io::json::read_final_json(f) {
            Ok(s) => snaps.push(s),
            Err(e) => return fail(e),
        }
    }
    match run::score_states(&case, &snaps) {
        Ok(errors) => {
            println!(
                "{}",
                serde_json::to_string_pretty(&errors).unwrap_or_default()
            );
            ExitCode::SUCCESS
        }
        Err(e) => fail(format!("{arg}: {e}")),
    }
}

fn cmd_bench(what: BenchCommand, quiet: bool) -> ExitCode {
    let bench_bar = |what: &str| SuiteBar::new(what, quiet);
    let code = match what {
        BenchCommand::Throughput {
            case,
            nx,
            threads,
            repeat,
            particle_steps,
            dam_break,
            dam_repeat,
            out,
            single,
            to_end,
        } => {
            let spec = |nx: Option<u32>, repeat: usize, to_end: bool| run::throughput::SingleSpec {
                nx,
                threads: threads.clone(),
                repeat,
                particle_steps,
                to_end,
            };
            if let Some(n) = single {
                let c = match load(&case) {
                    Ok(c) => c,
                    Err(e) => return fail(e),
                };
                let sp = spec((n > 0).then_some(n), repeat, to_end);
                return match run::throughput::measure_single(&c, &sp, |m| eprintln!("{m}")) {
                    Ok(r) => {
                        println!("{}", serde_json::to_string(&r).unwrap_or_default());
                        ExitCode::SUCCESS
                    }
                    Err(e) => fail(e),
                };
            }
            // One row per child: each size, then the dam break; each child runs every thread
            // count `repeat` times after a warm-up.
            let mut bar = SuiteBar::new("bench throughput", quiet);
            let Ok(base) = load(&case) else {
                return fail(format!("no case {case}"));
            };
            let runs = threads.len() * (repeat + 1);
            let mut plan: Vec<run::suite::PlannedRow> = nx
                .iter()
                .map(|&n| {
                    let mut c = base.clone();
                    c.resolution.nx = Some(n);
                    c.resolution.dx = None;
                    let mut row =
                        run::suite::PlannedRow::of_case(format!("{case} nx = {n}"), &c, runs);
                    // The timed runs are fixed particle-steps, not the case's t_end.
                    row.particle_steps = particle_steps * runs as f64;
                    row
                })
                .collect();
            if dam_break != "none" {
                if let Ok(d) = load(&dam_break) {
                    plan.push(run::suite::PlannedRow::of_case(
                        format!("{dam_break} to its end"),
                        &d,
                        threads.len() * dam_repeat,
                    ));
                }
            }
            run::suite::SuiteProgress::planned(&mut bar, &plan);
            let mut raw = Vec::new();
            for (k, &n) in nx.iter().enumerate() {
                run::suite::SuiteProgress::row_started(&mut bar, k);
                match throughput_child(&case, &spec(Some(n), repeat, false)) {
                    Ok(r) => raw.push(r),
                    Err(e) => return fail(e),
                }
                run::suite::SuiteProgress::row_finished(&mut bar, k);
            }
            let dam = if dam_break == "none" {
                None
            } else {
                run::suite::SuiteProgress::row_started(&mut bar, nx.len());
                match throughput_child(&dam_break, &spec(None, dam_repeat, true)) {
                    Ok(r) => Some(r),
                    Err(e) => return fail(e),
                }
            };
            bar.finish();
            let rep = run::throughput::report(&raw, dam.as_ref());
            print!("{}", run::throughput::markdown(&rep));
            let mut all = raw.clone();
            all.extend(dam);
            if let Err(e) = std::fs::create_dir_all(&out) {
                return fail(format!("{}: {e}", out.display()));
            }
            match run::throughput::write(&out, &rep, &all) {
                Ok(()) => {
                    println!("wrote {}/throughput.{{csv,json,svg}}", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => fail(e),
            }
        }
        BenchCommand::Plan {
            cases,
            steps,
            repeat,
            baseline,
        } => {
            let baseline = if baseline == "no-pair-cache" {
                run::bench::PlanBaseline::NoPairCache
            } else {
                run::bench::PlanBaseline::AllTerms
            };
            let name = baseline.name();
            match run::bench::plan(
                &cases,
                steps,
                repeat,
                baseline,
                &mut bench_bar("bench plan"),
            ) {
                Ok(rows) => {
                    println!("| case | particles | steps | planned s | {name} s | {name} / planned | max state difference | planned scheme |");
                    println!("|---|---|---|---|---|---|---|---|");
                    for r in rows {
                        println!(
                            "| {} | {} | {} | {:.3} | {:.3} | {:.2}× | {:.1e} | {} |",
                            r.case,
                            r.particles,
                            r.steps,
                            r.planned_seconds,
                            r.baseline_seconds,
                            r.speedup,
                            r.max_difference,
                            r.planned
                        );
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => fail(e),
            }
        }
        BenchCommand::Checkpoint {
            case,
            t_end,
            interval,
            repeat,
            out,
        } => match run::bench::checkpoint(
            &case,
            t_end,
            interval,
            repeat,
            &out,
            &mut bench_bar("bench checkpoint"),
        ) {
            Ok(r) => {
                println!("| case | particles | steps | checkpoint | per particle | write | read | resume | run without / with (every {} s) | written | cost of one | overhead at 60 s |", r.interval);
                println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
                println!(
                    "| {} | {} | {} | {:.2} MB | {:.0} B | {:.0} ms | {:.0} ms | {:.2} s | {:.2} / {:.2} s | {} | {:.0} ms | {:.3} % |",
                    r.case,
                    r.particles,
                    r.steps,
                    r.checkpoint_bytes as f64 / 1e6,
                    r.bytes_per_particle,
                    r.write_seconds * 1e3,
                    r.read_seconds * 1e3,
                    r.resume_seconds,
                    r.off_seconds,
                    r.on_seconds,
                    r.written,
                    r.cost_per_checkpoint * 1e3,
                    r.overhead_at_60s * 100.0
                );
                ExitCode::SUCCESS
            }
            Err(e) => fail(e),
        },
        BenchCommand::Accuracy { only, out } => {
            println!(
                "| case | n | particles | steps | wall s | particle-steps/s | error | status |"
            );
            println!("|---|---|---|---|---|---|---|---|");
            let runs = Path::new("runs/bench_accuracy");
            let sweeps = run::bench::default_sweeps();
            let mut bar = bench_bar("bench accuracy");
            let out_line = bar.printer();
            let r = run::bench::accuracy(&sweeps, only.as_deref(), &out, runs, &mut bar, |r| {
                out_line.line(&format!(
                    "| {} | {} | {} + {} | {} | {:.3} | {:.3e} | {} = {:.3e} | {} |",
                    r.case,
                    r.n,
                    r.fluid_particles,
                    r.boundary_particles,
                    r.steps,
                    r.wall_seconds,
                    r.particle_steps_per_second,
                    r.error_name,
                    r.error,
                    r.status
                ));
            });
            drop(bar);
            match r {
                Ok(_) => {
                    println!("wrote {}/accuracy.{{csv,json,svg}}", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => fail(e),
            }
        }
        BenchCommand::SteadyHeat { nx, repeat, out } => {
            match run::bench::steady_heat(&nx, repeat, &out, &mut bench_bar("bench steady-heat")) {
                Err(e) => fail(e),
                Ok(rows) => {
                    println!("| nx | inner particles | CG iterations | CG median s | march steps | march median s | speed-up | max |T_CG − T_march| °C | RMS error CG / march °C |");
                    println!("|---|---|---|---|---|---|---|---|---|");
                    for r in rows {
                        println!(
                            "| {} | {} | {} | {:.4} | {} | {:.4} | {:.0}× | {:.1e} | {:.2e} / {:.2e} |",
                            r.nx,
                            r.particles,
                            r.direct_iterations,
                            r.direct_seconds,
                            r.march_steps,
                            r.march_seconds,
                            r.march_seconds / r.direct_seconds,
                            r.max_difference,
                            r.rms_error_direct,
                            r.rms_error_march
                        );
                    }
                    ExitCode::SUCCESS
                }
            }
        }
    };
    code
}

/// Runs one `bench throughput` measurement in a child process of this binary (so its peak
/// memory is its own) and reads the JSON line it prints; its progress goes to our stderr.
fn throughput_child(
    case: &str,
    spec: &run::throughput::SingleSpec,
) -> Result<run::throughput::SingleResult, String> {
    let exe = std::env::current_exe().map_err(|e| format!("finding this binary: {e}"))?;
    let threads: Vec<String> = spec.threads.iter().map(|t| t.to_string()).collect();
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["bench", "throughput", "--case", case])
        .args(["--single", &spec.nx.unwrap_or(0).to_string()])
        .args(["--threads", &threads.join(",")])
        .args(["--repeat", &spec.repeat.to_string()])
        .args(["--particle-steps", &spec.particle_steps.to_string()])
        .stderr(std::process::Stdio::inherit());
    if spec.to_end {
        cmd.arg("--to-end");
    }
    let out = cmd
        .output()
        .map_err(|e| format!("running the measurement of {case}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "measurement of {case} at nx = {:?} failed ({})",
            spec.nx, out.status
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    serde_json::from_str(line).map_err(|e| format!("reading the measurement of {case}: {e}"))
}

/// Prints a one-line error and returns exit code 2 (bad input).
fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(2)
}

/// Loads a case from a file path, or a shipped case by name.
fn load(arg: &str) -> Result<Case, String> {
    let text = if Path::new(arg).exists() {
        std::fs::read_to_string(arg).map_err(|e| format!("cannot read {arg}: {e}"))?
    } else if let Some(j) = shipped::shipped(arg) {
        j.to_owned()
    } else {
        return Err(format!(
            "{arg}: no such file, and no shipped case of that name (see `tait cases`)"
        ));
    };
    parse_case(&text).map_err(|e| format!("{arg}: {e}"))
}

/// The checkpoint a continuation starts from: the run's end state, else its newest checkpoint.
fn continuation_checkpoint(dir: &Path) -> Result<PathBuf, String> {
    run::checkpoint::continuation_source(dir).ok_or_else(|| {
        format!(
            "{}: no checkpoint to continue from (the run kept none: output.checkpoint_interval null?)",
            dir.display()
        )
    })
}

fn cmd_run(args: RunArgs, quiet: bool) -> ExitCode {
    let RunArgs {
        case: arg,
        out,
        resume,
        continue_from,
        threads,
        events,
        max_bytes,
    } = args;
    let arg = arg.as_deref();
    let (out, start) = match (out, &resume, continue_from) {
        (_, Some(dir), _) => (dir.clone(), run::Start::Resume),
        (Some(out), None, Some(from)) => match continuation_checkpoint(&from) {
            Ok(checkpoint) => (
                out,
                run::Start::Continue {
                    checkpoint,
                    source: from.display().to_string(),
                },
            ),
            Err(e) => return fail(e),
        },
        (Some(out), None, None) => (out, run::Start::Fresh),
        (None, None, _) => return fail("--out is required"),
    };
    let own_case = out.join("case.json");
    let arg = match (arg, &resume) {
        (Some(a), _) => a.to_owned(),
        (None, Some(_)) => own_case.display().to_string(),
        (None, None) => return fail("a case is required"),
    };
    let case = match load(&arg) {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    if let Some(n) = threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            return fail(format!("--threads: {e}"));
        }
    }
    let mut progress = Progress::new(quiet);
    let mut log = match events.as_deref().map(run::events::EventLog::open) {
        None => None,
        Some(Ok(l)) => Some(l),
        Some(Err(e)) => return fail(format!("--events: {e}")),
    };
    let opts = RunOptions {
        start,
        budget: run::Budget {
            max_output_bytes: max_bytes,
            ..run::Budget::default()
        },
        ..RunOptions::new(&out)
    };
    let cancel = CancelToken::new();
    let interrupted = interrupt::watch(&cancel);
    // On a worker of the pool just configured: see `run::on_worker`.
    let result = run::on_worker(|| {
        let mut all = crate::sph::observer::Observers::new();
        all.push(&mut progress);
        if let Some(l) = log.as_mut() {
            all.push(l);
        }
        run::run_case(&case, &opts, &mut all, &cancel)
    });
    progress.finish();
    if let Some(e) = log.as_ref().and_then(|l| l.error()) {
        eprintln!("warning: --events: the event log stopped: {e}");
    }
    match result {
        Err(e) => fail(e),
        Ok(s)
            if s.status == run::RunStatus::Cancelled
                && interrupted.load(std::sync::atomic::Ordering::SeqCst) =>
        {
            println!(
                "{}: interrupted at step {}, t = {:.6e} s; results so far and a checkpoint are in {}",
                s.case,
                s.steps,
                s.simulated_time,
                out.display()
            );
            println!("resume with: tait run --resume {}", out.display());
            ExitCode::from(130)
        }
        Ok(s) => {
            println!(
                "{}: {}{} after {} steps, t = {:.6e} s, {:.3} s wall, {:.3e} particle-steps/s",
                s.case,
                s.status,
                s.reason
                    .as_deref()
                    .map(|r| format!(" ({r})"))
                    .unwrap_or_default(),
                s.steps,
                s.simulated_time,
                s.wall_seconds,
                s.particle_steps_per_second
            );
            for (k, v) in &s.errors {
                println!("  error {k} = {v:.6e}");
            }
            if let Some(p) = &s.provenance {
                println!(
                    "case sha256 {} · tait {} ({}) · {} threads",
                    p.case_sha256, p.tait_version, p.git_commit, p.threads
                );
            }
            if let Some(c) = s
                .provenance
                .as_ref()
                .and_then(|p| p.continued_from.as_ref())
            {
                println!(
                    "continued from {} at step {}, t = {} s",
                    c.source, c.step, c.time
                );
            }
            println!("results in {}", out.display());
            if s.status.ran_to_end() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
    }
}

fn cmd_check(arg: &str) -> ExitCode {
    let case = match load(arg) {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    match run::check(&case) {
        Err(e) => fail(format!("{arg}: {e}")),
        Ok(r) => {
            println!("case       {}", r.case);
            println!("method     {}", r.method);
            println!(
                "particles  {} fluid/inner + {} boundary = {}",
                r.particles.fluid, r.particles.boundary, r.particles_total
            );
            println!("time step  {:.6e} s ({} limit)", r.dt, r.dt_limit);
            println!("steps      ~{}", r.estimated_steps);
            println!(
                "cost       ~{:.3e} particle-steps, ~{:.1} s on 2 cores",
                r.estimated_particle_steps, r.estimated_seconds
            );
            println!(
                "memory     ~{:.1} MB peak",
                r.estimated_memory_bytes as f64 / 1e6
            );
            println!(
                "output     ~{:.1} MB (results folder)",
                r.estimated_output_bytes as f64 / 1e6
            );
            ExitCode::SUCCESS
        }
    }
}

fn cmd_cases(name: Option<&str>) -> ExitCode {
    match name {
        Some(n) => match shipped::shipped(n) {
            Some(j) => {
                print!("{j}");
                ExitCode::SUCCESS
            }
            None => fail(format!("no shipped case {n:?} (see `tait cases`)")),
        },
        None => {
            for (n, j) in shipped::SHIPPED {
                let desc = parse_case(j)
                    .ok()
                    .and_then(|c| c.description)
                    .unwrap_or_default();
                let short: String = desc
                    .split(". ")
                    .next()
                    .unwrap_or("")
                    .chars()
                    .take(100)
                    .collect();
                println!("{n:<28} {short}");
            }
            ExitCode::SUCCESS
        }
    }
}

/// A suite's plan: every run with its estimated cost (`--plan`).
fn print_plan(rows: &[run::suite::PlannedRow]) -> ExitCode {
    println!("| run | particle-steps | estimate on 2 cores |\n|---|---|---|");
    for r in rows {
        println!(
            "| {} | {:.2e} | {} |",
            r.label,
            r.particle_steps,
            run::suite::duration(r.seconds)
        );
    }
    println!("\n{}", run::suite::plan_line(rows));
    ExitCode::SUCCESS
}

fn cmd_validate(full: bool, only: Option<&str>, out: &Path, bar: &mut SuiteBar) -> ExitCode {
    println!(
        "| case | particles | steps | wall s | status | error | value | tolerance | pass |\n|---|---|---|---|---|---|---|---|---|"
    );
    let out_line = bar.printer();
    let rows = run::validate::run_suite(full, only, out, bar, |r| {
        let s = &r.summary;
        for (name, v, tol, pass) in &r.checks {
            out_line.line(&format!(
                "| {} | {} + {} | {} | {:.2} | {} | {} | {:.4e} | {:.4e} | {} |",
                r.label,
                s.particles.fluid,
                s.particles.boundary,
                s.steps,
                s.wall_seconds,
                s.status,
                name,
                v,
                tol,
                if *pass { "yes" } else { "NO" }
            ));
        }
    });
    bar.finish();
    match rows {
        Err(e) => fail(e),
        Ok(rows) => {
            // Observed order of the heat-plate refinement, when its three rows ran.
            let heat: Vec<f64> = rows
                .iter()
                .filter(|r| r.summary.case == "heat_plate")
                .filter_map(|r| r.summary.errors.get("rms_T").copied())
                .collect();
            if heat.len() == 3 {
                println!(
                    "\nheat plate observed order: {:.2} (20→40), {:.2} (40→80)",
                    (heat[0] / heat[1]).log2(),
                    (heat[1] / heat[2]).log2()
                );
            }
            let failed = rows.iter().filter(|r| !r.passed()).count();
            println!("\n{} passed, {} failed", rows.len() - failed, failed);
            if failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
    }
}

fn cmd_stress(quick: bool, only: Option<String>, out: PathBuf, bar: &mut SuiteBar) -> ExitCode {
    println!("{}", run::stress::TABLE_HEADER);
    let opts = run::stress::StressOptions { quick, only, out };
    let out_line = bar.printer();
    let report =
        run::stress::run_stress(&opts, bar, |r| out_line.line(&run::stress::row_markdown(r)));
    bar.finish();
    match report {
        Err(e) => fail(e),
        Ok(report) => {
            let md = run::stress::markdown(&report);
            // The summaries after the table (the table itself was printed row by row).
            if let Some(i) = md.find("\n## ").or_else(|| md.find("\nNaN in")) {
                print!("{}", &md[i..]);
            }
            println!("wrote {}/stress.{{json,md}}", opts.out.display());
            // Divergences are results; NaN reaching a results file is the one failure.
            if report.nan_free {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// Signals during `tait run`: the first SIGINT cancels the run (it stops at its next step and
/// writes a checkpoint and its results); a second one exits at once. SIGUSR1 stops it the same
/// way but as a request to keep its results (status `stopped`, as the service's
/// `POST /jobs/{id}/stop`): how the Slurm executor stops a job on a node (`scancel -s USR1`).
mod interrupt {
    use crate::sph::observer::CancelToken;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::Duration;

    static HIT: AtomicBool = AtomicBool::new(false);
    static KEEP: AtomicBool = AtomicBool::new(false);

    extern "C" fn on_sigint(_: libc::c_int) {
        // Only async-signal-safe calls here: an atomic swap and _exit.
        if HIT.swap(true, Ordering::SeqCst) {
            unsafe { libc::_exit(130) };
        }
    }

    extern "C" fn on_sigusr1(_: libc::c_int) {
        KEEP.store(true, Ordering::SeqCst);
    }

    /// Installs the handlers and a thread that turns the flags into `cancel.cancel()` or
    /// `cancel.stop_and_keep()`; the returned flag says whether SIGINT arrived.
    pub fn watch(cancel: &CancelToken) -> Arc<AtomicBool> {
        let seen = Arc::new(AtomicBool::new(false));
        // SAFETY: the handlers only touch atomics and call _exit, both async-signal-safe.
        let installed = unsafe {
            libc::signal(
                libc::SIGINT,
                on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t,
            ) != libc::SIG_ERR
                && libc::signal(
                    libc::SIGUSR1,
                    on_sigusr1 as extern "C" fn(libc::c_int) as libc::sighandler_t,
                ) != libc::SIG_ERR
        };
        if installed {
            let (c, s) = (cancel.clone(), seen.clone());
            let _ = std::thread::Builder::new()
                .name("tait-signals".to_owned())
                .spawn(move || loop {
                    if HIT.load(Ordering::SeqCst) {
                        s.store(true, Ordering::SeqCst);
                        eprintln!("interrupted: stopping at the next step and writing a checkpoint (Ctrl-C again to quit at once)");
                        c.cancel();
                        return;
                    }
                    if KEEP.load(Ordering::SeqCst) {
                        eprintln!("SIGUSR1: stopping at the next step, keeping the results");
                        c.stop_and_keep();
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(50));
                });
        }
        seen
    }
}
