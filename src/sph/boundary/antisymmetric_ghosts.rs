//! Mirror-image ghost particles for walls of an axis-aligned rectangle (2D) or box (3D).
//!
//! Every inner particle within `depth` of a wall gets an image reflected across it (and across
//! both walls near a corner; in 3D across two walls near an edge, three near a corner). A ghost's value is an affine map of its source particle's value,
//! `φ_g = alpha + beta·φ_src`:
//! * Dirichlet wall at φ_w: φ_g = 2φ_w − φ_src (antisymmetric). A linear profile through the wall
//!   value is reproduced exactly, which makes the SPH Laplacian consistent to second order at the
//!   wall (cf. Takeda et al. 1994; Marrone et al. 2011 for the same mirror idea in fluids).
//! * Insulated wall: φ_g = φ_src (symmetric, zero normal gradient).
//! * Corner images (reflected across two walls) compose the two maps; the composition depends on
//!   the order when the walls differ, so the mean of both orders is used, which is symmetric in
//!   the two walls (for two Dirichlet walls it gives φ_g = φ_src). In 3D an image across three
//!   walls takes the mean over the six orders.

/// A wall's condition for the ghost map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallValue {
    /// Fixed value φ_w (antisymmetric images).
    Dirichlet(f64),
    /// Zero normal gradient (symmetric images).
    Neumann,
}

impl WallValue {
    /// (alpha, beta) of the single reflection.
    fn map(self) -> (f64, f64) {
        match self {
            WallValue::Dirichlet(v) => (2.0 * v, -1.0),
            WallValue::Neumann => (0.0, 1.0),
        }
    }
}

/// A ghost particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ghost {
    /// Position, m (z = 0 in 2D).
    pub x: f64,
    pub y: f64,
    pub z: f64,
    /// Index of the inner particle it mirrors.
    pub source: u32,
    /// φ_g = alpha + beta·φ_source.
    pub alpha: f64,
    pub beta: f64,
}

/// Walls of the rectangle `[min, max]`, in the order bottom, top, left, right; `None` for an edge
/// that has no wall (nothing is mirrored across it).
pub struct Walls {
    pub min: [f64; 2],
    pub max: [f64; 2],
    pub bottom: Option<WallValue>,
    pub top: Option<WallValue>,
    pub left: Option<WallValue>,
    pub right: Option<WallValue>,
}

/// Mirrors every inner particle closer than `depth` (m) to a wall. Deterministic order: by source
/// particle, then bottom, top, left, right, then corners.
pub fn mirror_ghosts(x: &[f64], y: &[f64], walls: &Walls, depth: f64) -> Vec<Ghost> {
    let mut out = Vec::new();
    for i in 0..x.len() {
        let (px, py) = (x[i], y[i]);
        // (reflected coordinate, map) per axis, for walls within depth.
        let mut ys: Vec<(f64, (f64, f64))> = Vec::with_capacity(2);
        let mut xs: Vec<(f64, (f64, f64))> = Vec::with_capacity(2);
        if let Some(w) = walls.bottom {
            if py - walls.min[1] < depth {
                ys.push((2.0 * walls.min[1] - py, w.map()));
            }
        }
        if let Some(w) = walls.top {
            if walls.max[1] - py < depth {
                ys.push((2.0 * walls.max[1] - py, w.map()));
            }
        }
        if let Some(w) = walls.left {
            if px - walls.min[0] < depth {
                xs.push((2.0 * walls.min[0] - px, w.map()));
            }
        }
        if let Some(w) = walls.right {
            if walls.max[0] - px < depth {
                xs.push((2.0 * walls.max[0] - px, w.map()));
            }
        }
        let src = i as u32;
        for &(gy, (a, b)) in &ys {
            out.push(Ghost {
                x: px,
                y: gy,
                z: 0.0,
                source: src,
                alpha: a,
                beta: b,
            });
        }
        for &(gx, (a, b)) in &xs {
            out.push(Ghost {
                x: gx,
                y: py,
                z: 0.0,
                source: src,
                alpha: a,
                beta: b,
            });
        }
        for &(gy, (ay, by)) in &ys {
            for &(gx, (ax, bx)) in &xs {
                // Mean of the two composition orders (see module docs).
                let alpha = 0.5 * ((ax + bx * ay) + (ay + by * ax));
                out.push(Ghost {
                    x: gx,
                    y: gy,
                    z: 0.0,
                    source: src,
                    alpha,
                    beta: bx * by,
                });
            }
        }
    }
    out
}

/// The walls of a 3D box `[min, max]`: per axis (x, y, z), the low and the high face's condition,
/// `None` for a face with no wall.
pub struct Walls3 {
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub faces: [[Option<WallValue>; 2]; 3],
}

