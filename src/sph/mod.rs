//! SPH numerics: particles, kernels, neighbour search, physics terms, boundaries, integrators and
//! the run loop. Nothing here knows of async, HTTP or files.

pub mod boundary;
pub mod checkpoint;
pub mod fluid;
pub mod half_list;
pub mod heat;
pub mod integrate;
pub mod kernel;
pub mod neighbours;
pub mod observer;
pub mod physics;
pub mod runner;
pub mod snapshot;
#[cfg(test)]
pub(crate) mod test_rng;
