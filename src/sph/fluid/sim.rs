//! The scene's state (structure of arrays, fluid first then walls) and one derivative
//! evaluation: neighbour search, density, equation of state, wall extrapolation and the fused
//! momentum/continuity gather loop.

use super::pairs::{
    continuity, continuity_half, continuity_half_cached, momentum, momentum_fused, momentum_half,
    momentum_half_fused, summation, summation_half, Cb, ContinuityConsts, Extra, MomentumConsts,
    Nb, PairCache, EPS2_OVER_H2,
};
use super::{Compiled, FluidError, FluidParams, FluidProblem, Plan, PressureForm, WallMode};
use crate::const_bools;
use crate::sph::boundary::adami2012_wall::{self, WallInputs, WallState};
use crate::sph::boundary::seed_reflect::{self, Aabb};
use crate::sph::integrate::{verlet, Integrator, System};
use crate::sph::kernel::{dot, norm2, Dim, Kernel};
use crate::sph::neighbours::{Axes, Periodic};
use crate::sph::physics::{
    adami2013_transport_velocity as tvf, delta_sph::Hydrostatic, lind2012_shifting as shifting,
    tait_eos::TaitEos,
};
use crate::sph::snapshot::{Field, ParticleKind, Snapshot};
use crate::with_kernel;
use rayon::prelude::*;

mod lists;
mod state;

use lists::Lists;
pub use state::FluidState;

/// Smallest share of an elementwise pass a rayon task takes (below it, splitting costs more
/// than it saves: in a small scene each parallel region wakes the other worker, a futex call
/// on the driving thread's path, for a pass of a microsecond or two).
const PAR_MIN: usize = 2048;

/// Time derivatives of one fluid particle, in D dimensions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Deriv<const D: usize = 2> {
    /// Acceleration, m/s².
    pub a: [f64; D],
    /// Background-pressure (transport-velocity) acceleration, m/s².
    pub ab: [f64; D],
    /// dρ/dt, kg/(m³·s).
    pub drho: f64,
    /// Shifting concentration gradient ∇C (Lind et al. 2012), 1/m.
    pub gc: [f64; D],
    /// The diffusive parts of `a` (viscosity, artificial viscosity; m/s²) and of `drho`
    /// (δ-SPH; kg/(m³·s)), set by the fused loops of the Verlet scheme, which lags them.
    pub ad: [f64; D],
    pub drho_d: f64,
}

impl<const D: usize> Default for Deriv<D> {
    fn default() -> Self {
        Self {
            a: [0.0; D],
            ab: [0.0; D],
            drho: 0.0,
            gc: [0.0; D],
            ad: [0.0; D],
            drho_d: 0.0,
        }
    }
}

/// A running fluid scene in D = 2 or 3 dimensions (one code for both: D is a compile-time
/// constant, so every per-axis loop unrolls).
pub struct FluidSim<const D: usize = 2> {
    pub(crate) params: FluidParams<D>,
    pub(crate) plan: Plan,
    pub(crate) eos: TaitEos,
    pub(crate) per: Periodic<D>,
    pub(crate) container: Option<Aabb<D>>,
    pub(crate) domain: Aabb<D>,
    /// Number of fluid particles (indices `0..nf`); walls are `nf..n`.
    pub(crate) nf: usize,
    /// Caller's index of each particle.
    pub(crate) id: Vec<usize>,
    /// Positions by axis, m.
    pub(crate) x: [Vec<f64>; D],
    /// Velocity by axis; for walls the prescribed one, m/s.
    pub(crate) v: [Vec<f64>; D],
    /// Advection velocity ṽ of fluid particles (= v without transport velocity), m/s.
    pub(crate) tv: [Vec<f64>; D],
    pub(crate) mass: Vec<f64>,
    pub(crate) rho: Vec<f64>,
    /// Fluid volume Σ m/ρ at the start, m^D (m² per unit depth in 2D;
    /// [`FluidParams::closed_volume`]).
    volume0: f64,
    pub(crate) p: Vec<f64>,
    /// Particle volume V, m^D.
    pub(crate) vol: Vec<f64>,
    pub(crate) deriv: Vec<Deriv<D>>,
    pub(crate) walls: Vec<WallState<D>>,
    /// Prescribed velocities of walls, by wall number.
    pub(crate) wall_v: Vec<[f64; D]>,
    // start-of-step copies for the predictor–corrector
    x0: [Vec<f64>; D],
    v0: [Vec<f64>; D],
    rho0: Vec<f64>,
    /// dρ/dt of seed-mode boundary particles, by wall number.
    wall_drho: Vec<f64>,
    /// The cell grid, the half lists and the full lists the half lists do not cover.
    lists: Lists<D>,
    /// Fluid positions at the last neighbour rebuild (the Verlet skin's reference), m.
    xb: [Vec<f64>; D],
    /// Whether `lists` are valid for the current particle numbering.
    built: bool,
    /// Neighbour rebuilds so far.
    pub(crate) rebuilds: u64,
    /// Scratch for renumbering: the permutation and its cycles.
    perm: Vec<u32>,
    cycles: Cycles,
    /// Per-evaluation neighbour records of the pair loops (fluid then walls), and what only
    /// some plans read ([`Extra`]): the fluid's artificial stress (transport velocity), the
    /// walls' viscous velocity (viscosity); empty unless the plan has the term.
    nbs: Vec<Nb<D>>,
    stress: Vec<[[f64; D]; D]>,
    wall_vn: Vec<[f64; D]>,
    /// The continuity loop's records (fluid then walls), sized at its first use: a scene whose
    /// density rate comes from the fused momentum loop (Verlet with Adami walls) or that sums
    /// its density never fills them (80 B per particle in 3D).
    cbs: Vec<Cb<D>>,
    /// Positions packed per particle for the summation-density loop, m.
    pos: Vec<[f64; D]>,
    /// Fluid particles put back by the seed's reflection so far.
    pub(crate) reflections: u64,
    /// Fluid particles put back inside Adami walls by the wall guard so far.
    pub(crate) guard_reflections: u64,
    /// Simulated time reached, s, and steps taken (a later `run` continues from here).
    pub(crate) time: f64,
    pub(crate) steps: u64,
    /// Residual sampling when driven by the shared runner.
    pub(crate) residual_state: Option<Box<super::run::ResidualState<D>>>,
    /// Steps and last Δt of the Verlet scheme (its previous level's v and ρ are `v0` and
    /// `rho0`, the predictor–corrector's start-of-step copies, which it never uses).
    verlet: verlet::History,
    /// The diffusive rates of the previous level (`Deriv::ad`, `Deriv::drho_d`), by fluid particle.
    ad_prev: Vec<[f64; D]>,
    dd_prev: Vec<f64>,
}

