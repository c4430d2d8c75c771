//! The fluid scene as a [`Scheme`] for the one run loop ([`crate::sph::runner`]): Δt choice,
//! integration, divergence detection and the convergence residuals.

use super::sim::FluidSim;
use crate::sph::checkpoint::SchemeState;
use crate::sph::integrate::timestep::{self, DtLimit};
use crate::sph::kernel::Kernel;
use crate::sph::neighbours::{CellGrid, NeighbourList};
use crate::sph::runner::Scheme;
use crate::sph::snapshot::Snapshot;
use crate::with_kernel;
use rayon::prelude::*;

/// Names of the residuals in [`StepReport::residuals`], in order.
pub const RESIDUAL_NAMES: [&str; 3] = ["velocity_change", "kinetic_energy", "density_deviation"];

/// Fixed (Eulerian) probe points at which the velocity field is sampled for the steady-state
/// residual: particles move along streamlines even in a steady flow, so their own velocity
/// keeps changing; the field at fixed points does not.
pub(crate) struct Probes {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Sampled velocity at the last record.
    u: Vec<f64>,
    v: Vec<f64>,
    /// The newest sample (swapped with `u`, `v` after each comparison).
    su: Vec<f64>,
    sv: Vec<f64>,
    grid: CellGrid,
    nl: NeighbourList,
    bx: Vec<f64>,
    by: Vec<f64>,
}

impl Probes {
    fn new(sim: &FluidSim) -> Self {
        let nf = sim.nf;
        let mut p = Self {
            x: sim.x[..nf].to_vec(),
            y: sim.y[..nf].to_vec(),
            u: vec![0.0; nf],
            v: vec![0.0; nf],
            su: Vec::with_capacity(nf),
            sv: Vec::with_capacity(nf),
            grid: CellGrid::new(),
            nl: NeighbourList::default(),
            bx: Vec::with_capacity(2 * nf),
            by: Vec::with_capacity(2 * nf),
        };
        p.sample(sim);
        std::mem::swap(&mut p.u, &mut p.su);
        std::mem::swap(&mut p.v, &mut p.sv);
        p
    }

    /// Shepard-normalised kernel interpolation Σ_f v_f W / Σ_f W of the fluid velocity at the
    /// probes, with the scene's kernel, into `su`, `sv` (reused: no allocation once warm).
    fn sample(&mut self, sim: &FluidSim) {
        let (kind, h) = (sim.params.kernel, sim.params.h);
        with_kernel!(kind, h, |k| self.sample_with(&k, sim))
    }

    fn sample_with<K: Kernel>(&mut self, k: &K, sim: &FluidSim) {
        let nf = sim.nf;
        self.bx.clear();
        self.by.clear();
        self.bx.extend_from_slice(&sim.x[..nf]);
        self.by.extend_from_slice(&sim.y[..nf]);
        self.bx.extend_from_slice(&self.x);
        self.by.extend_from_slice(&self.y);
        self.grid
            .build(&self.bx, &self.by, k.radius(), &sim.per, &mut self.nl);
        let np = self.x.len();
        self.su.clear();
        self.sv.clear();
        self.su.resize(np, 0.0);
        self.sv.resize(np, 0.0);
        let (u, v) = (&mut self.su, &mut self.sv);
        for i in 0..np {
            let q = nf + i;
            let (mut su, mut sv, mut sw) = (0.0, 0.0, 0.0);
            for &b in self.nl.of(q) {
                let b = b as usize;
                if b >= nf {
                    continue;
                }
                let (dx, dy) = sim.per.delta(self.bx[q] - sim.x[b], self.by[q] - sim.y[b]);
                let w = k.w((dx * dx + dy * dy).sqrt());
                su += w * sim.vx[b];
                sv += w * sim.vy[b];
                sw += w;
            }
            if sw > 0.0 {
                u[i] = su / sw;
                v[i] = sv / sw;
            }
        }
    }

