//! A running fluid scene's complete state between steps, for checkpoints: what
//! [`FluidSim::save_state`] copies out and [`FluidSim::restore_state`] puts back so that the
//! continuation is bit-identical to the uninterrupted run on the same thread count.
//!
//! Kept: every per-particle array in the scene's current numbering (particles are renumbered
//! in cell order as they move; `id` maps back), the start-of-step copies (the Verlet scheme's
//! previous level lives in `v0` and `rho0`), the Verlet history and lagged diffusive rates,
//! the positions at the last neighbour rebuild (the skin's reference), time, step, counters,
//! and the residual sampler (the first Δt, for Δt-collapse detection, is the run loop's, in
//! its own state). Not kept, because they are rebuilt exactly: the neighbour lists and half
//! lists — a rebuild from the positions at the last rebuild (`xb`, the walls' fixed
//! positions) reproduces them, as they depend on those positions alone — and the
//! per-evaluation scratch (`nbs`, `cbs`, `pos`), which every evaluation overwrites.
//!
//! The state is one type for 2D and 3D scenes: per-axis arrays are lists of D arrays, and
//! per-particle vectors (derivatives, wall states) are stored flat, D (or a record's worth of)
//! numbers per particle; [`FluidSim::restore_state`] refuses a state of the other dimension.

use super::super::run::{ResidualSaved, ResidualState};
use super::{Deriv, FluidSim};
use crate::sph::boundary::adami2012_wall::WallState;
use crate::sph::fluid::Compiled;
use crate::sph::integrate::verlet;
use crate::with_kernel;
use serde::{Deserialize, Serialize};

/// See the module documentation. Units as in [`FluidSim`]: m, m/s, kg, kg/m³, Pa, s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidState {
    /// The scene's dimension, 2 or 3.
    dim: usize,
    nf: usize,
    id: Vec<usize>,
    x: Vec<Vec<f64>>,
    v: Vec<Vec<f64>>,
    tv: Vec<Vec<f64>>,
    mass: Vec<f64>,
    rho: Vec<f64>,
    p: Vec<f64>,
    vol: Vec<f64>,
    /// Per fluid particle: a, ab, gc, ad (D each), drho, drho_d.
    deriv: Vec<f64>,
    /// Per wall: p, rho, v_noslip (D).
    walls: Vec<f64>,
    /// Per wall: D components.
    wall_v: Vec<f64>,
    x0: Vec<Vec<f64>>,
    v0: Vec<Vec<f64>>,
    rho0: Vec<f64>,
    wall_drho: Vec<f64>,
    xb: Vec<Vec<f64>>,
    volume0: f64,
    rebuilds: u64,
    reflections: u64,
    guard_reflections: u64,
    time: f64,
    steps: u64,
    verlet: verlet::History,
    /// Per fluid particle: D components.
    ad_prev: Vec<f64>,
    dd_prev: Vec<f64>,
    residuals: Option<ResidualSaved>,
}

/// Numbers per particle of a flattened [`Deriv`] in D dimensions.
const fn deriv_len(d: usize) -> usize {
    4 * d + 2
}

