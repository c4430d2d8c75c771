//! Heat-conduction cases: a solid rectangle (box) with a temperature or insulation on each edge
//! (face).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::model::{Edges, Point};

/// A conducting solid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HeatSpec {
    /// Material of the whole domain (regions may override the conductivity).
    pub material: HeatMaterial,
    /// Sub-rectangles (sub-boxes) with their own conductivity (later entries win), for
    /// composite solids.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<ConductivityRegion>,
    /// Initial temperature of every inner particle, °C.
    pub initial_temperature: f64,
    /// Boundary condition of each edge (in 3D also `z_min` and `z_max`).
    pub edges: Edges<HeatEdge>,
    /// Wall treatment (default `antisymmetric_ghosts`).
    #[serde(default)]
    pub walls: WallTreatment,
    /// The SPH form of the conduction term (default `cleary_monaghan`).
    #[serde(default)]
    pub laplacian: Laplacian,
}

/// Thermal properties, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HeatMaterial {
    /// Density ρ, kg/m³.
    pub density: f64,
    /// Specific heat c, J/(kg·K).
    pub specific_heat: f64,
    /// Thermal conductivity k, W/(m·K).
    pub conductivity: f64,
}

impl HeatMaterial {
    /// Thermal diffusivity α = k/(ρc), m²/s.
    pub fn diffusivity(&self) -> f64 {
        self.conductivity / (self.density * self.specific_heat)
    }
}

/// A rectangle (box) of different conductivity, with as many coordinates as the domain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConductivityRegion {
    /// Lower corner, m.
    pub min: Point,
    /// Upper corner, m.
    pub max: Point,
    /// Thermal conductivity k, W/(m·K).
    pub conductivity: f64,
}

/// A thermal edge condition: `{"temperature": 100.0}` or `"insulated"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum HeatEdge {
    /// Fixed temperature (Dirichlet), °C.
    Temperature(f64),
    /// Zero heat flux (Neumann).
    Insulated,
}

/// How walls enter the SPH sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WallTreatment {
    /// Mirror-image ghost particles, as many layers as the kernel support needs, with
    /// T_ghost = 2·T_wall − T_mirror (antisymmetric; symmetric for insulated edges): second order.
    #[default]
    AntisymmetricGhosts,
    /// The seed report's set-up: one layer of boundary particles on the walls held at the wall
    /// temperature, the inner lattice spaced L/(n+1) (first order, truncated kernel at the wall).
    Seed,
}

/// SPH conduction operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Laplacian {
    /// Cleary & Monaghan (1999): harmonic-mean conductivity, conservative for non-uniform k.
    #[default]
    ClearyMonaghan,
    /// Brookshaw (1985), the seed's Eq. 5, with the particle's own diffusivity.
    Brookshaw,
}

impl ConductivityRegion {
    /// Whether the point `p` (as many coordinates as the region) lies in the region, faces
    /// included.
    pub fn contains(&self, p: &[f64]) -> bool {
        p.iter()
            .enumerate()
            .all(|(k, &v)| v >= self.min[k] && v <= self.max[k])
    }
}

impl WallTreatment {
    pub fn as_str(self) -> &'static str {
        match self {
            WallTreatment::AntisymmetricGhosts => "antisymmetric_ghosts",
            WallTreatment::Seed => "seed",
        }
    }
}

impl Laplacian {
    pub fn as_str(self) -> &'static str {
        match self {
            Laplacian::ClearyMonaghan => "cleary_monaghan",
            Laplacian::Brookshaw => "brookshaw",
        }
    }
}