/// The position of particle `i` from per-axis arrays.
#[inline(always)]
pub(crate) fn at<const D: usize>(x: &[Vec<f64>; D], i: usize) -> [f64; D] {
    std::array::from_fn(|k| x[k][i])
}

/// Runs `f(first, chunk)` in parallel over chunks of the particles `0..n` of every axis of `v`
/// at once: `chunk[k][i]` is `v[k][first + i]` (one pass over all axes, as one loop over
/// zipped x and y arrays would make). Splits by `rayon::join`, so it allocates nothing.
fn for_axes_mut<const D: usize, F>(v: &mut [Vec<f64>; D], n: usize, f: F)
where
    F: Fn(usize, [&mut [f64]; D]) + Sync,
{
    any_over_axes_mut(v, n, |first, c| {
        f(first, c);
        false
    });
}

/// [`for_axes_mut`] with `f` answering a question about its chunk: whether any chunk said yes.
fn any_over_axes_mut<const D: usize, F>(v: &mut [Vec<f64>; D], n: usize, f: F) -> bool
where
    F: Fn(usize, [&mut [f64]; D]) -> bool + Sync,
{
    split_axes(v.each_mut().map(|a| &mut a[..n]), 0, &f)
}

fn split_axes<const D: usize, F>(c: [&mut [f64]; D], first: usize, f: &F) -> bool
where
    F: Fn(usize, [&mut [f64]; D]) -> bool + Sync,
{
    let n = c[0].len();
    if n <= PAR_MIN {
        return f(first, c);
    }
    // Halves on a multiple of PAR_MIN, so the chunks do not depend on the thread count.
    let mid = (n / 2).div_ceil(PAR_MIN) * PAR_MIN;
    let mut halves = c.map(|s| {
        let (a, b) = s.split_at_mut(mid);
        (Some(a), Some(b))
    });
    let lo: [&mut [f64]; D] = std::array::from_fn(|k| halves[k].0.take().unwrap_or_default());
    let hi: [&mut [f64]; D] = std::array::from_fn(|k| halves[k].1.take().unwrap_or_default());
    let (a, b) = rayon::join(
        || split_axes(lo, first, f),
        || split_axes(hi, first + mid, f),
    );
    a || b
}

impl<const D: usize> FluidSim<D>
where
    Self: Compiled<D>,
{
    /// Validates the problem, orders particles fluid-first, fixes the plan and evaluates the
    /// initial derivatives.
    pub fn new(problem: FluidProblem<D>) -> Result<Self, FluidError> {
        Self::compiled_new(problem)
    }

    /// Switches to the all-terms loop ([`Plan::all_terms`]) and re-evaluates: the baseline of
    /// the planned path, for benchmarks and tests.
    pub fn use_all_terms(&mut self) {
        self.plan = self.plan.all_terms();
        self.compiled_eval();
    }
}

impl<const D: usize> FluidSim<D> {
    /// Stops keeping the momentum sweep's pairs for the symplectic drift's continuity sweep
    /// (`PairCache`), which then finds its pairs itself: the baseline of the cache, for
    /// benchmarks and the test that the two give the same bits.
    pub fn without_pair_cache(&mut self) {
        self.lists.pairs_off = true;
        self.lists.pairs.valid = false;
    }

    /// Continuity sweeps so far that read the momentum sweep's pairs rather than finding them.
    pub fn pair_cache_reads(&self) -> u64 {
        self.lists.pairs.reads
    }

    /// Bytes of the pair cache's entries for the current half lists (0 while it has never been
    /// filled).
    pub fn pair_cache_bytes(&self) -> usize {
        if self.lists.pairs.reads == 0 && !self.lists.pairs.valid {
            return 0;
        }
        PairCache::<D>::bytes_for(&self.lists.half)
    }

    /// [`FluidSim::new`]'s body (compiled per dimension in [`super::compiled`]).
    pub(super) fn build(problem: FluidProblem<D>) -> Result<Self, FluidError> {
        problem.validate()?;
        let FluidProblem {
            pos,
            vel,
            mass,
            rho,
            kind,
            params,
            periodicity,
            container,
            domain,
        } = problem;
        let n = pos[0].len();
        let mut id: Vec<usize> = (0..n).filter(|&i| kind[i] == ParticleKind::Fluid).collect();
        let nf = id.len();
        id.extend((0..n).filter(|&i| kind[i] != ParticleKind::Fluid));
        let pick = |v: &[f64]| id.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let x = pos.each_ref().map(|a| pick(a));
        let v = vel.each_ref().map(|a| pick(a));
        let (mass, rho) = (pick(&mass), pick(&rho));
        let wall_v: Vec<[f64; D]> = (nf..n).map(|i| at(&v, i)).collect();
        let support = params.kernel.support() * params.h;
        let domain = domain.unwrap_or_else(|| {
            let (mut lo, mut hi) = ([f64::INFINITY; D], [f64::NEG_INFINITY; D]);
            for i in 0..n {
                for k in 0..D {
                    lo[k] = lo[k].min(x[k][i]);
                    hi[k] = hi[k].max(x[k][i]);
                }
            }
            let g = 10.0 * support;
            Aabb {
                min: lo.map(|l| l - g),
                max: hi.map(|h| h + g),
            }
        });
        let mut eos = match params.eos_b {
            Some(b) => TaitEos {
                rho0: params.rho0,
                b,
                gamma: params.gamma,
                background: 0.0,
            },
            None => TaitEos::from_sound_speed(params.rho0, params.c0, params.gamma),
        };
        eos.background = params.background_pressure;
        let plan = Plan::from_params(&params, n > nf, container.is_some());
        let fluid_zeros = || std::array::from_fn(|_| vec![0.0; nf]);
        let mut sim = Self {
            plan,
            eos,
            per: periodicity,
            container,
            domain,
            nf,
            tv: v.each_ref().map(|a| a[..nf].to_vec()),
            p: vec![0.0; n],
            vol: vec![0.0; n],
            deriv: vec![Deriv::default(); nf],
            walls: vec![WallState::default(); n - nf],
            wall_v,
            x0: fluid_zeros(),
            v0: fluid_zeros(),
            rho0: vec![0.0; n],
            wall_drho: vec![0.0; n - nf],
            lists: Lists::default(),
            xb: fluid_zeros(),
            volume0: 0.0,
            built: false,
            rebuilds: 0,
            perm: Vec::with_capacity(n),
            cycles: Cycles::with_capacity(n),
            nbs: vec![Nb::default(); n],
            stress: Vec::new(),
            wall_vn: Vec::new(),
            pos: Vec::with_capacity(n),
            cbs: Vec::new(),
            reflections: 0,
            guard_reflections: 0,
            time: 0.0,
            steps: 0,
            residual_state: None,
            verlet: verlet::History::default(),
            ad_prev: vec![[0.0; D]; nf],
            dd_prev: vec![0.0; nf],
            id,
            x,
            v,
            mass,
            rho,
            params,
        };
        sim.volume0 = (0..nf).map(|a| sim.mass[a] / sim.rho[a]).sum();
        sim.eval();
        Ok(sim)
    }

