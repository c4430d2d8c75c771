//! Fluid cases: lay the scene out, run the WCSPH solver with the shared runner, score the final
//! state (and, for transient references, every snapshot) and write `profiles.csv`.

use super::{CheckReport, Outcome, ParticleCounts, RunError};
use crate::cases::build::spacing;
use crate::cases::fluid::{FluidReference, FluidSpec};
use crate::cases::model::Case;
use crate::cases::reference::{
    cavity, couette, martin_moyce, poiseuille, shepard, taylor_green, ProfileRow,
};
use crate::io::csv::write_csv_labeled;
use crate::sph::checkpoint::{Checkpoint, Moment, Resume};
use crate::sph::fluid::{Compiled, FluidSim, RESIDUAL_NAMES};
use crate::sph::observer::{CancelToken, Observer, Resumed, RunInfo, StepReport, Termination};
use crate::sph::runner;
use crate::sph::snapshot::{ParticleKind, Snapshot};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::Path;

/// The 2D fluid scene a case describes, ready to step (what `run` steps; benchmarks time it).
pub fn build_sim(case: &Case) -> Result<FluidSim, RunError> {
    build_sim_in::<2>(case)
}

/// The fluid scene of a case in D dimensions (D must be the domain's).
pub fn build_sim_in<const D: usize>(case: &Case) -> Result<FluidSim<D>, RunError>
where
    FluidSim<D>: Compiled<D>,
{
    match &case.physics {
        crate::cases::model::Physics::Fluid(spec) => Ok(build::<D>(case, spec)?.0),
        _ => Err(RunError::Setup(format!(
            "{} is not a fluid case",
            case.name
        ))),
    }
}

fn build<const D: usize>(case: &Case, spec: &FluidSpec) -> Result<(FluidSim<D>, f64), RunError>
where
    FluidSim<D>: Compiled<D>,
{
    let dx = spacing(case);
    let mut problem = spec.problem_in::<D>(case, dx).map_err(RunError::Setup)?;
    if let Some(f) = case.run.dt_factor {
        let ts = &mut problem.params.time_step;
        ts.cfl *= f;
        ts.viscous *= f;
        ts.force *= f;
        if let Some(dt) = ts.fixed.as_mut() {
            *dt *= f;
        }
    }
    if let Some(s) = case.run.neighbour_skin {
        problem.params.neighbour_skin = s;
    }
    let sim = FluidSim::new(problem).map_err(|e| RunError::Setup(format!("physics.fluid: {e}")))?;
    Ok((sim, dx))
}

pub fn check(case: &Case, spec: &FluidSpec) -> Result<CheckReport, RunError> {
    match case.domain.dim() {
        3 => check_in::<3>(case, spec),
        _ => check_in::<2>(case, spec),
    }
}

fn check_in<const D: usize>(case: &Case, spec: &FluidSpec) -> Result<CheckReport, RunError>
where
    FluidSim<D>: Compiled<D>,
{
    let (sim, _) = build::<D>(case, spec)?;
    let (dt, lim) = sim.stable_time_step();
    let t = case.run.t_end.unwrap_or(0.0);
    let steps = ((t / dt).ceil() as u64).min(case.run.max_steps);
    let n = sim.fluid_count() + sim.boundary_count();
    let ps = n as f64 * steps as f64;
    let (snaps, rows) = super::output_counts(case, steps, false);
    let scheme = super::Scheme::fluid(D);
    Ok(CheckReport {
        case: case.name.clone(),
        method: sim.plan().describe(sim.params()),
        particles: ParticleCounts {
            fluid: sim.fluid_count(),
            boundary: sim.boundary_count(),
        },
        particles_total: n,
        estimated_memory_bytes: super::memory_bytes(scheme, n as u64),
        estimated_output_bytes: super::output_bytes(scheme, &case.output, n as u64, snaps, rows),
        dt,
        dt_limit: lim.as_str().to_owned(),
        estimated_steps: steps,
        estimated_particle_steps: ps,
        estimated_seconds: scheme.seconds(
            sim.fluid_count() as f64 * steps as f64,
            sim.boundary_count() as f64 * steps as f64,
        ),
    })
}

