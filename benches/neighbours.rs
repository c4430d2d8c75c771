//! Neighbour search throughput: cell-grid CSR build for N = 10³ … 10⁶ particles on a jittered
//! lattice at h = 1.3·dx (cubic spline support 2h), with 1 and 2 rayon threads.
//!
//! `cargo bench --bench neighbours`; divan prints the median per build. Cost per particle is the
//! median divided by N; linear scaling shows as a constant cost per particle.

use tait::sph::neighbours::{CellGrid, NeighbourList, Periodicity};

fn main() {
    divan::main();
}

fn lattice(n: usize) -> (Vec<f64>, Vec<f64>, f64) {
    let side = (n as f64).sqrt().round() as usize;
    let dx = 1.0 / side as f64;
    let mut s = 0x9e3779b97f4a7c15u64;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let (mut x, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for j in 0..side {
        for i in 0..side {
            x.push((i as f64 + 0.5 + 0.2 * rnd()) * dx);
            y.push((j as f64 + 0.5 + 0.2 * rnd()) * dx);
        }
    }
    (x, y, dx)
}

#[divan::bench(args = [1_000, 10_000, 100_000, 1_000_000], consts = [1, 2], sample_count = 10)]
fn build<const THREADS: usize>(bencher: divan::Bencher, n: usize) {
    let (x, y, dx) = lattice(n);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(THREADS)
        .build()
        .expect("thread pool");
    let mut grid = CellGrid::new();
    let mut out = NeighbourList::default();
    bencher
        .counter(divan::counter::ItemsCount::new(x.len()))
        .bench_local(|| {
            pool.install(|| grid.build(&x, &y, 2.6 * dx, &Periodicity::NONE, &mut out));
            divan::black_box(out.pairs())
        });
}
