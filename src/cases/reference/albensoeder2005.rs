//! Albensoeder, S. & Kuhlmann, H. C. (2005), "Accurate three-dimensional lid-driven cavity flow",
//! J. Comput. Phys. 206(2):536–558, doi:10.1016/j.jcp.2004.12.024, Tables 5 and 6: the cubic
//! cavity with rigid end walls at Re = UL/ν = 1000, steady, centre-line velocities (copied from
//! `shared/reference/albensoeder2005_cube_re1000.csv`, already transformed to this project's
//! frame: cube [0, 1]³, lid y = 1 moving in +x, z spanwise; the paper's lid is X = −½ moving in
//! +Y, so x = Y + ½, y = ½ − X, u = V, v = −U).
//!
//! The 15 interior points of each profile (the end points are the walls' no-slip values); the
//! coordinates are Ghia's, so the 2D and 3D cavities are sampled at the same places.

/// (y, u/U) on the line x = ½, z = ½ (Table 5 in this frame), interior points.
pub const U_VS_Y_RE1000: [(f64, f64); 15] = [
    (0.9766, 0.58964),
    (0.9688, 0.48443),
    (0.9609, 0.39821),
    (0.9531, 0.33171),
    (0.8516, 0.12183),
    (0.7344, 0.07334),
    (0.6172, 0.03905),
    (0.5000, 0.00802),
    (0.4531, -0.00612),
    (0.2813, -0.10999),
    (0.1719, -0.25160),
    (0.1016, -0.27293),
    (0.0703, -0.23696),
    (0.0625, -0.22283),
    (0.0547, -0.20623),
];

/// (x, v/U) on the line y = ½, z = ½ (Table 6 in this frame), interior points.
pub const V_VS_X_RE1000: [(f64, f64); 15] = [
    (0.9688, -0.18864),
    (0.9609, -0.24095),
    (0.9531, -0.29032),
    (0.9453, -0.33511),
    (0.9063, -0.43423),
    (0.8594, -0.31117),
    (0.8047, -0.15223),
    (0.5000, 0.03674),
    (0.2344, 0.16987),
    (0.2266, 0.17580),
    (0.1563, 0.22924),
    (0.0938, 0.24407),
    (0.0781, 0.23503),
    (0.0703, 0.22746),
    (0.0625, 0.21738),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cases::reference::ghia1982;

    /// The 3D tables sit at Ghia's coordinates (what lets the 2D and 3D scores be read side by
    /// side), and the two profiles cross zero once inside the primary vortex, as a lid-driven
    /// flow must (u < 0 near the bottom, v > 0 near the upstream wall x = 0).
    #[test]
    fn the_tables_share_ghias_points_and_the_vortex_signs() {
        let coords = |t: &[(f64, f64)]| t.iter().map(|r| r.0).collect::<Vec<_>>();
        assert_eq!(coords(&U_VS_Y_RE1000), coords(&ghia1982::U_VS_Y_RE1000));
        assert_eq!(coords(&V_VS_X_RE1000), coords(&ghia1982::V_VS_X_RE1000));
        let sign_changes =
            |t: &[(f64, f64)]| t.windows(2).filter(|w| w[0].1 * w[1].1 < 0.0).count();
        assert_eq!(sign_changes(&U_VS_Y_RE1000), 1);
        assert_eq!(sign_changes(&V_VS_X_RE1000), 1);
        assert!(U_VS_Y_RE1000[0].1 > 0.0 && U_VS_Y_RE1000[14].1 < 0.0);
        assert!(V_VS_X_RE1000[0].1 < 0.0 && V_VS_X_RE1000[14].1 > 0.0);
    }
}
