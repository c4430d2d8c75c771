//! Mirror-image ghost particles for walls of an axis-aligned rectangle.
//!
//! Every inner particle within `depth` of a wall gets an image reflected across it (and across
//! both walls near a corner). A ghost's value is an affine map of its source particle's value,
//! `φ_g = alpha + beta·φ_src`:
//! * Dirichlet wall at φ_w: φ_g = 2φ_w − φ_src (antisymmetric). A linear profile through the wall
//!   value is reproduced exactly, which makes the SPH Laplacian consistent to second order at the
//!   wall (cf. Takeda et al. 1994; Marrone et al. 2011 for the same mirror idea in fluids).
//! * Insulated wall: φ_g = φ_src (symmetric, zero normal gradient).
//! * Corner images (reflected across two walls) compose the two maps; the composition depends on
//!   the order when the walls differ, so the mean of both orders is used, which is symmetric in
//!   the two walls (for two Dirichlet walls it gives φ_g = φ_src).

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
    /// Position, m.
    pub x: f64,
    pub y: f64,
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
                source: src,
                alpha: a,
                beta: b,
            });
        }
        for &(gx, (a, b)) in &xs {
            out.push(Ghost {
                x: gx,
                y: py,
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
                    source: src,
                    alpha,
                    beta: bx * by,
                });
            }
        }
    }
    out
}