/// The particle counts [`FluidSpec::problem_in`] lays out, without laying them out: the fluid
/// lattice cells inside the `fluid_region` (a product of one interval of cells per axis,
/// counted with the builder's own comparisons at the interval ends), and the wall frame of
/// `layers` cells around the domain as 3^D blocks (per axis: below, inside, above), less the
/// edges and corners (seed walls) and the blocks beyond free faces, plus each obstacle's
/// shell of wall sites. O(1) work and memory.
pub(crate) fn count_particles(case: &Case, spec: &FluidSpec) -> ParticleCounts {
    use crate::cases::fluid::{FluidEdge, FluidWalls};
    let d = case.domain;
    let dim = d.dim();
    let dx = spacing(case);
    let n: Vec<u64> = (0..dim)
        .map(|a| ((d.max[a] - d.min[a]) / dx).round().max(0.0) as u64)
        .collect();
    let seed = spec.walls == FluidWalls::Seed;
    let layers = spec.wall_layers(case) as u64;
    let face = |a: usize, high: bool| spec.edges.face(a, high).copied();
    let free = |a: usize, high: bool| face(a, high) == Some(FluidEdge::Free);
    let l: Vec<u64> = (0..dim)
        .map(|a| {
            if face(a, false) == Some(FluidEdge::Periodic) {
                0
            } else {
                layers
            }
        })
        .collect();
    let cells = |lo: &[f64], hi: &[f64]| -> u64 {
        (0..dim)
            .map(|a| cells_in(n[a], d.min[a], dx, lo[a], hi[a]))
            .fold(1u64, u64::saturating_mul)
    };
    let (lo, hi): (Vec<f64>, Vec<f64>) = match spec.fluid_region {
        None => (vec![f64::NEG_INFINITY; dim], vec![f64::INFINITY; dim]),
        Some(r) => (r.min.as_slice().to_vec(), r.max.as_slice().to_vec()),
    };
    let mut fluid = cells(&lo, &hi);
    // Obstacles (disjoint, validation checks): their lattice sites in the region are not
    // fluid; their wall particles are the sites within `reach` of a face
    // ([`FluidSpec::problem_in`]'s comparisons).
    let reach = layers as f64 * dx;
    let mut walls = 0u64;
    for o in &spec.obstacles {
        let (omin, omax) = (o.min.as_slice(), o.max.as_slice());
        let both_lo: Vec<f64> = (0..dim).map(|a| omin[a].max(lo[a])).collect();
        let both_hi: Vec<f64> = (0..dim).map(|a| omax[a].min(hi[a])).collect();
        fluid = fluid.saturating_sub(cells(&both_lo, &both_hi));
        let core_lo: Vec<f64> = (0..dim).map(|a| omin[a] + reach).collect();
        let core_hi: Vec<f64> = (0..dim).map(|a| omax[a] - reach).collect();
        walls = walls.saturating_add(cells(omin, omax).saturating_sub(cells(&core_lo, &core_hi)));
    }
    // Blocks: per axis 0 = below the low face, 1 = inside, 2 = above the high face.
    let mut boundary = 0u64;
    for code in 0..3usize.pow(dim as u32) {
        let block: Vec<usize> = (0..dim).map(|a| code / 3usize.pow(a as u32) % 3).collect();
        let outside = block.iter().filter(|&&b| b != 1).count();
        if outside == 0 {
            continue;
        }
        let beyond_free =
            (0..dim).any(|a| (block[a] == 0 && free(a, false)) || (block[a] == 2 && free(a, true)));
        if (seed && outside >= 2) || beyond_free {
            continue;
        }
        let size = (0..dim)
            .map(|a| if block[a] == 1 { n[a] } else { l[a] })
            .fold(1u64, u64::saturating_mul);
        boundary = boundary.saturating_add(size);
    }
    ParticleCounts {
        fluid: fluid as usize,
        boundary: boundary.saturating_add(walls) as usize,
    }
}

/// How many of the cell centres lo + (i + ½)dx, 0 ≤ i < n, lie in [a, b): the centres increase
/// with i, so they form one run [first ≥ a, first ≥ b); each end is guessed from the division
/// and then moved to where the builder's comparison flips.
fn cells_in(n: u64, lo: f64, dx: f64, a: f64, b: f64) -> u64 {
    let c = |i: u64| lo + (i as f64 + 0.5) * dx;
    let first_at_least = |v: f64| -> u64 {
        let g = ((v - lo) / dx - 0.5).ceil();
        let mut i = if g.is_nan() || g <= 0.0 {
            0
        } else if g >= n as f64 {
            n
        } else {
            g as u64
        };
        while i > 0 && c(i - 1) >= v {
            i -= 1;
        }
        while i < n && c(i) < v {
            i += 1;
        }
        i
    };
    first_at_least(b).saturating_sub(first_at_least(a))
}

