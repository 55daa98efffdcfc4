//! `soft_ecus.vcu`: a simple supervisory controller of a battery-electric vehicle (one
//! e-machine on a fixed reduction, no engine), e.g. the BMW i3.
//!
//! Each evaluation, with the accelerator pedal `a` and brake pedal `b` (%), the motor speed `w`
//! (rad/s), the machine's present torque limits `T_max >= 0 >= T_min` (M1, from the e-machine),
//! the BMS current limits `I_dis`, `I_chg` (A) and the bus voltage of the previous step `V`:
//!
//! - battery limits as torque: `T_dis = I_dis V / |w|`, `T_chg = I_chg V / |w|` (no limit below
//!   `min_speed_for_power_limit_rad_s`);
//! - drive: `T_drive = a / 100 * min(T_max, T_dis)`;
//! - braking: the wheel demand `B = b / 100 * brake_torque_max_Nm`; the machine takes
//!   `B_regen = min(B, min(|T_min|, T_chg) * f * ratio)` at the wheels, with `f` rising linearly
//!   from 0 at `regen_fade_start_rpm` to 1 at `regen_fade_end_rpm` (no regeneration near
//!   standstill); the friction brakes take the rest `B - B_regen`;
//! - motor command `T = T_drive - B_regen / ratio`; with the contactors open (`bms_state` not
//!   CLOSED) the command is 0 and the friction brakes take all of `B`.
//!
//! Parameters (`vcu.json`): `total_ratio` (motor to wheel), `brake_torque_max_Nm` (wheel, all
//! brakes), `regen_fade_start_rpm`, `regen_fade_end_rpm`, `min_speed_for_power_limit_rad_s`.
//!
//! Stateless: [`Vcu::decide`] is the whole model. [`VcuComponent`] (module [`component`]) is
//! the registered component `soft_ecus.vcu` around it.

#![allow(non_snake_case)] // parameter keys mirror the files (`_Nm`)

use plant_core::params::{check_non_negative, check_positive};
use plant_core::units::RPM_PER_RAD_S;
use plant_core::ParamError;
use serde::Deserialize;

pub mod component;
pub use component::ports::{self, input, output};
pub use component::VcuComponent;

/// `vcu.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VcuParams {
    /// Human text (not used).
    #[serde(default)]
    pub description: Option<String>,
    /// Motor-to-wheel ratio, - (> 0).
    pub total_ratio: f64,
    /// Wheel brake torque at full brake pedal, Nm (> 0).
    pub brake_torque_max_Nm: f64,
    /// Regeneration starts fading in above this motor speed, rpm.
    pub regen_fade_start_rpm: f64,
    /// Full regeneration at and above this motor speed, rpm (> start).
    pub regen_fade_end_rpm: f64,
    /// Below this |w| the battery limits are not converted to torque, rad/s (> 0).
    pub min_speed_for_power_limit_rad_s: f64,
}

impl VcuParams {
    /// Range checks; the error names the failing key.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_positive("total_ratio", self.total_ratio)?;
        check_positive("brake_torque_max_Nm", self.brake_torque_max_Nm)?;
        check_non_negative("regen_fade_start_rpm", self.regen_fade_start_rpm)?;
        check_positive(
            "min_speed_for_power_limit_rad_s",
            self.min_speed_for_power_limit_rad_s,
        )?;
        if self.regen_fade_end_rpm <= self.regen_fade_start_rpm {
            return Err(ParamError::new(
                "regen_fade_end_rpm",
                format!(
                    "must exceed regen_fade_start_rpm ({}), found {}",
                    self.regen_fade_start_rpm, self.regen_fade_end_rpm
                ),
            ));
        }
        Ok(())
    }
}

/// The BEV supervisory controller (plain Rust API of `soft_ecus.vcu`): stateless.
#[derive(Debug, Clone)]
pub struct Vcu {
    p: VcuParams,
}

/// The inputs of one decision (SI, pedals in %).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VcuInputs {
    /// Accelerator pedal, %.
    pub accel_pedal_pct: f64,
    /// Brake pedal, %.
    pub brake_pedal_pct: f64,
    /// Motor shaft speed, rad/s.
    pub motor_speed_rad_s: f64,
    /// Motoring torque limit of the machine (M1), Nm, >= 0.
    pub motor_torque_max_nm: f64,
    /// Generating torque limit of the machine (M1), Nm, <= 0.
    pub motor_torque_min_nm: f64,
    /// BMS discharge current limit, A, positive.
    pub discharge_limit_a: f64,
    /// BMS charge current limit, A, positive.
    pub charge_limit_a: f64,
    /// Bus voltage of the previous step, V.
    pub bus_voltage_prev_v: f64,
    /// Main contactors closed (BMS `CLOSED`).
    pub closed: bool,
}

/// Motor torque command and friction brake torque, Nm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VcuOutput {
    /// Motor torque command, Nm (positive motoring).
    pub motor_torque_cmd: f64,
    /// Friction brake torque at the wheels, Nm (>= 0).
    pub brake_torque: f64,
}

impl Vcu {
    /// The registered kind of [`VcuComponent`].
    pub const KIND: &'static str = "soft_ecus.vcu";

    /// A controller from checked parameters ([`VcuParams::validate`]).
    pub fn new(p: VcuParams) -> Result<Self, ParamError> {
        p.validate()?;
        Ok(Vcu { p })
    }

