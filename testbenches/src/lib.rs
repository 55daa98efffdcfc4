//! # plant-testbenches
//!
//! Bench definitions, metrics, validation, diagnosis, calibration and the `p2sim`
//! command-line tool.
//!
//! Every component crate is named here: `inventory` drops the registrations of a crate no
//! binary names, and [`EXPECTED_KINDS`] is checked against the registry by a test.

pub mod bench;
pub mod benches;
pub mod builtin;
pub mod cli;
pub mod diagnose;
pub mod identify;
pub mod metrics;
pub mod regimes;
pub mod report;
pub mod resolver;
pub mod run;
pub mod source;
pub mod synth;

use plant_driver as _;
use plant_drivetrain as _;
use plant_emachine as _;
use plant_engine as _;
use plant_ess as _;
use plant_soft_ecus as _;

/// Every component kind the shipped crates register.
pub const EXPECTED_KINDS: &[&str] = &[
    "driver.pi",
    "drivetrain.chassis",
    "drivetrain.final_drive",
    "drivetrain.torque_converter",
    "drivetrain.transmission",
    "emachine.map",
    "engine.mean_value",
    "ess.accessory",
    "ess.hv_bus",
    "ess.thevenin",
    "soft_ecus.bms",
    "soft_ecus.ecm",
    "soft_ecus.hsc",
    "soft_ecus.mcu",
    "soft_ecus.tcm",
    "soft_ecus.vcu",
];
