//! # plant-soft-ecus
//!
//! The soft ECUs of the shipped vehicles: `soft_ecus.ecm` (engine control), `soft_ecus.mcu`
//! (motor controller), `soft_ecus.tcm` (shift schedule and lock-up), `soft_ecus.bms`
//! (contactors, limits, protections) and `soft_ecus.hsc` (the reference supervisory strategy)
//! of the P2 hybrid, and `soft_ecus.vcu` (the supervisory controller of a battery-electric
//! vehicle).
//!
//! Each ECU's module holds the plain model ([`mcu::Mcu`], [`hsc::Hsc`], ...) with a direct
//! API (an inputs struct in, a decision or outputs struct out); its `component` submodule
//! holds the public `ports` (re-exported as `<ecu>::ports`, for the typed builder), the thin
//! [`plant_core::Component`] wrapper ([`mcu::McuComponent`], ...) and the registration. The
//! wrapper only reads the fixed-size port views into the inputs struct and writes the outputs
//! back.
//!
//! Where a controller needs a plant's equation it calls the one pure function of the crate
//! that owns the physics: the engine friction (E8) of [`plant_engine::friction`], the torque
//! curves (M1) of [`plant_emachine::curves`], the power chain (M2-U1) of
//! [`plant_emachine::power`]. The bus codes (BMS state, HSC mode) are
//! [`plant_core::codes`].
//!
//! A controller runs without the assembly:
//!
//! ```
//! use plant_core::codes::HscMode;
//! use plant_soft_ecus::hsc::{Hsc, HscInputs};
//!
//! let f = |s: &str| -> serde_json::Value { serde_json::from_str(s).unwrap() };
//! let params = serde_json::json!({
//!     "hsc": f(include_str!("../../data/reference/wsu_p2/hsc.json")),
//!     "emachine": f(include_str!("../../data/reference/wsu_p2/emachine.json")),
//!     "mcu": f(include_str!("../../data/reference/wsu_p2/mcu.json")),
//!     "engine": f(include_str!("../../data/reference/wsu_p2/engine_lea.json")),
//!     "driveline": f(include_str!("../../data/reference/wsu_p2/driveline.json")),
//!     "chassis": f(include_str!("../../data/reference/wsu_p2/chassis.json")),
//!     "accessories": f(include_str!("../../data/reference/wsu_p2/accessories.json")),
//! });
//! let mut hsc = Hsc::new(plant_core::params::from_value(&params).unwrap()).unwrap();
//! // Full pedal at 2000 rpm, HV available, 50 % SOC: charge depleting, the engine starts
//! // (the motor alone is short of the demand) and the motor assists at its limit.
//! let u = HscInputs {
//!     accel_pedal_pct: 100.0,
//!     shaft_speed_rad_s: 2000.0 / plant_core::units::RPM_PER_RAD_S,
//!     vehicle_speed_mps: 15.0,
//!     tc_locked: true,
//!     gear: 3.0,
//!     ..HscInputs::default()
//! };
//! let y = hsc.step(&u);
//! assert_eq!(HscMode::from_code(y.mode_id), Some(HscMode::Cd));
//! assert!(y.engine_on);
//! assert!(y.motor_torque_cmd_nm > 0.0 && y.motor_torque_cmd_nm == y.motor_torque_max_nm);
//! ```

pub mod bms;
pub mod ecm;
pub mod hsc;
pub mod mcu;
pub mod tcm;
pub mod vcu;

/// A flag as a bus value: 1 for true, 0 for false.
#[inline(always)]
fn flag(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

// The model-extension catalogue entries this crate's components carry (see
// `plant_core::extension`); the equations are in the components' `ext` parameters.
plant_core::register_extension!(plant_core::Extension {
    id: "emachine.torque_slew",
    kind: mcu::Mcu::KIND,
    cause: "The motor controller limits the torque slew rate: the delivered torque ramps toward the command instead of stepping.",
    reveals: "fast torque-command steps logged at a high rate",
    params: &[plant_core::ExtParam { key: "torque_slew_Nm_per_s", unit: "Nm/s", lo: 100.0, hi: 20000.0, neutral: 0.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "engine.idle_control",
    kind: ecm::EcmComponent::KIND,
    cause:
        "The idle-speed controller targets another speed or acts with other gains than modelled.",
    reveals: "idle periods with load changes, engine speed logged",
    params: &[
        plant_core::ExtParam {
            key: "idle_speed_offset_rpm",
            unit: "rpm",
            lo: -300.0,
            hi: 300.0,
            neutral: 0.0
        },
        plant_core::ExtParam {
            key: "idle_gain_scale",
            unit: "-",
            lo: 0.1,
            hi: 10.0,
            neutral: 1.0
        }
    ],
});
