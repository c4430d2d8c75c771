//! The heat cube's convergence table: `cases/heat_cube.json` (steady conduction in the unit cube,
//! face z = 0 at 100 °C, the others at 0 °C) run at n³ for each n given (default 10 20 30 40),
//! through `run_case` as `tait run` runs it, with the RMS error the summary reports (against the
//! double Fourier series away from the hot face's edges), the observed order between successive
//! sizes, the CG iterations and the wall time.
//!
//! `cargo run --release --example heat_cube -- 10 20 40`

use std::time::Instant;
use tait::cases::{parse_case, shipped::shipped};
use tait::run::{run_case, RunOptions};
use tait::sph::observer::{CancelToken, NoObserver};

fn main() {
    let sizes: Vec<u32> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![10, 20, 30, 40]
    } else {
        sizes
    };
    let Some(json) = shipped("heat_cube") else {
        eprintln!("heat_cube is not shipped");
        return;
    };
    let base = match parse_case(json) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("heat_cube: {e}");
            return;
        }
    };
    println!("| n³ | inner + ghosts | CG iterations | RMS °C | observed order | wall s |");
    println!("|---|---|---|---|---|---|");
    let mut prev: Option<(u32, f64)> = None;
    for n in sizes {
        let mut case = base.clone();
        case.resolution.nx = Some(n);
        case.output.vtk = false;
        let dir = match tempfile::tempdir() {
            Ok(d) => d,
            Err(e) => {
                eprintln!("temporary folder: {e}");
                return;
            }
        };
        let started = Instant::now();
        let s = match run_case(
            &case,
            &RunOptions::new(dir.path()),
            &mut NoObserver,
            &CancelToken::new(),
        ) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{n}³: {e}");
                return;
            }
        };
        let wall = started.elapsed().as_secs_f64();
        let rms = s.errors.get("rms_T").copied().unwrap_or(f64::NAN);
        let order = prev.map_or(String::from("–"), |(m, e)| {
            format!("{:.2}", (e / rms).ln() / (n as f64 / m as f64).ln())
        });
        println!(
            "| {n}³ | {} + {} | {} ({:?}) | {rms:.5} | {order} | {wall:.2} |",
            s.particles.fluid, s.particles.boundary, s.steps, s.status,
        );
        prev = Some((n, rms));
    }
}