    /// RMS change of the sampled field since the last call, m/s; remembers the new field.
    fn change(&mut self, sim: &FluidSim) -> f64 {
        self.sample(sim);
        let mut s2 = 0.0;
        for i in 0..self.su.len() {
            s2 += (self.su[i] - self.u[i]).powi(2) + (self.sv[i] - self.v[i]).powi(2);
        }
        std::mem::swap(&mut self.u, &mut self.su);
        std::mem::swap(&mut self.v, &mut self.sv);
        (s2 / self.u.len().max(1) as f64).sqrt()
    }
}

/// Convergence residuals of the fluid at one record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FluidResiduals {
    /// ‖v − v_prev‖₂ / U per unit simulated time since the last record, 1/s, with v the velocity
    /// field sampled at fixed probe points (the initial fluid positions), RMS over the probes.
    pub velocity_change: f64,
    /// Kinetic energy ½Σ m|v|² of the fluid, J per unit depth.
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

impl FluidSim {
    /// Kinetic energy and max density deviation of the current state.
    pub fn energy_and_density(&self) -> (f64, f64) {
        let mut ke = 0.0;
        let mut dev: f64 = 0.0;
        for a in 0..self.nf {
            ke += 0.5 * self.mass[a] * (self.vx[a] * self.vx[a] + self.vy[a] * self.vy[a]);
            dev = dev.max((self.rho[a] / self.params.rho0 - 1.0).abs());
        }
        (ke, dev)
    }

    /// The first (lowest-numbered in the scene's order) unphysical fluid particle, as a reason
    /// string without the step prefix; the scan runs in parallel.
    pub(crate) fn divergence(&self) -> Option<String> {
        (0..self.nf)
            .into_par_iter()
            .with_min_len(2048)
            .find_map_first(|a| self.particle_problem(a))
    }

