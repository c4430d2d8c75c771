//! Fluid cases (weakly-compressible SPH): the serde `FluidSpec` and the geometry builder that
//! turns a case into a [`FluidProblem`] (fluid lattice filling the domain, wall layers outside
//! each wall edge, periodic axes).

use super::model::{face_name, Case, Domain, Edges, Point};
use super::reference::beltrami;
use crate::sph::boundary::seed_reflect::Aabb;
use crate::sph::fluid::{DensityMode, FluidParams, FluidProblem, PressureForm, WallMode};
use crate::sph::integrate::Integrator;
use crate::sph::neighbours::Periodic;
use crate::sph::physics::tait_eos::TaitEos;
use crate::sph::snapshot::ParticleKind;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A weakly-compressible fluid case. Units SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Reference density ρ₀, kg/m³.
    pub density: f64,
    /// Kinematic viscosity ν, m²/s.
    pub viscosity: f64,
    /// Reference speed U (lid speed, peak velocity), m/s: sets the default sound speed and the
    /// velocity residual's scale.
    pub reference_velocity: f64,
    /// Artificial sound speed c₀, m/s. Default √(γB/ρ₀) when `eos_stiffness` B is given, else
    /// 10·U.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sound_speed: Option<f64>,
    /// Tait exponent γ. Default 7 (1 = the linear law of the transport-velocity scheme).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Tait stiffness B, Pa (e.g. the seed's 85000). Default ρ₀c₀²/γ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eos_stiffness: Option<f64>,
    /// Body force per unit mass, m/s², with as many components as the domain. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<Point>,
    /// What each edge of the domain is (in 3D also `z_min` and `z_max`).
    pub edges: Edges<FluidEdge>,
    /// Solid boxes inside the domain (e.g. the obstacle of a 3D dam break), m: lattice sites
    /// inside them are wall particles (the layers the kernel reaches from the box's faces),
    /// not fluid. Default none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Domain>,
    /// Wall treatment. Default `adami2012`.
    #[serde(default)]
    pub walls: FluidWalls,
    /// Restitution coefficient of the seed's reflection (1 elastic). Default 1.
    #[serde(default = "default_one")]
    pub restitution: f64,
    /// Density by summation or by the continuity equation. Default `summation`.
    #[serde(default)]
    pub density_form: DensityForm,
    /// Transport-velocity formulation (Adami et al. 2013). Default false.
    #[serde(default)]
    pub transport_velocity: bool,
    /// Transport-velocity background pressure p_b, Pa. Default ρ₀c₀².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background_pressure: Option<f64>,
    /// Background pressure added to the equation of state, Pa. Default 0.
    #[serde(default)]
    pub eos_background_pressure: f64,
    /// Monaghan artificial-viscosity α. Default 0.
    #[serde(default)]
    pub artificial_viscosity: f64,
    /// δ-SPH density-diffusion δ (continuity only). Default 0.
    #[serde(default)]
    pub delta_sph: f64,
    /// The fluid fills its closed container: hold its volume Σ m/ρ at the initial value by
    /// rescaling the continuity densities after each step (needs continuity density and walls
    /// on all four edges). Default false.
    #[serde(default)]
    pub closed_volume: bool,
    /// Particle shifting (Lind et al. 2012) with coefficient A (D = A·h·U·Δt); 0 = off. Default 0.
    #[serde(default)]
    pub shifting: f64,
    /// Within this distance of a wall, in h, a shift towards the wall is dropped (0 = never;
    /// 0 … 2). Default 0.5.
    #[serde(default = "default_shifting_wall_reach")]
    pub shifting_wall_reach: f64,
    /// Clamp the Adami wall pressure at 0 (free-surface flows). Default false.
    #[serde(default)]
    pub wall_pressure_floor: bool,
    /// Pressure-gradient form. Default `hu_adams`.
    #[serde(default)]
    pub pressure_gradient: PressureGradient,
    /// Time integrator. Default `symplectic`.
    #[serde(default)]
    pub integrator: FluidIntegrator,
    /// Fixed Δt = min(0.25h/(c₀+U), 0.125h²/ν) (as PySPH's cavity) instead of adaptive.
    #[serde(default)]
    pub fixed_time_step: bool,
    /// Initial flow. Default `rest`.
    #[serde(default)]
    pub initial: FluidInitial,
    /// Where the fluid is initially, m (e.g. a dam-break column); the rest of the domain starts
    /// empty. Default: the whole domain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fluid_region: Option<Domain>,
    /// Reference solution the run is scored against. Default `none`.
    #[serde(default)]
    pub reference: FluidReference,
    /// Perturbed start: each fluid particle's initial position moved off its lattice site by a
    /// uniform random offset in ±fraction·dx per axis (deterministic for a seed). Initial
    /// velocities and densities are then evaluated at the moved positions. Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_jitter: Option<InitialJitter>,
}

