use super::{Dim, Kernel};
use std::f64::consts::PI;

/// Quintic spline (Morris, Fox & Zhu 1997, Eq. 25), support 3h.
///
/// W = σ[(3 − q)⁵ − 6(2 − q)⁵ + 15(1 − q)⁵], each bracket only while its base is positive,
/// q = r/h, σ = 7/(478πh²) in 2D and 1/(120πh³) in 3D (4π∫q²[…]dq = 120π; the 3/(359πh³)
/// often quoted for 3D integrates to 1.003, `tests/kernels.rs`).
#[derive(Debug, Clone, Copy)]
pub struct QuinticSpline {
    h: f64,
    radius: f64,
    inv_h: f64,
    sigma: f64,
}

impl QuinticSpline {
    /// The brackets 3 − q, 2 − q, 1 − q (clamped at 0 by the callers), and 1 inside the support
    /// r < 3h, 0 outside: a multiplier rather than a test, so no jump is emitted and W is exactly
    /// 0 at and beyond the support even where q rounds to just below 3.
    #[inline(always)]
    fn brackets(&self, r: f64) -> (f64, f64, f64, f64) {
        let q = r * self.inv_h;
        let inside = u8::from(r < self.radius) as f64;
        (3.0 - q, 2.0 - q, 1.0 - q, inside)
    }
}

impl Kernel for QuinticSpline {
    const SUPPORT: f64 = 3.0;

    fn new_in(h: f64, dim: Dim) -> Self {
        Self {
            h,
            radius: Self::SUPPORT * h,
            inv_h: 1.0 / h,
            sigma: match dim {
                Dim::Two => 7.0 / (478.0 * PI * h * h),
                Dim::Three => 1.0 / (120.0 * PI * h * h * h),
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

    /// Branch-free: each bracket is clamped at 0 instead of tested and the support enters as a
    /// 0/1 factor, so the kernel costs the same at every r and never mispredicts; a clamped
    /// bracket adds an exact 0, so values equal the piecewise form bit for bit.
    #[inline]
    fn w(&self, r: f64) -> f64 {
        let p5 = |t: f64| {
            let t = t.max(0.0);
            let t2 = t * t;
            t2 * t2 * t
        };
        let (a, b, c, inside) = self.brackets(r);
        inside * self.sigma * (p5(a) - 6.0 * p5(b) + 15.0 * p5(c))
    }

    #[inline]
    fn dw(&self, r: f64) -> f64 {
        let p4 = |t: f64| {
            let t = t.max(0.0);
            let t2 = t * t;
            t2 * t2
        };
        let (a, b, c, inside) = self.brackets(r);
        inside * self.sigma * self.inv_h * (-5.0 * p4(a) + 30.0 * p4(b) - 75.0 * p4(c))
    }
}
