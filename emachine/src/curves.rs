//! The torque curves of (M1) as a pure function of a parameter view, for the machine model and
//! for the controllers that know the machine (the MCU's saturation, the HSC's limits).
//!
//! ```text
//! N_v   = |N| max(1, V_ref / max(V_dc, MIN_CURVE_VOLTAGE_V))
//! x     = clamp((T_w - derate_start) / (derate_end - derate_start), 0, 1)
//! T_max = (1 - x) peak_motoring(N_v)   + x continuous_motoring(N_v),  0 above max_speed_rpm
//! T_min = (1 - x) peak_generating(N_v) + x continuous_generating(N_v)
//! ```

// Parameter fields carry the unit-suffixed keys of the reference files (`derate_start_degC`).
#![allow(non_snake_case)]

use plant_core::params::{check_finite, check_positive, check_torque_curve};
use plant_core::units::{RPM_PER_RAD_S, ZERO_CELSIUS_K};
use plant_core::{ParamError, Table1D};
use serde::{Deserialize, Serialize};

/// Smallest voltage, V, used in the field-weakening ratio `V_ref / V_dc`.
///
/// SPEC M1 defines the curves only where the MCU lets the machine deliver torque (`V_dc >=
/// mcu.dc_voltage_min_V`) and says nothing below; the floor keeps the ratio finite there, so
/// at `V_dc <= 1 V` the curves are read at `|N| V_ref / 1 V` (their last speed point except
/// within a few rpm of standstill, where they still hold their low-speed torque).
pub const MIN_CURVE_VOLTAGE_V: f64 = 1.0;

/// The derating temperatures of `emachine.thermal` (M1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DerateParams {
    /// Winding temperature where the limits start falling to the continuous curves, degC.
    pub derate_start_degC: f64,
    /// Winding temperature where the limits reach the continuous curves, degC (> start).
    pub derate_end_degC: f64,
}

/// What (M1) reads of `emachine.json`: the view a controller deserializes from the file
/// (other fields are ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurveParams {
    /// Motoring limit 0 above this speed, rpm.
    pub max_speed_rpm: f64,
    /// Upper torque limit vs speed (rpm) -> Nm (>= 0).
    pub peak_torque_motoring: Table1D,
    /// Lower torque limit vs speed (rpm) -> Nm (<= 0).
    pub peak_torque_generating: Table1D,
    /// Upper limit when hot, speed (rpm) -> Nm (>= 0).
    pub continuous_torque_motoring: Table1D,
    /// Lower limit when hot, speed (rpm) -> Nm (<= 0).
    pub continuous_torque_generating: Table1D,
    /// DC voltage at and above which the curves hold, V.
    pub curve_reference_dc_voltage_V: f64,
    /// The winding temperatures between which the curves derate from peak to continuous.
    pub thermal: DerateParams,
}

/// Checks the derating temperatures (finite, end above start); paths relative to the
/// e-machine file.
pub fn validate_derating(d: &DerateParams) -> Result<(), ParamError> {
    check_finite("thermal.derate_start_degC", d.derate_start_degC)?;
    check_finite("thermal.derate_end_degC", d.derate_end_degC)?;
    if d.derate_end_degC <= d.derate_start_degC {
        return Err(ParamError::new(
            "thermal.derate_end_degC",
            format!(
                "must exceed derate_start_degC ({}), found {}",
                d.derate_start_degC, d.derate_end_degC
            ),
        ));
    }
    Ok(())
}

/// Checks everything (M1) reads: the speed limit, the four curves (units, signs), the
/// reference voltage and the derating; paths relative to the e-machine file.
pub fn validate_curves(c: &CurveParams) -> Result<(), ParamError> {
    check_positive("max_speed_rpm", c.max_speed_rpm)?;
    check_torque_curve("peak_torque_motoring", &c.peak_torque_motoring, true)?;
    check_torque_curve("peak_torque_generating", &c.peak_torque_generating, false)?;
    check_torque_curve(
        "continuous_torque_motoring",
        &c.continuous_torque_motoring,
        true,
    )?;
    check_torque_curve(
        "continuous_torque_generating",
        &c.continuous_torque_generating,
        false,
    )?;
    check_positive(
        "curve_reference_dc_voltage_V",
        c.curve_reference_dc_voltage_V,
    )?;
    validate_derating(&c.thermal)
}

/// Torque limits of (M1) at one operating point, Nm (`min <= 0 <= max`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimits {
    /// Upper (motoring) limit, Nm, >= 0.
    pub max: f64,
    /// Lower (generating) limit, Nm, <= 0.
    pub min: f64,
}

/// The checked (M1) curves of one machine.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueCurves {
    peak_m: Table1D,
    peak_g: Table1D,
    cont_m: Table1D,
    cont_g: Table1D,
    max_speed_rpm: f64,
    v_ref: f64,
    derate_start_k: f64,
    derate_span_k: f64,
}

impl TorqueCurves {
    /// Checks the view ([`validate_curves`]) and keeps the curves.
    pub fn new(c: CurveParams) -> Result<Self, ParamError> {
        validate_curves(&c)?;
        Ok(TorqueCurves {
            peak_m: c.peak_torque_motoring,
            peak_g: c.peak_torque_generating,
            cont_m: c.continuous_torque_motoring,
            cont_g: c.continuous_torque_generating,
            max_speed_rpm: c.max_speed_rpm,
            v_ref: c.curve_reference_dc_voltage_V,
            derate_start_k: c.thermal.derate_start_degC + ZERO_CELSIUS_K,
            derate_span_k: c.thermal.derate_end_degC - c.thermal.derate_start_degC,
        })
    }

    /// (M1) torque limits at shaft speed `speed` (rad/s, either sign), DC voltage `v_dc` (V,
    /// floored at [`MIN_CURVE_VOLTAGE_V`]) and winding temperature `winding_temp` (K).
    #[inline]
    pub fn limits(&self, speed: f64, v_dc: f64, winding_temp: f64) -> TorqueLimits {
        let n = speed.abs() * RPM_PER_RAD_S;
        let v = if v_dc > MIN_CURVE_VOLTAGE_V {
            v_dc
        } else {
            MIN_CURVE_VOLTAGE_V
        };
        let nv = n * (self.v_ref / v).max(1.0);
        let x = self.derate_fraction(winding_temp);
        // x = 0 (cold, the normal case) and x = 1 read one curve each
        let blend = |peak: &Table1D, cont: &Table1D| {
            if x <= 0.0 {
                peak.eval(nv)
            } else if x >= 1.0 {
                cont.eval(nv)
            } else {
                (1.0 - x) * peak.eval(nv) + x * cont.eval(nv)
            }
        };
        let max = if n > self.max_speed_rpm {
            0.0
        } else {
            blend(&self.peak_m, &self.cont_m)
        };
        let min = blend(&self.peak_g, &self.cont_g);
        TorqueLimits { max, min }
    }

    /// Derating fraction x in [0, 1] at winding temperature `winding_temp` (K): 0 = peak
    /// curves, 1 = continuous curves (0 for a NaN temperature).
    #[inline]
    pub fn derate_fraction(&self, winding_temp: f64) -> f64 {
        let x = (winding_temp - self.derate_start_k) / self.derate_span_k;
        if x > 0.0 {
            x.min(1.0)
        } else {
            0.0
        }
    }
}
