//! Adaptive time step (Morris et al. 1997, Eqs. 17–18; Adami et al. 2012, §3.3):
//! Δt = min(C_cfl h/(c₀ + |v|max), C_visc h²/ν, C_force √(h/|a|max)), h in m, c₀ and v in m/s,
//! ν in m²/s, a in m/s². Default coefficients 0.25, 0.125, 0.25.

/// Coefficients of the three limits and an optional fixed step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStepControl {
    /// CFL coefficient (default 0.25).
    pub cfl: f64,
    /// Viscous coefficient (default 0.125).
    pub viscous: f64,
    /// Body-force coefficient (default 0.25).
    pub force: f64,
    /// A fixed Δt, s, used instead of the adaptive one (still reported against the limits).
    pub fixed: Option<f64>,
}

impl Default for TimeStepControl {
    fn default() -> Self {
        Self {
            cfl: 0.25,
            viscous: 0.125,
            force: 0.25,
            fixed: None,
        }
    }
}

/// Which limit set the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DtLimit {
    Cfl,
    Viscous,
    Force,
    Fixed,
    /// Shortened to land on an output time.
    Output,
    /// Shortened to land on the end time.
    End,
}

impl DtLimit {
    pub fn as_str(self) -> &'static str {
        match self {
            DtLimit::Cfl => "cfl",
            DtLimit::Viscous => "viscous",
            DtLimit::Force => "force",
            DtLimit::Fixed => "fixed",
            DtLimit::Output => "output",
            DtLimit::End => "end",
        }
    }
}

/// The stable step and the active limit. `nu` = 0 or `a_max` = 0 disable those limits.
pub fn choose(
    ctl: &TimeStepControl,
    h: f64,
    c0: f64,
    v_max: f64,
    nu: f64,
    a_max: f64,
) -> (f64, DtLimit) {
    let mut dt = ctl.cfl * h / (c0 + v_max);
    let mut lim = DtLimit::Cfl;
    if nu > 0.0 {
        let d = ctl.viscous * h * h / nu;
        if d < dt {
            dt = d;
            lim = DtLimit::Viscous;
        }
    }
    if a_max > 0.0 && a_max.is_finite() {
        let d = ctl.force * (h / a_max).sqrt();
        if d < dt {
            dt = d;
            lim = DtLimit::Force;
        }
    }
    if let Some(f) = ctl.fixed {
        return (f, DtLimit::Fixed);
    }
    (dt, lim)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_step_reports_the_smallest_limit() {
        let c = TimeStepControl::default();
        let (dt, l) = choose(&c, 0.02, 10.0, 1.0, 0.01, 0.0);
        assert_eq!(l, DtLimit::Cfl);
        assert!((dt - 0.25 * 0.02 / 11.0).abs() < 1e-15);
        let (_, l) = choose(&c, 0.02, 10.0, 1.0, 1.0, 0.0);
        assert_eq!(l, DtLimit::Viscous);
        let (_, l) = choose(&c, 0.02, 10.0, 1.0, 0.0, 1e6);
        assert_eq!(l, DtLimit::Force);
    }
}
