//! Cell-linked-list neighbour search producing flat CSR neighbour lists.
//!
//! Particles are binned into square (2D) or cubic (3D) cells of side ≥ the cut-off radius by a
//! counting sort; each particle then gathers the candidates of its 3×3 (3×3×3) block of cells.
//! One dimension-generic grid ([`CellGrid<D>`]); the 2D methods take `x`, `y` and a
//! [`Periodicity`]. Lists are built in parallel
//! (rayon) over fixed chunks and concatenated in particle order, so the result is deterministic
//! and independent of the thread count. Periodic axes use the minimum-image convention.
//!
//! Every list excludes the particle itself; a term that needs the self contribution (summation
//! density, Shepard sums) adds it explicitly.

use rayon::prelude::*;

/// Periodic wrapping of the domain along x and/or y. An axis is periodic on `[min, min + length)`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Periodicity {
    /// `(min, length)` of the periodic x interval, m.
    pub x: Option<(f64, f64)>,
    /// `(min, length)` of the periodic y interval, m.
    pub y: Option<(f64, f64)>,
}

impl Periodicity {
    pub const NONE: Periodicity = Periodicity { x: None, y: None };

    /// The minimum-image separation for a raw separation `(dx, dy)` of two positions inside
    /// the periodic box (so |dx| < length; [`Periodicity::wrap`] keeps them there), m.
    ///
    /// One compare-and-subtract per axis rather than `dx − L·round(dx/L)`: `round` is a libm
    /// call on baseline x86-64 and this runs for every candidate pair.
    #[inline]
    pub fn delta(&self, dx: f64, dy: f64) -> (f64, f64) {
        self.min_image().delta(dx, dy)
    }

    /// Wraps a position back into the periodic box, m.
    #[inline]
    pub fn wrap(&self, x: f64, y: f64) -> (f64, f64) {
        let [x, y] = Periodic::from(*self).wrap([x, y]);
        (x, y)
    }

    pub fn is_periodic(&self) -> bool {
        self.x.is_some() || self.y.is_some()
    }

    /// The minimum-image rule with the axes resolved once, for per-pair loops.
    pub fn min_image(&self) -> MinImage {
        MinImage::of(&[self.x, self.y])
    }
}

/// [`Periodicity::delta`] without an `Option` to test per pair: a non-periodic axis has period
/// 0, for which the compare-and-subtract is the identity. Written as selects so the compiler
/// emits no jump (on a non-periodic axis the comparison is a coin toss per pair).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinImage<const D: usize = 2> {
    l: [f64; D],
    half: [f64; D],
}

impl<const D: usize> MinImage<D> {
    /// The rule of periodic axes `axes` (`(min, length)` per periodic axis).
    pub fn of(axes: &Axes<D>) -> Self {
        let l = axes.map(|p| p.map_or(0.0, |(_, l)| l));
        Self {
            l,
            half: l.map(|l| 0.5 * l),
        }
    }

    /// The minimum-image separation of two positions inside the periodic box, m.
    #[inline(always)]
    pub fn delta_d(&self, d: [f64; D]) -> [f64; D] {
        std::array::from_fn(|i| select_image(d[i], self.l[i], self.half[i]))
    }

    /// x_a − x_b, m, by the minimum image only when some axis is periodic (`PER`): on a closed
    /// domain the pair loop does no image arithmetic at all.
    #[inline(always)]
    pub fn separation<const PER: bool>(&self, a: &[f64; D], b: &[f64; D]) -> [f64; D] {
        let d = std::array::from_fn(|i| a[i] - b[i]);
        if PER {
            self.delta_d(d)
        } else {
            d
        }
    }

    /// x_a − x_b (m) and r² (m²) of a listed pair, or `None` when r² ≥ `rad2` (the kernel's
    /// support radius squared, [`crate::sph::kernel::Kernel::radius2`]): the lists reach
    /// support + skin, and such pairs contribute exact zeros to every SPH sum (each term is a
    /// multiple of W or dW/dr, both zero from the support radius on), so skipping them leaves
    /// every sum bit-identical. `sqrt(fl(R²)) = R` in IEEE arithmetic and `sqrt` is monotone, so
    /// r² ≥ fl(R²) implies r ≥ R. A NaN r² is not skipped: it reaches the sums, where the run's
    /// checks name it.
    #[inline(always)]
    pub fn within<const PER: bool>(
        &self,
        rad2: f64,
        a: &[f64; D],
        b: &[f64; D],
    ) -> Option<([f64; D], f64)> {
        let d = self.separation::<PER>(a, b);
        let r2 = crate::sph::kernel::norm2(&d);
        if r2 >= rad2 {
            None
        } else {
            Some((d, r2))
        }
    }
}

