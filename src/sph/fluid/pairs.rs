//! The pair loops of one evaluation, monomorphised on the plan.
//!
//! Each term a scene may need is a `const bool` parameter of the loop, so a run compiles (once,
//! before its first step) to the loop holding exactly its terms: no branch per particle pair
//! decides whether viscosity, artificial viscosity, transport velocity or shifting apply
//! (issue 5, "physics plans"). [`Plan::all_terms`](super::Plan) selects the loop with every term
//! on, the baseline the planned loop is benchmarked and tested against: with zero coefficients
//! the extra terms add exact zeros.
//!
//! What a pair needs of neighbour b is packed in one record ([`Nb`], [`Cb`]) filled once per
//! evaluation, so a pair costs one bounds check and one or two cache lines (particles are
//! renumbered in cell order, so the records of a neighbourhood are close in memory). What only
//! some plans read (the artificial stress, the walls' no-slip velocity) is kept out of the record
//! in [`Extra`]: a 3D record is 12 numbers (96 bytes) rather than 25 (200).
//!
//! Divisions are the costliest arithmetic in the loop; each pair shares two: one for 1/r and
//! 1/(r² + ε²) together, one for 1/(ρ_a + ρ_b) (the density-weighted pressure of Hu & Adams, the
//! harmonic viscosity mean and the mean density of artificial viscosity). The momentum and
//! continuity loops take a particle's list through a [`PairBlock`]: the pairs within the
//! support kept without a branch, their square roots, kernel gradients and divisions computed
//! four to an instruction, then the terms pair by pair in list order (docs/benchmarks.md,
//! "Pair blocks"). The pair geometry is written there only.

use super::sim::Deriv;
use crate::sph::half_list::HalfList;
use crate::sph::kernel::{dot, Kernel};
use crate::sph::neighbours::{MinImage, NeighbourList};
use crate::sph::physics::{
    adami2013_transport_velocity as tvf, continuity as cont, delta_sph,
    lind2012_shifting as shifting, monaghan_artificial_viscosity as av,
    morris1997_viscosity as visc, pressure,
};
use rayon::prelude::*;

/// ε²/h² of the 1/(r² + ε²) factors (Morris viscosity, artificial viscosity, δ-SPH).
///
/// Morris et al. (1997) guard the division with ε² = 0.01h². For the kernels here x_ab·∇W_ab
/// vanishes like r² as r → 0 (dW/dr ∝ r near 0), so (x_ab·∇W_ab)/(r² + ε²) stays bounded
/// without any ε and the guard only needs to keep 0/0 away; while 0.01h² biases the discrete
/// Laplacian: on the quintic lattice at h = dx the viscous term of a k = 2π mode is 0.992 of
/// −νk² (docs/fluid.md, Taylor–Green). At 10⁻⁴h²: Poiseuille's steady error 0.73 → 0.13 %,
/// Taylor–Green 100² 0.97 → 0.35 %, 50² 0.82 → 0.74 % (`tait validate`, `tait run`).
pub(crate) const EPS2_OVER_H2: f64 = 1e-4;

/// A neighbour as the momentum loop sees it (D = 2 or 3 dimensions): what every plan reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Nb<const D: usize = 2> {
    /// Position, m.
    pub x: [f64; D],
    /// Kinematic velocity (fluid: v; wall: its prescribed velocity), m/s. The viscous term of a
    /// fluid neighbour sees it too; a wall's is in [`Extra::wall_vn`].
    pub v: [f64; D],
    /// Density, kg/m³; pressure, Pa; volume, m^D; mass, kg (per unit depth in 2D).
    pub rho: f64,
    pub p: f64,
    pub vol: f64,
    pub mass: f64,
    /// 1/m, 1/kg (the half-list loop updates b as well as a).
    pub inv_mass: f64,
    /// p/ρ², Pa·m⁶/kg² (symmetric pressure form).
    pub p_rho2: f64,
}

/// What the momentum loop reads of particles beyond their [`Nb`] records, for the plans that
/// have the term: kept apart so that the record every pair loads stays small.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Extra<'a, const D: usize = 2> {
    /// Transport-velocity artificial stress A = ρ v ⊗ (ṽ − v) of each fluid particle, Pa
    /// (Adami et al. 2013, [`tvf::stress`]; fluid–fluid pairs only); read only with `TVF`.
    pub stress: &'a [Stress<D>],
    /// The velocity the viscous term sees of each wall, by wall number (Adami et al. 2012's
    /// no-slip 2v_w − ṽ; seed walls their own velocity), m/s; read only with `VISC`.
    pub wall_vn: &'a [[f64; D]],
    /// Fluid particles: wall b's velocity is `wall_vn[b − n_fluid]`.
    pub n_fluid: usize,
}

impl<const D: usize> Default for Nb<D> {
    fn default() -> Self {
        Self {
            x: [0.0; D],
            v: [0.0; D],
            rho: 0.0,
            p: 0.0,
            vol: 0.0,
            mass: 0.0,
            inv_mass: 0.0,
            p_rho2: 0.0,
        }
    }
}

/// A neighbour as the continuity loop sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cb<const D: usize = 2> {
    pub x: [f64; D],
    /// Advection velocity (fluid: ṽ; wall: 0, walls never move), m/s.
    pub u: [f64; D],
    pub rho: f64,
    pub vol: f64,
    pub mass: f64,
    /// 1 for fluid, 0 for walls: δ-SPH diffusion is fluid–fluid only.
    pub fluid: f64,
}

impl<const D: usize> Default for Cb<D> {
    fn default() -> Self {
        Self {
            x: [0.0; D],
            u: [0.0; D],
            rho: 0.0,
            vol: 0.0,
            mass: 0.0,
            fluid: 0.0,
        }
    }
}

/// Summation density (Adami et al. 2013, Eq. 4): ρ_a = m_a Σ_b W_ab with the self term, and
/// the volume V_a = 1/Σ_b W_ab (m^D), over fluid and wall neighbours, for the fluid particles
/// `0..vol.len()`.
pub(crate) fn summation<K: Kernel, const D: usize, const PER: bool>(
    k: &K,
    img: &MinImage<D>,
    pos: &[[f64; D]],
    mass: &[f64],
    nl: &NeighbourList,
    vol: &mut [f64],
    rho: &mut [f64],
) {
    let w0 = k.w(0.0);
    let rad2 = k.radius2();
    vol.par_iter_mut()
        .zip(rho.par_iter_mut())
        .with_min_len(64)
        .enumerate()
        .for_each(|(a, (v, r))| {
            let pa = &pos[a];
            let mut s = w0;
            for &b in nl.of(a) {
                if let Some((_, r2)) = img.within::<PER>(rad2, pa, &pos[b as usize]) {
                    s += k.w(r2.sqrt());
                }
            }
            *v = 1.0 / s;
            *r = mass[a] * s;
        });
}

/// Scene constants of the momentum loop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MomentumConsts<const D: usize = 2> {
    /// Kinematic viscosity ν, m²/s.
    pub nu: f64,
    /// Transport-velocity background pressure p_b, Pa.
    pub pb: f64,
    /// Artificial viscosity α·c₀·h, m²/s.
    pub alpha_c0_h: f64,
    /// W(Δx) of the shifting anti-clumping term, 1/m^D.
    pub w_dx: f64,
    /// Body force, m/s².
    pub g_body: [f64; D],
    /// The continuity constants of the fused pass ([`momentum_half_fused`]): δ-SPH on
    /// (`delta`), with the Fourtakas hydrostatic correction (`delta_gravity`). Its minimum
    /// image, support and ε² are the momentum loops' too ([`PairBlock::fill`]).
    pub density: ContinuityConsts<D>,
    pub delta: bool,
    pub delta_gravity: bool,
}

