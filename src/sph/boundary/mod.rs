//! Boundary treatments. Periodic axes are handled through
//! [`Periodicity`](crate::sph::neighbours::Periodicity).

pub mod adami2012_wall;
pub mod antisymmetric_ghosts;
pub mod seed_reflect;
