//! Kick–drift–kick velocity Verlet (Verlet 1967; in SPH e.g. Adami, Hu & Adams 2013, §2.4):
//! v^{n+½} = v^n + ½Δt a^n, x^{n+1} = x^n + Δt ṽ^{n+½}, a^{n+1} = a(x^{n+1}, v^{n+½}),
//! v^{n+1} = v^{n+½} + ½Δt a^{n+1}. Second order, symplectic for conservative forces, one force
//! evaluation per step.

use super::System;

pub fn step<S: System>(sys: &mut S, dt: f64) {
    sys.kick(0.5 * dt);
    sys.drift(dt);
    sys.eval();
    sys.kick(0.5 * dt);
}

#[cfg(test)]
mod tests {
    use super::super::tests_support::Oscillator;
    use super::super::Integrator;

    #[test]
    fn symplectic_is_second_order_and_bounds_oscillator_energy() {
        let err = |dt: f64| {
            let mut o = Oscillator::new();
            let n = (1.0 / dt).round() as usize;
            for _ in 0..n {
                Integrator::Symplectic.step(&mut o, dt);
            }
            (o.x - 1f64.cos()).abs()
        };
        let ratio = err(0.01) / err(0.005);
        assert!((ratio - 4.0).abs() < 0.2, "ratio {ratio}");
        let mut o = Oscillator::new();
        for _ in 0..100_000 {
            Integrator::Symplectic.step(&mut o, 0.1);
        }
        let e = 0.5 * (o.x * o.x + o.v * o.v);
        assert!((e - 0.5).abs() < 0.01, "energy {e}");
    }
}
