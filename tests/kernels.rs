//! Properties every smoothing kernel must have (Monaghan 2005 §2; Dehnen & Aly 2012).

use tait::sph::kernel::{CubicSpline, Dim, Kernel, QuinticSpline, WendlandC2};

/// ∫W dA over the plane by the midpoint rule on a fine polar grid: 2π∫ W(r) r dr.
fn radial_integral<K: Kernel>(k: &K) -> f64 {
    let n = 200_000;
    let rmax = k.radius();
    let dr = rmax / n as f64;
    (0..n)
        .map(|i| {
            let r = (i as f64 + 0.5) * dr;
            k.w(r) * r * dr
        })
        .sum::<f64>()
        * 2.0
        * std::f64::consts::PI
}

fn check_kernel<K: Kernel>(name: &str) {
    for h in [0.013, 1.0, 7.5] {
        let k = K::new(h);
        // Midpoint rule on 2·10⁵ radial cells: error O(dr²) ≈ 1e-10 relative; 1e-8 leaves margin.
        let integral = radial_integral(&k);
        assert!(
            (integral - 1.0).abs() < 1e-8,
            "{name}: ∫W dA = {integral} for h = {h}"
        );
        // Compact support: zero at and beyond the radius, positive just inside.
        assert_eq!(k.w(k.radius()), 0.0, "{name}: W(support) ≠ 0");
        assert_eq!(k.w(1.5 * k.radius()), 0.0);
        assert_eq!(k.dw(k.radius()), 0.0);
        assert!(k.w(0.999 * k.radius()) > 0.0);
        // W ≥ 0, dW/dr ≤ 0 and dW/dr = finite difference of W everywhere on the support.
        let n = 3000;
        for i in 1..n {
            let r = k.radius() * i as f64 / n as f64;
            assert!(k.w(r) >= 0.0, "{name}: W < 0 at r = {r}");
            assert!(k.dw(r) <= 0.0, "{name}: dW/dr > 0 at r = {r}");
            let e = 1e-6 * h;
            let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
            // Central difference error ≈ W'''e²/6 ~ 1e-12·W'(0) scale; the kernels are C2 (cubic
            // has a jump in W''' only), so 1e-6 relative to the peak |W'| is a strict bound.
            let scale = k.w(0.0) / h;
            assert!(
                (fd - k.dw(r)).abs() < 1e-6 * scale,
                "{name}: dW/dr = {} but finite difference {fd} at r = {r}",
                k.dw(r)
            );
        }
        assert_eq!(k.dw(0.0), 0.0, "{name}: gradient at r = 0 must vanish");
    }
}

#[test]
fn cubic_spline_is_normalised_compact_and_differentiable() {
    check_kernel::<CubicSpline>("cubic spline");
}

#[test]
fn wendland_c2_is_normalised_compact_and_differentiable() {
    check_kernel::<WendlandC2>("wendland c2");
}

#[test]
fn quintic_is_normalised_compact_and_differentiable() {
    check_kernel::<QuinticSpline>("quintic");
}

#[test]
fn cubic_spline_has_the_monaghan_normalisation_not_the_seed_misprint() {
    // σ = 10/(7πh²): W(0) = σ. The seed's Eq. 1 prints factor (15/7)πh² with 2/3 − q² − q³/2.
    let h = 0.2;
    let k = CubicSpline::new(h);
    let sigma = 10.0 / (7.0 * std::f64::consts::PI * h * h);
    assert!((k.w(0.0) - sigma).abs() < 1e-12 * sigma);
    // The equivalent 15/(7πh²)(2/3 − q² + q³/2) form, evaluated at q = 0.5:
    let q: f64 = 0.5;
    let alt = 15.0 / (7.0 * std::f64::consts::PI * h * h) * (2.0 / 3.0 - q * q + 0.5 * q.powi(3));
    assert!((k.w(q * h) - alt).abs() < 1e-12 * sigma);
}