    /// The scene's kernel dimension.
    const DIM: Dim = Dim::of::<D>();

    pub fn params(&self) -> &FluidParams<D> {
        &self.params
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Whether the pair loops run over half lists ([`FluidParams::half_pairs`] and particles in
    /// cell order at the last rebuild).
    pub fn uses_half_lists(&self) -> bool {
        self.lists.half_ok
    }

    /// Neighbour-list rebuilds so far (with a Verlet skin, fewer than evaluations).
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    pub fn fluid_count(&self) -> usize {
        self.nf
    }

    pub fn boundary_count(&self) -> usize {
        self.x[0].len() - self.nf
    }

    /// Simulated time reached, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Fluid velocities by axis in the scene's current numbering (fluid particles only;
    /// particles are renumbered in cell order as they move, so pair these with
    /// [`FluidSim::fluid_positions`]), m/s.
    pub fn fluid_velocities(&self) -> [&[f64]; D] {
        self.v.each_ref().map(|a| &a[..self.nf])
    }

    /// Fluid positions by axis in the scene's current numbering, m.
    pub fn fluid_positions(&self) -> [&[f64]; D] {
        self.x.each_ref().map(|a| &a[..self.nf])
    }

    /// Number of seed-mode reflections applied so far.
    pub fn reflections(&self) -> u64 {
        self.reflections
    }

    /// Number of particles the wall guard put back inside Adami walls so far
    /// ([`FluidParams::wall_guard`]).
    pub fn wall_guard_reflections(&self) -> u64 {
        self.guard_reflections
    }

    /// The state in the caller's particle order, with fields `vx`, `vy` (and `vz` in 3D; m/s),
    /// `rho` (kg/m³), `p` (Pa). Walls report their prescribed velocity and extrapolated
    /// density/pressure.
    pub fn snapshot(&self, step: u64, time: f64) -> Snapshot {
        const VEL: [&str; 3] = ["vx", "vy", "vz"];
        let n = self.x[0].len();
        let mut pos: [Vec<f64>; D] = std::array::from_fn(|_| vec![0.0; n]);
        let mut vel: [Vec<f64>; D] = std::array::from_fn(|_| vec![0.0; n]);
        let mut kind = vec![ParticleKind::Fluid; n];
        let (mut rho, mut p) = (vec![0.0; n], vec![0.0; n]);
        for (i, &o) in self.id.iter().enumerate() {
            for k in 0..D {
                pos[k][o] = self.x[k][i];
                vel[k][o] = self.v[k][i];
            }
            if i >= self.nf {
                kind[o] = ParticleKind::Boundary;
            }
            rho[o] = self.rho[i];
            p[o] = self.p[i];
        }
        let mut fields: Vec<Field> = vel
            .into_iter()
            .enumerate()
            .map(|(k, v)| Field::new(VEL[k], "m/s", v))
            .collect();
        fields.push(Field::new("rho", "kg/m^3", rho));
        fields.push(Field::new("p", "Pa", p));
        let mut axes = pos.into_iter();
        let (x, y) = (
            axes.next().unwrap_or_default(),
            axes.next().unwrap_or_default(),
        );
        Snapshot {
            step,
            time,
            x,
            y,
            z: axes.next().unwrap_or_default(),
            kind,
            fields,
        }
    }

    /// Neighbour lists reach support + skin, m.
    fn reach<K: Kernel>(&self, k: &K) -> f64 {
        k.radius() + self.params.neighbour_skin * self.params.h
    }

    /// Whether some fluid particle moved more than half the skin since the last rebuild (then a
    /// pair could have come within the support unlisted: each of the two moved ≤ s/2).
    fn needs_rebuild(&self) -> bool {
        let half = 0.5 * self.params.neighbour_skin * self.params.h;
        if !self.built || half <= 0.0 {
            return true;
        }
        let lim = half * half;
        let (x, xb, img) = (&self.x, &self.xb, self.per.min_image());
        (0..self.nf).into_par_iter().with_min_len(1024).any(|a| {
            let d = img.delta_d(std::array::from_fn(|k| x[k][a] - xb[k][a]));
            norm2(&d) > lim
        })
    }

    /// The cell grid's view of the periodic axes.
    fn axes(&self) -> Axes<D> {
        self.per.axes
    }

    /// Rebuilds the neighbour lists, first renumbering particles in cell order when enabled.
    fn rebuild(&mut self, reach: f64) {
        let nf = self.nf;
        let axes = self.axes();
        // Binned once when the particles are already in cell order; again after renumbering
        // (the binning lists particles by their old numbers).
        let mut binned = false;
        if self.params.reorder {
            self.lists
                .grid
                .bin_in(self.x.each_ref().map(|a| a.as_slice()), reach, axes, nf);
            binned = self.lists.grid.is_ordered();
            if !binned {
                self.renumber();
            }
        }
        let pos = self.x.each_ref().map(|a| a.as_slice());
        let half_pairs = self.params.half_pairs;
        if binned {
            self.lists.build_binned(pos, nf, half_pairs);
        } else {
            self.lists.build(pos, reach, axes, nf, half_pairs);
        }
        for k in 0..D {
            self.xb[k].copy_from_slice(&self.x[k][..nf]);
        }
        self.built = true;
        self.rebuilds += 1;
    }

    /// Renumbers fluid particles (and walls, among themselves) in the cell order of the last
    /// binning; every per-particle array follows, `id` keeps the caller's numbering.
    fn renumber(&mut self) {
        let nf = self.nf;
        let order = self.lists.grid.cell_order();
        self.perm.clear();
        self.perm
            .extend(order.iter().filter(|&&i| (i as usize) < nf));
        self.perm
            .extend(order.iter().filter(|&&i| (i as usize) >= nf));
        self.cycles.find(&self.perm, nf);
        let c = &self.cycles;
        // Two halves on two threads (joins: nothing allocated), of similar bytes in a scene
        // of mostly fluid (2D: 112 and 120 bytes a fluid particle); every array follows the
        // same cycles, each as if alone.
        rayon::join(
            || {
                for v in self.x.iter_mut().chain(self.v.iter_mut()).chain([
                    &mut self.mass,
                    &mut self.rho,
                    &mut self.p,
                    &mut self.vol,
                    &mut self.rho0,
                ]) {
                    c.apply(v, Group::All);
                }
                c.apply(&mut self.id, Group::All);
                for v in self.x0.iter_mut().chain(self.v0.iter_mut()) {
                    c.apply(v, Group::Fluid);
                }
            },
            || {
                for v in self.tv.iter_mut() {
                    c.apply(v, Group::Fluid);
                }
                c.apply(&mut self.deriv, Group::Fluid);
                c.apply(&mut self.ad_prev, Group::Fluid);
                c.apply(&mut self.dd_prev, Group::Fluid);
                c.apply(&mut self.walls, Group::Walls);
                c.apply(&mut self.wall_v, Group::Walls);
                c.apply(&mut self.wall_drho, Group::Walls);
            },
        );
    }

    fn eval_with<K: Kernel>(&mut self, k: &K) {
        let n = self.x[0].len();
        let nf = self.nf;
        // The pair cache holds the last evaluation's pairs until this one refills it (or not).
        self.lists.pairs.valid = false;
        if self.needs_rebuild() {
            self.rebuild(self.reach(k));
        }
        let per = self.per;
        let nl = &self.lists.nl;
        let x = &self.x;

        // Density and volume.
        if self.plan.summation_density {
            let mass = &self.mass;
            let rho0 = self.params.rho0;
            self.pos.clear();
            self.pos.extend((0..n).map(|i| at(x, i)));
            let (pos, img) = (&self.pos, per.min_image());
            let (vol_f, rho_f) = (&mut self.vol[..nf], &mut self.rho[..nf]);
            if self.lists.half_ok {
                let half = &self.lists.half;
                const_bools!(summation_half, [K, D], (k, &img, pos, mass, half, vol_f, rho_f); per.is_periodic());
            } else {
                const_bools!(summation, [K, D], (k, &img, pos, mass, nl, vol_f, rho_f); per.is_periodic());
            }
            // Walls keep their lattice volume m/ρ₀ (as PySPH's TVF scheme does): outer wall
            // layers lack neighbours, so 1/ΣW would overstate them.
            for a in nf..n {
                self.vol[a] = mass[a] / rho0;
            }
        } else {
            for a in 0..nf {
                self.vol[a] = self.mass[a] / self.rho[a];
            }
        }
        let eos = self.eos;
        {
            let (pf, rf) = (&mut self.p[..nf], &self.rho[..nf]);
            pf.par_iter_mut()
                .zip(rf.par_iter())
                .with_min_len(PAR_MIN)
                .for_each(|(p, &r)| *p = eos.pressure(r));
        }

        // Walls.
        if nf < n {
            if self.plan.adami_walls {
                let inp = WallInputs {
                    n_fluid: nf,
                    pos: x.each_ref().map(|a| a.as_slice()),
                    vel: self.v.each_ref().map(|a| a.as_slice()),
                    rho: &self.rho,
                    p: &self.p,
                    wall_v: &self.wall_v,
                    gravity: self.params.gravity,
                    periodicity: &per,
                    neighbours: nl,
                    eos: &eos,
                    nonnegative: self.params.wall_pressure_floor,
                };
                adami2012_wall::extrapolate(k, &inp, &mut self.walls);
                for (iw, w) in self.walls.iter().enumerate() {
                    self.p[nf + iw] = w.p;
                    self.rho[nf + iw] = w.rho;
                }
            } else {
                for (iw, w) in self.walls.iter_mut().enumerate() {
                    let i = nf + iw;
                    w.rho = self.rho[i];
                    w.p = eos.pressure(self.rho[i]);
                    w.v_noslip = self.wall_v[iw];
                    self.p[i] = w.p;
                }
            }
            if !self.plan.summation_density {
                for i in nf..n {
                    self.vol[i] = self.mass[i] / self.rho[i];
                }
            }
        }

        // Neighbour records, then the fused momentum loop specialised on the plan.
        let prm = &self.params;
        let plan = self.plan;
        let (v, tv) = (&self.v, &self.tv);
        let (mass, rho, p, vol, walls) = (&self.mass, &self.rho, &self.p, &self.vol, &self.walls);
        let wall_v = &self.wall_v;
        self.nbs
            .par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN)
            .for_each(|(i, r)| {
                *r = Nb {
                    x: at(x, i),
                    v: if i < nf { at(v, i) } else { wall_v[i - nf] },
                    rho: rho[i],
                    p: p[i],
                    vol: vol[i],
                    mass: mass[i],
                    inv_mass: 1.0 / mass[i],
                    p_rho2: p[i] / (rho[i] * rho[i]),
                };
            });
        if plan.transport_velocity {
            self.stress.resize(nf, [[0.0; D]; D]);
            self.stress
                .par_iter_mut()
                .enumerate()
                .with_min_len(PAR_MIN)
                .for_each(|(i, s)| {
                    *s = tvf::stress(rho[i], at(v, i), at(tv, i));
                });
        }
        if plan.viscosity {
            self.wall_vn.clear();
            self.wall_vn.extend(walls.iter().map(|w| w.v_noslip));
        }
        let consts = MomentumConsts {
            nu: prm.nu,
            pb: prm.transport_velocity.unwrap_or(0.0),
            alpha_c0_h: prm.artificial_viscosity * prm.c0 * prm.h,
            w_dx: k.w(prm.dx),
            g_body: if plan.gravity { prm.gravity } else { [0.0; D] },
            density: self.continuity_consts(k),
            delta: plan.delta_sph,
            delta_gravity: plan.delta_sph && plan.gravity,
        };
        let symmetric = prm.pressure_form == PressureForm::Symmetric;
        // The Verlet scheme wants dρ/dt of this state too, from the same traversal (half lists
        // or gather); seed walls then take theirs from the continuity loop.
        let rates_here = plan.verlet_density;
        let seed_walls_rate = rates_here && !plan.adami_walls && nf < n;
        let (nbs, deriv, half) = (&self.nbs, &mut self.deriv, &self.lists.half);
        let extra = Extra {
            stress: &self.stress,
            wall_vn: &self.wall_vn,
            n_fluid: nf,
        };
        // The loop (half lists or gather) with the plan's terms as const generics; the fused
        // loops (Verlet) have no transport-velocity flag.
        macro_rules! planned {
            ($f:ident, $lists:expr $(, $flag:expr)*) => {
                const_bools!(
                    $f,
                    [K, D],
                    (k, &consts, nbs, &extra, $lists, deriv);
                    plan.viscosity,
                    plan.artificial_viscosity,
                    $($flag,)*
                    plan.shifting,
                    symmetric,
                    per.is_periodic()
                )
            };
        }
        let tvf = plan.transport_velocity;
        match (rates_here, self.lists.half_ok) {
            (true, true) => planned!(momentum_half_fused, half),
            (true, false) => planned!(momentum_fused, nl),
            (false, true) => {
                // The next drift's continuity sweep reads this sweep's pairs (`PairCache`):
                // kick–drift–kick only, in a scene whose cache stays small.
                let pairs = &mut self.lists.pairs;
                let fill = !plan.summation_density
                    && !self.lists.pairs_off
                    && prm.integrator == Integrator::Symplectic
                    && PairCache::<D>::bytes_for(half) <= PairCache::<D>::MAX_BYTES;
                let cache = if fill { Some(pairs) } else { None };
                const_bools!(
                    momentum_half,
                    [K, D],
                    (k, &consts, nbs, &extra, half, deriv, cache);
                    plan.viscosity,
                    plan.artificial_viscosity,
                    tvf,
                    plan.shifting,
                    symmetric,
                    per.is_periodic()
                )
            }
            (false, false) => planned!(momentum, nl, tvf),
        }
        if seed_walls_rate {
            // Seed walls need their own continuity rate (the loop recomputes the fluid's too).
            self.density_rate_with(k);
        }
    }

    /// The continuity loop's constants for this scene.
    fn continuity_consts<K: Kernel>(&self, k: &K) -> ContinuityConsts<D> {
        let prm = &self.params;
        ContinuityConsts {
            img: self.per.min_image(),
            rad2: k.radius2(),
            eps2: EPS2_OVER_H2 * prm.h * prm.h,
            delta_hc: prm.delta_sph * prm.h * prm.c0,
            gravity: prm.gravity,
            hydro: Hydrostatic::new(self.eos.rho0, self.eos.b, self.eos.gamma),
        }
    }

    /// The closed-container volume constraint ([`FluidParams::closed_volume`]): a fluid that
    /// fills a rigid box has mean density M/V whatever its flow, but the continuity density
    /// (dρ_a/dt = Σ_b m_b v_ab·∇_a W_ab, which does not conserve Σ_b m_b/ρ_b) drifts from it —
    /// measured on the 20² cavity: mean ρ/ρ₀ 1.072 after 23 s, with no restoring force (a
    /// uniform pressure offset pushes nothing). Rescales every fluid density by V/V₀ (V = Σ m/ρ
    /// now, V₀ at the start), which restores V₀ exactly and leaves density differences, and so
    /// the pressure field's shape, untouched.
    fn hold_volume(&mut self) {
        let nf = self.nf;
        let (mass, rho) = (&self.mass[..nf], &self.rho[..nf]);
        let v: f64 = mass
            .par_iter()
            .zip(rho.par_iter())
            .with_min_len(PAR_MIN)
            .map(|(m, r)| m / r)
            .sum();
        let f = v / self.volume0;
        if f.is_finite() && f > 0.0 {
            self.rho[..nf]
                .par_iter_mut()
                .with_min_len(PAR_MIN)
                .for_each(|r| *r *= f);
        }
    }

    /// dρ/dt of every fluid particle (continuity + δ-SPH) and of seed-mode boundary particles at
    /// the current positions and velocities, on the neighbour list of the last evaluation.
    ///
    /// Kept out of the momentum loop on purpose: the symplectic scheme advances ρ with the
    /// half-step velocity in the drift (ρ is a position-like variable). Kicking ρ with the
    /// end-of-step rate instead makes kick–drift–kick unconditionally unstable for acoustics
    /// (amplification (1 + ωΔt/2)² per step), see `acoustic_wave_at_rest_does_not_grow`.
    fn density_rate(&mut self) {
        let (kind, h) = (self.params.kernel, self.params.h);
        with_kernel!(kind, h, Self::DIM, |k| self.density_rate_with(&k));
    }

    fn density_rate_with<K: Kernel>(&mut self, k: &K) {
        let n = self.x[0].len();
        let nf = self.nf;
        let per = self.per;
        let nl = &self.lists.nl;
        // Fluid particles move with their advection velocity ṽ (= v without transport velocity).
        let (x, tv) = (&self.x, &self.tv);
        let (mass, rho, vol) = (&self.mass, &self.rho, &self.vol);
        // Sized at the first call, then only overwritten.
        self.cbs.resize(n, Cb::default());
        self.cbs
            .par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN)
            .for_each(|(i, r)| {
                let fluid = i < nf;
                *r = Cb {
                    x: at(x, i),
                    u: if fluid { at(tv, i) } else { [0.0; D] },
                    rho: rho[i],
                    vol: vol[i],
                    mass: mass[i],
                    fluid: if fluid { 1.0 } else { 0.0 },
                };
            });
        let consts = self.continuity_consts(k);
        let (cbs, deriv, half) = (&self.cbs, &mut self.deriv, &self.lists.half);
        let (delta, grav) = (
            self.plan.delta_sph,
            self.plan.gravity && self.plan.delta_sph,
        );
        let pairs = &mut self.lists.pairs;
        if self.lists.half_ok && pairs.valid {
            // The last momentum sweep's pairs, on this same state but for the velocities.
            pairs.valid = false;
            pairs.reads += 1;
            const_bools!(continuity_half_cached, [D], (cbs, half, pairs, deriv); delta);
        } else if self.lists.half_ok {
            const_bools!(continuity_half, [K, D], (k, &consts, cbs, half, deriv); delta, grav, per.is_periodic());
        } else {
            const_bools!(continuity, [K, D], (k, &consts, cbs, nl, deriv); delta, grav, per.is_periodic());
        }
        // Seed walls: boundary densities follow the continuity equation from fluid neighbours.
        if !self.plan.adami_walls && nf < n {
            let img = per.min_image();
            self.wall_drho
                .par_iter_mut()
                .enumerate()
                .for_each(|(iw, r)| {
                    let w = nf + iw;
                    let mut s = 0.0;
                    for &bb in nl.of(w) {
                        let b = bb as usize;
                        if b >= nf {
                            continue;
                        }
                        let g = k.grad_d(img.delta_d(std::array::from_fn(|i| x[i][w] - x[i][b])));
                        s -= mass[b] * dot(&at(tv, b), &g);
                    }
                    *r = s;
                });
        }
    }