impl MinImage<2> {
    /// The minimum-image separation of two positions inside the periodic box, m.
    #[inline(always)]
    pub fn delta(&self, dx: f64, dy: f64) -> (f64, f64) {
        (
            select_image(dx, self.l[0], self.half[0]),
            select_image(dy, self.l[1], self.half[1]),
        )
    }
}

/// Periodic axes of a scene in D dimensions (the dimension-generic form of [`Periodicity`]):
/// axis i is periodic on `[min, min + length)` when `axes[i]` is `Some((min, length))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periodic<const D: usize> {
    pub axes: Axes<D>,
}

impl<const D: usize> Default for Periodic<D> {
    fn default() -> Self {
        Self { axes: [None; D] }
    }
}

impl From<Periodicity> for Periodic<2> {
    fn from(p: Periodicity) -> Self {
        Self { axes: [p.x, p.y] }
    }
}

impl<const D: usize> Periodic<D> {
    /// No periodic axis.
    pub const NONE: Periodic<D> = Periodic { axes: [None; D] };

    /// The minimum-image separation of a raw separation inside the periodic box, m
    /// ([`Periodicity::delta`]).
    #[inline]
    pub fn delta(&self, d: [f64; D]) -> [f64; D] {
        self.min_image().delta_d(d)
    }

    /// Wraps a position back into the periodic box (each periodic axis into
    /// `[min, min + length)`), m.
    #[inline]
    pub fn wrap(&self, mut p: [f64; D]) -> [f64; D] {
        for (x, axis) in p.iter_mut().zip(self.axes.iter()) {
            if let Some((m, l)) = *axis {
                *x = m + (*x - m).rem_euclid(l);
                if *x >= m + l {
                    *x = m;
                }
            }
        }
        p
    }

    pub fn is_periodic(&self) -> bool {
        self.axes.iter().any(|a| a.is_some())
    }

    /// Whether axis `i` is periodic.
    pub fn periodic_along(&self, i: usize) -> bool {
        self.axes[i].is_some()
    }

    /// The minimum-image rule with the axes resolved once, for per-pair loops.
    pub fn min_image(&self) -> MinImage<D> {
        MinImage::of(&self.axes)
    }
}

#[inline(always)]
fn select_image(d: f64, l: f64, half: f64) -> f64 {
    let d = if d > half { d - l } else { d };
    if d < -half {
        d + l
    } else {
        d
    }
}

/// Neighbour lists in compressed sparse row form: the neighbours of particle `a` are
/// `indices[offsets[a]..offsets[a + 1]]`, in ascending index order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NeighbourList {
    pub offsets: Vec<u32>,
    pub indices: Vec<u32>,
}

impl NeighbourList {
    /// The neighbours of particle `a`.
    #[inline]
    pub fn of(&self, a: usize) -> &[u32] {
        &self.indices[self.offsets[a] as usize..self.offsets[a + 1] as usize]
    }

    /// Number of particles the list was built for.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of (directed) pairs.
    pub fn pairs(&self) -> usize {
        self.indices.len()
    }
}