/// Σ_b V_b W_ab ≈ 1 and Σ_b V_b ∇W_ab = 0 at an interior point of a square lattice.
fn lattice_partition_of_unity<K: Kernel>(h_over_dx: f64) -> (f64, f64) {
    let dx = 0.1;
    let k = K::new(h_over_dx * dx);
    let (mut s, mut gx) = (0.0, 0.0);
    let m = 12;
    for i in -m..=m {
        for j in -m..=m {
            let (x, y) = (i as f64 * dx + 0.013, j as f64 * dx - 0.007);
            let r = (x * x + y * y).sqrt();
            s += dx * dx * k.w(r);
            gx += dx * dx * k.grad(-x, -y)[0];
        }
    }
    (s, gx)
}

#[test]
fn kernels_sum_to_one_on_a_lattice() {
    // At the h/dx each kernel is used with (cubic 1.3, Wendland C2 2.0 — it needs a wider h for
    // lattice consistency, Dehnen & Aly 2012 — quintic 1.0) the lattice sums are within 1 % of
    // unity and the gradient sums within 1 % of 1/h (measured: all well inside).
    for (name, (s, g)) in [
        ("cubic", lattice_partition_of_unity::<CubicSpline>(1.3)),
        ("wendland", lattice_partition_of_unity::<WendlandC2>(2.0)),
        ("quintic", lattice_partition_of_unity::<QuinticSpline>(1.0)),
    ] {
        assert!((s - 1.0).abs() < 0.01, "{name}: Σ V W = {s}, Σ V ∇W = {g}");
        assert!(g.abs() < 0.01 / 0.13, "{name}: Σ V ∇W = {g}");
    }
}

/// ∫W dV over space by the midpoint rule on 2·10⁵ radial shells: 4π∫ W(r) r² dr.
fn radial_integral_3d<K: Kernel>(k: &K) -> f64 {
    let n = 200_000;
    let dr = k.radius() / n as f64;
    (0..n)
        .map(|i| {
            let r = (i as f64 + 0.5) * dr;
            k.w(r) * r * r * dr
        })
        .sum::<f64>()
        * 4.0
        * std::f64::consts::PI
}

/// The 3D kernel: normalised in space, the same shape as the 2D one (W₃/W₂ is the constant
/// σ₃/σ₂, and so is dW₃/dW₂), and its gradient is dW/dr along x_ab.
fn check_kernel_3d<K: Kernel>(name: &str) {
    for h in [0.013, 1.0, 7.5] {
        let (k3, k2) = (K::new_in(h, Dim::Three), K::new_in(h, Dim::Two));
        let integral = radial_integral_3d(&k3);
        // Midpoint rule, error O(dr²) ≈ 1e-10 relative, as in 2D.
        assert!(
            (integral - 1.0).abs() < 1e-8,
            "{name}: ∫W dV = {integral} for h = {h}"
        );
        let ratio = k3.w(0.0) / k2.w(0.0);
        for i in 1..300 {
            let r = k3.radius() * i as f64 / 300.0;
            // Same polynomial, different σ: the ratio holds to round-off (a few ulps).
            assert!((k3.w(r) - ratio * k2.w(r)).abs() <= 1e-14 * k3.w(0.0));
            assert!((k3.dw(r) - ratio * k2.dw(r)).abs() <= 1e-14 * k3.w(0.0) / h);
        }
        assert_eq!(k3.w(k3.radius()), 0.0);
        let (dx, dy, dz) = (0.3 * h, -0.2 * h, 0.5 * h);
        let r = (dx * dx + dy * dy + dz * dz).sqrt();
        let g = k3.grad3(dx, dy, dz);
        for (gi, xi) in g.iter().zip([dx, dy, dz]) {
            assert!((gi - k3.dw(r) * xi / r).abs() <= 1e-14 * k3.w(0.0) / h);
        }
    }
}

