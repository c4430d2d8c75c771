//! The fluid scene as a [`Scheme`] for the one run loop ([`crate::sph::runner`]): Δt choice,
//! integration, divergence detection and the convergence residuals.

use super::sim::{at, FluidSim};
use super::Compiled;
use crate::sph::boundary::seed_reflect::Aabb;
use crate::sph::checkpoint::SchemeState;
use crate::sph::integrate::timestep::{self, DtLimit};
use crate::sph::kernel::{norm2, Dim, Kernel};
use crate::sph::neighbours::CellGrid;
use crate::sph::runner::Scheme;
use crate::sph::snapshot::Snapshot;
use crate::with_kernel;
use rayon::prelude::*;

/// Names of the residuals in [`StepReport::residuals`], in order.
pub const RESIDUAL_NAMES: [&str; 3] = ["velocity_change", "kinetic_energy", "density_deviation"];

/// Fixed (Eulerian) probe points at which the velocity field is sampled for the steady-state
/// residual: particles move along streamlines even in a steady flow, so their own velocity
/// keeps changing; the field at fixed points does not.
pub(crate) struct Probes<const D: usize> {
    /// Probe positions by axis, m.
    x: [Vec<f64>; D],
    /// Sampled velocity at the last record, per probe, m/s.
    u: Vec<[f64; D]>,
    /// The newest sample (swapped with `u` after each comparison).
    su: Vec<[f64; D]>,
    /// The fluid binned at the sample's positions (cells of side the kernel's radius).
    grid: CellGrid<D>,
    /// The fluid's positions (m) and velocities (m/s) by axis in the grid's slot order.
    slot_x: [Vec<f64>; D],
    slot_v: [Vec<f64>; D],
    /// Per chunk of probes, the slots of the fluid particles within the radius of the probe
    /// at hand.
    near: Vec<Vec<u32>>,
}

/// Probes per parallel chunk when sampling.
const PROBE_CHUNK: usize = 256;

impl<const D: usize> Probes<D> {
    fn new(sim: &FluidSim<D>) -> Self {
        let nf = sim.nf;
        let mut p = Self::at(sim.x.each_ref().map(|a| a[..nf].to_vec()));
        p.u = vec![[0.0; D]; nf];
        // A fluid at rest (most scenes start so) samples to exact zeros: Σ w·0 = +0 and
        // +0 / Σ w = +0, as `u` already holds, so the sample is skipped, not approximated.
        if sim.v.iter().any(|v| v[..nf].iter().any(|&v| v != 0.0)) {
            p.sample(sim);
            std::mem::swap(&mut p.u, &mut p.su);
        }
        p
    }

    /// Probes at `x` with no sample yet.
    fn at(x: [Vec<f64>; D]) -> Self {
        let n = x[0].len();
        Self {
            x,
            u: Vec::new(),
            su: Vec::with_capacity(n),
            grid: CellGrid::new(),
            slot_x: std::array::from_fn(|_| Vec::new()),
            slot_v: std::array::from_fn(|_| Vec::new()),
            near: Vec::new(),
        }
    }

    /// Shepard-normalised kernel interpolation Σ_f v_f W / Σ_f W of the fluid velocity at the
    /// probes, with the scene's kernel, into `su` (reused: no allocation once warm).
    fn sample(&mut self, sim: &FluidSim<D>) {
        let (kind, h) = (sim.params.kernel, sim.params.h);
        with_kernel!(kind, h, Dim::of::<D>(), |k| self.sample_with(&k, sim))
    }

