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
//! lies in its own stripe or the next (except across a periodic boundary of the last axis).
//! Each particle a keeps:
//! - *near* neighbours: b > a in stripe s(a) or s(a) + 1 — the pair is evaluated here only,
//!   both a and b are updated;
//! - *far* neighbours: first-group b with |s(b) − s(a)| ≥ 2 (pairs across a periodic y
//!   boundary) — evaluated from both sides, each side updating itself only;
//! - *second-group* neighbours (walls, indices ≥ split) — a updates itself only.
//!
//! Stripe s writes only to stripes s and s + 1, so stripes of one colour (parity) touch
//! disjoint particles. Every particle receives its contributions in one fixed order (stripe
//! order within a colour, colour 0 then 1, ascending particle within a stripe), whatever the
//! number of threads. A sweep on one thread runs the even stripes, then the odd ones. On more,
//! it runs them as a dataflow rather than as two colours with a barrier between: an odd
//! stripe starts as soon as the even stripes on either side of it are done (its two possible
//! conflicts), so the order of writes is that of the colours while no thread waits at a
//! barrier for the slowest stripe of a colour. With the few thick stripes of a 3D box (a 46³
//! box has 14 cell planes: 7 per colour, 4 + 3 on two threads), the barrier can cost up to an
//! eighth of the sweep on two threads; the gain measured so far is not above the host's noise
//! (docs/benchmarks.md, "Half-list sweeps as a dataflow").

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use super::neighbours::{add_headroom, CellGrid, NeighbourList};
use rayon::prelude::*;

/// Half lists of the first group `0..split` of a scene's neighbour lists, with their stripes.
///
/// Stored as the build's chunks of [`CHUNK`] particles, not concatenated: the lists exist once
/// in memory, and a particle's lists are one division by a power of two away.
#[derive(Debug, Default)]
pub struct HalfList {
    /// Particles covered: `split` after a build that held, 0 after one that refused.
    len: usize,
    /// Stripe s holds particles `bounds[s]..bounds[s + 1]`; the last entry is `split`.
    bounds: Vec<usize>,
    /// Stripe of each first-group particle (scratch of the build).
    stripe: Vec<u32>,
    /// Particles `c·CHUNK..(c + 1)·CHUNK` are chunk c; the buffers are reused across rebuilds.
    chunks: Vec<Chunk>,
    /// The parallel sweep's schedule, held by one sweep at a time.
    sched: Mutex<Schedule>,
    /// Chunk c's first list entry in one numbering of every chunk's entries, then the total
    /// ([`HalfList::slot`]).
    base: Vec<usize>,
}

/// The order in which the threads of a parallel sweep take stripes, and which are done.
#[derive(Debug, Default)]
struct Schedule {
    /// Stripes in the order they are taken: evens ascending, each odd stripe s placed
    /// [`LAG`] evens after the first even it waits for (s + 1), so that by the time a thread
    /// takes it, its evens have usually finished.
    order: Vec<u32>,
    /// Whether stripe s is done in the current sweep.
    done: Vec<AtomicBool>,
}

/// Evens taken between an odd stripe's later even (s + 1) and the odd stripe itself.
const LAG: usize = 1;

impl Schedule {
    /// The schedule of `ns` stripes (the buffers are reused: no allocation once warm).
    fn plan(&mut self, ns: usize) {
        self.order.clear();
        let (mut e, mut o) = (0, 1);
        while e < ns || o < ns {
            if o < ns && (e > o + 1 + 2 * LAG || e >= ns) {
                self.order.push(o as u32);
                o += 2;
            } else {
                self.order.push(e as u32);
                e += 2;
            }
        }
        if self.done.len() < ns {
            self.done.resize_with(ns, || AtomicBool::new(false));
        }
    }
}

/// `data`'s start, shared by the threads of a parallel sweep, each of which makes its
/// windows from it ([`HalfList::dataflow`] says why they never overlap).
struct Base<T>(*mut T);
// SAFETY: the pointer is only turned into windows of disjoint particles at any one time
// (`HalfList::dataflow`), each used by one thread; `T: Send` lets a window move to it.
unsafe impl<T: Send> Sync for Base<T> {}

impl<T> Base<T> {
    /// Element `i` of `data` (a method, so that closures capture the `Sync` wrapper, not its
    /// raw pointer).
    fn at(&self, i: usize) -> *mut T {
        self.0.wrapping_add(i)
    }
}

