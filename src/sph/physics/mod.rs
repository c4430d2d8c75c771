//! Physics terms, one file per method and paper. Each file holds the pair (or per-particle)
//! formula as small `#[inline]` functions; the scene's fused gather loop calls the ones its plan
//! selects.

pub mod adami2013_transport_velocity;
pub mod continuity;
pub mod delta_sph;
pub mod monaghan_artificial_viscosity;
pub mod morris1997_viscosity;
pub mod pressure;
pub mod tait_eos;
