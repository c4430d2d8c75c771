//! A running fluid scene's complete state between steps, for checkpoints: what
//! [`FluidSim::save_state`] copies out and [`FluidSim::restore_state`] puts back so that the
//! continuation is bit-identical to the uninterrupted run on the same thread count.
//!
//! Kept: every per-particle array in the scene's current numbering (particles are renumbered
//! in cell order as they move; `id` maps back), the start-of-step copies (the Verlet scheme's
//! previous level lives in `vx0`, `vy0`, `rho0`), the Verlet history and lagged diffusive
//! rates, the positions at the last neighbour rebuild (the skin's reference), time, step,
//! counters, and the residual sampler (the first Δt, for Δt-collapse detection, is the run
//! loop's, in its own state). Not kept, because
//! they are rebuilt exactly: the neighbour lists and half lists — a rebuild from the
//! positions at the last rebuild (`xb`, `yb`, the walls' fixed positions) reproduces them, as
//! they depend on those positions alone — and the per-evaluation scratch (`nbs`, `cbs`, `pos`),
//! which every evaluation overwrites.

use super::super::run::{ResidualSaved, ResidualState};
use super::{Deriv, FluidSim};
use crate::sph::boundary::adami2012_wall::WallState;
use crate::sph::integrate::verlet;
use crate::with_kernel;
use serde::{Deserialize, Serialize};

/// See the module documentation. Units as in [`FluidSim`]: m, m/s, kg, kg/m³, Pa, s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidState {
    nf: usize,
    id: Vec<usize>,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    tx: Vec<f64>,
    ty: Vec<f64>,
    mass: Vec<f64>,
    rho: Vec<f64>,
    p: Vec<f64>,
    vol: Vec<f64>,
    deriv: Vec<Deriv>,
    walls: Vec<WallState>,
    wall_v: Vec<[f64; 2]>,
    x0: Vec<f64>,
    y0: Vec<f64>,
    vx0: Vec<f64>,
    vy0: Vec<f64>,
    rho0: Vec<f64>,
    wall_drho: Vec<f64>,
    xb: Vec<f64>,
    yb: Vec<f64>,
    volume0: f64,
    rebuilds: u64,
    reflections: u64,
    guard_reflections: u64,
    time: f64,
    steps: u64,
    verlet: verlet::History,
    ad_prev: Vec<[f64; 2]>,
    dd_prev: Vec<f64>,
    residuals: Option<ResidualSaved>,
}