/// A uniform grid of cells in D = 2 or 3 dimensions with particles binned by counting sort;
/// reusable across rebuilds so no allocation happens once the buffers have grown. Cells are
/// numbered with axis 0 fastest: c = i₀ + n₀(i₁ + n₁·i₂).
#[derive(Debug, Clone)]
pub struct CellGrid<const D: usize = 2> {
    origin: [f64; D],
    cell: f64,
    /// Side of the cells along each axis (≥ the binning radius), m.
    side: [f64; D],
    /// Whether each axis is periodic (the 3^D block wraps there).
    wrap: [bool; D],
    /// Period of each axis (0 on a closed one: the minimum image is then the identity), m.
    period: [f64; D],
    /// The binning radius squared: the lists' reach, m².
    reach2: f64,
    dims: [usize; D],
    /// `cell_start[c]..cell_start[c + 1]` indexes `sorted` for cell c.
    cell_start: Vec<u32>,
    /// Particle indices sorted by cell (stable: ascending index within a cell).
    sorted: Vec<u32>,
    /// Particles of the first group (index < split) in each cell: they lead the cell's slice.
    cell_first: Vec<u32>,
    cell_of: Vec<u32>,
    /// Index where the second group (fixed particles that need only first-group neighbours)
    /// starts; the particle count when there is one group.
    split: usize,
    /// Whether each group's particles are in cell order (cell index non-decreasing with
    /// particle index): the gather then emits ascending lists without sorting.
    ordered: bool,
    /// Whether every particle lies in its cell's box, as a periodic coordinate not yet wrapped
    /// into its period would not: then the search skips the cells of a block that lie wholly
    /// beyond a particle's reach ([`CellGrid::neighbours_of`]).
    boxed: bool,
    /// (reach + slack)², m²: a cell whose box is farther than this from a particle holds none of
    /// its neighbours; the slack covers the rounding of binning and of the cell faces.
    skip2: f64,
    /// Counting-sort cursors, kept to avoid allocating on every rebuild.
    fill: Vec<u32>,
    /// Per-chunk gather buffers (counts, indices, scratch), reused across rebuilds.
    chunks: Vec<ChunkBuf>,
}

impl<const D: usize> Default for CellGrid<D> {
    fn default() -> Self {
        Self {
            origin: [0.0; D],
            cell: 0.0,
            side: [0.0; D],
            wrap: [false; D],
            period: [0.0; D],
            reach2: 0.0,
            dims: [0; D],
            cell_start: Vec::new(),
            sorted: Vec::new(),
            cell_first: Vec::new(),
            cell_of: Vec::new(),
            split: 0,
            ordered: false,
            boxed: false,
            skip2: 0.0,
            fill: Vec::new(),
            chunks: Vec::new(),
        }
    }
}

/// One parallel chunk's output: neighbour counts per particle and their concatenated indices.
#[derive(Debug, Default, Clone)]
struct ChunkBuf {
    counts: Vec<u32>,
    idx: Vec<u32>,
    scratch: Vec<u32>,
    /// Whether `idx` has had its headroom (see [`HEADROOM`]).
    sized: bool,
}

/// Extra capacity, as a fraction of the first build's size, given once to the buffers that
/// grow with the number of candidates and neighbours. A weakly-compressible flow keeps its
/// density within a few per cent, so later builds stay inside it and a step allocates
/// nothing (`tests/no_alloc.rs`); a buffer that does outgrow it doubles as usual.
const HEADROOM: f64 = 0.5;

/// Reserves [`HEADROOM`] beyond the current length.
pub(crate) fn add_headroom(v: &mut Vec<u32>) {
    v.reserve((v.len() as f64 * HEADROOM) as usize);
}

/// Particles per parallel chunk when gathering neighbour lists (the lists do not depend on it):
/// small enough that the walls' lists of a small scene (336 in the 25² cavity) are shared
/// between threads.
const CHUNK: usize = 256;

/// Periodic axes as the dimension-generic grid takes them: `(min, length)` per periodic axis, m.
pub type Axes<const D: usize> = [Option<(f64, f64)>; D];

impl CellGrid<2> {
    /// Bins particles at `(x[i], y[i])` into cells of side ≥ `radius`; particles from `split`
    /// on form the second group. [`CellGrid::cell_order`] then gives the particles in cell order.
    pub fn bin(&mut self, x: &[f64], y: &[f64], radius: f64, per: &Periodicity, split: usize) {
        self.bin_in([x, y], radius, [per.x, per.y], split);
    }

    /// Builds the neighbour lists of all particles: pairs with separation r < `radius`
    /// (minimum image on periodic axes), self excluded, each list ascending.
    pub fn build(
        &mut self,
        x: &[f64],
        y: &[f64],
        radius: f64,
        per: &Periodicity,
        out: &mut NeighbourList,
    ) {
        self.build_split(x, y, radius, per, x.len(), out);
    }