    /// The decision (see the module documentation).
    pub fn decide(&self, u: &VcuInputs) -> VcuOutput {
        let VcuInputs {
            accel_pedal_pct: accel_pct,
            brake_pedal_pct: brake_pct,
            motor_speed_rad_s: speed,
            motor_torque_max_nm: torque_max,
            motor_torque_min_nm: torque_min,
            discharge_limit_a: discharge_limit,
            charge_limit_a: charge_limit,
            bus_voltage_prev_v: bus_voltage,
            closed,
        } = *u;
        let p = &self.p;
        let demand = brake_pct.clamp(0.0, 100.0) / 100.0 * p.brake_torque_max_Nm;
        if !closed {
            return VcuOutput {
                motor_torque_cmd: 0.0,
                brake_torque: demand,
            };
        }
        let w = speed.abs();
        let (t_dis, t_chg) = if w > p.min_speed_for_power_limit_rad_s {
            (
                discharge_limit.max(0.0) * bus_voltage.max(0.0) / w,
                charge_limit.max(0.0) * bus_voltage.max(0.0) / w,
            )
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        let drive = accel_pct.clamp(0.0, 100.0) / 100.0 * torque_max.max(0.0).min(t_dis);
        let rpm = w * RPM_PER_RAD_S;
        let fade = ((rpm - p.regen_fade_start_rpm)
            / (p.regen_fade_end_rpm - p.regen_fade_start_rpm))
            .clamp(0.0, 1.0);
        let regen_avail = (-torque_min).max(0.0).min(t_chg) * fade * p.total_ratio;
        let regen = demand.min(regen_avail);
        VcuOutput {
            motor_torque_cmd: drive - regen / p.total_ratio,
            brake_torque: demand - regen,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vcu() -> Vcu {
        Vcu::new(VcuParams {
            description: None,
            total_ratio: 10.0,
            brake_torque_max_Nm: 4000.0,
            regen_fade_start_rpm: 100.0,
            regen_fade_end_rpm: 500.0,
            min_speed_for_power_limit_rad_s: 10.0,
        })
        .expect("params")
    }

    /// 100 rad/s on a closed 360 V bus, machine limits +-250 Nm, no battery limit.
    pub(crate) fn at_speed() -> VcuInputs {
        VcuInputs {
            accel_pedal_pct: 0.0,
            brake_pedal_pct: 0.0,
            motor_speed_rad_s: 100.0,
            motor_torque_max_nm: 250.0,
            motor_torque_min_nm: -250.0,
            discharge_limit_a: 1e4,
            charge_limit_a: 1e4,
            bus_voltage_prev_v: 360.0,
            closed: true,
        }
    }

    #[test]
    fn drive_regen_and_friction() {
        let v = vcu();
        // Half pedal: half the machine limit.
        let o = v.decide(&VcuInputs {
            accel_pedal_pct: 50.0,
            brake_pedal_pct: 0.0,
            ..at_speed()
        });
        assert!((o.motor_torque_cmd - 125.0).abs() < 1e-12 && o.brake_torque == 0.0);
        // Battery discharge limit as torque: 100 A * 360 V / 100 rad/s = 360 Nm > 250: machine.
        let o = v.decide(&VcuInputs {
            accel_pedal_pct: 100.0,
            brake_pedal_pct: 0.0,
            discharge_limit_a: 50.0,
            ..at_speed()
        });
        assert!((o.motor_torque_cmd - 180.0).abs() < 1e-9);
        // Light braking: all regenerative.
        let o = v.decide(&VcuInputs {
            accel_pedal_pct: 0.0,
            brake_pedal_pct: 10.0,
            ..at_speed()
        });
        assert!((o.motor_torque_cmd + 40.0).abs() < 1e-9 && o.brake_torque.abs() < 1e-9);
        // Hard braking: machine at its limit, friction for the rest.
        let o = v.decide(&VcuInputs {
            accel_pedal_pct: 0.0,
            brake_pedal_pct: 100.0,
            ..at_speed()
        });
        assert!(
            (o.motor_torque_cmd + 250.0).abs() < 1e-9 && (o.brake_torque - 1500.0).abs() < 1e-9
        );
        // Near standstill: friction only. Contactors open: friction only, no torque.
        let o = v.decide(&VcuInputs {
            accel_pedal_pct: 0.0,
            brake_pedal_pct: 10.0,
            motor_speed_rad_s: 5.0,
            motor_torque_max_nm: 250.0,
            motor_torque_min_nm: -250.0,
            discharge_limit_a: 1e4,
            charge_limit_a: 1e4,
            bus_voltage_prev_v: 360.0,
            closed: true,
        });
        assert!(o.motor_torque_cmd == 0.0 && (o.brake_torque - 400.0).abs() < 1e-9);
        let o = v.decide(&VcuInputs {
            accel_pedal_pct: 80.0,
            brake_pedal_pct: 10.0,
            motor_speed_rad_s: 100.0,
            motor_torque_max_nm: 250.0,
            motor_torque_min_nm: -250.0,
            discharge_limit_a: 1e4,
            charge_limit_a: 1e4,
            bus_voltage_prev_v: 360.0,
            closed: false,
        });
        assert!(o.motor_torque_cmd == 0.0 && (o.brake_torque - 400.0).abs() < 1e-9);
    }
}
