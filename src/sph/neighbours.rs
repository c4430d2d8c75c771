//! Cell-linked-list neighbour search producing flat CSR neighbour lists.
//!
//! Particles are binned into square cells of side ≥ the cut-off radius by a counting sort; each
//! particle then gathers the candidates of its 3×3 block of cells. Lists are built in parallel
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
    pub fn wrap(&self, mut x: f64, mut y: f64) -> (f64, f64) {
        if let Some((m, l)) = self.x {
            x = m + (x - m).rem_euclid(l);
            if x >= m + l {
                x = m;
            }
        }
        if let Some((m, l)) = self.y {
            y = m + (y - m).rem_euclid(l);
            if y >= m + l {
                y = m;
            }
        }
        (x, y)
    }

    pub fn is_periodic(&self) -> bool {
        self.x.is_some() || self.y.is_some()
    }

    /// The minimum-image rule with the axes resolved once, for per-pair loops.
    pub fn min_image(&self) -> MinImage {
        let l = [
            self.x.map_or(0.0, |(_, l)| l),
            self.y.map_or(0.0, |(_, l)| l),
        ];
        MinImage {
            l,
            half: [0.5 * l[0], 0.5 * l[1]],
        }
    }
}

/// [`Periodicity::delta`] without an `Option` to test per pair: a non-periodic axis has period
/// 0, for which the compare-and-subtract is the identity. Written as selects so the compiler
/// emits no jump (on a non-periodic axis the comparison is a coin toss per pair).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinImage {
    l: [f64; 2],
    half: [f64; 2],
}

