//! Weakly-compressible SPH fluid scene: parameters, the problem built from plain arrays, the plan
//! of terms chosen once before the loop, the step loop with residuals and divergence detection.
//!
//! Formulation (see `physics/` for each term with its paper and equation):
//! - density by summation (ρ_a = m_a Σ_b W_ab, volumes V_a = 1/Σ_b W_ab, Adami et al. 2013) or
//!   by the continuity equation (optionally with δ-SPH diffusion);
//! - Tait equation of state;
//! - momentum: pressure gradient (Hu & Adams inter-particle form or the symmetric form), Morris
//!   laminar viscosity, Monaghan artificial viscosity, body force, transport-velocity artificial
//!   stress;
//! - walls: Adami et al. (2012) dummy particles, or the seed's fixed particles plus reflection;
//!   periodic axes through [`Periodic`].
//!
//! Particle order inside the scene is fluid first, then walls; `id` maps back to the caller's
//! order, which snapshots keep.

mod compiled;
mod pairs;
mod run;
mod sim;

pub use compiled::Compiled;
pub use run::{FluidResiduals, RESIDUAL_NAMES};
pub use sim::{FluidSim, FluidState};

use crate::sph::boundary::seed_reflect::Aabb;
use crate::sph::integrate::timestep::TimeStepControl;
use crate::sph::integrate::Integrator;
use crate::sph::kernel::KernelKind;
use crate::sph::neighbours::Periodic;
use crate::sph::snapshot::ParticleKind;

/// How density is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DensityMode {
    /// ρ_a = m_a Σ_b W_ab over fluid and wall neighbours, self included (Adami et al. 2013, Eq. 4).
    Summation,
    /// dρ_a/dt = Σ_b m_b v_ab·∇_a W_ab, integrated in time (Monaghan 1992).
    Continuity,
}

/// Which discrete pressure gradient the momentum equation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureForm {
    /// Hu & Adams (2006) volume form with density-weighted inter-particle pressure.
    HuAdams,
    /// Monaghan (1992) symmetric form −Σ m_b (p_a/ρ_a² + p_b/ρ_b²)∇W.
    Symmetric,
}

/// The wall treatment of the boundary particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallMode {
    /// Adami, Hu & Adams (2012): extrapolated pressure, no-slip through mirrored velocity.
    Adami2012,
    /// The seed's scheme: fixed boundary particles whose density follows the continuity
    /// equation (so they push back through the EOS) with their prescribed velocity, plus the
    /// reflection of fluid particles crossing [`FluidProblem::container`] with restitution e.
    Seed { restitution: f64 },
}

