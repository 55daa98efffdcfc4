//! # plant-emachine
//!
//! For: the e-machine and inverter, standalone or as a component; the one M1 curves and DC
//! power the MCU and HSC call. Depends on: plant-core only.
//!
//! Map-based e-machine and inverter, registered as the component kind `emachine.map`
//! (reference specification `data/reference/wsu_p2/SPEC.md`, equations M1-M5 and U1-U2):
//!
//! - (M1) torque limits from the peak / continuous curves, read at the field-weakened speed
//!   `N_v = N max(1, V_ref / V_dc)`, derated linearly with the winding temperature, motoring
//!   limit 0 above `max_speed_rpm`;
//! - (M2-M4) mechanical power and electrical power through the efficiency map (bilinear,
//!   clamped), with the efficiency floor; maps with zeros are reproduced, not repaired;
//! - (U1-U2) inverter efficiency and DC current `P_dc / V_bus`;
//! - (M5) lumped winding thermal model, forward Euler, `T_w(0) = coolant`.
//!
//! Signs (SPEC 1.3): torque and mechanical power positive when motoring, negative when
//! generating; electrical / DC power and DC current positive when the machine draws from the
//! DC bus. Every port value is SI (rad/s, Nm, W, A, V, K); parameters stay in the units of their
//! files (rpm, degC) and are converted here.
//!
//! - [`curves`]: the (M1) torque curves and their derating as a pure function of a parameter
//!   view, shared with the MCU and the HSC;
//! - [`power`]: (M3-M4, U1-U2) efficiency, terminal and DC power, DC current, shared with the
//!   HSC;
//! - [`EMachine`]: the plain Rust model; [`EMachineComponent`]: the registered component;
//! - [`advisor`]: ADVISOR CSV maps turned into parameters of this component.
//!
//! The model runs without the assembly, from the reference parameters:
//!
//! ```
//! use plant_emachine::{EMachine, RPM_PER_RAD_S};
//!
//! let file = |s: &str| -> serde_json::Value { serde_json::from_str(s).unwrap() };
//! let params = serde_json::json!({
//!     "machine": file(include_str!("../../data/reference/wsu_p2/emachine.json")),
//!     "inverter": file(include_str!("../../data/reference/wsu_p2/mcu.json")),
//! });
//! let mut em = EMachine::from_json(&params).unwrap();
//! let speed = 2000.0 / RPM_PER_RAD_S;
//! // A command above the peak curve is saturated at 200 Nm; the bus supplies more than the
//! // shaft power, and the loss heats the winding.
//! let op = em.step(0.01, 500.0, speed, 360.0);
//! assert_eq!(op.torque, 200.0);
//! assert!(op.dc_power > op.mech_power && op.mech_power > 0.0);
//! assert!(em.winding_temp() > em.coolant_temp());
//! ```

// Parameter fields carry the unit-suffixed keys of the reference files (`coolant_temp_degC`).
#![allow(non_snake_case)]

use plant_core::params::{
    check_efficiency, check_finite, check_non_negative, check_positive, from_value_named,
};
use plant_core::{ParamError, Table1D, Table2D};
use serde::{Deserialize, Serialize};

pub mod advisor;
pub mod component;
pub mod curves;
pub mod power;

pub use component::{build, ports, EMachineComponent};
pub use curves::{CurveParams, DerateParams, TorqueCurves, TorqueLimits, MIN_CURVE_VOLTAGE_V};
pub use plant_core::units::{RPM_PER_RAD_S, ZERO_CELSIUS_K};
pub use power::MIN_BUS_VOLTAGE_FOR_CURRENT_V;

/// The only value of `mcu.torque_command_saturation` the specification defines (SPEC 3.8).
pub const TORQUE_COMMAND_SATURATION: &str =
    "emachine.peak_torque_motoring / emachine.peak_torque_generating";

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// `thermal` block of `emachine.json` (M1 derating, M5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalParams {
    /// Lumped winding / stator heat capacity C_w, J/K (> 0).
    pub heat_capacity_J_per_K: f64,
    /// Winding-to-coolant thermal resistance R_w, K/W (> 0).
    pub thermal_resistance_K_per_W: f64,
    /// Coolant temperature (constant) and initial winding temperature, degC.
    pub coolant_temp_degC: f64,
    /// Winding temperature where the limits start falling to the continuous curves, degC.
    pub derate_start_degC: f64,
    /// Winding temperature where the limits reach the continuous curves, degC (> start).
    pub derate_end_degC: f64,
}

