//! # plant-vehicle-assembly
//!
//! For: composing registered components into a runnable vehicle or bench. Depends on:
//! plant-core only (components are found through the registry, never named).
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
//! - the one run loop ([`Assembly::run_observed`]): no heap allocation, string lookup or map
//!   per step (indices resolved at build), a check for non-finite values, an observer hook
//!   and a decimated, streamed [`Recorder`].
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
pub mod run;
pub mod schedule;
pub mod series;
pub mod topology;

pub use assembly::{Assembly, BuildOptions, LoopStats, NoSignals, RecordColumn, SignalSource};
pub use error::{AssemblyError, TopologyError};
pub use limits::{step_count, MAX_STEPS};
pub use overlay::{Overlay, Resolved};
pub use resolve::{parse_value, FileResolver};
pub use run::{NoSink, NonFinite, Recorder, RowSink, Step, FINITE_CHECK_STEPS};
pub use schedule::ScheduleBlock;
pub use series::{Sampler, Series};
pub use topology::{ComponentSpec, Connection, InputBinding, Interp, RecordSpec, Topology};
