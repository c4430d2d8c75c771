//! The case format: one JSON document describes a whole simulation. Parsed by serde into these
//! types (unknown fields are rejected) and then validated with field paths
//! ([`super::validate`]). The JSON Schema at `api/case.schema.json` is generated from them.
//!
//! Geometry is declarative: a rectangular (2D) or box (3D) domain, a particle spacing (`dx`) or
//! count (`nx`), and per-edge (per-face) boundary conditions; the builders lay the particles out.
//! The dimension is the length of `domain.min`: `[x, y]` or `[x, y, z]`.

use super::fluid::FluidSpec;
use super::heat::HeatSpec;
use crate::sph::kernel::KernelKind;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A simulation case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Short identifier, used for file names: letters, digits, `_` and `-`.
    pub name: String,
    /// What the case is and where its parameters come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The rectangle (2D) or box (3D) the particles fill, m.
    pub domain: Domain,
    /// Particle spacing, the same along every axis: give exactly one of `nx` (particles across
    /// the domain in x) or `dx` (m); it must divide the domain's extent along each axis.
    pub resolution: Resolution,
    /// Smoothing kernel and smoothing length.
    #[serde(default)]
    pub kernel: KernelSpec,
    /// What is simulated, with its material and boundary conditions.
    pub physics: Physics,
    /// When the run stops.
    pub run: RunSpec,
    /// What is written and how often.
    #[serde(default)]
    pub output: OutputSpec,
}

/// An axis-aligned rectangle `[x, y]` or box `[x, y, z]`, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower corner `[x, y]` or `[x, y, z]`, m.
    pub min: Point,
    /// Upper corner, with as many coordinates as `min`, m.
    pub max: Point,
}

impl Domain {
    /// 2 or 3: the number of coordinates of `min` (validation checks `max` has as many).
    pub fn dim(&self) -> usize {
        self.min.dim()
    }
    pub fn width(&self) -> f64 {
        self.max[0] - self.min[0]
    }
    pub fn height(&self) -> f64 {
        self.max[1] - self.min[1]
    }
    /// Extent along z, m (0 for a 2D domain).
    pub fn depth(&self) -> f64 {
        if self.dim() == 3 {
            self.max[2] - self.min[2]
        } else {
            0.0
        }
    }
    /// The longest side, m: the length scale of dimensionless residuals.
    pub fn length_scale(&self) -> f64 {
        self.width().max(self.height()).max(self.depth())
    }
}

/// A point, m: `[x, y]` (2D) or `[x, y, z]` (3D). In JSON an array of two or three numbers.
/// Indexing past its dimension reads 0 (a 2D point lies in the plane z = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    coords: [f64; 3],
    dim: u8,
}

impl Point {
    /// A 2D point.
    pub fn xy(x: f64, y: f64) -> Self {
        Self {
            coords: [x, y, 0.0],
            dim: 2,
        }
    }
    /// A 3D point.
    pub fn xyz(x: f64, y: f64, z: f64) -> Self {
        Self {
            coords: [x, y, z],
            dim: 3,
        }
    }
    /// 2 or 3.
    pub fn dim(&self) -> usize {
        self.dim as usize
    }
    /// The coordinates, as many as the dimension.
    pub fn as_slice(&self) -> &[f64] {
        &self.coords[..self.dim()]
    }
    pub fn iter(&self) -> std::slice::Iter<'_, f64> {
        self.as_slice().iter()
    }
    /// `[x, y]`.
    pub fn to_xy(self) -> [f64; 2] {
        [self.coords[0], self.coords[1]]
    }
    /// `[x, y, z]` (z = 0 for a 2D point).
    pub fn to_xyz(self) -> [f64; 3] {
        self.coords
    }
}

impl From<[f64; 2]> for Point {
    fn from(p: [f64; 2]) -> Self {
        Self::xy(p[0], p[1])
    }
}

impl From<[f64; 3]> for Point {
    fn from(p: [f64; 3]) -> Self {
        Self::xyz(p[0], p[1], p[2])
    }
}

impl std::ops::Index<usize> for Point {
    type Output = f64;
    fn index(&self, i: usize) -> &f64 {
        &self.coords[i]
    }
}

impl Serialize for Point {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.as_slice().serialize(s)
    }
}