/// Sets `deriv[a].{a, ab, gc}` for every fluid particle a (records `nbs` cover fluid then walls).
///
/// Terms (each cited where its coefficient is defined, `physics/`):
/// - pressure, Hu & Adams (2006) −(1/m_a)Σ(V_a²+V_b²)p̃_ab∇W with p̃_ab = (ρ_b p_a + ρ_a p_b)/(ρ_a+ρ_b),
///   or symmetric (`SYM`) −Σ m_b(p_a/ρ_a² + p_b/ρ_b²)∇W (Monaghan 1992);
/// - `VISC`: Morris et al. (1997) (1/m_a)Σ(V_a²+V_b²)η̃_ab (x_ab·∇W)/(r²+ε²) v_ab,
///   η̃_ab = 2η_aη_b/(η_a+η_b) = 2νρ_aρ_b/(ρ_a+ρ_b);
/// - `AV`: Monaghan (1992) −Σ m_b Π_ab ∇W, Π_ab = −α c₀ h (v_ab·x_ab)/((r²+ε²) ρ̄_ab) when
///   approaching;
/// - `TVF`: Adami et al. (2013) background pressure and artificial stress;
/// - `SHIFT`: the concentration gradient of Lind et al. (2012).
pub(crate) fn momentum<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const TVF: bool,
    const SHIFT: bool,
    const SYM: bool,
    const PER: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    nbs: &[Nb<D>],
    ex: &Extra<D>,
    nl: &NeighbourList,
    deriv: &mut [Deriv<D>],
) {
    momentum_with::<K, D, VISC, AV, TVF, SHIFT, SYM, PER, false>(k, c, nbs, ex, nl, deriv);
}

/// [`momentum`] with the continuity equation fused in, as [`momentum_half_fused`] (the gather
/// loop it is tested against, and the fallback when the half lists do not hold).
pub(crate) fn momentum_fused<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const SHIFT: bool,
    const SYM: bool,
    const PER: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    nbs: &[Nb<D>],
    ex: &Extra<D>,
    nl: &NeighbourList,
    deriv: &mut [Deriv<D>],
) {
    momentum_with::<K, D, VISC, AV, false, SHIFT, SYM, PER, true>(k, c, nbs, ex, nl, deriv);
}

fn momentum_with<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const TVF: bool,
    const SHIFT: bool,
    const SYM: bool,
    const PER: bool,
    const CONT: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    nbs: &[Nb<D>],
    ex: &Extra<D>,
    nl: &NeighbourList,
    deriv: &mut [Deriv<D>],
) {
    let nf = ex.n_fluid;
    deriv
        .par_iter_mut()
        .with_min_len(64)
        .enumerate()
        .for_each_init(PairBlock::new, |blk, (a, d)| {
            let mut acc = MomentumAcc::<D>::default();
            let mut dr = [0.0; 2];
            // The list is ascending and walls are numbered after the fluid: its fluid part,
            // then its walls, in the list's order.
            let list = nl.of(a);
            let (fluid, walls) = list.split_at(list.partition_point(|&b| (b as usize) < nf));
            gather::<K, D, VISC, AV, TVF, SHIFT, SYM, PER, CONT, false, false>(
                k, c, nbs, ex, a, fluid, &mut acc, &mut dr, blk, None,
            );
            gather::<K, D, VISC, AV, TVF, SHIFT, SYM, PER, CONT, true, false>(
                k, c, nbs, ex, a, walls, &mut acc, &mut dr, blk, None,
            );
            let [drho, drho_d] = dr;
            d.a = std::array::from_fn(|i| acc.a[i] + c.g_body[i]);
            d.ab = acc.ab;
            d.gc = acc.gc;
            if CONT {
                d.ad = acc.ad;
                d.drho = drho;
                d.drho_d = drho_d;
            }
        });
}

/// Adds to fluid particle a's accumulators (`acc`; `dr` = dρ/dt and its δ-SPH part) the pairs
/// of `list` within the support, a's side only: the gather loop's fluid and wall parts, the
/// half loop's far and wall neighbours (`WALL`: every b is a wall, else every b is fluid).
/// `CACHE`: the pairs are written to `cache` (from its slot) too, and their count returned;
/// without it the loop has no cache code at all (a `None` tested per pair had cost the
/// uncached sweeps 9 % more instructions, docs/benchmarks.md, stop 47).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gather<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const TVF: bool,
    const SHIFT: bool,
    const SYM: bool,
    const PER: bool,
    const CONT: bool,
    const WALL: bool,
    const CACHE: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    nbs: &[Nb<D>],
    ex: &Extra<D>,
    a: usize,
    list: &[u32],
    acc: &mut MomentumAcc<D>,
    dr: &mut [f64; 2],
    blk: &mut PairBlock<D>,
    cache: Option<(&CacheOut<'_, D>, usize)>,
) -> u32 {
    let me = &nbs[a];
    let zero = [[0.0; D]; D];
    let sa = if TVF { &ex.stress[a] } else { &zero };
    let mut kept = 0u32;
    for chunk in list.chunks(BLOCK) {
        blk.fill::<K, _, PER>(k, &c.density, me, nbs, chunk, needs_rho_sum(VISC, AV, SYM));
        for i in 0..blk.n {
            let b = blk.b[i] as usize;
            let nb = &nbs[b];
            debug_assert!(
                (b >= ex.n_fluid) == WALL,
                "the wall specialisation was handed a fluid neighbour, or the fluid one a wall"
            );
            let geo = blk.geo(i);
            if let (true, Some((out, slot))) = (CACHE, cache) {
                let (g, dd) = cache_pair::<D, false, WALL>(c, me, nb, &geo);
                // SAFETY: a's entries are its own (`CacheOut::put`), a runs once a sweep.
                unsafe { out.put(slot + kept as usize, b as u32, g, dd) };
                kept += 1;
            }
            // A wall's viscous velocity and a fluid neighbour's stress, only where the plan reads
            // them (a wall's stress is never read: the term is fluid–fluid).
            let vn = if WALL && VISC {
                &ex.wall_vn[b - ex.n_fluid]
            } else {
                &nb.v
            };
            let sb = if TVF && !WALL { &ex.stress[b] } else { &zero };
            let q = momentum_pair::<K, D, VISC, AV, TVF, SHIFT, SYM, CONT, false, WALL>(
                k,
                c,
                me,
                nb,
                PairExtra { vn, sa, sb },
                &geo,
            );
            acc.add::<VISC, AV, TVF, SHIFT, SYM>(&q, 1.0, me.inv_mass, nb.mass, nb.vol);
            if CONT {
                acc.add_diffusive(&q, 1.0, me.inv_mass, nb.mass);
                dr[0] += q.xd[0];
                dr[1] += q.xdd[0];
            }
        }
    }
    kept
}

/// What one pair (a, b) contributes to the momentum equation, split by how it scales with the
/// two particles so a half-list loop can apply it to both (Monaghan 2005, §2.3: each term is
/// antisymmetric under a ↔ b once its particle factor is taken out):
/// dv_a/dt += xm/m_a + m_b·xs, dv_b/dt −= xm/m_b + m_a·xs; a_b (transport velocity) likewise
/// with xb/m; ∇C_a += V_b·xg, ∇C_b −= V_a·xg. Each part comes from the `physics/` coefficient
/// with its particle factor set to 1 (m_a = 1 for the 1/m_a forms, m_b = 1 for the m_b forms,
/// V_b = 1 for shifting), so the formulas stay those the unit tests check.
/// [`momentum_pair`] reads what it needs of [`Extra`] in a [`PairExtra`].
#[derive(Debug, Clone, Copy)]
struct MomentumPair<const D: usize> {
    xm: [f64; D],
    xs: [f64; D],
    xb: [f64; D],
    xg: [f64; D],
    /// dρ/dt of a and of b from this pair (fused continuity, `CONT`), kg/(m³·s), and its δ-SPH
    /// part.
    xd: [f64; 2],
    xdd: [f64; 2],
    /// The diffusive parts of `xm` (viscosity) and `xs` (artificial viscosity) (`CONT`): the
    /// Verlet scheme lags them one level.
    dm: [f64; D],
    ds: [f64; D],
}