    /// ρ += Δt·dρ/dt for fluid and seed-mode boundary particles (boundary particles never drop
    /// below ρ₀: no wall suction).
    fn advance_density(&mut self, dt: f64, from_saved: bool) {
        let nf = self.nf;
        let (rho0, deriv) = (&self.rho0, &self.deriv);
        self.rho[..nf]
            .par_iter_mut()
            .with_min_len(PAR_MIN)
            .enumerate()
            .for_each(|(a, r)| {
                let base = if from_saved { rho0[a] } else { *r };
                *r = base + dt * deriv[a].drho;
            });
        if !self.plan.adami_walls {
            for i in nf..self.x[0].len() {
                let base = if from_saved {
                    self.rho0[i]
                } else {
                    self.rho[i]
                };
                self.rho[i] = (base + dt * self.wall_drho[i - nf]).max(self.params.rho0);
            }
        }
        if self.plan.closed_volume {
            self.hold_volume();
        }
    }

    /// The particle shift of a step of `dt` (Lind et al. 2012): δr = −A·h·U·Δt ∇C with U the
    /// largest fluid speed, capped at 0.1 h; walls bound it (within `shifting_wall_reach`·h
    /// of a container wall the component towards it is dropped; open and periodic sides lie
    /// at infinity). Zero when the plan has no shifting.
    fn shift_rule(&self, dt: f64) -> ShiftRule<D> {
        let nf = self.nf;
        let d_coef = if self.plan.shifting {
            let v = &self.v;
            let umax = (0..nf)
                .into_par_iter()
                .with_min_len(PAR_MIN)
                .map(|a| norm2(&at(v, a)))
                .reduce(|| 0.0, f64::max)
                .sqrt();
            self.params.shifting * self.params.h * umax * dt
        } else {
            0.0
        };
        let near = self.params.shifting_wall_reach * self.params.h;
        ShiftRule {
            on: self.plan.shifting,
            d_coef,
            cap: shifting::MAX_FRACTION_OF_H * self.params.h,
            near,
            walls: self.container.filter(|_| near > 0.0),
        }
    }

