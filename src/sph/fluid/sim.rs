//! The scene's state (structure of arrays, fluid first then walls) and one derivative
//! evaluation: neighbour search, density, equation of state, wall extrapolation and the fused
//! momentum/continuity gather loop.

use super::{FluidError, FluidParams, FluidProblem, Plan, PressureForm, WallMode};
use crate::sph::boundary::adami2012_wall::{self, WallInputs, WallState};
use crate::sph::boundary::seed_reflect::{self, Aabb};
use crate::sph::integrate::System;
use crate::sph::kernel::Kernel;
use crate::sph::neighbours::{CellGrid, NeighbourList, Periodicity};
use crate::sph::physics::{
    adami2013_transport_velocity as tvf, continuity, delta_sph, lind2012_shifting as shifting,
    monaghan_artificial_viscosity, morris1997_viscosity, pressure, tait_eos::TaitEos,
};
use crate::sph::snapshot::{Field, ParticleKind, Snapshot};
use crate::with_kernel;
use rayon::prelude::*;

/// Time derivatives of one fluid particle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Deriv {
    /// Acceleration, m/s².
    pub a: [f64; 2],
    /// Background-pressure (transport-velocity) acceleration, m/s².
    pub ab: [f64; 2],
    /// dρ/dt, kg/(m³·s).
    pub drho: f64,
    /// Shifting concentration gradient ∇C (Lind et al. 2012), 1/m.
    pub gc: [f64; 2],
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
    /// Fluid particles put back by the seed's reflection so far.
    pub(crate) reflections: u64,
    /// Simulated time reached, s, and steps taken (a later `run` continues from here).
    pub(crate) time: f64,
    pub(crate) steps: u64,
    /// Δt of the first step, s (reference for Δt-collapse detection).
    pub(crate) dt_first: Option<f64>,
    /// Residual sampling when driven by the shared runner.
    pub(crate) residual_state: Option<Box<super::run::ResidualState>>,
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
            reflections: 0,
            time: 0.0,
            steps: 0,
            dt_first: None,
            residual_state: None,
            id,
            x,
            y,
            vx,
            vy,
            mass,
            rho,
            params,
        };
        sim.eval();
        Ok(sim)
    }

    pub fn params(&self) -> &FluidParams {
        &self.params
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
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

    /// Fluid velocities in scene order (fluid particles only), m/s.
    pub fn fluid_velocity(&self) -> (&[f64], &[f64]) {
        (&self.vx[..self.nf], &self.vy[..self.nf])
    }

    /// Fluid positions in scene order, m.
    pub fn fluid_position(&self) -> (&[f64], &[f64]) {
        (&self.x[..self.nf], &self.y[..self.nf])
    }

    /// Number of seed-mode reflections applied so far.
    pub fn reflections(&self) -> u64 {
        self.reflections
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

    fn eval_with<K: Kernel>(&mut self, k: &K) {
        let n = self.x.len();
        let nf = self.nf;
        self.grid
            .build(&self.x, &self.y, k.radius(), &self.per, &mut self.nl);
        let per = self.per;
        let nl = &self.nl;
        let (x, y) = (&self.x, &self.y);

        // Density and volume.
        if self.plan.summation_density {
            let w0 = k.w(0.0);
            let mass = &self.mass;
            let rho0 = self.params.rho0;
            self.vol
                .par_iter_mut()
                .zip(self.rho.par_iter_mut())
                .enumerate()
                .for_each(|(a, (v, r))| {
                    let mut s = w0;
                    for &b in nl.of(a) {
                        let (dx, dy) = per.delta(x[a] - x[b as usize], y[a] - y[b as usize]);
                        s += k.w((dx * dx + dy * dy).sqrt());
                    }
                    if a < nf {
                        *v = 1.0 / s;
                        *r = mass[a] * s;
                    } else {
                        // Walls keep their lattice volume m/ρ₀ (as PySPH's TVF scheme does):
                        // outer wall layers lack neighbours, so 1/ΣW would overstate them.
                        *v = mass[a] / rho0;
                    }
                });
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

        // Fused fluid gather loop.
        let prm = &self.params;
        let plan = self.plan;
        let eps2 = 0.01 * prm.h * prm.h;
        let pb = prm.transport_velocity.unwrap_or(0.0);
        let g_body = if plan.gravity { prm.gravity } else { [0.0; 2] };
        let alpha = prm.artificial_viscosity;
        let symmetric = prm.pressure_form == PressureForm::Symmetric;
        let (vx, vy, tx, ty) = (&self.vx, &self.vy, &self.tx, &self.ty);
        let (mass, rho, p, vol, walls) = (&self.mass, &self.rho, &self.p, &self.vol, &self.walls);
        let wall_v = &self.wall_v;
        let nu = prm.nu;
        let (h, c0) = (prm.h, prm.c0);
        let w_dx = k.w(prm.dx);
        self.deriv.par_iter_mut().enumerate().for_each(|(a, d)| {
            let va = [vx[a], vy[a]];
            let (rho_a, p_a, vol_a) = (rho[a], p[a], vol[a]);
            let inv_m = 1.0 / mass[a];
            let eta_a = nu * rho_a;
            let stress_a = if plan.transport_velocity {
                tvf::stress(rho_a, va, [tx[a], ty[a]])
            } else {
                [0.0; 4]
            };
            let (mut acc, mut ab, mut gc) = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 2]);
            for &bb in nl.of(a) {
                let b = bb as usize;
                let (dx, dy) = per.delta(x[a] - x[b], y[a] - y[b]);
                let r2 = dx * dx + dy * dy;
                let r = r2.sqrt();
                let fw = k.dw_over_r(r);
                let g = [fw * dx, fw * dy];
                let f_ab = fw * r2;
                let wall = b >= nf;
                let (rho_b, p_b, vol_b) = (rho[b], p[b], vol[b]);
                if plan.shifting {
                    let c = shifting::pair_weight(vol_b, k.w(r), w_dx);
                    gc[0] += c * g[0];
                    gc[1] += c * g[1];
                }
                let vv = vol_a * vol_a + vol_b * vol_b;
                let cp = if symmetric {
                    pressure::symmetric(mass[b], p_a, rho_a, p_b, rho_b)
                } else {
                    pressure::hu_adams(inv_m, vv, p_a, rho_a, p_b, rho_b)
                };
                acc[0] += cp * g[0];
                acc[1] += cp * g[1];
                // Velocity of b as a kinematic neighbour (walls: prescribed).
                let vb = if wall { wall_v[b - nf] } else { [vx[b], vy[b]] };
                if plan.viscosity {
                    let vbv = if wall { walls[b - nf].v_noslip } else { vb };
                    let c = morris1997_viscosity::coefficient(
                        inv_m,
                        vv,
                        eta_a,
                        nu * rho_b,
                        f_ab,
                        r2 + eps2,
                    );
                    acc[0] += c * (va[0] - vbv[0]);
                    acc[1] += c * (va[1] - vbv[1]);
                }
                if plan.transport_velocity {
                    let c = tvf::background(inv_m, vv, pb);
                    ab[0] += c * g[0];
                    ab[1] += c * g[1];
                    if !wall {
                        let sb = tvf::stress(rho_b, vb, [tx[b], ty[b]]);
                        let f = tvf::stress_force(inv_m, vv, &stress_a, &sb, g);
                        acc[0] += f[0];
                        acc[1] += f[1];
                    }
                }
                let vab = [va[0] - vb[0], va[1] - vb[1]];
                if plan.artificial_viscosity {
                    let c = monaghan_artificial_viscosity::coefficient(
                        mass[b],
                        alpha,
                        c0,
                        0.5 * (rho_a + rho_b),
                        h,
                        vab[0] * dx + vab[1] * dy,
                        r2 + eps2,
                    );
                    acc[0] += c * g[0];
                    acc[1] += c * g[1];
                }
            }
            d.a = [acc[0] + g_body[0], acc[1] + g_body[1]];
            d.ab = ab;
            d.gc = gc;
        });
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
        let prm = &self.params;
        let eps2 = 0.01 * prm.h * prm.h;
        let delta_hc = prm.delta_sph * prm.h * prm.c0;
        let delta = self.plan.delta_sph;
        let gravity = self.plan.gravity;
        let grav = prm.gravity;
        let eos = self.eos;
        self.deriv.par_iter_mut().enumerate().for_each(|(a, d)| {
            let (rho_a, va) = (rho[a], [vx[a], vy[a]]);
            let mut drho = 0.0;
            for &bb in nl.of(a) {
                let b = bb as usize;
                let (dx, dy) = per.delta(x[a] - x[b], y[a] - y[b]);
                let r2 = dx * dx + dy * dy;
                let fw = k.dw_over_r(r2.sqrt());
                let g = [fw * dx, fw * dy];
                let wall = b >= nf;
                // Wall particles never move: their prescribed velocity is a no-slip datum
                // (viscous term), not a displacement, so it does not compress the fluid.
                let vk = if wall {
                    va
                } else {
                    [va[0] - vx[b], va[1] - vy[b]]
                };
                drho += continuity::pair(mass[b], vk[0] * g[0] + vk[1] * g[1]);
                if delta && !wall {
                    let mut rho_b = rho[b];
                    if gravity {
                        // Fourtakas et al. (2019): diffuse only the non-hydrostatic part.
                        let gx = -(grav[0] * dx + grav[1] * dy); // g·x_ba, x_ba = −x_ab
                        rho_b -= delta_sph::hydrostatic_difference(eos.rho0, eos.b, eos.gamma, gx);
                    }
                    drho += delta_sph::pair(delta_hc, vol[b], rho_a, rho_b, fw * r2, r2 + eps2);
                }
            }
            d.drho = drho;
        });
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
        for a in 0..nf {
            let base = if from_saved {
                self.rho0[a]
            } else {
                self.rho[a]
            };
            self.rho[a] = base + dt * self.deriv[a].drho;
        }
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
    }

    /// Applies the seed's reflection to every fluid particle outside the container.
    fn reflect_all(&mut self) {
        let (Some(c), WallMode::Seed { restitution }) = (self.container, self.params.wall) else {
            return;
        };
        for a in 0..self.nf {
            let mut pos = [self.x[a], self.y[a]];
            let mut vel = [self.vx[a], self.vy[a]];
            if seed_reflect::reflect(&c, restitution, &mut pos, &mut vel) {
                self.x[a] = pos[0];
                self.y[a] = pos[1];
                self.vx[a] = vel[0];
                self.vy[a] = vel[1];
                self.reflections += 1;
            }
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
        for a in 0..nf {
            let (mut tx, mut ty) = (self.vx[a], self.vy[a]);
            if tv {
                // ṽ = v + Δt_step/2 · a_b; with KDK the drift spans the whole step.
                let d = &self.deriv[a];
                tx += 0.5 * dt * d.ab[0];
                ty += 0.5 * dt * d.ab[1];
            }
            self.tx[a] = tx;
            self.ty[a] = ty;
        }
        if !self.plan.summation_density {
            // Density follows the particles' actual (advection) motion.
            self.density_rate();
            self.advance_density(dt, false);
        }
        // Particle shifting (Lind et al. 2012): δr = −A·h·U·Δt ∇C, capped at 0.1 h.
        let (mut sx, mut sy) = (0.0, 0.0);
        let d_coef = if self.plan.shifting {
            let umax = (0..nf)
                .map(|a| self.vx[a].hypot(self.vy[a]))
                .fold(0.0f64, f64::max);
            self.params.shifting * self.params.h * umax * dt
        } else {
            0.0
        };
        let cap = shifting::MAX_FRACTION_OF_H * self.params.h;
        for a in 0..nf {
            if self.plan.shifting {
                let g = self.deriv[a].gc;
                (sx, sy) = (-d_coef * g[0], -d_coef * g[1]);
                let m = sx.hypot(sy);
                if m > cap {
                    (sx, sy) = (sx * cap / m, sy * cap / m);
                }
            }
            let (nx, ny) = self.per.wrap(
                self.x[a] + dt * self.tx[a] + sx,
                self.y[a] + dt * self.ty[a] + sy,
            );
            self.x[a] = nx;
            self.y[a] = ny;
        }
        if self.plan.reflect {
            self.reflect_all();
        }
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
        if self.plan.reflect {
            self.reflect_all();
        }
    }
}
