//! # plant-soft-ecus
//!
//! Soft ECUs of the P2 vehicle, each a registered component:
//! `soft_ecus.ecm` (engine control), `soft_ecus.mcu` (motor controller), `soft_ecus.tcm`
//! (shift schedule and lock-up), `soft_ecus.bms` (contactors, limits, protections) and
//! `soft_ecus.hsc` (the reference supervisory strategy).

pub mod bms;
pub mod ecm;
pub mod hsc;
pub mod mcu;
pub mod tcm;
pub mod vcu;

// The model-extension catalogue entries this crate's components carry (see
// `plant_core::extension`); the equations are in the components' `ext` parameters.
plant_core::register_extension!(plant_core::Extension {
    id: "emachine.torque_slew",
    kind: mcu::Mcu::KIND,
    cause: "The motor controller limits the torque slew rate: the delivered torque ramps toward the command instead of stepping.",
    params: &[plant_core::ExtParam { key: "torque_slew_Nm_per_s", unit: "Nm/s", lo: 100.0, hi: 20000.0, neutral: 0.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "engine.idle_control",
    kind: ecm::EcmComponent::KIND,
    cause:
        "The idle-speed controller targets another speed or acts with other gains than modelled.",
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