    /// Mirrors every fluid particle outside the container back inside (the seed's reflection
    /// with its restitution, or the wall guard's elastic one); returns how many it moved.
    fn reflect_all(&mut self, restitution: f64) -> u64 {
        let Some(c) = self.container else {
            return 0;
        };
        let mut moved = 0;
        for a in 0..self.nf {
            let mut pos = at(&self.x, a);
            if c.contains_point(&pos) {
                continue;
            }
            let mut vel = at(&self.v, a);
            if seed_reflect::reflect(&c, restitution, &mut pos, &mut vel) {
                for k in 0..D {
                    self.x[k][a] = pos[k];
                    self.v[k][a] = vel[k];
                }
                moved += 1;
            }
        }
        moved
    }

    /// The box the plan's reflections keep the fluid in (the container, when the seed's
    /// reflection or the wall guard is on), for [`move_fluid`] to test each moved particle
    /// against in its pass.
    fn guard_box(&self) -> Option<Aabb<D>> {
        self.container
            .filter(|_| self.plan.reflect || self.plan.wall_guard)
    }

    /// The reflections of the plan after a position update (all fluid particles tested; after
    /// [`move_fluid`] only when it found one outside [`FluidSim::guard_box`], which is when
    /// this would move one).
    fn keep_inside(&mut self) {
        if self.plan.reflect {
            if let WallMode::Seed { restitution } = self.params.wall {
                self.reflections += self.reflect_all(restitution);
            }
        } else if self.plan.wall_guard {
            self.guard_reflections += self.reflect_all(1.0);
        }
    }
}

