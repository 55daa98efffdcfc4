//! `soft_ecus.mcu`: the motor controller's protections and torque-command saturation (SPEC
//! 3.8, U3).
//!
//! Each evaluation, from the torque request `T_req` (Nm, positive motoring), the shaft speed,
//! the DC voltage `V` (the bus voltage of the previous step in the vehicle), the winding
//! temperature `T_w` and the enable flag:
//!
//! - saturation at the (M1) curves of the machine for the present speed, DC voltage and
//!   winding temperature: `T = clamp(T_req, T_min, T_max)`; the MCU knows the curves from the
//!   e-machine file (`emachine.peak_torque_*`, `continuous_torque_*`, field weakening
//!   `N_v = N max(1, V_ref / V)`, derating between `derate_start_degC` and `derate_end_degC`,
//!   motoring limit 0 above `max_speed_rpm`);
//! - `V < dc_voltage_min_V`: command 0 while it lasts (not latched);
//! - `V >= over_voltage_warning_V`: warning flag, `V >= over_voltage_severe_warning_V`:
//!   severe-warning flag (indications only, not latched);
//! - `V >= over_voltage_fault_V`, `|N| >= over_speed_fault_rpm`, or
//!   `T_w >= over_temperature_fault_degC`: latched fault, command 0 and a shutdown request
//!   to the BMS;
//! - `enable = 0`: command 0 (not latched);
//! - extension `ext.torque_slew_Nm_per_s` (default 0 = none, the reference): the delivered
//!   command moves towards the saturated request by at most `rate * dt` per step (the
//!   controller's torque ramp), then stays within the present limits. A cut (fault,
//!   under-voltage, disable) sets the command to 0 at once and the ramp restarts from 0.
//!
//! Timing: [`Mcu::evaluate`] is pure; a fault condition met by the present inputs already
//! zeroes the present command, and [`Mcu::step`] (or [`Mcu::commit`]) latches it. The `fault`
//! and `shutdown_request` outputs depend on the latched state only (no feedthrough), so they
//! rise one step after the condition.
//!
//! [`Mcu`] is the plain model; [`McuComponent`] (module [`component`]) is the registered
//! component `soft_ecus.mcu` around it.

// Parameter fields carry the unit-suffixed keys of the reference files (`dc_voltage_min_V`).
#![allow(non_snake_case)]

use plant_core::params::{check_non_negative, from_value_named};
use plant_core::units::{RPM_PER_RAD_S, ZERO_CELSIUS_K};
use plant_core::ParamError;
use plant_emachine::curves::{CurveParams, TorqueCurves};
use serde::Deserialize;

pub mod component;
pub use component::{ports, McuComponent};

pub use plant_emachine::curves::MIN_CURVE_VOLTAGE_V;
pub use plant_emachine::TORQUE_COMMAND_SATURATION;

/// Fault bit: DC over-voltage (`V >= over_voltage_fault_V`).
pub const FAULT_OVER_VOLTAGE: u8 = 1;
/// Fault bit: over-speed (`|N| >= over_speed_fault_rpm`).
pub const FAULT_OVER_SPEED: u8 = 2;
/// Fault bit: winding over-temperature (`T_w >= over_temperature_fault_degC`).
pub const FAULT_OVER_TEMPERATURE: u8 = 4;

/// `mcu.json` (SPEC 3.8), keys as in the file: the inverter file the e-machine reads too.
pub use plant_emachine::InverterParams as McuParams;

/// The fields of `emachine.json` the MCU reads as its saturation knowledge (M1; others
/// ignored).
pub use plant_emachine::curves::CurveParams as EMachineView;

/// Model extensions (`ext`), neutral by default.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McuExt {
    /// Torque ramp of the delivered command, Nm/s (>= 0; 0 = no limit, the reference).
    #[serde(default)]
    pub torque_slew_Nm_per_s: f64,
}

