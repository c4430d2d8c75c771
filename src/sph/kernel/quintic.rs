use super::Kernel;
use std::f64::consts::PI;

/// Quintic spline (Morris, Fox & Zhu 1997, Eq. 25), support 3h.
///
/// W = σ[(3 − q)⁵ − 6(2 − q)⁵ + 15(1 − q)⁵], each bracket only while its base is positive,
/// q = r/h, σ = 7/(478πh²) in 2D.
#[derive(Debug, Clone, Copy)]
pub struct QuinticSpline {
    h: f64,
    radius: f64,
    inv_h: f64,
    sigma: f64,
}

impl Kernel for QuinticSpline {
    const SUPPORT: f64 = 3.0;

    fn new(h: f64) -> Self {
        Self {
            h,
            radius: Self::SUPPORT * h,
            inv_h: 1.0 / h,
            sigma: 7.0 / (478.0 * PI * h * h),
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
        if q >= 3.0 {
            return 0.0;
        }
        let p5 = |t: f64| {
            let t2 = t * t;
            t2 * t2 * t
        };
        let mut s = p5(3.0 - q);
        if q < 2.0 {
            s -= 6.0 * p5(2.0 - q);
        }
        if q < 1.0 {
            s += 15.0 * p5(1.0 - q);
        }
        self.sigma * s
    }

    #[inline]
    fn dw(&self, r: f64) -> f64 {
        if r >= self.radius {
            return 0.0;
        }
        let q = r * self.inv_h;
        if q >= 3.0 {
            return 0.0;
        }
        let p4 = |t: f64| {
            let t2 = t * t;
            t2 * t2
        };
        let mut s = -5.0 * p4(3.0 - q);
        if q < 2.0 {
            s += 30.0 * p4(2.0 - q);
        }
        if q < 1.0 {
            s -= 75.0 * p4(1.0 - q);
        }
        self.sigma * self.inv_h * s
    }
}
