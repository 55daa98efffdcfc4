//! # plant-vehicle-assembly
//!
//! Turns a topology JSON into a checked, scheduled assembly and runs it:
//!
//! - a topology from JSON, complete or an overlay of a `$base` topology ([`overlay`]), or
//!   from Rust through the typed builder ([`builder`]);
//! - every component built through the registry from its (resolved) parameters;
//! - every port resolved, quantities checked, every input driven exactly once (by a
//!   connection, a log signal, or left at its start value when optional);
//! - the output-port graph with the declared direct feedthrough, its strongly connected
//!   components, an evaluation order, and algebraic loops torn and solved each step (secant or
//!   Newton, warm-started), or broken by an explicit `"delay": 1` connection;
//! - external inputs bound to log columns or a cycle, sampled with cursors;
//! - a step loop with no heap allocation, string lookup or map (indices resolved at build);
//! - the recorded columns, read after each evaluation and streamed by the caller.
//!
//! Components are found through `plant_core`'s registry only: this crate depends on no
//! component crate.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod assembly;
pub mod builder;
pub mod error;
pub mod limits;
pub mod overlay;
pub mod resolve;
mod schedule;
pub mod series;
pub mod topology;

pub use assembly::{Assembly, BuildOptions, LoopStats, NoSignals, RecordColumn, SignalSource};
pub use error::{AssemblyError, TopologyError};
pub use limits::{step_count, MAX_STEPS};
pub use overlay::{Overlay, Resolved};
pub use resolve::{parse_value, FileResolver};
pub use series::{Sampler, Series};
pub use topology::{ComponentSpec, Connection, InputBinding, Interp, RecordSpec, Topology};
