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

    #[inline]
    fn dw(&self, r: f64) -> f64 {
        if r >= self.radius {
            return 0.0;
        }
        let q = r * self.inv_h;
        let s = self.sigma * self.inv_h;
        if q < 1.0 {
            s * (-3.0 * q + 2.25 * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            -s * 0.75 * t * t
        } else {
            0.0
        }
    }
}
