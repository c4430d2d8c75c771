//! Geometry builders: case → particle arrays for the numerics.

use super::heat::{HeatEdge, HeatSpec, Laplacian, WallTreatment};
use super::model::{Case, Domain, Edge};
use crate::sph::boundary::antisymmetric_ghosts::{
    mirror_ghosts, mirror_ghosts_3d, WallValue, Walls, Walls3,
};
use crate::sph::heat::{ConductionForm, FixedParticle, HeatSetup};
use crate::sph::kernel::KernelKind;

/// Cell-centred lattice filling `[min, max]` at spacing `dx`: `((i + ½)dx, (j + ½)dx)`, row by
/// row from the bottom (y outer, x inner).
pub fn lattice(min: [f64; 2], max: [f64; 2], dx: f64) -> (Vec<f64>, Vec<f64>) {
    let nx = ((max[0] - min[0]) / dx).round().max(0.0) as usize;
    let ny = ((max[1] - min[1]) / dx).round().max(0.0) as usize;
    let mut x = Vec::with_capacity(nx * ny);
    let mut y = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            x.push(min[0] + (i as f64 + 0.5) * dx);
            y.push(min[1] + (j as f64 + 0.5) * dx);
        }
    }
    (x, y)
}

/// Particles at the centres of cubic cells of side `dx` filling the box [min, max] (m), x
/// fastest, then y, then z.
pub fn lattice_3d(min: [f64; 3], max: [f64; 3], dx: f64) -> [Vec<f64>; 3] {
    let n: [usize; 3] = std::array::from_fn(|k| ((max[k] - min[k]) / dx).round().max(0.0) as usize);
    let mut p: [Vec<f64>; 3] = Default::default();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                p[0].push(min[0] + (i as f64 + 0.5) * dx);
                p[1].push(min[1] + (j as f64 + 0.5) * dx);
                p[2].push(min[2] + (k as f64 + 0.5) * dx);
            }
        }
    }
    p
}

/// The heat cube (`cases::reference::heat_cube`): `n`³ particles in the cube of side `side` (m),
/// one material (ρ kg/m³, c J/(kg·K), k W/(m·K)), the face z = 0 at `t_hot` and the other five
/// at `t_cold` (°C) through antisymmetric mirror ghosts, initially at `t_cold`; Cleary–Monaghan
/// conduction with `kernel` at h = `h_over_dx`·dx. (The 3D case file that will lay this out
/// from JSON is issue #14's next step.)
#[allow(clippy::too_many_arguments)]
pub fn heat_cube_setup(
    n: usize,
    side: f64,
    kernel: KernelKind,
    h_over_dx: f64,
    material: [f64; 3],
    t_hot: f64,
    t_cold: f64,
) -> HeatSetup {
    let dx = side / n as f64;
    let h = h_over_dx * dx;
    let [x, y, z] = lattice_3d([0.0; 3], [side; 3], dx);
    let cold = Some(WallValue::Dirichlet(t_cold));
    let walls = Walls3 {
        min: [0.0; 3],
        max: [side; 3],
        faces: [
            [cold, cold],
            [cold, cold],
            [Some(WallValue::Dirichlet(t_hot)), cold],
        ],
    };
    let ghosts = mirror_ghosts_3d([&x, &y, &z], &walls, kernel.support() * h);
    let count = x.len();
    let [density, specific_heat, conductivity] = material;
    HeatSetup {
        volume: vec![dx * dx * dx; count],
        density: vec![density; count],
        specific_heat: vec![specific_heat; count],
        conductivity: vec![conductivity; count],
        temperature: vec![t_cold; count],
        x,
        y,
        z,
        ghosts,
        fixed: Vec::new(),
        kernel,
        h,
        form: ConductionForm::ClearyMonaghan,
        length_scale: side,
        temperature_scale: (t_hot - t_cold).abs().max(f64::MIN_POSITIVE),
    }
}

/// The particle spacing of a (valid) case, m.
pub fn spacing(case: &Case) -> f64 {
    case.resolution.spacing(case.domain.width())
}

/// Smoothing length h = (h/dx)·dx, m.
pub fn smoothing_length(case: &Case, dx: f64) -> f64 {
    case.kernel.h_over_dx * dx
}