/// Every tunable of the fluid solver. Units SI; per unit depth in 2D (masses kg/m, volumes m²).
#[derive(Debug, Clone, PartialEq)]
pub struct FluidParams<const D: usize = 2> {
    /// Reference density ρ₀, kg/m³. Default 1000.
    pub rho0: f64,
    /// Artificial sound speed c₀, m/s. Default 10 (10·U for U = 1 m/s).
    pub c0: f64,
    /// Tait exponent γ. Default 7.
    pub gamma: f64,
    /// Tait stiffness B, Pa; `None` gives B = ρ₀c₀²/γ. (The seed's B = 85000 is expressible;
    /// c₀ is then only used for Δt, δ-SPH and artificial viscosity and should match √(γB/ρ₀).)
    pub eos_b: Option<f64>,
    /// Background pressure X added to the EOS, Pa. Default 0. (Walls extrapolate the total
    /// pressure, so X cancels at walls as in the fluid.)
    pub background_pressure: f64,
    /// Kinematic viscosity ν, m²/s. Default 0 (no viscous pass).
    pub nu: f64,
    /// Body force per unit mass g, m/s². Default 0.
    pub gravity: [f64; D],
    /// Smoothing kernel. Default quintic spline.
    pub kernel: KernelKind,
    /// Smoothing length h, m.
    pub h: f64,
    /// Initial particle spacing Δx, m (sets nothing physical; used in checks and messages).
    pub dx: f64,
    pub density: DensityMode,
    pub pressure_form: PressureForm,
    /// Transport-velocity background pressure p_b, Pa (Adami et al. 2013); `None` = advect with v.
    pub transport_velocity: Option<f64>,
    /// Monaghan artificial-viscosity α; 0 = off. Default 0.
    pub artificial_viscosity: f64,
    /// δ-SPH coefficient δ (continuity density only); 0 = off. Default 0.
    pub delta_sph: f64,
    /// The fluid fills a closed rigid container, so its volume Σ m_a/ρ_a is fixed: after each
    /// step the continuity densities are rescaled by one common factor to keep it at its
    /// initial value (continuity density only). Default false.
    pub closed_volume: bool,
    /// Clamp the extrapolated Adami wall pressure at 0 (free-surface flows: a negative wall
    /// pressure near the surface pulls fluid into the wall). Default false.
    pub wall_pressure_floor: bool,
    /// Particle-shifting coefficient A of Lind et al. (2012), D = A·h·U·Δt; 0 = off. Default 0.
    pub shifting: f64,
    /// Within this distance of a container wall, in units of h, a shift towards the wall is
    /// dropped ([`crate::sph::physics::lind2012_shifting::bound_by_walls`]); 0 = never.
    /// Default [`crate::sph::physics::lind2012_shifting::WALL_NORMAL_REACH_OF_H`].
    pub shifting_wall_reach: f64,
    pub wall: WallMode,
    pub integrator: Integrator,
    pub time_step: TimeStepControl,
    /// Divergence bound on max |ρ/ρ₀ − 1|. Default 0.2.
    pub max_density_deviation: f64,
    /// Verlet skin s as a fraction of h: neighbour lists hold pairs within (support + s) and
    /// are rebuilt only once some fluid particle has moved more than s/2 since the last build
    /// (Verlet 1967). Pairs beyond the support add exact zeros, so results do not depend on s.
    /// 0 = rebuild every evaluation. Default 0.25.
    pub neighbour_skin: f64,
    /// Renumber particles in cell order at each neighbour rebuild (fluid and walls separately),
    /// so neighbours sit close in memory and lists come out sorted without a sort. Changes only
    /// the order of floating-point sums. Default true.
    pub reorder: bool,
    /// Evaluate each fluid–fluid pair once and apply it to both particles (half neighbour
    /// lists swept in stripes, [`crate::sph::half_list`]), rather than from each side. Needs
    /// particles in cell order (`reorder`); without it the gather loops run. Changes only the
    /// order of floating-point sums; results do not depend on the thread count either way.
    /// Default true.
    pub half_pairs: bool,
    /// Adami walls with a container: a fluid particle found outside the container after a
    /// drift is mirrored back inside with its normal velocity reversed (the seed's elastic
    /// reflection), and counted ([`FluidSim::wall_guard_reflections`]), instead of ending the
    /// run as a wall crossing. Near a lid's corners a particle can be driven through the wall
    /// by 10⁻⁶–10⁻⁴ m after 10⁴–10⁵ steps (docs/stability.md); the wall's pressure cannot push
    /// back a particle that is already past it. Default true.
    pub wall_guard: bool,
}

impl<const D: usize> Default for FluidParams<D> {
    fn default() -> Self {
        Self {
            rho0: 1000.0,
            c0: 10.0,
            gamma: 7.0,
            eos_b: None,
            background_pressure: 0.0,
            nu: 0.0,
            gravity: [0.0; D],
            kernel: KernelKind::Quintic,
            h: 0.02,
            dx: 0.02,
            density: DensityMode::Summation,
            pressure_form: PressureForm::HuAdams,
            transport_velocity: None,
            artificial_viscosity: 0.0,
            delta_sph: 0.0,
            closed_volume: false,
            wall_pressure_floor: false,
            shifting: 0.0,
            shifting_wall_reach: crate::sph::physics::lind2012_shifting::WALL_NORMAL_REACH_OF_H,
            wall: WallMode::Adami2012,
            integrator: Integrator::Symplectic,
            time_step: TimeStepControl::default(),
            max_density_deviation: 0.2,
            neighbour_skin: 0.25,
            reorder: true,
            half_pairs: true,
            wall_guard: true,
        }
    }
}

