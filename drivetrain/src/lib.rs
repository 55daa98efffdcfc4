//! # plant-drivetrain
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
    ConverterTorques, LockupParams, TorqueConverter, TorqueConverterParams,
};
pub use transmission::{Transmission, TransmissionOutput, NUM_GEARS};

/// rad/s per rpm.
pub(crate) const RPM_TO_RAD_S: f64 = std::f64::consts::PI / 30.0;
