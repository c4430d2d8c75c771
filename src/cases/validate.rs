//! Validation of parsed cases. Every problem is reported with the JSON path of the field and the
//! reason (`physics.heat.material.conductivity: must be > 0, got -1`), all at once, before anything
//! runs.

use super::fluid::{
    DensityForm, FluidEdge, FluidInitial, FluidIntegrator, FluidReference, FluidSpec, FluidWalls,
};
use super::heat::{HeatEdge, HeatSpec, WallTreatment};
use super::model::{Case, Physics, Point, StopRule};
use serde::Serialize;

/// One invalid field.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FieldError {
    /// JSON path, dot-separated with `[i]` for array items.
    pub path: String,
    /// What is wrong, with the offending value.
    pub message: String,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

/// Collects field errors while walking a case.
#[derive(Debug, Default)]
pub struct Checker {
    pub errors: Vec<FieldError>,
}

impl Checker {
    pub fn fail(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.errors.push(FieldError {
            path: path.into(),
            message: message.into(),
        });
    }

    /// `v` must be finite and > 0.
    pub fn positive(&mut self, path: &str, v: f64) {
        if !v.is_finite() || v <= 0.0 {
            self.fail(path, format!("must be > 0, got {v}"));
        }
    }

    /// `v` must be finite and ≥ 0.
    pub fn non_negative(&mut self, path: &str, v: f64) {
        if !v.is_finite() || v < 0.0 {
            self.fail(path, format!("must be ≥ 0, got {v}"));
        }
    }

    /// `v` must be finite.
    pub fn finite(&mut self, path: &str, v: f64) {
        if !v.is_finite() {
            self.fail(path, format!("must be a finite number, got {v}"));
        }
    }

    /// A box `path` given by its corners: both with `dim` coordinates (the domain's), and
    /// min < max along every axis, both finite.
    pub fn corners(&mut self, path: &str, min: &Point, max: &Point, dim: usize) {
        for (field, p) in [("min", min), ("max", max)] {
            if p.dim() != dim {
                self.fail(
                    format!("{path}.{field}"),
                    format!("must have {dim} coordinates as the domain, got {}", p.dim()),
                );
            }
        }
        for ax in 0..dim.min(min.dim()).min(max.dim()) {
            if !(min[ax].is_finite() && max[ax].is_finite() && max[ax] > min[ax]) {
                self.fail(
                    format!("{path}.max[{ax}]"),
                    format!("must exceed min[{ax}] = {}, got {}", min[ax], max[ax]),
                );
            }
        }
    }

    /// `lo ≤ v ≤ hi`.
    pub fn within(&mut self, path: &str, v: f64, lo: f64, hi: f64) {
        if !(v.is_finite() && v >= lo && v <= hi) {
            self.fail(path, format!("must be within [{lo}, {hi}], got {v}"));
        }
    }
}

/// Largest particle count a single case may ask for (the service may set a lower limit).
pub const MAX_PARTICLES: u64 = 20_000_000;

/// Largest `run.dt_factor` of a fluid case (CFL coefficient 0.25·10 = 2.5, past any stable
/// explicit step).
pub const MAX_FLUID_DT_FACTOR: f64 = 10.0;

