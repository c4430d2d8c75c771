//! Generalized wall boundary condition of Adami, Hu & Adams (2012).
//!
//! Wall (dummy) particles w take, from their fluid neighbours f,
//! - pressure p_w = [Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f x_wf W_wf] / Σ_f W_wf (Pa, Eq. 27),
//! - density ρ_w from the inverse equation of state (kg/m³, Eq. 28),
//! - the Shepard-smoothed fluid velocity ṽ_w = Σ_f v_f W_wf / Σ_f W_wf (m/s, Eq. 22); for no-slip
//!   the viscous term sees the wall with v = 2 v_wall − ṽ_w (Eq. 23).
//!
//! A wall particle with no fluid neighbour keeps p = 0, ρ = ρ₀ and ṽ = v_wall.

use crate::sph::kernel::Kernel;
use crate::sph::neighbours::{NeighbourList, Periodicity};
use crate::sph::physics::tait_eos::TaitEos;
use rayon::prelude::*;

/// What the fluid tells each wall particle.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallState {
    /// Extrapolated pressure, Pa.
    pub p: f64,
    /// Density from the inverse EOS, kg/m³.
    pub rho: f64,
    /// Velocity the viscous term uses for this wall particle, 2 v_wall − ṽ_w, m/s.
    pub v_noslip: [f64; 2],
}

/// Inputs of the wall pass: fluid particles are indices `0..n_fluid`, walls `n_fluid..`.
pub struct WallInputs<'a> {
    pub n_fluid: usize,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub vx: &'a [f64],
    pub vy: &'a [f64],
    pub rho: &'a [f64],
    pub p: &'a [f64],
    /// Prescribed wall velocities, indexed by wall number (particle index − n_fluid), m/s.
    pub wall_v: &'a [[f64; 2]],
    /// Body force per unit mass g, m/s².
    pub gravity: [f64; 2],
    pub periodicity: &'a Periodicity,
    pub neighbours: &'a NeighbourList,
    pub eos: &'a TaitEos,
    /// Clamp p_w at 0 (no wall tension; free-surface flows).
    pub nonnegative: bool,
}

/// Fills `out[w]` for every wall particle w (gather over fluid neighbours; walls never move, so
/// a_w = 0).
pub fn extrapolate<K: Kernel>(k: &K, inp: &WallInputs<'_>, out: &mut [WallState]) {
    let nf = inp.n_fluid;
    out.par_iter_mut().enumerate().for_each(|(iw, o)| {
        let w = nf + iw;
        let (mut sw, mut sp, mut srx, mut sry, mut su, mut sv) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for &b in inp.neighbours.of(w) {
            let f = b as usize;
            if f >= nf {
                continue;
            }
            let (dx, dy) = inp
                .periodicity
                .delta(inp.x[w] - inp.x[f], inp.y[w] - inp.y[f]);
            let wgt = k.w((dx * dx + dy * dy).sqrt());
            sw += wgt;
            sp += inp.p[f] * wgt;
            srx += inp.rho[f] * dx * wgt;
            sry += inp.rho[f] * dy * wgt;
            su += inp.vx[f] * wgt;
            sv += inp.vy[f] * wgt;
        }
        let vw = inp.wall_v[iw];
        if sw > 0.0 {
            let mut p = (sp + inp.gravity[0] * srx + inp.gravity[1] * sry) / sw;
            if inp.nonnegative {
                p = p.max(0.0);
            }
            o.p = p;
            o.rho = inp.eos.density(p);
            o.v_noslip = [2.0 * vw[0] - su / sw, 2.0 * vw[1] - sv / sw];
        } else {
            o.p = 0.0;
            o.rho = inp.eos.rho0;
            o.v_noslip = vw;
        }
    });
}
