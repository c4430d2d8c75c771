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
use crate::sph::neighbours::{NeighbourList, Periodic};
use crate::sph::physics::tait_eos::TaitEos;
use rayon::prelude::*;

/// What the fluid tells each wall particle (D = 2 or 3 dimensions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallState<const D: usize = 2> {
    /// Extrapolated pressure, Pa.
    pub p: f64,
    /// Density from the inverse EOS, kg/m³.
    pub rho: f64,
    /// Velocity the viscous term uses for this wall particle, 2 v_wall − ṽ_w, m/s.
    pub v_noslip: [f64; D],
}

impl<const D: usize> Default for WallState<D> {
    fn default() -> Self {
        Self {
            p: 0.0,
            rho: 0.0,
            v_noslip: [0.0; D],
        }
    }
}

/// Inputs of the wall pass: fluid particles are indices `0..n_fluid`, walls `n_fluid..`.
pub struct WallInputs<'a, const D: usize = 2> {
    pub n_fluid: usize,
    /// Positions by axis, m.
    pub pos: [&'a [f64]; D],
    /// Velocities by axis, m/s.
    pub vel: [&'a [f64]; D],
    pub rho: &'a [f64],
    pub p: &'a [f64],
    /// Prescribed wall velocities, indexed by wall number (particle index − n_fluid), m/s.
    pub wall_v: &'a [[f64; D]],
    /// Body force per unit mass g, m/s².
    pub gravity: [f64; D],
    pub periodicity: &'a Periodic<D>,
    pub neighbours: &'a NeighbourList,
    pub eos: &'a TaitEos,
    /// Clamp p_w at 0 (no wall tension; free-surface flows).
    pub nonnegative: bool,
}

/// Fills `out[w]` for every wall particle w (gather over fluid neighbours; walls never move, so
/// a_w = 0).
pub fn extrapolate<K: Kernel, const D: usize>(
    k: &K,
    inp: &WallInputs<'_, D>,
    out: &mut [WallState<D>],
) {
    let nf = inp.n_fluid;
    let img = inp.periodicity.min_image();
    let rad2 = k.radius2();
    // Tasks of ≥ 64 walls, as the pair gathers take (`fluid::pairs`).
    out.par_iter_mut()
        .enumerate()
        .with_min_len(64)
        .for_each(|(iw, o)| {
            let w = nf + iw;
            let (mut sw, mut sp) = (0.0, 0.0);
            let (mut sr, mut su) = ([0.0; D], [0.0; D]);
            let xw: [f64; D] = std::array::from_fn(|i| inp.pos[i][w]);
            for &b in inp.neighbours.of(w) {
                let f = b as usize;
                if f >= nf {
                    continue;
                }
                let xf = std::array::from_fn(|i| inp.pos[i][f]);
                // Beyond the support (the list reaches support + skin), W = 0 adds nothing.
                let Some((d, r2)) = img.within::<true>(rad2, &xw, &xf) else {
                    continue;
                };
                let wgt = k.w(r2.sqrt());
                sw += wgt;
                sp += inp.p[f] * wgt;
                for i in 0..D {
                    sr[i] += inp.rho[f] * d[i] * wgt;
                    su[i] += inp.vel[i][f] * wgt;
                }
            }
            let vw = inp.wall_v[iw];
            if sw > 0.0 {
                let mut num = sp;
                for i in 0..D {
                    num += inp.gravity[i] * sr[i];
                }
                let mut p = num / sw;
                if inp.nonnegative {
                    p = p.max(0.0);
                }
                o.p = p;
                o.rho = inp.eos.density(p);
                o.v_noslip = std::array::from_fn(|i| 2.0 * vw[i] - su[i] / sw);
            } else {
                o.p = 0.0;
                o.rho = inp.eos.rho0;
                o.v_noslip = vw;
            }
        });
}