/// Error of one snapshot against a transient reference (`None` when not scorable).
type SnapshotScore<'a> = Box<dyn FnMut(&Snapshot) -> Option<f64> + 'a>;

/// Scores transient references at every snapshot the runner delivers (max over time).
struct Transient<'a> {
    inner: &'a mut dyn Observer,
    score: SnapshotScore<'a>,
    worst: f64,
    /// The dam break's front series, which the score closure fills.
    front: Option<&'a RefCell<Vec<(f64, f64)>>>,
}

/// [`Transient`]'s state in a checkpoint.
#[derive(serde::Serialize, serde::Deserialize)]
struct TransientState {
    worst: f64,
    front: Vec<(f64, f64)>,
}

/// The name [`Transient`]'s state has in a checkpoint.
const TRANSIENT_STATE: &str = "transient";

impl Observer for Transient<'_> {
    fn on_start(&mut self, info: &RunInfo) {
        self.inner.on_start(info);
    }
    fn on_step(&mut self, r: &StepReport) {
        self.inner.on_step(r);
    }
    fn wants_snapshot(&self) -> bool {
        true
    }
    fn on_snapshot(&mut self, s: &Snapshot) {
        if let Some(e) = (self.score)(s) {
            self.worst = self.worst.max(e);
        }
        if self.inner.wants_snapshot() {
            self.inner.on_snapshot(s);
        }
    }
    fn wants_live_snapshot(&self) -> bool {
        self.inner.wants_live_snapshot()
    }
    /// Passed on unscored: the transient figures are over the output snapshots only.
    fn on_live_snapshot(&mut self, s: &Snapshot) {
        self.inner.on_live_snapshot(s);
    }
    fn on_log(&mut self, m: &str) {
        self.inner.on_log(m);
    }
    fn on_end(&mut self, e: &Termination) {
        self.inner.on_end(e);
    }
    fn wants_checkpoint(&self, m: Moment) -> bool {
        self.inner.wants_checkpoint(m)
    }
    fn on_checkpoint(&mut self, c: &std::sync::Arc<Checkpoint>) {
        self.inner.on_checkpoint(c);
    }
    fn on_resume(&mut self, r: &Resumed) {
        self.inner.on_resume(r);
    }
    fn save_state(&self, out: &mut Vec<(String, String)>) {
        self.inner.save_state(out);
        let st = TransientState {
            worst: self.worst,
            front: self.front.map(|f| f.borrow().clone()).unwrap_or_default(),
        };
        if let Ok(json) = serde_json::to_string(&st) {
            out.push((TRANSIENT_STATE.to_owned(), json));
        }
    }
}

/// max over fluid particles of |u − u_exact(y)| / u_scale; channel walls at domain y-bounds.
fn channel_error(
    s: &Snapshot,
    y0: f64,
    exact: &dyn Fn(f64, f64) -> f64,
    scale: f64,
) -> Option<f64> {
    let vx = &s.field("vx")?.values;
    let mut e: f64 = 0.0;
    for i in 0..s.len() {
        if s.kind[i] == ParticleKind::Fluid {
            e = e.max((vx[i] - exact(s.y[i] - y0, s.time)).abs() / scale);
        }
    }
    Some(e)
}

/// The surge front: the largest x of any fluid particle, m.
fn front_x(s: &Snapshot) -> Option<f64> {
    (0..s.len())
        .filter(|&i| s.kind[i] == ParticleKind::Fluid)
        .map(|i| s.x[i])
        .reduce(f64::max)
}

/// Martin & Moyce's scales for a dam-break case: the wall the column stands against at
/// `x0` (the domain's left edge, m), the column width `a` (the `fluid_region`'s, m) and
/// √(2|g|/a) (s⁻¹), so that a state maps to (T, Z) = (t·√(2g/a), (x_front − x0)/a).
#[derive(Debug, Clone, Copy)]
pub struct FrontScale {
    x0: f64,
    a: f64,
    t_scale: f64,
}

