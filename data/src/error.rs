//! [`LogError`]: everything that can go wrong reading a log or a column map.

use plant_core::text::{num, sig};
use thiserror::Error;

/// An error reading a log or a column map. Every variant names the file (or the map), and the
/// row (1-based line number in the file, the header being line 1) and column where there is one.
/// `Display` is one line, e.g. `pan.csv: row 17, column battery_current: "abc" is not a number`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LogError {
    /// A cell that is neither a number nor empty / `NaN`.
    #[error("{file}: row {row}, column {column}: \"{value}\" is not a number")]
    NonNumeric {
        /// File (or stream) name.
        file: String,
        /// 1-based line number in the file.
        row: u64,
        /// Column header as written in the file.
        column: String,
        /// The offending cell text.
        value: String,
    },
    /// An infinite value (`inf`, `-inf`, `1e999`).
    #[error("{file}: row {row}, column {column}: \"{value}\" is not finite")]
    NonFinite {
        /// File (or stream) name.
        file: String,
        /// 1-based line number in the file.
        row: u64,
        /// Column header as written in the file.
        column: String,
        /// The offending cell text.
        value: String,
    },
    /// `time` goes backwards or repeats a value.
    #[error("{file}: row {row}, column {column}: time {v} s does not increase (previous row: {p} s)", v = num(*.value), p = num(*.previous))]
    TimeNotIncreasing {
        /// File (or stream) name.
        file: String,
        /// 1-based line number in the file.
        row: u64,
        /// Column the time comes from (`time`, or a mapped source column).
        column: String,
        /// Time of the previous row, s.
        previous: f64,
        /// Time of this row, s.
        value: f64,
    },
    /// A time cell is empty or `NaN`: every row needs a time.
    #[error("{file}: row {row}, column {column}: time is missing")]
    MissingTime {
        /// File (or stream) name.
        file: String,
        /// 1-based line number in the file.
        row: u64,
        /// Column the time comes from.
        column: String,
    },
    /// A required column is absent (or never sampled).
    #[error("{file}: required column {column} is missing")]
    MissingColumn {
        /// File (or stream) name.
        file: String,
        /// The required signal.
        column: String,
    },
    /// A column map names a source column the file lacks.
    #[error("{file}: column map {map} takes {target} from column \"{source_column}\", which the file lacks")]
    MissingSource {
        /// File (or stream) name.
        file: String,
        /// Name of the column map.
        map: String,
        /// Signal the map would produce.
        target: String,
        /// The absent source column.
        source_column: String,
    },
    /// A unit that is not known, or not a unit of the signal's quantity.
    #[error("{file}: column {column}: unknown unit \"{unit}\"{expected}")]
    UnknownUnit {
        /// File (or map) name.
        file: String,
        /// Column header (or map target).
        column: String,
        /// The unit as written.
        unit: String,
        /// `" for Velocity (accepted: km/h, mph, ...)"`, or empty.
        expected: String,
    },
    /// A column map targets a name that is not a LOG_SCHEMA signal.
    #[error("{file}: \"{name}\" is not a LOG_SCHEMA signal")]
    UnknownSignal {
        /// Map name (or file).
        file: String,
        /// The unknown name.
        name: String,
    },
    /// The same signal appears twice (e.g. `vehicle_speed` and `vehicle_speed[mph]`).
    #[error("{file}: column {column} appears more than once")]
    DuplicateColumn {
        /// File (or stream) name.
        file: String,
        /// The repeated signal.
        column: String,
    },
    /// A row with more cells than the header, or text that is not CSV / UTF-8.
    #[error("{file}: row {row}: {message}")]
    Malformed {
        /// File (or stream) name.
        file: String,
        /// 1-based line number in the file.
        row: u64,
        /// What is wrong.
        message: String,
    },
    /// A value outside the plausible range of its signal (after the column map's scaling).
    #[error("{file}: row {row}, column {column}: {v} {unit} is outside the plausible range {lo}..{hi} {unit} of {signal} (docs/LOG_SCHEMA.md; --allow-implausible accepts it)", v = sig(*.value, 6), lo = num(.range.0), hi = num(.range.1))]
    Implausible {
        /// File (or stream) name.
        file: String,
        /// 1-based line number in the file.
        row: u64,
        /// Column header as written in the file (for a mapped signal: the source column and
        /// the signal it feeds).
        column: String,
        /// The LOG_SCHEMA signal.
        signal: &'static str,
        /// The value in the signal's canonical unit.
        value: f64,
        /// The canonical unit.
        unit: &'static str,
        /// The plausible range, canonical unit.
        range: (f64, f64),
    },
    /// Time jumps by more than the allowed multiple of the log's median row interval.
    #[error("{file}: rows {row_before}-{row}: time jumps {g} s, {r} times the log's median interval of {m} s (the limit is {limit} times; --hold-gaps holds the values across a gap; for a bench, --split-at-gaps runs each part on its own)", g = sig(*.gap_s, 6), m = sig(*.median_s, 4), r = num((.gap_s / .median_s).round()))]
    Gap {
        /// File (or stream) name.
        file: String,
        /// 1-based line number of the row before the gap.
        row_before: u64,
        /// 1-based line number of the row after the gap.
        row: u64,
        /// The gap, s.
        gap_s: f64,
        /// The median row interval of the log, s.
        median_s: f64,
        /// The allowed multiple of the median interval.
        limit: f64,
    },
    /// A column map that is not valid (bad JSON, unknown `derive`, unknown map name).
    #[error("column map {map}: {message}")]
    InvalidMap {
        /// Map name or file.
        map: String,
        /// What is wrong.
        message: String,
    },
    /// The file cannot be opened or read.
    #[error("{file}: {message}")]
    Io {
        /// File (or stream) name.
        file: String,
        /// The operating-system message.
        message: String,
    },
    /// No header, or no data rows.
    #[error("{file}: {message}")]
    Empty {
        /// File (or stream) name.
        file: String,
        /// `no header row` / `no data rows`.
        message: String,
    },
}

