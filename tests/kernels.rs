//! Properties every smoothing kernel must have (Monaghan 2005 §2; Dehnen & Aly 2012).

use tait::sph::kernel::{CubicSpline, Kernel, QuinticSpline, WendlandC2};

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