/// Lays out a heat case: inner particles, ghosts or fixed wall particles, materials.
pub fn heat_setup(case: &Case, spec: &HeatSpec) -> HeatSetup {
    let d = case.domain;
    let (x, y, dx, fixed) = match spec.walls {
        WallTreatment::AntisymmetricGhosts => {
            let dx = spacing(case);
            let (x, y) = lattice(d.min, d.max, dx);
            (x, y, dx, Vec::new())
        }
        WallTreatment::Seed => seed_lattice(&d, case.resolution.nx.unwrap_or(20), spec),
    };
    let h = smoothing_length(case, dx);
    let n = x.len();
    let conductivity: Vec<f64> = (0..n)
        .map(|i| {
            spec.regions
                .iter()
                .rev()
                .find(|r| {
                    x[i] >= r.min[0] && x[i] <= r.max[0] && y[i] >= r.min[1] && y[i] <= r.max[1]
                })
                .map_or(spec.material.conductivity, |r| r.conductivity)
        })
        .collect();
    let ghosts = match spec.walls {
        WallTreatment::AntisymmetricGhosts => {
            let value = |e: Edge| match spec.edges.get(e) {
                HeatEdge::Temperature(value) => Some(WallValue::Dirichlet(*value)),
                HeatEdge::Insulated => Some(WallValue::Neumann),
            };
            let walls = Walls {
                min: d.min,
                max: d.max,
                bottom: value(Edge::Bottom),
                top: value(Edge::Top),
                left: value(Edge::Left),
                right: value(Edge::Right),
            };
            mirror_ghosts(&x, &y, &walls, case.kernel.kind.support() * h)
        }
        WallTreatment::Seed => Vec::new(),
    };
    let temps: Vec<f64> = Edge::ALL
        .iter()
        .filter_map(|e| match spec.edges.get(*e) {
            HeatEdge::Temperature(value) => Some(*value),
            HeatEdge::Insulated => None,
        })
        .chain(std::iter::once(spec.initial_temperature))
        .collect();
    let t_max = temps.iter().copied().fold(f64::MIN, f64::max);
    let t_min = temps.iter().copied().fold(f64::MAX, f64::min);
    let temperature_scale = if t_max > t_min { t_max - t_min } else { 1.0 };
    HeatSetup {
        volume: vec![dx * dx; n],
        density: vec![spec.material.density; n],
        specific_heat: vec![spec.material.specific_heat; n],
        conductivity,
        temperature: vec![spec.initial_temperature; n],
        x,
        y,
        z: Vec::new(),
        ghosts,
        fixed,
        kernel: case.kernel.kind,
        h,
        form: match spec.laplacian {
            Laplacian::Brookshaw => ConductionForm::Brookshaw,
            Laplacian::ClearyMonaghan => ConductionForm::ClearyMonaghan,
        },
        length_scale: d.length_scale(),
        temperature_scale,
    }
}

/// The seed report's layout: an (n+2)×(m+2) lattice of spacing L/(n+1) that includes the walls;
/// the n×m interior points are inner particles and the wall points (corners excluded) are fixed
/// at their edge's temperature — for n = m = 20, exactly 400 inner + 80 boundary particles.
fn seed_lattice(
    d: &Domain,
    n: u32,
    spec: &HeatSpec,
) -> (Vec<f64>, Vec<f64>, f64, Vec<FixedParticle>) {
    let n = n as usize;
    let dx = d.width() / (n as f64 + 1.0);
    let m = ((d.height() / dx).round() as usize)
        .saturating_sub(1)
        .max(1);
    let (mut x, mut y) = (Vec::with_capacity(n * m), Vec::with_capacity(n * m));
    for j in 1..=m {
        for i in 1..=n {
            x.push(d.min[0] + i as f64 * dx);
            y.push(d.min[1] + j as f64 * dx);
        }
    }
    let temp = |e: Edge| match spec.edges.get(e) {
        HeatEdge::Temperature(value) => *value,
        // Rejected by validation for the seed treatment; the initial value is a safe fallback.
        HeatEdge::Insulated => spec.initial_temperature,
    };
    let k = spec.material.conductivity;
    let mut fixed = Vec::with_capacity(2 * (n + m));
    let mut push = |x: f64, y: f64, t: f64| {
        fixed.push(FixedParticle {
            x,
            y,
            volume: dx * dx,
            temperature: t,
            conductivity: k,
        })
    };
    for i in 1..=n {
        push(d.min[0] + i as f64 * dx, d.min[1], temp(Edge::Bottom));
    }
    for i in 1..=n {
        push(d.min[0] + i as f64 * dx, d.max[1], temp(Edge::Top));
    }
    for j in 1..=m {
        push(d.min[0], d.min[1] + j as f64 * dx, temp(Edge::Left));
    }
    for j in 1..=m {
        push(d.max[0], d.min[1] + j as f64 * dx, temp(Edge::Right));
    }
    (x, y, dx, fixed)
}
