//! # plant-drivetrain
//!
//! For: converter, transmission, final drive and chassis, standalone or as components.
//! Depends on: plant-core only.
//!
//! The mechanical path from the P2 shaft to the road, forward-facing: torques flow from the
//! shaft to the wheels, speeds flow back from the states (vehicle speed, open-converter shaft
//! speed), and the inertia of the rotating parts travels as a signal (`reflected_inertia`) so
//! that a locked converter puts `J_shaft` into the equivalent mass of the chassis (SPEC C7).
//!
//! Registered kinds:
//!
//! | kind | model | parameters |
//! |---|---|---|
//! | `drivetrain.torque_converter` | [`TorqueConverter`]: K-factor converter with lock-up clutch and the shaft state (T1-T6) | `{"torque_converter": ..., "driveline": ...}` |
//! | `drivetrain.transmission` | [`Transmission`]: 8-speed gearbox, spin loss and mesh efficiency (D1-D3) | `driveline.json` |
//! | `drivetrain.final_drive` | [`FinalDrive`]: final drive and differential (D4) | `driveline.json` |
//! | `drivetrain.chassis` | [`Chassis`]: road load, brakes, longitudinal dynamics (C1-C8) | `chassis.json` |
//!
//! Each model is a plain type with a direct API (`Chassis::step`, `TorqueConverter::step`,
//! `Transmission::evaluate`, `FinalDrive::axle_torque`); its `component` module holds the
//! ports and the thin [`plant_core::Component`] wrapper, and the model's `KIND` constant names
//! the registered kind.
//!
//! Sign conventions: torques are positive when they drive the vehicle forward (shaft to
//! wheels); speeds are never negative (forward driving only); a `loss_power` or a road-load
//! power is positive when it takes energy from the vehicle.

pub mod chassis;
pub mod driveline;
pub mod final_drive;
pub mod torque_converter;
pub mod transmission;

pub use chassis::{Chassis, ChassisExt, ChassisForces, ChassisInputs, ChassisParams};
pub use driveline::{DrivelineExt, DrivelineParams};
pub use final_drive::FinalDrive;
pub use torque_converter::{
    ConverterInputs, ConverterStep, ConverterTorques, LockupParams, TorqueConverter,
    TorqueConverterParams,
};
pub use transmission::{Transmission, TransmissionOutput, NUM_GEARS};

/// rad/s per rpm.
pub(crate) const RPM_TO_RAD_S: f64 = std::f64::consts::PI / 30.0;

// The model-extension catalogue entries this crate's components carry (see
// `plant_core::extension`); the equations are in the components' `ext` parameters.
plant_core::register_extension!(plant_core::Extension {
    id: "driveline.spin_loss",
    kind: Transmission::KIND,
    cause: "The transmission loses more torque than modelled, growing with speed (a + b w: a modified or different gearbox, cold oil).",
    reveals: "coasting in gear at several speeds with no torque demand",
    params: &[plant_core::ExtParam { key: "spin_loss_a_Nm", unit: "Nm", lo: -5.0, hi: 60.0, neutral: 0.0 }, plant_core::ExtParam { key: "spin_loss_b_Nm_s_per_rad", unit: "Nm s/rad", lo: -0.05, hi: 0.5, neutral: 0.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "chassis.road_load",
    kind: Chassis::KIND,
    cause: "An extra road-load force A + B v + C v^2 acts on the vehicle (tyres, dragging brakes, aerodynamics, a roof box).",
    reveals: "coast-downs over a wide speed range (drag at constant speed, without acceleration)",
    params: &[plant_core::ExtParam { key: "road_load_a_N", unit: "N", lo: -300.0, hi: 800.0, neutral: 0.0 }, plant_core::ExtParam { key: "road_load_b_N_s_per_m", unit: "N s/m", lo: -20.0, hi: 40.0, neutral: 0.0 }, plant_core::ExtParam { key: "road_load_c_N_s2_per_m2", unit: "N s2/m2", lo: -0.5, hi: 1.0, neutral: 0.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "chassis.mass",
    kind: Chassis::KIND,
    cause:
        "The vehicle is heavier or lighter than modelled (payload, passengers, a different build).",
    reveals: "hard accelerations (mass acts only while the speed changes)",
    params: &[plant_core::ExtParam {
        key: "extra_mass_kg",
        unit: "kg",
        lo: -400.0,
        hi: 1200.0,
        neutral: 0.0
    }],
});