/// One chunk of a [`HalfList`]: particle a (the chunk's `i`-th) has near, far and wall
/// neighbours `idx[seg[i][0]..seg[i][1]]`, `idx[seg[i][1]..seg[i][2]]`,
/// `idx[seg[i][2]..seg[i][3]]`.
#[derive(Debug, Default)]
struct Chunk {
    seg: Vec<[u32; 4]>,
    idx: Vec<u32>,
    /// One particle's whole list, and the grid's sorting scratch (build only).
    list: Vec<u32>,
    scratch: Vec<u32>,
    /// Whether `idx` has had its headroom (as the neighbour lists have theirs).
    sized: bool,
}

/// Particles per stripe aimed at (a stripe always holds whole cell rows, so it may hold more):
/// small enough for a few stripes per thread and colour, large enough that a stripe's work
/// outweighs the cost of a rayon task.
const STRIPE_TARGET: usize = 256;
/// Stripes aimed at in a scene too small for [`STRIPE_TARGET`] to give this many: its stripes
/// are then thinner, down to one cell row, so that its sweeps still have stripes to share
/// between threads. From 8 × 256 = 2 048 first-group particles up the stripes are those of
/// [`STRIPE_TARGET`] alone, as before this was added, so larger scenes keep their order of
/// sums and their results to the bit (an aim of 16 measured 0.96× the time on the 50² cavity,
/// but changed its result: its Ghia u error moved from 0.51 % to 0.60 %, noise of the order of
/// sums, not of the scheme).
const STRIPES_AIM: usize = 8;
/// Particles per parallel chunk of the build (the lists do not depend on it). Small enough that
/// a small scene's build is shared between threads: with 1 024 the 25² cavity's 625 fluid
/// particles were one chunk, and the build, serial, took a fifth of the busier thread's time
/// on two threads (`perf record` of `tait run`, 2026-12-25).
const CHUNK: usize = 256;
/// Below this many particles a sweep runs on the calling thread (same order, same result).
/// With thinner stripes the parallel sweep was faster on 2 threads at every size measured
/// (docs/benchmarks.md, "Small scenes: thinner stripes, parallel sweeps"): the cavity to
/// t = 3 s with 625 fluid particles in 0.69× the time of serial sweeps at this
/// [`STRIPES_AIM`], and with 100, 225 and 400 in 0.85×, 0.71× and 0.67× at an aim of 16.
/// With the stripes of [`STRIPE_TARGET`] alone (a few per scene) 625 particles had gained
/// nothing, hence the 768 this was before.
const PAR_MIN: usize = 64;

