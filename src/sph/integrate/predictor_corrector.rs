//! Explicit midpoint predictor–corrector (Monaghan 1989; Morris et al. 1997, §3.3): predict
//! x^{n+½} = x^n + ½Δt ṽ^n, v^{n+½} = v^n + ½Δt a^n; evaluate a^{n+½}; correct
//! x^{n+1} = x^n + Δt ṽ^{n+½}, v^{n+1} = v^n + Δt a^{n+½}. Second order, two evaluations a step.

use super::System;

pub fn step<S: System>(sys: &mut S, dt: f64) {
    sys.save();
    sys.drift(0.5 * dt);
    sys.kick(0.5 * dt);
    sys.eval();
    sys.midpoint(dt);
    sys.eval();
}

#[cfg(test)]
mod tests {
    use super::super::tests_support::Oscillator;
    use super::super::Integrator;

    #[test]
    fn predictor_corrector_is_second_order() {
        let err = |dt: f64| {
            let mut o = Oscillator::new();
            let n = (1.0 / dt).round() as usize;
            for _ in 0..n {
                Integrator::PredictorCorrector.step(&mut o, dt);
            }
            (o.x - 1f64.cos()).abs()
        };
        let ratio = err(0.01) / err(0.005);
        assert!((ratio - 4.0).abs() < 0.3, "ratio {ratio}");
    }
}