impl FrontScale {
    pub fn of(case: &Case, spec: &FluidSpec) -> Self {
        let a = spec.fluid_region.map_or(case.domain.width(), |r| r.width());
        let g = spec.vertical().map_or(0.0, |(_, g)| g);
        FrontScale {
            x0: case.domain.min[0],
            a,
            t_scale: (2.0 * g / a).sqrt(),
        }
    }

    /// (T, Z) of one state's front; `None` without fluid particles.
    pub fn point(&self, s: &Snapshot) -> Option<(f64, f64)> {
        front_x(s).map(|x| (s.time * self.t_scale, (x - self.x0) / self.a))
    }
}

/// The dam-break score of a series of states (any order): `front_rel_max`, the max relative
/// front error against Martin & Moyce over the reference points the series covers, and
/// `front_points`, how many it covers (9 when the series spans T = 0.83 … 2.95).
pub fn dam_break_score(scale: &FrontScale, states: &[Snapshot]) -> BTreeMap<String, f64> {
    let mut series: Vec<(f64, f64)> = states.iter().filter_map(|s| scale.point(s)).collect();
    series.sort_by(|p, q| p.0.total_cmp(&q.0));
    let mut out = BTreeMap::new();
    if let Some(e) = martin_moyce::max_relative_error(&series) {
        out.insert("front_rel_max".to_owned(), e);
    }
    let covered = martin_moyce::points()
        .filter(|&(t, _)| martin_moyce::interpolate(&series, t).is_some())
        .count();
    out.insert("front_points".to_owned(), covered as f64);
    out
}

/// Taylor–Green error of one state: |max_fluid |v| / (U e^{−8π²νt/L²}) − 1|, with U the case's
/// reference velocity, ν its viscosity and L the domain width (a run keeps the max over its
/// snapshots; `tait score` applies the same to a peer's outputs).
pub fn taylor_green_error(s: &Snapshot, u: f64, nu: f64, l: f64) -> Option<f64> {
    peak_speed(s).map(|m| (m / taylor_green::peak_speed(u, nu, l, s.time) - 1.0).abs())
}

/// The largest fluid speed, m/s (with w in a 3D state).
fn peak_speed(s: &Snapshot) -> Option<f64> {
    let vx = &s.field("vx")?.values;
    let vy = &s.field("vy")?.values;
    let vz = s.field("vz").map(|f| &f.values);
    let mut m: f64 = 0.0;
    for i in 0..s.len() {
        if s.kind[i] == ParticleKind::Fluid {
            let w = vz.map_or(0.0, |w| w[i]);
            m = m.max((vx[i] * vx[i] + vy[i] * vy[i] + w * w).sqrt());
        }
    }
    Some(m)
}

/// The Beltrami flow's relative RMS velocity error of one state: √(Σ|v − v_ex|² / Σ|v_ex|²) over
/// the fluid particles, the exact field taken at their current positions and the state's time
/// ([`crate::cases::reference::beltrami`]). `None` without 3D velocities.
pub fn beltrami_error(s: &Snapshot, case: &Case, spec: &FluidSpec) -> Option<f64> {
    use crate::cases::reference::beltrami;
    let d = case.domain;
    let v = [
        &s.field("vx")?.values,
        &s.field("vy")?.values,
        &s.field("vz")?.values,
    ];
    let (mut e2, mut u2) = (0.0, 0.0);
    for i in 0..s.len() {
        if s.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let x = [s.x[i] - d.min[0], s.y[i] - d.min[1], s.z_of(i) - d.min[2]];
        let (u, _) = beltrami::state(
            x,
            s.time,
            spec.reference_velocity,
            spec.viscosity,
            d.width(),
            spec.density,
        );
        for c in 0..3 {
            e2 += (v[c][i] - u[c]).powi(2);
            u2 += u[c] * u[c];
        }
    }
    (u2 > 0.0).then(|| (e2 / u2).sqrt())
}

/// Runs the fluid case, from `resume` = (a checkpoint, whether it starts a new folder) when given.
pub fn run(
    case: &Case,
    spec: &FluidSpec,
    dir: &Path,
    obs: &mut dyn Observer,
    cancel: &CancelToken,
    resume: Option<(Checkpoint, bool)>,
) -> Result<Outcome, RunError> {
    match case.domain.dim() {
        3 => run_in::<3>(case, spec, dir, obs, cancel, resume),
        _ => run_in::<2>(case, spec, dir, obs, cancel, resume),
    }
}

