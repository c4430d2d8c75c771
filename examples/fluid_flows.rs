//! Taylor–Green, Poiseuille and Couette experiments:
//! `cargo run --release --no-default-features --example fluid_flows -- tg|poiseuille|couette N [key=value ...]`
#[path = "../tests/fluid_support/mod.rs"]
mod support;

use std::time::Instant;
use tait::sph::fluid::{DensityMode, FluidParams, FluidSim};
use tait::sph::kernel::KernelKind;
use tait::sph::runner::{self, Control};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let case = args.first().cloned().unwrap_or_else(|| "tg".into());
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(50);
    let mut kv = std::collections::HashMap::new();
    for a in args.iter().skip(2) {
        if let Some((k, v)) = a.split_once('=') {
            kv.insert(k.to_string(), v.to_string());
        }
    }
    let get = |k: &str, d: f64| kv.get(k).and_then(|v| v.parse().ok()).unwrap_or(d);
    let start = Instant::now();
    match case.as_str() {
        "tg" => {
            let (u, re) = (1.0, get("re", 100.0));
            let dx = 1.0 / n as f64;
            let mut p = FluidParams {
                rho0: 1.0,
                c0: get("c0", 10.0),
                gamma: get("gamma", 7.0),
                nu: u / re,
                h: get("hdx", 1.0) * dx,
                dx,
                density: if get("cont", 0.0) > 0.0 {
                    DensityMode::Continuity
                } else {
                    DensityMode::Summation
                },
                delta_sph: get("delta", 0.0),
                artificial_viscosity: get("alpha", 0.0),
                background_pressure: get("xb", 0.0),
                pressure_form: if get("sym", 0.0) > 0.0 {
                    tait::sph::fluid::PressureForm::Symmetric
                } else {
                    tait::sph::fluid::PressureForm::HuAdams
                },
                integrator: if get("pc", 0.0) > 0.0 {
                    tait::sph::integrate::Integrator::PredictorCorrector
                } else {
                    tait::sph::integrate::Integrator::Symplectic
                },
                kernel: match get("kernel", 0.0) as i32 {
                    1 => KernelKind::CubicSpline,
                    2 => KernelKind::WendlandC2,
                    _ => KernelKind::Quintic,
                },
                ..FluidParams::default()
            };
            let pb = get("pb", 0.0);
            if pb > 0.0 {
                p.transport_velocity = Some(pb);
            }
            let t_end = get("t", 2.0);
            let mut sim = FluidSim::new(support::taylor_green(n, u, p)).expect("valid");
            let mut worst: f64 = 0.0;
            let mut k = 1;
            let out = 0.1;
            loop {
                let t = (k as f64 * out).min(t_end);
                let ctl = Control {
                    t_end: Some(t),
                    snapshot_interval: Some(out),
                    ..Control::default()
                };
                let term = runner::run_quiet(&mut sim, &ctl);
                let (vx, vy) = sim.fluid_velocity();
                let vmax = vx
                    .iter()
                    .zip(vy)
                    .map(|(a, b)| a.hypot(*b))
                    .fold(0.0, f64::max);
                let exact = u * (-8.0 * std::f64::consts::PI.powi(2) * sim.time() / re).exp();
                let e = (vmax / exact - 1.0).abs();
                worst = worst.max(e);
                if term.status.as_str() != "completed" {
                    println!("stopped: {:?}", term);
                    break;
                }
                if k % 5 == 0 {
                    eprintln!(
                        "t={:.2} vmax={vmax:.5} exact={exact:.5} err={:.3}%",
                        sim.time(),
                        100.0 * e
                    );
                }
                if t >= t_end {
                    break;
                }
                k += 1;
            }
            println!(
                "tg n={n} steps={} wall={:.1}s max decay error={:.3}%",
                sim.steps(),
                start.elapsed().as_secs_f64(),
                100.0 * worst
            );
        }
        "poiseuille" | "couette" => {
            // Morris, Fox & Zhu (1997) §4.1: L = 1 mm, ν = 1e-6 m²/s, ρ = 1000, F = 2e-4 m/s²
            // (Poiseuille, u_max = FL²/8ν = 2.5e-5 m/s) or u0 = 2.5e-5 m/s (Couette).
            let (l, nu, f, u0) = (1e-3, 1e-6, 2e-4, 2.5e-5);
            let pois = case == "poiseuille";
            let umax = if pois { f * l * l / (8.0 * nu) } else { u0 };
            let dx = l / n as f64;
            let hdx = get("hdx", 1.0);
            let mut p = FluidParams {
                rho0: 1000.0,
                c0: get("c0", 10.0) * umax,
                gamma: get("gamma", 7.0),
                nu,
                kernel: KernelKind::Quintic,
                h: hdx * dx,
                dx,
                gravity: if pois { [f, 0.0] } else { [0.0, 0.0] },
                ..FluidParams::default()
            };
            let pb = get("pb", 0.0);
            if pb > 0.0 {
                p.transport_velocity = Some(pb * p.rho0 * p.c0 * p.c0);
            }
            let layers = (3.0 * hdx).ceil() as usize + 1;
            let prob = support::channel(n, 8, layers, l, if pois { 0.0 } else { u0 }, p);
            let mut sim = FluidSim::new(prob).expect("valid");
            let mut worst_t: f64 = 0.0;
            let mut last = 0.0;
            for &t in &[0.0225, 0.045, 0.1125, 0.225, 0.5, 1.0, 2.0] {
                let ctl = Control {
                    t_end: Some(t),
                    snapshot_interval: Some(t),
                    ..Control::default()
                };
                let term = runner::run_quiet(&mut sim, &ctl);
                let (x, y) = sim.fluid_position();
                let _ = x;
                let (vx, _) = sim.fluid_velocity();
                let mut e: f64 = 0.0;
                for i in 0..vx.len() {
                    let ex = if pois {
                        support::poiseuille_exact(y[i], t, f, nu, l)
                    } else {
                        support::couette_exact(y[i], t, u0, nu, l)
                    };
                    e = e.max((vx[i] - ex).abs() / umax);
                }
                println!("t={t} Linf/umax={:.3}% status={}", 100.0 * e, term.status);
                if t <= 0.225 {
                    worst_t = worst_t.max(e);
                }
                last = e;
            }
            println!(
                "{case} n={n} steps={} wall={:.1}s transient max={:.3}% steady={:.3}%",
                sim.steps(),
                start.elapsed().as_secs_f64(),
                100.0 * worst_t,
                100.0 * last
            );
        }
        "seed" => {
            // The seed's cavity: side 0.1 m, water (ρ₀ = 1000, ν = 1e-6), U = 1 mm/s → Re = 100.
            let (l, u, nu) = (0.1, 1e-3, 1e-6);
            let dx = l / 20.0;
            let p = FluidParams {
                rho0: 1000.0,
                c0: get("c0", 10.0) * u,
                gamma: 7.0,
                nu,
                kernel: KernelKind::CubicSpline,
                h: get("hdx", 1.3) * dx,
                dx,
                density: DensityMode::Continuity,
                pressure_form: tait::sph::fluid::PressureForm::Symmetric,
                delta_sph: get("delta", 0.0),
                artificial_viscosity: get("alpha", 0.0),
                wall: tait::sph::fluid::WallMode::Seed {
                    restitution: get("e", 1.0),
                },
                ..FluidParams::default()
            };
            let mut sim = FluidSim::new(support::seed_cavity(l, u, p)).expect("valid");
            let t_end = get("t", 2000.0);
            sim.configure_residuals(get("every", 10.0) as u64, u);
            let ctl = Control {
                t_end: Some(t_end),
                snapshot_interval: Some(50.0),
                steady_tolerance: Some(get("tol", 1e-5)),
                ..Control::default()
            };
            let term = runner::run_quiet(&mut sim, &ctl);
            let snap = sim.snapshot(term.steps, term.time);
            let (eu, ev) = support::ghia_errors_scaled(&snap, dx, u, l);
            println!(
                "seed cavity steps={} t={:.0}s status={} reflections={} wall={:.1}s u_err={:.2}% v_err={:.2}% {:?}",
                term.steps,
                term.time,
                term.status,
                sim.reflections(),
                start.elapsed().as_secs_f64(),
                100.0 * eu,
                100.0 * ev,
                term.reason
            );
        }
        _ => panic!("unknown case"),
    }
}
