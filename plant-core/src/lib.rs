//! # plant-core
//!
//! For: the types every crate shares. Depends on: no p2sim crate (serde, thiserror, inventory
//! only).
//!
//! The foundation every p2sim component stands on:
//!
//! - [`Quantity`] and [`units`]: what a signal is, how its units convert to SI, and the unit
//!   constants (`RPM_PER_RAD_S`, `ZERO_CELSIUS_K`);
//! - [`In`] / [`Out`] typed port handles, [`InputPort`] / [`OutputPort`] declarations
//!   (with start value and direct feedthrough) and the [`ports!`] macro that keeps the two in step;
//! - the [`Component`] trait: pure [`Component::outputs`], once-per-step [`Component::update`];
//! - the [`ComponentKind`] registry (`inventory`), with `"<crate>.<model>"` kind names;
//! - [`Table1D`] / [`Table2D`] lookup tables (linear / bilinear, clamped, strictly increasing axes
//!   checked at load) in the reference parameter format;
//! - [`codes`]: the bus codes (BMS states and faults, HSC modes) as enums, each with its one
//!   encoding;
//! - structured errors ([`ParamError`], [`TableError`]) and parameter validation helpers.
//!
//! Every value on the signal bus is an `f64` in SI units (K, Pa, rad/s, m/s, kg/s, W, ...), with
//! three documented exceptions that are engineering norms of the reference: percentages (`%`),
//! indices (gear, mode, state) and flags (0/1).

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod codes;
pub mod component;
pub mod error;
pub mod extension;
pub mod params;
pub mod port;
pub mod quantity;
pub mod registry;
pub mod table;
pub mod text;
pub mod units;

pub use component::{Component, StepCtx};
pub use error::{ParamError, TableError};
pub use extension::{extensions, find_extension, ExtParam, Extension};
pub use port::{
    fixed_outputs, FixedInputs, FixedOutputs, In, InputPort, Inputs, Out, OutputPort, Outputs,
};
pub use quantity::{q, Quantity, QuantityType};
pub use registry::{find_kind, kinds, BuildCtx, ComponentKind};
pub use table::{GridCell, Table1D, Table2D, TableSpec};

/// Re-exported so that the [`ports!`] and registration macros work in dependent crates.
pub use inventory;
