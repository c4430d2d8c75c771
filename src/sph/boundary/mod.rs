//! Boundary treatments.

pub mod antisymmetric_ghosts;
