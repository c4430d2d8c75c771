//! Would an f32 option pay? (issue 5 §4: "f64 by default, with an f32 option if it pays and
//! its error cost is measured.") A probe, not the solver: it takes real particle states — the
//! shipped 50² cavity after 0.5 s of flow, and `bench_dam_break`'s hydrostatic column at t = 0
//! — builds one neighbour list, and runs the same gather pair loop in f32 and in f64: the
//! Hu & Adams pressure gradient and Morris viscosity with the Wendland C2 gradient (the bulk
//! of the momentum pass, `src/sph/fluid/pairs.rs`), over records of 8 numbers per particle
//! (x, y, vx, vy, ρ, p, V, 1/m: 32 bytes in f32, 64 in f64). Reports, on one thread, the
//! median time of each precision over 41 alternating repetitions, their ratio, and the f32 accelerations'
//! error against f64 — the largest |a₃₂ − a₆₄| over fluid particles, relative to the RMS |a₆₄|
//! (the scale of the flow's accelerations; for the column, g).
//!
//! `cargo bench --bench f32_probe` (~20 s). Masses are ρ₀dx² for every particle (the probe
//! compares precisions on the same inputs; it does not score physics).

use std::time::Instant;
use tait::run::fluid::build_sim;
use tait::sph::runner::{self, Control};
use tait::sph::snapshot::ParticleKind;

/// The arithmetic the pair loop needs, for f32 and f64.
trait Real:
    Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::AddAssign
{
    fn of(v: f64) -> Self;
    fn to(self) -> f64;
    fn sqrt(self) -> Self;
}

impl Real for f32 {
    fn of(v: f64) -> Self {
        v as f32
    }
    fn to(self) -> f64 {
        self as f64
    }
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
}

