//! Time integration. A scene implements [`System`]; the schemes only order its stages.

pub mod predictor_corrector;
pub mod symplectic;
pub mod timestep;
pub mod verlet;

/// The stages a time integrator needs from a particle system. Only moving particles are
/// integrated; fixed boundary particles are never touched.
pub trait System {
    /// Evaluates accelerations (and dρ/dt) from the current state.
    fn eval(&mut self);
    /// v += Δt·a (and ρ += Δt·dρ/dt when density is integrated).
    fn kick(&mut self, dt: f64);
    /// x += Δt·ṽ, where ṽ is the advection velocity (v, or the transport velocity).
    fn drift(&mut self, dt: f64);
    /// Remembers the current x, v, ρ as the step's start state.
    fn save(&mut self);
    /// Midpoint update from the saved start state: x = x₀ + Δt·ṽ, v = v₀ + Δt·a,
    /// ρ = ρ₀ + Δt·dρ/dt, with ṽ, a and dρ/dt those of the current (midpoint) state.
    fn midpoint(&mut self, dt: f64);
    /// One step of the Verlet scheme ([`verlet`]) from the current state and its rates: the
    /// system keeps its [`verlet::History`] and the previous level's v and ρ.
    fn leap(&mut self, dt: f64);
}

/// Which scheme a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Kick–drift–kick velocity Verlet, one force evaluation per step ([`symplectic`]).
    #[default]
    Symplectic,
    /// Explicit midpoint predictor–corrector, two evaluations per step ([`predictor_corrector`]).
    PredictorCorrector,
    /// DualSPHysics' Verlet scheme, one evaluation per step holding every rate ([`verlet`]).
    Verlet,
}

impl Integrator {
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Symplectic => "symplectic kick-drift-kick",
            Integrator::PredictorCorrector => "midpoint predictor-corrector",
            Integrator::Verlet => "Verlet (Euler every 40)",
        }
    }

    /// Advances `sys` by `dt`. On entry the derivatives of the current state must be evaluated;
    /// on exit they are evaluated for the new state.
    pub fn step<S: System>(self, sys: &mut S, dt: f64) {
        match self {
            Integrator::Symplectic => symplectic::step(sys, dt),
            Integrator::PredictorCorrector => predictor_corrector::step(sys, dt),
            Integrator::Verlet => verlet::step(sys, dt),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests_support {
    /// x'' = −x from x = 1, v = 0.
    pub struct Oscillator {
        pub x: f64,
        pub v: f64,
        a: f64,
        x0: f64,
        v0: f64,
        v_prev: f64,
        history: super::verlet::History,
    }
    impl Oscillator {
        pub fn new() -> Self {
            Self {
                x: 1.0,
                v: 0.0,
                a: -1.0,
                x0: 1.0,
                v0: 0.0,
                v_prev: 0.0,
                history: Default::default(),
            }
        }
    }
    impl super::System for Oscillator {
        fn eval(&mut self) {
            self.a = -self.x;
        }
        fn kick(&mut self, dt: f64) {
            self.v += dt * self.a;
        }
        fn drift(&mut self, dt: f64) {
            self.x += dt * self.v;
        }
        fn save(&mut self) {
            self.x0 = self.x;
            self.v0 = self.v;
        }
        fn midpoint(&mut self, dt: f64) {
            self.x = self.x0 + dt * self.v;
            self.v = self.v0 + dt * self.a;
        }
        fn leap(&mut self, dt: f64) {
            let back = self.history.next(dt);
            let v = self.v;
            self.x += dt * v + 0.5 * dt * dt * self.a;
            self.v = match back {
                Some(span) => self.v_prev + span * self.a,
                None => v + dt * self.a,
            };
            self.v_prev = v;
        }
    }
}