/// The geometry of one pair within the support, as every momentum and continuity term reads it.
#[derive(Debug, Clone, Copy)]
struct Geo<const D: usize> {
    /// x_a − x_b (minimum image), m; r² = |x_ab|², m²; r, m.
    d: [f64; D],
    r2: f64,
    r: f64,
    /// (dW/dr)/r, 1/m^(D+2): ∇_a W_ab = fw·x_ab. Computed as dW/dr · (r² + ε²)/(r (r² + ε²)),
    /// so that 1/r and 1/(r² + ε²) share one division.
    fw: f64,
    /// 1/(r² + ε²), 1/m².
    inv_r2e: f64,
    /// 1/(ρ_a + ρ_b), m³/kg; 0 in a plan no term of which reads it ([`needs_rho_sum`]).
    inv_rs: f64,
}

/// Listed pairs a [`PairBlock`] takes at once.
const BLOCK: usize = 64;

/// Whether some term of the plan reads 1/(ρ_a + ρ_b): every plan but the symmetric pressure
/// form alone (Hu & Adams' pressure, Morris viscosity and artificial viscosity all do).
const fn needs_rho_sum(visc: bool, av: bool, sym: bool) -> bool {
    !(sym && !visc && !av)
}

/// Up to [`BLOCK`] listed neighbours of one particle a, those within the support, with their
/// [`Geo`]: the pair loops take their pairs from here rather than from the list.
///
/// Filling is two short loops. The first computes x_ab and r² of every listed b and keeps
/// those with r² < R² by writing each one and advancing the count only within the support (no
/// branch to mispredict: with the Verlet skin about a third of the listed pairs lie beyond R).
/// The second computes r, the kernel gradient and the two divisions of every kept pair,
/// independent lane by lane, so the compiler vectorises it (four pairs per AVX2 instruction
/// instead of one chain of a square root, a kernel branch and a division per pair, each waiting
/// on the last). Every number is computed by the same operations as one pair at a time and the
/// pairs are taken in list order, so the sums are bit-identical to the loop that branched.
struct PairBlock<const D: usize> {
    /// Pairs kept.
    n: usize,
    b: [u32; BLOCK],
    d: [[f64; D]; BLOCK],
    /// By lanes of four: pair i is `[i / 4][i % 4]`.
    r2: [Lanes; G],
    r: [Lanes; G],
    fw: [Lanes; G],
    inv_r2e: [Lanes; G],
    inv_rs: [Lanes; G],
    /// ρ_b, kg/m³.
    rho: [Lanes; G],
}

/// Four pairs' values of one quantity: what one AVX2 instruction holds.
type Lanes = [f64; 4];

/// Lane groups of a [`PairBlock`].
const G: usize = BLOCK / 4;

impl<const D: usize> PairBlock<D> {
    fn new() -> Self {
        let z = [[0.0; 4]; G];
        Self {
            n: 0,
            b: [0; BLOCK],
            d: [[0.0; D]; BLOCK],
            r2: z,
            r: z,
            fw: z,
            inv_r2e: z,
            inv_rs: z,
            rho: z,
        }
    }

    /// Keeps the pairs (me, b) of `list` (at most [`BLOCK`] long; b indexes `recs`) within the
    /// support (r² < `c.rad2`; a NaN r² is kept, as [`MinImage::within`] keeps it, so the
    /// run's checks name it) and computes their geometry; `rho_sum`: whether to compute
    /// 1/(ρ_a + ρ_b).
    #[inline(always)]
    fn fill<K: Kernel, R: Located<D>, const PER: bool>(
        &mut self,
        k: &K,
        c: &ContinuityConsts<D>,
        me: &R,
        recs: &[R],
        list: &[u32],
        rho_sum: bool,
    ) {
        debug_assert!(list.len() <= BLOCK);
        let rad2 = c.rad2;
        // a's position in registers, and each pair's slot by one flat index (the lanes'
        // [i / 4][i % 4] spelt out had cost the loop six integer instructions a pair).
        let pa = *me.pos();
        let (r2s, rhos) = (self.r2.as_flattened_mut(), self.rho.as_flattened_mut());
        let mut n = 0;
        for &bb in list.iter().take(BLOCK) {
            let nb = &recs[bb as usize];
            let d = c.img.separation::<PER>(&pa, nb.pos());
            let r2 = crate::sph::kernel::norm2(&d);
            let i = n % BLOCK;
            self.b[i] = bb;
            self.d[i] = d;
            r2s[i] = r2;
            rhos[i] = nb.density();
            // Not `r2 < rad2`: a NaN r² is kept, as `MinImage::within` keeps it.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let keep = !(r2 >= rad2);
            n += usize::from(keep);
        }
        self.n = n;
        // Whole lanes of four: those past `n` hold stale, finite or zero values; what is
        // computed from them is never read.
        let (eps2, rho_a) = (c.eps2, me.density());
        for g in 0..n.div_ceil(4).min(G) {
            let r2 = self.r2[g];
            let r = r2.map(f64::sqrt);
            let r2e = r2.map(|x| x + eps2);
            let inv: Lanes = std::array::from_fn(|i| {
                let v = 1.0 / (r[i] * r2e[i]);
                if r[i] > 0.0 {
                    v
                } else {
                    0.0
                }
            });
            let dw = r.map(|ri| k.dw(ri));
            self.fw[g] = std::array::from_fn(|i| dw[i] * (inv[i] * r2e[i]));
            self.inv_r2e[g] = std::array::from_fn(|i| inv[i] * r[i]);
            if rho_sum {
                let rho_b = self.rho[g];
                self.inv_rs[g] = rho_b.map(|rb| 1.0 / (rho_a + rb));
            }
            self.r[g] = r;
        }
    }

    /// The geometry of kept pair `i`.
    #[inline(always)]
    fn geo(&self, i: usize) -> Geo<D> {
        let i = i % BLOCK;
        Geo {
            d: self.d[i],
            r2: self.r2.as_flattened()[i],
            r: self.r.as_flattened()[i],
            fw: self.fw.as_flattened()[i],
            inv_r2e: self.inv_r2e.as_flattened()[i],
            inv_rs: self.inv_rs.as_flattened()[i],
        }
    }
}

/// What a [`PairBlock`] reads of a particle's record: position, m; density, kg/m³.
trait Located<const D: usize> {
    fn pos(&self) -> &[f64; D];
    fn density(&self) -> f64;
}

/// [`Located`] for the neighbour records, which both hold `x` and `rho`.
macro_rules! located {
    ($($rec:ident),+) => {$(
        impl<const D: usize> Located<D> for $rec<D> {
            #[inline(always)]
            fn pos(&self) -> &[f64; D] {
                &self.x
            }
            #[inline(always)]
            fn density(&self) -> f64 {
                self.rho
            }
        }
    )+};
}
located!(Nb, Cb);

/// An artificial stress tensor, Pa.
type Stress<const D: usize> = [[f64; D]; D];

/// What [`momentum_pair`] reads of [`Extra`] for one pair (a, b).
#[derive(Debug, Clone, Copy)]
struct PairExtra<'a, const D: usize> {
    /// The velocity the viscous term sees of b (fluid: its v; wall: [`Extra::wall_vn`]), m/s.
    vn: &'a [f64; D],
    /// The artificial stresses of a and b, Pa (zeros unless `TVF`).
    sa: &'a Stress<D>,
    sb: &'a Stress<D>,
}