    /// Why fluid particle `a` is unphysical, if it is.
    fn particle_problem(&self, a: usize) -> Option<String> {
        let dom = &self.domain;
        let (x, y, u, v, r) = (self.x[a], self.y[a], self.vx[a], self.vy[a], self.rho[a]);
        let id = self.id[a];
        if !(x.is_finite() && y.is_finite() && u.is_finite() && v.is_finite() && r.is_finite()) {
            return Some(format!(
                "particle {id}: non-finite state (x={x}, y={y}, vx={u}, vy={v}, rho={r})"
            ));
        }
        let out_x = self.per.x.is_none() && (x < dom.min[0] || x > dom.max[0]);
        let out_y = self.per.y.is_none() && (y < dom.min[1] || y > dom.max[1]);
        if out_x || out_y {
            return Some(format!(
                "particle {id}: left the domain at ({x:.6e}, {y:.6e}) m"
            ));
        }
        if let Some(c) = self.container {
            if self.plan.adami_walls {
                let ix = self.per.x.is_some() || (x >= c.min[0] && x <= c.max[0]);
                let iy = self.per.y.is_some() || (y >= c.min[1] && y <= c.max[1]);
                if !(ix && iy) {
                    return Some(format!(
                        "particle {id}: crossed a wall at ({x:.6e}, {y:.6e}) m"
                    ));
                }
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

    /// The stable Δt now and its limit.
    pub fn stable_time_step(&self) -> (f64, DtLimit) {
        // Squared maxima, one square root each at the end (hypot is a libm call per particle).
        let (vx, vy, deriv) = (&self.vx, &self.vy, &self.deriv);
        let (v2, a2) = (0..self.nf)
            .into_par_iter()
            .with_min_len(2048)
            .map(|a| {
                let d = &deriv[a];
                (
                    vx[a] * vx[a] + vy[a] * vy[a],
                    d.a[0] * d.a[0] + d.a[1] * d.a[1],
                )
            })
            .reduce(|| (0.0, 0.0), |p, q| (p.0.max(q.0), p.1.max(q.1)));
        let (vmax, amax) = (v2.sqrt(), a2.sqrt());
        let p = &self.params;
        timestep::choose(&p.time_step, p.h, p.c0, vmax, p.nu, amax)
    }
}

/// Residual sampling for the shared runner ([`Scheme`]), which asks for residuals every step:
/// the field is sampled every `every` steps and the last values are returned in between.
pub(crate) struct ResidualState {
    probes: Probes,
    every: u64,
    u_ref: f64,
    t_last: f64,
    last: FluidResiduals,
    /// `last` as the slice the runner borrows.
    values: [f64; 3],
}

impl FluidSim {
    /// Sets how often (steps) the shared runner's residuals are sampled and the reference
    /// speed U (m/s) of the velocity residual.
    pub fn configure_residuals(&mut self, every: u64, u_ref: f64) {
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
}

/// The fluid scene driven by the shared runner ([`crate::sph::runner::run`]): residual 0 is the
/// Eulerian velocity change (1/s), then kinetic energy and max |ρ/ρ₀ − 1| ([`RESIDUAL_NAMES`]).
impl Scheme for FluidSim {
    fn stable_dt(&mut self) -> (f64, &'static str) {
        let (dt, lim) = self.stable_time_step();
        (dt, lim.as_str())
    }

    fn clock(&self) -> (f64, u64) {
        (self.time, self.steps)
    }

    fn advance(&mut self, dt: f64) -> Result<(), String> {
        self.params.integrator.step(self, dt);
        self.time += dt;
        self.steps += 1;
        match self.divergence() {
            Some(why) => Err(format!("t = {:.6e} s: {why}", self.time)),
            None => Ok(()),
        }
    }

    fn residuals(&mut self) -> &[f64] {
        if self.residual_state.is_none() {
            self.configure_residuals(10, 1.0);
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

    fn snapshot(&self) -> Snapshot {
        FluidSim::snapshot(self, self.steps, self.time)
    }

    fn save_state(&self) -> Option<SchemeState> {
        Some(SchemeState::Fluid(Box::new(FluidSim::save_state(self))))
    }

    fn restore_state(&mut self, state: SchemeState) -> Result<(), String> {
        match state {
            SchemeState::Fluid(s) => FluidSim::restore_state(self, *s),
            other => Err(format!(
                "a fluid scene cannot continue a {} checkpoint",
                other.kind()
            )),
        }
    }
}

/// The residual sampler's state in a checkpoint ([`super::FluidState`]): the fixed probe points,
/// the field sampled at the last record, and when that was. The probes' neighbour structures are
/// rebuilt at every sample, so they are not part of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct ResidualSaved {
    probe_x: Vec<f64>,
    probe_y: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    every: u64,
    u_ref: f64,
    t_last: f64,
    /// The last residuals, in the order of [`RESIDUAL_NAMES`].
    last: [f64; 3],
}

impl ResidualState {
    pub(crate) fn save(&self) -> ResidualSaved {
        let p = &self.probes;
        ResidualSaved {
            probe_x: p.x.clone(),
            probe_y: p.y.clone(),
            u: p.u.clone(),
            v: p.v.clone(),
            every: self.every,
            u_ref: self.u_ref,
            t_last: self.t_last,
            last: self.last.as_array(),
        }
    }

    /// The sampler a checkpoint describes; `Err` names the inconsistent array.
    pub(crate) fn restore(s: ResidualSaved) -> Result<Self, String> {
        let n = s.probe_x.len();
        if s.probe_y.len() != n || s.u.len() != n || s.v.len() != n {
            return Err(format!(
                "residual probes: {n} x positions but {} y, {} u, {} v",
                s.probe_y.len(),
                s.u.len(),
                s.v.len()
            ));
        }
        let [velocity_change, kinetic_energy, density_deviation] = s.last;
        Ok(Self {
            probes: Probes {
                x: s.probe_x,
                y: s.probe_y,
                u: s.u,
                v: s.v,
                su: Vec::with_capacity(n),
                sv: Vec::with_capacity(n),
                grid: CellGrid::new(),
                nl: NeighbourList::default(),
                bx: Vec::with_capacity(2 * n),
                by: Vec::with_capacity(2 * n),
            },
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
