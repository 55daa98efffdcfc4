//! # plant-ess
//!
//! For: the pack, bus and accessory models, standalone or as components. Depends on:
//! plant-core only (nalgebra and levenberg-marquardt only with the `identify` feature).
//!
//! Battery (energy storage system) models: the Thevenin 1-RC cell and its 2-RC (dual
//! polarisation) variant scaled to a pack, coulomb counting, the lumped thermal model, the HV
//! bus junction and accessory loads, and parameter identification from HPPC/OCV tests
//! (module `identify`, behind the cargo feature `identify`, which brings the least-squares
//! dependencies).
//!
//! Sign convention everywhere: current positive = discharge (drawn from the pack).
//!
//! - [`Cell`]: one cell (B1-B3, B6) with the tables read at its state;
//! - [`Pack`]: `Ns x Np` cells + lumped thermal model (B4-B5, B7), the `ess.thevenin` component;
//! - [`HvBus`]: the `ess.hv_bus` junction (B8 routing, Q1 precharge);
//! - [`Accessory`]: the `ess.accessory` load (A1);
//! - [`EssParams`], [`AccessoryParams`]: the parameter files (serde both ways).
//!
//! Each model is a plain type with a direct API; its `component` module (`pack::component`,
//! `bus::component`) holds the ports and the thin [`plant_core::Component`] wrapper, and the
//! model's `KIND` constant names the registered kind.
//!
//! SOC is not limited by the plant (the BMS and HSC do that), but coulomb counting is kept
//! physical: the integrated SOC is clamped to [0, 100] %.

pub mod bus;
pub mod cell;
#[cfg(feature = "identify")]
pub mod identify;
pub mod pack;
pub mod params;

pub use bus::{Accessory, BusLoads, BusState, HvBus, HvBusParams};
pub use cell::{rc_exact_step, Cell, CellCoeffs, CellTables, RcBranch, StepEnergy};
pub use pack::{EnergyLedger, Pack, PowerSolution};
pub use params::{
    AccessoryExt, AccessoryParams, DualPolarizationParams, EssExt, EssParams, ModelKind,
    SlowPolarizationParams, ThermalParams,
};

// The model-extension catalogue entries this crate's components carry (see
// `plant_core::extension`); the equations are in the components' `ext` parameters.
plant_core::register_extension!(plant_core::Extension {
    id: "ess.resistance",
    kind: Pack::KIND,
    cause: "The cells' ohmic (series) resistance differs from the model's: the instantaneous voltage drop under load is larger or smaller (ageing, temperature, contacts).",
    reveals: "current steps (the instantaneous voltage jump at a step is the ohmic resistance alone)",
    params: &[plant_core::ExtParam { key: "r0_scale", unit: "-", lo: 0.3, hi: 3.0, neutral: 1.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "ess.capacity",
    kind: Pack::KIND,
    cause: "The usable cell capacity differs from the model's (ageing, another cell): the SOC moves faster or slower per ampere-hour.",
    reveals: "a wide SOC swing at a known charge throughput",
    params: &[plant_core::ExtParam { key: "capacity_scale", unit: "-", lo: 0.5, hi: 1.5, neutral: 1.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "ess.polarization",
    kind: Pack::KIND,
    cause: "The polarisation (diffusion) branch differs: its resistance and time constant shape the slow voltage sag under load and the recovery at rest.",
    reveals: "current steps followed by rests (the slow recovery after a step is the polarisation alone)",
    params: &[plant_core::ExtParam { key: "r1_scale", unit: "-", lo: 0.2, hi: 5.0, neutral: 1.0 }, plant_core::ExtParam { key: "tau_scale", unit: "-", lo: 0.2, hi: 5.0, neutral: 1.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "ess.rate_polarization",
    kind: Pack::KIND,
    cause: "The polarisation grows slower than the current (charge transfer, Butler-Volmer-like): a large current drops less voltage per ampere than a small one, which a resistance cannot carry.",
    reveals: "current pulses of several sizes at one state of charge (a linear branch drops the same voltage per ampere at every size)",
    // Off at its neutral 0 (no slope there: the factor is 1 - x^2 / 6), so it is scanned.
    params: &[plant_core::ExtParam { key: "rate_polarization_per_C", unit: "h", lo: 0.02, hi: 5.0, neutral: 0.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "ess.ocv_offset",
    kind: Pack::KIND,
    cause: "The open-circuit voltage curve is offset, by an amount that varies with SOC (another chemistry, hysteresis, a calibration error).",
    reveals: "rests at several states of charge (the relaxed voltage is the OCV alone)",
    params: &[plant_core::ExtParam { key: "ocv_offset_low_V", unit: "V", lo: -0.2, hi: 0.2, neutral: 0.0 }, plant_core::ExtParam { key: "ocv_offset_high_V", unit: "V", lo: -0.2, hi: 0.2, neutral: 0.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "ess.thermal",
    kind: Pack::KIND,
    cause: "The pack's heat capacity or its heat transfer to ambient differs: it warms and cools at another rate.",
    reveals: "the cell temperature logged through heating and cooling phases",
    params: &[plant_core::ExtParam { key: "heat_capacity_scale", unit: "-", lo: 0.2, hi: 5.0, neutral: 1.0 }, plant_core::ExtParam { key: "heat_transfer_scale", unit: "-", lo: 0.2, hi: 5.0, neutral: 1.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "accessory.load",
    kind: Accessory::KIND,
    cause: "An extra load draws constant power from the HV bus (heating, air conditioning, an auxiliary the controller does not know).",
    reveals: "standstill periods with the bus on (only a constant load draws power there)",
    params: &[plant_core::ExtParam { key: "extra_power_W", unit: "W", lo: -1000.0, hi: 6000.0, neutral: 0.0 }],
});
