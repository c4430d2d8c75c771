//! The Verlet scheme of DualSPHysics (Verlet 1967; Crespo et al. 2015, *Comput. Phys. Commun.*
//! 187:204–216, Eqs. 17–19): from the rates of state n — acceleration a^n and dρ/dt D^n, both
//! evaluated in **one** pass over the pairs, at the same instant —
//!
//! - x^{n+1} = x^n + Δt v^n + ½Δt² a^n,
//! - v^{n+1} = v^{n−1} + (Δt_{n−1} + Δt) a^n,  ρ^{n+1} = ρ^{n−1} + (Δt_{n−1} + Δt) D^n,
//!
//! (the three-level leap; Crespo et al. write 2Δt for a constant step, the sum keeps it centred
//! when Δt changes), and every [`EULER_EVERY`]-th step, and the first, the Euler step
//! v^{n+1} = v^n + Δt a^n, ρ^{n+1} = ρ^n + Δt D^n, which ties the even and odd levels
//! together (the leap alone lets them drift apart: its computational mode).
//!
//! Why it is here: the kick–drift–kick scheme advances ρ with the half-step velocity, so its
//! density rate needs its own pass over the pairs (`FluidSim::density_rate`); the Verlet
//! scheme's rates share one, which is what DualSPHysics' throughput figure is measured on.
//! Stability: for oscillations the leap is neutral for ωΔt ≤ 1 (half the symplectic scheme's
//! limit), the Euler steps pump a little energy (bounded: the oscillator test). A diffusive
//! term — δ-SPH density diffusion, laminar and artificial viscosity — must not be leapt over
//! at level n: that is Richardson's scheme, unstable at any Δt (u' = −μu gives a root
//! |λ| ≈ 1 + μΔt; the Re = 100 cavity with δ = 0.5 diverged within 20 steps). The fluid scene
//! therefore leaps with the diffusive rates of level n − 1 (Durran 2010, §3.3.2: an Euler step
//! of 2Δt for them, stable while the diffusion number stays below one): the fused loops keep
//! those parts apart (`Deriv::ad`, `Deriv::drho_d`).

use super::System;

/// Steps between Euler steps (Crespo et al. 2015: N_s = 40, DualSPHysics' default).
pub const EULER_EVERY: u64 = 40;

/// What the scheme remembers between steps: how many it took and the last Δt.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct History {
    steps: u64,
    dt_prev: f64,
}

impl History {
    /// Registers a step of `dt` and says how to take it: `Some(Δt_{n−1} + Δt)`, the span of the
    /// leap from level n − 1, or `None` for an Euler step from level n.
    pub fn next(&mut self, dt: f64) -> Option<f64> {
        let k = self.steps;
        let back = self.dt_prev;
        self.steps += 1;
        self.dt_prev = dt;
        (k % EULER_EVERY != 0).then_some(back + dt)
    }
}

pub fn step<S: System>(sys: &mut S, dt: f64) {
    sys.leap(dt);
    sys.eval();
}

#[cfg(test)]
mod tests {
    use super::super::tests_support::Oscillator;
    use super::super::Integrator;
    use super::*;

    #[test]
    fn history_leaps_between_euler_steps() {
        let mut h = History::default();
        assert_eq!(h.next(0.1), None, "the first step is an Euler step");
        assert_eq!(h.next(0.1), Some(0.2));
        assert_eq!(h.next(0.05), Some(0.15000000000000002));
        for k in 3..EULER_EVERY {
            assert!(h.next(0.05).is_some(), "step {k}");
        }
        assert_eq!(h.next(0.05), None, "step {EULER_EVERY} restarts");
    }

    /// x'' = −x: the error falls with Δt (first order at least: the Euler restarts are first
    /// order), and the energy is not conserved as with the symplectic scheme: a forward Euler
    /// step multiplies it by at most 1 + (ωΔt)², the leaps are neutral, so over N steps it
    /// grows, by less than (1 + (ωΔt)²)^(N/40) (measured ×2.5 against the bound ×12.1 at
    /// ωΔt = 0.05 over 4·10⁴ steps). In SPH the artificial viscosity and δ-SPH of the scenes
    /// it runs absorb that.
    #[test]
    fn verlet_converges_and_its_euler_steps_pump_oscillator_energy() {
        let err = |dt: f64| {
            let mut o = Oscillator::new();
            let n = (1.0 / dt).round() as usize;
            for _ in 0..n {
                Integrator::Verlet.step(&mut o, dt);
            }
            (o.x - 1f64.cos()).abs()
        };
        let (e1, e2) = (err(0.01), err(0.005));
        assert!(e1 < 5e-3 && e2 < e1 / 1.8, "errors {e1} {e2}");
        let (dt, n) = (0.05, 40_000);
        let mut o = Oscillator::new();
        for _ in 0..n {
            Integrator::Verlet.step(&mut o, dt);
        }
        let gain = (o.x * o.x + o.v * o.v) / 1.0;
        let predicted = (1.0 + dt * dt).powf(n as f64 / EULER_EVERY as f64);
        assert!(
            gain > 1.0 && gain < predicted,
            "gain {gain} vs bound {predicted}"
        );
    }
}