fn run_in<const D: usize>(
    case: &Case,
    spec: &FluidSpec,
    dir: &Path,
    obs: &mut dyn Observer,
    cancel: &CancelToken,
    resume: Option<(Checkpoint, bool)>,
) -> Result<Outcome, RunError>
where
    FluidSim<D>: Compiled<D>,
{
    let (mut sim, _) = build::<D>(case, spec)?;
    sim.configure_residuals(case.output.residual_every, spec.reference_velocity);
    let mut restored: Option<TransientState> = None;
    let from = match resume {
        None => None,
        Some((ck, first_snapshot)) => {
            restored = ck
                .observer(TRANSIENT_STATE)
                .and_then(|j| serde_json::from_str(j).ok());
            runner::Scheme::restore_state(&mut sim, ck.scheme)
                .map_err(|e| RunError::Setup(format!("resuming from the checkpoint: {e}")))?;
            Some(Resume {
                state: ck.runner,
                first_snapshot,
            })
        }
    };
    let particles = ParticleCounts {
        fluid: sim.fluid_count(),
        boundary: sim.boundary_count(),
    };
    let method = sim.plan().describe(sim.params());
    let info = super::run_info(
        case,
        particles,
        &method,
        RESIDUAL_NAMES.iter().map(|s| s.to_string()).collect(),
    );
    let ctl = super::control(case);
    // Dam break: (T, Z) of the front at every snapshot, column width a, T = t√(2g/a).
    let front: RefCell<Vec<(f64, f64)>> = RefCell::new(Vec::new());
    let front_scale = FrontScale::of(case, spec);
    let scorer: Option<SnapshotScore> = match spec.reference {
        FluidReference::Poiseuille
        | FluidReference::Couette
        | FluidReference::TaylorGreen
        | FluidReference::DuctPoiseuille => {
            Some(Box::new(move |s: &Snapshot| state_error(case, spec, s)))
        }
        FluidReference::MartinMoyce => {
            let front = &front;
            Some(Box::new(move |s: &Snapshot| {
                if let Some(p) = front_scale.point(s) {
                    front.borrow_mut().push(p);
                }
                None
            }))
        }
        _ => None,
    };
    let dam_break = spec.reference == FluidReference::MartinMoyce;
    if let Some(st) = &restored {
        front.borrow_mut().extend_from_slice(&st.front);
    }
    let (termination, last, transient) = match scorer {
        Some(score) => {
            let mut t = Transient {
                inner: obs,
                score,
                worst: restored.as_ref().map_or(0.0, |st| st.worst),
                front: dam_break.then_some(&front),
            };
            let (term, last) = runner::run_from(&mut sim, &info, &ctl, &mut t, cancel, from);
            (term, last, Some(t.worst))
        }
        None => {
            let (term, last) = runner::run_from(&mut sim, &info, &ctl, obs, cancel, from);
            (term, last, None)
        }
    };
    let mut events = BTreeMap::new();
    for (name, n) in [
        ("wall_guard_reflections", sim.wall_guard_reflections()),
        ("seed_wall_reflections", sim.reflections()),
    ] {
        if n > 0 {
            events.insert(name.to_owned(), n);
        }
    }
    let (errors, rows) = figures(case, spec, &last, transient, &front.borrow());
    if !rows.is_empty() {
        write_csv_labeled(
            &dir.join("profiles.csv"),
            &["profile", "coord", "sph", "reference"],
            rows.into_iter().map(|(n, c, v, g)| (n, vec![c, v, g])),
        )?;
    }
    Ok(Outcome {
        termination,
        last,
        particles,
        method,
        errors,
        events,
    })
}

