//! Geometry builders: case → particle arrays for the numerics.

use super::heat::{HeatEdge, HeatSpec, Laplacian, WallTreatment};
use super::model::{Case, Domain, Edge};
use crate::sph::boundary::antisymmetric_ghosts::{
    mirror_ghosts, mirror_ghosts_3d, WallValue, Walls, Walls3,
};
use crate::sph::heat::{ConductionForm, FixedParticle, HeatSetup};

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

/// The particle spacing of a (valid) case, m.
pub fn spacing(case: &Case) -> f64 {
    case.resolution.spacing(case.domain.width())
}

/// Smoothing length h = (h/dx)·dx, m.
pub fn smoothing_length(case: &Case, dx: f64) -> f64 {
    case.kernel.h_over_dx * dx
}

/// Lays out a heat case: inner particles, ghosts or fixed wall particles, materials. A 3D case
/// (three-coordinate domain) fills the box with [`lattice_3d`] and mirrors it across its six
/// faces ([`mirror_ghosts_3d`]: face, edge and corner images).
pub fn heat_setup(case: &Case, spec: &HeatSpec) -> HeatSetup {
    let d = case.domain;
    let wall = |e: &HeatEdge| match e {
        HeatEdge::Temperature(value) => WallValue::Dirichlet(*value),
        HeatEdge::Insulated => WallValue::Neumann,
    };
    let (x, y, z, dx, fixed) = if d.dim() == 3 {
        let dx = spacing(case);
        let [x, y, z] = lattice_3d(d.min.to_xyz(), d.max.to_xyz(), dx);
        (x, y, z, dx, Vec::new())
    } else {
        match spec.walls {
            WallTreatment::AntisymmetricGhosts => {
                let dx = spacing(case);
                let (x, y) = lattice(d.min.to_xy(), d.max.to_xy(), dx);
                (x, y, Vec::new(), dx, Vec::new())
            }
            WallTreatment::Seed => {
                let (x, y, dx, fixed) = seed_lattice(&d, case.resolution.nx.unwrap_or(20), spec);
                (x, y, Vec::new(), dx, fixed)
            }
        }
    };
    let h = smoothing_length(case, dx);
    let depth = case.kernel.kind.support() * h;
    let n = x.len();
    let conductivity: Vec<f64> = (0..n)
        .map(|i| {
            let p = [x[i], y[i], z.get(i).copied().unwrap_or(0.0)];
            spec.regions
                .iter()
                .rev()
                .find(|r| r.contains(&p[..d.dim()]))
                .map_or(spec.material.conductivity, |r| r.conductivity)
        })
        .collect();
    let ghosts = if d.dim() == 3 {
        let walls = Walls3 {
            min: d.min.to_xyz(),
            max: d.max.to_xyz(),
            faces: std::array::from_fn(|axis| {
                [false, true].map(|high| spec.edges.face(axis, high).map(wall))
            }),
        };
        mirror_ghosts_3d([&x, &y, &z], &walls, depth)
    } else {
        match spec.walls {
            WallTreatment::AntisymmetricGhosts => {
                let value = |e: Edge| Some(wall(spec.edges.get(e)));
                let walls = Walls {
                    min: d.min.to_xy(),
                    max: d.max.to_xy(),
                    bottom: value(Edge::Bottom),
                    top: value(Edge::Top),
                    left: value(Edge::Left),
                    right: value(Edge::Right),
                };
                mirror_ghosts(&x, &y, &walls, depth)
            }
            WallTreatment::Seed => Vec::new(),
        }
    };
    let temps: Vec<f64> = (0..d.dim())
        .flat_map(|axis| [false, true].map(|high| spec.edges.face(axis, high)))
        .filter_map(|e| match e {
            Some(HeatEdge::Temperature(value)) => Some(*value),
            _ => None,
        })
        .chain(std::iter::once(spec.initial_temperature))
        .collect();
    let t_max = temps.iter().copied().fold(f64::MIN, f64::max);
    let t_min = temps.iter().copied().fold(f64::MAX, f64::min);
    let temperature_scale = if t_max > t_min { t_max - t_min } else { 1.0 };
    HeatSetup {
        volume: vec![dx.powi(d.dim() as i32); n],
        density: vec![spec.material.density; n],
        specific_heat: vec![spec.material.specific_heat; n],
        conductivity,
        temperature: vec![spec.initial_temperature; n],
        x,
        y,
        z,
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