/// A deterministic perturbation of the initial fluid lattice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InitialJitter {
    /// Largest offset per axis as a fraction of the particle spacing dx, within [0, 0.25]
    /// (lattice sites sit dx/2 from the walls, so a particle never starts outside the container).
    pub fraction: f64,
    /// Seed of the pseudo-random offsets (SplitMix64); the same seed gives the same start.
    #[serde(default = "default_jitter_seed")]
    pub seed: u64,
}

fn default_jitter_seed() -> u64 {
    1
}

/// Largest [`InitialJitter::fraction`]: dx/2 (the lattice site's distance to a wall) halved, so a
/// jittered particle stays at least dx/4 inside the container.
pub const MAX_JITTER_FRACTION: f64 = 0.25;

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny, well-mixed deterministic generator; enough for
/// perturbing a lattice, no crate needed.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [−1, 1) (53 random bits).
    fn symmetric(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    }
}

/// Moves every fluid particle (`fluid[i]`) by a uniform offset in ±`fraction`·`dx` per axis, then
/// clamps it into `[lo + dx/4, hi − dx/4]` of `domain` on each axis (a no-op for fractions ≤ 0.25
/// from cell-centred sites; kept so no start can ever be outside the container). m.
pub fn jitter_positions<const D: usize>(
    pos: &mut [Vec<f64>; D],
    fluid: &[bool],
    domain: &Domain,
    dx: f64,
    jitter: InitialJitter,
) {
    let mut rng = SplitMix64(jitter.seed);
    let amp = jitter.fraction.clamp(0.0, MAX_JITTER_FRACTION) * dx;
    let margin = 0.25 * dx;
    for i in 0..fluid.len() {
        if !fluid[i] {
            continue;
        }
        let offset: [f64; D] = std::array::from_fn(|_| amp * rng.symmetric());
        for (a, o) in offset.iter().enumerate() {
            pos[a][i] = (pos[a][i] + o).clamp(domain.min[a] + margin, domain.max[a] - margin);
        }
    }
}

fn default_gamma() -> f64 {
    7.0
}
fn default_shifting_wall_reach() -> f64 {
    crate::sph::physics::lind2012_shifting::WALL_NORMAL_REACH_OF_H
}

fn default_one() -> f64 {
    1.0
}