/// One state's own transient error against the case's exact solution, the figure the summary
/// takes the maximum of over the output snapshots: the channel flows' L∞ of u against the
/// series at the state's time over the scale (u_max, the plate speed), Taylor–Green's
/// peak-speed decay (Morris et al. 1997; Taylor & Green 1937). `None` for other references.
pub(crate) fn state_error(case: &Case, spec: &FluidSpec, s: &Snapshot) -> Option<f64> {
    let d = case.domain;
    let (l, nu, u) = (d.height(), spec.viscosity, spec.reference_velocity);
    let f = spec.gravity.map_or(0.0, |g| g[0]);
    match spec.reference {
        FluidReference::Poiseuille => channel_error(
            s,
            d.min[1],
            &|y: f64, t: f64| poiseuille::velocity(y, t, f, nu, l),
            poiseuille::u_max(f, nu, l),
        ),
        FluidReference::Couette => channel_error(
            s,
            d.min[1],
            &|y: f64, t: f64| couette::velocity(y, t, u, nu, l),
            u,
        ),
        FluidReference::TaylorGreen => taylor_green_error(s, u, nu, d.width()),
        FluidReference::DuctPoiseuille => {
            let duct = Duct::of(case, spec);
            let series = duct.start_up(s.time);
            duct.error(s, |y, z| series.velocity(y, z))
        }
        _ => None,
    }
}

/// A duct case's cross-section (centre and half-widths along y and z, m), forcing (m/s²) and
/// viscosity (m²/s), for [`crate::cases::reference::duct`].
struct Duct {
    centre: [f64; 2],
    half: [f64; 2],
    f: f64,
    nu: f64,
}

impl Duct {
    fn of(case: &Case, spec: &FluidSpec) -> Self {
        let d = case.domain;
        Duct {
            centre: [0.5 * (d.min[1] + d.max[1]), 0.5 * (d.min[2] + d.max[2])],
            half: [0.5 * (d.max[1] - d.min[1]), 0.5 * (d.max[2] - d.min[2])],
            f: spec.gravity.map_or(0.0, |g| g[0]),
            nu: spec.viscosity,
        }
    }

    /// The start-up series at time t (s).
    fn start_up(&self, t: f64) -> crate::cases::reference::duct::StartUp {
        crate::cases::reference::duct::StartUp::at(t, self.f, self.nu, self.half[0], self.half[1])
    }

    /// The steady series at centred (y, z), m/s.
    fn steady(&self, y: f64, z: f64) -> f64 {
        crate::cases::reference::duct::steady(y, z, self.f, self.nu, self.half[0], self.half[1])
    }

    fn u_max(&self) -> f64 {
        crate::cases::reference::duct::u_max(self.f, self.nu, self.half[0], self.half[1])
    }

    /// max over fluid particles of |u − exact(y, z)| / u_max (y, z centred); `None` for a 2D
    /// state.
    fn error(&self, s: &Snapshot, exact: impl Fn(f64, f64) -> f64) -> Option<f64> {
        if !s.is_3d() {
            return None;
        }
        let vx = &s.field("vx")?.values;
        let scale = self.u_max();
        let mut e: f64 = 0.0;
        for i in 0..s.len() {
            if s.kind[i] == ParticleKind::Fluid {
                let (y, z) = (s.y[i] - self.centre[0], s.z[i] - self.centre[1]);
                e = e.max((vx[i] - exact(y, z)).abs() / scale);
            }
        }
        Some(e)
    }
}

/// The cavity score of `snap` (square or cube, [`cavity::score`]) when the case's reference is a
/// cavity table, else `None`: the centre-line errors and profile rows, shared by a run's
/// figures and the steady scoring of a peer's state.
pub(crate) fn cavity_score(
    case: &Case,
    spec: &FluidSpec,
    snap: &Snapshot,
) -> Option<(BTreeMap<String, f64>, Vec<ProfileRow>)> {
    let table = spec.reference.cavity_table()?;
    let d = case.domain;
    Some(cavity::score(
        snap,
        d.min.to_xyz(),
        d.width(),
        spec.reference_velocity,
        spacing(case),
        table,
    ))
}

