//! Measurements kept in the repository (`tait bench …`): medians of repeated runs, side by side
//! in one process, so ratios are meaningful on a noisy machine.

use super::{run_case, RunOptions, Summary};
use crate::cases::model::SteadySolver;
use crate::cases::{parse_case, shipped::shipped};
use crate::sph::observer::{CancelToken, NoObserver};
use std::path::Path;

/// One line of the steady-heat comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SteadyHeatRow {
    pub nx: u32,
    pub particles: usize,
    pub direct_seconds: f64,
    pub direct_iterations: u64,
    pub march_seconds: f64,
    pub march_steps: u64,
    /// max |T_direct − T_march| over inner particles, °C.
    pub max_difference: f64,
    pub rms_error_direct: f64,
    pub rms_error_march: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The heat plate solved directly (CG) and by marching to the same tolerance, at each `nx`,
/// `repeat` times each (interleaved), reporting medians.
pub fn steady_heat(sizes: &[u32], repeat: usize, out: &Path) -> Result<Vec<SteadyHeatRow>, String> {
    let json = shipped("heat_plate").ok_or("heat_plate is not shipped")?;
    let mut rows = Vec::new();
    for &nx in sizes {
        let mut base = parse_case(json).map_err(|e| e.to_string())?;
        base.resolution.nx = Some(nx);
        base.output.vtk = false;
        base.output.residual_every = 1000;
        let mut march = base.clone();
        march.run.steady_solver = SteadySolver::March;
        let (mut td, mut tm) = (Vec::new(), Vec::new());
        let mut last: Option<(Summary, Summary)> = None;
        for _ in 0..repeat.max(1) {
            let go = |c: &crate::cases::Case, sub: &str| {
                run_case(
                    c,
                    &RunOptions {
                        out_dir: out.join(format!("{}_{nx}_{sub}", c.name)),
                    },
                    &mut NoObserver,
                    &CancelToken::new(),
                )
                .map_err(|e| e.to_string())
            };
            let d = go(&base, "direct")?;
            let m = go(&march, "march")?;
            td.push(d.wall_seconds);
            tm.push(m.wall_seconds);
            last = Some((d, m));
        }
        let Some((d, m)) = last else { continue };
        let read = |sub: &str| {
            crate::io::json::read_final_json(
                &out.join(format!("heat_plate_{nx}_{sub}"))
                    .join("final.json"),
            )
            .map_err(|e| e.to_string())
        };
        let (fd, fm) = (read("direct")?, read("march")?);
        let (a, b) = (
            fd.field("T").ok_or("no T")?.values.clone(),
            fm.field("T").ok_or("no T")?.values.clone(),
        );
        let max_difference = (0..d.particles.fluid)
            .map(|i| (a[i] - b[i]).abs())
            .fold(0.0, f64::max);
        rows.push(SteadyHeatRow {
            nx,
            particles: d.particles.fluid,
            direct_seconds: median(td),
            direct_iterations: d.steps,
            march_seconds: median(tm),
            march_steps: m.steps,
            max_difference,
            rms_error_direct: d.errors.get("rms_T").copied().unwrap_or(f64::NAN),
            rms_error_march: m.errors.get("rms_T").copied().unwrap_or(f64::NAN),
        });
    }
    Ok(rows)
}