#[inline(always)]
fn momentum_pair<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const TVF: bool,
    const SHIFT: bool,
    const SYM: bool,
    const CONT: bool,
    const BOTH: bool,
    const WALL: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    me: &Nb<D>,
    nb: &Nb<D>,
    PairExtra { vn, sa, sb }: PairExtra<D>,
    geo: &Geo<D>,
) -> MomentumPair<D> {
    let Geo {
        d,
        r2,
        r,
        fw,
        inv_r2e,
        inv_rs,
    } = *geo;
    let g = d.map(|di| fw * di);
    let vv = me.vol * me.vol + nb.vol * nb.vol;
    let mut out = MomentumPair {
        xm: [0.0; D],
        xs: [0.0; D],
        xb: [0.0; D],
        xg: [0.0; D],
        xd: [0.0; 2],
        xdd: [0.0; 2],
        dm: [0.0; D],
        ds: [0.0; D],
    };
    if SYM {
        let cp = pressure::symmetric(1.0, me.p_rho2, nb.p_rho2);
        out.xs = g.map(|gi| cp * gi);
    } else {
        let cp = pressure::hu_adams(1.0, vv, me.p, me.rho, nb.p, nb.rho, inv_rs);
        out.xm = g.map(|gi| cp * gi);
    }
    if VISC {
        let cv = visc::coefficient(1.0, vv, c.nu, me.rho, nb.rho, inv_rs, fw * r2, inv_r2e);
        let f: [f64; D] = std::array::from_fn(|i| cv * (me.v[i] - vn[i]));
        for i in 0..D {
            out.xm[i] += f[i];
        }
        if CONT {
            out.dm = f;
        }
    }
    if TVF {
        let cb = tvf::background(1.0, vv, c.pb);
        out.xb = g.map(|gi| cb * gi);
        if !WALL {
            let f = tvf::stress_force(1.0, vv, sa, sb, g);
            for i in 0..D {
                out.xm[i] += f[i];
            }
        }
    }
    if AV {
        let dv: [f64; D] = std::array::from_fn(|i| me.v[i] - nb.v[i]);
        let vx = dot(&dv, &d);
        let ca = av::coefficient(1.0, c.alpha_c0_h, vx, inv_r2e, inv_rs);
        for i in 0..D {
            out.xs[i] += ca * g[i];
        }
        if CONT {
            out.ds = g.map(|gi| ca * gi);
        }
    }
    if SHIFT {
        let cs = shifting::pair_weight(1.0, k.w(r), c.w_dx);
        out.xg = g.map(|gi| cs * gi);
    }
    if CONT {
        // The continuity loop's pair, on the same geometry: walls count with u_b = 0.
        let u: [f64; D] = if WALL {
            me.v
        } else {
            std::array::from_fn(|i| me.v[i] - nb.v[i])
        };
        let vg = dot(&u, &g);
        let (a, b) = (
            Side {
                mass: me.mass,
                rho: me.rho,
                vol: me.vol,
                fluid: 1.0,
            },
            Side {
                mass: nb.mass,
                rho: nb.rho,
                vol: nb.vol,
                fluid: if WALL { 0.0 } else { 1.0 },
            },
        );
        let dc = &c.density;
        let t = match (c.delta && !WALL, c.delta_gravity) {
            (false, _) => {
                density_terms::<D, false, false, BOTH>(dc, &d, fw, r2, inv_r2e, vg, &a, &b)
            }
            (true, false) => {
                density_terms::<D, true, false, BOTH>(dc, &d, fw, r2, inv_r2e, vg, &a, &b)
            }
            (true, true) => {
                density_terms::<D, true, true, BOTH>(dc, &d, fw, r2, inv_r2e, vg, &a, &b)
            }
        };
        out.xd = [t.a, t.b];
        out.xdd = [t.delta_a, t.delta_b];
    }
    out
}

/// Accumulators of one particle in the half-list momentum loop.
#[derive(Debug, Clone, Copy)]
struct MomentumAcc<const D: usize> {
    a: [f64; D],
    ab: [f64; D],
    gc: [f64; D],
    /// The diffusive part of `a` (viscosity and artificial viscosity), fused loops only.
    ad: [f64; D],
}

impl<const D: usize> Default for MomentumAcc<D> {
    fn default() -> Self {
        Self {
            a: [0.0; D],
            ab: [0.0; D],
            gc: [0.0; D],
            ad: [0.0; D],
        }
    }
}

impl<const D: usize> MomentumAcc<D> {
    /// Adds the diffusive parts of pair `q` to `ad`, as [`MomentumAcc::add`] adds them to `a`.
    #[inline(always)]
    fn add_diffusive(&mut self, q: &MomentumPair<D>, sign: f64, inv_m: f64, m_other: f64) {
        let (fm, fs) = (sign * inv_m, sign * m_other);
        for i in 0..D {
            self.ad[i] += fm * q.dm[i] + fs * q.ds[i];
        }
    }

    /// Adds pair `q` as particle a (factor `sign` = 1) or b (−1) sees it; `inv_m` and `vol` are
    /// this particle's, `m_other` the other's. Only the plan's parts are added: `mform` (some
    /// 1/m-scaled term) and `sform` (some m_b-scaled term) are worked out here from the const
    /// parameters, so they fold. (Computed in the sweep's closure and captured, they had stayed
    /// runtime flags: a test and branch per part and pair, and a product with the zero part,
    /// `0·x` not being foldable in IEEE arithmetic; docs/benchmarks.md, "Folded flags".)
    #[inline(always)]
    fn add<
        const VISC: bool,
        const AV: bool,
        const TVF: bool,
        const SHIFT: bool,
        const SYM: bool,
    >(
        &mut self,
        q: &MomentumPair<D>,
        sign: f64,
        inv_m: f64,
        m_other: f64,
        vol_other: f64,
    ) {
        let (mform, sform) = (!SYM || VISC || TVF, SYM || AV);
        let (fm, fs) = (sign * inv_m, sign * m_other);
        for i in 0..D {
            if mform {
                self.a[i] += fm * q.xm[i];
            }
            if sform {
                self.a[i] += fs * q.xs[i];
            }
            if TVF {
                self.ab[i] += fm * q.xb[i];
            }
            if SHIFT {
                self.gc[i] += sign * vol_other * q.xg[i];
            }
        }
    }
}

/// [`momentum`] over half lists: each fluid–fluid pair evaluated once and applied to both
/// particles (see [`HalfList`]); wall and far pairs gathered by the fluid particle. `deriv`'s
/// `a`, `ab`, `gc` are overwritten (body force included); `drho` is left alone. Equal to the
/// gather loop up to the order of floating-point sums (`tests/fluid_plan.rs`).
pub(crate) fn momentum_half<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const TVF: bool,
    const SHIFT: bool,
    const SYM: bool,
    const PER: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    nbs: &[Nb<D>],
    ex: &Extra<D>,
    half: &HalfList,
    deriv: &mut [Deriv<D>],
    cache: Option<&mut PairCache<D>>,
) {
    match cache.map(|pc| pc.writer(half)) {
        Some(out) => momentum_half_with::<K, D, VISC, AV, TVF, SHIFT, SYM, PER, false, true>(
            k,
            c,
            nbs,
            ex,
            half,
            deriv,
            Some(&out),
        ),
        None => momentum_half_with::<K, D, VISC, AV, TVF, SHIFT, SYM, PER, false, false>(
            k, c, nbs, ex, half, deriv, None,
        ),
    }
}

/// [`momentum_half`] with the continuity equation (and δ-SPH) fused in: one traversal sets
/// `a`, `gc` and `drho` from one state, for the Verlet scheme, whose density and velocity
/// rates belong to the same instant ([`crate::sph::integrate::verlet`]). `drho` equals
/// [`continuity_half`]'s on the same state up to the order of the sums (the records give walls
/// u_b = 0 as `Cb` does); no transport velocity (its advection velocity is not v).
pub(crate) fn momentum_half_fused<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const SHIFT: bool,
    const SYM: bool,
    const PER: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    nbs: &[Nb<D>],
    ex: &Extra<D>,
    half: &HalfList,
    deriv: &mut [Deriv<D>],
) {
    momentum_half_with::<K, D, VISC, AV, false, SHIFT, SYM, PER, true, false>(
        k, c, nbs, ex, half, deriv, None,
    );
}

