//! The case format: one JSON document describes a whole simulation. Parsed by serde into these
//! types (unknown fields are rejected) and then validated with field paths
//! ([`super::validate`]). The JSON Schema at `api/case.schema.json` is generated from them.
//!
//! Geometry is declarative: a rectangular domain, a particle spacing (`dx`) or count (`nx`), and
//! per-edge boundary conditions; the builders lay the particles out.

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
    /// The rectangle the particles fill, m.
    pub domain: Domain,
    /// Particle spacing: give exactly one of `nx` (particles across the domain in x) or `dx` (m).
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

/// An axis-aligned rectangle, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Lower-left corner `[x, y]`, m.
    pub min: [f64; 2],
    /// Upper-right corner `[x, y]`, m.
    pub max: [f64; 2],
}

impl Domain {
    pub fn width(&self) -> f64 {
        self.max[0] - self.min[0]
    }
    pub fn height(&self) -> f64 {
        self.max[1] - self.min[1]
    }
    /// The longer side, m: the length scale of dimensionless residuals.
    pub fn length_scale(&self) -> f64 {
        self.width().max(self.height())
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
pub enum Physics {
    /// Heat conduction in a solid (no flow).
    Heat(HeatSpec),
    /// Weakly-compressible viscous flow.
    Fluid(FluidSpec),
}

/// The four edges of the domain.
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

/// A value per edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Edges<T> {
    pub bottom: T,
    pub top: T,
    pub left: T,
    pub right: T,
}

impl<T> Edges<T> {
    pub fn get(&self, e: Edge) -> &T {
        match e {
            Edge::Bottom => &self.bottom,
            Edge::Top => &self.top,
            Edge::Left => &self.left,
            Edge::Right => &self.right,
        }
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
