use super::{Dim, Kernel};
use std::f64::consts::PI;

/// Wendland (1995) C2 kernel in the scaling of Dehnen & Aly (2012), support 2h.
///
/// W = σ(1 − q/2)⁴(1 + 2q) for 0 ≤ q < 2, q = r/h, σ = 7/(4πh²) in 2D and 21/(16πh³) in 3D
/// (the same polynomial is C2 and positive definite in both; Dehnen & Aly 2012, Table 1).
#[derive(Debug, Clone, Copy)]
pub struct WendlandC2 {
    h: f64,
    radius: f64,
    inv_h: f64,
    sigma: f64,
}

impl Kernel for WendlandC2 {
    const SUPPORT: f64 = 2.0;

    fn new_in(h: f64, dim: Dim) -> Self {
        Self {
            h,
            radius: Self::SUPPORT * h,
            inv_h: 1.0 / h,
            sigma: match dim {
                Dim::Two => 7.0 / (4.0 * PI * h * h),
                Dim::Three => 21.0 / (16.0 * PI * h * h * h),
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

    /// Branch-free: the bracket is clamped at 0 and the support enters as a 0/1 factor.
    #[inline]
    fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        // The support as a 0/1 factor: exactly 0 at r ≥ 2h even where q rounds below 2.
        let inside = u8::from(r < self.radius) as f64;
        let t = (1.0 - 0.5 * q).max(0.0);
        let t2 = t * t;
        inside * self.sigma * t2 * t2 * (1.0 + 2.0 * q)
    }

    #[inline]
    fn dw(&self, r: f64) -> f64 {
        // d/dq[(1 − q/2)⁴(1 + 2q)] = −5q(1 − q/2)³
        let q = r * self.inv_h;
        let inside = u8::from(r < self.radius) as f64;
        let t = (1.0 - 0.5 * q).max(0.0);
        inside * -5.0 * self.sigma * self.inv_h * q * t * t * t
    }
}