/// The half-list momentum sweep; `CACHE`: it fills `cache` (`Some`), as [`gather`] says.
fn momentum_half_with<
    K: Kernel,
    const D: usize,
    const VISC: bool,
    const AV: bool,
    const TVF: bool,
    const SHIFT: bool,
    const SYM: bool,
    const PER: bool,
    const CONT: bool,
    const CACHE: bool,
>(
    k: &K,
    c: &MomentumConsts<D>,
    nbs: &[Nb<D>],
    ex: &Extra<D>,
    half: &HalfList,
    deriv: &mut [Deriv<D>],
    cache: Option<&CacheOut<'_, D>>,
) {
    let g_body = c.g_body;
    deriv.par_iter_mut().with_min_len(1024).for_each(|d| {
        d.a = g_body;
        d.ab = [0.0; D];
        d.gc = [0.0; D];
        if CONT {
            d.ad = [0.0; D];
            d.drho = 0.0;
            d.drho_d = 0.0;
        }
    });
    let zero = [[0.0; D]; D];
    let step = |blk: &mut PairBlock<D>, a: usize, win: &mut [Deriv<D>], off: usize| {
        let me = &nbs[a];
        let sa = if TVF { &ex.stress[a] } else { &zero };
        let da = &win[a - off];
        let mut acc = MomentumAcc {
            a: da.a,
            ab: da.ab,
            gc: da.gc,
            ad: da.ad,
        };
        let (mut drho, mut drho_d) = (da.drho, da.drho_d);
        let near = half.near(a);
        let slot = if CACHE {
            cache.map_or(0, |_| half.slot(a))
        } else {
            0
        };
        let mut kept = [0u32; 3];
        for chunk in near.chunks(BLOCK) {
            blk.fill::<K, _, PER>(k, &c.density, me, nbs, chunk, needs_rho_sum(VISC, AV, SYM));
            for i in 0..blk.n {
                let b = blk.b[i] as usize;
                let nb = &nbs[b];
                let sb = if TVF { &ex.stress[b] } else { &zero };
                let geo = blk.geo(i);
                if let (true, Some(out)) = (CACHE, cache) {
                    let (g, dd) = cache_pair::<D, true, false>(c, me, nb, &geo);
                    // SAFETY: a's entries are its own (`CacheOut::put`), a runs once a sweep.
                    unsafe { out.put(slot + kept[0] as usize, b as u32, g, dd) };
                    kept[0] += 1;
                }
                let q = momentum_pair::<K, D, VISC, AV, TVF, SHIFT, SYM, CONT, true, false>(
                    k,
                    c,
                    me,
                    nb,
                    PairExtra { vn: &nb.v, sa, sb },
                    &geo,
                );
                acc.add::<VISC, AV, TVF, SHIFT, SYM>(&q, 1.0, me.inv_mass, nb.mass, nb.vol);
                let db = &mut win[b - off];
                let mut other = MomentumAcc {
                    a: db.a,
                    ab: db.ab,
                    gc: db.gc,
                    ad: db.ad,
                };
                other.add::<VISC, AV, TVF, SHIFT, SYM>(&q, -1.0, nb.inv_mass, me.mass, me.vol);
                if CONT {
                    acc.add_diffusive(&q, 1.0, me.inv_mass, nb.mass);
                    other.add_diffusive(&q, -1.0, nb.inv_mass, me.mass);
                    db.ad = other.ad;
                    drho += q.xd[0];
                    db.drho += q.xd[1];
                    drho_d += q.xdd[0];
                    db.drho_d += q.xdd[1];
                }
                (db.a, db.ab, db.gc) = (other.a, other.ab, other.gc);
            }
        }
        // Far fluid neighbours, then walls (`WALL`: the fluid-only terms, artificial stress
        // and δ-SPH, are left out at compile time).
        let mut dr = [drho, drho_d];
        let far = half.far(a);
        let to = cache.map(|out| (out, slot + near.len()));
        kept[1] = gather::<K, D, VISC, AV, TVF, SHIFT, SYM, PER, CONT, false, CACHE>(
            k, c, nbs, ex, a, far, &mut acc, &mut dr, blk, to,
        );
        let walls = half.second(a);
        let to = cache.map(|out| (out, slot + near.len() + far.len()));
        kept[2] = gather::<K, D, VISC, AV, TVF, SHIFT, SYM, PER, CONT, true, CACHE>(
            k, c, nbs, ex, a, walls, &mut acc, &mut dr, blk, to,
        );
        if let (true, Some(out)) = (CACHE, cache) {
            // SAFETY: as for `put`.
            unsafe { out.set_kept(a, kept) };
        }
        let [drho, drho_d] = dr;
        let da = &mut win[a - off];
        (da.a, da.ab, da.gc) = (acc.a, acc.ab, acc.gc);
        if CONT {
            da.ad = acc.ad;
            da.drho = drho;
            da.drho_d = drho_d;
        }
    };
    half.sweep_with(deriv, &PairBlock::new, &step);
}

/// [`summation`] over half lists: Σ_b W_ab with each fluid–fluid pair evaluated once; writes
/// ρ and V of the fluid particles.
pub(crate) fn summation_half<K: Kernel, const D: usize, const PER: bool>(
    k: &K,
    img: &MinImage<D>,
    pos: &[[f64; D]],
    mass: &[f64],
    half: &HalfList,
    vol: &mut [f64],
    rho: &mut [f64],
) {
    let w0 = k.w(0.0);
    let rad2 = k.radius2();
    vol.par_iter_mut().with_min_len(1024).for_each(|v| *v = w0);
    let w = |a: usize, b: usize| {
        img.within::<PER>(rad2, &pos[a], &pos[b])
            .map(|(_, r2)| k.w(r2.sqrt()))
    };
    let step = |a: usize, win: &mut [f64], off: usize| {
        let mut s = win[a - off];
        for &b in half.near(a) {
            if let Some(wab) = w(a, b as usize) {
                s += wab;
                win[b as usize - off] += wab;
            }
        }
        for &b in half.far(a).iter().chain(half.second(a)) {
            if let Some(wab) = w(a, b as usize) {
                s += wab;
            }
        }
        win[a - off] = s;
    };
    half.sweep(vol, &step);
    vol.par_iter_mut()
        .zip(rho.par_iter_mut())
        .with_min_len(1024)
        .enumerate()
        .for_each(|(a, (v, r))| {
            let s = *v;
            *v = 1.0 / s;
            *r = mass[a] * s;
        });
}

/// Scene constants of the continuity loop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContinuityConsts<const D: usize = 2> {
    pub img: MinImage<D>,
    /// The kernel's support radius squared, [`Kernel::radius2`], m²: listed pairs at or beyond
    /// it are skipped ([`MinImage::within`]); the momentum loops read it here too.
    pub rad2: f64,
    pub eps2: f64,
    /// δ h c₀, m²/s.
    pub delta_hc: f64,
    /// Body force, m/s² (Fourtakas hydrostatic correction of δ-SPH).
    pub gravity: [f64; D],
    /// The Fourtakas hydrostatic correction of the scene's Tait equation of state.
    pub hydro: delta_sph::Hydrostatic,
}

/// dρ_a/dt of every fluid particle: continuity Σ_b m_b v_ab·∇_a W_ab (Monaghan 1992; walls count
/// with v_b = 0) plus, with `DELTA`, δ-SPH diffusion over fluid neighbours (Antuono et al. 2010),
/// with `GRAV` on the non-hydrostatic part of ρ_b − ρ_a only (Fourtakas et al. 2019).
pub(crate) fn continuity<
    K: Kernel,
    const D: usize,
    const DELTA: bool,
    const GRAV: bool,
    const PER: bool,
>(
    k: &K,
    c: &ContinuityConsts<D>,
    cbs: &[Cb<D>],
    nl: &NeighbourList,
    drho: &mut [Deriv<D>],
) {
    drho.par_iter_mut()
        .with_min_len(64)
        .enumerate()
        .for_each_init(PairBlock::new, |blk, (a, d)| {
            let me = &cbs[a];
            d.drho = continuity_gather::<K, D, DELTA, GRAV, PER, false>(
                k,
                c,
                cbs,
                me,
                nl.of(a),
                0.0,
                blk,
            );
        });
}