    /// Like [`CellGrid::build`], for a scene whose particles from `split` on are fixed (walls)
    /// and interact only with the first group: their lists hold first-group neighbours only,
    /// the first group's lists hold both groups. Lists stay ascending; when each group is
    /// stored in cell order (see [`CellGrid::cell_order`]) they come out ascending without a
    /// per-particle sort.
    pub fn build_split(
        &mut self,
        x: &[f64],
        y: &[f64],
        radius: f64,
        per: &Periodicity,
        split: usize,
        out: &mut NeighbourList,
    ) {
        assert_eq!(x.len(), y.len(), "x and y must have equal length");
        self.build_split_in([x, y], radius, [per.x, per.y], split, out);
    }

    /// Cell row (along y) of particle `i` at the last binning.
    #[inline]
    pub fn row_of(&self, i: usize) -> usize {
        self.slab_of(i)
    }
}

impl<const D: usize> CellGrid<D> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Cells along each axis of the last build.
    pub fn dims(&self) -> [usize; D] {
        self.dims
    }

    /// Particle indices in cell order (a locality-preserving permutation).
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// The slab of particle `i` at the last binning: its cell's index along the last axis (the
    /// row along y in 2D, the plane along z in 3D). Neighbours lie in the same or an adjacent
    /// slab, which is what the half lists' stripes rely on.
    #[inline]
    pub fn slab_of(&self, i: usize) -> usize {
        let below: usize = self.dims[..D - 1].iter().product();
        self.cell_of[i] as usize / below
    }

    /// Whether the last binning found every group in cell order (lists then need no sort).
    pub fn is_ordered(&self) -> bool {
        self.ordered
    }

    /// `src`, one value per binned particle, into `dst` in the last binning's slot order:
    /// `dst[s] = src[i]` for the particle i the binning put in slot s (particles sorted by cell,
    /// ascending index within a cell). [`CellGrid::near_point`] reads positions laid out so:
    /// a cell's particles are then contiguous in memory rather than scattered by index.
    pub fn in_slot_order(&self, src: &[f64], dst: &mut Vec<f64>) {
        dst.clear();
        dst.extend(self.sorted.iter().map(|&i| src[i as usize]));
    }

    /// The particle the last binning put in slot `slot` (particles sorted by cell, ascending
    /// index within a cell).
    #[inline]
    pub fn particle_in_slot(&self, slot: usize) -> usize {
        self.sorted[slot] as usize
    }

    /// Appends to `out` the slots of the first-group particles of the last binning that lie
    /// closer than √`r2` to `point`, a point that need not be binned itself (the residual's
    /// fixed probes), by the minimum image `img` of the binning's periodic axes (taken only
    /// when `PER`: with every axis closed it is the identity). `slot_pos` are the binned
    /// positions in slot order ([`CellGrid::in_slot_order`]); the slots are appended in
    /// ascending order ([`CellGrid::particle_in_slot`] names their particles).
    /// `r2` must not exceed the binning radius squared: the 3^D block around the point's cell
    /// reaches one cell side, which is at least that radius. On a closed axis a point outside
    /// the binned box takes the nearest cell, which keeps every particle within the radius in
    /// the block; on a periodic axis the point must lie in the period (as wrapped positions
    /// do), else it is clamped to an end cell rather than wrapped and may miss neighbours.
    /// Nothing is appended before the first binning.
    pub fn near_point<const PER: bool>(
        &self,
        slot_pos: [&[f64]; D],
        point: [f64; D],
        r2: f64,
        img: &MinImage<D>,
        out: &mut Vec<u32>,
    ) {
        if self.cell_start.is_empty() {
            return;
        }
        // The cell as binning computes it (a coordinate below the origin saturates to 0).
        let mut c = 0usize;
        for axis in (0..D).rev() {
            let k = (((point[axis] - self.origin[axis]) / self.side[axis]) as usize)
                .min(self.dims[axis] - 1);
            c = c * self.dims[axis] + k;
        }
        // The block's first-group slots as runs: cells adjacent along axis 0 whose first group
        // fills them are contiguous in slot order and scanned as one. The block's cells ascend,
        // so the runs do.
        let (mut runs, mut n_runs, mut total) = ([(0usize, 0usize); 27], 0usize, 0);
        for &cell in Block::<D>::around(c, self.dims, self.wrap).cells() {
            let s = self.cell_start[cell] as usize;
            let e = s + self.cell_first[cell] as usize;
            match n_runs.checked_sub(1) {
                Some(last) if runs[last].1 == s => runs[last].1 = e,
                _ => {
                    runs[n_runs] = (s, e);
                    n_runs += 1;
                }
            }
            total += e - s;
        }
        // Every candidate's slot is written and the count advanced only for the ones within
        // the radius: no branch on the distance. (The scan compiles to scalar code, about 20
        // instructions a candidate on x86-64-v3, reading each run's positions contiguously.)
        let start = out.len();
        out.resize(start + total, 0);
        let mut len = start;
        for &(s, e) in &runs[..n_runs] {
            let xs: [&[f64]; D] = std::array::from_fn(|k| &slot_pos[k][s..e]);
            let buf = &mut out[len..len + (e - s)];
            let mut m = 0;
            for i in 0..e - s {
                let d = img.separation::<PER>(&point, &std::array::from_fn(|k| xs[k][i]));
                buf[m] = (s + i) as u32;
                m += usize::from(crate::sph::kernel::norm2(&d) < r2);
            }
            len += m;
        }
        out.truncate(len);
    }

    /// [`CellGrid::bin`] in D dimensions: positions `pos[axis][i]`, periodic axes `per`.
    pub fn bin_in(&mut self, pos: [&[f64]; D], radius: f64, per: Axes<D>, split: usize) {
        let n = pos[0].len();
        let (mut lo, mut hi) = ([f64::INFINITY; D], [f64::NEG_INFINITY; D]);
        for (axis, p) in pos.iter().enumerate() {
            for &v in p.iter() {
                lo[axis] = lo[axis].min(v);
                hi[axis] = hi[axis].max(v);
            }
        }
        if n == 0 {
            lo = [0.0; D];
            hi = [0.0; D];
        }
        let mut dims = [1usize; D];
        let mut boxed = true;
        for (axis, p) in per.into_iter().enumerate() {
            match p {
                Some((m, l)) => {
                    // A coordinate outside the period bins into an end cell it lies beyond.
                    boxed &= n == 0 || (lo[axis] >= m && hi[axis] <= m + l);
                    // Cells tile the period exactly; fewer than 3 would make the 3-cell block
                    // visit a cell twice, so small periods fall back to a single cell.
                    let k = (l / radius).floor() as usize;
                    dims[axis] = if k >= 3 { k } else { 1 };
                    lo[axis] = m;
                    hi[axis] = m + l;
                }
                None => {
                    let span = (hi[axis] - lo[axis]).max(0.0);
                    dims[axis] = ((span / radius).floor() as usize + 1).max(1);
                }
            }
        }
        // Guard against absurd grids (a particle flung far away): cap the cell count, coarsening
        // cells; correctness only needs cell side ≥ radius.
        const MAX_CELLS: usize = 1 << 26;
        while dims.iter().product::<usize>() > MAX_CELLS {
            for d in dims.iter_mut() {
                *d = (*d / 2).max(1);
            }
        }
        self.origin = lo;
        self.dims = dims;
        // Side actually used per axis (≥ radius).
        let mut side = [0.0; D];
        for axis in 0..D {
            let even = (hi[axis] - lo[axis]) / dims[axis] as f64;
            side[axis] = if per[axis].is_some() {
                even
            } else {
                radius.max(even)
            };
        }
        self.cell = side.iter().copied().fold(f64::INFINITY, f64::min);
        // Rounding of x − origin, of its quotient by the side and of the faces origin + i·side:
        // a few ulps of the largest coordinate; 10⁻⁹ of the reach besides.
        let mag = (0..D)
            .map(|k| lo[k].abs().max((lo[k] + dims[k] as f64 * side[k]).abs()))
            .fold(0.0, f64::max);
        let slack = 64.0 * f64::EPSILON * mag + 1e-9 * radius;
        self.skip2 = (radius + slack) * (radius + slack);
        self.boxed = boxed;
        self.side = side;
        self.wrap = per.map(|p| p.is_some());
        self.period = per.map(|p| p.map_or(0.0, |(_, l)| l));
        self.reach2 = radius * radius;
        let ncell: usize = dims.iter().product();
        self.cell_of.resize(n, 0);
        let cell_of = &mut self.cell_of;
        // Tasks of ≥ 2 048 particles: a particle's cell is a few operations, and a smaller
        // task costs more to hand out than its work.
        cell_of
            .par_iter_mut()
            .enumerate()
            .with_min_len(2048)
            .for_each(|(i, c)| {
                // Axis D−1 outermost: c = ((i_{D−1})·n_{D−2} + …)·n₀ + i₀.
                let mut idx = 0usize;
                for axis in (0..D).rev() {
                    let k = (((pos[axis][i] - lo[axis]) / side[axis]) as usize).min(dims[axis] - 1);
                    idx = idx * dims[axis] + k;
                }
                *c = idx as u32;
            });
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        for &c in self.cell_of.iter() {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.cell_start[..ncell]);
        let split = split.min(n);
        self.split = split;
        self.cell_first.clear();
        self.cell_first.resize(ncell, 0);
        let mut ordered = true;
        for (i, &c) in self.cell_of.iter().enumerate() {
            if i > 0 && i != split && c < self.cell_of[i - 1] {
                ordered = false;
            }
            if i < split {
                self.cell_first[c as usize] += 1;
            }
            let slot = &mut self.fill[c as usize];
            self.sorted[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.ordered = ordered;
    }

    /// [`CellGrid::build_split`] in D dimensions: positions `pos[axis][i]`, periodic axes `per`.
    pub fn build_split_in(
        &mut self,
        pos: [&[f64]; D],
        radius: f64,
        per: Axes<D>,
        split: usize,
        out: &mut NeighbourList,
    ) {
        let n = pos[0].len();
        assert!(
            pos.iter().all(|p| p.len() == n),
            "every coordinate array must have the same length"
        );
        self.bin_in(pos, radius, per, split);
        self.lists_from(pos, 0, out);
    }

    /// Appends to `out` the neighbours of particle `a` at the last binning (positions `pos`,
    /// the ones binned): the particles closer than the binning radius, by the minimum image,
    /// self excluded, in ascending index order; a first-group particle's list holds both
    /// groups, a second-group particle's the first group only. `scratch` is where candidates
    /// are sorted when the particles are not in cell order. What [`CellGrid::lists_from`]
    /// stores as a's list, one particle at a time (the half lists gather through it).
    #[inline]
    pub fn neighbours_of(
        &self,
        pos: [&[f64]; D],
        a: usize,
        out: &mut Vec<u32>,
        scratch: &mut Vec<u32>,
    ) {
        let (l, r2) = (self.period, self.reach2);
        let half = l.map(|l| 0.5 * l);
        // Candidates go straight into `out` when they come out ascending, else via scratch.
        let list: &mut Vec<u32> = if self.ordered {
            out
        } else {
            scratch.clear();
            scratch
        };
        let c = self.cell_of[a] as usize;
        let block = Block::<D>::around(c, self.dims, self.wrap);
        let xa: [f64; D] = std::array::from_fn(|k| pos[k][a]);
        // Per axis, a's distance to the faces of its cell: no particle of the cell below (at
        // offset −1, slot 0), of its own (slot 1) or of the cell above (slot 2) is nearer along
        // that axis, by the minimum image too (the other images are a period away, ≥ 2 cells
        // of side ≥ reach on a periodic axis of ≥ 3 cells). A cell whose box lies beyond the
        // reach is skipped: in 3D about a quarter of the candidates (the corner cells are out
        // of reach half the time, the edge ones a fifth), none of them a neighbour, so the
        // lists are those of the whole block. NaN coordinates give NaN gaps and skip nothing.
        // In 2D only the four corner cells can be skipped, a tenth of the candidates: fewer
        // instructions than the gaps and tests cost (cachegrind, 2D dam break, with the test
        // inside the cell loops: +13 % in the search), so the skip is 3D's alone (there −34 %
        // on a 22³ Beltrami box).
        let skip = D == 3 && self.boxed;
        let mut gap = [[0.0f64; 3]; D];
        if skip {
            for (k, g) in gap.iter_mut().enumerate() {
                let face = self.origin[k] + block.centre[k] as f64 * self.side[k];
                *g = [
                    (xa[k] - face).max(0.0),
                    0.0,
                    (face + self.side[k] - xa[k]).max(0.0),
                ];
            }
        }
        let skip2 = self.skip2;
        let beyond = |i: usize| {
            let off = &block.off[i];
            let mut d2 = 0.0;
            for k in 0..D {
                let g = gap[k][off[k] as usize];
                d2 += g * g;
            }
            d2 > skip2
        };
        // The cells to visit, chosen before the candidate loops so that those stay as tight
        // as without the skip.
        let (mut cells, mut n_cells) = ([0usize; 27], 0);
        for (i, &cell) in block.cells().iter().enumerate() {
            cells[n_cells] = cell;
            n_cells += usize::from(!(skip && beyond(i)));
        }
        let cells = &cells[..n_cells];
        // Branch-free append: every candidate is written, the length advances only for a
        // neighbour (about 1 candidate in 3 is one: a test would mispredict).
        let visit = |range: &[u32], list: &mut Vec<u32>| {
            let base = list.len();
            list.resize(base + range.len(), 0);
            let mut len = base;
            for &b in range {
                let bu = b as usize;
                let d = select_image(xa[0] - pos[0][bu], l[0], half[0]);
                let mut d2 = d * d;
                for k in 1..D {
                    let d = select_image(xa[k] - pos[k][bu], l[k], half[k]);
                    d2 += d * d;
                }
                list[len] = b;
                len += ((d2 < r2) & (bu != a)) as usize;
            }
            list.truncate(len);
        };
        // First group, then (for first-group particles) the second group, each over the
        // block's cells in ascending cell order.
        for &cell in cells {
            let s = self.cell_start[cell] as usize;
            visit(&self.sorted[s..s + self.cell_first[cell] as usize], list);
        }
        if a < self.split {
            for &cell in cells {
                let s = self.cell_start[cell] as usize + self.cell_first[cell] as usize;
                let e = self.cell_start[cell + 1] as usize;
                visit(&self.sorted[s..e], list);
            }
        }
        if !self.ordered {
            scratch.sort_unstable();
            out.extend_from_slice(scratch);
        }
    }

    /// Builds into `out` the neighbour lists ([`CellGrid::neighbours_of`]) of the particles
    /// from `from` on at the last binning (positions `pos`, the ones binned); the lists of the
    /// particles before `from` are left empty (a fluid scene whose half lists hold the fluid's
    /// neighbours needs only the walls' lists). In parallel over fixed chunks of the particles
    /// from `from` on, concatenated in particle order: the same lists on any number of threads.
    pub fn lists_from(&mut self, pos: [&[f64]; D], from: usize, out: &mut NeighbourList) {
        let n = pos[0].len();
        assert_eq!(n, self.cell_of.len(), "positions must be the ones binned");
        let from = from.min(n);
        let mut chunks = std::mem::take(&mut self.chunks);
        chunks.resize_with((n - from).div_ceil(CHUNK), ChunkBuf::default);
        let grid = &*self;
        chunks.par_iter_mut().enumerate().for_each(|(ci, buf)| {
            let start = from + ci * CHUNK;
            let end = (start + CHUNK).min(n);
            let ChunkBuf {
                counts,
                idx,
                scratch,
                sized,
            } = buf;
            counts.clear();
            idx.clear();
            for a in start..end {
                let before = idx.len();
                grid.neighbours_of(pos, a, idx, scratch);
                counts.push((idx.len() - before) as u32);
            }
            if !*sized {
                add_headroom(idx);
                add_headroom(scratch);
                *sized = true;
            }
        });

        out.offsets.clear();
        out.offsets.reserve(n + 1);
        out.offsets.resize(from + 1, 0);
        let first = out.indices.capacity() == 0;
        out.indices.clear();
        let mut acc = 0u32;
        for buf in &chunks {
            for &c in &buf.counts {
                acc += c;
                out.offsets.push(acc);
            }
            out.indices.extend_from_slice(&buf.idx);
        }
        if first {
            add_headroom(&mut out.indices);
        }
        self.chunks = chunks;
    }
}

/// The (up to) 3^D block of cells around a cell, in ascending cell index: each axis's (up to
/// three) indices are sorted after periodic wrapping, and the last axis is outermost, so a
/// group stored in cell order is visited in index order. Each cell's offset from the centre
/// cell along each axis (−1, 0, +1; 0 on an axis of one cell) lets a search skip cells that lie
/// wholly beyond its reach ([`CellGrid::neighbours_of`]).
struct Block<const D: usize> {
    cells: [usize; 27],
    /// `off[i][k]` + 1: cell i's offset along axis k, shifted to 0, 1, 2 (axes ≥ D unused).
    off: [[u8; 3]; 27],
    /// The centre cell's index along each axis.
    centre: [usize; D],
    len: usize,
}

impl<const D: usize> Block<D> {
    #[inline]
    fn around(c: usize, dims: [usize; D], wrap: [bool; D]) -> Self {
        let axis = |i: usize, n: usize, periodic: bool| {
            let mut v = [(0usize, 1u8); 3];
            let mut k = 0;
            if n == 1 {
                // A single cell on this axis (periodic or not): visit it once.
                return (v, 1);
            }
            for o in -1isize..=1 {
                if let Some(j) = wrap_axis(i as isize + o, n, periodic) {
                    v[k] = (j, (o + 1) as u8);
                    k += 1;
                }
            }
            v[..k].sort_unstable();
            (v, k)
        };
        let mut per_axis = [([(0usize, 1u8); 3], 0usize); D];
        let mut centre = [0usize; D];
        let mut rest = c;
        for (k, (slot, i)) in per_axis.iter_mut().zip(centre.iter_mut()).enumerate() {
            *i = rest % dims[k];
            *slot = axis(*i, dims[k], wrap[k]);
            rest /= dims[k];
        }
        // Odometer with axis 0 fastest: ascending cell index.
        let mut cells = [0usize; 27];
        let mut off = [[1u8; 3]; 27];
        let mut len = 0;
        let mut at = [0usize; D];
        'all: loop {
            let mut idx = 0;
            for k in (0..D).rev() {
                let (j, o) = per_axis[k].0[at[k]];
                idx = idx * dims[k] + j;
                off[len][k] = o;
            }
            cells[len] = idx;
            len += 1;
            for k in 0..D {
                at[k] += 1;
                if at[k] < per_axis[k].1 {
                    continue 'all;
                }
                at[k] = 0;
            }
            break;
        }
        Self {
            cells,
            off,
            centre,
            len,
        }
    }

    #[inline]
    fn cells(&self) -> &[usize] {
        &self.cells[..self.len]
    }
}

