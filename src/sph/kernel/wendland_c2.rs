use super::Kernel;
use std::f64::consts::PI;

/// Wendland (1995) C2 kernel in the scaling of Dehnen & Aly (2012), support 2h.
///
/// W = σ(1 − q/2)⁴(1 + 2q) for 0 ≤ q < 2, q = r/h, σ = 7/(4πh²) in 2D.
#[derive(Debug, Clone, Copy)]
pub struct WendlandC2 {
    h: f64,
    radius: f64,
    inv_h: f64,
    sigma: f64,
}

impl Kernel for WendlandC2 {
    const SUPPORT: f64 = 2.0;

    fn new(h: f64) -> Self {
        Self {
            h,
            radius: Self::SUPPORT * h,
            inv_h: 1.0 / h,
            sigma: 7.0 / (4.0 * PI * h * h),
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
        if q < 2.0 {
            let t = 1.0 - 0.5 * q;
            let t2 = t * t;
            self.sigma * t2 * t2 * (1.0 + 2.0 * q)
        } else {
            0.0
        }
    }

    #[inline]
    fn dw(&self, r: f64) -> f64 {
        if r >= self.radius {
            return 0.0;
        }
        // d/dq[(1 − q/2)⁴(1 + 2q)] = −5q(1 − q/2)³
        let q = r * self.inv_h;
        if q < 2.0 {
            let t = 1.0 - 0.5 * q;
            -5.0 * self.sigma * self.inv_h * q * t * t * t
        } else {
            0.0
        }
    }
}