#[test]
fn cubic_spline_is_normalised_in_3d() {
    check_kernel_3d::<CubicSpline>("cubic spline");
    // σ₃ = 1/(πh³): W(0) = σ.
    let h = 0.2;
    let w0 = CubicSpline::new_in(h, Dim::Three).w(0.0);
    assert!((w0 - 1.0 / (std::f64::consts::PI * h * h * h)).abs() < 1e-12 * w0);
}

#[test]
fn wendland_c2_is_normalised_in_3d() {
    check_kernel_3d::<WendlandC2>("wendland c2");
}

#[test]
fn quintic_is_normalised_in_3d_by_one_over_120_pi() {
    check_kernel_3d::<QuinticSpline>("quintic");
    // The often-quoted 3/(359πh³) instead of σ = W(0)/66 (the bracket sum at q = 0 is
    // 3⁵ − 6·2⁵ + 15 = 66) scales the unit integral by 1.0028: not a normalisation.
    let k = QuinticSpline::new_in(1.0, Dim::Three);
    let quoted = 3.0 / (359.0 * std::f64::consts::PI);
    let integral_quoted = radial_integral_3d(&k) * quoted / (k.w(0.0) / 66.0);
    assert!((integral_quoted - 1.0).abs() > 2e-3, "{integral_quoted}");
}

/// Σ_b V_b W_ab and Σ_b V_b x_ba ⊗ ∇_a W_ab at an off-lattice point of a cubic lattice of
/// spacing dx. The continuous integral of the second is I: with y = x_b − x_a,
/// ∇_a W_ab = −∇_y W(y), and −∫ y ⊗ ∇_y W dV = I·∫W dV by parts (the gradient's consistency).
fn lattice_sums_3d<K: Kernel>(h_over_dx: f64) -> (f64, [[f64; 3]; 3]) {
    let dx = 0.1;
    let k = K::new_in(h_over_dx * dx, Dim::Three);
    let m = (K::SUPPORT * h_over_dx).ceil() as i32 + 1;
    let (mut s, mut c) = (0.0, [[0.0; 3]; 3]);
    let v = dx * dx * dx;
    for i in -m..=m {
        for j in -m..=m {
            for l in -m..=m {
                // x_b − x_a for a at (0.013, −0.007, 0.021)·… off the lattice.
                let xb = [
                    i as f64 * dx - 0.013,
                    j as f64 * dx + 0.007,
                    l as f64 * dx - 0.021,
                ];
                let r = (xb[0] * xb[0] + xb[1] * xb[1] + xb[2] * xb[2]).sqrt();
                s += v * k.w(r);
                // ∇_a W_ab with x_ab = −xb.
                let g = k.grad3(-xb[0], -xb[1], -xb[2]);
                for (p, row) in c.iter_mut().enumerate() {
                    for (q, cell) in row.iter_mut().enumerate() {
                        *cell += v * xb[p] * g[q];
                    }
                }
            }
        }
    }
    (s, c)
}

#[test]
fn kernels_sum_to_one_on_a_cubic_lattice() {
    // The h/dx each kernel is used with, as in 2D. A lattice sum of a smooth, compactly
    // supported W approximates its integral to within the kernel's discretisation error; 1 %
    // is the 2D test's bound (a 2D σ in place of the 3D one is off by a factor h⁻¹, far more).
    for (name, (s, c)) in [
        ("cubic", lattice_sums_3d::<CubicSpline>(1.3)),
        ("wendland", lattice_sums_3d::<WendlandC2>(2.0)),
        ("quintic", lattice_sums_3d::<QuinticSpline>(1.0)),
    ] {
        assert!((s - 1.0).abs() < 0.01, "{name}: Σ V W = {s}");
        for (p, row) in c.iter().enumerate() {
            for (q, &cell) in row.iter().enumerate() {
                let want = if p == q { 1.0 } else { 0.0 };
                assert!(
                    (cell - want).abs() < 0.01,
                    "{name}: Σ V x ⊗ ∇W [{p}][{q}] = {cell}"
                );
            }
        }
    }
}