impl Real for f64 {
    fn of(v: f64) -> Self {
        v
    }
    fn to(self) -> f64 {
        self
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
}

/// One particle as the loop reads it.
#[derive(Clone, Copy)]
struct Rec<T> {
    x: T,
    y: T,
    vx: T,
    vy: T,
    rho: T,
    p: T,
    vol: T,
    inv_m: T,
}

/// A particle state with its neighbour lists (CSR), the support radius 2h and ν.
struct Scene {
    name: &'static str,
    recs: Vec<Rec<f64>>,
    fluid: usize,
    start: Vec<u32>,
    nbrs: Vec<u32>,
    h: f64,
    nu: f64,
}

/// dv_a/dt from pressure (Hu & Adams 2006) and Morris et al. (1997) viscosity, Wendland C2
/// gradient, for the first `out.len()` particles.
fn accelerations<T: Real>(s: &Scene, recs: &[Rec<T>], out: &mut [[T; 2]]) {
    let h = s.h;
    // Wendland C2 (2D): W = α(1 − q/2)⁴(2q + 1), α = 7/(4πh²); dW/dr = −5α q (1 − q/2)³ / h.
    let alpha = 7.0 / (4.0 * std::f64::consts::PI * h * h);
    let (c5, inv_h, r_max2) = (T::of(-5.0 * alpha / h), T::of(1.0 / h), T::of(4.0 * h * h));
    let (half, one, zero) = (T::of(0.5), T::of(1.0), T::of(0.0));
    let eps2 = T::of(1e-4 * h * h);
    let two_nu = T::of(2.0 * s.nu);
    for (a, acc) in out.iter_mut().enumerate() {
        let me = recs[a];
        let (mut ax, mut ay) = (zero, zero);
        for &b in &s.nbrs[s.start[a] as usize..s.start[a + 1] as usize] {
            let nb = recs[b as usize];
            let (dx, dy) = (me.x - nb.x, me.y - nb.y);
            let r2 = dx * dx + dy * dy;
            let inside = r2 > zero && r2 < r_max2;
            if !inside {
                continue;
            }
            let r = r2.sqrt();
            let q = r * inv_h;
            let t = one - half * q;
            let fw = c5 * q * t * t * t / r; // (1/r) dW/dr
            let vv = me.vol * me.vol + nb.vol * nb.vol;
            let inv_rs = one / (me.rho + nb.rho);
            let pt = (nb.rho * me.p + me.rho * nb.p) * inv_rs;
            let cp = zero - vv * pt * fw * me.inv_m;
            let eta = two_nu * me.rho * nb.rho * inv_rs;
            let cv = vv * eta * fw * r2 / (r2 + eps2) * me.inv_m;
            ax += cp * dx + cv * (me.vx - nb.vx);
            ay += cp * dy + cv * (me.vy - nb.vy);
        }
        *acc = [ax, ay];
    }
}

/// Median seconds of `f` and of `g` over `reps` repetitions, the two alternating (so that a
/// change in the machine's load hits both alike).
fn medians(mut f: impl FnMut(), mut g: impl FnMut(), reps: usize) -> (f64, f64) {
    let time = |h: &mut dyn FnMut()| {
        let s = Instant::now();
        h();
        s.elapsed().as_secs_f64()
    };
    f();
    g();
    let (mut tf, mut tg) = (Vec::new(), Vec::new());
    for _ in 0..reps {
        tf.push(time(&mut f));
        tg.push(time(&mut g));
    }
    tf.sort_by(f64::total_cmp);
    tg.sort_by(f64::total_cmp);
    (tf[reps / 2], tg[reps / 2])
}

fn scene(name: &'static str, nx: Option<u32>, t_end: f64) -> Scene {
    let json = tait::cases::shipped::shipped(name).expect("shipped");
    let mut c = tait::cases::parse_case(json).expect("parses");
    if let Some(n) = nx {
        c.resolution.nx = Some(n);
    }
    let mut sim = build_sim(&c).expect("builds");
    if t_end > 0.0 {
        let ctl = Control {
            t_end: Some(t_end),
            ..Control::default()
        };
        runner::run_quiet(&mut sim, &ctl);
    }
    let prm = sim.params().clone();
    let snap = sim.snapshot(0, sim.time());
    let field = |n: &str| snap.field(n).expect("field").values.clone();
    let (vx, vy, rho, p) = (field("vx"), field("vy"), field("rho"), field("p"));
    let m = prm.rho0 * prm.dx * prm.dx;
    // Fluid first, as the solver orders them.
    let mut order: Vec<usize> = (0..snap.len())
        .filter(|&i| snap.kind[i] == ParticleKind::Fluid)
        .collect();
    let fluid = order.len();
    order.extend((0..snap.len()).filter(|&i| snap.kind[i] != ParticleKind::Fluid));
    let recs: Vec<Rec<f64>> = order
        .iter()
        .map(|&i| Rec {
            x: snap.x[i],
            y: snap.y[i],
            vx: vx[i],
            vy: vy[i],
            rho: rho[i],
            p: p[i],
            vol: m / rho[i],
            inv_m: 1.0 / m,
        })
        .collect();
    // Cell list of side 2h: the neighbours of each fluid particle within 2h, ascending.
    let cell = 2.0 * prm.h;
    let key = |r: &Rec<f64>| ((r.x / cell).floor() as i64, (r.y / cell).floor() as i64);
    let mut cells: std::collections::HashMap<(i64, i64), Vec<u32>> = Default::default();
    for (i, r) in recs.iter().enumerate() {
        cells.entry(key(r)).or_default().push(i as u32);
    }
    let (mut start, mut nbrs) = (vec![0u32], Vec::new());
    for a in 0..fluid {
        let (cx, cy) = key(&recs[a]);
        let mut mine = Vec::new();
        for ix in cx - 1..=cx + 1 {
            for iy in cy - 1..=cy + 1 {
                for &b in cells.get(&(ix, iy)).map_or(&[][..], |v| &v[..]) {
                    let (dx, dy) = (
                        recs[a].x - recs[b as usize].x,
                        recs[a].y - recs[b as usize].y,
                    );
                    if b as usize != a && dx * dx + dy * dy < cell * cell {
                        mine.push(b);
                    }
                }
            }
        }
        mine.sort_unstable();
        nbrs.extend(mine);
        start.push(nbrs.len() as u32);
    }
    Scene {
        name,
        recs,
        fluid,
        start,
        nbrs,
        h: prm.h,
        nu: prm.nu,
    }
}

fn main() {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .ok();
    println!("| state | particles (fluid) | pairs | f64 median | f32 median | f64 ÷ f32 | f32 error: max \\|Δa\\| / RMS \\|a\\| |");
    println!("|---|---|---|---|---|---|---|");
    for s in [
        scene("lid_driven_cavity", Some(50), 0.5),
        scene("bench_dam_break", None, 0.0),
    ] {
        let r32: Vec<Rec<f32>> = s
            .recs
            .iter()
            .map(|r| Rec {
                x: r.x as f32,
                y: r.y as f32,
                vx: r.vx as f32,
                vy: r.vy as f32,
                rho: r.rho as f32,
                p: r.p as f32,
                vol: r.vol as f32,
                inv_m: r.inv_m as f32,
            })
            .collect();
        let mut a64 = vec![[0.0f64; 2]; s.fluid];
        let mut a32 = vec![[0.0f32; 2]; s.fluid];
        let (t64, t32) = medians(
            || accelerations(&s, &s.recs, &mut a64),
            || accelerations(&s, &r32, &mut a32),
            41,
        );
        let rms =
            (a64.iter().map(|a| a[0] * a[0] + a[1] * a[1]).sum::<f64>() / s.fluid as f64).sqrt();
        let err = a64
            .iter()
            .zip(&a32)
            .map(|(d, f)| (d[0] - f[0].to()).hypot(d[1] - f[1].to()))
            .fold(0.0, f64::max);
        println!(
            "| {} | {} ({}) | {} | {:.3} ms | {:.3} ms | {:.2}× | {:.2e} |",
            s.name,
            s.recs.len(),
            s.fluid,
            s.nbrs.len(),
            t64 * 1e3,
            t32 * 1e3,
            t64 / t32,
            err / rms
        );
    }
}