impl FluidState {
    /// Particles of every kind.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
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
    /// them fluid.
    fn check_lengths(&self, n: usize, nf: usize) -> Result<(), String> {
        let w = n - nf;
        let lens: [(&str, usize, usize); 25] = [
            ("id", self.id.len(), n),
            ("x", self.x.len(), n),
            ("y", self.y.len(), n),
            ("vx", self.vx.len(), n),
            ("vy", self.vy.len(), n),
            ("tx", self.tx.len(), nf),
            ("ty", self.ty.len(), nf),
            ("mass", self.mass.len(), n),
            ("rho", self.rho.len(), n),
            ("p", self.p.len(), n),
            ("vol", self.vol.len(), n),
            ("deriv", self.deriv.len(), nf),
            ("walls", self.walls.len(), w),
            ("wall_v", self.wall_v.len(), w),
            ("x0", self.x0.len(), nf),
            ("y0", self.y0.len(), nf),
            ("vx0", self.vx0.len(), nf),
            ("vy0", self.vy0.len(), nf),
            ("rho0", self.rho0.len(), n),
            ("wall_drho", self.wall_drho.len(), w),
            ("xb", self.xb.len(), nf),
            ("yb", self.yb.len(), nf),
            ("ad_prev", self.ad_prev.len(), nf),
            ("dd_prev", self.dd_prev.len(), nf),
            ("nf", self.nf, nf),
        ];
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

impl FluidSim {
    /// A copy of the complete state (see [`FluidState`]): the one cost a checkpoint puts on the
    /// solver's thread.
    pub fn save_state(&self) -> FluidState {
        FluidState {
            nf: self.nf,
            id: self.id.clone(),
            x: self.x.clone(),
            y: self.y.clone(),
            vx: self.vx.clone(),
            vy: self.vy.clone(),
            tx: self.tx.clone(),
            ty: self.ty.clone(),
            mass: self.mass.clone(),
            rho: self.rho.clone(),
            p: self.p.clone(),
            vol: self.vol.clone(),
            deriv: self.deriv.clone(),
            walls: self.walls.clone(),
            wall_v: self.wall_v.clone(),
            x0: self.x0.clone(),
            y0: self.y0.clone(),
            vx0: self.vx0.clone(),
            vy0: self.vy0.clone(),
            rho0: self.rho0.clone(),
            wall_drho: self.wall_drho.clone(),
            xb: self.xb.clone(),
            yb: self.yb.clone(),
            volume0: self.volume0,
            rebuilds: self.rebuilds,
            reflections: self.reflections,
            guard_reflections: self.guard_reflections,
            time: self.time,
            steps: self.steps,
            verlet: self.verlet,
            ad_prev: self.ad_prev.clone(),
            dd_prev: self.dd_prev.clone(),
            residuals: self.residual_state.as_ref().map(|r| r.save()),
        }
    }

    /// Puts back a state saved by [`FluidSim::save_state`] from a scene built from the same case;
    /// the scene is unchanged when the state does not fit it (`Err` says why).
    pub fn restore_state(&mut self, s: FluidState) -> Result<(), String> {
        s.check_lengths(self.x.len(), self.nf)?;
        let residuals = s.residuals.map(ResidualState::restore).transpose()?;
        self.id = s.id;
        self.x = s.x;
        self.y = s.y;
        self.vx = s.vx;
        self.vy = s.vy;
        self.tx = s.tx;
        self.ty = s.ty;
        self.mass = s.mass;
        self.rho = s.rho;
        self.p = s.p;
        self.vol = s.vol;
        self.deriv = s.deriv;
        self.walls = s.walls;
        self.wall_v = s.wall_v;
        self.x0 = s.x0;
        self.y0 = s.y0;
        self.vx0 = s.vx0;
        self.vy0 = s.vy0;
        self.rho0 = s.rho0;
        self.wall_drho = s.wall_drho;
        self.xb = s.xb;
        self.yb = s.yb;
        self.volume0 = s.volume0;
        self.rebuilds = s.rebuilds;
        self.reflections = s.reflections;
        self.guard_reflections = s.guard_reflections;
        self.time = s.time;
        self.steps = s.steps;
        self.verlet = s.verlet;
        self.ad_prev = s.ad_prev;
        self.dd_prev = s.dd_prev;
        self.residual_state = residuals.map(Box::new);
        self.relist();
        Ok(())
    }

    /// Rebuilds the neighbour and half lists as the last rebuild left them: from the fluid's
    /// positions at that rebuild (`xb`, `yb`) and the walls' (fixed) ones, in the current
    /// numbering, which that rebuild had already put in cell order.
    fn relist(&mut self) {
        let (kind, h) = (self.params.kernel, self.params.h);
        let reach = with_kernel!(kind, h, |k| self.reach(&k));
        let nf = self.nf;
        let (mut bx, mut by) = (self.x.clone(), self.y.clone());
        bx[..nf].copy_from_slice(&self.xb);
        by[..nf].copy_from_slice(&self.yb);
        self.grid
            .build_split(&bx, &by, reach, &self.per, nf, &mut self.nl);
        self.half_ok = self.params.half_pairs && {
            let grid = &self.grid;
            self.half.build(&self.nl, nf, |a| grid.row_of(a))
        };
        self.built = true;
    }
}