/// A parameter or input that cannot run, with the name of the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FluidError {
    #[error("{field}: {message}")]
    Invalid {
        field: &'static str,
        message: String,
    },
}

fn bad(field: &'static str, message: impl Into<String>) -> FluidError {
    FluidError::Invalid {
        field,
        message: message.into(),
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), FluidError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(
            field,
            format!("must be a positive finite number, got {v}"),
        ))
    }
}

fn non_negative(field: &'static str, v: f64) -> Result<(), FluidError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(field, format!("must be ≥ 0 and finite, got {v}")))
    }
}

impl<const D: usize> FluidParams<D> {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), FluidError> {
        positive("rho0", self.rho0)?;
        positive("c0", self.c0)?;
        positive("gamma", self.gamma)?;
        if let Some(b) = self.eos_b {
            positive("eos_b", b)?;
        }
        non_negative("background_pressure", self.background_pressure)?;
        non_negative("nu", self.nu)?;
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(bad("gravity", "must be finite"));
        }
        positive("h", self.h)?;
        positive("dx", self.dx)?;
        if self.h < 0.5 * self.dx || self.h > 4.0 * self.dx {
            return Err(bad(
                "h",
                format!("h/dx = {} outside [0.5, 4]", self.h / self.dx),
            ));
        }
        if let Some(pb) = self.transport_velocity {
            non_negative("transport_velocity", pb)?;
            if self.integrator != Integrator::Symplectic {
                return Err(bad(
                    "transport_velocity",
                    "the transport-velocity formulation needs the symplectic integrator",
                ));
            }
        }
        non_negative("artificial_viscosity", self.artificial_viscosity)?;
        non_negative("delta_sph", self.delta_sph)?;
        if self.delta_sph > 0.0 && self.density != DensityMode::Continuity {
            return Err(bad("delta_sph", "δ-SPH needs continuity density"));
        }
        if self.closed_volume && self.density != DensityMode::Continuity {
            return Err(bad(
                "closed_volume",
                "the volume constraint applies to continuity density",
            ));
        }
        non_negative("shifting", self.shifting)?;
        non_negative("shifting_wall_reach", self.shifting_wall_reach)?;
        if self.integrator == Integrator::Verlet && self.density != DensityMode::Continuity {
            return Err(bad(
                "integrator",
                "the Verlet scheme needs continuity density (its fused pass is what lags the diffusive terms)",
            ));
        }
        if self.shifting > 0.0 && self.integrator == Integrator::PredictorCorrector {
            return Err(bad(
                "shifting",
                "particle shifting is applied by the symplectic and Verlet schemes only",
            ));
        }
        if let WallMode::Seed { restitution } = self.wall {
            if !(0.0..=1.0).contains(&restitution) {
                return Err(bad("wall.restitution", "must lie in [0, 1]"));
            }
        }
        let ts = &self.time_step;
        positive("time_step.cfl", ts.cfl)?;
        positive("time_step.viscous", ts.viscous)?;
        positive("time_step.force", ts.force)?;
        if let Some(f) = ts.fixed {
            positive("time_step.fixed", f)?;
        }
        positive("max_density_deviation", self.max_density_deviation)?;
        non_negative("neighbour_skin", self.neighbour_skin)?;
        if self.neighbour_skin > 2.0 {
            return Err(bad(
                "neighbour_skin",
                format!("{} h is more than 2 h", self.neighbour_skin),
            ));
        }
        Ok(())
    }
}