impl LogError {
    /// The file (or map) the error is about.
    pub fn file(&self) -> &str {
        match self {
            LogError::NonNumeric { file, .. }
            | LogError::NonFinite { file, .. }
            | LogError::TimeNotIncreasing { file, .. }
            | LogError::MissingTime { file, .. }
            | LogError::MissingColumn { file, .. }
            | LogError::MissingSource { file, .. }
            | LogError::UnknownUnit { file, .. }
            | LogError::UnknownSignal { file, .. }
            | LogError::DuplicateColumn { file, .. }
            | LogError::Malformed { file, .. }
            | LogError::Implausible { file, .. }
            | LogError::Gap { file, .. }
            | LogError::Io { file, .. }
            | LogError::Empty { file, .. } => file,
            LogError::InvalidMap { map, .. } => map,
        }
    }

    /// The 1-based line number the error is about, when there is one.
    pub fn row(&self) -> Option<u64> {
        match self {
            LogError::NonNumeric { row, .. }
            | LogError::NonFinite { row, .. }
            | LogError::TimeNotIncreasing { row, .. }
            | LogError::MissingTime { row, .. }
            | LogError::Implausible { row, .. }
            | LogError::Gap { row, .. }
            | LogError::Malformed { row, .. } => Some(*row),
            _ => None,
        }
    }

    /// The column the error is about, when there is one.
    pub fn column(&self) -> Option<&str> {
        match self {
            LogError::NonNumeric { column, .. }
            | LogError::NonFinite { column, .. }
            | LogError::TimeNotIncreasing { column, .. }
            | LogError::MissingTime { column, .. }
            | LogError::MissingColumn { column, .. }
            | LogError::Implausible { column, .. }
            | LogError::UnknownUnit { column, .. }
            | LogError::DuplicateColumn { column, .. } => Some(column),
            LogError::MissingSource { source_column, .. } => Some(source_column),
            LogError::UnknownSignal { name, .. } => Some(name),
            _ => None,
        }
    }
}