impl FluidSim<2> {
    /// Fluid velocities (x, y) of a 2D scene ([`FluidSim::fluid_velocities`]), m/s.
    pub fn fluid_velocity(&self) -> (&[f64], &[f64]) {
        let [u, v] = self.fluid_velocities();
        (u, v)
    }

    /// Fluid positions (x, y) of a 2D scene ([`FluidSim::fluid_positions`]), m.
    pub fn fluid_position(&self) -> (&[f64], &[f64]) {
        let [x, y] = self.fluid_positions();
        (x, y)
    }
}

impl<const D: usize> System for FluidSim<D> {
    fn eval(&mut self) {
        let (kind, h) = (self.params.kernel, self.params.h);
        with_kernel!(kind, h, Self::DIM, |k| self.eval_with(&k));
    }

    fn kick(&mut self, dt: f64) {
        let nf = self.nf;
        let deriv = &self.deriv;
        for_axes_mut(&mut self.v, nf, |first, c| {
            for (i, d) in deriv[first..first + c[0].len()].iter().enumerate() {
                for k in 0..D {
                    c[k][i] += dt * d.a[k];
                }
            }
        });
    }

    fn drift(&mut self, dt: f64) {
        let nf = self.nf;
        let tv_on = self.plan.transport_velocity;
        {
            let (v, deriv) = (&self.v, &self.deriv);
            for_axes_mut(&mut self.tv, nf, |first, c| {
                for i in 0..c[0].len() {
                    let a = first + i;
                    for k in 0..D {
                        c[k][i] = v[k][a];
                        if tv_on {
                            // ṽ = v + Δt_step/2 · a_b; with KDK the drift spans the whole step.
                            c[k][i] += 0.5 * dt * deriv[a].ab[k];
                        }
                    }
                }
            });
        }
        if !self.plan.summation_density {
            // Density follows the particles' actual (advection) motion.
            self.density_rate();
            self.advance_density(dt, false);
        }
        let shift = self.shift_rule(dt);
        let (tv, guard) = (&self.tv, self.guard_box());
        let out = move_fluid(
            &mut self.x,
            nf,
            &self.deriv,
            self.per,
            &shift,
            guard,
            |a, _| std::array::from_fn(|k| dt * tv[k][a]),
        );
        if out {
            self.keep_inside();
        }
    }