/// Particles per stripe aimed at for a first group of `split` particles: [`STRIPE_TARGET`],
/// or fewer in a small scene, for about [`STRIPES_AIM`] stripes (fewer where the cell rows
/// are coarse: a stripe closes at the first row change past the target). A function of the
/// scene alone, never of the thread count, so the order of writes (and the result) is the
/// same on any number of threads.
fn stripe_target(split: usize) -> usize {
    (split / STRIPES_AIM).clamp(1, STRIPE_TARGET)
}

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
        self.build_with(split, row, |a, list, _| list.extend_from_slice(nl.of(a)))
    }

    /// Rebuilds for the first `split` particles of the grid's last binning (positions `pos`,
    /// the ones binned) without the full lists: each particle's list is gathered
    /// ([`CellGrid::neighbours_of`]) and split into near, far and wall neighbours at once, so
    /// the full lists of the first group are never stored. The same lists as
    /// [`HalfList::build`] from [`CellGrid::lists_from`]'s, and the same refusal.
    pub fn build_from_grid<const D: usize>(
        &mut self,
        grid: &CellGrid<D>,
        pos: [&[f64]; D],
        split: usize,
    ) -> bool {
        self.build_with(
            split,
            |a| grid.slab_of(a),
            |a, list, scratch| grid.neighbours_of(pos, a, list, scratch),
        )
    }

    /// The build: stripes from `row`, then each particle's ascending list, which `fill(a,
    /// list, scratch)` appends to the empty `list`, split into near, far and wall neighbours.
    fn build_with(
        &mut self,
        split: usize,
        row: impl Fn(usize) -> usize,
        fill: impl Fn(usize, &mut Vec<u32>, &mut Vec<u32>) + Sync,
    ) -> bool {
        self.len = 0;
        self.bounds.clear();
        self.stripe.clear();
        // Stripes: close one at a row change once it holds the target's particles.
        let target = stripe_target(split);
        self.bounds.push(0);
        let mut prev = 0usize;
        for a in 0..split {
            let r = row(a);
            if a > 0 && r < prev {
                self.bounds.clear();
                return false;
            }
            let start = *self.bounds.last().unwrap_or(&0);
            if a > 0 && r != prev && a - start >= target {
                self.bounds.push(a);
            }
            self.stripe.push((self.bounds.len() - 1) as u32);
            prev = r;
        }
        self.bounds.push(split);
        let ns = self.stripes();
        if let Ok(s) = self.sched.get_mut() {
            s.plan(ns);
        }

        let mut chunks = std::mem::take(&mut self.chunks);
        chunks.resize_with(split.div_ceil(CHUNK), Default::default);
        let (stripe, bounds) = (&self.stripe, &self.bounds);
        chunks.par_iter_mut().enumerate().for_each(|(ci, chunk)| {
            let Chunk {
                seg,
                idx,
                list,
                scratch,
                sized,
            } = chunk;
            seg.clear();
            idx.clear();
            for a in ci * CHUNK..((ci + 1) * CHUNK).min(split) {
                list.clear();
                fill(a, list, scratch);
                let sa = stripe[a] as usize;
                // The list ascends, and stripes ascend with the particle index, so each kind
                // of neighbour is one run of it, cut by bisection at the stripe bounds: far
                // below (b < bounds[sa − 1]: two or more stripes before a's), then the b < a
                // of stripes sa − 1 and sa (not a's: each such b's near list holds a), near
                // (a < b < bounds[sa + 2]: a's stripe and the next), far above
                // (bounds[sa + 2] ≤ b < split), walls (b ≥ split).
                debug_assert!(list.windows(2).all(|w| w[0] < w[1]), "list of {a} ascends");
                let cut = |v: usize| list.partition_point(|&b| (b as usize) < v);
                let below = if sa >= 1 { cut(bounds[sa - 1]) } else { 0 };
                let above = cut(a + 1);
                let next = cut(bounds[(sa + 2).min(ns)]);
                let walls = cut(split);
                let n0 = idx.len() as u32;
                idx.extend_from_slice(&list[above..next]);
                let n1 = idx.len() as u32;
                idx.extend_from_slice(&list[..below]);
                idx.extend_from_slice(&list[next..walls]);
                let n2 = idx.len() as u32;
                idx.extend_from_slice(&list[walls..]);
                seg.push([n0, n1, n2, idx.len() as u32]);
            }
            if !*sized {
                add_headroom(idx);
                add_headroom(list);
                add_headroom(scratch);
                *sized = true;
            }
        });
        self.base.clear();
        let mut total = 0;
        for c in &chunks {
            self.base.push(total);
            total += c.idx.len();
        }
        self.base.push(total);
        self.chunks = chunks;
        self.len = split;
        true
    }

    /// Where a's lists start in one numbering of every list entry of the build (near, far and
    /// second-group entries follow one another, [`HalfList::near`] and the rest being that
    /// long): a per-pair buffer of [`HalfList::slots`] entries gives each listed pair of each
    /// particle a place of its own.
    #[inline]
    pub fn slot(&self, a: usize) -> usize {
        let (_, s) = self.at(a);
        self.base[a / CHUNK] + s[0] as usize
    }

    /// List entries of the build (every particle's near, far and second-group lists).
    pub fn slots(&self) -> usize {
        if self.len == 0 {
            return 0;
        }
        self.base.last().copied().unwrap_or(0)
    }

    /// Number of first-group particles the list covers (0 when the last build failed).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Particle a's chunk and its bounds there (see [`Chunk`]).
    #[inline]
    fn at(&self, a: usize) -> (&Chunk, [u32; 4]) {
        debug_assert!(a < self.len, "particle {a} is not in the half lists");
        let c = &self.chunks[a / CHUNK];
        (c, c.seg[a % CHUNK])
    }

    /// Stripes of the last build.
    pub fn stripes(&self) -> usize {
        self.bounds.len().saturating_sub(1)
    }

    /// Near neighbours of a (b > a, updated by a's pass).
    #[inline]
    pub fn near(&self, a: usize) -> &[u32] {
        let (c, s) = self.at(a);
        &c.idx[s[0] as usize..s[1] as usize]
    }

    /// Far first-group neighbours of a (gathered from both sides).
    #[inline]
    pub fn far(&self, a: usize) -> &[u32] {
        let (c, s) = self.at(a);
        &c.idx[s[1] as usize..s[2] as usize]
    }

    /// Second-group (wall) neighbours of a.
    #[inline]
    pub fn second(&self, a: usize) -> &[u32] {
        let (c, s) = self.at(a);
        &c.idx[s[2] as usize..s[3] as usize]
    }

    /// Pairs evaluated by one sweep (near once, far twice, second-group once).
    pub fn pair_evaluations(&self) -> usize {
        if self.len == 0 {
            return 0;
        }
        self.chunks.iter().map(|c| c.idx.len()).sum()
    }

    /// Calls `f(a, window, offset)` for every first-group particle a, where `window` is the
    /// slice of `data` (indexed by particle, `data[i]` at `window[i − offset]`) holding a's
    /// stripe and the next one: everything a near pair of a may write. Stripes of one colour
    /// run in parallel, an odd one once its even neighbours are done ([`HalfList::dataflow`]);
    /// the order of writes to any element is fixed (see the module docs).
    pub fn sweep<T, F>(&self, data: &mut [T], f: &F)
    where
        T: Send,
        F: Fn(usize, &mut [T], usize) + Sync,
    {
        self.sweep_with(data, &|| (), &|_: &mut (), a, win, off| f(a, win, off));
    }

    /// [`HalfList::sweep`] with scratch: `f(scratch, a, window, offset)`, where `scratch` is
    /// made by `init` once per stripe (not per particle) and passed to each of its particles in
    /// turn. What the scratch carries from one particle to the next must not change the result
    /// (buffers, not sums): the order of the writes is the sweep's.
    pub fn sweep_with<T, S, I, F>(&self, data: &mut [T], init: &I, f: &F)
    where
        T: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, usize, &mut [T], usize) + Sync,
    {
        let ns = self.stripes();
        assert_eq!(
            data.len(),
            self.len(),
            "sweep data must cover the first group"
        );
        let threads = rayon::current_num_threads();
        if self.len() >= PAR_MIN && threads > 1 && ns > 1 {
            // Held by one sweep at a time; a second sweep of the same lists at once (the
            // solver never runs one) or one after a panic runs on its own thread.
            if let Ok(mut sched) = self.sched.try_lock() {
                return self.dataflow(&mut sched, threads.min(ns), data, init, f);
            }
        }
        for colour in 0..2.min(ns) {
            let mut s = colour;
            while s < ns {
                let (lo, hi) = self.window(s);
                self.run_stripe(s, &mut data[lo..hi], lo, init, f);
                s += 2;
            }
        }
    }

    /// Stripe s's window: particles `lo..hi`, stripes s and s + 1.
    fn window(&self, s: usize) -> (usize, usize) {
        (self.bounds[s], self.bounds[(s + 2).min(self.stripes())])
    }

    /// Runs stripe s: `f` for each of its particles in ascending order, on its window `win`
    /// (particles from `lo`), with a scratch of its own.
    fn run_stripe<T, S, I, F>(&self, s: usize, win: &mut [T], lo: usize, init: &I, f: &F)
    where
        I: Fn() -> S,
        F: Fn(&mut S, usize, &mut [T], usize),
    {
        let mut scratch = init();
        for a in self.bounds[s]..self.bounds[s + 1] {
            f(&mut scratch, a, win, lo);
        }
    }

    /// The parallel sweep on `workers` threads. Each takes the next stripe of `sched.order`
    /// (an atomic counter), waits, if it is odd, until the even stripes s − 1 and s + 1 are
    /// done, runs it, and marks it done.
    ///
    /// Why the windows of stripes that run at once never overlap: stripe s's window is
    /// stripes {s, s + 1}, so two windows overlap only for stripes one apart, one even and
    /// one odd. The odd one starts only after that even one is done, and a stripe runs once.
    /// The wait also fixes the order of writes: a particle of stripe s receives stripe s's and
    /// stripe s − 1's contributions, the even one's first, as the colour sweep gives them.
    ///
    /// Why no thread waits forever: stripes are taken in `order`, where an odd stripe comes
    /// after both its evens; so the earliest unfinished stripe taken has its evens done, and its
    /// thread (which runs nothing else meanwhile) finishes it. With one worker free, the order
    /// is the serial one. The `Release` store of done and the `Acquire` loads of the waits
    /// make an even stripe's writes visible to the odd one after it.
    fn dataflow<T, S, I, F>(
        &self,
        sched: &mut Schedule,
        workers: usize,
        data: &mut [T],
        init: &I,
        f: &F,
    ) where
        T: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, usize, &mut [T], usize) + Sync,
    {
        let ns = self.stripes();
        // `build_with` has planned these stripes; planned again if not, because the windows'
        // safety rests on `order` naming each stripe once (one comparison a sweep).
        if sched.order.len() != ns {
            sched.plan(ns);
        }
        for d in &sched.done[..ns] {
            d.store(false, Ordering::Relaxed);
        }
        let (order, done) = (&sched.order, &sched.done[..ns]);
        let next = AtomicUsize::new(0);
        let len = data.len();
        let base = Base(data.as_mut_ptr());
        // Set when a stripe's `f` panics: the threads waiting for it stop (the panic then
        // reaches the caller through `rayon::join`) instead of waiting forever.
        let failed = AtomicBool::new(false);
        // Whether stripe s is done (false: a stripe panicked, stop).
        let wait = |s: usize| {
            let mut spins = 0u32;
            while !done[s].load(Ordering::Acquire) {
                if failed.load(Ordering::Acquire) {
                    return false;
                }
                if spins < 1 << 12 {
                    std::hint::spin_loop();
                    spins += 1;
                } else {
                    std::thread::yield_now();
                }
            }
            true
        };
        let work = || loop {
            let t = next.fetch_add(1, Ordering::Relaxed);
            let Some(&s) = order.get(t) else { break };
            let s = s as usize;
            if s % 2 == 1 && !(wait(s - 1) && (s + 1 >= ns || wait(s + 1))) {
                break;
            }
            let (lo, hi) = self.window(s);
            debug_assert!(lo <= hi && hi <= len);
            // SAFETY: `lo..hi` lies within `data` (bounds ascend to `split` = `len`), and no
            // other thread holds a window overlapping it until this stripe is marked done
            // (see above); `data` is borrowed mutably for the whole sweep.
            let win = unsafe { std::slice::from_raw_parts_mut(base.at(lo), hi - lo) };
            let guard = PanicFlag(&failed);
            self.run_stripe(s, win, lo, init, f);
            std::mem::forget(guard);
            done[s].store(true, Ordering::Release);
        };
        fan_out(workers, &work);
    }
}