/// One edge of a fluid domain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum FluidEdge {
    /// A fixed no-slip wall.
    Wall,
    /// A wall moving tangentially with this velocity, m/s, as many components as the domain
    /// (particles stay in place).
    MovingWall(Point),
    /// Periodic with the opposite edge.
    Periodic,
    /// A free surface: no wall particles (use continuity density: summation is deficient there).
    Free,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FluidWalls {
    /// Adami, Hu & Adams (2012) dummy particles, as many layers as the kernel support needs.
    #[default]
    Adami2012,
    /// The seed's: two rows of fixed boundary particles per wall edge (no corners), density by
    /// continuity, reflection of crossing particles.
    Seed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DensityForm {
    #[default]
    Summation,
    Continuity,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PressureGradient {
    #[default]
    HuAdams,
    Symmetric,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FluidIntegrator {
    /// Kick–drift–kick velocity Verlet: one pass for the forces, one for dρ/dt.
    #[default]
    Symplectic,
    /// Explicit midpoint predictor–corrector: two evaluations a step.
    PredictorCorrector,
    /// DualSPHysics' Verlet (Crespo et al. 2015; Euler step every 40): forces and dρ/dt in
    /// one pass a step, the diffusive terms (viscosity, δ-SPH) lagged one level.
    Verlet,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FluidInitial {
    #[default]
    Rest,
    /// u = −U cos(2πx/L) sin(2πy/L), v = U sin(2πx/L) cos(2πy/L), p = −ρ₀U²/4 (cos 4πx/L +
    /// cos 4πy/L) on a square periodic domain of side L.
    TaylorGreen,
    /// At rest with the hydrostatic pressure p = ρ₀|g|(top − height) of a column filling the
    /// domain or the `fluid_region`, height measured along the axis gravity points down (y in
    /// the 2D cases, z in the 3D ones), densities from the inverse equation of state.
    Hydrostatic,
    /// The Arnold–Beltrami–Childress flow with A = B = C = U on a periodic cube of side L
    /// (3D only): u = U(sin kz + cos ky), v = U(sin kx + cos kz), w = U(sin ky + cos kx),
    /// k = 2π/L, p = −ρ₀(|u|² − 3U²)/2 ([`beltrami::state`]).
    Beltrami,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FluidReference {
    #[default]
    None,
    /// Ghia, Ghia & Shin (1982) centre-line profiles at Re = 100.
    Ghia1982Re100,
    /// Ghia, Ghia & Shin (1982) centre-line profiles at Re = 1000 (Tables I and II).
    Ghia1982Re1000,
    /// Albensoeder & Kuhlmann (2005) Tables 5–6: the lid-driven cube at Re = 1000, u(y) on
    /// x = z = ½ and v(x) on y = z = ½ (3D cube, lid y = max moving in +x).
    Albensoeder2005Re1000,
    /// Morris et al. (1997) body-force Poiseuille series.
    Poiseuille,
    /// Morris et al. (1997) Couette series.
    Couette,
    /// Taylor–Green decay exp(−8π²νt/L²).
    TaylorGreen,
    /// Hydrostatic pressure ρ₀|g|H at the bottom layer of fluid particles (depth measured
    /// along gravity).
    Hydrostatic,
    /// The Beltrami (ABC) flow's exact decay e^(−νk²t): relative RMS velocity error of the
    /// final state at the particles' positions.
    Beltrami,
    /// Body-force Poiseuille flow in a rectangular duct along x (3D: walls on the y and z
    /// faces, x periodic, gravity the driving force along x): L∞ of u against the start-up
    /// series at every snapshot and against the steady series at the end, over the steady
    /// centre-line speed ([`crate::cases::reference::duct`]).
    DuctPoiseuille,
    /// Martin & Moyce (1952) surge front of a collapsing column (n² = 2: height 2a, width a =
    /// the `fluid_region` width, standing against the left wall): max relative error of the
    /// front x/a against T = t√(2g/a), up to T = 3.
    MartinMoyce,
}

impl FluidReference {
    /// The published centre-line profiles this reference scores against, if it is a
    /// lid-driven cavity reference.
    pub fn cavity_table(self) -> Option<crate::cases::reference::cavity::CavityTable> {
        use crate::cases::reference::cavity::CavityTable;
        match self {
            FluidReference::Ghia1982Re100 => Some(CavityTable::Ghia1982Re100),
            FluidReference::Ghia1982Re1000 => Some(CavityTable::Ghia1982Re1000),
            FluidReference::Albensoeder2005Re1000 => Some(CavityTable::Albensoeder2005Re1000),
            _ => None,
        }
    }
}

impl FluidSpec {
    /// Layers of wall particles beyond each wall face (and inside each obstacle's faces): 2 for
    /// the seed's walls; for Adami's walls, every layer some fluid particle can reach. Layer j
    /// (j = 1, 2, …) has its sites (j − ½)·dx beyond the face, so a fluid particle on the
    /// fluid's side of the face is at least that far from them and sees them only if
    /// (j − ½)·dx < R, the kernel's support (R/dx = support in h × `h_over_dx`): the layers
    /// j ≤ ⌈R/dx − ½⌉. A deeper layer is beyond the support of every fluid particle in the
    /// container: it would keep p = 0, ρ = ρ₀ and enter no sum (Adami, Hu & Adams 2012: the
    /// dummy particles fill the wall as far as the fluid's kernel supports reach). With R = 2h
    /// and h = √3·dx (the 3D dam break), R/dx = 3.46: 3 layers, where ⌈R/dx⌉ gave 4.
    pub fn wall_layers(&self, case: &Case) -> usize {
        if self.walls == FluidWalls::Seed {
            return 2;
        }
        let reach = case.kernel.kind.support() * case.kernel.h_over_dx;
        (reach - 0.5).ceil().max(0.0) as usize
    }

    /// c₀, m/s: `sound_speed`; else, when only the Tait stiffness B is given, the sound speed it
    /// implies, √(γB/ρ₀) (so Δt, δ-SPH and artificial viscosity match the equation of state);
    /// else 10·U.
    pub fn c0(&self) -> f64 {
        match (self.sound_speed, self.eos_stiffness) {
            (Some(c), _) => c,
            (None, Some(b)) => (self.gamma * b / self.density).sqrt(),
            (None, None) => 10.0 * self.reference_velocity,
        }
    }

    /// Numerics parameters for this (2D) case at spacing `dx`.
    pub fn params(&self, case: &Case, dx: f64) -> FluidParams {
        self.params_in::<2>(case, dx)
    }

    /// Numerics parameters for this case in D dimensions at spacing `dx`.
    pub fn params_in<const D: usize>(&self, case: &Case, dx: f64) -> FluidParams<D> {
        let c0 = self.c0();
        let h = case.kernel.h_over_dx * dx;
        let mut p = FluidParams {
            rho0: self.density,
            c0,
            gamma: self.gamma,
            eos_b: self.eos_stiffness,
            background_pressure: self.eos_background_pressure,
            nu: self.viscosity,
            gravity: self.gravity_in::<D>(),
            kernel: case.kernel.kind,
            h,
            dx,
            density: match self.density_form {
                DensityForm::Summation => DensityMode::Summation,
                DensityForm::Continuity => DensityMode::Continuity,
            },
            pressure_form: match self.pressure_gradient {
                PressureGradient::HuAdams => PressureForm::HuAdams,
                PressureGradient::Symmetric => PressureForm::Symmetric,
            },
            transport_velocity: self
                .transport_velocity
                .then(|| self.background_pressure.unwrap_or(self.density * c0 * c0)),
            artificial_viscosity: self.artificial_viscosity,
            delta_sph: self.delta_sph,
            closed_volume: self.closed_volume,
            wall_pressure_floor: self.wall_pressure_floor,
            shifting: self.shifting,
            shifting_wall_reach: self.shifting_wall_reach,
            wall: match self.walls {
                FluidWalls::Adami2012 => WallMode::Adami2012,
                FluidWalls::Seed => WallMode::Seed {
                    restitution: self.restitution,
                },
            },
            integrator: match self.integrator {
                FluidIntegrator::Symplectic => Integrator::Symplectic,
                FluidIntegrator::PredictorCorrector => Integrator::PredictorCorrector,
                FluidIntegrator::Verlet => Integrator::Verlet,
            },
            ..FluidParams::default()
        };
        if self.fixed_time_step {
            let u = self.reference_velocity;
            let mut dt = p.time_step.cfl * h / (c0 + u);
            if self.viscosity > 0.0 {
                dt = dt.min(p.time_step.viscous * h * h / self.viscosity);
            }
            p.time_step.fixed = Some(dt);
        }
        p
    }

    /// Lays a 2D case out ([`FluidSpec::problem_in`] with D = 2).
    pub fn problem(&self, case: &Case, dx: f64) -> Result<FluidProblem, String> {
        self.problem_in::<2>(case, dx)
    }

    /// Lays the case out in D dimensions (D = the domain's number of coordinates): fluid
    /// particles at the cell centres of the domain (or of its `fluid_region`), wall particles
    /// on the same lattice outside each wall face and inside each obstacle (the layers the
    /// kernel reaches from the fluid, [`FluidSpec::wall_layers`]), periodic axes where both
    /// faces are periodic. Lattice order: x fastest, then y, then z.
    pub fn problem_in<const D: usize>(
        &self,
        case: &Case,
        dx: f64,
    ) -> Result<FluidProblem<D>, String> {
        let d = case.domain;
        if d.dim() != D {
            return Err(format!(
                "domain.min: a {D}D scene needs {D} coordinates, got {}",
                d.dim()
            ));
        }
        let face = |axis: usize, high: bool| -> Result<FluidEdge, String> {
            self.edges.face(axis, high).copied().ok_or_else(|| {
                format!(
                    "physics.fluid.edges.{}: a 3D domain needs all six faces",
                    face_name(axis, high)
                )
            })
        };
        let mut faces = [[FluidEdge::Wall; 2]; D];
        for (axis, f) in faces.iter_mut().enumerate() {
            *f = [face(axis, false)?, face(axis, true)?];
        }
        for (axis, f) in faces.iter().enumerate() {
            let periodic = f.map(|e| e == FluidEdge::Periodic);
            if periodic[0] != periodic[1] {
                return Err(format!(
                    "physics.fluid.edges: {} and {} must both be periodic (axis {}) or both walls",
                    face_name(axis, false),
                    face_name(axis, true),
                    ["x", "y", "z"][axis]
                ));
            }
        }
        let params = self.params_in::<D>(case, dx);
        let periodic: [bool; D] = std::array::from_fn(|a| faces[a][0] == FluidEdge::Periodic);
        let n: [isize; D] = std::array::from_fn(|a| ((d.max[a] - d.min[a]) / dx).round() as isize);
        let seed = self.walls == FluidWalls::Seed;
        let layers = self.wall_layers(case) as isize;
        let l: [isize; D] = std::array::from_fn(|a| if periodic[a] { 0 } else { layers });
        // A wall particle beyond several faces (an edge or corner of the frame) takes the
        // velocity of the first of them in this order: the lid of a cavity (top) owns its corners.
        const PRIORITY: [(usize, bool); 6] = [
            (1, true),
            (1, false),
            (2, true),
            (2, false),
            (0, false),
            (0, true),
        ];
        let velocity = |e: FluidEdge| match e {
            FluidEdge::MovingWall(v) => std::array::from_fn(|a| v[a]),
            _ => [0.0; D],
        };
        // Obstacle sites deeper than `layers` cells inside the box see no fluid: left out
        // (the core [min + reach, max − reach) on every axis; `count_particles` counts the same).
        let reach = layers as f64 * dx;
        let obstacle_site = |c: &[f64; D]| {
            self.obstacles.iter().any(|o| {
                (0..D).all(|a| (o.min[a]..o.max[a]).contains(&c[a]))
                    && !(0..D).all(|a| (o.min[a] + reach..o.max[a] - reach).contains(&c[a]))
            })
        };
        let in_obstacle = |c: &[f64; D]| {
            self.obstacles
                .iter()
                .any(|o| (0..D).all(|a| (o.min[a]..o.max[a]).contains(&c[a])))
        };
        let mut pos: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
        let mut vel: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
        let mut kind = Vec::new();
        let mut idx: [isize; D] = std::array::from_fn(|a| -l[a]);
        'sites: loop {
            let beyond = |a: usize, high: bool| {
                if high {
                    idx[a] >= n[a]
                } else {
                    idx[a] < 0
                }
            };
            let outside = (0..D).filter(|&a| !(0..n[a]).contains(&idx[a])).count();
            let c: [f64; D] = std::array::from_fn(|a| d.min[a] + (idx[a] as f64 + 0.5) * dx);
            let keep = 'site: {
                if seed && outside >= 2 {
                    break 'site None; // the seed's walls have no corner particles
                }
                if outside == 0 {
                    if in_obstacle(&c) {
                        break 'site obstacle_site(&c).then_some(([0.0; D], false));
                    }
                    let in_region = self
                        .fluid_region
                        .is_none_or(|r| (0..D).all(|a| (r.min[a]..r.max[a]).contains(&c[a])));
                    // Outside the region: initially empty part of the domain.
                    break 'site in_region.then_some(([0.0; D], true));
                }
                let beyond_free = (0..D).any(|a| {
                    [false, true]
                        .into_iter()
                        .any(|h| beyond(a, h) && faces[a][h as usize] == FluidEdge::Free)
                });
                if beyond_free {
                    break 'site None;
                }
                let v = PRIORITY
                    .iter()
                    .find(|&&(a, h)| a < D && beyond(a, h))
                    .map_or([0.0; D], |&(a, h)| velocity(faces[a][h as usize]));
                Some((v, false))
            };
            if let Some((v, fluid)) = keep {
                for a in 0..D {
                    pos[a].push(c[a]);
                    vel[a].push(v[a]);
                }
                kind.push(if fluid {
                    ParticleKind::Fluid
                } else {
                    ParticleKind::Boundary
                });
            }
            // Next site: x fastest.
            for a in 0..D {
                idx[a] += 1;
                if idx[a] < n[a] + l[a] {
                    continue 'sites;
                }
                idx[a] = -l[a];
            }
            break;
        }
        if let Some(j) = self.initial_jitter {
            let fluid: Vec<bool> = kind.iter().map(|k| *k == ParticleKind::Fluid).collect();
            jitter_positions(&mut pos, &fluid, &d, dx, j);
        }
        let mut p = FluidProblem::lattice_in(pos, kind, params);
        p.vel = vel;
        p.periodicity = Periodic {
            axes: std::array::from_fn(|a| periodic[a].then_some((d.min[a], d.max[a] - d.min[a]))),
        };
        let open = |a: usize, high: bool| {
            matches!(
                faces[a][high as usize],
                FluidEdge::Periodic | FluidEdge::Free
            )
        };
        p.container = Some(Aabb {
            min: std::array::from_fn(|a| {
                if open(a, false) {
                    f64::NEG_INFINITY
                } else {
                    d.min[a]
                }
            }),
            max: std::array::from_fn(|a| {
                if open(a, true) {
                    f64::INFINITY
                } else {
                    d.max[a]
                }
            }),
        });
        let eos = match self.eos_stiffness {
            Some(b) => TaitEos {
                rho0: self.density,
                b,
                gamma: self.gamma,
                background: 0.0,
            },
            None => TaitEos::from_sound_speed(self.density, self.c0(), self.gamma),
        };
        match self.initial {
            FluidInitial::Rest => {}
            FluidInitial::Hydrostatic => {
                let (up, g) = self.vertical().ok_or_else(|| {
                    "physics.fluid.gravity: a hydrostatic start needs gravity along one axis"
                        .to_owned()
                })?;
                let dx = p.params.dx;
                let top = self.fluid_region.map_or(d.max[up], |r| r.max[up]);
                for i in 0..p.len() {
                    if p.kind[i] == ParticleKind::Fluid {
                        p.rho[i] = eos.density(self.density * g * (top - p.pos[up][i]));
                        // The particle fills its lattice cell: V = m/ρ = Δx^D. With m = ρ₀Δx^D
                        // the compressed density would shrink every volume by ρ₀/ρ and the
                        // column's weight would come out ≈ ρ₀gH(1 + 2δ₀) at the bottom
                        // (δ₀ = ρ/ρ₀ − 1 there).
                        p.mass[i] = (0..D).fold(p.rho[i], |m, _| m * dx);
                    }
                }
            }
            FluidInitial::TaylorGreen => {
                // The 2D vortex in the (x, y) plane; a 3D domain extrudes it along z (w = 0).
                let l = d.width();
                let u = self.reference_velocity;
                for i in 0..p.len() {
                    if p.kind[i] != ParticleKind::Fluid {
                        continue;
                    }
                    let a = 2.0 * PI * (p.pos[0][i] - d.min[0]) / l;
                    let b = 2.0 * PI * (p.pos[1][i] - d.min[1]) / l;
                    p.vel[0][i] = -u * a.cos() * b.sin();
                    p.vel[1][i] = u * a.sin() * b.cos();
                    let pr = -0.25 * self.density * u * u * ((2.0 * a).cos() + (2.0 * b).cos());
                    p.rho[i] = eos.density(pr);
                }
            }
            FluidInitial::Beltrami => {
                let l = d.width();
                for i in 0..p.len() {
                    if p.kind[i] != ParticleKind::Fluid {
                        continue;
                    }
                    let x: [f64; 3] =
                        std::array::from_fn(|a| if a < D { p.pos[a][i] - d.min[a] } else { 0.0 });
                    let (v, pr) = beltrami::state(
                        x,
                        0.0,
                        self.reference_velocity,
                        self.viscosity,
                        l,
                        self.density,
                    );
                    for a in 0..D {
                        p.vel[a][i] = v[a];
                    }
                    p.rho[i] = eos.density(pr);
                }
            }
        }
        p.validate().map_err(|e| format!("physics.fluid: {e}"))?;
        Ok(p)
    }

    /// The axis gravity points along and |g| (m/s²), when it has exactly one non-zero
    /// component and that one points towards the axis' low end (the hydrostatic start and
    /// score measure depth along it).
    pub fn vertical(&self) -> Option<(usize, f64)> {
        let g = self.gravity?;
        let mut nonzero = g.iter().enumerate().filter(|(_, v)| **v != 0.0);
        match (nonzero.next(), nonzero.next()) {
            (Some((a, &v)), None) if v < 0.0 => Some((a, -v)),
            _ => None,
        }
    }

    /// Gravity's components in D dimensions, m/s² (zero where the case gives none).
    pub fn gravity_in<const D: usize>(&self) -> [f64; D] {
        std::array::from_fn(|a| self.gravity.map_or(0.0, |g| g[a]))
    }
}