    fn leap(&mut self, dt: f64) {
        let nf = self.nf;
        let back = self.verlet.next(dt);
        // Positions first, from v^n and a^n: x += Δt v + ½Δt² a (+ the shift).
        let shift = self.shift_rule(dt);
        let (v, half_dt2, guard) = (&self.v, 0.5 * dt * dt, self.guard_box());
        let out = move_fluid(
            &mut self.x,
            nf,
            &self.deriv,
            self.per,
            &shift,
            guard,
            |a, d| std::array::from_fn(|k| dt * v[k][a] + half_dt2 * d.a[k]),
        );
        // Then v and ρ: from level n − 1 over the span, or an Euler step from level n; the
        // level-n values become the next step's n − 1. A leap takes the diffusive rates
        // (viscosity, artificial viscosity, δ-SPH) of level n − 1, not n: leaping over them
        // at level n is Richardson's scheme, unstable for any Δt; lagged, the leap is an Euler
        // step of 2Δt for them, stable while the diffusion number stays below one (Durran
        // 2010, *Numerical Methods for Fluid Dynamics*, §3.3.2).
        let span = back.unwrap_or(dt);
        let (deriv, ad_prev, dd_prev) = (&self.deriv, &self.ad_prev, &self.dd_prev);
        let leaps = back.is_some();
        let level = |now: &mut [f64], prev: &mut [f64], rate: &(dyn Fn(usize) -> f64 + Sync)| {
            now.par_iter_mut()
                .zip(prev.par_iter_mut())
                .with_min_len(PAR_MIN)
                .enumerate()
                .for_each(|(a, (v, vp))| {
                    let base = if leaps { *vp } else { *v };
                    *vp = *v;
                    *v = base + span * rate(a);
                });
        };
        let lagged = |now: f64, diff_now: f64, diff_prev: f64| {
            if leaps {
                now - diff_now + diff_prev
            } else {
                now
            }
        };
        for (k, (v, v0)) in self.v.iter_mut().zip(self.v0.iter_mut()).enumerate() {
            level(&mut v[..nf], v0, &|a| {
                let d = &deriv[a];
                lagged(d.a[k], d.ad[k], ad_prev[a][k])
            });
        }
        if !self.plan.summation_density {
            level(&mut self.rho[..nf], &mut self.rho0[..nf], &|a| {
                let d = &deriv[a];
                lagged(d.drho, d.drho_d, dd_prev[a])
            });
            // Seed walls: Euler steps of their own continuity rate (never below ρ₀).
            if !self.plan.adami_walls {
                let rho0 = self.params.rho0;
                for i in nf..self.x[0].len() {
                    self.rho[i] = (self.rho[i] + dt * self.wall_drho[i - nf]).max(rho0);
                }
            }
            if self.plan.closed_volume {
                self.hold_volume();
            }
        }
        for (a, d) in self.deriv.iter().enumerate() {
            self.ad_prev[a] = d.ad;
            self.dd_prev[a] = d.drho_d;
        }
        // Continuity advects with v (no transport velocity with this scheme).
        for k in 0..D {
            self.tv[k].copy_from_slice(&self.v[k][..nf]);
        }
        // The positions have not changed since `move_fluid` found whether one left the box.
        if out {
            self.keep_inside();
        }
    }

    fn save(&mut self) {
        let nf = self.nf;
        for k in 0..D {
            self.x0[k].copy_from_slice(&self.x[k][..nf]);
            self.v0[k].copy_from_slice(&self.v[k][..nf]);
        }
        if !self.plan.summation_density {
            self.rho0.copy_from_slice(&self.rho);
        }
    }

    fn midpoint(&mut self, dt: f64) {
        let nf = self.nf;
        // The midpoint velocity advects (no transport velocity with this scheme).
        for k in 0..D {
            self.tv[k].copy_from_slice(&self.v[k][..nf]);
        }
        if !self.plan.summation_density {
            self.density_rate();
            self.advance_density(dt, true);
        }
        for a in 0..nf {
            let moved = self
                .per
                .wrap(std::array::from_fn(|k| self.x0[k][a] + dt * self.tv[k][a]));
            let d = self.deriv[a];
            for k in 0..D {
                self.x[k][a] = moved[k];
                self.v[k][a] = self.v0[k][a] + dt * d.a[k];
            }
        }
        self.keep_inside();
    }
}

/// Moves every fluid particle `0..nf` by `step(a, deriv[a])` plus its shift, wrapped on
/// periodic axes; returns whether some particle ends outside `guard` (tested in the same pass:
/// [`FluidSim::keep_inside`] then has one to reflect).
fn move_fluid<const D: usize>(
    x: &mut [Vec<f64>; D],
    nf: usize,
    deriv: &[Deriv<D>],
    per: Periodic<D>,
    shift: &ShiftRule<D>,
    guard: Option<Aabb<D>>,
    step: impl Fn(usize, &Deriv<D>) -> [f64; D] + Sync + Send,
) -> bool {
    any_over_axes_mut(x, nf, |first, c| {
        let mut out = false;
        for i in 0..c[0].len() {
            let a = first + i;
            let d = &deriv[a];
            let here: [f64; D] = std::array::from_fn(|k| c[k][i]);
            let sh = shift.at(d.gc, &here);
            let s = step(a, d);
            let moved = per.wrap(std::array::from_fn(|k| here[k] + s[k] + sh[k]));
            for k in 0..D {
                c[k][i] = moved[k];
            }
            if let Some(g) = &guard {
                out |= !g.contains_point(&moved);
            }
        }
        out
    })
}

/// One step's particle shift ([`FluidSim::shift_rule`]).
#[derive(Debug, Clone, Copy)]
struct ShiftRule<const D: usize> {
    on: bool,
    /// A·h·U·Δt, m².
    d_coef: f64,
    /// Largest shift, m.
    cap: f64,
    /// Distance from a wall within which a shift towards it is dropped, m.
    near: f64,
    walls: Option<Aabb<D>>,
}

impl<const D: usize> ShiftRule<D> {
    /// The shift (m) of a particle at `x` with concentration gradient `gc` (1/m).
    #[inline]
    fn at(&self, gc: [f64; D], x: &[f64; D]) -> [f64; D] {
        if !self.on {
            return [0.0; D];
        }
        let mut s = gc.map(|g| -self.d_coef * g);
        let m = norm2(&s).sqrt();
        if m > self.cap {
            s = s.map(|si| si * self.cap / m);
        }
        if let Some(c) = &self.walls {
            for k in 0..D {
                s[k] = shifting::bound_by_walls(s[k], x[k], c.min[k], c.max[k], self.near);
            }
        }
        s
    }
}

/// Which particles an array holds, for [`Cycles::apply`]: every particle, the fluid
/// (`0..nf`), or the walls (`nf..`, stored from index 0).
#[derive(Clone, Copy)]
enum Group {
    All,
    Fluid,
    Walls,
}

/// The cycles of a renumbering that keeps the fluid `0..nf` and the walls among themselves:
/// found once ([`Cycles::find`]), applied to every per-particle array ([`Cycles::apply`])
/// without marks, each array independent of the others.
#[derive(Debug, Default)]
struct Cycles {
    /// The positions of each cycle of two or more, in order: j₀, j₁ = perm[j₀], …; the fluid's
    /// cycles first.
    seq: Vec<u32>,
    /// Where each cycle ends in `seq`.
    ends: Vec<u32>,
    /// Cycles of the fluid (the first ones).
    fluid_cycles: usize,
    nf: usize,
    n: usize,
    /// Cycle marks while finding them.
    done: Vec<bool>,
}

impl Cycles {
    fn with_capacity(n: usize) -> Self {
        Self {
            seq: Vec::with_capacity(n),
            ends: Vec::with_capacity(n),
            done: Vec::with_capacity(n),
            ..Self::default()
        }
    }

