//! Structured errors of parameter loading and tables.

use thiserror::Error;

/// A lookup table that cannot be used.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum TableError {
    /// An axis value is not larger than the one before it.
    #[error(
        "axis {axis} is not strictly increasing: value {value} at index {index} follows {previous}"
    )]
    NonIncreasing {
        /// Axis name (or number when unnamed).
        axis: String,
        /// Index of the offending value.
        index: usize,
        /// The value before it.
        previous: f64,
        /// The offending value.
        value: f64,
    },
    /// An axis or a value is NaN or infinite.
    #[error("{what} holds a non-finite value at index {index}")]
    NonFinite {
        /// Which part of the table.
        what: String,
        /// Flat index of the value.
        index: usize,
    },
    /// The value array does not match the axes.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// An axis has no points.
    #[error("axis {0} is empty")]
    Empty(String),
    /// The table has the wrong number of axes.
    #[error("expected a {expected}-D table, found {found} axes")]
    Dimension {
        /// Expected number of axes.
        expected: usize,
        /// Axes found.
        found: usize,
    },
}

/// A parameter that is missing, malformed or out of range. `path` is the JSON path inside the
/// parameter file (`thermal.mass_kg`, `r0.axes[0].values`); the loader adds the file.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("{path}: {message}")]
pub struct ParamError {
    /// JSON path of the field.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

impl ParamError {
    /// A new error at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        ParamError {
            path: path.into(),
            message: message.into(),
        }
    }

    /// The same error with `prefix.` in front of its path.
    pub fn within(mut self, prefix: &str) -> Self {
        if !prefix.is_empty() {
            self.path = if self.path.is_empty() {
                prefix.to_string()
            } else {
                format!("{prefix}.{}", self.path)
            };
        }
        self
    }
}
