//! Martin, J. C. & Moyce, W. J. (1952), "Part IV. An experimental study of the collapse of liquid
//! columns on a rigid horizontal plane", Phil. Trans. R. Soc. Lond. A 244(882):312–324, Fig. 3:
//! surge-front position Z = x/a against T = t·√(2g/a) for the column of width a and height
//! 2a (n² = 2), x measured from the wall the column stands against. The points are those
//! digitised from Fig. 3 in PySPH's `pysph/examples/db_exp_data.py` (a = 2.25 in and
//! a = 1.125 in), restricted to T ≤ 3 (the scoring window).
//!
//! Score: the maximum over these points of |Z_sph(T) − Z_MM(T)| / Z_MM(T), with Z_sph the
//! leading fluid particle's x/a, tracked at every snapshot and interpolated linearly in T.

/// (T, Z), n² = 2, a = 2.25 in (57.15 mm), Fig. 3, T ≤ 3.
pub const A_2_25_IN: [(f64, f64); 4] = [
    (0.832, 1.217),
    (1.219, 1.474),
    (1.997, 2.292),
    (2.547, 2.995),
];

/// (T, Z), n² = 2, a = 1.125 in (28.6 mm), Fig. 3, T ≤ 3.
pub const A_1_125_IN: [(f64, f64); 5] = [
    (0.849, 1.245),
    (1.212, 1.443),
    (1.602, 1.884),
    (2.283, 2.689),
    (2.950, 3.728),
];

/// Every reference point used in the score, both column sizes.
pub fn points() -> impl Iterator<Item = (f64, f64)> {
    A_2_25_IN.iter().chain(A_1_125_IN.iter()).copied()
}

/// Linear interpolation of a (T, Z) series sorted by T; `None` outside its range.
pub fn interpolate(series: &[(f64, f64)], t: f64) -> Option<f64> {
    let k = series.windows(2).position(|w| w[0].0 <= t && t <= w[1].0)?;
    let ((t0, z0), (t1, z1)) = (series[k], series[k + 1]);
    Some(if t1 > t0 {
        z0 + (z1 - z0) * (t - t0) / (t1 - t0)
    } else {
        z0
    })
}

/// Max relative front error of the simulated series `(T, Z)` against the points with T inside
/// the simulated range; `None` if no point is covered.
pub fn max_relative_error(series: &[(f64, f64)]) -> Option<f64> {
    let mut worst: Option<f64> = None;
    for (t, z) in points() {
        if let Some(zs) = interpolate(series, t) {
            let e = (zs / z - 1.0).abs();
            worst = Some(worst.map_or(e, |w: f64| w.max(e)));
        }
    }
    worst
}
