//! One full fluid step (stable Δt, integrator step with its neighbour search and every physics
//! pass, divergence check) for N = 10³ … 10⁶ particles: the shipped periodic Taylor–Green box
//! at nx = 32, 100, 316, 1000 (all fluid, no walls), with 1 and 2 rayon threads.
//!
//! `cargo bench --bench fluid_step`; divan prints the median time per step, and per particle
//! with the item counter (N items per step). Before the benchmarks it prints an allocation
//! census: heap allocations in 100 steps once warm, counted over all threads by a counting global
//! allocator (divan's own profiler counts only the benchmark thread, and with a rayon pool the
//! work runs on the pool's threads).
//!
//! 10⁶ takes ~1–3 s per step, so it has its own benchmark with few samples.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use tait::run::fluid::build_sim;
use tait::sph::fluid::FluidSim;
use tait::sph::runner::Scheme;

/// Counts every allocation (and reallocation) in the process, on any thread.
struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(l.size() as u64, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(l.size() as u64, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(new as u64, Ordering::Relaxed);
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    census();
    divan::main();
}

/// The shipped Taylor–Green box at `nx` × `nx`.
fn sim(nx: u32) -> FluidSim {
    let json = tait::cases::shipped::shipped("taylor_green").expect("taylor_green is shipped");
    let mut c = tait::cases::parse_case(json).expect("taylor_green parses");
    c.resolution.nx = Some(nx);
    c.resolution.dx = None;
    build_sim(&c).expect("the Taylor–Green box builds")
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

fn step(s: &mut FluidSim) {
    let (dt, _) = s.stable_dt();
    s.advance(dt)
        .expect("the Taylor–Green box does not diverge");
}

/// Heap allocations per step once warm (20 warm-up steps, 100 counted one by one), at 1 and 2
/// threads: total allocations, bytes, and how many of the steps allocated at all (a buffer that
/// still grows now and then shows as a few steps; an allocation in the loop as every step).
fn census() {
    const COUNTED: usize = 100;
    for threads in [1, 2] {
        let p = pool(threads);
        let mut s = sim(100);
        p.install(|| (0..20).for_each(|_| step(&mut s)));
        let (mut allocs, mut bytes, mut allocating) = (0u64, 0u64, 0usize);
        for _ in 0..COUNTED {
            let (a0, b0) = (
                ALLOCS.load(Ordering::Relaxed),
                BYTES.load(Ordering::Relaxed),
            );
            p.install(|| step(&mut s));
            let a = ALLOCS.load(Ordering::Relaxed) - a0;
            allocs += a;
            bytes += BYTES.load(Ordering::Relaxed) - b0;
            allocating += usize::from(a > 0);
        }
        println!(
            "allocation census, 100 x 100 Taylor-Green box, {threads} thread(s): {allocs} allocations ({bytes} bytes) in {COUNTED} warm steps; {allocating} of the steps allocated"
        );
    }
}

fn bench_step(bencher: divan::Bencher, threads: usize, nx: u32) {
    let p = pool(threads);
    let mut s = sim(nx);
    p.install(|| (0..2).for_each(|_| step(&mut s)));
    let n = s.fluid_count() + s.boundary_count();
    bencher
        .counter(divan::counter::ItemsCount::new(n))
        .bench_local(|| p.install(|| step(&mut s)));
}

/// N ≈ 10³, 10⁴, 10⁵.
#[divan::bench(args = [32, 100, 316], consts = [1, 2], sample_count = 20, sample_size = 1)]
fn step_small<const THREADS: usize>(bencher: divan::Bencher, nx: u32) {
    bench_step(bencher, THREADS, nx);
}

/// N = 10⁶: a few samples of one step each.
#[divan::bench(args = [1000], consts = [1, 2], sample_count = 5, sample_size = 1)]
fn step_1e6<const THREADS: usize>(bencher: divan::Bencher, nx: u32) {
    bench_step(bencher, THREADS, nx);
}
