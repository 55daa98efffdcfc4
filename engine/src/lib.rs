//! # plant-engine
//!
//! For: the engine model, standalone or as a component; the one E8 friction the ECM and HSC
//! call. Depends on: plant-core only.
//!
//! Mean-value engine `engine.mean_value` (reference SPEC 3.6, E1-E11 and E14): quasi-static
//! boost (E1), compressible throttle flow (E2-E3), speed-density cylinder flow (E4), the intake
//! manifold advanced with backward Euler (E5) by a fast safeguarded Newton solver, brake torque
//! from the `brake_torque(N, air)` map (E7), Heywood friction (E8-E9), fuel from the fuel map
//! (E10), engine-out emissions from the maps (E11), and the reported torque of (E14).
//!
//! - [`EngineParams`]: the reference engine files (both layouts), `ext`, optional `map_only`;
//! - [`Engine`]: the plain Rust model (`Engine::new`, `outputs`, `update`, `step` with
//!   [`EngineInputs`], steady-state helpers);
//! - [`friction`]: the Heywood friction (E8) as a pure function, shared with the controllers;
//! - [`MeanValueEngine`]: the registered component;
//! - [`advisor`]: measured ADVISOR fuel / WOT maps turned into a map-only parameter set.
//!
//! Bus units are SI (rad/s, K, Pa, kg/s, Nm, W); parameters keep the units of their files.
//! The rev limiter and all fuelling decisions belong to the ECM (`fuel_on` input).
//!
//! The model runs without the assembly, from the reference parameters:
//!
//! ```
//! use plant_engine::{Engine, EngineInputs};
//!
//! let json = include_str!("../../data/reference/wsu_p2/engine_lea.json");
//! let mut engine = Engine::from_json(&serde_json::from_str(json).unwrap()).unwrap();
//! let u = EngineInputs {
//!     throttle_pct: 30.0,
//!     fuel_on: true,
//!     speed_rad_s: 2000.0 / plant_core::units::RPM_PER_RAD_S,
//!     ..EngineInputs::default()
//! };
//! let mut o = engine.step(0.01, &u);
//! for _ in 0..200 {
//!     o = engine.step(0.01, &u);
//! }
//! // Part throttle: the manifold settles below ambient, the engine drives and burns fuel.
//! assert!(engine.manifold_pressure() < 101_325.0);
//! assert!(o.torque > 0.0 && o.fuel_rate > 0.0);
//! assert!(engine.fuel_used() > 0.0);
//! ```

pub mod advisor;
pub mod component;
pub mod friction;
pub mod model;
pub mod params;

pub use component::MeanValueEngine;
pub use friction::{friction_torque, Friction};
pub use model::{EmissionTotals, Engine, EngineInputs, EngineOutputs};
pub use params::{EngineExt, EngineParams, MapOnlyParams};

// The model-extension catalogue entries this crate's components carry (see
// `plant_core::extension`); the equations are in the components' `ext` parameters.
plant_core::register_extension!(plant_core::Extension {
    id: "engine.fuel_scale",
    kind: MeanValueEngine::KIND,
    cause: "The engine burns more or less fuel for the same torque than its fuel map says (another calibration, fuel or injector).",
    reveals: "steady operating points with the fuel flow logged",
    params: &[plant_core::ExtParam { key: "fuel_scale", unit: "-", lo: 0.5, hi: 1.5, neutral: 1.0 }],
});
plant_core::register_extension!(plant_core::Extension {
    id: "engine.manifold_lag",
    kind: MeanValueEngine::KIND,
    cause: "The intake manifold fills more slowly or quickly than modelled: the engine torque lags throttle changes with another time constant.",
    reveals: "throttle steps with the manifold pressure logged at a high rate",
    params: &[plant_core::ExtParam { key: "manifold_volume_scale", unit: "-", lo: 0.2, hi: 10.0, neutral: 1.0 }],
});
