//! Fluid cases (weakly-compressible SPH). Placeholder: the fluid solver's engineer owns this file.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A weakly-compressible fluid case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Reference density ρ₀, kg/m³.
    pub density: f64,
    /// Kinematic viscosity ν, m²/s.
    pub viscosity: f64,
}
