//! # plant-data
//!
//! For: reading and writing measured logs and shipping the reference parameters. Depends on:
//! plant-core only.
//!
//! Measured-log reading (LOG_SCHEMA), column maps, units, and the embedded reference parameter sets.
//!
//! - [`signals`](mod@signals): the LOG_SCHEMA signal table (name, canonical unit, quantity) and conversions
//!   between canonical units and the SI bus;
//! - [`log`]: [`Log`], read from CSV / `.csv.gz` with unit brackets, zero-order hold of gaps,
//!   errors naming file, row and column; [`Sampler`] for O(1) sequential sampling;
//! - [`maps`]: [`ColumnMap`], JSON column maps for other loggers' exports (shipped:
//!   `panasonic_18650pf`, `bmw_i3_tum`, `fastsim_cycle`);
//! - [`writer`]: [`LogWriter`], a streaming CSV writer the reader round-trips;
//! - [`reference`](mod@reference): the embedded `wsu_p2` reference parameter files.
//!
//! ```
//! use plant_data::Log;
//! let text = "time,vehicle_speed[mph],gear\n0,0,1\n1,10,\n2,20,2\n";
//! let log = Log::from_reader("demo.csv", text.as_bytes(), None).unwrap();
//! assert!((log.values("vehicle_speed").unwrap()[1] - 16.09344).abs() < 1e-9); // km/h
//! assert_eq!(log.values("gear").unwrap(), &[1.0, 1.0, 2.0]); // zero-order hold
//! let mut s = log.sampler("vehicle_speed").unwrap();
//! assert!((s.linear(0.5) - 8.04672).abs() < 1e-9);
//! let e = Log::from_reader("demo.csv", "time,gear\n0,x\n".as_bytes(), None).unwrap_err();
//! assert_eq!(e.to_string(), "demo.csv: row 2, column gear: \"x\" is not a number");
//! ```

pub mod error;
pub mod files;
pub mod log;
pub mod maps;
pub mod reference;
pub mod signals;
pub mod writer;

pub use error::LogError;
pub use files::{check_outputs, write_atomic, AtomicFile, OutputError};
pub use log::{grade_from_elevation, Column, GapPolicy, Log, ReadOptions, Sampler, GAP_LIMIT};
pub use maps::{ColumnMap, Derive, MapEntry, RepeatedTime};
pub use reference::{parameter_sets, reference_file, reference_files};
pub use signals::{signal, signals, Signal};
pub use writer::{LogWriter, Precision, OUTPUT_PRECISION};
