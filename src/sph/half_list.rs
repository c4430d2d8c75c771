//! Half neighbour lists: each interacting pair of the first group visited once, with both
//! particles updated, in an order that is deterministic and independent of the thread count.
//!
//! A gather loop evaluates every pair twice, once from each side. Pair terms of SPH are
//! symmetric or antisymmetric in (a, b) (Monaghan 2005, §2.3: the forms that conserve momentum),
//! so a sweep can evaluate a pair once and add its contribution to both particles — about half
//! the kernel evaluations, distances and divisions — at the price of writes to the neighbour.
//!
//! Parallel writes to neighbours are kept race-free and reproducible by *stripes*: the first
//! group's particles are stored in cell order (cells of side ≥ the list's reach, numbered with
//! the last axis outermost, see
//! [`CellGrid::cell_order`](super::neighbours::CellGrid::cell_order)), and stripes are runs of
//! whole cell rows in 2D, whole cell planes along z in 3D
//! ([`CellGrid::slab_of`](super::neighbours::CellGrid::slab_of)), so a neighbour of a particle
//! lies in its own stripe or the next (except across a periodic boundary of the last axis). Each particle a keeps:
//! - *near* neighbours: b > a in stripe s(a) or s(a) + 1 — the pair is evaluated here only,
//!   both a and b are updated;
//! - *far* neighbours: first-group b with |s(b) − s(a)| ≥ 2 (pairs across a periodic y boundary)
//!   — evaluated from both sides, each side updating itself only;
//! - *second-group* neighbours (walls, indices ≥ split) — a updates itself only.
//!
//! A sweep runs the even stripes in parallel, then the odd ones: stripe s writes only to
//! stripes s and s + 1, so stripes of one colour touch disjoint particles. Every particle
//! receives its contributions in one fixed order (stripe order within a colour, colour 0 then
//! 1, ascending particle within a stripe), whatever the number of threads.

use super::neighbours::NeighbourList;
use rayon::prelude::*;

/// Half lists of the first group `0..split` of a [`NeighbourList`], with their stripes.
#[derive(Debug, Default, Clone)]
pub struct HalfList {
    /// Particle a's near, far and wall neighbours are `idx[seg[a][0]..seg[a][1]]`,
    /// `idx[seg[a][1]..seg[a][2]]`, `idx[seg[a][2]..seg[a][3]]`.
    seg: Vec<[u32; 4]>,
    idx: Vec<u32>,
    /// Stripe s holds particles `bounds[s]..bounds[s + 1]`; the last entry is `split`.
    bounds: Vec<usize>,
    /// Stripe of each first-group particle (scratch of the build).
    stripe: Vec<u32>,
    /// Per-chunk build buffers, reused across rebuilds.
    chunks: Vec<(Vec<[u32; 3]>, Vec<u32>)>,
}

/// Particles per stripe aimed at (a stripe always holds whole cell rows, so it may hold more):
/// small enough for a few stripes per thread and colour, large enough that a stripe's work
/// outweighs the cost of a rayon task.
const STRIPE_TARGET: usize = 256;
/// Particles per parallel chunk of the build.
const CHUNK: usize = 1024;
/// Below this many particles a sweep runs on the calling thread (same order, same result).
const PAR_MIN: usize = 2048;

impl HalfList {
    pub fn new() -> Self {
        Self::default()
    }