#[inline]
fn wrap_axis(i: isize, n: usize, periodic: bool) -> Option<usize> {
    let n = n as isize;
    if i >= 0 && i < n {
        Some(i as usize)
    } else if periodic {
        Some(i.rem_euclid(n) as usize)
    } else {
        None
    }
}

/// The O(N²) reference search in D dimensions (positions `pos[axis][i]`, periodic axes `per`,
/// minimum image), which the cell grid is tested against.
pub fn brute_force_in<const D: usize>(
    pos: [&[f64]; D],
    radius: f64,
    per: Axes<D>,
) -> NeighbourList {
    let n = pos[0].len();
    let r2 = radius * radius;
    let l = per.map(|p| p.map_or(0.0, |(_, l)| l));
    let mut out = NeighbourList {
        offsets: vec![0],
        indices: Vec::new(),
    };
    for a in 0..n {
        for b in 0..n {
            if a == b {
                continue;
            }
            let d2: f64 = (0..D)
                .map(|k| select_image(pos[k][a] - pos[k][b], l[k], 0.5 * l[k]).powi(2))
                .sum();
            if d2 < r2 {
                out.indices.push(b as u32);
            }
        }
        out.offsets.push(out.indices.len() as u32);
    }
    out
}

/// The O(N²) reference search the cell grid is tested against (2D: [`brute_force_in`]).
pub fn brute_force(x: &[f64], y: &[f64], radius: f64, per: &Periodicity) -> NeighbourList {
    brute_force_in([x, y], radius, [per.x, per.y])
}
