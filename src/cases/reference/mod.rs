//! Reference solutions runs are scored against: exact series and published data.

pub mod albensoeder2005;
pub mod beltrami;
pub mod cavity;
pub mod couette;
pub mod duct;
pub mod ghia1982;
pub mod heat_cube;
pub mod heat_plate;
pub mod martin_moyce;
pub mod poiseuille;
pub mod taylor_green;

use crate::sph::kernel::{CubicSpline, Kernel};
use crate::sph::snapshot::{ParticleKind, Snapshot};

/// One profile row for `profiles.csv`: (profile name, coordinate along it, SPH value, reference).
pub type ProfileRow = (String, f64, f64, f64);

/// Shepard-normalised cubic-spline interpolation of field `name` over the fluid particles of
/// `snap` at (px, py), with smoothing length h (the team's measurement convention: h = 1.3·dx):
/// f(p) = Σ_f f_f W(p − x_f) / Σ_f W(p − x_f). `None` if no fluid particle is within 2h or the
/// field is missing. A 3D snapshot is sampled in its z = 0 plane; see [`shepard_at`].
pub fn shepard(snap: &Snapshot, name: &str, h: f64, px: f64, py: f64) -> Option<f64> {
    shepard_at(snap, name, h, [px, py, 0.0])
}

/// [`shepard`] at the point p = (x, y, z), m; z is ignored for a 2D snapshot. The kernel's
/// dimensional normalisation cancels in the ratio, so the 2D cubic spline serves 3D too.
pub fn shepard_at(snap: &Snapshot, name: &str, h: f64, p: [f64; 3]) -> Option<f64> {
    let k = CubicSpline::new(h);
    let vals = &snap.field(name)?.values;
    let three = snap.is_3d();
    let (mut s, mut w) = (0.0, 0.0);
    for (i, v) in vals.iter().enumerate() {
        if snap.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let (dx, dy) = (snap.x[i] - p[0], snap.y[i] - p[1]);
        let r = if three {
            let dz = snap.z[i] - p[2];
            (dx * dx + dy * dy + dz * dz).sqrt()
        } else {
            dx.hypot(dy)
        };
        let wi = k.w(r);
        s += v * wi;
        w += wi;
    }
    (w > 0.0).then(|| s / w)
}