/// The mean over every order of applying the affine maps φ ↦ a + bφ in `maps` (at most three):
/// (alpha, beta) of the composed map. beta is the product in any order.
fn mean_composition(maps: &[(f64, f64)]) -> (f64, f64) {
    let orders: &[&[usize]] = match maps.len() {
        0 => return (0.0, 1.0),
        1 => &[&[0]],
        2 => &[&[0, 1], &[1, 0]],
        _ => &[
            &[0, 1, 2],
            &[0, 2, 1],
            &[1, 0, 2],
            &[1, 2, 0],
            &[2, 0, 1],
            &[2, 1, 0],
        ],
    };
    let mut alpha = 0.0;
    for order in orders {
        // Apply maps[order[0]] first: φ ↦ a + b·φ, then the next to the result.
        let mut a = 0.0;
        for &k in order.iter() {
            let (ak, bk) = maps[k];
            a = ak + bk * a;
        }
        alpha += a;
    }
    let beta = maps.iter().map(|m| m.1).product();
    (alpha / orders.len() as f64, beta)
}

/// [`mirror_ghosts`] in 3D: every inner particle at `pos[axis][i]` closer than `depth` (m) to a
/// wall gets its image across each such wall, across each pair of them on different axes
/// (edges) and across three (corners). Deterministic order: by source particle, then by the set
/// of axes reflected (x, y, z, xy, xz, yz, xyz), low face before high.
pub fn mirror_ghosts_3d(pos: [&[f64]; 3], walls: &Walls3, depth: f64) -> Vec<Ghost> {
    let mut out = Vec::new();
    for i in 0..pos[0].len() {
        let p = [pos[0][i], pos[1][i], pos[2][i]];
        // Per axis: the reflections (coordinate, map) of the walls within depth.
        let mut refl: [Vec<(f64, (f64, f64))>; 3] = Default::default();
        for axis in 0..3 {
            let [lo, hi] = walls.faces[axis];
            if let Some(w) = lo {
                if p[axis] - walls.min[axis] < depth {
                    refl[axis].push((2.0 * walls.min[axis] - p[axis], w.map()));
                }
            }
            if let Some(w) = hi {
                if walls.max[axis] - p[axis] < depth {
                    refl[axis].push((2.0 * walls.max[axis] - p[axis], w.map()));
                }
            }
        }
        let subsets: [&[usize]; 7] = [&[0], &[1], &[2], &[0, 1], &[0, 2], &[1, 2], &[0, 1, 2]];
        for axes in subsets {
            // Every combination of one reflection per chosen axis.
            let counts: Vec<usize> = axes.iter().map(|&a| refl[a].len()).collect();
            if counts.contains(&0) {
                continue;
            }
            let combos: usize = counts.iter().product();
            for c in 0..combos {
                // Mixed-radix digits of c: which reflection on each chosen axis (last fastest).
                let mut rest = c;
                let mut g = p;
                let mut maps = [(0.0, 1.0); 3];
                for (slot, &axis) in axes.iter().enumerate().rev() {
                    let (coord, m) = refl[axis][rest % counts[slot]];
                    rest /= counts[slot];
                    g[axis] = coord;
                    maps[slot] = m;
                }
                let (alpha, beta) = mean_composition(&maps[..axes.len()]);
                out.push(Ghost {
                    x: g[0],
                    y: g[1],
                    z: g[2],
                    source: i as u32,
                    alpha,
                    beta,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests_3d {
    use super::*;

    /// The 3D images: a particle near a corner of the unit cube gets 3 face, 3 edge and 1 corner
    /// image, each at the mirrored position; with every face at the same Dirichlet value v an
    /// image across k faces maps φ to v + (−1)^k (φ − v) (the odd ones antisymmetric about v, the
    /// even ones equal to the source), whatever the order; insulated faces give φ itself.
    #[test]
    fn images_across_faces_edges_and_corners() {
        let (x, y, z) = ([0.1], [0.05], [0.95]);
        let v = 3.0;
        let d = Some(WallValue::Dirichlet(v));
        let walls = Walls3 {
            min: [0.0; 3],
            max: [1.0; 3],
            faces: [[d, d], [d, d], [d, d]],
        };
        let g = mirror_ghosts_3d([&x, &y, &z], &walls, 0.2);
        assert_eq!(g.len(), 7);
        let phi = 1.25;
        for gh in &g {
            let k = [gh.x != x[0], gh.y != y[0], gh.z != z[0]]
                .iter()
                .filter(|&&m| m)
                .count();
            let sign = if k % 2 == 1 { -1.0 } else { 1.0 };
            let want = v + sign * (phi - v);
            assert!((gh.alpha + gh.beta * phi - want).abs() < 1e-12, "{gh:?}");
            for (c, (lo, p)) in [
                (gh.x, (0.0, x[0])),
                (gh.y, (0.0, y[0])),
                (gh.z, (1.0, z[0])),
            ] {
                assert!(c == p || (c - (2.0 * lo - p)).abs() < 1e-15, "{gh:?}");
            }
        }
        let n = Some(WallValue::Neumann);
        let insulated = Walls3 {
            faces: [[n, n], [n, n], [n, n]],
            ..walls
        };
        for gh in mirror_ghosts_3d([&x, &y, &z], &insulated, 0.2) {
            assert_eq!((gh.alpha, gh.beta), (0.0, 1.0));
        }
        // Far from every face: no image.
        assert!(mirror_ghosts_3d([&[0.5], &[0.5], &[0.5]], &walls, 0.2).is_empty());
    }
}