    /// The fluid alone is binned (O(N), no neighbour list), its positions and velocities laid
    /// out in the grid's slot order, and each probe gathers its fluid neighbours from the grid.
    /// Each sum runs in ascending slot order (by cell, then particle index): a fixed order
    /// whatever the thread count, which needs no sort per probe.
    fn sample_with<K: Kernel>(&mut self, k: &K, sim: &FluidSim<D>) {
        let nf = sim.nf;
        let fluid: [&[f64]; D] = sim.x.each_ref().map(|a| &a[..nf]);
        let radius = k.radius();
        self.grid.bin_in(fluid, radius, sim.per.axes, nf);
        for a in 0..D {
            self.grid.in_slot_order(fluid[a], &mut self.slot_x[a]);
            self.grid
                .in_slot_order(&sim.v[a][..nf], &mut self.slot_v[a]);
        }
        let r2 = radius * radius;
        let np = self.x[0].len();
        self.su.clear();
        self.su.resize(np, [0.0; D]);
        self.near.resize_with(np.div_ceil(PROBE_CHUNK), Vec::new);
        let (grid, probes, img) = (&self.grid, &self.x, sim.per.min_image());
        let periodic = sim.per.axes.iter().any(Option::is_some);
        let (xs, vs): ([&[f64]; D], [&[f64]; D]) = (
            self.slot_x.each_ref().map(|a| &a[..]),
            self.slot_v.each_ref().map(|a| &a[..]),
        );
        self.su
            .par_chunks_mut(PROBE_CHUNK)
            .zip(self.near.par_iter_mut())
            .enumerate()
            .for_each(|(ci, (out, near))| {
                let cap = near.capacity();
                for (j, s) in out.iter_mut().enumerate() {
                    let q: [f64; D] = std::array::from_fn(|a| probes[a][ci * PROBE_CHUNK + j]);
                    near.clear();
                    if periodic {
                        grid.near_point::<true>(xs, q, r2, &img, near);
                    } else {
                        grid.near_point::<false>(xs, q, r2, &img, near);
                    }
                    let (mut su, mut sw) = ([0.0; D], 0.0);
                    for &slot in near.iter() {
                        let slot = slot as usize;
                        let d = img.delta_d(std::array::from_fn(|a| q[a] - xs[a][slot]));
                        let w = k.w(norm2(&d).sqrt());
                        for (acc, v) in su.iter_mut().zip(vs.iter()) {
                            *acc += w * v[slot];
                        }
                        sw += w;
                    }
                    if sw > 0.0 {
                        *s = su.map(|s| s / sw);
                    }
                }
                // A buffer that grew gets headroom, as the neighbour lists do: a later sample
                // whose densest block holds up to 50 % more candidates allocates nothing
                // (`tests/no_alloc.rs`).
                if near.capacity() > cap {
                    near.reserve(near.capacity() + near.capacity() / 2 - near.len());
                }
            });
    }

    /// RMS change of the sampled field since the last call, m/s; remembers the new field.
    fn change(&mut self, sim: &FluidSim<D>) -> f64 {
        self.sample(sim);
        let mut s2 = 0.0;
        let np = self.su.len();
        for (su, u) in self.su.iter().zip(&self.u) {
            let mut t = (su[0] - u[0]).powi(2);
            for k in 1..D {
                t += (su[k] - u[k]).powi(2);
            }
            s2 += t;
        }
        std::mem::swap(&mut self.u, &mut self.su);
        (s2 / np.max(1) as f64).sqrt()
    }
}

/// Convergence residuals of the fluid at one record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FluidResiduals {
    /// ‖v − v_prev‖₂ / U per unit simulated time since the last record, 1/s, with v the velocity
    /// field sampled at fixed probe points (the initial fluid positions), RMS over the probes.
    pub velocity_change: f64,
    /// Kinetic energy ½Σ m|v|² of the fluid, J (per unit depth in 2D).
    pub kinetic_energy: f64,
    /// max |ρ/ρ₀ − 1| over fluid particles.
    pub density_deviation: f64,
}

impl FluidResiduals {
    /// The values in the order of [`RESIDUAL_NAMES`].
    pub fn as_array(&self) -> [f64; 3] {
        [
            self.velocity_change,
            self.kinetic_energy,
            self.density_deviation,
        ]
    }
}