/// `loss_model` block of `emachine.json`: how the reference efficiency table was generated.
/// Accepted and checked for finiteness, not used by the model (the map is the model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossModelParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Copper loss coefficient, W/Nm^2.
    pub k_copper_W_per_Nm2: f64,
    /// Iron loss coefficient, W/(rad/s)^1.5.
    pub k_iron_W_per_rad_s_pow_1p5: f64,
    /// Windage coefficient, W/(rad/s)^3.
    pub k_windage_W_per_rad_s_pow_3: f64,
    /// Constant loss, W.
    pub p_const_W: f64,
}

/// The e-machine file (`emachine.json`, SPEC 3.7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Maximum speed, rpm; the motoring limit is 0 above it (M1).
    pub max_speed_rpm: f64,
    /// Rotor inertia, kg m2: part of the shaft inertia of the driveline (parameter only).
    pub rotor_inertia_kg_m2: f64,
    /// Peak torque below base speed, Nm (information: generated the curves).
    pub peak_torque_Nm: f64,
    /// Constant power above base speed, W (information).
    pub peak_power_W: f64,
    /// Base speed, rpm (information).
    pub base_speed_rpm: f64,
    /// Upper torque limit vs speed (rpm) -> Nm (>= 0) (M1).
    pub peak_torque_motoring: Table1D,
    /// Lower torque limit vs speed (rpm) -> Nm (<= 0) (M1).
    pub peak_torque_generating: Table1D,
    /// Upper limit when hot, speed (rpm) -> Nm (>= 0) (M1).
    pub continuous_torque_motoring: Table1D,
    /// Lower limit when hot, speed (rpm) -> Nm (<= 0) (M1).
    pub continuous_torque_generating: Table1D,
    /// Efficiency eta(speed (rpm), torque (Nm)) in [0, 1] (M3). Zeros are allowed (measured
    /// maps); they are reproduced through the bilinear interpolation and only the floor acts.
    pub efficiency: Table2D,
    /// Lower limit of the looked-up efficiency, in (0, 1] (M3).
    pub efficiency_floor: f64,
    /// DC voltage at and above which the torque curves hold, V (M1).
    pub curve_reference_dc_voltage_V: f64,
    /// Winding thermal model and derating.
    pub thermal: ThermalParams,
    /// Generating loss model (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_model: Option<LossModelParams>,
}

/// The inverter / motor-controller file (`mcu.json`, SPEC 3.8). The e-machine uses
/// `inverter_efficiency` (U1); the protections are the MCU's (`soft_ecus.mcu`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InverterParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Inverter efficiency eta_inv in (0, 1] (U1).
    pub inverter_efficiency: f64,
    /// Below this DC voltage the MCU commands no torque, V (U3).
    pub dc_voltage_min_V: f64,
    /// Upper end of the operating range, V (U3).
    pub dc_voltage_max_V: f64,
    /// Curves the torque command is clamped to; must be [`TORQUE_COMMAND_SATURATION`].
    pub torque_command_saturation: String,
    /// Over-voltage warning level, V (U3).
    pub over_voltage_warning_V: f64,
    /// Over-voltage severe-warning level, V (U3).
    pub over_voltage_severe_warning_V: f64,
    /// Over-voltage fault level, V (U3).
    pub over_voltage_fault_V: f64,
    /// Over-speed fault level, rpm (U3).
    pub over_speed_fault_rpm: f64,
    /// Winding over-temperature fault level, degC (U3).
    pub over_temperature_fault_degC: f64,
    /// DC-link capacitance, F (precharge, Q1).
    pub dc_link_capacitance_F: f64,
}

/// Model extensions (`ext`), neutral by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EMachineExt {
    /// Scale s >= 0 of the machine losses: `P_elec = P_mech + s (P_elec_map - P_mech)`
    /// (default 1). The winding heat (M5) is the scaled loss.
    #[serde(default = "one")]
    pub loss_scale: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for EMachineExt {
    fn default() -> Self {
        EMachineExt { loss_scale: 1.0 }
    }
}