impl<'de> Deserialize<'de> for Point {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        match v[..] {
            [x, y] => Ok(Self::xy(x, y)),
            [x, y, z] => Ok(Self::xyz(x, y, z)),
            _ => Err(serde::de::Error::custom(format!(
                "expected 2 or 3 coordinates ([x, y] or [x, y, z]), got {}",
                v.len()
            ))),
        }
    }
}

impl JsonSchema for Point {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Point".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "description": "[x, y] (2D) or [x, y, z] (3D), m",
            "type": "array",
            "items": { "type": "number", "format": "double" },
            "minItems": 2,
            "maxItems": 3
        })
    }
}

/// Particle spacing, by count or by distance.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// Particles across the domain width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nx: Option<u32>,
    /// Particle spacing, m; must divide the domain width and height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dx: Option<f64>,
}

impl Resolution {
    /// Spacing for a domain of width `width`, m (valid cases only).
    pub fn spacing(&self, width: f64) -> f64 {
        match (self.nx, self.dx) {
            (Some(n), _) => width / n as f64,
            (None, Some(dx)) => dx,
            (None, None) => f64::NAN,
        }
    }
}

/// Kernel choice and smoothing length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KernelSpec {
    /// Kernel function (default `cubic_spline`).
    #[serde(rename = "type", default = "default_kernel")]
    pub kind: KernelKind,
    /// Smoothing length over particle spacing, h/dx (default 1.3).
    #[serde(default = "default_h_over_dx")]
    pub h_over_dx: f64,
}

fn default_kernel() -> KernelKind {
    KernelKind::CubicSpline
}
fn default_h_over_dx() -> f64 {
    1.3
}

impl Default for KernelSpec {
    fn default() -> Self {
        Self {
            kind: default_kernel(),
            h_over_dx: default_h_over_dx(),
        }
    }
}

/// The physics of the case, as a one-key object: `{"heat": {...}}` or `{"fluid": {...}}`.
/// (Externally tagged, so a parse error inside it keeps its full field path.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
// A case is parsed once per run and never held in bulk: the fluid variant's size costs nothing,
// and a Box would only add noise to every match on it.
#[allow(clippy::large_enum_variant)]
pub enum Physics {
    /// Heat conduction in a solid (no flow).
    Heat(HeatSpec),
    /// Weakly-compressible viscous flow.
    Fluid(FluidSpec),
}

/// The four edges of a 2D domain (bottom and top: y = min and max; left and right: x = min and
/// max). A 3D domain's x and y faces are these, its z faces [`Edges::z_min`] and `z_max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Edge {
    Bottom,
    Top,
    Left,
    Right,
}

impl Edge {
    pub const ALL: [Edge; 4] = [Edge::Bottom, Edge::Top, Edge::Left, Edge::Right];
    pub fn as_str(self) -> &'static str {
        match self {
            Edge::Bottom => "bottom",
            Edge::Top => "top",
            Edge::Left => "left",
            Edge::Right => "right",
        }
    }
}

/// A value per edge of a 2D domain, or per face of a 3D one: `bottom`/`top` are the faces
/// y = min/max, `left`/`right` x = min/max, and in 3D `z_min`/`z_max` the faces z = min/max.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Edges<T> {
    /// y = min.
    pub bottom: T,
    /// y = max.
    pub top: T,
    /// x = min.
    pub left: T,
    /// x = max.
    pub right: T,
    /// z = min: 3D domains only (required there).
    #[serde(
        default = "Edges::<T>::no_face",
        skip_serializing_if = "Option::is_none"
    )]
    pub z_min: Option<T>,
    /// z = max: 3D domains only (required there).
    #[serde(
        default = "Edges::<T>::no_face",
        skip_serializing_if = "Option::is_none"
    )]
    pub z_max: Option<T>,
}

impl<T> Edges<T> {
    /// The default of an absent z face (a function, so that `T` needs no `Default`).
    fn no_face() -> Option<T> {
        None
    }

    pub fn get(&self, e: Edge) -> &T {
        match e {
            Edge::Bottom => &self.bottom,
            Edge::Top => &self.top,
            Edge::Left => &self.left,
            Edge::Right => &self.right,
        }
    }

    /// The face across `axis` (0 = x, 1 = y, 2 = z) at its low (`high` false) or high end;
    /// `None` for a z face a 2D case does not give.
    pub fn face(&self, axis: usize, high: bool) -> Option<&T> {
        match (axis, high) {
            (0, false) => Some(&self.left),
            (0, true) => Some(&self.right),
            (1, false) => Some(&self.bottom),
            (1, true) => Some(&self.top),
            (2, false) => self.z_min.as_ref(),
            (2, true) => self.z_max.as_ref(),
            _ => None,
        }
    }
}

