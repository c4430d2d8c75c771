//! The scene's state (structure of arrays, fluid first then walls) and one derivative
//! evaluation: neighbour search, density, equation of state, wall extrapolation and the fused
//! momentum/continuity gather loop.

use super::pairs::{
    continuity, continuity_half, momentum, momentum_fused, momentum_half, momentum_half_fused,
    summation, summation_half, Cb, ContinuityConsts, MomentumConsts, Nb, EPS2_OVER_H2,
};
use super::{FluidError, FluidParams, FluidProblem, Plan, PressureForm, WallMode};
use crate::const_bools;
use crate::sph::boundary::adami2012_wall::{self, WallInputs, WallState};
use crate::sph::boundary::seed_reflect::{self, Aabb};
use crate::sph::half_list::HalfList;
use crate::sph::integrate::{verlet, System};
use crate::sph::kernel::Kernel;
use crate::sph::neighbours::{CellGrid, NeighbourList, Periodicity};
use crate::sph::physics::{
    adami2013_transport_velocity as tvf, delta_sph::Hydrostatic, lind2012_shifting as shifting,
    tait_eos::TaitEos,
};
use crate::sph::snapshot::{Field, ParticleKind, Snapshot};
use crate::with_kernel;
use rayon::prelude::*;

mod state;
pub use state::FluidState;

/// Smallest share of an elementwise pass a rayon task takes (below it, splitting costs more
/// than it saves).
const PAR_MIN: usize = 2048;

/// Time derivatives of one fluid particle.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Deriv {
    /// Acceleration, m/s².
    pub a: [f64; 2],
    /// Background-pressure (transport-velocity) acceleration, m/s².
    pub ab: [f64; 2],
    /// dρ/dt, kg/(m³·s).
    pub drho: f64,
    /// Shifting concentration gradient ∇C (Lind et al. 2012), 1/m.
    pub gc: [f64; 2],
    /// The diffusive parts of `a` (viscosity, artificial viscosity; m/s²) and of `drho`
    /// (δ-SPH; kg/(m³·s)), set by the fused loops of the Verlet scheme, which lags them.
    pub ad: [f64; 2],
    pub drho_d: f64,
}

/// A running fluid scene.
pub struct FluidSim {
    pub(crate) params: FluidParams,
    pub(crate) plan: Plan,
    pub(crate) eos: TaitEos,
    pub(crate) per: Periodicity,
    pub(crate) container: Option<Aabb>,
    pub(crate) domain: Aabb,
    /// Number of fluid particles (indices `0..nf`); walls are `nf..n`.
    pub(crate) nf: usize,
    /// Caller's index of each particle.
    pub(crate) id: Vec<usize>,
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    /// Velocity; for walls the prescribed one, m/s.
    pub(crate) vx: Vec<f64>,
    pub(crate) vy: Vec<f64>,
    /// Advection velocity ṽ of fluid particles (= v without transport velocity), m/s.
    pub(crate) tx: Vec<f64>,
    pub(crate) ty: Vec<f64>,
    pub(crate) mass: Vec<f64>,
    pub(crate) rho: Vec<f64>,
    /// Fluid volume Σ m/ρ at the start, m² per unit depth ([`FluidParams::closed_volume`]).
    volume0: f64,
    pub(crate) p: Vec<f64>,
    /// Particle volume V, m².
    pub(crate) vol: Vec<f64>,
    pub(crate) deriv: Vec<Deriv>,
    pub(crate) walls: Vec<WallState>,
    /// Prescribed velocities of walls, by wall number.
    pub(crate) wall_v: Vec<[f64; 2]>,
    // start-of-step copies for the predictor–corrector
    x0: Vec<f64>,
    y0: Vec<f64>,
    vx0: Vec<f64>,
    vy0: Vec<f64>,
    rho0: Vec<f64>,
    /// dρ/dt of seed-mode boundary particles, by wall number.
    wall_drho: Vec<f64>,
    grid: CellGrid,
    pub(crate) nl: NeighbourList,
    /// Half lists of the fluid particles for the pair-once loops, valid when `half_ok`.
    half: HalfList,
    half_ok: bool,
    /// Fluid positions at the last neighbour rebuild (the Verlet skin's reference), m.
    xb: Vec<f64>,
    yb: Vec<f64>,
    /// Whether `nl` is valid for the current particle numbering.
    built: bool,
    /// Neighbour rebuilds so far.
    pub(crate) rebuilds: u64,
    /// Scratch for renumbering: the permutation and the cycle marks.
    perm: Vec<u32>,
    done: Vec<bool>,
    /// Per-evaluation neighbour records of the pair loops (fluid then walls).
    nbs: Vec<Nb>,
    cbs: Vec<Cb>,
    /// Positions packed as pairs for the summation-density loop, m.
    pos: Vec<[f64; 2]>,
    /// Fluid particles put back by the seed's reflection so far.
    pub(crate) reflections: u64,
    /// Fluid particles put back inside Adami walls by the wall guard so far.
    pub(crate) guard_reflections: u64,
    /// Simulated time reached, s, and steps taken (a later `run` continues from here).
    pub(crate) time: f64,
    pub(crate) steps: u64,
    /// Residual sampling when driven by the shared runner.
    pub(crate) residual_state: Option<Box<super::run::ResidualState>>,
    /// Steps and last Δt of the Verlet scheme (its previous level's v and ρ are `vx0`, `vy0`,
    /// `rho0`, the predictor–corrector's start-of-step copies, which it never uses).
    verlet: verlet::History,
    /// The diffusive rates of the previous level (`Deriv::ad`, `Deriv::drho_d`), by fluid particle.
    ad_prev: Vec<[f64; 2]>,
    dd_prev: Vec<f64>,
}