/// Parameters of `emachine.map`: `{"machine": emachine.json, "inverter": mcu.json, "ext": {..}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EMachineParams {
    /// The e-machine file.
    pub machine: MachineParams,
    /// The inverter (MCU) file.
    pub inverter: InverterParams,
    /// Optional extensions.
    #[serde(default)]
    pub ext: EMachineExt,
}

impl MachineParams {
    /// The (M1) view of the file (a copy of the curves and derating temperatures).
    pub fn curves(&self) -> CurveParams {
        CurveParams {
            max_speed_rpm: self.max_speed_rpm,
            peak_torque_motoring: self.peak_torque_motoring.clone(),
            peak_torque_generating: self.peak_torque_generating.clone(),
            continuous_torque_motoring: self.continuous_torque_motoring.clone(),
            continuous_torque_generating: self.continuous_torque_generating.clone(),
            curve_reference_dc_voltage_V: self.curve_reference_dc_voltage_V,
            thermal: DerateParams {
                derate_start_degC: self.thermal.derate_start_degC,
                derate_end_degC: self.thermal.derate_end_degC,
            },
        }
    }
}

impl EMachineParams {
    /// Deserializes the parameter object; the error names the JSON path of the failing field
    /// (for a missing field, the path ends with the field's name).
    pub fn from_json(value: &serde_json::Value) -> Result<Self, ParamError> {
        from_value_named(value)
    }
}

/// Checks the e-machine file (ranges, signs, units, axes); paths relative to the file.
pub fn validate_machine(m: &MachineParams) -> Result<(), ParamError> {
    check_non_negative("rotor_inertia_kg_m2", m.rotor_inertia_kg_m2)?;
    check_positive("peak_torque_Nm", m.peak_torque_Nm)?;
    check_positive("peak_power_W", m.peak_power_W)?;
    check_positive("base_speed_rpm", m.base_speed_rpm)?;
    curves::validate_curves(&m.curves())?;
    power::validate_efficiency_map(&m.efficiency, m.efficiency_floor)?;
    let t = &m.thermal;
    check_positive("thermal.heat_capacity_J_per_K", t.heat_capacity_J_per_K)?;
    check_positive(
        "thermal.thermal_resistance_K_per_W",
        t.thermal_resistance_K_per_W,
    )?;
    check_finite("thermal.coolant_temp_degC", t.coolant_temp_degC)?;
    if let Some(l) = &m.loss_model {
        check_finite("loss_model.k_copper_W_per_Nm2", l.k_copper_W_per_Nm2)?;
        check_finite(
            "loss_model.k_iron_W_per_rad_s_pow_1p5",
            l.k_iron_W_per_rad_s_pow_1p5,
        )?;
        check_finite(
            "loss_model.k_windage_W_per_rad_s_pow_3",
            l.k_windage_W_per_rad_s_pow_3,
        )?;
        check_finite("loss_model.p_const_W", l.p_const_W)?;
    }
    Ok(())
}

/// Checks the inverter file as far as the e-machine reads it; paths relative to the file.
pub fn validate_inverter(i: &InverterParams) -> Result<(), ParamError> {
    check_efficiency("inverter_efficiency", i.inverter_efficiency)?;
    if i.torque_command_saturation != TORQUE_COMMAND_SATURATION {
        return Err(ParamError::new(
            "torque_command_saturation",
            format!(
                "the specification defines only \"{TORQUE_COMMAND_SATURATION}\", found \"{}\"",
                i.torque_command_saturation
            ),
        ));
    }
    check_non_negative("dc_voltage_min_V", i.dc_voltage_min_V)?;
    check_positive("dc_voltage_max_V", i.dc_voltage_max_V)?;
    check_positive("over_voltage_warning_V", i.over_voltage_warning_V)?;
    check_positive(
        "over_voltage_severe_warning_V",
        i.over_voltage_severe_warning_V,
    )?;
    check_positive("over_voltage_fault_V", i.over_voltage_fault_V)?;
    check_positive("over_speed_fault_rpm", i.over_speed_fault_rpm)?;
    check_finite("over_temperature_fault_degC", i.over_temperature_fault_degC)?;
    check_non_negative("dc_link_capacitance_F", i.dc_link_capacitance_F)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Model
// ---------------------------------------------------------------------------------------------

/// Everything (M1-M4, U1) gives for one torque command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// Delivered (saturated) torque, Nm, positive motoring.
    pub torque: f64,
    /// Upper limit used, Nm.
    pub torque_max: f64,
    /// Lower limit used, Nm.
    pub torque_min: f64,
    /// Shaft power `T w`, W, positive motoring.
    pub mech_power: f64,
    /// Electrical power at the machine terminals (AC side), W, positive drawn.
    pub elec_power: f64,
    /// DC power of the inverter, W, positive drawn from the bus.
    pub dc_power: f64,
    /// Machine loss `P_elec - P_mech` >= 0, W (the winding heat of M5).
    pub machine_loss: f64,
    /// Inverter loss `P_dc - P_elec` >= 0, W.
    pub inverter_loss: f64,
}