/// The name of the face [`Edges::face`] returns, as in the case file.
pub fn face_name(axis: usize, high: bool) -> &'static str {
    match (axis, high) {
        (0, false) => "left",
        (0, true) => "right",
        (1, false) => "bottom",
        (1, true) => "top",
        (2, false) => "z_min",
        _ => "z_max",
    }
}

/// When to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StopRule {
    /// At steady state: when the residual falls below `steady_tolerance` (`t_end`, if given, is
    /// then an upper bound).
    Steady,
    /// At simulated time `t_end`.
    Time,
}

/// How a steady state is reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SteadySolver {
    /// Solve the discrete steady SPH system directly (conjugate gradient), where the physics
    /// allows it (heat); otherwise march.
    #[default]
    Direct,
    /// March in time until the residual falls below the tolerance.
    March,
}

/// Run control.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    pub stop: StopRule,
    /// End time, s: required for `stop = "time"`, an upper bound for `stop = "steady"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// Steady-state tolerance on the case's dimensionless residual (default 1e-6).
    #[serde(default = "default_tolerance")]
    pub steady_tolerance: f64,
    /// How to reach a steady state (default `direct`).
    #[serde(default)]
    pub steady_solver: SteadySolver,
    /// Step (or iteration) budget; reaching it ends the run `completed` (default 10⁷).
    #[serde(default = "default_max_steps")]
    pub max_steps: u64,
    /// Fraction of the stability limit each step takes. Heat: of the explicit-Euler limit 2/‖A‖,
    /// 0 < f ≤ 1 (default 0.9). Fluids: scales the CFL 0.25, viscous 0.125 and force 0.25
    /// coefficients (Morris et al. 1997; Adami et al. 2012) and any fixed step, 0 < f ≤ 10
    /// (default 1; above 1 only to stress the scheme, see `docs/stability.md`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_factor: Option<f64>,
    /// Fluids: Verlet skin of the neighbour lists as a fraction of h, 0 ≤ s ≤ 2 (default 0.25).
    /// Lists reach support + s·h and are rebuilt once a particle has moved s·h/2; results do not
    /// depend on it beyond rounding. Performance only: a smaller skin lists fewer pairs, a
    /// larger one rebuilds less often (docs/benchmarks.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbour_skin: Option<f64>,
}

fn default_tolerance() -> f64 {
    1e-6
}
fn default_max_steps() -> u64 {
    10_000_000
}

/// Output control.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Simulated time between snapshots, s. Steps are shortened to land on output times.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub snapshot_interval: Option<f64>,
    /// Steps between snapshots, when no `snapshot_interval` is given (default 1000; 0 = only the
    /// first and the last).
    #[serde(default = "default_snapshot_every")]
    pub snapshot_every: u64,
    /// Steps between entries of the residual history (default 10).
    #[serde(default = "default_residual_every")]
    pub residual_every: u64,
    /// Write VTK snapshots (`.vtu` + `.pvd`) (default true).
    #[serde(default = "default_true")]
    pub vtk: bool,
    /// Wall time between checkpoints, s (default 60; `null`: no checkpoints, so the run cannot
    /// be resumed or continued). A checkpoint is taken at the first step boundary after each
    /// interval, and whenever the run is cancelled; the newest two are kept while it runs.
    #[serde(default = "default_checkpoint_interval")]
    pub checkpoint_interval: Option<f64>,
    /// Keep the periodic checkpoints once the run has ended successfully (default false: only
    /// its end state, `checkpoints/final.tait`, stays, so that the run can be continued).
    #[serde(default)]
    pub keep_checkpoints: bool,
}

fn default_checkpoint_interval() -> Option<f64> {
    Some(60.0)
}

fn default_snapshot_every() -> u64 {
    1000
}
fn default_residual_every() -> u64 {
    10
}
fn default_true() -> bool {
    true
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            snapshot_interval: None,
            snapshot_every: default_snapshot_every(),
            residual_every: default_residual_every(),
            vtk: true,
            checkpoint_interval: default_checkpoint_interval(),
            keep_checkpoints: false,
        }
    }
}