/// Parameters of `soft_ecus.mcu`: `{"mcu": mcu.json, "emachine": emachine.json, "ext": {..}}`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McuComponentParams {
    /// `mcu.json`: the protection thresholds.
    pub mcu: McuParams,
    /// `emachine.json`: the torque curves the command is saturated at (M1).
    pub emachine: CurveParams,
    /// Model extensions, neutral by default.
    #[serde(default)]
    pub ext: McuExt,
}

impl McuComponentParams {
    /// Deserializes and validates; errors name the JSON path (`mcu.over_voltage_fault_V`).
    pub fn from_json(value: &serde_json::Value) -> Result<Self, ParamError> {
        let p: Self = from_value_named(value)?;
        p.validate()?;
        Ok(p)
    }

    /// Range, order and unit checks.
    pub fn validate(&self) -> Result<(), ParamError> {
        let m = &self.mcu;
        plant_emachine::validate_inverter(m).map_err(|e| e.within("mcu"))?;
        if m.dc_voltage_max_V <= m.dc_voltage_min_V {
            return Err(ParamError::new(
                "mcu.dc_voltage_max_V",
                format!(
                    "must exceed dc_voltage_min_V ({}), found {}",
                    m.dc_voltage_min_V, m.dc_voltage_max_V
                ),
            ));
        }
        if m.over_voltage_severe_warning_V < m.over_voltage_warning_V {
            return Err(ParamError::new(
                "mcu.over_voltage_severe_warning_V",
                format!(
                    "must not be below over_voltage_warning_V ({})",
                    m.over_voltage_warning_V
                ),
            ));
        }
        if m.over_voltage_fault_V < m.over_voltage_severe_warning_V {
            return Err(ParamError::new(
                "mcu.over_voltage_fault_V",
                format!(
                    "must not be below over_voltage_severe_warning_V ({})",
                    m.over_voltage_severe_warning_V
                ),
            ));
        }
        plant_emachine::curves::validate_curves(&self.emachine)
            .map_err(|e| e.within("emachine"))?;
        check_non_negative("ext.torque_slew_Nm_per_s", self.ext.torque_slew_Nm_per_s)?;
        Ok(())
    }
}

/// Inputs of one MCU evaluation (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct McuInputs {
    /// Torque request, Nm, positive motoring.
    pub torque_request: f64,
    /// Shaft speed, rad/s.
    pub speed: f64,
    /// DC voltage, V (previous step's bus voltage in the vehicle).
    pub dc_voltage: f64,
    /// Winding temperature, K.
    pub motor_temp: f64,
    /// Inverter enabled.
    pub enable: bool,
}

/// Result of one MCU evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct McuOutput {
    /// Delivered torque command, Nm, positive motoring.
    pub torque_cmd: f64,
    /// Upper saturation limit (M1), Nm.
    pub torque_max: f64,
    /// Lower saturation limit (M1), Nm.
    pub torque_min: f64,
    /// Fault latched before this evaluation.
    pub fault: bool,
    /// Fault bits met by these inputs (latched by [`Mcu::step`]).
    pub new_faults: u8,
    /// Over-voltage warning flag.
    pub ov_warning: bool,
    /// Over-voltage severe-warning flag.
    pub ov_severe: bool,
    /// HV shutdown request to the BMS (= latched fault).
    pub shutdown_request: bool,
}

/// The soft MCU (plain Rust API of `soft_ecus.mcu`). Units: Nm, rad/s, V, K, s.
#[derive(Debug, Clone)]
pub struct Mcu {
    curves: TorqueCurves,
    v_min: f64,
    v_warn: f64,
    v_severe: f64,
    v_fault: f64,
    speed_fault_rpm: f64,
    temp_fault_k: f64,
    slew: f64,
    /// Latched fault bits (state).
    faults: u8,
    /// Last delivered command, Nm (state of the ramp).
    last_cmd: f64,
}

impl Mcu {
    /// The registered kind of [`McuComponent`].
    pub const KIND: &'static str = "soft_ecus.mcu";