/// `s` plus a's side of dρ_a/dt from the pairs of `list` within the support (`c.rad2` = R², m²),
/// added one by one in list order: the gather loop's whole list, the half loop's far and wall
/// neighbours (`WALL`: every b is a wall), kg/(m³·s).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn continuity_gather<
    K: Kernel,
    const D: usize,
    const DELTA: bool,
    const GRAV: bool,
    const PER: bool,
    const WALL: bool,
>(
    k: &K,
    c: &ContinuityConsts<D>,
    cbs: &[Cb<D>],
    me: &Cb<D>,
    list: &[u32],
    mut s: f64,
    blk: &mut PairBlock<D>,
) -> f64 {
    for chunk in list.chunks(BLOCK) {
        blk.fill::<K, _, PER>(k, c, me, cbs, chunk, false);
        for i in 0..blk.n {
            let nb = &cbs[blk.b[i] as usize];
            debug_assert!(
                !WALL || nb.fluid == 0.0,
                "the wall specialisation was handed a fluid neighbour"
            );
            s += continuity_pair::<D, DELTA, GRAV, false, WALL>(c, me, nb, &blk.geo(i)).0;
        }
    }
    s
}

/// What one pair contributes to dρ/dt of a and of b (continuity is symmetric in v_ab·∇W, δ-SPH
/// antisymmetric in ρ_b − ρ_a; with gravity each side removes its own hydrostatic part, which is
/// not antisymmetric, so both are evaluated).
#[inline(always)]
fn continuity_pair<
    const D: usize,
    const DELTA: bool,
    const GRAV: bool,
    const BOTH: bool,
    const WALL: bool,
>(
    c: &ContinuityConsts<D>,
    me: &Cb<D>,
    nb: &Cb<D>,
    geo: &Geo<D>,
) -> (f64, f64) {
    let Geo {
        d, r2, fw, inv_r2e, ..
    } = *geo;
    let g = d.map(|di| fw * di);
    let vk: [f64; D] = std::array::from_fn(|i| me.u[i] - nb.u[i]);
    let vg = dot(&vk, &g);
    let side = |p: &Cb<D>| Side {
        mass: p.mass,
        rho: p.rho,
        vol: p.vol,
        fluid: p.fluid,
    };
    // Walls (`WALL`, fluid = 0) take no δ-SPH diffusion: left out at compile time.
    let t = if WALL {
        density_terms::<D, false, false, BOTH>(c, &d, fw, r2, inv_r2e, vg, &side(me), &side(nb))
    } else {
        density_terms::<D, DELTA, GRAV, BOTH>(c, &d, fw, r2, inv_r2e, vg, &side(me), &side(nb))
    };
    (t.a, t.b)
}

/// dρ/dt of a and b from one pair, kg/(m³·s), and the δ-SPH parts of each.
#[derive(Debug, Clone, Copy)]
struct DensityTerms {
    a: f64,
    b: f64,
    delta_a: f64,
    delta_b: f64,
}

/// What the density terms of a pair need of one particle.
#[derive(Debug, Clone, Copy)]
struct Side {
    mass: f64,
    rho: f64,
    vol: f64,
    /// 1 for fluid, 0 for walls.
    fluid: f64,
}

/// dρ/dt of a (and, with `BOTH`, of b) from one pair, kg/(m³·s): continuity m_b v_ab·∇_a W_ab
/// (`vg` = v_ab·∇_a W_ab, (m/s)·m⁻³, [`cont::pair`]) plus, with `DELTA`, δ-SPH over fluid
/// neighbours with `GRAV` its Fourtakas hydrostatic correction. `fw` = (1/r)dW/dr (1/m⁴),
/// `r2` = r², `inv_r2e` = 1/(r² + ε²); `d` = x_a − x_b. Shared by the continuity loop and
/// the fused momentum loop, so the two are the same formula.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn density_terms<const D: usize, const DELTA: bool, const GRAV: bool, const BOTH: bool>(
    c: &ContinuityConsts<D>,
    d: &[f64; D],
    fw: f64,
    r2: f64,
    inv_r2e: f64,
    vg: f64,
    me: &Side,
    nb: &Side,
) -> DensityTerms {
    let mut sa = cont::pair(nb.mass, vg);
    let mut sb = if BOTH { cont::pair(me.mass, vg) } else { 0.0 };
    let (mut da, mut db) = (0.0, 0.0);
    if DELTA {
        let (mut rho_b, mut rho_a) = (nb.rho, me.rho);
        if GRAV {
            let gx = -dot(&c.gravity, d); // g·x_ba
            if BOTH {
                let (h_ba, h_ab) = c.hydro.difference_pair(gx);
                rho_b -= h_ba;
                rho_a -= h_ab;
            } else {
                rho_b -= c.hydro.difference(gx);
            }
        }
        let f = fw * r2;
        da = nb.fluid * delta_sph::pair(c.delta_hc, nb.vol, me.rho, rho_b, f, inv_r2e);
        sa += da;
        if BOTH {
            // x_ba·∇_b W_ba = x_ab·∇_a W_ab: the same f.
            db = delta_sph::pair(c.delta_hc, me.vol, nb.rho, rho_a, f, inv_r2e);
            sb += db;
        }
    }
    DensityTerms {
        a: sa,
        b: sb,
        delta_a: da,
        delta_b: db,
    }
}

/// [`continuity`] over half lists: each fluid–fluid pair evaluated once, both sides updated.
pub(crate) fn continuity_half<
    K: Kernel,
    const D: usize,
    const DELTA: bool,
    const GRAV: bool,
    const PER: bool,
>(
    k: &K,
    c: &ContinuityConsts<D>,
    cbs: &[Cb<D>],
    half: &HalfList,
    drho: &mut [Deriv<D>],
) {
    drho.par_iter_mut()
        .with_min_len(1024)
        .for_each(|d| d.drho = 0.0);
    let step = |blk: &mut PairBlock<D>, a: usize, win: &mut [Deriv<D>], off: usize| {
        let me = &cbs[a];
        let mut s = win[a - off].drho;
        for chunk in half.near(a).chunks(BLOCK) {
            blk.fill::<K, _, PER>(k, c, me, cbs, chunk, false);
            for i in 0..blk.n {
                let b = blk.b[i] as usize;
                let (sa, sb) =
                    continuity_pair::<D, DELTA, GRAV, true, false>(c, me, &cbs[b], &blk.geo(i));
                s += sa;
                win[b - off].drho += sb;
            }
        }
        // Far fluid neighbours, then walls (`WALL`: no δ-SPH, left out at compile time).
        let (far, walls) = (half.far(a), half.second(a));
        let s = continuity_gather::<K, D, DELTA, GRAV, PER, false>(k, c, cbs, me, far, s, blk);
        win[a - off].drho =
            continuity_gather::<K, D, DELTA, GRAV, PER, true>(k, c, cbs, me, walls, s, blk);
    };
    half.sweep_with(drho, &PairBlock::new, &step);
}

