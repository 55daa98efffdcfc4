//! # plant-engine
//!
//! Mean-value engine `engine.mean_value` (reference SPEC 3.6, E1-E11 and E14): quasi-static
//! boost (E1), compressible throttle flow (E2-E3), speed-density cylinder flow (E4), the intake
//! manifold advanced with backward Euler (E5) by a fast safeguarded Newton solver, brake torque
//! from the `brake_torque(N, air)` map (E7), Heywood friction (E8-E9), fuel from the fuel map
//! (E10), engine-out emissions from the maps (E11), and the reported torque of (E14).
//!
//! - [`EngineParams`]: the reference engine files (both layouts), `ext`, optional `map_only`;
//! - [`Engine`]: the plain Rust model (`Engine::new`, `outputs`, `update`, `step`, steady-state
//!   helpers);
//! - [`MeanValueEngine`]: the registered component;
//! - [`advisor`]: measured ADVISOR fuel / WOT maps turned into a map-only parameter set.
//!
//! Bus units are SI (rad/s, K, Pa, kg/s, Nm, W); parameters keep the units of their files.
//! The rev limiter and all fuelling decisions belong to the ECM (`fuel_on` input).

pub mod advisor;
pub mod component;
pub mod model;
pub mod params;

pub use component::MeanValueEngine;
pub use model::{EmissionTotals, Engine, EngineOutputs};
pub use params::{EngineExt, EngineParams, MapOnlyParams};