/// The map-based e-machine and inverter (plain Rust API of `emachine.map`).
///
/// Units: speed rad/s, torque Nm, power W, voltage V, temperature K.
#[derive(Debug, Clone)]
pub struct EMachine {
    curves: TorqueCurves,
    eff: Table2D,
    floor: f64,
    eta_inv: f64,
    loss_scale: f64,
    heat_capacity: f64,
    thermal_resistance: f64,
    coolant_k: f64,
    rotor_inertia: f64,
    /// Winding temperature, K (state).
    winding_k: f64,
}

impl EMachine {
    /// Validates the parameters and builds the model, winding at the coolant temperature.
    pub fn new(p: EMachineParams) -> Result<Self, ParamError> {
        validate_machine(&p.machine).map_err(|e| e.within("machine"))?;
        validate_inverter(&p.inverter).map_err(|e| e.within("inverter"))?;
        check_non_negative("ext.loss_scale", p.ext.loss_scale)?;
        let m = p.machine;
        let coolant_k = m.thermal.coolant_temp_degC + ZERO_CELSIUS_K;
        Ok(EMachine {
            curves: TorqueCurves::new(m.curves()).map_err(|e| e.within("machine"))?,
            eff: m.efficiency,
            floor: m.efficiency_floor,
            eta_inv: p.inverter.inverter_efficiency,
            loss_scale: p.ext.loss_scale,
            heat_capacity: m.thermal.heat_capacity_J_per_K,
            thermal_resistance: m.thermal.thermal_resistance_K_per_W,
            coolant_k,
            rotor_inertia: m.rotor_inertia_kg_m2,
            winding_k: coolant_k,
        })
    }

    /// Builds the model from the JSON parameter object of `emachine.map`.
    pub fn from_json(value: &serde_json::Value) -> Result<Self, ParamError> {
        Self::new(EMachineParams::from_json(value)?)
    }

    /// (M1) torque limits at shaft speed `speed` (rad/s), DC voltage `v_dc` (V, the voltage
    /// for the curves) and winding temperature `winding_temp` (K): [`TorqueCurves::limits`].
    #[inline]
    pub fn limits(&self, speed: f64, v_dc: f64, winding_temp: f64) -> TorqueLimits {
        self.curves.limits(speed, v_dc, winding_temp)
    }

    /// Derating fraction x in [0, 1] at winding temperature `winding_temp` (K): 0 = peak
    /// curves, 1 = continuous curves (0 for a NaN temperature).
    #[inline]
    pub fn derate_fraction(&self, winding_temp: f64) -> f64 {
        self.curves.derate_fraction(winding_temp)
    }

    /// The (M1) curves.
    pub fn curves(&self) -> &TorqueCurves {
        &self.curves
    }

    /// (M3) efficiency used at shaft speed `speed` (rad/s) and torque `torque` (Nm):
    /// [`power::efficiency`].
    #[inline]
    pub fn efficiency(&self, torque: f64, speed: f64) -> f64 {
        power::efficiency(&self.eff, self.floor, torque, speed)
    }

    /// (M2-M4, with `ext.loss_scale`) electrical power at the machine terminals, W, positive
    /// drawn, for torque `torque` (Nm, positive motoring) at speed `speed` (rad/s).
    #[inline]
    pub fn electrical_power(&self, torque: f64, speed: f64) -> f64 {
        let p_mech = torque * speed;
        // No power at rest or for a NaN operating point (as in the map's M4).
        if p_mech == 0.0 || p_mech.is_nan() {
            return 0.0;
        }
        let p_map = power::map_electrical_power(&self.eff, self.floor, torque, speed);
        p_mech + self.loss_scale * (p_map - p_mech)
    }

