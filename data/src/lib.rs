//! Measured-log reading (LOG_SCHEMA), column maps, units, and the embedded reference parameter sets.
//!
//! - [`signals`]: the LOG_SCHEMA signal table (name, canonical unit, quantity) and conversions
//!   between canonical units and the SI bus;
//! - [`log`]: [`Log`], read from CSV / `.csv.gz` with unit brackets, zero-order hold of gaps,
//!   errors naming file, row and column; [`Sampler`] for O(1) sequential sampling;
//! - [`maps`]: [`ColumnMap`], JSON column maps for other loggers' exports (shipped:
//!   `panasonic_18650pf`, `bmw_i3_tum`, `fastsim_cycle`);
//! - [`writer`]: [`LogWriter`], a streaming CSV writer the reader round-trips;
//! - [`reference`]: the embedded `wsu_p2` reference parameter files.

pub mod error;
pub mod log;
pub mod maps;
pub mod reference;
pub mod signals;
pub mod writer;

pub use error::LogError;
pub use log::{grade_from_elevation, Column, Log, Sampler};
pub use maps::{ColumnMap, Derive, MapEntry, RepeatedTime};
pub use reference::{parameter_sets, reference_file, reference_files};
pub use signals::{signal, signals, Signal};
pub use writer::LogWriter;
