//! Tait: a service that runs Smoothed Particle Hydrodynamics simulations.
//!
//! Layers, dependencies pointing down only:
//! `sph` (numerics) ← `io` (files) ← `cases` (case format) ← `run` (case → results folder)
//! ← `cli` / `service`.

pub mod cases;
#[cfg(feature = "cli")]
pub mod cli;
pub mod io;
pub mod run;
#[cfg(feature = "service")]
pub mod service;
pub mod sph;
