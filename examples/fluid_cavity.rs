//! Lid-driven cavity Re = 100 experiment: `cargo run --release --no-default-features --example
//! fluid_cavity -- N T_END [key=value ...]` prints the Ghia errors of the final state.
#[path = "../tests/fluid_support/mod.rs"]
mod support;

use std::time::Instant;
use tait::cases::reference::{ghia1982, shepard};
use tait::sph::fluid::{DensityMode, FluidParams, FluidSim};
use tait::sph::integrate::Integrator;
use tait::sph::kernel::KernelKind;
use tait::sph::observer::{CancelToken, Observer, StepReport};
use tait::sph::runner::{self, Control};

struct Log {
    dx: f64,
}
impl Observer for Log {
    fn wants_snapshot(&self) -> bool {
        true
    }
    fn on_snapshot(&mut self, s: &tait::sph::snapshot::Snapshot) {
        let (eu, ev) = support::ghia_errors(s, self.dx, 1.0);
        eprintln!(
            "  t={:.2} u_err={:.3}% v_err={:.3}%",
            s.time,
            100.0 * eu,
            100.0 * ev
        );
    }
    fn on_step(&mut self, r: &StepReport) {
        if r.record {
            eprintln!(
                "t={:.3} step={} dt={:.2e}({}) dv={:.3e} ke={:.5e} drho={:.3e}",
                r.time, r.step, r.dt, r.dt_limit, r.residuals[0], r.residuals[1], r.residuals[2]
            );
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(25);
    let t_end: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let dx = 1.0 / n as f64;
    let mut hdx = 1.0;
    let mut p = FluidParams {
        rho0: 1.0,
        c0: 10.0,
        gamma: 1.0,
        nu: 0.01,
        kernel: KernelKind::Quintic,
        dx,
        density: DensityMode::Summation,
        transport_velocity: Some(100.0),
        integrator: Integrator::Symplectic,
        ..FluidParams::default()
    };
    let mut fixed_dt = true;
    let mut out = 0.5;
    for a in &args[2.min(args.len())..] {
        let (k, v) = a.split_once('=').expect("key=value");
        let f: f64 = v.parse().unwrap_or(0.0);
        match k {
            "hdx" => hdx = f,
            "c0" => p.c0 = f,
            "gamma" => p.gamma = f,
            "pb" => p.transport_velocity = if f > 0.0 { Some(f) } else { None },
            "alpha" => p.artificial_viscosity = f,
            "cfl" => p.time_step.cfl = f,
            "adaptive" => fixed_dt = f == 0.0,
            "out" => out = f,
            "kernel" => {
                p.kernel = match v {
                    "cubic" => KernelKind::CubicSpline,
                    "wendland" => KernelKind::WendlandC2,
                    _ => KernelKind::Quintic,
                }
            }
            "pc" => p.integrator = Integrator::PredictorCorrector,
            "shift" => p.shifting = f,
            "reach" => p.shifting_wall_reach = f,
            "continuity" => {
                p.density = DensityMode::Continuity;
                p.delta_sph = f;
            }
            _ => panic!("unknown key {k}"),
        }
    }
    p.h = hdx * dx;
    if p.transport_velocity.is_some() {
        p.transport_velocity = Some(p.transport_velocity.unwrap_or(0.0).max(0.0));
    }
    if fixed_dt {
        let dt = (p.time_step.cfl * p.h / (p.c0 + 1.0)).min(0.125 * p.h * p.h / p.nu);
        p.time_step.fixed = Some(dt);
    }
    let layers = std::env::var("LAYERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or((p.kernel.support() * hdx).ceil() as usize + 1);
    let prob = support::cavity(n, layers, 1.0, p.clone());
    let mut sim = FluidSim::new(prob).expect("valid problem");
    let ctl = Control {
        t_end: Some(t_end),
        snapshot_interval: Some(out),
        ..Control::default()
    };
    let start = Instant::now();
    let term = runner::run_observed(&mut sim, &ctl, &mut Log { dx }, &CancelToken::new());
    let wall = start.elapsed().as_secs_f64();
    let snap = sim.snapshot(term.steps, term.time);
    let (eu, ev) = support::ghia_errors(&snap, dx, 1.0);
    if std::env::var("CAVITY_POINTS").is_ok() {
        let interp =
            |f: &str, x: f64, y: f64| shepard(&snap, f, 1.3 * dx, x, y).unwrap_or(f64::NAN);
        for &(y, g) in ghia1982::U_VS_Y_RE100.iter() {
            let u = interp("vx", 0.5, y);
            println!("u y={y:.4} sph={u:+.5} ghia={g:+.5} d={:+.5}", u - g);
        }
        for &(x, g) in ghia1982::V_VS_X_RE100.iter() {
            let v = interp("vy", x, 0.5);
            println!("v x={x:.4} sph={v:+.5} ghia={g:+.5} d={:+.5}", v - g);
        }
    }
    println!(
        "n={n} t={:.2} steps={} status={} wall={wall:.1}s u_err={:.3}% v_err={:.3}% {:?}",
        term.time,
        term.steps,
        term.status,
        100.0 * eu,
        100.0 * ev,
        term.reason
    );
}