    /// Validates the parameters and builds the MCU, no fault latched, last command 0.
    pub fn new(p: McuComponentParams) -> Result<Self, ParamError> {
        p.validate()?;
        let (m, e) = (p.mcu, p.emachine);
        Ok(Mcu {
            curves: TorqueCurves::new(e).map_err(|e| e.within("emachine"))?,
            v_min: m.dc_voltage_min_V,
            v_warn: m.over_voltage_warning_V,
            v_severe: m.over_voltage_severe_warning_V,
            v_fault: m.over_voltage_fault_V,
            speed_fault_rpm: m.over_speed_fault_rpm,
            temp_fault_k: m.over_temperature_fault_degC + ZERO_CELSIUS_K,
            slew: p.ext.torque_slew_Nm_per_s,
            faults: 0,
            last_cmd: 0.0,
        })
    }

    /// Builds the MCU from the JSON parameter object of `soft_ecus.mcu`.
    pub fn from_json(value: &serde_json::Value) -> Result<Self, ParamError> {
        Self::new(McuComponentParams::from_json(value)?)
    }

    /// (M1) saturation limits `(T_max, T_min)`, Nm, at speed `speed` (rad/s), DC voltage
    /// `v_dc` (V) and winding temperature `motor_temp` (K): the machine's curves
    /// ([`TorqueCurves::limits`]).
    #[inline]
    pub fn limits(&self, speed: f64, v_dc: f64, motor_temp: f64) -> (f64, f64) {
        let l = self.curves.limits(speed, v_dc, motor_temp);
        (l.max, l.min)
    }

    /// Fault bits met by speed `speed` (rad/s), DC voltage `v_dc` (V) and winding temperature
    /// `motor_temp` (K).
    #[inline]
    pub fn fault_conditions(&self, speed: f64, v_dc: f64, motor_temp: f64) -> u8 {
        let mut f = 0;
        if v_dc >= self.v_fault {
            f |= FAULT_OVER_VOLTAGE;
        }
        if speed.abs() * RPM_PER_RAD_S >= self.speed_fault_rpm {
            f |= FAULT_OVER_SPEED;
        }
        if motor_temp >= self.temp_fault_k {
            f |= FAULT_OVER_TEMPERATURE;
        }
        f
    }

    /// (U3) one evaluation over a step of `dt` (s); pure (the state does not change).
    #[inline]
    pub fn evaluate(&self, dt: f64, u: &McuInputs) -> McuOutput {
        let new_faults = self.fault_conditions(u.speed, u.dc_voltage, u.motor_temp);
        let (tmax, tmin) = self.limits(u.speed, u.dc_voltage, u.motor_temp);
        // a NaN voltage cuts too
        let cut = self.faults != 0
            || new_faults != 0
            || !u.enable
            || u.dc_voltage.is_nan()
            || u.dc_voltage < self.v_min;
        let torque_cmd = if cut {
            0.0
        } else {
            let target = u.torque_request.max(tmin).min(tmax);
            if self.slew > 0.0 {
                let d = self.slew * dt;
                let ramped = self.last_cmd + (target - self.last_cmd).max(-d).min(d);
                ramped.max(tmin).min(tmax)
            } else {
                target
            }
        };
        McuOutput {
            torque_cmd,
            torque_max: tmax,
            torque_min: tmin,
            fault: self.faults != 0,
            new_faults,
            ov_warning: u.dc_voltage >= self.v_warn,
            ov_severe: u.dc_voltage >= self.v_severe,
            shutdown_request: self.faults != 0,
        }
    }

    /// One step: [`evaluate`](Self::evaluate), then latch the faults met and store the command
    /// for the ramp. Returns the evaluation (with the flags before the latch).
    pub fn step(&mut self, dt: f64, u: &McuInputs) -> McuOutput {
        let out = self.evaluate(dt, u);
        self.latch(out.new_faults, out.torque_cmd);
        out
    }

