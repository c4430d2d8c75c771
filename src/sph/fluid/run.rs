//! The step loop: Δt choice, integration, divergence detection, residuals, observers and
//! cancellation.

use super::sim::FluidSim;
use crate::sph::checkpoint::SchemeState;
use crate::sph::integrate::timestep::{self, DtLimit};
use crate::sph::kernel::Kernel;
use crate::sph::neighbours::{CellGrid, NeighbourList};
use crate::sph::observer::{CancelToken, Observer, RunInfo, Status, StepReport, Termination};
use crate::sph::runner::Scheme;
use crate::sph::snapshot::Snapshot;
use crate::with_kernel;
use rayon::prelude::*;

/// Names of the residuals in [`StepReport::residuals`], in order.
pub const RESIDUAL_NAMES: [&str; 3] = ["velocity_change", "kinetic_energy", "density_deviation"];

/// How long to run and when to record.
#[derive(Debug, Clone, PartialEq)]
pub struct RunControl {
    /// Case name for [`RunInfo`].
    pub case: String,
    /// Simulated end time, s.
    pub t_end: f64,
    /// Step budget.
    pub max_steps: u64,
    /// Simulated time between residual records (and snapshots), s.
    pub output_interval: f64,
    /// Stop as converged when the velocity-change residual (1/s) falls below this.
    pub steady_tolerance: Option<f64>,
    /// Do not declare steady state before this time, s.
    pub steady_after: f64,
    /// Reference speed U for the velocity residual, m/s.
    pub u_ref: f64,
}

impl Default for RunControl {
    fn default() -> Self {
        Self {
            case: String::new(),
            t_end: 1.0,
            max_steps: u64::MAX,
            output_interval: 0.1,
            steady_tolerance: None,
            steady_after: 0.0,
            u_ref: 1.0,
        }
    }
}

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

    /// Runs from the current time to `ctl.t_end` (absolute), the step budget (absolute), steady state, divergence or cancellation.
    pub fn run(
        &mut self,
        ctl: &RunControl,
        obs: &mut dyn Observer,
        cancel: &CancelToken,
    ) -> Termination {
        obs.on_start(&RunInfo {
            case: ctl.case.clone(),
            fluid_particles: self.nf,
            boundary_particles: self.boundary_count(),
            method: self.plan.describe(&self.params),
            t_end: Some(ctl.t_end),
            max_steps: ctl.max_steps,
            residual_names: RESIDUAL_NAMES.iter().map(|s| s.to_string()).collect(),
        });
        let mut probes = Probes::new(self);
        let (ke, dev) = self.energy_and_density();
        let mut res = FluidResiduals {
            velocity_change: f64::INFINITY,
            kinetic_energy: ke,
            density_deviation: dev,
        };
        let (mut t, mut step) = (self.time, self.steps);
        let mut t_last_record = t;
        let interval = if ctl.output_interval > 0.0 {
            ctl.output_interval
        } else {
            ctl.t_end.max(f64::MIN_POSITIVE)
        };
        let mut next_out = t + interval;
        let end = |status, reason: Option<String>, step, t, r: f64| Termination {
            status,
            reason,
            steps: step,
            time: t,
            residual: r,
        };
        let term = loop {
            if cancel.is_cancelled() {
                let (status, reason) = cancel.stop_status(step);
                break end(status, Some(reason), step, t, res.velocity_change);
            }
            if t >= ctl.t_end * (1.0 - 1e-12) {
                break end(Status::Completed, None, step, t, res.velocity_change);
            }
            if step >= ctl.max_steps {
                break end(
                    Status::Completed,
                    Some(format!("step budget of {} reached", ctl.max_steps)),
                    step,
                    t,
                    res.velocity_change,
                );
            }
            let (mut dt, mut lim) = self.stable_time_step();
            let first = *self.dt_first.get_or_insert(dt);
            if !(dt.is_finite() && dt > self.params.min_dt_fraction * first) {
                break end(
                    Status::Diverged,
                    Some(format!(
                        "step {step}: time step collapsed to {dt:.3e} s ({} limit; first step {first:.3e} s)",
                        lim.as_str()
                    )),
                    step,
                    t,
                    res.velocity_change,
                );
            }
            let target = next_out.min(ctl.t_end);
            if t + dt >= target * (1.0 - 1e-12) {
                dt = target - t;
                lim = if target >= ctl.t_end {
                    DtLimit::End
                } else {
                    DtLimit::Output
                };
            } else if t + 1.5 * dt > target {
                // Avoid a sliver step before the output time: split the remainder evenly.
                dt = 0.5 * (target - t);
            }
            self.params.integrator.step(self, dt);
            t += dt;
            step += 1;
            self.time = t;
            self.steps = step;
            if let Some(why) = self.divergence() {
                let term = end(
                    Status::Diverged,
                    Some(format!("step {step} (t = {t:.6e} s): {why}")),
                    step,
                    t,
                    res.velocity_change,
                );
                obs.on_snapshot(&self.snapshot(step, t));
                obs.on_end(&term);
                return term;
            }
            let record = t >= next_out * (1.0 - 1e-12) || t >= ctl.t_end * (1.0 - 1e-12);
            if record {
                let span = (t - t_last_record).max(f64::MIN_POSITIVE);
                let rms = probes.change(self);
                let (ke, dev) = self.energy_and_density();
                res = FluidResiduals {
                    velocity_change: rms / ctl.u_ref / span,
                    kinetic_energy: ke,
                    density_deviation: dev,
                };
                t_last_record = t;
                while next_out <= t * (1.0 + 1e-12) {
                    next_out += interval;
                }
            }
            obs.on_step(&StepReport {
                step,
                time: t,
                dt,
                dt_limit: lim.as_str(),
                progress: (t / ctl.t_end).clamp(0.0, 1.0),
                residuals: &res.as_array(),
                record,
            });
            if record && obs.wants_snapshot() && t < ctl.t_end * (1.0 - 1e-12) {
                obs.on_snapshot(&self.snapshot(step, t));
            }
            if record {
                if let Some(tol) = ctl.steady_tolerance {
                    if t >= ctl.steady_after && res.velocity_change < tol {
                        break end(
                            Status::Converged,
                            Some(format!(
                                "velocity-change residual {:.3e} 1/s below tolerance {tol:.3e} at t = {t:.6e} s",
                                res.velocity_change
                            )),
                            step,
                            t,
                            res.velocity_change,
                        );
                    }
                }
            }
        };
        obs.on_snapshot(&self.snapshot(step, t));
        obs.on_end(&term);
        term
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