    /// Rebuilds from the full lists `nl` (ascending, as [`CellGrid::build_split`] makes them)
    /// for the first `split` particles, whose cell rows are `row(a)`. Returns `false`, leaving
    /// the list empty, when rows are not non-decreasing in particle index (particles not in
    /// cell order): stripes would not bound the reach of a pair, and the caller should gather.
    ///
    /// [`CellGrid::build_split`]: super::neighbours::CellGrid::build_split
    pub fn build(
        &mut self,
        nl: &NeighbourList,
        split: usize,
        row: impl Fn(usize) -> usize,
    ) -> bool {
        self.seg.clear();
        self.idx.clear();
        self.bounds.clear();
        self.stripe.clear();
        // Stripes: close one at a row change once it holds STRIPE_TARGET particles.
        self.bounds.push(0);
        let mut prev = 0usize;
        for a in 0..split {
            let r = row(a);
            if a > 0 && r < prev {
                self.bounds.clear();
                return false;
            }
            let start = *self.bounds.last().unwrap_or(&0);
            if a > 0 && r != prev && a - start >= STRIPE_TARGET {
                self.bounds.push(a);
            }
            self.stripe.push((self.bounds.len() - 1) as u32);
            prev = r;
        }
        self.bounds.push(split);

        let mut chunks = std::mem::take(&mut self.chunks);
        chunks.resize_with(split.div_ceil(CHUNK), Default::default);
        let stripe = &self.stripe;
        chunks
            .par_iter_mut()
            .enumerate()
            .for_each(|(ci, (segs, idx))| {
                segs.clear();
                idx.clear();
                for a in ci * CHUNK..((ci + 1) * CHUNK).min(split) {
                    let sa = stripe[a];
                    let list = nl.of(a);
                    // Near: b > a within the next stripe (a prefix of the ascending fluid part
                    // above a). Far: fluid b two or more stripes away, either side.
                    let near = list.iter().filter(|&&b| {
                        (b as usize) > a && (b as usize) < split && stripe[b as usize] <= sa + 1
                    });
                    let n0 = idx.len();
                    idx.extend(near);
                    let n1 = idx.len();
                    idx.extend(list.iter().filter(|&&b| {
                        let b = b as usize;
                        b < split && stripe[b].abs_diff(sa) >= 2
                    }));
                    let n2 = idx.len();
                    idx.extend(list.iter().filter(|&&b| b as usize >= split));
                    let n3 = idx.len();
                    segs.push([(n1 - n0) as u32, (n2 - n1) as u32, (n3 - n2) as u32]);
                }
            });
        let mut at = 0u32;
        for (segs, idx) in &chunks {
            for s in segs {
                let a = [at, at + s[0], at + s[0] + s[1], at + s[0] + s[1] + s[2]];
                self.seg.push(a);
                at = a[3];
            }
            self.idx.extend_from_slice(idx);
        }
        self.chunks = chunks;
        true
    }

    /// Number of first-group particles the list covers (0 when the last build failed).
    pub fn len(&self) -> usize {
        self.seg.len()
    }

    pub fn is_empty(&self) -> bool {
        self.seg.is_empty()
    }

    /// Stripes of the last build.
    pub fn stripes(&self) -> usize {
        self.bounds.len().saturating_sub(1)
    }

    /// Near neighbours of a (b > a, updated by a's pass).
    #[inline]
    pub fn near(&self, a: usize) -> &[u32] {
        let s = self.seg[a];
        &self.idx[s[0] as usize..s[1] as usize]
    }

    /// Far first-group neighbours of a (gathered from both sides).
    #[inline]
    pub fn far(&self, a: usize) -> &[u32] {
        let s = self.seg[a];
        &self.idx[s[1] as usize..s[2] as usize]
    }

    /// Second-group (wall) neighbours of a.
    #[inline]
    pub fn second(&self, a: usize) -> &[u32] {
        let s = self.seg[a];
        &self.idx[s[2] as usize..s[3] as usize]
    }

    /// Pairs evaluated by one sweep (near once, far twice, second-group once).
    pub fn pair_evaluations(&self) -> usize {
        self.idx.len()
    }

    /// Calls `f(a, window, offset)` for every first-group particle a, where `window` is the
    /// slice of `data` (indexed by particle, `data[i]` at `window[i − offset]`) holding a's stripe
    /// and the next one: everything a near pair of a may write. Even stripes run in parallel,
    /// then odd ones; the order of writes to any element is fixed (see the module docs).
    pub fn sweep<T, F>(&self, data: &mut [T], f: &F)
    where
        T: Send,
        F: Fn(usize, &mut [T], usize) + Sync,
    {
        let ns = self.stripes();
        assert_eq!(
            data.len(),
            self.len(),
            "sweep data must cover the first group"
        );
        let parallel = self.len() >= PAR_MIN && rayon::current_num_threads() > 1;
        for colour in 0..2 {
            if colour >= ns {
                break;
            }
            // Skip the particles before the colour's first stripe.
            let base = self.bounds[colour];
            let (_, rest) = data.split_at_mut(base);
            self.colour(colour, ns, rest, base, parallel, f);
        }
    }

