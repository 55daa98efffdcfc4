//! # plant-ess
//!
//! Battery (energy storage system) models: the Thevenin 1-RC cell and its 2-RC (dual
//! polarisation) variant scaled to a pack, coulomb counting, the lumped thermal model, the HV
//! bus junction and accessory loads, and parameter identification from HPPC/OCV tests.
//!
//! Sign convention everywhere: current positive = discharge (drawn from the pack).
//!
//! - [`Cell`]: one cell (B1-B3, B6) with the tables read at its state;
//! - [`Pack`]: `Ns x Np` cells + lumped thermal model (B4-B5, B7), the `ess.thevenin` component;
//! - [`HvBus`]: the `ess.hv_bus` junction (B8 routing, Q1 precharge);
//! - [`Accessory`]: the `ess.accessory` load (A1);
//! - [`EssParams`], [`AccessoryParams`]: the parameter files.
//!
//! SOC is not limited by the plant (the BMS and HSC do that), but coulomb counting is kept
//! physical: the integrated SOC is clamped to [0, 100] %.

pub mod bus;
pub mod cell;
pub mod identify;
pub mod pack;
pub mod params;

pub use bus::{Accessory, BusState, HvBus};
pub use cell::{rc_exact_step, Cell, CellCoeffs, CellTables, RcBranch, StepEnergy};
pub use pack::{EnergyLedger, Pack, PowerSolution};
pub use params::{
    AccessoryExt, AccessoryParams, DualPolarizationParams, EssExt, EssParams, ModelKind,
    ThermalParams,
};