/// What the continuity sweep of the next symplectic drift needs of each pair the momentum sweep
/// kept, so that it need not find the pairs again: b, ∇_a W_ab = fw·x_ab (1/m⁴ · m) and the pair's
/// δ-SPH parts for a and b (kg/(m³·s)), which depend on positions and densities only.
///
/// Why this is exact: kick–drift–kick evaluates a(xⁿ⁺¹, vⁿ⁺½) and, one kick later, dρ/dt at the
/// same positions, densities and volumes with the velocity vⁿ⁺³ᐟ² (the drift's continuity comes
/// before it moves the particles, `FluidSim::drift`). Only the velocity has changed, and the
/// continuity term m_b v_ab·∇_a W_ab is linear in it: [`continuity_half_cached`] takes the
/// stored ∇W and δ-SPH parts, forms v_ab·∇W with the new velocities and adds the parts in the
/// order [`continuity_half`] does, so dρ/dt is the same to the bit (`tests/fluid_plan.rs`).
///
/// Laid out as the half lists' entries ([`HalfList::slot`]): a's kept near pairs from its slot,
/// its far ones from the slot after its near list, its wall ones after its far list; `kept`
/// counts each. 4 + 8·D + 16 bytes an entry: the solver fills it only while that stays within
/// [`PairCache::MAX_BYTES`].
#[derive(Debug, Default)]
pub(crate) struct PairCache<const D: usize> {
    b: Vec<u32>,
    g: Vec<[f64; D]>,
    delta: Vec<[f64; 2]>,
    kept: Vec<[u32; 3]>,
    /// Whether the entries belong to the current state: set by the sweep that fills them,
    /// cleared by the one continuity sweep that reads them and by anything that changes the
    /// state otherwise.
    pub valid: bool,
    /// Continuity sweeps that read the cache.
    pub reads: u64,
}

impl<const D: usize> PairCache<D> {
    /// The largest cache filled, bytes: small scenes, whose pair sweeps are the step and whose
    /// cache stays in the CPU's caches. 2D scenes hold about 600 B a particle (the test scenes
    /// of `tests/fluid_plan.rs`), so up to some 28 000 particles; a 3D entry is larger and its
    /// lists longer. Beyond this the cache is not measured.
    pub const MAX_BYTES: usize = 16 << 20;

    /// Bytes of a cache for `half`'s entries.
    pub fn bytes_for(half: &HalfList) -> usize {
        half.slots() * (4 + 8 * D + 16) + half.len() * 12
    }

    /// Sized for `half` (grown, never shrunk) and handed to one sweep that fills it.
    fn writer(&mut self, half: &HalfList) -> CacheOut<'_, D> {
        let (n, len) = (half.slots(), half.len());
        if self.b.len() < n {
            // With the half lists' headroom, so that a rebuild with a few more pairs does not
            // allocate inside a step (`tests/no_alloc.rs`).
            let m = n + n / 2;
            self.b.resize(m, 0);
            self.g.resize(m, [0.0; D]);
            self.delta.resize(m, [0.0; 2]);
        }
        if self.kept.len() < len {
            self.kept.resize(len, [0; 3]);
        }
        self.valid = true;
        CacheOut {
            b: self.b.as_mut_ptr(),
            g: self.g.as_mut_ptr(),
            delta: self.delta.as_mut_ptr(),
            kept: self.kept.as_mut_ptr(),
            slots: n,
            len,
            _cache: std::marker::PhantomData,
        }
    }
}

/// A [`PairCache`] being filled by one parallel sweep: each particle a writes its own entries
/// (its slots, `kept[a]`), so threads write disjoint places; it holds the `&mut PairCache` it
/// came from for as long as it lives.
pub(crate) struct CacheOut<'a, const D: usize> {
    b: *mut u32,
    g: *mut [f64; D],
    delta: *mut [f64; 2],
    kept: *mut [u32; 3],
    slots: usize,
    len: usize,
    _cache: std::marker::PhantomData<&'a mut PairCache<D>>,
}

// SAFETY: the pointers are written at disjoint places by the threads of one sweep (each
// particle's own entries, each particle run once), while the cache's `&mut` borrow is held.
unsafe impl<const D: usize> Sync for CacheOut<'_, D> {}

impl<const D: usize> CacheOut<'_, D> {
    /// Stores entry `e`.
    ///
    /// # Safety
    /// `e` must be one of the entries of the particle the calling pass runs (its lists'
    /// entries, [`HalfList::slot`]), which no other thread writes during the sweep.
    #[inline(always)]
    unsafe fn put(&self, e: usize, b: u32, g: [f64; D], delta: [f64; 2]) {
        assert!(e < self.slots, "pair cache entry {e} of {}", self.slots);
        // SAFETY: in bounds (above); no other thread writes entry e (the caller's contract).
        unsafe {
            *self.b.add(e) = b;
            *self.g.add(e) = g;
            *self.delta.add(e) = delta;
        }
    }

    /// Stores a's kept counts (near, far, wall).
    ///
    /// # Safety
    /// As [`CacheOut::put`]: `a` is the particle the calling pass runs.
    #[inline(always)]
    unsafe fn set_kept(&self, a: usize, kept: [u32; 3]) {
        assert!(a < self.len, "pair cache particle {a} of {}", self.len);
        // SAFETY: in bounds; only a's pass writes kept[a].
        unsafe { *self.kept.add(a) = kept };
    }
}

/// One kept pair's [`PairCache`] entry: ∇_a W_ab and its δ-SPH parts for a and b, as
/// [`continuity_pair`] computes them on the same geometry (`BOTH`: near pairs, both sides;
/// `WALL`: no δ-SPH, as the continuity loop leaves walls out of it).
#[inline(always)]
fn cache_pair<const D: usize, const BOTH: bool, const WALL: bool>(
    c: &MomentumConsts<D>,
    me: &Nb<D>,
    nb: &Nb<D>,
    geo: &Geo<D>,
) -> ([f64; D], [f64; 2]) {
    let Geo {
        d, r2, fw, inv_r2e, ..
    } = *geo;
    let g = d.map(|di| fw * di);
    if WALL || !c.delta {
        return (g, [0.0; 2]);
    }
    // First-group neighbours are fluid (`Cb::fluid` = 1).
    let side = |p: &Nb<D>| Side {
        mass: p.mass,
        rho: p.rho,
        vol: p.vol,
        fluid: 1.0,
    };
    let (sa, sb) = (side(me), side(nb));
    let dc = &c.density;
    let t = if c.delta_gravity {
        density_terms::<D, true, true, BOTH>(dc, &d, fw, r2, inv_r2e, 0.0, &sa, &sb)
    } else {
        density_terms::<D, true, false, BOTH>(dc, &d, fw, r2, inv_r2e, 0.0, &sa, &sb)
    };
    (g, [t.delta_a, t.delta_b])
}

/// [`continuity_half`] from a [`PairCache`] the last momentum sweep filled on this state (see
/// there why the result is the same to the bit): the same sweep, the same order of sums, no
/// neighbour search, distance or kernel. `DELTA`: δ-SPH (its parts are in the cache).
pub(crate) fn continuity_half_cached<const D: usize, const DELTA: bool>(
    cbs: &[Cb<D>],
    half: &HalfList,
    cache: &PairCache<D>,
    drho: &mut [Deriv<D>],
) {
    assert!(
        cache.b.len() >= half.slots() && cache.kept.len() >= half.len(),
        "the pair cache does not cover the half lists"
    );
    drho.par_iter_mut()
        .with_min_len(1024)
        .for_each(|d| d.drho = 0.0);
    let step = |a: usize, win: &mut [Deriv<D>], off: usize| {
        let me = &cbs[a];
        let mut s = win[a - off].drho;
        let slot = half.slot(a);
        let [kn, kf, kw] = cache.kept[a].map(|k| k as usize);
        let rate = |e: usize| {
            let b = cache.b[e] as usize;
            let nb = &cbs[b];
            let vk: [f64; D] = std::array::from_fn(|i| me.u[i] - nb.u[i]);
            (b, nb, dot(&vk, &cache.g[e]))
        };
        for e in slot..slot + kn {
            let (b, nb, vg) = rate(e);
            let (mut sa, mut sb) = (cont::pair(nb.mass, vg), cont::pair(me.mass, vg));
            if DELTA {
                sa += cache.delta[e][0];
                sb += cache.delta[e][1];
            }
            s += sa;
            win[b - off].drho += sb;
        }
        let far = slot + half.near(a).len();
        for e in far..far + kf {
            let (_, nb, vg) = rate(e);
            let mut sa = cont::pair(nb.mass, vg);
            if DELTA {
                sa += cache.delta[e][0];
            }
            s += sa;
        }
        let walls = far + half.far(a).len();
        for e in walls..walls + kw {
            let (_, nb, vg) = rate(e);
            s += cont::pair(nb.mass, vg);
        }
        win[a - off].drho = s;
    };
    half.sweep(drho, &step);
}

