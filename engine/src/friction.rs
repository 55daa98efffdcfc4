//! Engine friction (SPEC E8): the Heywood FMEP correlation, one pure function for the engine
//! model and for every controller that needs the engine's friction (the ECM's pedal demand,
//! the HSC's coast torque).
//!
//! ```text
//! FMEP [bar] = c0 + c1 (N/1000) + c2 (N/1000)^2
//! T_f [Nm]   = FMEP * 1e5 * V_d / (4 pi)
//! ```

use std::f64::consts::PI;

use plant_core::params::{check_finite, check_non_negative};
use plant_core::ParamError;

pub use crate::params::FrictionParams;

/// Checks the Heywood coefficients (`c0 >= 0`, the speed terms finite); paths relative to the
/// engine file.
pub fn validate(c: &FrictionParams) -> Result<(), ParamError> {
    check_non_negative("friction.fmep_c0_bar", c.fmep_c0_bar)?;
    check_finite("friction.fmep_c1_bar_per_krpm", c.fmep_c1_bar_per_krpm)?;
    check_finite("friction.fmep_c2_bar_per_krpm2", c.fmep_c2_bar_per_krpm2)?;
    Ok(())
}

/// Friction torque per bar of FMEP of an engine with displacement `displacement_m3` (m3),
/// Nm/bar: `1e5 V_d / (4 pi)` (one bar over the four strokes of a cycle).
#[inline]
pub fn nm_per_bar(displacement_m3: f64) -> f64 {
    1e5 * displacement_m3 / (4.0 * PI)
}

/// Friction torque T_f(N) >= 0 of (E8), Nm, at engine speed `n_rpm` (rpm) with the Heywood
/// coefficients `c` and the torque per bar `nm_per_bar` ([`nm_per_bar`]).
///
/// A negative speed is taken as 0 (the engine does not turn backwards) and a negative FMEP
/// (only possible with negative coefficients) as 0, so the friction never drives the shaft.
#[inline]
pub fn friction_torque(c: &FrictionParams, nm_per_bar: f64, n_rpm: f64) -> f64 {
    let k = n_rpm.max(0.0) / 1000.0;
    ((c.fmep_c0_bar + c.fmep_c1_bar_per_krpm * k + c.fmep_c2_bar_per_krpm2 * k * k) * nm_per_bar)
        .max(0.0)
}

/// The (E8) friction of one engine: its coefficients and torque per bar, ready to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub struct Friction {
    coefficients: FrictionParams,
    nm_per_bar: f64,
}

impl Friction {
    /// The friction of an engine with Heywood coefficients `c` and displacement
    /// `displacement_m3` (m3).
    pub fn new(c: &FrictionParams, displacement_m3: f64) -> Self {
        Friction {
            coefficients: c.clone(),
            nm_per_bar: nm_per_bar(displacement_m3),
        }
    }

    /// Friction torque T_f(N) >= 0, Nm, at `n_rpm` (rpm): [`friction_torque`].
    #[inline]
    pub fn torque(&self, n_rpm: f64) -> f64 {
        friction_torque(&self.coefficients, self.nm_per_bar, n_rpm)
    }

    /// The Heywood coefficients.
    pub fn coefficients(&self) -> &FrictionParams {
        &self.coefficients
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heywood_by_hand() {
        let c = FrictionParams {
            fmep_c0_bar: 0.97,
            fmep_c1_bar_per_krpm: 0.15,
            fmep_c2_bar_per_krpm2: 0.05,
        };
        let f = Friction::new(&c, 0.002384);
        let fmep = 0.97 + 0.15 * 3.0 + 0.05 * 9.0;
        assert!((f.torque(3000.0) - fmep * 1e5 * 0.002384 / (4.0 * PI)).abs() < 1e-12);
        assert_eq!(f.torque(-100.0), f.torque(0.0));
        let negative = FrictionParams {
            fmep_c0_bar: -1.0,
            ..c
        };
        assert_eq!(friction_torque(&negative, 1.0, 0.0), 0.0);
    }
}
