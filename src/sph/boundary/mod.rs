//! Boundary conditions: wall particles and their treatments, periodic handling through
//! [`Periodicity`](crate::sph::neighbours::Periodicity).

pub mod adami2012_wall;
pub mod seed_reflect;