/// Calls `$f::<K, b1, b2, …>(args)` with each runtime bool turned into a const generic argument:
/// the match happens once per pass, the loop inside is specialised.
#[macro_export]
#[doc(hidden)]
macro_rules! const_bools {
    ($f:ident, [$($done:tt)*], ($($arg:expr),*) ;) => { $f::<$($done)*>($($arg),*) };
    ($f:ident, [$($done:tt)*], ($($arg:expr),*) ; $b:expr $(, $rest:expr)*) => {
        if $b {
            $crate::const_bools!($f, [$($done)* , true], ($($arg),*) ; $($rest),*)
        } else {
            $crate::const_bools!($f, [$($done)* , false], ($($arg),*) ; $($rest),*)
        }
    };
}

#[cfg(test)]
mod tests {
    use crate::sph::kernel::{CubicSpline, Dim, Kernel, QuinticSpline, WendlandC2};
    use crate::sph::neighbours::MinImage;

    /// What makes skipping exact: at every separation `MinImage::within` drops, W = dW/dr = 0 at the r
    /// the pair would have used (√(d²); the terms are multiples of W or dW/dr), for the three
    /// kernels in 2D and 3D and smoothing lengths that are not powers of two (so R² rounds),
    /// on separations from 0.95 R to 1.05 R plus the 16 floats around R; and a NaN separation
    /// is kept, so a broken state still reaches the run's checks.
    fn check<K: Kernel>() {
        for dim in [Dim::Two, Dim::Three] {
            for h in [0.0147224, 1.0 / 3.0, 0.0085 * 1.7320508, 0.1] {
                let k = K::new_in(h, dim);
                let (rad, rad2) = (k.radius(), k.radius2());
                let img = MinImage::<1>::of(&[None]);
                let mut ds: Vec<f64> = (0..=2000)
                    .map(|i| rad * (0.95 + 0.1 * f64::from(i) / 2000.0))
                    .collect();
                let mut d = rad;
                for _ in 0..8 {
                    d = d.next_down();
                }
                for _ in 0..16 {
                    ds.push(d);
                    d = d.next_up();
                }
                let mut dropped = 0;
                for d in ds {
                    if img.within::<false>(rad2, &[d], &[0.0]).is_none() {
                        dropped += 1;
                        let r = (d * d).sqrt();
                        assert_eq!(k.w(r), 0.0, "W({r}), R = {rad}");
                        assert_eq!(k.dw(r), 0.0, "dW/dr({r}), R = {rad}");
                    } else {
                        assert!(d < rad * (1.0 + 1e-15), "{d} kept, R = {rad}");
                    }
                }
                // About half the sweep lies beyond R: the check is not vacuous.
                assert!(dropped > 900, "{dropped} dropped");
                assert!(img.within::<false>(rad2, &[f64::NAN], &[0.0]).is_some());
            }
        }
    }

    #[test]
    fn skipped_pairs_contribute_exact_zeros() {
        check::<CubicSpline>();
        check::<WendlandC2>();
        check::<QuinticSpline>();
    }

    /// The pair block equals the loop it replaced, bit for bit: for a list of 150 neighbours
    /// (three blocks: 64, 64, 22, so the last one reuses stale lanes) scattered from 0 to 1.3
    /// support radii around a particle — with a coincident neighbour (r = 0), one exactly at
    /// r² = R² (dropped), and one at a NaN position (kept) — the kept pairs are those
    /// [`MinImage::within`] keeps, in list order, with the separation, r, ∇W factor and the
    /// two divisions computed one pair at a time as the branching loop did; on a periodic box
    /// too (the minimum image), in 2D and 3D, for the three kernels.
    fn block_equals_one_pair_at_a_time<K: Kernel, const D: usize, const PER: bool>() {
        let per = PER;
        use super::{needs_rho_sum, ContinuityConsts, Nb, PairBlock, BLOCK, EPS2_OVER_H2};
        use crate::sph::physics::delta_sph::Hydrostatic;
        let dim = if D == 2 { Dim::Two } else { Dim::Three };
        let h = 0.0085 * 1.7320508;
        let k = K::new_in(h, dim);
        let (rad, rad2) = (k.radius(), k.radius2());
        let len = 4.0 * rad;
        let img = MinImage::<D>::of(&[if per { Some((0.0, len)) } else { None }; D]);
        let eps2 = EPS2_OVER_H2 * h * h;
        let c = ContinuityConsts::<D> {
            img,
            rad2,
            eps2,
            delta_hc: 0.0,
            gravity: [0.0; D],
            hydro: Hydrostatic::new(1000.0, 1.0e5, 7.0),
        };
        // Knuth's MMIX linear congruential generator: uniform in [0, 1).
        let mut s = 0x2545_f491_4f6c_dd1d_u64;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        // Particle 0 sits at the box's corner, so periodic neighbours wrap.
        let x0 = [0.0; D];
        let mut nbs = vec![Nb::<D> {
            x: x0,
            rho: 1000.0,
            ..Nb::default()
        }];
        for j in 1..=150 {
            let r = 1.3 * rad * rnd();
            let mut dir: [f64; D] = std::array::from_fn(|_| rnd() - 0.5);
            let n = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
            dir.iter_mut().for_each(|d| *d *= r / n);
            let mut x: [f64; D] = std::array::from_fn(|i| x0[i] + dir[i]);
            if per {
                x = x.map(|xi| xi.rem_euclid(len));
            }
            match j {
                7 => x = x0,
                11 => {
                    x = x0;
                    x[0] += rad;
                }
                23 => x[D - 1] = f64::NAN,
                _ => {}
            }
            nbs.push(Nb {
                x,
                rho: 990.0 + 20.0 * rnd(),
                ..Nb::default()
            });
        }
        let me = nbs[0];
        let list: Vec<u32> = (1..=150).collect();
        let mut blk = PairBlock::<D>::new();
        let (mut kept, mut dropped) = (0, 0);
        for chunk in list.chunks(BLOCK) {
            blk.fill::<K, _, PER>(&k, &c, &me, &nbs, chunk, needs_rho_sum(false, true, true));
            let mut i = 0;
            for &b in chunk {
                let nb = &nbs[b as usize];
                let Some((d, r2)) = img.within::<PER>(rad2, &me.x, &nb.x) else {
                    dropped += 1;
                    continue;
                };
                let r = r2.sqrt();
                let r2e = r2 + eps2;
                let inv = if r > 0.0 { 1.0 / (r * r2e) } else { 0.0 };
                let g = blk.geo(i);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(blk.b[i], b);
                assert_eq!(bits(&g.d), bits(&d), "pair {b}");
                let want = [
                    r2,
                    r,
                    k.dw(r) * (inv * r2e),
                    inv * r,
                    1.0 / (me.rho + nb.rho),
                ];
                let got = [g.r2, g.r, g.fw, g.inv_r2e, g.inv_rs];
                assert_eq!(bits(&got), bits(&want), "pair {b}: {got:?} vs {want:?}");
                i += 1;
            }
            assert_eq!(blk.n, i);
            kept += i;
        }
        // Both outcomes are exercised, the boundary included: particle 11 is at r² = R² exactly
        // (x_ab = −R on one axis).
        assert!(kept > 50 && dropped > 20, "{kept} kept, {dropped} dropped");
        assert!(img.within::<PER>(rad2, &me.x, &nbs[11].x).is_none());
    }

    #[test]
    fn pair_blocks_equal_one_pair_at_a_time() {
        block_equals_one_pair_at_a_time::<CubicSpline, 2, false>();
        block_equals_one_pair_at_a_time::<CubicSpline, 3, false>();
        block_equals_one_pair_at_a_time::<CubicSpline, 3, true>();
        block_equals_one_pair_at_a_time::<WendlandC2, 3, true>();
        block_equals_one_pair_at_a_time::<QuinticSpline, 2, true>();
    }
}
