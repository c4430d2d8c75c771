//! Smoothing kernels in 2D and 3D.
//!
//! Each kernel is a small value type built for one smoothing length `h` (m) and one dimension D
//! ([`Dim`]), holding its normalisation σ (1/m^D) so that ∫W dV = 1 over the plane or space:
//! the shape in q = r/h is the same in both, σ is the only per-dimension constant.
//! `w(r)` is W (1/m^D), `dw(r)` is dW/dr (1/m^(D+1), ≤ 0). The gradient is
//! ∇_a W_ab = dW/dr · x_ab / r (`grad`, `grad3`). Support radius is `support · h`.
//!
//! Kernels are selected once per run by [`KernelKind`] and then used monomorphised through
//! [`with_kernel!`](crate::with_kernel), so no pair loop branches on the kernel type.

mod cubic_spline;
mod quintic;
mod wendland_c2;

pub use cubic_spline::CubicSpline;
pub use quintic::QuinticSpline;
pub use wendland_c2::WendlandC2;

use serde::{Deserialize, Serialize};

/// The spatial dimension of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dim {
    Two,
    Three,
}

impl Dim {
    /// The dimension of a scene whose positions are `[f64; D]`: 3 for D = 3, else 2.
    pub const fn of<const D: usize>() -> Dim {
        if D == 3 {
            Dim::Three
        } else {
            Dim::Two
        }
    }

    /// 2 or 3.
    pub fn n(self) -> usize {
        match self {
            Dim::Two => 2,
            Dim::Three => 3,
        }
    }
}

/// a·b, summed in axis order (for D = 2 exactly `a[0]b[0] + a[1]b[1]`, as the 2D code always
/// wrote it, so results do not depend on whether a loop is written per axis).
#[inline(always)]
pub fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    let mut s = a[0] * b[0];
    for i in 1..D {
        s += a[i] * b[i];
    }
    s
}

/// |d|², summed in axis order ([`dot`]).
#[inline(always)]
pub fn norm2<const D: usize>(d: &[f64; D]) -> f64 {
    dot(d, d)
}

/// A radially symmetric smoothing kernel with compact support, in 2D or 3D.
pub trait Kernel: Copy + Send + Sync + std::fmt::Debug {
    /// Support radius in units of h (2 for cubic spline and Wendland C2, 3 for the quintic).
    const SUPPORT: f64;

    /// The kernel for smoothing length `h` (m) in dimension `dim`.
    fn new_in(h: f64, dim: Dim) -> Self;

    /// The 2D kernel for smoothing length `h` (m).
    fn new(h: f64) -> Self {
        Self::new_in(h, Dim::Two)
    }

    /// Smoothing length h, m.
    fn h(&self) -> f64;

    /// W(r), 1/m^D.
    fn w(&self, r: f64) -> f64;

    /// dW/dr at r, 1/m^(D+1). Zero at r = 0 and beyond the support.
    fn dw(&self, r: f64) -> f64;

    /// Support radius, m.
    #[inline]
    fn radius(&self) -> f64 {
        Self::SUPPORT * self.h()
    }

    /// Support radius squared, m²: the bound the pair loops compare r² against (`r² ≥ R²` ⇒
    /// `r ≥ R`, since `sqrt(fl(R²)) = R` and `sqrt` is monotone, so W = dW/dr = 0 there).
    #[inline]
    fn radius2(&self) -> f64 {
        let r = self.radius();
        r * r
    }

    /// dW/dr / r (1/m^(D+2)), the factor that turns x_ab into ∇_a W_ab. Finite at r = 0 for these
    /// kernels (returns 0 there: the self term never contributes a gradient).
    #[inline]
    fn dw_over_r(&self, r: f64) -> f64 {
        if r > 0.0 {
            self.dw(r) / r
        } else {
            0.0
        }
    }

    /// ∇_a W_ab for the separation x_ab = (dx, dy), 1/m³ (a 2D kernel).
    #[inline]
    fn grad(&self, dx: f64, dy: f64) -> [f64; 2] {
        self.grad_d([dx, dy])
    }

    /// ∇_a W_ab for the separation x_ab = `d` in D dimensions, 1/m^(D+1) (a kernel built for D).
    #[inline]
    fn grad_d<const D: usize>(&self, d: [f64; D]) -> [f64; D] {
        let f = self.dw_over_r(norm2(&d).sqrt());
        d.map(|x| f * x)
    }

    /// ∇_a W_ab for the separation x_ab = (dx, dy, dz), 1/m⁴ (a 3D kernel).
    #[inline]
    fn grad3(&self, dx: f64, dy: f64, dz: f64) -> [f64; 3] {
        self.grad_d([dx, dy, dz])
    }
}

/// Which kernel a case uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    /// Monaghan (1992) cubic B-spline, support 2h.
    CubicSpline,
    /// Wendland (1995) C2, support 2h.
    WendlandC2,
    /// Morris (1997) quintic spline, support 3h.
    Quintic,
}

impl KernelKind {
    /// Support radius in units of h.
    pub fn support(self) -> f64 {
        match self {
            KernelKind::CubicSpline => CubicSpline::SUPPORT,
            KernelKind::WendlandC2 => WendlandC2::SUPPORT,
            KernelKind::Quintic => QuinticSpline::SUPPORT,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            KernelKind::CubicSpline => "cubic_spline",
            KernelKind::WendlandC2 => "wendland_c2",
            KernelKind::Quintic => "quintic",
        }
    }
}

/// Runs `$body` with `$k` bound to the concrete kernel chosen by `$kind` for length `$h` (in 2D,
/// or in the [`Dim`] `$dim` when given), monomorphising the body once per kernel type.
#[macro_export]
macro_rules! with_kernel {
    ($kind:expr, $h:expr, |$k:ident| $body:expr) => {
        match $kind {
            $crate::sph::kernel::KernelKind::CubicSpline => {
                let $k = <$crate::sph::kernel::CubicSpline as $crate::sph::kernel::Kernel>::new($h);
                $body
            }
            $crate::sph::kernel::KernelKind::WendlandC2 => {
                let $k = <$crate::sph::kernel::WendlandC2 as $crate::sph::kernel::Kernel>::new($h);
                $body
            }
            $crate::sph::kernel::KernelKind::Quintic => {
                let $k =
                    <$crate::sph::kernel::QuinticSpline as $crate::sph::kernel::Kernel>::new($h);
                $body
            }
        }
    };
    ($kind:expr, $h:expr, $dim:expr, |$k:ident| $body:expr) => {
        match $kind {
            $crate::sph::kernel::KernelKind::CubicSpline => {
                let $k = <$crate::sph::kernel::CubicSpline as $crate::sph::kernel::Kernel>::new_in(
                    $h, $dim,
                );
                $body
            }
            $crate::sph::kernel::KernelKind::WendlandC2 => {
                let $k = <$crate::sph::kernel::WendlandC2 as $crate::sph::kernel::Kernel>::new_in(
                    $h, $dim,
                );
                $body
            }
            $crate::sph::kernel::KernelKind::Quintic => {
                let $k =
                    <$crate::sph::kernel::QuinticSpline as $crate::sph::kernel::Kernel>::new_in(
                        $h, $dim,
                    );
                $body
            }
        }
    };
}