impl FluidSim {
    /// Validates the problem, orders particles fluid-first, fixes the plan and evaluates the
    /// initial derivatives.
    pub fn new(problem: FluidProblem) -> Result<Self, FluidError> {
        problem.validate()?;
        let FluidProblem {
            x,
            y,
            vx,
            vy,
            mass,
            rho,
            kind,
            params,
            periodicity,
            container,
            domain,
        } = problem;
        let mut id: Vec<usize> = (0..x.len())
            .filter(|&i| kind[i] == ParticleKind::Fluid)
            .collect();
        let nf = id.len();
        id.extend((0..x.len()).filter(|&i| kind[i] != ParticleKind::Fluid));
        let pick = |v: &[f64]| id.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let (x, y, vx, vy, mass, rho) = (
            pick(&x),
            pick(&y),
            pick(&vx),
            pick(&vy),
            pick(&mass),
            pick(&rho),
        );
        let n = x.len();
        let wall_v: Vec<[f64; 2]> = (nf..n).map(|i| [vx[i], vy[i]]).collect();
        let support = params.kernel.support() * params.h;
        let domain = domain.unwrap_or_else(|| {
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for i in 0..n {
                lo = [lo[0].min(x[i]), lo[1].min(y[i])];
                hi = [hi[0].max(x[i]), hi[1].max(y[i])];
            }
            let g = 10.0 * support;
            Aabb {
                min: [lo[0] - g, lo[1] - g],
                max: [hi[0] + g, hi[1] + g],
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
        let mut sim = Self {
            plan,
            eos,
            per: periodicity,
            container,
            domain,
            nf,
            tx: vx[..nf].to_vec(),
            ty: vy[..nf].to_vec(),
            p: vec![0.0; n],
            vol: vec![0.0; n],
            deriv: vec![Deriv::default(); nf],
            walls: vec![WallState::default(); n - nf],
            wall_v,
            x0: vec![0.0; nf],
            y0: vec![0.0; nf],
            vx0: vec![0.0; nf],
            vy0: vec![0.0; nf],
            rho0: vec![0.0; n],
            wall_drho: vec![0.0; n - nf],
            grid: CellGrid::new(),
            nl: NeighbourList::default(),
            half: HalfList::new(),
            half_ok: false,
            xb: vec![0.0; nf],
            yb: vec![0.0; nf],
            volume0: 0.0,
            built: false,
            rebuilds: 0,
            perm: Vec::with_capacity(n),
            done: Vec::with_capacity(n),
            nbs: vec![Nb::default(); n],
            pos: Vec::with_capacity(n),
            cbs: vec![Cb::default(); n],
            reflections: 0,
            guard_reflections: 0,
            time: 0.0,
            steps: 0,
            residual_state: None,
            verlet: verlet::History::default(),
            ad_prev: vec![[0.0; 2]; nf],
            dd_prev: vec![0.0; nf],
            id,
            x,
            y,
            vx,
            vy,
            mass,
            rho,
            params,
        };
        sim.volume0 = (0..nf).map(|a| sim.mass[a] / sim.rho[a]).sum();
        sim.eval();
        Ok(sim)
    }

    pub fn params(&self) -> &FluidParams {
        &self.params
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Switches to the all-terms loop ([`Plan::all_terms`]) and re-evaluates: the baseline of
    /// the planned path, for benchmarks and tests.
    pub fn use_all_terms(&mut self) {
        self.plan = self.plan.all_terms();
        self.eval();
    }

    /// Whether the pair loops run over half lists ([`FluidParams::half_pairs`] and particles in
    /// cell order at the last rebuild).
    pub fn uses_half_lists(&self) -> bool {
        self.half_ok
    }

    /// Neighbour-list rebuilds so far (with a Verlet skin, fewer than evaluations).
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    pub fn fluid_count(&self) -> usize {
        self.nf
    }

    pub fn boundary_count(&self) -> usize {
        self.x.len() - self.nf
    }

    /// Simulated time reached, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Fluid velocities in the scene's current numbering (fluid particles only; particles are
    /// renumbered in cell order as they move, so pair these with [`FluidSim::fluid_position`]), m/s.
    pub fn fluid_velocity(&self) -> (&[f64], &[f64]) {
        (&self.vx[..self.nf], &self.vy[..self.nf])
    }

    /// Fluid positions in the scene's current numbering, m.
    pub fn fluid_position(&self) -> (&[f64], &[f64]) {
        (&self.x[..self.nf], &self.y[..self.nf])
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

    /// The state in the caller's particle order, with fields `vx`, `vy` (m/s), `rho` (kg/m³),
    /// `p` (Pa). Walls report their prescribed velocity and extrapolated density/pressure.
    pub fn snapshot(&self, step: u64, time: f64) -> Snapshot {
        let n = self.x.len();
        let mut out = Snapshot {
            step,
            time,
            x: vec![0.0; n],
            y: vec![0.0; n],
            z: Vec::new(),
            kind: vec![ParticleKind::Fluid; n],
            fields: Vec::new(),
        };
        let (mut vx, mut vy, mut rho, mut p) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for (i, &o) in self.id.iter().enumerate() {
            out.x[o] = self.x[i];
            out.y[o] = self.y[i];
            if i >= self.nf {
                out.kind[o] = ParticleKind::Boundary;
            }
            vx[o] = self.vx[i];
            vy[o] = self.vy[i];
            rho[o] = self.rho[i];
            p[o] = self.p[i];
        }
        out.fields = vec![
            Field::new("vx", "m/s", vx),
            Field::new("vy", "m/s", vy),
            Field::new("rho", "kg/m^3", rho),
            Field::new("p", "Pa", p),
        ];
        out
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
        let (x, y, xb, yb, per) = (&self.x, &self.y, &self.xb, &self.yb, &self.per);
        (0..self.nf).into_par_iter().with_min_len(1024).any(|a| {
            let (dx, dy) = per.delta(x[a] - xb[a], y[a] - yb[a]);
            dx * dx + dy * dy > lim
        })
    }

    /// Rebuilds the neighbour lists, first renumbering particles in cell order when enabled.
    fn rebuild(&mut self, reach: f64) {
        let nf = self.nf;
        if self.params.reorder {
            self.grid.bin(&self.x, &self.y, reach, &self.per, nf);
            if !self.grid.is_ordered() {
                self.renumber();
            }
        }
        self.grid
            .build_split(&self.x, &self.y, reach, &self.per, nf, &mut self.nl);
        self.half_ok = self.params.half_pairs && {
            let grid = &self.grid;
            self.half.build(&self.nl, nf, |a| grid.row_of(a))
        };
        self.xb.copy_from_slice(&self.x[..nf]);
        self.yb.copy_from_slice(&self.y[..nf]);
        self.built = true;
        self.rebuilds += 1;
    }

    /// Renumbers fluid particles (and walls, among themselves) in the cell order of the last
    /// binning; every per-particle array follows, `id` keeps the caller's numbering.
    fn renumber(&mut self) {
        let nf = self.nf;
        let order = self.grid.cell_order();
        self.perm.clear();
        self.perm
            .extend(order.iter().filter(|&&i| (i as usize) < nf));
        self.perm
            .extend(order.iter().filter(|&&i| (i as usize) >= nf));
        let (perm, done) = (&self.perm, &mut self.done);
        let (pf, pw) = perm.split_at(nf);
        for v in [
            &mut self.x,
            &mut self.y,
            &mut self.vx,
            &mut self.vy,
            &mut self.mass,
            &mut self.rho,
            &mut self.p,
            &mut self.vol,
            &mut self.rho0,
        ] {
            permute(v, perm, 0, done);
        }
        permute(&mut self.id, perm, 0, done);
        for v in [
            &mut self.tx,
            &mut self.ty,
            &mut self.x0,
            &mut self.y0,
            &mut self.vx0,
            &mut self.vy0,
        ] {
            permute(v, pf, 0, done);
        }
        permute(&mut self.deriv, pf, 0, done);
        permute(&mut self.ad_prev, pf, 0, done);
        permute(&mut self.dd_prev, pf, 0, done);
        permute(&mut self.walls, pw, nf, done);
        permute(&mut self.wall_v, pw, nf, done);
        permute(&mut self.wall_drho, pw, nf, done);
    }

    fn eval_with<K: Kernel>(&mut self, k: &K) {
        let n = self.x.len();
        let nf = self.nf;
        if self.needs_rebuild() {
            self.rebuild(self.reach(k));
        }
        let per = self.per;
        let nl = &self.nl;
        let (x, y) = (&self.x, &self.y);

        // Density and volume.
        if self.plan.summation_density {
            let mass = &self.mass;
            let rho0 = self.params.rho0;
            self.pos.clear();
            self.pos
                .extend(x.iter().zip(y.iter()).map(|(&a, &b)| [a, b]));
            let (pos, img) = (&self.pos, per.min_image());
            let (vol_f, rho_f) = (&mut self.vol[..nf], &mut self.rho[..nf]);
            if self.half_ok {
                let half = &self.half;
                const_bools!(summation_half, [K], (k, &img, pos, mass, half, vol_f, rho_f); per.is_periodic());
            } else {
                const_bools!(summation, [K], (k, &img, pos, mass, nl, vol_f, rho_f); per.is_periodic());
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
                .for_each(|(p, &r)| *p = eos.pressure(r));
        }

        // Walls.
        if nf < n {
            if self.plan.adami_walls {
                let inp = WallInputs {
                    n_fluid: nf,
                    x,
                    y,
                    vx: &self.vx,
                    vy: &self.vy,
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
        let (vx, vy, tx, ty) = (&self.vx, &self.vy, &self.tx, &self.ty);
        let (mass, rho, p, vol, walls) = (&self.mass, &self.rho, &self.p, &self.vol, &self.walls);
        let wall_v = &self.wall_v;
        let tvf_on = plan.transport_velocity;
        self.nbs.par_iter_mut().enumerate().for_each(|(i, r)| {
            let fluid = i < nf;
            let v = if fluid {
                [vx[i], vy[i]]
            } else {
                wall_v[i - nf]
            };
            *r = Nb {
                x: x[i],
                y: y[i],
                v,
                vn: if fluid { v } else { walls[i - nf].v_noslip },
                rho: rho[i],
                p: p[i],
                vol: vol[i],
                mass: mass[i],
                inv_mass: 1.0 / mass[i],
                p_rho2: p[i] / (rho[i] * rho[i]),
                stress: if fluid && tvf_on {
                    tvf::stress(rho[i], v, [tx[i], ty[i]])
                } else {
                    [0.0; 4]
                },
                fluid: if fluid { 1.0 } else { 0.0 },
            };
        });
        let consts = MomentumConsts {
            img: per.min_image(),
            eps2: EPS2_OVER_H2 * prm.h * prm.h,
            nu: prm.nu,
            pb: prm.transport_velocity.unwrap_or(0.0),
            alpha_c0_h: prm.artificial_viscosity * prm.c0 * prm.h,
            w_dx: k.w(prm.dx),
            g_body: if plan.gravity { prm.gravity } else { [0.0; 2] },
            density: self.continuity_consts(),
            delta: plan.delta_sph,
            delta_gravity: plan.delta_sph && plan.gravity,
        };
        let symmetric = prm.pressure_form == PressureForm::Symmetric;
        // The Verlet scheme wants dρ/dt of this state too, from the same traversal (half lists
        // or gather); seed walls then take theirs from the continuity loop.
        let rates_here = plan.verlet_density;
        let seed_walls_rate = rates_here && !plan.adami_walls && nf < n;
        let (nbs, deriv, half) = (&self.nbs, &mut self.deriv, &self.half);
        // The loop (half lists or gather) with the plan's terms as const generics; the fused
        // loops (Verlet) have no transport-velocity flag.
        macro_rules! planned {
            ($f:ident, $lists:expr $(, $flag:expr)*) => {
                const_bools!(
                    $f,
                    [K],
                    (k, &consts, nbs, $lists, deriv);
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
        match (rates_here, self.half_ok) {
            (true, true) => planned!(momentum_half_fused, half),
            (true, false) => planned!(momentum_fused, nl),
            (false, true) => planned!(momentum_half, half, tvf),
            (false, false) => planned!(momentum, nl, tvf),
        }
        if seed_walls_rate {
            // Seed walls need their own continuity rate (the loop recomputes the fluid's too).
            self.density_rate_with(k);
        }
    }

    /// The continuity loop's constants for this scene.
    fn continuity_consts(&self) -> ContinuityConsts {
        let prm = &self.params;
        ContinuityConsts {
            img: self.per.min_image(),
            eps2: EPS2_OVER_H2 * prm.h * prm.h,
            delta_hc: prm.delta_sph * prm.h * prm.c0,
            gravity: prm.gravity,
            hydro: Hydrostatic::new(self.eos.rho0, self.eos.b, self.eos.gamma),
        }
    }

    /// The closed-container volume constraint ([`FluidParams::closed_volume`]): a fluid that
    /// fills a rigid box has mean density M/A whatever its flow, but the continuity density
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
        with_kernel!(kind, h, |k| self.density_rate_with(&k));
    }

    fn density_rate_with<K: Kernel>(&mut self, k: &K) {
        let n = self.x.len();
        let nf = self.nf;
        let per = self.per;
        let nl = &self.nl;
        // Fluid particles move with their advection velocity ṽ (= v without transport velocity).
        let (x, y, vx, vy) = (&self.x, &self.y, &self.tx, &self.ty);
        let (mass, rho, vol) = (&self.mass, &self.rho, &self.vol);
        self.cbs.par_iter_mut().enumerate().for_each(|(i, r)| {
            let fluid = i < nf;
            *r = Cb {
                x: x[i],
                y: y[i],
                u: if fluid { [vx[i], vy[i]] } else { [0.0; 2] },
                rho: rho[i],
                vol: vol[i],
                mass: mass[i],
                fluid: if fluid { 1.0 } else { 0.0 },
            };
        });
        let consts = self.continuity_consts();
        let (cbs, deriv, half) = (&self.cbs, &mut self.deriv, &self.half);
        let (delta, grav) = (
            self.plan.delta_sph,
            self.plan.gravity && self.plan.delta_sph,
        );
        if self.half_ok {
            const_bools!(continuity_half, [K], (k, &consts, cbs, half, deriv); delta, grav, per.is_periodic());
        } else {
            const_bools!(continuity, [K], (k, &consts, cbs, nl, deriv); delta, grav, per.is_periodic());
        }
        // Seed walls: boundary densities follow the continuity equation from fluid neighbours.
        if !self.plan.adami_walls && nf < n {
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
                        let (dx, dy) = per.delta(x[w] - x[b], y[w] - y[b]);
                        let g = k.grad(dx, dy);
                        s -= mass[b] * (vx[b] * g[0] + vy[b] * g[1]);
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
            for i in nf..self.x.len() {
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
    fn shift_rule(&self, dt: f64) -> ShiftRule {
        let nf = self.nf;
        let d_coef = if self.plan.shifting {
            let (vx, vy) = (&self.vx[..nf], &self.vy[..nf]);
            let umax = vx
                .par_iter()
                .zip(vy.par_iter())
                .with_min_len(PAR_MIN)
                .map(|(u, v)| u * u + v * v)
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
            if c.contains(self.x[a], self.y[a]) {
                continue;
            }
            let mut pos = [self.x[a], self.y[a]];
            let mut vel = [self.vx[a], self.vy[a]];
            if seed_reflect::reflect(&c, restitution, &mut pos, &mut vel) {
                self.x[a] = pos[0];
                self.y[a] = pos[1];
                self.vx[a] = vel[0];
                self.vy[a] = vel[1];
                moved += 1;
            }
        }
        moved
    }

    /// The reflections of the plan after a position update.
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

impl System for FluidSim {
    fn eval(&mut self) {
        let (kind, h) = (self.params.kernel, self.params.h);
        with_kernel!(kind, h, |k| self.eval_with(&k));
    }

    fn kick(&mut self, dt: f64) {
        let nf = self.nf;
        let deriv = &self.deriv;
        self.vx[..nf]
            .par_iter_mut()
            .zip(self.vy[..nf].par_iter_mut())
            .zip(deriv.par_iter())
            .for_each(|((vx, vy), d)| {
                *vx += dt * d.a[0];
                *vy += dt * d.a[1];
            });
    }

    fn drift(&mut self, dt: f64) {
        let nf = self.nf;
        let tv = self.plan.transport_velocity;
        {
            let (vx, vy, deriv) = (&self.vx[..nf], &self.vy[..nf], &self.deriv);
            self.tx
                .par_iter_mut()
                .zip(self.ty.par_iter_mut())
                .with_min_len(PAR_MIN)
                .enumerate()
                .for_each(|(a, (tx, ty))| {
                    (*tx, *ty) = (vx[a], vy[a]);
                    if tv {
                        // ṽ = v + Δt_step/2 · a_b; with KDK the drift spans the whole step.
                        *tx += 0.5 * dt * deriv[a].ab[0];
                        *ty += 0.5 * dt * deriv[a].ab[1];
                    }
                });
        }
        if !self.plan.summation_density {
            // Density follows the particles' actual (advection) motion.
            self.density_rate();
            self.advance_density(dt, false);
        }
        let shift = self.shift_rule(dt);
        let (tx, ty) = (&self.tx, &self.ty);
        move_fluid(
            &mut self.x[..nf],
            &mut self.y[..nf],
            &self.deriv,
            self.per,
            &shift,
            |a, _| [dt * tx[a], dt * ty[a]],
        );
        self.keep_inside();
    }

    fn leap(&mut self, dt: f64) {
        let nf = self.nf;
        let back = self.verlet.next(dt);
        // Positions first, from v^n and a^n: x += Δt v + ½Δt² a (+ the shift).
        let shift = self.shift_rule(dt);
        let (vx, vy, half_dt2) = (&self.vx, &self.vy, 0.5 * dt * dt);
        move_fluid(
            &mut self.x[..nf],
            &mut self.y[..nf],
            &self.deriv,
            self.per,
            &shift,
            |a, d| {
                [
                    dt * vx[a] + half_dt2 * d.a[0],
                    dt * vy[a] + half_dt2 * d.a[1],
                ]
            },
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
        level(&mut self.vx[..nf], &mut self.vx0, &|a| {
            let d = &deriv[a];
            lagged(d.a[0], d.ad[0], ad_prev[a][0])
        });
        level(&mut self.vy[..nf], &mut self.vy0, &|a| {
            let d = &deriv[a];
            lagged(d.a[1], d.ad[1], ad_prev[a][1])
        });
        if !self.plan.summation_density {
            level(&mut self.rho[..nf], &mut self.rho0[..nf], &|a| {
                let d = &deriv[a];
                lagged(d.drho, d.drho_d, dd_prev[a])
            });
            // Seed walls: Euler steps of their own continuity rate (never below ρ₀).
            if !self.plan.adami_walls {
                let rho0 = self.params.rho0;
                for i in nf..self.x.len() {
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
        self.tx.copy_from_slice(&self.vx[..nf]);
        self.ty.copy_from_slice(&self.vy[..nf]);
        self.keep_inside();
    }

    fn save(&mut self) {
        let nf = self.nf;
        self.x0.copy_from_slice(&self.x[..nf]);
        self.y0.copy_from_slice(&self.y[..nf]);
        self.vx0.copy_from_slice(&self.vx[..nf]);
        self.vy0.copy_from_slice(&self.vy[..nf]);
        if !self.plan.summation_density {
            self.rho0.copy_from_slice(&self.rho);
        }
    }

    fn midpoint(&mut self, dt: f64) {
        // The midpoint velocity advects (no transport velocity with this scheme).
        self.tx.copy_from_slice(&self.vx[..self.nf]);
        self.ty.copy_from_slice(&self.vy[..self.nf]);
        if !self.plan.summation_density {
            self.density_rate();
            self.advance_density(dt, true);
        }
        let nf = self.nf;
        for a in 0..nf {
            let (nx, ny) = self
                .per
                .wrap(self.x0[a] + dt * self.tx[a], self.y0[a] + dt * self.ty[a]);
            self.x[a] = nx;
            self.y[a] = ny;
            let d = self.deriv[a];
            self.vx[a] = self.vx0[a] + dt * d.a[0];
            self.vy[a] = self.vy0[a] + dt * d.a[1];
        }
        self.keep_inside();
    }
}

/// Moves every fluid particle by `step(a, deriv[a])` plus its shift, wrapped on periodic axes.
fn move_fluid(
    x: &mut [f64],
    y: &mut [f64],
    deriv: &[Deriv],
    per: Periodicity,
    shift: &ShiftRule,
    step: impl Fn(usize, &Deriv) -> [f64; 2] + Sync,
) {
    x.par_iter_mut()
        .zip(y.par_iter_mut())
        .with_min_len(PAR_MIN)
        .enumerate()
        .for_each(|(a, (x, y))| {
            let d = &deriv[a];
            let (sx, sy) = shift.at(d.gc, *x, *y);
            let s = step(a, d);
            (*x, *y) = per.wrap(*x + s[0] + sx, *y + s[1] + sy);
        });
}

/// One step's particle shift ([`FluidSim::shift_rule`]).
#[derive(Debug, Clone, Copy)]
struct ShiftRule {
    on: bool,
    /// A·h·U·Δt, m².
    d_coef: f64,
    /// Largest shift, m.
    cap: f64,
    /// Distance from a wall within which a shift towards it is dropped, m.
    near: f64,
    walls: Option<Aabb>,
}

impl ShiftRule {
    /// The shift (m) of a particle at (x, y) with concentration gradient `gc` (1/m).
    #[inline]
    fn at(&self, gc: [f64; 2], x: f64, y: f64) -> (f64, f64) {
        if !self.on {
            return (0.0, 0.0);
        }
        let (mut sx, mut sy) = (-self.d_coef * gc[0], -self.d_coef * gc[1]);
        let m = (sx * sx + sy * sy).sqrt();
        if m > self.cap {
            (sx, sy) = (sx * self.cap / m, sy * self.cap / m);
        }
        if let Some(c) = &self.walls {
            sx = shifting::bound_by_walls(sx, x, c.min[0], c.max[0], self.near);
            sy = shifting::bound_by_walls(sy, y, c.min[1], c.max[1], self.near);
        }
        (sx, sy)
    }
}

/// Applies a permutation in place: new position i takes the element at old position
/// `perm[i] − offset` (`perm` holds particle indices, `offset` the index of `v[0]`, e.g. n_fluid
/// for per-wall arrays), following cycles so nothing is allocated once `done` has grown.
fn permute<T: Copy>(v: &mut [T], perm: &[u32], offset: usize, done: &mut Vec<bool>) {
    debug_assert_eq!(v.len(), perm.len());
    done.clear();
    done.resize(perm.len(), false);
    for start in 0..perm.len() {
        if done[start] {
            continue;
        }
        let first = v[start];
        let mut j = start;
        loop {
            done[j] = true;
            let k = perm[j] as usize - offset;
            if k == start {
                v[j] = first;
                break;
            }
            v[j] = v[k];
            j = k;
        }
    }
}
