//! The cell-grid neighbour search returns exactly the pairs of the O(N²) search, in 2D and 3D.

use proptest::prelude::*;
use tait::sph::neighbours::{
    brute_force, brute_force_in, CellGrid, MinImage, NeighbourList, Periodicity,
};

/// A reproducible uniform [0, 1) sequence (64-bit LCG, Knuth's constants).
fn uniform(mut s: u64) -> impl FnMut() -> f64 {
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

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
    let mut rnd = uniform(12345);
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

/// The proptests' 3D box, m, and its axes with the chosen ones periodic.
const BOX: [f64; 3] = [1.0, 2.0, 1.5];

fn box_axes(periodic: [bool; 3]) -> [Option<(f64, f64)>; 3] {
    std::array::from_fn(|k| periodic[k].then_some((0.0, BOX[k])))
}

/// Points as x, y and z columns.
fn columns(pts: &[(f64, f64, f64)]) -> [Vec<f64>; 3] {
    [
        pts.iter().map(|p| p.0).collect(),
        pts.iter().map(|p| p.1).collect(),
        pts.iter().map(|p| p.2).collect(),
    ]
}

/// The 3D cell grid's lists (split into a first group and walls when `split` < N).
fn search_3d(p: [&[f64]; 3], r: f64, per: [Option<(f64, f64)>; 3], split: usize) -> NeighbourList {
    let mut grid = CellGrid::<3>::new();
    let mut out = NeighbourList::default();
    grid.build_split_in(p, r, per, split, &mut out);
    out
}

/// Brute-force lists with wall–wall pairs (both indices ≥ `split`) removed.
fn expected_3d(
    p: [&[f64]; 3],
    r: f64,
    per: [Option<(f64, f64)>; 3],
    split: usize,
) -> NeighbourList {
    let bf = brute_force_in(p, r, per);
    let mut out = NeighbourList {
        offsets: vec![0],
        indices: vec![],
    };
    for a in 0..p[0].len() {
        out.indices.extend(
            bf.of(a)
                .iter()
                .filter(|&&b| a < split || (b as usize) < split),
        );
        out.offsets.push(out.indices.len() as u32);
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// 3D, any combination of periodic axes (box 1 × 2 × 1.5 m), with and without a wall
    /// group, in arbitrary order and after renumbering each group in cell order.
    #[test]
    fn cell_grid_3d_equals_brute_force_with_periodic_axes_and_walls(
        pts in prop::collection::vec((0.0f64..1.0, 0.0f64..2.0, 0.0f64..1.5), 0..300),
        r in 0.05f64..0.6,
        periodic in prop::array::uniform3(any::<bool>()),
        split_frac in 0.0f64..=1.0,
        from_frac in 0.0f64..=1.0,
    ) {
        let per = box_axes(periodic);
        let split = ((pts.len() as f64) * split_frac) as usize;
        let [mut x, mut y, mut z] = columns(&pts);
        prop_assert_eq!(
            search_3d([&x, &y, &z], r, per, split),
            expected_3d([&x, &y, &z], r, per, split)
        );
        let mut grid = CellGrid::<3>::new();
        grid.bin_in([&x, &y, &z], r, per, split);
        let order = grid.cell_order().to_vec();
        let perm: Vec<usize> = order.iter().map(|&i| i as usize).filter(|&i| i < split)
            .chain(order.iter().map(|&i| i as usize).filter(|&i| i >= split)).collect();
        x = perm.iter().map(|&i| x[i]).collect();
        y = perm.iter().map(|&i| y[i]).collect();
        z = perm.iter().map(|&i| z[i]).collect();
        let mut got = NeighbourList::default();
        grid.build_split_in([&x, &y, &z], r, per, split, &mut got);
        prop_assert!(grid.is_ordered());
        // The lists from some particle on alone (a fluid scene whose half lists hold the
        // fluid's neighbours keeps only the walls'): the same lists there, none before.
        let from = ((pts.len() as f64) * from_frac) as usize;
        let mut part = NeighbourList::default();
        grid.lists_from([&x, &y, &z], from, &mut part);
        prop_assert_eq!(part.len(), x.len());
        for a in 0..x.len() {
            let want: &[u32] = if a < from { &[] } else { got.of(a) };
            prop_assert_eq!(part.of(a), want, "particle {}", a);
        }
        prop_assert_eq!(got, expected_3d([&x, &y, &z], r, per, split));
    }
}

/// A cubic lattice whose spacing equals the radius (every nearest pair at exactly r, excluded)
/// and at 0.5 r, periodic in x: the 3D grid matches brute force on the cell edges too.
#[test]
fn particles_exactly_on_cell_edges_are_found_in_3d() {
    for spacing in [0.25, 0.125] {
        let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..8 {
            for j in 0..7 {
                for k in 0..6 {
                    x.push(i as f64 * spacing);
                    y.push(j as f64 * spacing);
                    z.push(k as f64 * spacing);
                }
            }
        }
        let per = [Some((0.0, 8.0 * spacing)), None, None];
        for r in [0.25, 0.2500000001, 0.3] {
            assert_eq!(
                search_3d([&x, &y, &z], r, per, x.len()),
                brute_force_in([&x, &y, &z], r, per),
                "spacing {spacing}, r {r}"
            );
        }
    }
}

/// The search skips the cells of a block that lie wholly beyond a particle's reach, judged
/// from the particle's distance to its cell's faces (computed as origin + i·side, while binning
/// divides): a lattice of spacing r far from the origin (coordinates about 10³ r, where the
/// faces and the quotients round differently), with particles on the faces and the radius
/// just above and just below the spacing, still gives the brute-force lists, periodic or not.
#[test]
fn cells_beyond_reach_are_skipped_without_losing_pairs_far_from_the_origin() {
    let (spacing, origin) = (0.1, 97.3);
    let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..9 {
        for j in 0..8 {
            for k in 0..7 {
                x.push(origin + i as f64 * spacing);
                y.push(origin + j as f64 * spacing);
                z.push(origin + k as f64 * spacing);
            }
        }
    }
    // Periodic in x (9 cells of one spacing), closed in y and z.
    let per = [Some((origin, 9.0 * spacing)), None, None];
    for r in [
        spacing * (1.0 - 1e-12),
        spacing,
        spacing * (1.0 + 1e-12),
        1.5 * spacing,
    ] {
        for axes in [per, [None; 3]] {
            assert_eq!(
                search_3d([&x, &y, &z], r, axes, x.len()),
                brute_force_in([&x, &y, &z], r, axes),
                "r {r}, axes {axes:?}"
            );
        }
    }
}

/// The 3D grid in 2D: with every z = 0 (one plane of cells) it finds the 2D search's pairs.
#[test]
fn a_flat_3d_set_has_the_2d_lists() {
    let mut rnd = uniform(99);
    let x: Vec<f64> = (0..2000).map(|_| rnd()).collect();
    let y: Vec<f64> = (0..2000).map(|_| rnd()).collect();
    let z = vec![0.0; x.len()];
    let per = Periodicity {
        x: Some((0.0, 1.0)),
        y: None,
    };
    assert_eq!(
        search_3d([&x, &y, &z], 0.05, [per.x, per.y, None], x.len()),
        search(&x, &y, 0.05, &per)
    );
}

#[test]
fn lists_are_deterministic_across_thread_counts_in_3d() {
    let n = 20_000;
    let mut rnd = uniform(777);
    let p: Vec<Vec<f64>> = (0..3).map(|_| (0..n).map(|_| rnd()).collect()).collect();
    let pos = [&p[0][..], &p[1][..], &p[2][..]];
    let per = [None, Some((0.0, 1.0)), None];
    let pool = |t| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    };
    let a = pool(1).install(|| search_3d(pos, 0.06, per, n));
    let b = pool(2).install(|| search_3d(pos, 0.06, per, n));
    assert_eq!(a, b);
    // About (4/3)π·0.06³·n ≈ 18 neighbours each: the set is not trivially sparse.
    assert!(a.pairs() > 10 * n, "{}", a.pairs());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The query for points that are not binned (the residual's fixed probes): every
    /// first-group particle closer than r to the point, once, as a brute-force scan finds
    /// them, for points inside and up to 0.5 m outside the box 1 × 2 × 1.5 m, with any periodic
    /// axes (a periodic point stays in its period, as the probes do).
    #[test]
    fn near_point_equals_brute_force_in_3d(
        pts in prop::collection::vec((0.0f64..1.0, 0.0f64..2.0, 0.0f64..1.5), 0..300),
        queries in prop::collection::vec((-0.5f64..1.5, -0.5f64..2.5, -0.5f64..2.0), 1..40),
        r in 0.05f64..0.6,
        periodic in prop::array::uniform3(any::<bool>()),
        split_frac in 0.0f64..=1.0,
    ) {
        let per = box_axes(periodic);
        let split = ((pts.len() as f64) * split_frac) as usize;
        let [x, y, z] = columns(&pts);
        let mut grid = CellGrid::<3>::new();
        grid.bin_in([&x, &y, &z], r, per, split);
        let img = MinImage::of(&per);
        let (mut sx, mut sy, mut sz) = (Vec::new(), Vec::new(), Vec::new());
        grid.in_slot_order(&x, &mut sx);
        grid.in_slot_order(&y, &mut sy);
        grid.in_slot_order(&z, &mut sz);
        let mut slots = Vec::new();
        for q in &queries {
            let q: [f64; 3] = std::array::from_fn(|k| {
                let c = [q.0, q.1, q.2][k];
                if periodic[k] { c.rem_euclid(BOX[k]) } else { c }
            });
            slots.clear();
            grid.near_point::<true>([&sx, &sy, &sz], q, r * r, &img, &mut slots);
            if !periodic.contains(&true) {
                // On a closed box the image-free scan finds the same.
                let mut closed = Vec::new();
                grid.near_point::<false>([&sx, &sy, &sz], q, r * r, &img, &mut closed);
                prop_assert_eq!(&closed, &slots);
            }
            prop_assert!(slots.is_sorted(), "slots ascend: {:?}", slots);
            // A slot's positions are its particle's: the slot order is a permutation.
            let mut got: Vec<u32> = Vec::new();
            for &s in &slots {
                let (s, b) = (s as usize, grid.particle_in_slot(s as usize));
                prop_assert_eq!([sx[s], sy[s], sz[s]], [x[b], y[b], z[b]]);
                got.push(b as u32);
            }
            got.sort_unstable();
            let want: Vec<u32> = (0..split)
                .filter(|&b| {
                    let d = img.delta_d([q[0] - x[b], q[1] - y[b], q[2] - z[b]]);
                    d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r * r
                })
                .map(|b| b as u32)
                .collect();
            prop_assert_eq!(&got, &want, "query {:?}", q);
        }
    }
}