fn flatten<const D: usize>(v: &[[f64; D]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

fn unflatten<const D: usize>(v: &[f64]) -> Vec<[f64; D]> {
    v.chunks_exact(D)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect()
}

impl<const D: usize> Deriv<D> {
    fn push_flat(&self, out: &mut Vec<f64>) {
        for part in [&self.a, &self.ab, &self.gc, &self.ad] {
            out.extend_from_slice(part);
        }
        out.push(self.drho);
        out.push(self.drho_d);
    }

    fn from_flat(c: &[f64]) -> Self {
        let part = |i: usize| std::array::from_fn(|k| c[i * D + k]);
        Self {
            a: part(0),
            ab: part(1),
            gc: part(2),
            ad: part(3),
            drho: c[4 * D],
            drho_d: c[4 * D + 1],
        }
    }
}

impl FluidState {
    /// Particles of every kind.
    pub fn len(&self) -> usize {
        self.mass.len()
    }

    pub fn is_empty(&self) -> bool {
        self.mass.is_empty()
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// `Err` names the first array whose length does not fit a scene of `n` particles, `nf` of
    /// them fluid, in `d` dimensions.
    fn check_lengths(&self, d: usize, n: usize, nf: usize) -> Result<(), String> {
        if self.dim != d {
            return Err(format!(
                "the checkpoint is of a {}D scene, this scene is {d}D",
                self.dim
            ));
        }
        let w = n - nf;
        let axes: [(&str, &Vec<Vec<f64>>, usize); 5] = [
            ("x", &self.x, n),
            ("v", &self.v, n),
            ("tv", &self.tv, nf),
            ("x0", &self.x0, nf),
            ("xb", &self.xb, nf),
        ];
        for (name, a, want) in axes {
            if a.len() != d {
                return Err(format!(
                    "the checkpoint's {name} has {} axes, the scene has {d}",
                    a.len()
                ));
            }
            if let Some(have) = a.iter().map(Vec::len).find(|&l| l != want) {
                return Err(format!(
                    "the checkpoint's {name} has {have} entries, the scene needs {want}"
                ));
            }
        }
        if self.v0.len() != d || self.v0.iter().any(|a| a.len() != nf) {
            return Err(format!(
                "the checkpoint's v0 does not hold {d} axes of {nf} entries"
            ));
        }
        let lens: [(&str, usize, usize); 12] = [
            ("id", self.id.len(), n),
            ("mass", self.mass.len(), n),
            ("rho", self.rho.len(), n),
            ("p", self.p.len(), n),
            ("vol", self.vol.len(), n),
            ("deriv", self.deriv.len(), nf * deriv_len(d)),
            ("walls", self.walls.len(), w * (2 + d)),
            ("wall_v", self.wall_v.len(), w * d),
            ("rho0", self.rho0.len(), n),
            ("wall_drho", self.wall_drho.len(), w),
            ("ad_prev", self.ad_prev.len(), nf * d),
            ("dd_prev", self.dd_prev.len(), nf),
        ];
        if self.nf != nf {
            return Err(format!(
                "the checkpoint has {} fluid particles, the scene {nf}",
                self.nf
            ));
        }
        for (name, have, want) in lens {
            if have != want {
                return Err(format!(
                    "the checkpoint's {name} has {have} entries, the scene needs {want}"
                ));
            }
        }
        let mut seen = vec![false; n];
        for &i in &self.id {
            if i >= n || std::mem::replace(&mut seen[i], true) {
                return Err(format!(
                    "the checkpoint's particle numbering is not a permutation of 0..{n}"
                ));
            }
        }
        Ok(())
    }
}

fn axes_of<const D: usize>(v: Vec<Vec<f64>>) -> Result<[Vec<f64>; D], String> {
    v.try_into()
        .map_err(|v: Vec<Vec<f64>>| format!("{} axes where {D} were expected", v.len()))
}

impl<const D: usize> FluidSim<D>
where
    Self: Compiled<D>,
{
    /// Puts back a state saved by [`FluidSim::save_state`] from a scene built from the same case;
    /// the scene is unchanged when the state does not fit it (`Err` says why).
    pub fn restore_state(&mut self, s: FluidState) -> Result<(), String> {
        self.compiled_restore(s)
    }
}

impl<const D: usize> FluidSim<D> {
    /// A copy of the complete state (see [`FluidState`]): the one cost a checkpoint puts on the
    /// solver's thread.
    pub fn save_state(&self) -> FluidState {
        let mut deriv = Vec::with_capacity(self.deriv.len() * deriv_len(D));
        for d in &self.deriv {
            d.push_flat(&mut deriv);
        }
        let mut walls = Vec::with_capacity(self.walls.len() * (2 + D));
        for w in &self.walls {
            walls.push(w.p);
            walls.push(w.rho);
            walls.extend_from_slice(&w.v_noslip);
        }
        FluidState {
            dim: D,
            nf: self.nf,
            id: self.id.clone(),
            x: self.x.to_vec(),
            v: self.v.to_vec(),
            tv: self.tv.to_vec(),
            mass: self.mass.clone(),
            rho: self.rho.clone(),
            p: self.p.clone(),
            vol: self.vol.clone(),
            deriv,
            walls,
            wall_v: flatten(&self.wall_v),
            x0: self.x0.to_vec(),
            v0: self.v0.to_vec(),
            rho0: self.rho0.clone(),
            wall_drho: self.wall_drho.clone(),
            xb: self.xb.to_vec(),
            volume0: self.volume0,
            rebuilds: self.rebuilds,
            reflections: self.reflections,
            guard_reflections: self.guard_reflections,
            time: self.time,
            steps: self.steps,
            verlet: self.verlet,
            ad_prev: flatten(&self.ad_prev),
            dd_prev: self.dd_prev.clone(),
            residuals: self.residual_state.as_ref().map(|r| r.save()),
        }
    }

    /// [`FluidSim::restore_state`]'s body (compiled per dimension in `compiled.rs`).
    pub(in crate::sph::fluid) fn restore_in(&mut self, s: FluidState) -> Result<(), String> {
        s.check_lengths(D, self.x[0].len(), self.nf)?;
        let residuals = s.residuals.map(ResidualState::restore).transpose()?;
        let (x, v, tv) = (axes_of(s.x)?, axes_of(s.v)?, axes_of(s.tv)?);
        let (x0, v0, xb) = (axes_of(s.x0)?, axes_of(s.v0)?, axes_of(s.xb)?);
        self.id = s.id;
        self.x = x;
        self.v = v;
        self.tv = tv;
        self.mass = s.mass;
        self.rho = s.rho;
        self.p = s.p;
        self.vol = s.vol;
        self.deriv = s
            .deriv
            .chunks_exact(deriv_len(D))
            .map(Deriv::from_flat)
            .collect();
        self.walls = s
            .walls
            .chunks_exact(2 + D)
            .map(|c| WallState {
                p: c[0],
                rho: c[1],
                v_noslip: std::array::from_fn(|k| c[2 + k]),
            })
            .collect();
        self.wall_v = unflatten(&s.wall_v);
        self.x0 = x0;
        self.v0 = v0;
        self.rho0 = s.rho0;
        self.wall_drho = s.wall_drho;
        self.xb = xb;
        self.volume0 = s.volume0;
        self.rebuilds = s.rebuilds;
        self.reflections = s.reflections;
        self.guard_reflections = s.guard_reflections;
        self.time = s.time;
        self.steps = s.steps;
        self.verlet = s.verlet;
        self.ad_prev = unflatten(&s.ad_prev);
        self.dd_prev = s.dd_prev;
        self.residual_state = residuals.map(Box::new);
        self.relist();
        Ok(())
    }

    /// Rebuilds the neighbour and half lists as the last rebuild left them: from the fluid's
    /// positions at that rebuild (`xb`) and the walls' (fixed) ones, in the current numbering,
    /// which that rebuild had already put in cell order.
    fn relist(&mut self) {
        let (kind, h) = (self.params.kernel, self.params.h);
        let reach = with_kernel!(kind, h, Self::DIM, |k| self.reach(&k));
        let nf = self.nf;
        let mut b = self.x.clone();
        for k in 0..D {
            b[k][..nf].copy_from_slice(&self.xb[k]);
        }
        let (axes, half_pairs) = (self.axes(), self.params.half_pairs);
        self.lists.build(
            b.each_ref().map(|a| a.as_slice()),
            reach,
            axes,
            nf,
            half_pairs,
        );
        self.built = true;
    }
}