    /// Runs stripes `first, first + 2, …` (< `ns`) over `data` (which starts at particle `base`).
    fn colour<T, F>(&self, first: usize, ns: usize, data: &mut [T], base: usize, par: bool, f: &F)
    where
        T: Send,
        F: Fn(usize, &mut [T], usize) + Sync,
    {
        let count = (ns - first).div_ceil(2);
        if count == 0 {
            return;
        }
        if count == 1 || !par {
            let mut s = first;
            let mut data = data;
            let mut base = base;
            while s < ns {
                let end = self.bounds[(s + 2).min(ns)];
                let (win, rest) = data.split_at_mut(end - base);
                for a in self.bounds[s]..self.bounds[s + 1] {
                    f(a, win, base);
                }
                let next = self.bounds[(s + 2).min(ns)];
                // `rest` starts at `end`, which is the next stripe of this colour.
                data = rest;
                base = next;
                s += 2;
            }
            return;
        }
        // Split between stripe `mid` (first of the right half) and the one before it: the
        // left half's windows end at bounds[mid] at most.
        let mid = first + 2 * (count / 2);
        let (left, right) = data.split_at_mut(self.bounds[mid] - base);
        let mid_base = self.bounds[mid];
        rayon::join(
            || self.colour(first, mid, left, base, par, f),
            || self.colour(mid, ns, right, mid_base, par, f),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::neighbours::{CellGrid, Periodicity};

    fn lattice(n: usize, jitter: f64) -> (Vec<f64>, Vec<f64>) {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for j in 0..n {
            for i in 0..n {
                x.push((i as f64 + 0.5 + jitter * rnd()) / n as f64);
                y.push((j as f64 + 0.5 + jitter * rnd()) / n as f64);
            }
        }
        (x, y)
    }

    /// Renumbers both groups in cell order, as the fluid solver does, and builds the full lists.
    fn in_cell_order(
        (x, y): (Vec<f64>, Vec<f64>),
        r: f64,
        per: &Periodicity,
        split: usize,
    ) -> (CellGrid, NeighbourList) {
        let mut grid = CellGrid::new();
        grid.bin(&x, &y, r, per, split);
        let order = grid.cell_order().to_vec();
        let perm: Vec<usize> = order
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| i < split)
            .chain(order.iter().map(|&i| i as usize).filter(|&i| i >= split))
            .collect();
        let x: Vec<f64> = perm.iter().map(|&i| x[i]).collect();
        let y: Vec<f64> = perm.iter().map(|&i| y[i]).collect();
        let mut nl = NeighbourList::default();
        grid.build_split(&x, &y, r, per, split, &mut nl);
        assert!(grid.is_ordered());
        (grid, nl)
    }

    /// Asserts that every unordered first-group pair of `nl` is visited exactly once as near or
    /// twice as far (once from each side) and every second-group neighbour once.
    fn assert_every_pair_once(h: &HalfList, nl: &NeighbourList, split: usize) {
        let mut seen = std::collections::HashMap::<(usize, usize), u32>::new();
        for a in 0..split {
            for &b in h.near(a) {
                assert!((b as usize) > a && (b as usize) < split);
                *seen.entry((a, b as usize)).or_default() += 10;
            }
            for &b in h.far(a) {
                let (p, q) = (a.min(b as usize), a.max(b as usize));
                *seen.entry((p, q)).or_default() += 1;
            }
            assert_eq!(
                h.second(a).len(),
                nl.of(a).iter().filter(|&&b| b as usize >= split).count()
            );
        }
        let mut want = 0;
        for a in 0..split {
            for &b in nl.of(a) {
                let b = b as usize;
                if b < split && a < b {
                    want += 1;
                    let v = seen.get(&(a, b)).copied().unwrap_or(0);
                    assert!(v == 10 || v == 2, "pair ({a},{b}) visited {v}");
                }
            }
        }
        assert_eq!(seen.len(), want);
    }

    /// Neighbour counts by a parallel sweep on `threads` threads (one integer per near pair to
    /// each side, far and wall pairs to a only).
    fn sweep_counts(h: &HalfList, split: usize, threads: usize) -> Vec<u64> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut c = vec![0u64; split];
            h.sweep(&mut c, &|a, win: &mut [u64], off| {
                let mut mine = win[a - off];
                for &b in h.near(a) {
                    mine += 1;
                    win[b as usize - off] += 1;
                }
                mine += (h.far(a).len() + h.second(a).len()) as u64;
                win[a - off] = mine;
            });
            c
        })
    }

    /// Every unordered pair of the full list is evaluated exactly once as near, or twice as far
    /// (once from each side), and every second-group neighbour once: the half list loses no pair
    /// and duplicates none — on a closed box and on a doubly periodic one.
    #[test]
    fn every_pair_is_visited_once_or_from_both_sides() {
        for per in [
            Periodicity::NONE,
            Periodicity {
                x: Some((0.0, 1.0)),
                y: Some((0.0, 1.0)),
            },
        ] {
            let split = 1560; // the top row plays the walls
            let (grid, nl) = in_cell_order(lattice(40, 0.6), 0.08, &per, split);
            let mut h = HalfList::new();
            let row = |a: usize| grid.row_of(a);
            assert!(h.build(&nl, split, row));
            assert!(h.stripes() >= 3, "stripes {}", h.stripes());
            assert_every_pair_once(&h, &nl, split);
            if per.y.is_some() {
                assert!(
                    (0..split).any(|a| !h.far(a).is_empty()),
                    "periodic y gives far pairs"
                );
            } else {
                assert!((0..split).all(|a| h.far(a).is_empty()));
            }
        }
    }

    /// The sweep gives each particle its neighbour count exactly, in parallel (one integer per
    /// near pair to each side, far and wall pairs to a only), and the same on 1 and 2 threads.
    #[test]
    fn sweep_counts_neighbours_and_ignores_the_thread_count() {
        let per = Periodicity {
            x: None,
            y: Some((0.0, 1.0)),
        };
        let split = 3600;
        let (grid, nl) = in_cell_order(lattice(60, 0.3), 0.05, &per, split);
        let mut h = HalfList::new();
        assert!(h.build(&nl, split, |a| grid.row_of(a)));
        let one = sweep_counts(&h, split, 1);
        for a in 0..split {
            assert_eq!(one[a], nl.of(a).len() as u64, "particle {a}");
        }
        assert_eq!(one, sweep_counts(&h, split, 2));
    }

    /// In 3D, stripes are runs of whole cell planes along z (`CellGrid::<3>::slab_of`): on a
    /// jittered 14³ lattice periodic in z, with the top plane as walls, every pair is visited
    /// once as near or from both sides as far (across the periodic z boundary), and the sweep
    /// counts each particle's neighbours exactly, the same on 1 and 2 threads.
    #[test]
    fn stripes_of_cell_planes_cover_every_pair_in_3d() {
        let n = 14;
        let mut s = 4242u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut p = [Vec::new(), Vec::new(), Vec::new()];
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    for (axis, c) in [i, j, k].into_iter().enumerate() {
                        p[axis].push((c as f64 + 0.5 + 0.5 * rnd()) / n as f64);
                    }
                }
            }
        }
        let r = 0.15;
        let per = [None, None, Some((0.0, 1.0))];
        let split = n * n * (n - 1);
        let mut grid = CellGrid::<3>::new();
        grid.bin_in([&p[0], &p[1], &p[2]], r, per, split);
        let order = grid.cell_order().to_vec();
        let perm: Vec<usize> = order
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| i < split)
            .chain(order.iter().map(|&i| i as usize).filter(|&i| i >= split))
            .collect();
        let q: Vec<Vec<f64>> = p
            .iter()
            .map(|v| perm.iter().map(|&i| v[i]).collect())
            .collect();
        let mut nl = NeighbourList::default();
        grid.build_split_in([&q[0], &q[1], &q[2]], r, per, split, &mut nl);
        assert!(grid.is_ordered());
        let mut h = HalfList::new();
        assert!(h.build(&nl, split, |a| grid.slab_of(a)));
        assert!(h.stripes() >= 2, "stripes {}", h.stripes());
        assert_every_pair_once(&h, &nl, split);
        assert!(
            (0..split).any(|a| !h.far(a).is_empty()),
            "periodic z gives far pairs"
        );
        let one = sweep_counts(&h, split, 1);
        for a in 0..split {
            assert_eq!(one[a], nl.of(a).len() as u64, "particle {a}");
        }
        assert_eq!(one, sweep_counts(&h, split, 2));
    }

    /// Particles out of cell order: the build refuses rather than produce lists whose writes
    /// could race.
    #[test]
    fn refuses_particles_out_of_cell_order() {
        let mut nl = NeighbourList::default();
        let (x, y) = lattice(10, 0.0);
        let (xr, yr): (Vec<f64>, Vec<f64>) = (
            x.iter().rev().copied().collect(),
            y.iter().rev().copied().collect(),
        );
        let mut grid = CellGrid::new();
        grid.build_split(&xr, &yr, 0.25, &Periodicity::NONE, xr.len(), &mut nl);
        let mut h = HalfList::new();
        assert!(!h.build(&nl, xr.len(), |a| grid.row_of(a)));
        assert!(h.is_empty());
    }
}