impl<const D: usize> FluidSim<D> {
    /// Kinetic energy and max density deviation of the current state.
    pub fn energy_and_density(&self) -> (f64, f64) {
        let mut ke = 0.0;
        let mut dev: f64 = 0.0;
        for a in 0..self.nf {
            ke += 0.5 * self.mass[a] * norm2(&at(&self.v, a));
            dev = dev.max((self.rho[a] / self.params.rho0 - 1.0).abs());
        }
        (ke, dev)
    }

    /// The first (lowest-numbered in the scene's order) unphysical fluid particle, as a reason
    /// string without the step prefix; the scan runs in parallel. Each particle is tested by
    /// [`FluidSim::particle_ok`], a few comparisons; the reason is built only for one it flags
    /// (the scan built none, but with the reason's code inlined it cost 112 instructions a
    /// particle-step, 2 % of the 25² cavity's, cachegrind).
    pub(crate) fn divergence(&self) -> Option<String> {
        let lim = self.sane_bounds();
        (0..self.nf)
            .into_par_iter()
            .with_min_len(2048)
            .find_map_first(|a| {
                if self.particle_ok(&lim, a) {
                    None
                } else {
                    self.particle_problem(a)
                }
            })
    }

    /// Where a fluid particle may be, per axis (m): the domain, within the container too when
    /// Adami walls hold the fluid in; unbounded along a periodic axis. As
    /// [`FluidSim::particle_problem`] tests it.
    fn sane_bounds(&self) -> [[f64; 2]; D] {
        let (dom, walls) = (
            &self.domain,
            self.container.filter(|_| self.plan.adami_walls),
        );
        std::array::from_fn(|k| {
            if self.per.periodic_along(k) {
                [f64::NEG_INFINITY, f64::INFINITY]
            } else {
                let (mut lo, mut hi) = (dom.min[k], dom.max[k]);
                if let Some(c) = walls {
                    (lo, hi) = (lo.max(c.min[k]), hi.min(c.max[k]));
                }
                [lo, hi]
            }
        })
    }

    /// Whether fluid particle `a` is physical: exactly when [`FluidSim::particle_problem`]
    /// finds nothing (`tests`: `the_quick_test_flags_exactly_what_the_reasons_name`), with
    /// `lim` from [`FluidSim::sane_bounds`]. Every comparison is false for a NaN, so a NaN
    /// position or density fails a bound too.
    #[inline]
    fn particle_ok(&self, lim: &[[f64; 2]; D], a: usize) -> bool {
        let r = self.rho[a];
        let mut ok = r.is_finite()
            && (r / self.params.rho0 - 1.0).abs() <= self.params.max_density_deviation;
        for k in 0..D {
            let (x, v) = (self.x[k][a], self.v[k][a]);
            ok &= x.is_finite() && v.is_finite() && x >= lim[k][0] && x <= lim[k][1];
        }
        ok
    }