/// A fluid run's figures against its reference from its state `last`, the worst transient
/// error over its output snapshots (`transient`, [`state_error`]) and the dam break's front
/// series (T, Z): `summary.json`'s `errors` and `profiles.csv`'s rows. The live score calls this
/// too, with what it has seen so far.
pub(crate) fn figures(
    case: &Case,
    spec: &FluidSpec,
    last: &Snapshot,
    transient: Option<f64>,
    front: &[(f64, f64)],
) -> (BTreeMap<String, f64>, Vec<ProfileRow>) {
    let dx = spacing(case);
    let d = case.domain;
    let (l, nu, u) = (d.height(), spec.viscosity, spec.reference_velocity);
    let f = spec.gravity.map_or(0.0, |g| g[0]);
    let mut errors = BTreeMap::new();
    let mut rows: Vec<ProfileRow> = Vec::new();
    match spec.reference {
        FluidReference::None => {}
        FluidReference::Ghia1982Re100
        | FluidReference::Ghia1982Re1000
        | FluidReference::Albensoeder2005Re1000 => {
            if let Some((e, r)) = cavity_score(case, spec, last) {
                errors.extend(e);
                rows = r;
            }
        }
        FluidReference::Poiseuille | FluidReference::Couette => {
            let pois = spec.reference == FluidReference::Poiseuille;
            let scale = if pois { poiseuille::u_max(f, nu, l) } else { u };
            let exact = |y: f64, t: f64| {
                if pois {
                    poiseuille::velocity(y, t, f, nu, l)
                } else {
                    couette::velocity(y, t, u, nu, l)
                }
            };
            if let Some(e) = transient {
                errors.insert("transient_linf_rel".to_owned(), e);
            }
            if let Some(e) = channel_error(last, d.min[1], &|y, _| exact(y, f64::INFINITY), scale) {
                errors.insert("steady_linf_rel".to_owned(), e);
            }
            for k in 0..=40 {
                let y = (k as f64 + 0.5) / 41.0 * l;
                let v = shepard(
                    last,
                    "vx",
                    1.3 * dx,
                    d.min[0] + 0.5 * d.width(),
                    d.min[1] + y,
                )
                .unwrap_or(f64::NAN);
                rows.push(("u_vs_y".to_owned(), y, v, exact(y, last.time)));
            }
        }
        FluidReference::MartinMoyce => {
            // The reference points end at T = 2.95: the score covers T ≤ 3.
            if let Some(e) = martin_moyce::max_relative_error(front) {
                errors.insert("front_rel_max".to_owned(), e);
            }
            for &(t, z) in front {
                let r = martin_moyce::interpolate(&martin_moyce::A_1_125_IN, t).unwrap_or(f64::NAN);
                rows.push(("front_vs_T".to_owned(), t, z, r));
            }
        }
        FluidReference::TaylorGreen => {
            if let Some(e) = transient {
                errors.insert("peak_speed_decay_rel".to_owned(), e);
            }
        }
        FluidReference::Hydrostatic => {
            // Mean pressure of the bottom layer of fluid particles against ρ₀|g|(H − y_layer),
            // depth along gravity (y in 2D cases, any axis in 3D).
            let (up, g) = spec.vertical().unwrap_or((1, 0.0));
            let (lo, hi) = (d.min[up], d.max[up]);
            let (mut s, mut n) = (0.0, 0usize);
            if let Some(p) = last.field("p") {
                let height = last.coord(up);
                for i in 0..last.len() {
                    if last.kind[i] == ParticleKind::Fluid && height[i] < lo + dx {
                        s += p.values[i] / (spec.density * g * (hi - (lo + 0.5 * dx)));
                        n += 1;
                    }
                }
            }
            if n > 0 {
                errors.insert("bottom_pressure_rel".to_owned(), (s / n as f64 - 1.0).abs());
            }
            if !last.is_3d() {
                for k in 0..=20 {
                    let y = d.min[1] + (k as f64 + 0.5) / 21.0 * d.height();
                    let v = shepard(last, "p", 1.3 * dx, d.min[0] + 0.5 * d.width(), y)
                        .unwrap_or(f64::NAN);
                    rows.push(("p_vs_y".to_owned(), y, v, spec.density * g * (d.max[1] - y)));
                }
            }
        }
        FluidReference::Beltrami => {
            if let Some(e) = beltrami_error(last, case, spec) {
                errors.insert("velocity_rel_rms".to_owned(), e);
            }
        }
        FluidReference::DuctPoiseuille => {
            let duct = Duct::of(case, spec);
            if let Some(e) = transient {
                errors.insert("transient_linf_rel".to_owned(), e);
            }
            if let Some(e) = duct.error(last, |y, z| duct.steady(y, z)) {
                errors.insert("steady_linf_rel".to_owned(), e);
            }
        }
    }
    (errors, rows)
}