    /// The cycles of `perm` (new position i takes old particle `perm[i]`), which maps `0..nf`
    /// onto itself; fixed points are left out (nothing moves).
    fn find(&mut self, perm: &[u32], nf: usize) {
        self.seq.clear();
        self.ends.clear();
        self.done.clear();
        self.done.resize(perm.len(), false);
        (self.nf, self.n) = (nf, perm.len());
        self.fluid_cycles = 0;
        for start in 0..perm.len() {
            if start == nf {
                self.fluid_cycles = self.ends.len();
            }
            if self.done[start] || perm[start] as usize == start {
                continue;
            }
            let mut j = start;
            while !self.done[j] {
                debug_assert_eq!(j < nf, start < nf, "fluid and walls renumbered apart");
                self.done[j] = true;
                self.seq.push(j as u32);
                j = perm[j] as usize;
            }
            debug_assert_eq!(j, start, "a permutation's cycle closes where it began");
            self.ends.push(self.seq.len() as u32);
        }
        if perm.len() <= nf {
            self.fluid_cycles = self.ends.len();
        }
    }

    /// Renumbers `v`, an array of `group`: new position j takes the element at old position
    /// perm[j], by moving each element once along its cycle.
    fn apply<T: Copy>(&self, v: &mut [T], group: Group) {
        let (cycles, offset, len) = match group {
            Group::All => (0..self.ends.len(), 0, self.n),
            Group::Fluid => (0..self.fluid_cycles, 0, self.nf),
            Group::Walls => (
                self.fluid_cycles..self.ends.len(),
                self.nf,
                self.n - self.nf,
            ),
        };
        debug_assert_eq!(v.len(), len, "an array of every particle of its group");
        // Where the first cycle applied starts in `seq`: where the one before it ends.
        let mut s = match cycles.start {
            0 => 0,
            c => self.ends[c - 1] as usize,
        };
        for c in cycles {
            let e = self.ends[c] as usize;
            let cyc = &self.seq[s..e];
            let first = v[cyc[0] as usize - offset];
            for w in cyc.windows(2) {
                v[w[0] as usize - offset] = v[w[1] as usize - offset];
            }
            v[cyc[cyc.len() - 1] as usize - offset] = first;
            s = e;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{move_fluid, Aabb, Cycles, Deriv, Group, ShiftRule, PAR_MIN};
    use crate::sph::neighbours::Periodic;
    use crate::sph::test_rng::Lcg;

    /// `move_fluid` moves each particle by its step and answers whether one ends outside the
    /// guard box exactly as a test of every final position does (what `keep_inside` then
    /// reflects); in one chunk and in the two halves of a scene above `PAR_MIN`, with about
    /// one particle in 400 stepping out, none, or the guard absent.
    #[test]
    fn the_move_finds_a_particle_outside_the_guard_as_a_scan_does() {
        let guard = Aabb {
            min: [0.0, 0.0],
            max: [1.0, 1.0],
        };
        let off = ShiftRule {
            on: false,
            d_coef: 0.0,
            cap: 0.0,
            near: 0.0,
            walls: None,
        };
        let mut rng = Lcg::new(7);
        for (case, n) in [100, 2 * PAR_MIN + 37, PAR_MIN + 1].into_iter().enumerate() {
            for far in [0.0, 0.0025, 0.5] {
                let x0: [Vec<f64>; 2] =
                    std::array::from_fn(|_| (0..n).map(|_| 0.5 + 0.9 * rng.centred()).collect());
                // Steps of ±0.04 (a particle 0.05 from a side stays in) and, for a fraction
                // `far` of the particles, a push of 0.6 in x (outside from x > 0.4).
                let step: Vec<[f64; 2]> = (0..n)
                    .map(|_| {
                        let push = if rng.centred() + 0.5 < far { 0.6 } else { 0.0 };
                        [0.08 * rng.centred() + push, 0.08 * rng.centred()]
                    })
                    .collect();
                let deriv = vec![Deriv::<2>::default(); n];
                for g in [Some(guard), None] {
                    let mut x = x0.clone();
                    let out =
                        move_fluid(&mut x, n, &deriv, Periodic::default(), &off, g, |a, _| {
                            step[a]
                        });
                    let moved = (0..n).map(|a| [x0[0][a] + step[a][0], x0[1][a] + step[a][1]]);
                    let scan = g.is_some_and(|b| moved.clone().any(|p| !b.contains_point(&p)));
                    assert_eq!(
                        out, scan,
                        "scene {case}, n {n}, fraction {far}, guard {g:?}"
                    );
                    for (a, p) in moved.enumerate() {
                        assert_eq!([x[0][a], x[1][a]], p, "particle {a} moved by its step");
                    }
                    if far == 0.5 && g.is_some() {
                        assert!(out, "half the particles pushed: some leave");
                    }
                }
            }
        }
    }

    /// A permutation of `0..n` keeping `0..nf` among themselves: each group shuffled
    /// (Fisher–Yates) with the tests' generator.
    fn grouped_perm(n: usize, nf: usize, seed: u64) -> Vec<u32> {
        let mut rng = Lcg::new(seed);
        let mut p: Vec<u32> = (0..n as u32).collect();
        for (lo, hi) in [(0, nf), (nf, n)] {
            for i in (lo + 1..hi).rev() {
                let j = lo + rng.below(i - lo + 1);
                p.swap(i, j);
            }
        }
        p
    }

    /// Applying the cycles in place equals the renumbering done out of place, new[j] =
    /// old[perm[j]], for every particle, the fluid and the walls (exact: elements are moved,
    /// not computed); including scenes without walls, without fluid, and the identity.
    #[test]
    fn cycles_renumber_as_the_permutation_says() {
        let mut c = Cycles::default();
        for (n, nf, seed) in [(1, 1, 1), (7, 7, 2), (7, 0, 3), (50, 30, 4), (961, 625, 5)] {
            for perm in [grouped_perm(n, nf, seed), (0..n as u32).collect()] {
                c.find(&perm, nf);
                let all: Vec<u64> = (0..n as u64).map(|i| 1000 + i).collect();
                let mut v = all.clone();
                c.apply(&mut v, Group::All);
                let want: Vec<u64> = perm.iter().map(|&k| all[k as usize]).collect();
                assert_eq!(v, want, "every particle, n = {n}, nf = {nf}");
                let mut f = all[..nf].to_vec();
                c.apply(&mut f, Group::Fluid);
                assert_eq!(f, want[..nf], "fluid, n = {n}, nf = {nf}");
                let mut w = all[nf..].to_vec();
                c.apply(&mut w, Group::Walls);
                assert_eq!(w, want[nf..], "walls, n = {n}, nf = {nf}");
            }
        }
    }
}
