//! Where the fluid solver's machine code is generated: once, in this crate, for D = 2 and 3.
//!
//! A generic function is compiled again in every crate that calls it (release builds do not
//! share generic instances across crates), and one fluid step monomorphises the pair loops
//! hundreds of times (kernel × terms × wall/periodic specialisations). Were `FluidSim<D>`'s
//! public entry points generic, each test, bench and example that builds or steps a scene would
//! compile the whole solver again — minutes of release compilation per crate. So the entry points
//! that reach the pair loops ([`FluidSim::new`], the [`Scheme`](crate::sph::runner::Scheme) steps
//! and residuals, [`FluidSim::restore_state`], [`FluidSim::configure_residuals`],
//! [`FluidSim::use_all_terms`]) are thin generic
//! shims over [`Compiled`], whose impls are concrete (`FluidSim<2>`, `FluidSim<3>`): their code,
//! and the generic solver under it, is generated here, and a caller links it.

use super::sim::FluidSim;
use super::{FluidError, FluidProblem, FluidState};

mod sealed {
    /// Only this module implements [`super::Compiled`].
    pub trait Sealed {}
}

/// The dimensions the fluid solver is compiled for: implemented for `FluidSim<2>` and
/// `FluidSim<3>` only. Code generic over D that builds or steps a scene states
/// `where FluidSim<D>: Compiled<D>`; the methods are the shims' targets, not an API.
pub trait Compiled<const D: usize>: sealed::Sealed + Sized {
    #[doc(hidden)]
    fn compiled_new(problem: FluidProblem<D>) -> Result<Self, FluidError>;
    #[doc(hidden)]
    fn compiled_eval(&mut self);
    #[doc(hidden)]
    fn compiled_advance(&mut self, dt: f64) -> Result<(), String>;
    #[doc(hidden)]
    fn compiled_residuals(&mut self) -> &[f64];
    #[doc(hidden)]
    fn compiled_configure_residuals(&mut self, every: u64, u_ref: f64);
    #[doc(hidden)]
    fn compiled_restore(&mut self, state: FluidState) -> Result<(), String>;
}

/// Concrete impls for each compiled dimension; each forwards to the generic body.
macro_rules! compile_for {
    ($($d:literal),+) => {$(
        impl sealed::Sealed for FluidSim<$d> {}

        impl Compiled<$d> for FluidSim<$d> {
            fn compiled_new(problem: FluidProblem<$d>) -> Result<Self, FluidError> {
                Self::build(problem)
            }
            fn compiled_eval(&mut self) {
                crate::sph::integrate::System::eval(self)
            }
            fn compiled_advance(&mut self, dt: f64) -> Result<(), String> {
                self.advance_in(dt)
            }
            fn compiled_residuals(&mut self) -> &[f64] {
                self.residuals_in()
            }
            fn compiled_configure_residuals(&mut self, every: u64, u_ref: f64) {
                self.configure_residuals_in(every, u_ref)
            }
            fn compiled_restore(&mut self, state: FluidState) -> Result<(), String> {
                self.restore_in(state)
            }
        }
    )+};
}

compile_for!(2, 3);
