use super::{Dim, Kernel};
use std::f64::consts::PI;

/// Cubic B-spline (Monaghan & Lattanzio 1985; Monaghan 1992, Eq. 2.6), support 2h.
///
/// W = σ(1 − 1.5q² + 0.75q³) for 0 ≤ q < 1, σ·0.25(2 − q)³ for 1 ≤ q < 2, with q = r/h and the
/// normalisation σ = 10/(7πh²) in 2D, 1/(πh³) in 3D (Monaghan 1992, Eq. 2.6 and after). (The
/// seed report's Eq. 1 prints the equivalent 2D form 15/(7πh²)·(2/3 − q² + q³/2) with the wrong
/// sign on q³/2 and σ multiplied instead of divided.)
#[derive(Debug, Clone, Copy)]
pub struct CubicSpline {
    h: f64,
    radius: f64,
    inv_h: f64,
    sigma: f64,
}

impl Kernel for CubicSpline {
    const SUPPORT: f64 = 2.0;

    fn new_in(h: f64, dim: Dim) -> Self {
        Self {
            h,
            radius: Self::SUPPORT * h,
            inv_h: 1.0 / h,
            sigma: match dim {
                Dim::Two => 10.0 / (7.0 * PI * h * h),
                Dim::Three => 1.0 / (PI * h * h * h),
            },
        }
    }

    #[inline]
    fn h(&self) -> f64 {
        self.h
    }

    #[inline]
    fn radius(&self) -> f64 {
        self.radius
    }

    #[inline]
    fn w(&self, r: f64) -> f64 {
        if r >= self.radius {
            return 0.0;
        }
        let q = r * self.inv_h;
        if q < 1.0 {
            self.sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            self.sigma * 0.25 * t * t * t
        } else {
            0.0
        }
    }

    /// dW/dr = (σ/h)(−3q + 2.25q²) for q < 1, −(σ/h)·0.75(2 − q)² for 1 ≤ q < 2, 0 beyond
    /// (Monaghan 1992, Eq. 2.6 differentiated), in 1/m³ (2D) or 1/m⁴ (3D).
    ///
    /// Both pieces are computed and one is selected, rather than branched to: the pair loops
    /// call this on four pairs at once ([`crate::sph::fluid`]'s pair blocks), where a branch
    /// would keep the compiler from vectorising and, one pair at a time, mispredicts on the
    /// pairs that straddle q = 1. Same operations on the selected piece, so the same bits.
    #[inline]
    fn dw(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let s = self.sigma * self.inv_h;
        let inner = s * (-3.0 * q + 2.25 * q * q);
        let t = 2.0 - q;
        let outer = -s * 0.75 * t * t;
        let piece = if q < 1.0 {
            inner
        } else if q < 2.0 {
            outer
        } else {
            0.0
        };
        if r >= self.radius {
            0.0
        } else {
            piece
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The select form of dW/dr equals the piecewise form with branches (Monaghan 1992, Eq. 2.6
    /// differentiated) bit for bit, over 0 ≤ r ≤ 2.2h on a fine sweep plus the floats around
    /// q = 1 and q = 2, in 2D and 3D; NaN in, 0 out, as before.
    #[test]
    fn select_form_equals_the_branches() {
        for dim in [Dim::Two, Dim::Three] {
            let k = CubicSpline::new_in(0.0085 * 1.7320508, dim);
            let branches = |r: f64| {
                if r >= k.radius {
                    return 0.0;
                }
                let q = r * k.inv_h;
                let s = k.sigma * k.inv_h;
                if q < 1.0 {
                    s * (-3.0 * q + 2.25 * q * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    -s * 0.75 * t * t
                } else {
                    0.0
                }
            };
            let mut rs: Vec<f64> = (0..=22_000).map(|i| k.h * f64::from(i) * 1e-4).collect();
            for edge in [k.h, k.radius] {
                let mut r = edge;
                for _ in 0..8 {
                    r = r.next_down();
                }
                for _ in 0..16 {
                    rs.push(r);
                    r = r.next_up();
                }
            }
            for r in rs {
                assert_eq!(k.dw(r).to_bits(), branches(r).to_bits(), "r = {r}");
            }
            assert_eq!(k.dw(f64::NAN), 0.0);
        }
    }
}