    /// Why fluid particle `a` is unphysical, if it is.
    fn particle_problem(&self, a: usize) -> Option<String> {
        const POS: [&str; 3] = ["x", "y", "z"];
        const VEL: [&str; 3] = ["vx", "vy", "vz"];
        let dom = &self.domain;
        let (x, v, r) = (at(&self.x, a), at(&self.v, a), self.rho[a]);
        let id = self.id[a];
        let coords = || {
            x.iter()
                .map(|c| format!("{c:.6e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        if !(x.iter().chain(v.iter()).all(|c| c.is_finite()) && r.is_finite()) {
            let mut state: Vec<String> = (0..D).map(|k| format!("{}={}", POS[k], x[k])).collect();
            state.extend((0..D).map(|k| format!("{}={}", VEL[k], v[k])));
            return Some(format!(
                "particle {id}: non-finite state ({}, rho={r})",
                state.join(", ")
            ));
        }
        let outside = |b: &Aabb<D>| {
            (0..D).any(|k| !self.per.periodic_along(k) && (x[k] < b.min[k] || x[k] > b.max[k]))
        };
        if outside(dom) {
            return Some(format!(
                "particle {id}: left the domain at ({}) m",
                coords()
            ));
        }
        if let Some(c) = self.container {
            if self.plan.adami_walls && outside(&c) {
                return Some(format!("particle {id}: crossed a wall at ({}) m", coords()));
            }
        }
        let dev = (r / self.params.rho0 - 1.0).abs();
        if dev > self.params.max_density_deviation {
            return Some(format!(
                "particle {id}: density deviation |rho/rho0 - 1| = {dev:.3e} above the bound {:.3e}",
                self.params.max_density_deviation
            ));
        }
        None
    }

    /// The stable Δt now and its limit. A fixed step (`time_step.fixed`, s) is returned
    /// without the maxima of |v| and |a|, which it ignores ([`timestep::choose`]): one pass
    /// over the fluid a step saved.
    pub fn stable_time_step(&self) -> (f64, DtLimit) {
        if let Some(f) = self.params.time_step.fixed {
            return (f, DtLimit::Fixed);
        }
        // Squared maxima, one square root each at the end (hypot is a libm call per particle).
        let (v, deriv) = (&self.v, &self.deriv);
        let (v2, a2) = (0..self.nf)
            .into_par_iter()
            .with_min_len(2048)
            .map(|a| (norm2(&at(v, a)), norm2(&deriv[a].a)))
            .reduce(|| (0.0, 0.0), |p, q| (p.0.max(q.0), p.1.max(q.1)));
        let (vmax, amax) = (v2.sqrt(), a2.sqrt());
        let p = &self.params;
        timestep::choose(&p.time_step, p.h, p.c0, vmax, p.nu, amax)
    }
}

/// Residual sampling for the shared runner ([`Scheme`]), which asks for residuals every step:
/// the field is sampled every `every` steps and the last values are returned in between.
pub(crate) struct ResidualState<const D: usize> {
    probes: Probes<D>,
    every: u64,
    u_ref: f64,
    t_last: f64,
    last: FluidResiduals,
    /// `last` as the slice the runner borrows.
    values: [f64; 3],
}

impl<const D: usize> FluidSim<D>
where
    Self: Compiled<D>,
{
    /// Sets how often (steps) the shared runner's residuals are sampled and the reference
    /// speed U (m/s) of the velocity residual.
    pub fn configure_residuals(&mut self, every: u64, u_ref: f64) {
        self.compiled_configure_residuals(every, u_ref)
    }
}

/// The bodies of the [`Scheme`] steps that reach the pair loops (compiled per dimension in
/// [`super::compiled`]).
impl<const D: usize> FluidSim<D> {
    pub(super) fn configure_residuals_in(&mut self, every: u64, u_ref: f64) {
        let probes = Probes::new(self);
        let (ke, dev) = self.energy_and_density();
        self.residual_state = Some(Box::new(ResidualState {
            probes,
            every: every.max(1),
            u_ref,
            t_last: self.time,
            last: FluidResiduals {
                velocity_change: f64::INFINITY,
                kinetic_energy: ke,
                density_deviation: dev,
            },
            values: [f64::INFINITY, ke, dev],
        }));
    }

    pub(super) fn advance_in(&mut self, dt: f64) -> Result<(), String> {
        self.params.integrator.step(self, dt);
        self.time += dt;
        self.steps += 1;
        match self.divergence() {
            Some(why) => Err(format!("t = {:.6e} s: {why}", self.time)),
            None => Ok(()),
        }
    }

    pub(super) fn residuals_in(&mut self) -> &[f64] {
        if self.residual_state.is_none() {
            self.configure_residuals_in(10, 1.0);
        }
        let Some(mut st) = self.residual_state.take() else {
            return &[];
        };
        // Sample on the first call too, so the runner never sees the unset (infinite) value.
        if self.steps % st.every == 0 || st.last.velocity_change.is_infinite() {
            let span = (self.time - st.t_last).max(f64::MIN_POSITIVE);
            let change = st.probes.change(self);
            let (ke, dev) = self.energy_and_density();
            st.last = FluidResiduals {
                velocity_change: change / st.u_ref / span,
                kinetic_energy: ke,
                density_deviation: dev,
            };
            st.t_last = self.time;
        }
        st.values = st.last.as_array();
        self.residual_state = Some(st);
        match &self.residual_state {
            Some(st) => &st.values,
            None => &[],
        }
    }
}

/// The fluid scene driven by the shared runner ([`crate::sph::runner::run`]): residual 0 is the
/// Eulerian velocity change (1/s), then kinetic energy and max |ρ/ρ₀ − 1| ([`RESIDUAL_NAMES`]).
impl<const D: usize> Scheme for FluidSim<D>
where
    Self: Compiled<D>,
{
    fn stable_dt(&mut self) -> (f64, &'static str) {
        let (dt, lim) = self.stable_time_step();
        (dt, lim.as_str())
    }

    fn clock(&self) -> (f64, u64) {
        (self.time, self.steps)
    }

    fn advance(&mut self, dt: f64) -> Result<(), String> {
        self.compiled_advance(dt)
    }

    fn residuals(&mut self) -> &[f64] {
        self.compiled_residuals()
    }

    fn snapshot(&self) -> Snapshot {
        FluidSim::snapshot(self, self.steps, self.time)
    }

    fn save_state(&self) -> Option<SchemeState> {
        Some(SchemeState::Fluid(Box::new(FluidSim::save_state(self))))
    }

    fn restore_state(&mut self, state: SchemeState) -> Result<(), String> {
        match state {
            SchemeState::Fluid(s) => self.compiled_restore(*s),
            other => Err(format!(
                "a fluid scene cannot continue a {} checkpoint",
                other.kind()
            )),
        }
    }
}

/// The residual sampler's state in a checkpoint ([`super::FluidState`]): the fixed probe points,
/// the field sampled at the last record, and when that was. The probes' grid is rebuilt at
/// every sample, so it is not part of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct ResidualSaved {
    /// Probe positions by axis, m.
    probes: Vec<Vec<f64>>,
    /// The field at the probes at the last record, by axis, m/s.
    field: Vec<Vec<f64>>,
    every: u64,
    u_ref: f64,
    t_last: f64,
    /// The last residuals, in the order of [`RESIDUAL_NAMES`].
    last: [f64; 3],
}

impl<const D: usize> ResidualState<D> {
    pub(crate) fn save(&self) -> ResidualSaved {
        let p = &self.probes;
        ResidualSaved {
            probes: p.x.to_vec(),
            field: (0..D).map(|k| p.u.iter().map(|u| u[k]).collect()).collect(),
            every: self.every,
            u_ref: self.u_ref,
            t_last: self.t_last,
            last: self.last.as_array(),
        }
    }