    /// Commits a step whose delivered command `torque_cmd` (Nm) is known already (the
    /// `torque_cmd` of [`evaluate`](Self::evaluate) for `u`): latches the faults `u` meets and
    /// keeps the command for the next ramp, without evaluating the torque curves again.
    #[inline]
    pub fn commit(&mut self, u: &McuInputs, torque_cmd: f64) {
        let new_faults = self.fault_conditions(u.speed, u.dc_voltage, u.motor_temp);
        self.latch(new_faults, torque_cmd);
    }

    /// Latches the faults met in the step and keeps its command for the next ramp.
    #[inline]
    fn latch(&mut self, new_faults: u8, torque_cmd: f64) {
        self.faults |= new_faults;
        self.last_cmd = torque_cmd;
    }

    /// A fault is latched.
    pub fn is_faulted(&self) -> bool {
        self.faults != 0
    }

    /// Latched fault bits ([`FAULT_OVER_VOLTAGE`], [`FAULT_OVER_SPEED`],
    /// [`FAULT_OVER_TEMPERATURE`]).
    pub fn fault_bits(&self) -> u8 {
        self.faults
    }

    /// Clears the latched faults (a controller power cycle; not used by the reference run).
    pub fn clear_faults(&mut self) {
        self.faults = 0;
    }