/// Checks everything that does not need the particles laid out.
pub fn validate(case: &Case) -> Vec<FieldError> {
    let mut c = Checker::default();
    if case.name.is_empty()
        || case.name.len() > 64
        || !case
            .name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
    {
        c.fail(
            "name",
            format!(
                "must be 1–64 letters, digits, '_' or '-', got {:?}",
                case.name
            ),
        );
    }
    let d = &case.domain;
    for (field, p) in [("min", &d.min), ("max", &d.max)] {
        for (k, v) in p.iter().enumerate() {
            c.finite(&format!("domain.{field}[{k}]"), *v);
        }
    }
    if d.max.dim() != d.min.dim() {
        c.fail(
            "domain.max",
            format!(
                "must have as many coordinates as domain.min ({}), got {}",
                d.min.dim(),
                d.max.dim()
            ),
        );
    }
    // Per axis: (name, extent), for the axes both corners give.
    let axes: Vec<(&str, f64)> = ["width", "height", "depth"]
        .into_iter()
        .zip(0..d.min.dim().min(d.max.dim()))
        .map(|(name, k)| (name, d.max[k] - d.min[k]))
        .collect();
    for (k, (_, len)) in axes.iter().enumerate() {
        if len.is_nan() || *len <= 0.0 {
            c.fail(
                format!("domain.max[{k}]"),
                format!(
                    "must exceed domain.min[{k}] = {}, got {}",
                    d.min[k], d.max[k]
                ),
            );
        }
    }
    let w = d.width();
    match (case.resolution.nx, case.resolution.dx) {
        (Some(_), Some(_)) => c.fail("resolution", "give exactly one of nx or dx, got both"),
        (None, None) => c.fail("resolution", "give exactly one of nx or dx, got neither"),
        (Some(n), None) => {
            if n < 2 {
                c.fail("resolution.nx", format!("must be ≥ 2, got {n}"));
            }
        }
        (None, Some(dx)) => {
            c.positive("resolution.dx", dx);
        }
    }
    let dx = case.resolution.spacing(w);
    if dx.is_finite() && dx > 0.0 && axes.iter().all(|(_, len)| *len > 0.0) {
        let mut count = 1.0;
        for (name, len) in &axes {
            let n = len / dx;
            if (n - n.round()).abs() > 1e-6 * n.max(1.0) {
                c.fail(
                    "resolution",
                    format!("spacing {dx} m must divide the domain {name} {len} m into whole particles, got {n:.6}"),
                );
            }
            count *= n.round();
        }
        if count > MAX_PARTICLES as f64 {
            c.fail(
                "resolution",
                format!("asks for {count:.0} particles, more than the limit {MAX_PARTICLES}"),
            );
        }
    }
    c.within("kernel.h_over_dx", case.kernel.h_over_dx, 0.5, 4.0);

    let run = &case.run;
    match run.stop {
        StopRule::Time => match run.t_end {
            None => c.fail("run.t_end", "is required when run.stop = \"time\""),
            Some(t) => c.positive("run.t_end", t),
        },
        StopRule::Steady => {
            if let Some(t) = run.t_end {
                c.positive("run.t_end", t);
            }
            c.positive("run.steady_tolerance", run.steady_tolerance);
        }
    }
    if run.max_steps == 0 {
        c.fail("run.max_steps", "must be ≥ 1, got 0");
    }
    if let Some(f) = run.dt_factor {
        // Heat's limit 2/‖A‖ is exact (beyond it explicit Euler is unstable by construction);
        // the fluid coefficients are conservative rules of thumb, so a stress test may exceed
        // them (the CFL sweep of `tait stress`).
        let hi = match case.physics {
            Physics::Heat(_) => 1.0,
            Physics::Fluid(_) => MAX_FLUID_DT_FACTOR,
        };
        if f.is_nan() || f <= 0.0 || f > hi {
            c.fail(
                "run.dt_factor",
                format!("must be within (0, {hi}], got {f}"),
            );
        }
    }
    if let Some(s) = run.neighbour_skin {
        if matches!(case.physics, Physics::Heat(_)) {
            c.fail("run.neighbour_skin", "applies to fluid cases only");
        } else if !(0.0..=2.0).contains(&s) {
            c.fail(
                "run.neighbour_skin",
                format!("must be within [0, 2], got {s}"),
            );
        }
    }
    if let Some(s) = case.output.snapshot_interval {
        c.positive("output.snapshot_interval", s);
    }
    if let Some(iv) = case.output.checkpoint_interval {
        if !(iv.is_finite() && iv > 0.0) {
            c.fail(
                "output.checkpoint_interval",
                format!("must be a positive number of seconds or null, got {iv}"),
            );
        }
    }
    if case.output.residual_every == 0 {
        c.fail("output.residual_every", "must be ≥ 1, got 0");
    }

    match &case.physics {
        Physics::Heat(h) => validate_heat(h, case, &mut c),
        Physics::Fluid(f) => validate_fluid(f, case, &mut c),
    }
    c.errors
}

fn validate_heat(h: &HeatSpec, case: &Case, c: &mut Checker) {
    let m = &h.material;
    c.positive("physics.heat.material.density", m.density);
    c.positive("physics.heat.material.specific_heat", m.specific_heat);
    c.positive("physics.heat.material.conductivity", m.conductivity);
    c.finite("physics.heat.initial_temperature", h.initial_temperature);
    let dim = case.domain.dim();
    for (i, r) in h.regions.iter().enumerate() {
        c.positive(
            &format!("physics.heat.regions[{i}].conductivity"),
            r.conductivity,
        );
        c.corners(&format!("physics.heat.regions[{i}]"), &r.min, &r.max, dim);
    }
    for axis in 0..3 {
        for high in [false, true] {
            let name = super::model::face_name(axis, high);
            let Some(edge) = h.edges.face(axis, high) else {
                if axis < dim {
                    c.fail(
                        "physics.heat.edges",
                        format!(
                            "a 3D domain needs the face {name} (z = {})",
                            if high { "max" } else { "min" }
                        ),
                    );
                }
                continue;
            };
            if axis >= dim {
                c.fail(
                    format!("physics.heat.edges.{name}"),
                    "is a face of a 3D domain; this case is 2D (domain.min has 2 coordinates)",
                );
                continue;
            }
            match edge {
                HeatEdge::Temperature(value) => {
                    c.finite(&format!("physics.heat.edges.{name}.temperature"), *value)
                }
                HeatEdge::Insulated => {
                    if h.walls == WallTreatment::Seed {
                        c.fail(
                            format!("physics.heat.edges.{name}"),
                            "the seed wall treatment supports only fixed temperatures",
                        );
                    }
                }
            }
        }
    }
    if h.walls == WallTreatment::Seed && dim == 3 {
        c.fail(
            "physics.heat.walls",
            "the seed wall treatment is the 2D report's set-up: 3D cases take antisymmetric_ghosts",
        );
    }
    if h.walls == WallTreatment::Seed && case.resolution.dx.is_some() {
        c.fail(
            "resolution",
            "the seed wall treatment lays n inner particles at spacing L/(n+1): give nx, not dx",
        );
    }
}

