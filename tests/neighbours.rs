//! The cell-grid neighbour search returns exactly the pairs of the O(N²) search.

use proptest::prelude::*;
use tait::sph::neighbours::{brute_force, CellGrid, NeighbourList, Periodicity};

fn search(x: &[f64], y: &[f64], r: f64, per: &Periodicity) -> NeighbourList {
    let mut grid = CellGrid::new();
    let mut out = NeighbourList::default();
    grid.build(x, y, r, per, &mut out);
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn cell_grid_equals_brute_force_on_random_sets(
        pts in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 0..400),
        r in 0.01f64..0.4,
    ) {
        let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let y: Vec<f64> = pts.iter().map(|p| p.1).collect();
        prop_assert_eq!(search(&x, &y, r, &Periodicity::NONE), brute_force(&x, &y, r, &Periodicity::NONE));
    }

    /// The split build (particles from `split` on are walls that see only the first group),
    /// both on arbitrary order (lists sorted per particle) and after renumbering each group in
    /// cell order (lists ascending without a sort), equals the brute-force lists with wall–wall
    /// pairs removed.
    #[test]
    fn split_build_equals_brute_force_without_wall_pairs_in_any_order(
        pts in prop::collection::vec((0.0f64..1.0, 0.0f64..2.0), 1..300),
        split_frac in 0.0f64..1.0,
        r in 0.02f64..0.45,
        px in any::<bool>(),
    ) {
        let per = Periodicity { x: px.then_some((0.0, 1.0)), y: None };
        let split = ((pts.len() as f64) * split_frac) as usize;
        let mut x: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let mut y: Vec<f64> = pts.iter().map(|p| p.1).collect();
        let expect = |x: &[f64], y: &[f64]| {
            let bf = brute_force(x, y, r, &per);
            let mut out = NeighbourList { offsets: vec![0], indices: vec![] };
            for a in 0..x.len() {
                out.indices.extend(bf.of(a).iter().filter(|&&b| a < split || (b as usize) < split));
                out.offsets.push(out.indices.len() as u32);
            }
            out
        };
        let mut grid = CellGrid::new();
        let mut got = NeighbourList::default();
        grid.build_split(&x, &y, r, &per, split, &mut got);
        prop_assert_eq!(&got, &expect(&x, &y));
        // Renumber each group in cell order, as the fluid scene does, and search again.
        grid.bin(&x, &y, r, &per, split);
        let order = grid.cell_order().to_vec();
        let perm: Vec<usize> = order.iter().map(|&i| i as usize).filter(|&i| i < split)
            .chain(order.iter().map(|&i| i as usize).filter(|&i| i >= split)).collect();
        x = perm.iter().map(|&i| x[i]).collect();
        y = perm.iter().map(|&i| y[i]).collect();
        grid.build_split(&x, &y, r, &per, split, &mut got);
        prop_assert!(grid.is_ordered());
        prop_assert_eq!(&got, &expect(&x, &y));
    }

    #[test]
    fn cell_grid_equals_brute_force_with_periodic_axes(
        pts in prop::collection::vec((0.0f64..1.0, 0.0f64..2.0), 0..300),
        r in 0.02f64..0.45,
        px in any::<bool>(),
        py in any::<bool>(),
    ) {
        let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let y: Vec<f64> = pts.iter().map(|p| p.1).collect();
        let per = Periodicity { x: px.then_some((0.0, 1.0)), y: py.then_some((0.0, 2.0)) };
        prop_assert_eq!(search(&x, &y, r, &per), brute_force(&x, &y, r, &per));
    }
}

#[test]
fn particles_exactly_on_cell_edges_are_found() {
    // A lattice whose spacing equals the radius puts every particle on a cell edge and every
    // nearest pair at exactly r = radius (excluded: the test is r < radius) — and a lattice at
    // 0.5·radius puts pairs at exactly r = radius too. Both must match brute force exactly.
    for spacing in [0.25, 0.125, 0.1] {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..17 {
            for j in 0..13 {
                x.push(i as f64 * spacing);
                y.push(j as f64 * spacing);
            }
        }
        for r in [0.25, 0.2500000001, 0.3] {
            let got = search(&x, &y, r, &Periodicity::NONE);
            assert_eq!(
                got,
                brute_force(&x, &y, r, &Periodicity::NONE),
                "spacing {spacing}, r {r}"
            );
        }
    }
}

#[test]
fn lists_are_deterministic_across_thread_counts() {
    let n = 5000;
    let mut s = 12345u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let x: Vec<f64> = (0..n).map(|_| rnd()).collect();
    let y: Vec<f64> = (0..n).map(|_| rnd()).collect();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| search(&x, &y, 0.03, &Periodicity::NONE));
    let b = two.install(|| search(&x, &y, 0.03, &Periodicity::NONE));
    assert_eq!(a, b);
    assert!(a.pairs() > n, "the test set must have neighbours");
}
