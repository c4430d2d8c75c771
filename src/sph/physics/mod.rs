//! Physics terms, one file per term, each citing the paper and equation it implements.

pub mod adami2013_transport_velocity;
pub mod cleary1999_conduction;
pub mod continuity;
pub mod delta_sph;
pub mod lind2012_shifting;
pub mod monaghan_artificial_viscosity;
pub mod morris1997_viscosity;
pub mod pressure;
pub mod tait_eos;