fn validate_fluid(f: &FluidSpec, case: &Case, c: &mut Checker) {
    let dim = case.domain.dim();
    let d = &case.domain;
    for axis in 0..3 {
        for high in [false, true] {
            let name = super::model::face_name(axis, high);
            match (f.edges.face(axis, high), axis < dim) {
                (None, true) => c.fail(
                    "physics.fluid.edges",
                    format!(
                        "a 3D domain needs the face {name} (z = {})",
                        if high { "max" } else { "min" }
                    ),
                ),
                (Some(_), false) => c.fail(
                    format!("physics.fluid.edges.{name}"),
                    "is a face of a 3D domain; this case is 2D (domain.min has 2 coordinates)",
                ),
                (Some(FluidEdge::MovingWall(v)), true) => {
                    let path = format!("physics.fluid.edges.{name}.moving_wall");
                    if v.dim() != dim {
                        c.fail(
                            &path,
                            format!("must have {dim} components as the domain, got {}", v.dim()),
                        );
                    } else if v[axis] != 0.0 {
                        c.fail(
                            &path,
                            format!(
                                "a wall moves along itself: component {axis} (normal to the face) must be 0, got {}",
                                v[axis]
                            ),
                        );
                    }
                    for (k, x) in v.iter().enumerate() {
                        c.finite(&format!("{path}[{k}]"), *x);
                    }
                }
                _ => {}
            }
        }
    }
    if dim == 3 && f.walls == FluidWalls::Seed {
        c.fail(
            "physics.fluid.walls",
            "the seed walls are the 2D report's set-up: 3D cases take adami2012",
        );
    }
    if let Some(g) = &f.gravity {
        if g.dim() != dim {
            c.fail(
                "physics.fluid.gravity",
                format!("must have {dim} components as the domain, got {}", g.dim()),
            );
        }
    }
    let needs_vertical = f.initial == FluidInitial::Hydrostatic
        || matches!(
            f.reference,
            FluidReference::Hydrostatic | FluidReference::MartinMoyce
        );
    if needs_vertical && f.vertical().is_none() {
        c.fail(
            "physics.fluid.gravity",
            "a hydrostatic start, the hydrostatic score and the dam-break score need gravity along one axis, towards its low end (e.g. [0, -9.81])",
        );
    }
    if f.initial == FluidInitial::Beltrami || f.reference == FluidReference::Beltrami {
        let cube = dim == 3
            && (1..3).all(|a| ((d.max[a] - d.min[a]) - d.width()).abs() <= 1e-9 * d.width());
        let periodic = (0..dim).all(|a| {
            f.edges.face(a, false) == Some(&FluidEdge::Periodic)
                && f.edges.face(a, true) == Some(&FluidEdge::Periodic)
        });
        if !(cube && periodic) {
            c.fail(
                "physics.fluid.initial",
                "the Beltrami flow lives on a periodic cube: a 3D domain with equal sides, every face periodic",
            );
        }
    }
    if f.reference == FluidReference::DuctPoiseuille {
        let face = |a: usize, h: bool| f.edges.face(a, h).copied();
        let walled = |a: usize| {
            [false, true]
                .into_iter()
                .all(|h| face(a, h) == Some(FluidEdge::Wall))
        };
        let ok = dim == 3 && face(0, false) == Some(FluidEdge::Periodic) && walled(1) && walled(2);
        if !ok {
            c.fail(
                "physics.fluid.reference",
                "duct_poiseuille is a 3D duct along x: left/right periodic, bottom/top and z_min/z_max fixed walls",
            );
        }
        let along_x = f
            .gravity
            .is_some_and(|g| g[0] != 0.0 && g[1] == 0.0 && g[2] == 0.0);
        if !along_x {
            c.fail(
                "physics.fluid.gravity",
                "duct_poiseuille is driven by a body force along x only, e.g. [2e-4, 0, 0]",
            );
        }
    }
    if f.reference == FluidReference::Albensoeder2005Re1000 {
        // The tables are in the unit cube's frame: lid y = max moving in +x, every other face
        // a fixed wall (Albensoeder & Kuhlmann's rigid end walls).
        let cube = dim == 3
            && (1..3).all(|a| ((d.max[a] - d.min[a]) - d.width()).abs() <= 1e-9 * d.width());
        let lid = matches!(f.edges.face(1, true), Some(FluidEdge::MovingWall(v))
            if v.dim() == 3 && v[0] > 0.0 && v[1] == 0.0 && v[2] == 0.0);
        let walls = [(0, false), (0, true), (1, false), (2, false), (2, true)]
            .into_iter()
            .all(|(a, h)| f.edges.face(a, h) == Some(&FluidEdge::Wall));
        if !(cube && lid && walls) {
            c.fail(
                "physics.fluid.reference",
                "albensoeder2005_re1000 is the lid-driven cube: a 3D domain with equal sides, top a moving wall along +x (e.g. [1, 0, 0]), every other face a fixed wall",
            );
        }
    }
    for (i, o) in f.obstacles.iter().enumerate() {
        c.corners(
            &format!("physics.fluid.obstacles[{i}]"),
            &o.min,
            &o.max,
            dim,
        );
    }
    for (i, o) in f.obstacles.iter().enumerate() {
        for (j, q) in f.obstacles.iter().enumerate().skip(i + 1) {
            let apart = (0..dim.min(o.min.dim()).min(q.min.dim()))
                .any(|a| o.max[a] <= q.min[a] || q.max[a] <= o.min[a]);
            if !apart {
                c.fail(
                    format!("physics.fluid.obstacles[{j}]"),
                    format!("overlaps obstacles[{i}]: give disjoint boxes"),
                );
            }
        }
    }
    if let Some(r) = &f.fluid_region {
        c.corners("physics.fluid.fluid_region", &r.min, &r.max, dim);
    }
    c.positive("physics.fluid.density", f.density);
    c.non_negative("physics.fluid.viscosity", f.viscosity);
    c.positive("physics.fluid.reference_velocity", f.reference_velocity);
    if let Some(s) = f.sound_speed {
        c.positive("physics.fluid.sound_speed", s);
    }
    c.positive("physics.fluid.gamma", f.gamma);
    if let Some(b) = f.eos_stiffness {
        c.positive("physics.fluid.eos_stiffness", b);
    }
    c.within("physics.fluid.restitution", f.restitution, 0.0, 1.0);
    c.non_negative("physics.fluid.artificial_viscosity", f.artificial_viscosity);
    c.non_negative("physics.fluid.delta_sph", f.delta_sph);
    if f.closed_volume {
        let walled =
            |e: Option<&FluidEdge>| matches!(e, Some(FluidEdge::Wall | FluidEdge::MovingWall(_)));
        let closed =
            (0..dim).all(|a| walled(f.edges.face(a, false)) && walled(f.edges.face(a, true)));
        if !closed {
            c.fail(
                "physics.fluid.closed_volume",
                "needs walls on every edge (face): a closed container the fluid fills",
            );
        }
        if f.density_form != DensityForm::Continuity {
            c.fail(
                "physics.fluid.closed_volume",
                "applies to continuity density (summation density has no drift to hold)",
            );
        }
        if f.fluid_region.is_some() {
            c.fail(
                "physics.fluid.closed_volume",
                "the fluid must fill the container (no fluid_region)",
            );
        }
    }
    if f.integrator == FluidIntegrator::Verlet {
        if f.density_form != DensityForm::Continuity {
            c.fail(
                "physics.fluid.integrator",
                "verlet needs continuity density (its one pass yields dρ/dt and lags the diffusive terms)",
            );
        }
        if f.transport_velocity {
            c.fail(
                "physics.fluid.integrator",
                "verlet cannot carry the transport velocity (use symplectic)",
            );
        }
    }
    c.within(
        "physics.fluid.shifting_wall_reach",
        f.shifting_wall_reach,
        0.0,
        2.0,
    );
    c.non_negative(
        "physics.fluid.eos_background_pressure",
        f.eos_background_pressure,
    );
    if let Some(pb) = f.background_pressure {
        c.non_negative("physics.fluid.background_pressure", pb);
    }
    for (i, g) in f.gravity.iter().flat_map(|g| g.iter()).enumerate() {
        c.finite(&format!("physics.fluid.gravity[{i}]"), *g);
    }
    if let Some(j) = f.initial_jitter {
        c.within(
            "physics.fluid.initial_jitter.fraction",
            j.fraction,
            0.0,
            super::fluid::MAX_JITTER_FRACTION,
        );
    }
    // Couplings the numerics reject (FluidParams::validate) are reported at run/check time with
    // the same field names.
}
