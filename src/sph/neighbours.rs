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

    /// The minimum-image separation for a raw separation `(dx, dy)`, m.
    #[inline]
    pub fn delta(&self, mut dx: f64, mut dy: f64) -> (f64, f64) {
        if let Some((_, l)) = self.x {
            dx -= l * (dx / l).round();
        }
        if let Some((_, l)) = self.y {
            dy -= l * (dy / l).round();
        }
        (dx, dy)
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
    cell_of: Vec<u32>,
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

    /// Bins particles at `(x[i], y[i])` into cells of side ≥ `radius`.
    fn bin(&mut self, x: &[f64], y: &[f64], radius: f64, per: &Periodicity) {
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
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.fill[c as usize];
            self.sorted[*slot as usize] = i as u32;
            *slot += 1;
        }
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
        let n = x.len();
        assert_eq!(n, y.len(), "x and y must have equal length");
        self.bin(x, y, radius, per);
        let r2 = radius * radius;
        let dims = self.dims;
        let wrap = [per.x.is_some(), per.y.is_some()];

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
            } = buf;
            counts.clear();
            idx.clear();
            for a in start..end {
                scratch.clear();
                let c = grid.cell_of[a] as usize;
                let (cx, cy) = ((c % dims[0]) as isize, (c / dims[0]) as isize);
                for oy in -1isize..=1 {
                    let Some(ny) = wrap_axis(cy + oy, dims[1], wrap[1]) else {
                        continue;
                    };
                    for ox in -1isize..=1 {
                        let Some(nx) = wrap_axis(cx + ox, dims[0], wrap[0]) else {
                            continue;
                        };
                        // A periodic axis with one cell: visit it once, not three times.
                        if (dims[0] == 1 && ox != 0) || (dims[1] == 1 && oy != 0) {
                            continue;
                        }
                        let cell = ny * dims[0] + nx;
                        let s = grid.cell_start[cell] as usize;
                        let e = grid.cell_start[cell + 1] as usize;
                        for &b in &grid.sorted[s..e] {
                            let bu = b as usize;
                            if bu == a {
                                continue;
                            }
                            let (dx, dy) = per.delta(x[a] - x[bu], y[a] - y[bu]);
                            if dx * dx + dy * dy < r2 {
                                scratch.push(b);
                            }
                        }
                    }
                }
                scratch.sort_unstable();
                counts.push(scratch.len() as u32);
                idx.extend_from_slice(scratch);
            }
        });

        out.offsets.clear();
        out.offsets.reserve(n + 1);
        out.offsets.push(0);
        out.indices.clear();
        let mut acc = 0u32;
        for buf in &chunks {
            for &c in &buf.counts {
                acc += c;
                out.offsets.push(acc);
            }
            out.indices.extend_from_slice(&buf.idx);
        }
        self.chunks = chunks;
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