    /// The sampler a checkpoint describes; `Err` names the inconsistent array.
    pub(crate) fn restore(s: ResidualSaved) -> Result<Self, String> {
        let x: [Vec<f64>; D] = s.probes.try_into().map_err(|p: Vec<Vec<f64>>| {
            format!("residual probes: {} axes, the scene has {D}", p.len())
        })?;
        let u: [Vec<f64>; D] = s.field.try_into().map_err(|p: Vec<Vec<f64>>| {
            format!("residual field: {} axes, the scene has {D}", p.len())
        })?;
        let n = x[0].len();
        if x.iter().chain(u.iter()).any(|a| a.len() != n) {
            return Err(format!(
                "residual probes: {n} x positions but the other axes or the field differ in length"
            ));
        }
        let [velocity_change, kinetic_energy, density_deviation] = s.last;
        let mut probes = Probes::at(x);
        probes.u = (0..n).map(|i| std::array::from_fn(|k| u[k][i])).collect();
        Ok(Self {
            probes,
            every: s.every.max(1),
            u_ref: s.u_ref,
            t_last: s.t_last,
            last: FluidResiduals {
                velocity_change,
                kinetic_energy,
                density_deviation,
            },
            values: s.last,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::fluid::{FluidParams, FluidProblem};
    use crate::sph::neighbours::Periodic;
    use crate::sph::snapshot::ParticleKind;
    use crate::sph::test_rng::Lcg;

    /// The Shepard sum at `q` over every fluid particle, in the slot order of the probes' last
    /// binning (the order the sampler adds in): the O(N·P) reference.
    fn brute<const D: usize, K: Kernel>(
        sim: &FluidSim<D>,
        grid: &CellGrid<D>,
        k: &K,
        q: [f64; D],
    ) -> [f64; D] {
        let (img, r2) = (sim.per.min_image(), k.radius() * k.radius());
        let (mut su, mut sw) = ([0.0; D], 0.0);
        for slot in 0..sim.nf {
            let b = grid.particle_in_slot(slot);
            let d = img.delta_d(std::array::from_fn(|a| q[a] - sim.x[a][b]));
            if norm2(&d) < r2 {
                let w = k.w(norm2(&d).sqrt());
                for (s, v) in su.iter_mut().zip(sim.v.iter()) {
                    *s += w * v[b];
                }
                sw += w;
            }
        }
        if sw > 0.0 {
            su.map(|s| s / sw)
        } else {
            [0.0; D]
        }
    }

    /// n^D fluid particles at the centres of the unit box's cells (Δx = 1/n, h = 1.3 Δx), at
    /// rest, no walls.
    fn unit_lattice<const D: usize>(n: usize) -> FluidProblem<D> {
        let dx = 1.0 / n as f64;
        let m = n.pow(D as u32);
        let pos: [Vec<f64>; D] = std::array::from_fn(|a| {
            (0..m)
                .map(|i| ((i / n.pow(a as u32)) % n) as f64 * dx + 0.5 * dx)
                .collect()
        });
        let params = FluidParams::<D> {
            dx,
            h: 1.3 * dx,
            ..FluidParams::default()
        };
        FluidProblem::lattice_in(pos, vec![ParticleKind::Fluid; m], params)
    }

    /// n^D fluid particles on the unit box (periodic or not) at random velocities; the probes
    /// are laid at these positions, then the fluid moves (jittered by up to ±0.4 Δx, and in
    /// the closed box contracted by 10 % about its centre, so the edge probes lie outside the
    /// binned box) and is sampled.
    fn check<const D: usize>(n: usize, periodic: bool)
    where
        FluidSim<D>: Compiled<D>,
    {
        let dx = 1.0 / n as f64;
        let mut problem = unit_lattice::<D>(n);
        if periodic {
            problem.periodicity = Periodic {
                axes: [Some((0.0, 1.0)); D],
            };
        }
        let mut sim = FluidSim::new(problem).expect("a valid scene");
        let mut probes = Probes::new(&sim);
        // The scene starts at rest, so `new` skipped its sample and left +0 everywhere; sampling
        // that field (some components −0, which compare equal to 0) gives the same bits.
        assert!(sim.v.iter().all(|v| v.iter().all(|&v| v == 0.0)));
        for a in (0..sim.nf).step_by(2) {
            sim.v[a % D][a] = -0.0;
        }
        probes.sample(&sim);
        assert_eq!(probes.u.len(), sim.nf);
        for (u, su) in probes.u.iter().zip(&probes.su) {
            assert_eq!(u.map(f64::to_bits), [0; D]);
            assert_eq!(su.map(f64::to_bits), [0; D]);
        }
        let mut s = Lcg::new(7);
        for a in 0..sim.nf {
            let mut p: [f64; D] = std::array::from_fn(|k| sim.x[k][a] + 0.8 * dx * s.centred());
            p = if periodic {
                sim.per.wrap(p)
            } else {
                p.map(|x| 0.5 + 0.9 * (x - 0.5))
            };
            for k in 0..D {
                sim.x[k][a] = p[k];
                sim.v[k][a] = s.centred();
            }
        }
        probes.sample(&sim);
        let (kind, h) = (sim.params.kernel, sim.params.h);
        let mut empty = 0;
        for (i, got) in probes.su.iter().enumerate() {
            let q = std::array::from_fn(|a| probes.x[a][i]);
            let want = with_kernel!(kind, h, Dim::of::<D>(), |k| brute(
                &sim,
                &probes.grid,
                &k,
                q
            ));
            // The same terms in the same order: equal bit for bit.
            assert_eq!(
                got.map(f64::to_bits),
                want.map(f64::to_bits),
                "probe {i} at {q:?}"
            );
            empty += usize::from(want == [0.0; D]);
        }
        // Random velocities make an exact zero sum impossible where a probe has neighbours.
        assert_eq!(empty, 0, "every probe has fluid within the kernel's radius");
    }

    /// The divergence scan's quick test flags a particle exactly when the reasons' code names
    /// a problem: for positions inside, between the walls and the domain's edge, beyond it, on
    /// it, NaN and infinite, velocities and densities finite, NaN and infinite, densities
    /// within and beyond the bound, along closed and periodic axes, with and without walls
    /// holding the fluid in, in 2D and 3D.
    fn quick_test_agrees<const D: usize>(periodic_first: bool, walls: bool)
    where
        FluidSim<D>: Compiled<D>,
    {
        let mut problem = unit_lattice::<D>(8);
        if periodic_first {
            problem.periodicity.axes[0] = Some((0.0, 1.0));
        }
        let mut sim = FluidSim::new(problem).expect("a valid scene");
        sim.domain = Aabb {
            min: [0.0; D],
            max: [1.0; D],
        };
        sim.container = Some(Aabb {
            min: [0.1; D],
            max: [0.9; D],
        });
        sim.plan.adami_walls = walls;
        let rho0 = sim.params.rho0;
        let dev = sim.params.max_density_deviation;
        let coords = [
            0.5,
            0.1,
            0.05,
            0.9,
            0.95,
            0.0,
            1.0,
            -0.01,
            1.01,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let speeds = [0.0, -3.0, f64::NAN, f64::INFINITY];
        let densities = [
            rho0,
            rho0 * (1.0 + 0.5 * dev),
            rho0 * (1.0 - 2.0 * dev),
            rho0 * (1.0 + 2.0 * dev),
            f64::NAN,
            f64::INFINITY,
            0.0,
        ];
        let mut rng = Lcg::new(11);
        let pick = |rng: &mut Lcg, v: &[f64]| v[rng.below(v.len())];
        let (mut flagged, mut passed) = (0, 0);
        for _ in 0..4000 {
            let a = rng.below(sim.nf);
            for k in 0..D {
                // Mostly inside the walls, so that one bad coordinate at a time is tried too.
                sim.x[k][a] = if rng.below(3) == 0 {
                    pick(&mut rng, &coords)
                } else {
                    0.5
                };
                sim.v[k][a] = if rng.below(4) == 0 {
                    pick(&mut rng, &speeds)
                } else {
                    1.0
                };
            }
            sim.rho[a] = if rng.below(3) == 0 {
                pick(&mut rng, &densities)
            } else {
                rho0
            };
            let lim = sim.sane_bounds();
            let problem = sim.particle_problem(a);
            assert_eq!(
                sim.particle_ok(&lim, a),
                problem.is_none(),
                "x {:?}, v {:?}, rho {}: {problem:?}",
                at(&sim.x, a),
                at(&sim.v, a),
                sim.rho[a]
            );
            flagged += usize::from(problem.is_some());
            passed += usize::from(problem.is_none());
        }
        // Both outcomes were tried many times.
        assert!(
            flagged > 500 && passed > 500,
            "{flagged} flagged, {passed} passed"
        );
    }

    #[test]
    fn the_quick_test_flags_exactly_what_the_reasons_name() {
        for periodic_first in [false, true] {
            for walls in [false, true] {
                quick_test_agrees::<2>(periodic_first, walls);
                quick_test_agrees::<3>(periodic_first, walls);
            }
        }
    }

    #[test]
    fn probes_sample_the_shepard_sum_of_every_fluid_particle_in_2d_and_3d() {
        check::<2>(24, false);
        check::<2>(24, true);
        check::<3>(9, false);
        check::<3>(9, true);
    }
}