impl MinImage {
    /// The minimum-image separation of two positions inside the periodic box, m.
    #[inline(always)]
    pub fn delta(&self, dx: f64, dy: f64) -> (f64, f64) {
        (
            select_image(dx, self.l[0], self.half[0]),
            select_image(dy, self.l[1], self.half[1]),
        )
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

/// A uniform grid of cells with particles binned by counting sort; reusable across rebuilds so
/// no allocation happens once the buffers have grown.
#[derive(Debug, Default, Clone)]
pub struct CellGrid {
    origin: [f64; 2],
    cell: f64,
    dims: [usize; 2],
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
    /// Counting-sort cursors, kept to avoid allocating on every rebuild.
    fill: Vec<u32>,
    /// Per-chunk gather buffers (counts, indices, scratch), reused across rebuilds.
    chunks: Vec<ChunkBuf>,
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
fn add_headroom(v: &mut Vec<u32>) {
    v.reserve((v.len() as f64 * HEADROOM) as usize);
}

/// Particles per parallel chunk when gathering neighbour lists.
const CHUNK: usize = 512;

impl CellGrid {
    pub fn new() -> Self {
        Self::default()
    }

    /// Cells along x and y of the last build.
    pub fn dims(&self) -> [usize; 2] {
        self.dims
    }

    /// Particle indices in cell order (a locality-preserving permutation).
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// Cell row (along y) of particle `i` at the last binning.
    #[inline]
    pub fn row_of(&self, i: usize) -> usize {
        self.cell_of[i] as usize / self.dims[0]
    }

    /// Whether the last binning found every group in cell order (lists then need no sort).
    pub fn is_ordered(&self) -> bool {
        self.ordered
    }

    /// Bins particles at `(x[i], y[i])` into cells of side ≥ `radius`; particles from `split`
    /// on form the second group. [`CellGrid::cell_order`] then gives the particles in cell order.
    pub fn bin(&mut self, x: &[f64], y: &[f64], radius: f64, per: &Periodicity, split: usize) {
        let n = x.len();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for i in 0..n {
            lo[0] = lo[0].min(x[i]);
            lo[1] = lo[1].min(y[i]);
            hi[0] = hi[0].max(x[i]);
            hi[1] = hi[1].max(y[i]);
        }
        if n == 0 {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let mut dims = [1usize; 2];
        for (axis, p) in [per.x, per.y].into_iter().enumerate() {
            match p {
                Some((m, l)) => {
                    // Cells tile the period exactly; fewer than 3 would make the 3×3 block visit a
                    // cell twice, so small periods fall back to a single cell on that axis.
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
        while dims[0] * dims[1] > MAX_CELLS {
            for d in dims.iter_mut() {
                *d = (*d / 2).max(1);
            }
        }
        self.origin = lo;
        self.dims = dims;
        // Side actually used per axis (≥ radius).
        let side = [
            if per.x.is_some() {
                (hi[0] - lo[0]) / dims[0] as f64
            } else {
                radius.max((hi[0] - lo[0]) / dims[0] as f64)
            },
            if per.y.is_some() {
                (hi[1] - lo[1]) / dims[1] as f64
            } else {
                radius.max((hi[1] - lo[1]) / dims[1] as f64)
            },
        ];
        self.cell = side[0].min(side[1]);
        let ncell = dims[0] * dims[1];
        self.cell_of.resize(n, 0);
        let cell_of = &mut self.cell_of;
        cell_of.par_iter_mut().enumerate().for_each(|(i, c)| {
            let cx = (((x[i] - lo[0]) / side[0]) as usize).min(dims[0] - 1);
            let cy = (((y[i] - lo[1]) / side[1]) as usize).min(dims[1] - 1);
            *c = (cy * dims[0] + cx) as u32;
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
        let n = x.len();
        assert_eq!(n, y.len(), "x and y must have equal length");
        self.bin(x, y, radius, per, split);
        let split = self.split;
        let r2 = radius * radius;
        let dims = self.dims;
        let wrap = [per.x.is_some(), per.y.is_some()];
        let ordered = self.ordered;
        let img = per.min_image();

        let mut chunks = std::mem::take(&mut self.chunks);
        chunks.resize_with(n.div_ceil(CHUNK), ChunkBuf::default);
        let grid = &*self;
        chunks.par_iter_mut().enumerate().for_each(|(ci, buf)| {
            let start = ci * CHUNK;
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
                // Candidates go straight into idx when they come out ascending, else via scratch.
                let list: &mut Vec<u32> = if ordered { idx } else { scratch };
                if !ordered {
                    list.clear();
                }
                let c = grid.cell_of[a] as usize;
                let block = Block::around(c, dims, wrap);
                let (xa, ya) = (x[a], y[a]);
                // Branch-free append: every candidate is written, the length advances only
                // for a neighbour (about 1 candidate in 3 is one: a test would mispredict).
                let visit = |range: &[u32], list: &mut Vec<u32>| {
                    let base = list.len();
                    list.resize(base + range.len(), 0);
                    let mut len = base;
                    for &b in range {
                        let bu = b as usize;
                        let (dx, dy) = img.delta(xa - x[bu], ya - y[bu]);
                        list[len] = b;
                        len += ((dx * dx + dy * dy < r2) & (bu != a)) as usize;
                    }
                    list.truncate(len);
                };
                // First group, then (for first-group particles) the second group, each over
                // the block's cells in ascending cell order.
                for cell in block.cells() {
                    let s = grid.cell_start[cell] as usize;
                    visit(&grid.sorted[s..s + grid.cell_first[cell] as usize], list);
                }
                if a < split {
                    for cell in block.cells() {
                        let s = grid.cell_start[cell] as usize + grid.cell_first[cell] as usize;
                        let e = grid.cell_start[cell + 1] as usize;
                        visit(&grid.sorted[s..e], list);
                    }
                }
                if ordered {
                    counts.push((idx.len() - before) as u32);
                } else {
                    scratch.sort_unstable();
                    counts.push(scratch.len() as u32);
                    idx.extend_from_slice(scratch);
                }
            }
            if !*sized {
                add_headroom(idx);
                add_headroom(scratch);
                *sized = true;
            }
        });

        out.offsets.clear();
        out.offsets.reserve(n + 1);
        out.offsets.push(0);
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

/// The (up to) 3×3 block of cells around a cell, in ascending cell index: rows and columns are
/// sorted after periodic wrapping, so a group stored in cell order is visited in index order.
struct Block {
    rows: [usize; 3],
    cols: [usize; 3],
    nr: usize,
    nc: usize,
    width: usize,
}

impl Block {
    #[inline]
    fn around(c: usize, dims: [usize; 2], wrap: [bool; 2]) -> Self {
        let axis = |i: usize, n: usize, periodic: bool| {
            let mut v = [0usize; 3];
            let mut k = 0;
            if n == 1 {
                // A single cell on this axis (periodic or not): visit it once.
                v[0] = 0;
                return (v, 1);
            }
            for o in -1isize..=1 {
                if let Some(j) = wrap_axis(i as isize + o, n, periodic) {
                    v[k] = j;
                    k += 1;
                }
            }
            v[..k].sort_unstable();
            (v, k)
        };
        let (cols, nc) = axis(c % dims[0], dims[0], wrap[0]);
        let (rows, nr) = axis(c / dims[0], dims[1], wrap[1]);
        Self {
            rows,
            cols,
            nr,
            nc,
            width: dims[0],
        }
    }

    #[inline]
    fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        self.rows[..self.nr].iter().flat_map(move |&r| {
            self.cols[..self.nc]
                .iter()
                .map(move |&c| r * self.width + c)
        })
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

/// The O(N²) reference search the cell grid is tested against.
pub fn brute_force(x: &[f64], y: &[f64], radius: f64, per: &Periodicity) -> NeighbourList {
    let n = x.len();
    let r2 = radius * radius;
    let mut out = NeighbourList {
        offsets: vec![0],
        indices: Vec::new(),
    };
    for a in 0..n {
        for b in 0..n {
            if a == b {
                continue;
            }
            let (dx, dy) = per.delta(x[a] - x[b], y[a] - y[b]);
            if dx * dx + dy * dy < r2 {
                out.indices.push(b as u32);
            }
        }
        out.offsets.push(out.indices.len() as u32);
    }
    out
}