    /// (U1) DC power of the inverter, W, positive drawn from the bus, for terminal power
    /// `elec_power` (W).
    #[inline]
    pub fn dc_power_from_elec(&self, elec_power: f64) -> f64 {
        power::dc_power_from_elec(elec_power, self.eta_inv)
    }

    /// (U2) DC current, A, positive drawn from the bus: `P_dc / V_bus`, 0 when
    /// `V_bus < 1 V` (or NaN).
    #[inline]
    pub fn dc_current(dc_power: f64, bus_voltage: f64) -> f64 {
        power::dc_current(dc_power, bus_voltage)
    }

    /// (M1-M4, U1) operating point for torque command `torque_cmd` (Nm) at speed `speed`
    /// (rad/s), curve voltage `v_dc_limit` (V) and the present winding temperature.
    #[inline]
    pub fn operate(&self, torque_cmd: f64, speed: f64, v_dc_limit: f64) -> OperatingPoint {
        self.operate_at(torque_cmd, speed, v_dc_limit, self.winding_k)
    }

    /// [`operate`](Self::operate) at winding temperature `winding_temp` (K).
    #[inline]
    pub fn operate_at(
        &self,
        torque_cmd: f64,
        speed: f64,
        v_dc_limit: f64,
        winding_temp: f64,
    ) -> OperatingPoint {
        let lim = self.limits(speed, v_dc_limit, winding_temp);
        let torque = torque_cmd.max(lim.min).min(lim.max);
        let mech_power = torque * speed;
        let elec_power = self.electrical_power(torque, speed);
        let dc_power = self.dc_power_from_elec(elec_power);
        OperatingPoint {
            torque,
            torque_max: lim.max,
            torque_min: lim.min,
            mech_power,
            elec_power,
            dc_power,
            machine_loss: elec_power - mech_power,
            inverter_loss: dc_power - elec_power,
        }
    }

    /// (M5) winding temperature derivative, K/s, for loss `loss` (W) at the present state.
    #[inline]
    pub fn winding_temp_rate(&self, loss: f64) -> f64 {
        (loss - (self.winding_k - self.coolant_k) / self.thermal_resistance) / self.heat_capacity
    }

    /// (M5) forward-Euler step of the winding temperature over `dt` (s) with loss `loss` (W).
    #[inline]
    pub fn advance_thermal(&mut self, dt: f64, loss: f64) {
        self.winding_k += dt * self.winding_temp_rate(loss);
    }

    /// One step: the operating point at the winding temperature of the start of the step,
    /// then the thermal update with its machine loss. Returns the operating point.
    pub fn step(
        &mut self,
        dt: f64,
        torque_cmd: f64,
        speed: f64,
        v_dc_limit: f64,
    ) -> OperatingPoint {
        let op = self.operate(torque_cmd, speed, v_dc_limit);
        self.advance_thermal(dt, op.machine_loss);
        op
    }

    /// Winding temperature, K (state).
    pub fn winding_temp(&self) -> f64 {
        self.winding_k
    }

    /// Sets the winding temperature, K.
    pub fn set_winding_temp(&mut self, temp: f64) {
        self.winding_k = temp;
    }

    /// Coolant temperature, K.
    pub fn coolant_temp(&self) -> f64 {
        self.coolant_k
    }

    /// Winding-to-coolant thermal resistance R_w, K/W.
    pub fn thermal_resistance(&self) -> f64 {
        self.thermal_resistance
    }

    /// Winding heat capacity C_w, J/K.
    pub fn heat_capacity(&self) -> f64 {
        self.heat_capacity
    }

    /// Rotor inertia, kg m2 (belongs to the shaft inertia; not used by this model).
    pub fn rotor_inertia(&self) -> f64 {
        self.rotor_inertia
    }

    /// Inverter efficiency (U1).
    pub fn inverter_efficiency(&self) -> f64 {
        self.eta_inv
    }

    /// The efficiency map (as loaded, without the floor).
    pub fn efficiency_map(&self) -> &Table2D {
        &self.eff
    }
}
