//! Assembly errors: each names the topology path, the thing and the alternatives.

use plant_core::Quantity;
use thiserror::Error;

/// Why a topology cannot be assembled or run.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum AssemblyError {
    /// The topology JSON is malformed.
    #[error("topology {file}: {message}")]
    Topology {
        /// File or name of the topology.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// Two components share an id.
    #[error("components[{index}]: duplicate component id \"{id}\"")]
    DuplicateId {
        /// Index in `components`.
        index: usize,
        /// The id.
        id: String,
    },
    /// A component names a kind nobody registered.
    #[error("component \"{id}\": unknown kind \"{kind}\"; known kinds: {known}")]
    UnknownKind {
        /// Component id.
        id: String,
        /// The kind asked for.
        kind: String,
        /// Registered kinds, comma-separated.
        known: String,
    },
    /// A parameter file cannot be read or parsed.
    #[error("component \"{id}\": parameter file {file}: {message}")]
    ParamFile {
        /// Component id.
        id: String,
        /// File reference.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A parameter is missing, malformed or out of range.
    #[error("component \"{id}\" ({kind}){file}: parameter {path}: {message}")]
    Param {
        /// Component id.
        id: String,
        /// Its kind.
        kind: String,
        /// `" in <file>"` or empty.
        file: String,
        /// JSON path of the field.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A path names no component.
    #[error("{context}: no component \"{id}\"; components: {known}")]
    UnknownComponent {
        /// Where the path appears (`connections[3].from`).
        context: String,
        /// The id asked for.
        id: String,
        /// Ids of the topology.
        known: String,
    },
    /// A path names no port of its component.
    #[error("{context}: {id} has no {direction} \"{port}\"; {direction}s: {known}")]
    UnknownPort {
        /// Where the path appears.
        context: String,
        /// Component id.
        id: String,
        /// `input` or `output`.
        direction: &'static str,
        /// The port asked for.
        port: String,
        /// The component's ports of that direction.
        known: String,
    },
    /// A path is not `"<id>.<port>"`.
    #[error("{context}: \"{path}\" is not of the form \"<component>.<port>\"")]
    BadPath {
        /// Where.
        context: String,
        /// The text.
        path: String,
    },
    /// A connection joins different quantities.
    #[error("{context}: cannot connect {from} ({from_q}) to {to} ({to_q})")]
    QuantityMismatch {
        /// Where.
        context: String,
        /// Source path.
        from: String,
        /// Source quantity.
        from_q: Quantity,
        /// Destination path.
        to: String,
        /// Destination quantity.
        to_q: Quantity,
    },
    /// An input is driven by two sources.
    #[error("{context}: input {input} is driven twice (already by {first})")]
    DrivenTwice {
        /// Where the second driver appears.
        context: String,
        /// The input.
        input: String,
        /// The first driver.
        first: String,
    },
    /// Inputs nobody drives.
    #[error("inputs not driven by any connection or log signal: {inputs}")]
    Undriven {
        /// The inputs, comma-separated.
        inputs: String,
    },
    /// A bound log signal is missing and has no default.
    #[error("{context}: the log has no signal \"{signal}\" for {input} (give it in the log, or as a constant)")]
    MissingSignal {
        /// Where.
        context: String,
        /// Signal name.
        signal: String,
        /// Input path.
        input: String,
    },
    /// A signal source failed (unit conversion, say).
    #[error("{context}: {message}")]
    Source {
        /// Where.
        context: String,
        /// What is wrong.
        message: String,
    },
    /// A `--set` override does not apply.
    #[error("--set {path}: {message}")]
    Override {
        /// The override path.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A job longer than the step limit ([`crate::limits::MAX_STEPS`] unless allowed more).
    #[error("{cause}: {steps} steps of {dt} s exceed the limit of {limit} steps (--max-steps N allows more; docs/LIMITS.md)")]
    TooManySteps {
        /// The step count asked for.
        steps: String,
        /// The step, s.
        dt: String,
        /// The limit.
        limit: u64,
        /// What sets the duration.
        cause: String,
    },
    /// A bad step or option.
    #[error("{0}")]
    Invalid(String),
}