/// Which terms a run evaluates, fixed before the first step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    pub summation_density: bool,
    pub viscosity: bool,
    pub artificial_viscosity: bool,
    pub delta_sph: bool,
    pub transport_velocity: bool,
    pub gravity: bool,
    pub adami_walls: bool,
    pub reflect: bool,
    /// Mirror particles found outside the container back in (Adami walls, [`FluidParams::wall_guard`]).
    pub wall_guard: bool,
    pub shifting: bool,
    /// Keep the fluid volume fixed ([`FluidParams::closed_volume`]).
    pub closed_volume: bool,
    /// Each evaluation also yields dρ/dt of its state (the Verlet scheme with continuity
    /// density; fused into the momentum traversal where the half lists hold).
    pub verlet_density: bool,
}

impl Plan {
    pub fn from_params<const D: usize>(
        p: &FluidParams<D>,
        has_walls: bool,
        has_container: bool,
    ) -> Self {
        Self {
            summation_density: p.density == DensityMode::Summation,
            viscosity: p.nu > 0.0,
            artificial_viscosity: p.artificial_viscosity > 0.0,
            delta_sph: p.delta_sph > 0.0 && p.density == DensityMode::Continuity,
            transport_velocity: p.transport_velocity.is_some(),
            gravity: p.gravity.iter().any(|&g| g != 0.0),
            adami_walls: has_walls && p.wall == WallMode::Adami2012,
            reflect: has_container && matches!(p.wall, WallMode::Seed { .. }),
            wall_guard: has_container && has_walls && p.wall == WallMode::Adami2012 && p.wall_guard,
            shifting: p.shifting > 0.0,
            closed_volume: p.closed_volume && p.density == DensityMode::Continuity,
            verlet_density: p.integrator == Integrator::Verlet
                && p.density == DensityMode::Continuity,
        }
    }

    /// The same scheme with every optional term of the pair loops switched on — viscosity,
    /// artificial viscosity, transport velocity, shifting, gravity, and δ-SPH with continuity
    /// density. With the scene's zero coefficients the extra terms add exact zeros, so results
    /// are bit-identical to the planned path: this is the all-terms baseline the plan is
    /// benchmarked (`tait bench plan`) and tested against.
    pub fn all_terms(self) -> Self {
        Self {
            viscosity: true,
            artificial_viscosity: true,
            delta_sph: !self.summation_density,
            transport_velocity: true,
            gravity: true,
            shifting: true,
            ..self
        }
    }

    /// A one-line description for [`RunInfo::method`](crate::sph::observer::RunInfo).
    pub fn describe<const D: usize>(&self, p: &FluidParams<D>) -> String {
        let mut s = format!(
            "WCSPH ({}, {}, {} kernel h/dx={:.2}",
            if self.summation_density {
                "summation density"
            } else {
                "continuity"
            },
            p.integrator.name(),
            p.kernel.name(),
            p.h / p.dx
        );
        if self.viscosity {
            s.push_str(", viscosity");
        }
        if self.gravity {
            s.push_str(", body force");
        }
        if self.transport_velocity {
            s.push_str(", transport velocity");
        }
        if self.delta_sph {
            s.push_str(", δ-SPH");
        }
        if self.artificial_viscosity {
            s.push_str(", artificial viscosity");
        }
        if self.shifting {
            s.push_str(", particle shifting");
        }
        if self.closed_volume {
            s.push_str(", fixed fluid volume");
        }
        if self.adami_walls {
            s.push_str(", Adami walls");
        }
        if self.reflect {
            s.push_str(", seed walls with reflection");
        }
        s.push(')');
        s
    }
}

/// A fluid scene as plain arrays (caller's order, any mix of fluid and boundary particles), in
/// D = 2 or 3 dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct FluidProblem<const D: usize = 2> {
    /// Positions by axis (`pos[0]` x, `pos[1]` y, `pos[2]` z), m.
    pub pos: [Vec<f64>; D],
    /// Initial velocities of fluid particles; the prescribed velocity of boundary particles,
    /// by axis, m/s.
    pub vel: [Vec<f64>; D],
    /// Masses, kg (per unit depth in 2D: ρ₀·Δx² for a square lattice, ρ₀·Δx³ for a cubic one).
    pub mass: Vec<f64>,
    /// Initial densities, kg/m³ (ignored with summation density).
    pub rho: Vec<f64>,
    pub kind: Vec<ParticleKind>,
    pub params: FluidParams<D>,
    pub periodicity: Periodic<D>,
    /// The box fluid particles must stay in: leaving it is a wall crossing (diverged) with
    /// Adami walls, and triggers the reflection with seed walls. `None` = no check.
    pub container: Option<Aabb<D>>,
    /// The box particles must not leave (escape = diverged); non-periodic axes only.
    /// `None` = the initial bounding box grown by 10 support radii.
    pub domain: Option<Aabb<D>>,
}

