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

// The model-extension catalogue entries this crate's components carry (see
// `plant_core::extension`); the equations are in the components' `ext` parameters.
plant_core::register_extension!(plant_core::Extension {
    id: "engine.fuel_scale",
    kind: "engine.mean_value",
    cause: "The engine burns more or less fuel for the same torque than its fuel map says (another calibration, fuel or injector).",
    params: &[plant_core::ExtParam { key: "fuel_scale", unit: "-", lo: 0.5, hi: 1.5, neutral: 1.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "engine.manifold_lag",
    kind: "engine.mean_value",
    cause: "The intake manifold fills more slowly or quickly than modelled: the engine torque lags throttle changes with another time constant.",
    params: &[plant_core::ExtParam { key: "manifold_volume_scale", unit: "-", lo: 0.2, hi: 10.0, neutral: 1.0 }],
});