/// Raises its flag when dropped, which happens only if the stripe it guards panics (a stripe
/// that returns forgets it).
struct PanicFlag<'a>(&'a AtomicBool);

impl Drop for PanicFlag<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// Runs `work` on `n` rayon workers at once (nested joins: no allocation), returning when
/// every one has returned.
fn fan_out(n: usize, work: &(impl Fn() + Sync)) {
    if n <= 1 {
        work();
    } else {
        let half = n / 2;
        rayon::join(|| fan_out(half, work), || fan_out(n - half, work));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::neighbours::{CellGrid, Periodicity};
    use crate::sph::test_rng::Lcg;

    fn lattice(n: usize, jitter: f64) -> (Vec<f64>, Vec<f64>) {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        let mut rnd = Lcg::new(12345);
        for j in 0..n {
            for i in 0..n {
                x.push((i as f64 + 0.5 + jitter * rnd.centred()) / n as f64);
                y.push((j as f64 + 0.5 + jitter * rnd.centred()) / n as f64);
            }
        }
        (x, y)
    }

    /// The unit square closed, and periodic in both axes.
    const CLOSED_AND_PERIODIC: [Periodicity; 2] = [
        Periodicity::NONE,
        Periodicity {
            x: Some((0.0, 1.0)),
            y: Some((0.0, 1.0)),
        },
    ];

    /// A jittered 14³ lattice in the unit cube (jitter ±¼ spacing).
    fn cube() -> [Vec<f64>; 3] {
        let n = 14;
        let mut rnd = Lcg::new(4242);
        let mut p = [Vec::new(), Vec::new(), Vec::new()];
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    for (axis, c) in [i, j, k].into_iter().enumerate() {
                        p[axis].push((c as f64 + 0.5 + 0.5 * rnd.centred()) / n as f64);
                    }
                }
            }
        }
        p
    }

    /// Both groups renumbered in cell order of the grid's last binning, as the fluid solver
    /// does: the renumbered positions.
    fn renumbered<const D: usize>(
        grid: &CellGrid<D>,
        p: [&[f64]; D],
        split: usize,
    ) -> Vec<Vec<f64>> {
        let order = grid.cell_order();
        let perm: Vec<usize> = order
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| i < split)
            .chain(order.iter().map(|&i| i as usize).filter(|&i| i >= split))
            .collect();
        p.iter()
            .map(|v| perm.iter().map(|&i| v[i]).collect())
            .collect()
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
        let q = renumbered(&grid, [&x, &y], split);
        let mut nl = NeighbourList::default();
        grid.build_split(&q[0], &q[1], r, per, split, &mut nl);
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

    /// `f` run on a rayon pool of its own with `threads` threads.
    fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a test's thread pool")
            .install(f)
    }

    /// Neighbour counts by a parallel sweep on `threads` threads (one integer per near pair to
    /// each side, far and wall pairs to a only).
    fn sweep_counts(h: &HalfList, split: usize, threads: usize) -> Vec<u64> {
        on_threads(threads, || {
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
        for per in CLOSED_AND_PERIODIC {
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

    /// The half lists of a jittered n² lattice periodic in y (reach three spacings, every
    /// particle in the first group), with its full lists and the first group's size.
    fn flat_half_lists(n: usize) -> (HalfList, NeighbourList, usize) {
        let per = Periodicity {
            x: None,
            y: Some((0.0, 1.0)),
        };
        let split = n * n;
        let (grid, nl) = in_cell_order(lattice(n, 0.3), 3.0 / n as f64, &per, split);
        let mut h = HalfList::new();
        assert!(h.build(&nl, split, |a| grid.row_of(a)));
        (h, nl, split)
    }

    /// The sweep gives each particle its neighbour count exactly, in parallel (one integer per
    /// near pair to each side, far and wall pairs to a only), and the same on 1 and 2 threads.
    #[test]
    fn sweep_counts_neighbours_and_ignores_the_thread_count() {
        let (h, nl, split) = flat_half_lists(60);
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
        let (h, nl, split) = cube_half_lists();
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

    /// The half lists of [`cube`] (periodic in z, the top plane as walls, reach 0.15), with its
    /// full lists and the first group's size.
    fn cube_half_lists() -> (HalfList, NeighbourList, usize) {
        let (n, p) = (14, cube());
        let r = 0.15;
        let per = [None, None, Some((0.0, 1.0))];
        let split = n * n * (n - 1);
        let mut grid = CellGrid::<3>::new();
        grid.bin_in([&p[0], &p[1], &p[2]], r, per, split);
        let q = renumbered(&grid, [&p[0], &p[1], &p[2]], split);
        let mut nl = NeighbourList::default();
        grid.build_split_in([&q[0], &q[1], &q[2]], r, per, split, &mut nl);
        assert!(grid.is_ordered());
        let mut h = HalfList::new();
        assert!(h.build(&nl, split, |a| grid.slab_of(a)));
        (h, nl, split)
    }

    /// What each particle received, in the order received: a sweep on `threads` threads
    /// writing to both particles of each near pair, and to a of each far and wall pair, a hash
    /// that changes with the order of its inputs (x ↦ (x ⊕ y)·p, rotated: not commutative;
    /// applied 64 times in even stripes).
    fn sweep_order(h: &HalfList, split: usize, threads: usize) -> Vec<u64> {
        let mix = |x: u64, y: u32| {
            (x ^ u64::from(y))
                .wrapping_mul(0x0100_0000_01b3)
                .rotate_left(17)
        };
        on_threads(threads, || {
            let mut c = vec![1u64; split];
            h.sweep(&mut c, &|a, win: &mut [u64], off| {
                // Even stripes work 64 times longer than odd ones: an odd stripe that did not
                // wait for its evens would run beside them and take its writes out of order.
                let reps = if h.stripe[a] % 2 == 0 { 64 } else { 1 };
                let mixn = |mut x: u64, y: u32| {
                    for _ in 0..reps {
                        x = mix(x, y);
                    }
                    x
                };
                for &b in h.near(a) {
                    win[a - off] = mixn(win[a - off], b);
                    win[b as usize - off] = mixn(win[b as usize - off], a as u32);
                }
                for &b in h.far(a).iter().chain(h.second(a)) {
                    win[a - off] = mixn(win[a - off], b);
                }
            });
            c
        })
    }

    /// The parallel sweep (the dataflow of stripes) gives every particle its writes in the
    /// order of the serial colour sweep, on 2, 3 and 4 threads and in repeated sweeps: the
    /// order-sensitive hash of each particle's writers equals the 1-thread one exactly. On a
    /// 2D lattice periodic in y (far pairs) and on the 3D cube (cell planes), each of at least
    /// four stripes; and on lattices of 30² and 12² particles, whose stripes are thinner
    /// ([`STRIPES_AIM`]; the 12² one has 144 particles in 4 rows, a stripe each, a size that
    /// swept serially before). A window shared by two stripes at once would also show here,
    /// as lost or reordered writes, though not on every run.
    #[test]
    fn the_parallel_sweep_keeps_the_serial_order_of_writes() {
        let (flat, _, split) = flat_half_lists(60);
        let (small, _, small_split) = flat_half_lists(30);
        let (tiny, _, tiny_split) = flat_half_lists(12);
        let (cube, _, cube_split) = cube_half_lists();
        for (h, split) in [
            (&flat, split),
            (&small, small_split),
            (&tiny, tiny_split),
            (&cube, cube_split),
        ] {
            assert!(
                split >= PAR_MIN && h.stripes() >= 4,
                "stripes {}",
                h.stripes()
            );
            let one = sweep_order(h, split, 1);
            for threads in [2, 3, 4] {
                for _ in 0..5 {
                    assert_eq!(sweep_order(h, split, threads), one, "{threads} threads");
                }
            }
        }
    }

    /// Stripes follow the scene's size: a scene below 8 × [`STRIPE_TARGET`] particles gets
    /// about 8 (the 12² lattice, reach 3 spacings: 4 rows of 36 against a target of 18, a
    /// stripe per row; the 30² one, 10 rows of 90 against 112, two rows a stripe), a larger one
    /// stripes of at least [`STRIPE_TARGET`] particles (the 60² lattice, 20 rows of 180:
    /// two rows a stripe).
    #[test]
    fn small_scenes_get_about_eight_stripes() {
        for (n, stripes) in [(30, 5), (12, 4)] {
            let (h, _, _) = flat_half_lists(n);
            assert_eq!(h.stripes(), stripes, "{n}² lattice");
        }
        // The boundary the docs promise: from 2 048 particles up, the target of old.
        assert_eq!(stripe_target(STRIPES_AIM * STRIPE_TARGET), STRIPE_TARGET);
        assert!(stripe_target(STRIPES_AIM * STRIPE_TARGET - 1) < STRIPE_TARGET);
        let (h, _, split) = flat_half_lists(60);
        assert!(split >= STRIPES_AIM * STRIPE_TARGET);
        for s in 0..h.stripes() - 1 {
            assert!(h.bounds[s + 1] - h.bounds[s] >= STRIPE_TARGET, "stripe {s}");
        }
        assert_eq!(h.stripes(), 10, "20 rows in pairs");
    }

    /// A sweep whose work panics in an even stripe panics on 2 threads rather than hanging
    /// the thread that waits for that stripe (the panic reaches the caller); and the lists
    /// still sweep afterwards, on one thread (their schedule is poisoned), with the same
    /// result. The sweep runs on a thread of its own, watched with a time limit, so that a hang
    /// (the failure this test is for) fails the test instead of stalling the run.
    #[test]
    fn a_panicking_stripe_ends_the_sweep_with_its_panic() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let (h, _, split) = flat_half_lists(60);
            let victim = h.bounds[2] + 5; // in stripe 2, an even one
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                on_threads(2, || {
                    let mut c = vec![0u64; split];
                    h.sweep(&mut c, &|a, win: &mut [u64], off| {
                        assert_ne!(a, victim, "the test's panic");
                        win[a - off] += 1;
                    });
                })
            }));
            let same = sweep_order(&h, split, 2) == sweep_order(&h, split, 1);
            // The receiver is gone only if the limit below has passed: nothing left to tell.
            let _ = tx.send((r.is_err(), same));
        });
        // The sweeps take milliseconds (3 600 particles); two minutes bounds a hang, not a
        // slow machine.
        let (panicked, same) = rx
            .recv_timeout(std::time::Duration::from_secs(120))
            .expect("the sweep hung after its stripe panicked (or the thread died)");
        assert!(panicked, "the sweep did not pass the panic on");
        assert!(
            same,
            "the sweep after the panic does not keep the serial order"
        );
    }

    /// The schedule takes every stripe once, each odd one after both of its even neighbours.
    #[test]
    fn the_schedule_puts_each_odd_stripe_after_its_evens() {
        let mut s = Schedule::default();
        for ns in 0..40 {
            s.plan(ns);
            let mut seen = vec![false; ns];
            for (t, &st) in s.order.iter().enumerate() {
                let st = st as usize;
                assert!(!seen[st], "{ns} stripes: stripe {st} twice");
                seen[st] = true;
                if st % 2 == 1 {
                    let before = &s.order[..t];
                    assert!(
                        before.contains(&((st - 1) as u32)),
                        "{ns}: {st} before {}",
                        st - 1
                    );
                    if st + 1 < ns {
                        assert!(
                            before.contains(&((st + 1) as u32)),
                            "{ns}: {st} before {}",
                            st + 1
                        );
                    }
                }
            }
            assert!(seen.iter().all(|&x| x), "{ns} stripes: one missing");
        }
    }

    /// The lists of every particle in two half lists are the same.
    fn assert_same_lists(h: &HalfList, g: &HalfList) {
        assert_eq!(h.len(), g.len());
        assert_eq!(h.bounds, g.bounds, "stripes");
        assert_eq!(h.pair_evaluations(), g.pair_evaluations());
        for a in 0..h.len() {
            assert_eq!(h.near(a), g.near(a), "near of {a}");
            assert_eq!(h.far(a), g.far(a), "far of {a}");
            assert_eq!(h.second(a), g.second(a), "walls of {a}");
        }
    }

    /// Gathering each particle's list from the grid and splitting it at once (no full lists
    /// stored) gives the lists the build from the full lists gives, in 2D (closed, doubly
    /// periodic) and 3D (periodic in z, so with far pairs), with a wall group, also when
    /// rebuilt into the same buffers; and it refuses particles out of cell order as that build
    /// does. A wrong split (a lost wall, a near pair counted far, another particle's list)
    /// shows as an unequal list.
    #[test]
    fn the_build_from_the_grid_equals_the_build_from_full_lists() {
        for per in CLOSED_AND_PERIODIC {
            let (split, r) = (1560, 0.08);
            let (x, y) = lattice(40, 0.6);
            let mut grid = CellGrid::new();
            grid.bin(&x, &y, r, &per, split);
            let q = renumbered(&grid, [&x, &y], split);
            let (x, y) = (&q[0], &q[1]);
            let mut nl = NeighbourList::default();
            grid.build_split(x, y, r, &per, split, &mut nl);
            let (mut h, mut g) = (HalfList::new(), HalfList::new());
            assert!(h.build(&nl, split, |a| grid.row_of(a)));
            assert!(g.build_from_grid(&grid, [x, y], split));
            assert!(h.stripes() >= 3 && h.pair_evaluations() > 10 * split);
            assert_same_lists(&h, &g);
            assert!(g.build_from_grid(&grid, [x, y], split));
            assert_same_lists(&h, &g);
        }
        let (r, per, split, p) = (0.15, [None, None, Some((0.0, 1.0))], 14 * 14 * 13, cube());
        let mut grid = CellGrid::<3>::new();
        grid.bin_in([&p[0], &p[1], &p[2]], r, per, split);
        let q = renumbered(&grid, [&p[0], &p[1], &p[2]], split);
        let pos = [&q[0][..], &q[1][..], &q[2][..]];
        let mut nl = NeighbourList::default();
        grid.build_split_in(pos, r, per, split, &mut nl);
        let (mut h, mut g) = (HalfList::new(), HalfList::new());
        assert!(h.build(&nl, split, |a| grid.slab_of(a)));
        assert!(g.build_from_grid(&grid, pos, split));
        assert!((0..split).any(|a| !g.far(a).is_empty()), "far pairs");
        assert_same_lists(&h, &g);
        // Out of cell order: refused, and empty.
        let (x, y) = lattice(10, 0.0);
        let (xr, yr): (Vec<f64>, Vec<f64>) = (
            x.iter().rev().copied().collect(),
            y.iter().rev().copied().collect(),
        );
        let mut grid = CellGrid::new();
        grid.bin(&xr, &yr, 0.25, &Periodicity::NONE, xr.len());
        assert!(!g.build_from_grid(&grid, [&xr, &yr], xr.len()));
        assert!(g.is_empty() && g.pair_evaluations() == 0);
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