impl FluidProblem<2> {
    /// A 2D problem with every particle at rest at density ρ₀ and mass ρ₀·Δx² (Δx = `params.dx`).
    pub fn lattice(x: Vec<f64>, y: Vec<f64>, kind: Vec<ParticleKind>, params: FluidParams) -> Self {
        Self::lattice_in([x, y], kind, params)
    }
}

impl<const D: usize> FluidProblem<D> {
    /// A problem with every particle at rest at density ρ₀ and mass ρ₀·Δx^D (Δx = `params.dx`).
    pub fn lattice_in(pos: [Vec<f64>; D], kind: Vec<ParticleKind>, params: FluidParams<D>) -> Self {
        let n = pos[0].len();
        // ρ₀·Δx·Δx(·Δx), multiplied in that order (as the 2D lattice always was).
        let m = (0..D).fold(params.rho0, |m, _| m * params.dx);
        Self {
            vel: std::array::from_fn(|_| vec![0.0; n]),
            mass: vec![m; n],
            rho: vec![params.rho0; n],
            pos,
            kind,
            params,
            periodicity: Periodic::NONE,
            container: None,
            domain: None,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos[0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks lengths, finiteness and the parameters.
    pub fn validate(&self) -> Result<(), FluidError> {
        const POS: [&str; 3] = ["x", "y", "z"];
        const VEL: [&str; 3] = ["vx", "vy", "vz"];
        if !(D == 2 || D == 3) {
            return Err(bad(
                "pos",
                format!("{D} dimensions; only 2 and 3 are supported"),
            ));
        }
        self.params.validate()?;
        let n = self.len();
        let lens = (1..D)
            .map(|i| (POS[i], self.pos[i].len()))
            .chain((0..D).map(|i| (VEL[i], self.vel[i].len())))
            .chain([
                ("mass", self.mass.len()),
                ("rho", self.rho.len()),
                ("kind", self.kind.len()),
            ]);
        for (name, len) in lens {
            if len != n {
                return Err(bad(name, format!("has {len} entries, x has {n}")));
            }
        }
        if !self.kind.contains(&ParticleKind::Fluid) {
            return Err(bad("kind", "no fluid particle"));
        }
        let arrays = (0..D)
            .map(|i| (POS[i], &self.pos[i]))
            .chain((0..D).map(|i| (VEL[i], &self.vel[i])));
        for (name, v) in arrays {
            if let Some(i) = v.iter().position(|a| !a.is_finite()) {
                return Err(bad(name, format!("particle {i} is not finite")));
            }
        }
        if let Some(i) = self.mass.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
            return Err(bad("mass", format!("particle {i} has a non-positive mass")));
        }
        if let Some(i) = self.rho.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
            return Err(bad(
                "rho",
                format!("particle {i} has a non-positive density"),
            ));
        }
        const AXES: [&str; 3] = ["periodicity.x", "periodicity.y", "periodicity.z"];
        for (axis, p) in AXES.iter().zip(self.periodicity.axes.iter()) {
            if let Some((m, l)) = *p {
                if !(m.is_finite() && l.is_finite() && l > 0.0) {
                    return Err(bad(axis, "needs a finite minimum and a positive length"));
                }
                let support = self.params.kernel.support() * self.params.h;
                if l < 2.0 * support {
                    return Err(bad(
                        axis,
                        format!("period {l} m shorter than two kernel supports"),
                    ));
                }
            }
        }
        Ok(())
    }
}
