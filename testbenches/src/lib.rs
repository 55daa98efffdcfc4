//! # plant-testbenches
//!
//! For: benches, metrics and validation, the library a binding or a downstream crate calls.
//! Depends on: the component crates, the assembly, cycles and data; never on clap or a terminal.
//!
//! A topology runs on a measured log or a drive cycle and is compared per signal and per
//! operating regime; progress goes through [`run::Progress`].
//!
//! Every component crate is named here: `inventory` drops the registrations of a crate no
//! binary names, and [`EXPECTED_KINDS`] is checked against the registry by a test.

pub mod bench;
pub mod benches;
pub mod builtin;
pub mod metrics;
pub mod regimes;
pub mod resolver;
pub mod run;
pub mod source;

use plant_driver as _;
use plant_drivetrain as _;
use plant_emachine as _;
use plant_engine as _;
use plant_ess as _;
use plant_soft_ecus as _;

/// Every component kind the shipped crates register.
pub const EXPECTED_KINDS: &[&str] = &[
    plant_driver::PedalFeedforwardDriver::KIND,
    plant_driver::Driver::KIND,
    plant_drivetrain::Chassis::KIND,
    plant_drivetrain::FinalDrive::KIND,
    plant_drivetrain::TorqueConverter::KIND,
    plant_drivetrain::Transmission::KIND,
    plant_emachine::EMachineComponent::KIND,
    plant_engine::MeanValueEngine::KIND,
    plant_ess::Accessory::KIND,
    plant_ess::HvBus::KIND,
    plant_ess::Pack::KIND,
    plant_soft_ecus::bms::Bms::KIND,
    plant_soft_ecus::ecm::EcmComponent::KIND,
    plant_soft_ecus::hsc::Hsc::KIND,
    plant_soft_ecus::mcu::Mcu::KIND,
    plant_soft_ecus::tcm::Tcm::KIND,
    plant_soft_ecus::vcu::Vcu::KIND,
];

/// Every model-extension id of the catalogue.
pub const EXPECTED_EXTENSIONS: &[&str] = &[
    "accessory.load",
    "chassis.mass",
    "chassis.road_load",
    "driveline.spin_loss",
    "emachine.loss_scale",
    "emachine.torque_slew",
    "engine.fuel_scale",
    "engine.idle_control",
    "engine.manifold_lag",
    "ess.capacity",
    "ess.ocv_offset",
    "ess.polarization",
    "ess.rate_polarization",
    "ess.resistance",
    "ess.thermal",
    "signal.delay",
];

#[cfg(test)]
mod tests {
    #[test]
    fn registries_hold_every_kind_and_extension() {
        let kinds: Vec<&str> = plant_core::kinds().iter().map(|k| k.kind).collect();
        for k in super::EXPECTED_KINDS {
            assert!(
                kinds.contains(k),
                "kind {k} not registered; registered: {kinds:?}"
            );
        }
        let exts: Vec<&str> = plant_core::extensions().iter().map(|e| e.id).collect();
        for e in super::EXPECTED_EXTENSIONS {
            assert!(
                exts.contains(e),
                "extension {e} not registered; registered: {exts:?}"
            );
        }
        // Each extension names a registered kind (or the input delay) and sane bounds.
        for e in plant_core::extensions() {
            assert!(
                e.kind == plant_core::extension::INPUT_DELAY || kinds.contains(&e.kind),
                "{} extends unknown kind {}",
                e.id,
                e.kind
            );
            for p in e.params {
                assert!(p.lo < p.hi, "{}.{}: bounds", e.id, p.key);
            }
        }
    }
}