    /// Last delivered command, Nm.
    pub fn last_command(&self) -> f64 {
        self.last_cmd
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    fn params() -> Value {
        json!({
            "mcu": serde_json::from_str::<Value>(include_str!("../../data/reference/wsu_p2/mcu.json")).unwrap(),
            "emachine": serde_json::from_str::<Value>(include_str!("../../data/reference/wsu_p2/emachine.json")).unwrap(),
        })
    }
    fn mcu() -> Mcu {
        Mcu::from_json(&params()).unwrap()
    }
    fn rad(rpm: f64) -> f64 {
        rpm / RPM_PER_RAD_S
    }
    fn k(c: f64) -> f64 {
        c + ZERO_CELSIUS_K
    }
    fn inp(req: f64, rpm: f64, v: f64, temp_c: f64) -> McuInputs {
        McuInputs {
            torque_request: req,
            speed: rad(rpm),
            dc_voltage: v,
            motor_temp: k(temp_c),
            enable: true,
        }
    }

    #[test]
    fn request_above_curve_is_saturated() {
        let m = mcu();
        let o = m.evaluate(0.01, &inp(1e4, 1000.0, 360.0, 65.0));
        assert_eq!(o.torque_cmd, 200.0);
        let o = m.evaluate(0.01, &inp(1e4, 5000.0, 360.0, 65.0));
        assert!((o.torque_cmd - 122.231).abs() < 1e-9);
        let o = m.evaluate(0.01, &inp(-1e4, 5000.0, 360.0, 65.0));
        assert!((o.torque_cmd + 122.231).abs() < 1e-9);
        let o = m.evaluate(0.01, &inp(80.0, 5000.0, 360.0, 65.0));
        assert_eq!(o.torque_cmd, 80.0);
        // field weakening at 300 V: 3000 rpm read at 3500 rpm
        let o = m.evaluate(0.01, &inp(1e4, 3000.0, 300.0, 65.0));
        assert!((o.torque_cmd - 174.616).abs() < 1e-9, "{}", o.torque_cmd);
        // derating half way (137.5 degC) at 1000 rpm: (200 + 110) / 2
        let o = m.evaluate(0.01, &inp(1e4, 1000.0, 360.0, 137.5));
        assert!((o.torque_cmd - 155.0).abs() < 1e-9);
        // above max speed (below over-speed): no motoring, generating allowed
        let o = m.evaluate(0.01, &inp(50.0, 8100.0, 360.0, 65.0));
        assert_eq!(o.torque_cmd, 0.0);
        let o = m.evaluate(0.01, &inp(-50.0, 8100.0, 360.0, 65.0));
        assert_eq!(o.torque_cmd, -50.0);
    }

    fn run(m: &mut Mcu, u: McuInputs, n: usize) -> McuOutput {
        let mut o = m.step(0.01, &u);
        for _ in 1..n {
            o = m.step(0.01, &u);
        }
        o
    }

    #[test]
    fn over_voltage_latches_and_warnings_do_not() {
        let mut m = mcu();
        let o = m.step(0.01, &inp(100.0, 2000.0, 385.0, 65.0));
        assert!(o.ov_warning && !o.ov_severe && o.torque_cmd == 100.0);
        let o = m.step(0.01, &inp(100.0, 2000.0, 395.0, 65.0));
        assert!(o.ov_warning && o.ov_severe && o.torque_cmd == 100.0 && !m.is_faulted());
        let o = m.step(0.01, &inp(100.0, 2000.0, 360.0, 65.0));
        assert!(!o.ov_warning && !o.ov_severe);
        // 400 V: command 0 at once, latched by the update
        let o = m.step(0.01, &inp(100.0, 2000.0, 400.0, 65.0));
        assert_eq!(o.torque_cmd, 0.0);
        assert!(!o.fault && o.new_faults == FAULT_OVER_VOLTAGE);
        assert!(m.is_faulted());
        let o = run(&mut m, inp(100.0, 2000.0, 350.0, 65.0), 100);
        assert_eq!(o.torque_cmd, 0.0);
        assert!(o.fault && o.shutdown_request);
        assert_eq!(m.fault_bits(), FAULT_OVER_VOLTAGE);
    }

    #[test]
    fn over_speed_and_over_temperature_latch() {
        let mut m = mcu();
        let o = m.step(0.01, &inp(-50.0, 8199.0, 360.0, 65.0));
        assert_eq!(o.torque_cmd, -50.0);
        assert!(!m.is_faulted());
        m.step(0.01, &inp(-50.0, 8200.0, 360.0, 65.0));
        assert_eq!(m.fault_bits(), FAULT_OVER_SPEED);
        let o = run(&mut m, inp(-50.0, 2000.0, 360.0, 65.0), 10);
        assert!(o.torque_cmd == 0.0 && o.fault && o.shutdown_request);

        let mut m = mcu();
        let o = m.step(0.01, &inp(50.0, 2000.0, 360.0, 149.9));
        assert_eq!(o.torque_cmd, 50.0);
        m.step(0.01, &inp(50.0, 2000.0, 360.0, 150.0));
        assert_eq!(m.fault_bits(), FAULT_OVER_TEMPERATURE);
        let o = run(&mut m, inp(50.0, 2000.0, 360.0, 80.0), 10);
        assert!(o.torque_cmd == 0.0 && o.fault);
        m.clear_faults();
        assert_eq!(
            m.step(0.01, &inp(50.0, 2000.0, 360.0, 80.0)).torque_cmd,
            50.0
        );
    }

    #[test]
    fn min_voltage_and_disable_cut_without_latch() {
        let mut m = mcu();
        let o = run(&mut m, inp(100.0, 2000.0, 249.9, 65.0), 5);
        assert!(o.torque_cmd == 0.0 && !o.fault && !m.is_faulted());
        let o = m.step(0.01, &inp(100.0, 2000.0, 250.0, 65.0));
        assert_eq!(o.torque_cmd, 100.0);
        let mut u = inp(100.0, 2000.0, 300.0, 65.0);
        u.enable = false;
        let o = run(&mut m, u, 5);
        assert!(o.torque_cmd == 0.0 && !m.is_faulted());
        u.enable = true;
        assert_eq!(m.step(0.01, &u).torque_cmd, 100.0);
        // NaN voltage cuts too
        assert_eq!(
            m.evaluate(0.01, &inp(100.0, 2000.0, f64::NAN, 65.0))
                .torque_cmd,
            0.0
        );
    }

    #[test]
    fn slew_limit_ramps_a_step_at_the_set_rate() {
        let mut p = params();
        p["ext"] = json!({"torque_slew_Nm_per_s": 1500.0});
        let mut m = Mcu::from_json(&p).unwrap();
        let dt = 0.01;
        // 0 -> 150 Nm: 15 Nm per step, reached after 10 steps
        let mut got = Vec::new();
        for _ in 0..12 {
            got.push(m.step(dt, &inp(150.0, 2000.0, 360.0, 65.0)).torque_cmd);
        }
        for (i, v) in got.iter().enumerate() {
            let want = (15.0 * (i + 1) as f64).min(150.0);
            assert!((v - want).abs() < 1e-9, "step {i}: {v} vs {want}");
        }
        // 150 -> -150 Nm: 20 steps down
        let mut v = 0.0;
        for i in 0..20 {
            v = m.step(dt, &inp(-150.0, 2000.0, 360.0, 65.0)).torque_cmd;
            assert!(
                (v - (150.0 - 15.0 * (i + 1) as f64)).abs() < 1e-9,
                "{i}: {v}"
            );
        }
        assert!((v + 150.0).abs() < 1e-9);
        // the ramped command never leaves the present limits: at 7000 rpm -150 + 15 Nm is below
        // the generating curve (-87.308 Nm), so the command is held at the curve
        let o = m.step(dt, &inp(1e4, 7000.0, 360.0, 65.0));
        assert!((o.torque_cmd - (-87.308)).abs() < 1e-9, "{}", o.torque_cmd);
        let o = m.step(dt, &inp(1e4, 7000.0, 360.0, 65.0));
        assert!((o.torque_cmd - (-72.308)).abs() < 1e-9, "{}", o.torque_cmd);
        // a cut is immediate and the ramp restarts from 0
        m.step(dt, &inp(100.0, 2000.0, 200.0, 65.0));
        assert_eq!(m.last_command(), 0.0);
        assert!((m.step(dt, &inp(100.0, 2000.0, 360.0, 65.0)).torque_cmd - 15.0).abs() < 1e-9);
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let err = |p: &Value| Mcu::from_json(p).expect_err("bad parameters accepted");
        let mut p = params();
        p["mcu"]["torque_command_saturation"] = json!("emachine.continuous_torque_motoring");
        assert_eq!(err(&p).path, "mcu.torque_command_saturation");
        let mut p = params();
        p["mcu"]["over_voltage_warning_V"] = json!(395.0);
        assert_eq!(err(&p).path, "mcu.over_voltage_severe_warning_V");
        let mut p = params();
        p["mcu"]["inverter_efficiency"] = json!(1.5);
        assert_eq!(err(&p).path, "mcu.inverter_efficiency");
        let mut p = params();
        p["mcu"]["extra_V"] = json!(1.0);
        assert!(err(&p).message.contains("extra_V"));
        let mut p = params();
        p["emachine"]
            .as_object_mut()
            .unwrap()
            .remove("peak_torque_motoring");
        let e = err(&p);
        assert_eq!(e.path, "emachine.peak_torque_motoring", "{e}");
        let mut p = params();
        p["emachine"]["peak_torque_generating"]["axes"][0]["values"][3] = json!(100.0);
        assert!(err(&p).path.starts_with("emachine.peak_torque_generating"));
        let mut p = params();
        p["emachine"]["thermal"]["derate_end_degC"] = json!(120.0);
        assert_eq!(err(&p).path, "emachine.thermal.derate_end_degC");
        let mut p = params();
        p["ext"] = json!({"torque_slew_Nm_per_s": -1.0});
        assert_eq!(err(&p).path, "ext.torque_slew_Nm_per_s");
        // unknown fields of the machine file are the machine's business
        let mut p = params();
        p["emachine"]["something_new"] = json!(1.0);
        assert!(Mcu::from_json(&p).is_ok());
    }
}
