//! The heat cube's convergence table: steady conduction in the unit cube (face z = 0 at
//! 100 °C, the others at 0 °C) solved directly at n³ for each n given (default 10 20 30 40),
//! with the RMS error against the double Fourier series away from the hot face's edges, the
//! observed order between successive sizes, the CG iterations and the wall time.
//!
//! `cargo run --release --example heat_cube -- 10 20 40`

use std::time::Instant;
use tait::cases::build::heat_cube_setup;
use tait::cases::reference::heat_cube::CubeReference;
use tait::sph::heat::HeatProblem;
use tait::sph::kernel::KernelKind;
use tait::sph::runner::{self, Control};

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![10, 20, 30, 40]
    } else {
        sizes
    };
    let exact = CubeReference {
        a: 1.0,
        t_hot: 100.0,
        t_cold: 0.0,
    };
    println!("| n³ | inner + ghosts | CG iterations | RMS °C | observed order | wall s |");
    println!("|---|---|---|---|---|---|");
    let mut prev: Option<(usize, f64)> = None;
    for n in sizes {
        let started = Instant::now();
        let setup = heat_cube_setup(
            n,
            1.0,
            KernelKind::CubicSpline,
            1.3,
            [2700.0, 897.0, 237.0],
            100.0,
            0.0,
        );
        let (x, y, z) = (setup.x.clone(), setup.y.clone(), setup.z.clone());
        let ghosts = setup.ghosts.len();
        let mut p = match HeatProblem::new(setup, 0.9) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{n}³: {e}");
                return;
            }
        };
        let term = runner::run_quiet(
            &mut p.steady_solve(),
            &Control {
                steady_tolerance: Some(1e-9),
                max_steps: 1_000_000,
                ..Control::default()
            },
        );
        let t = p.temperatures();
        let (mut s2, mut count) = (0.0, 0usize);
        for i in 0..t.len() {
            if exact.scored(x[i], y[i], z[i]) {
                s2 += (t[i] - exact.steady(x[i], y[i], z[i])).powi(2);
                count += 1;
            }
        }
        let rms = (s2 / count.max(1) as f64).sqrt();
        let order = prev.map_or(String::from("–"), |(m, e)| {
            format!("{:.2}", (e / rms).ln() / (n as f64 / m as f64).ln())
        });
        println!(
            "| {n}³ | {} + {ghosts} | {} ({:?}) | {rms:.5} | {order} | {:.2} |",
            t.len(),
            term.steps,
            term.status,
            started.elapsed().as_secs_f64()
        );
        prev = Some((n, rms));
    }
}
