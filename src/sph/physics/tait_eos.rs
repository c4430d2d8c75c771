//! Tait equation of state (Batchelor 1967; Monaghan 1994, Eq. 3.3 for WCSPH):
//! p = B[(ρ/ρ₀)^γ − 1] (Pa), B = ρ₀c₀²/γ (Pa) from the artificial sound speed c₀ (m/s).
//!
//! With γ = 1 this is the linear law p = c₀²(ρ − ρ₀) of Adami, Hu & Adams (2013, Eq. 10).
//! An optional background pressure X (Pa) is added, p = B[(ρ/ρ₀)^γ − 1] + X (Adami et al.
//! 2013, Eq. 10; Morris et al. 1997): it keeps pressures positive where a flow has suction and
//! so suppresses the tensile instability (used for Taylor–Green).

/// The equation of state of one fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaitEos {
    /// Reference density ρ₀, kg/m³.
    pub rho0: f64,
    /// Stiffness B, Pa.
    pub b: f64,
    /// Exponent γ (7 for water, 1 for the linear law).
    pub gamma: f64,
    /// Background pressure X, Pa (0 unless a case asks for it).
    pub background: f64,
}

impl TaitEos {
    /// The law with B = ρ₀c₀²/γ.
    pub fn from_sound_speed(rho0: f64, c0: f64, gamma: f64) -> Self {
        Self {
            rho0,
            b: rho0 * c0 * c0 / gamma,
            gamma,
            background: 0.0,
        }
    }

    /// Pressure p(ρ), Pa.
    #[inline]
    pub fn pressure(&self, rho: f64) -> f64 {
        let r = rho / self.rho0;
        let p = if self.gamma == 1.0 {
            self.b * (r - 1.0)
        } else if self.gamma == 7.0 {
            let r2 = r * r;
            self.b * (r2 * r2 * r2 * r - 1.0)
        } else {
            self.b * (r.powf(self.gamma) - 1.0)
        };
        p + self.background
    }

    /// Inverse law ρ(p), kg/m³, used to give wall particles a density (Adami et al. 2012,
    /// Eq. 28). Pressures below −B (tension beyond vacuum) clamp to a small positive density.
    #[inline]
    pub fn density(&self, p: f64) -> f64 {
        let s = ((p - self.background) / self.b + 1.0).max(1e-6);
        if self.gamma == 1.0 {
            self.rho0 * s
        } else {
            self.rho0 * s.powf(1.0 / self.gamma)
        }
    }

    /// Speed of sound at density ρ, m/s: c² = dp/dρ = γB/ρ₀ (ρ/ρ₀)^(γ−1).
    pub fn sound_speed(&self, rho: f64) -> f64 {
        (self.gamma * self.b / self.rho0 * (rho / self.rho0).powf(self.gamma - 1.0)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tait_inverse_recovers_density_and_sound_speed_matches_c0() {
        let eos = TaitEos::from_sound_speed(1000.0, 20.0, 7.0);
        for rho in [990.0, 1000.0, 1013.0] {
            assert!((eos.density(eos.pressure(rho)) - rho).abs() < 1e-9);
        }
        assert!((eos.sound_speed(1000.0) - 20.0).abs() < 1e-12);
        assert_eq!(eos.pressure(1000.0), 0.0);
        let lin = TaitEos::from_sound_speed(1.0, 10.0, 1.0);
        assert!((lin.pressure(1.01) - 1.0).abs() < 1e-12);
    }
}
