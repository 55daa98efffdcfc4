//! Assembly errors: each names the topology path, the thing and the alternatives.

use plant_core::text::{clip, clip_marked, clip_to};
use plant_core::Quantity;
use thiserror::Error;

/// Longest file reference a message shows, characters (a long path stays whole).
const MAX_PATH: usize = 400;
/// Longest list of alternatives or free text (a parser's message) a message shows, characters.
const MAX_TEXT: usize = 2000;

/// Free text for a message (a parser's or the file system's): quoted and back-quoted runs
/// clipped (serde echoes an unknown field or a wrong string whole), the whole bounded.
fn text(message: &str) -> String {
    clip_to(&clip_marked(message), MAX_TEXT)
}

// Names from the topology (ids, kinds, ports, signals) are the user's text: every message
// shows them clipped ([`clip`]), so that it stays one short line whatever the file held.

/// `" in <file>"` for a parameter error from a file, else nothing.
fn in_file(file: &Option<String>) -> String {
    file.as_deref()
        .map(|f| format!(" in {}", clip_to(f, MAX_PATH)))
        .unwrap_or_default()
}

/// Why a topology cannot be assembled or run.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum AssemblyError {
    /// The topology JSON is malformed, or its overlay does not apply.
    #[error("topology {f}: {m}", f = clip_to(.file, MAX_PATH), m = text(&.message.detail_in(.file)))]
    Topology {
        /// File or name of the topology.
        file: String,
        /// What is wrong.
        message: TopologyError,
    },
    /// Two components share an id.
    #[error("components[{index}]: duplicate component id \"{i}\"", i = clip(.id))]
    DuplicateId {
        /// Index in `components`.
        index: usize,
        /// The id.
        id: String,
    },
    /// A component names a kind nobody registered.
    #[error("component \"{i}\": unknown kind \"{k}\"; known kinds: {known}", i = clip(.id), k = clip(.kind))]
    UnknownKind {
        /// Component id.
        id: String,
        /// The kind asked for.
        kind: String,
        /// Registered kinds, comma-separated.
        known: String,
    },
    /// A parameter file cannot be read or parsed.
    #[error("component \"{i}\": parameter file {f}: {m}", i = clip(.id), f = clip_to(.file, MAX_PATH), m = text(.message))]
    ParamFile {
        /// Component id.
        id: String,
        /// File reference.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A parameter is missing, malformed or out of range.
    #[error("component \"{i}\" ({kind}){f}: parameter {p}: {m}", i = clip(.id), f = in_file(.file), p = clip_to(.path, MAX_PATH), m = text(.message))]
    Param {
        /// Component id.
        id: String,
        /// Its kind.
        kind: String,
        /// The parameter file the value came from, when it came from one.
        file: Option<String>,
        /// JSON path of the field.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A path names no component.
    #[error("{context}: no component \"{i}\"; components: {k}", i = clip(.id), k = clip_to(.known, MAX_TEXT))]
    UnknownComponent {
        /// Where the path appears (`connections[3].from`).
        context: String,
        /// The id asked for.
        id: String,
        /// Ids of the topology.
        known: String,
    },
    /// A path names no port of its component.
    #[error("{context}: {i} has no {direction} \"{p}\"; {direction}s: {known}", i = clip(.id), p = clip(.port))]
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
    #[error("{context}: \"{p}\" is not of the form \"<component>.<port>\"", p = clip(.path))]
    BadPath {
        /// Where.
        context: String,
        /// The text.
        path: String,
    },
    /// A connection joins different quantities.
    #[error("{context}: cannot connect {f} ({from_q}) to {t} ({to_q})", f = clip(.from), t = clip(.to))]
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
    #[error("{context}: input {i} is driven twice (already by {f})", i = clip(.input), f = clip_to(.first, MAX_PATH))]
    DrivenTwice {
        /// Where the second driver appears.
        context: String,
        /// The input.
        input: String,
        /// The first driver.
        first: String,
    },
    /// Inputs nobody drives.
    #[error("inputs not driven by any connection or log signal: {i}", i = clip_to(.inputs, MAX_TEXT))]
    Undriven {
        /// The inputs, comma-separated.
        inputs: String,
    },
    /// A bound log signal is missing and has no default.
    #[error("{context}: the log has no signal \"{s}\" for {i} (give it in the log, or as a constant)", s = clip(.signal), i = clip(.input))]
    MissingSignal {
        /// Where.
        context: String,
        /// Signal name.
        signal: String,
        /// Input path.
        input: String,
    },
    /// A signal source failed (unit conversion, say).
    #[error("{c}: {m}", c = clip_to(.context, MAX_PATH), m = text(.message))]
    Source {
        /// Where.
        context: String,
        /// What is wrong.
        message: String,
    },
    /// A `--set` override does not apply.
    #[error("--set {p}: {m}", p = clip(.path), m = text(.message))]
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
        /// The largest number of steps a job may take.
        limit: u64,
        /// What sets the duration.
        cause: String,
    },
    /// A bad step or option.
    #[error("{0}")]
    Invalid(String),
}

/// Why a topology cannot be read: its JSON, its schema, or its overlay (`$base` and patches,
/// [`crate::overlay`]). `file` is the topology file the error is in (a `$base` of the file
/// asked for, maybe), `path` the JSON path inside it. The parser's messages (`Json`, `Schema`,
/// `ParamPath`) show whole, as the parser wrote them: [`AssemblyError::Topology`] and the
/// callers clip them.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum TopologyError {
    /// The text is not JSON (serde_json's message, with line and column).
    #[error("{f}{message}", f = prefix(.file))]
    Json {
        /// The topology file (empty for text given without a file).
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The JSON is not a topology (or not an overlay): a missing, unknown or mistyped field.
    #[error("{f}{path}: {message}", f = prefix(.file))]
    Schema {
        /// The topology file (empty for text given without a file).
        file: String,
        /// JSON path of the field (empty for the whole document).
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A `$base` cannot be read.
    #[error("{f}$base {b}: {m}", f = prefix(.file), b = clip_to(.base, MAX_PATH), m = text(.message))]
    Read {
        /// The overlay naming the base.
        file: String,
        /// The reference as written.
        base: String,
        /// What is wrong (the reader's message).
        message: String,
    },
    /// A topology is (through its `$base` chain) its own base.
    #[error("{f}$base {b}, which is already in this chain ({c}): an overlay loop", f = prefix(.file), b = clip_to(.base, MAX_PATH), c = clip_to(.chain, MAX_TEXT))]
    Loop {
        /// The overlay naming the base again.
        file: String,
        /// The base named again (resolved name).
        base: String,
        /// The chain, outermost first, `a -> b -> ...`.
        chain: String,
    },
    /// A `$base` chain longer than [`crate::overlay::MAX_OVERLAY_DEPTH`].
    #[error("{f}$base chain nests more than {depth} deep", f = prefix(.file))]
    TooDeep {
        /// The overlay whose base is one too many.
        file: String,
        /// The deepest `$base` chain accepted.
        depth: usize,
    },
    /// A patch entry does not apply to its base.
    #[error("{f}{p}: {m}", f = prefix(.file), p = clip_to(.path, MAX_PATH), m = text(.message))]
    Patch {
        /// The overlay holding the entry.
        file: String,
        /// JSON path of the entry (`remove_components[1]`, `components.hsc.params_merge`).
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A `--set`-style parameter path does not exist in a component's parameters
    /// ([`crate::resolve::set_path`]).
    #[error("{message}")]
    ParamPath {
        /// The dot-separated path asked for.
        path: String,
        /// What is wrong (names the keys there).
        message: String,
    },
}

impl TopologyError {
    /// The file the error is in (empty when the text came without a file).
    pub fn file(&self) -> &str {
        match self {
            TopologyError::Json { file, .. }
            | TopologyError::Schema { file, .. }
            | TopologyError::Read { file, .. }
            | TopologyError::Loop { file, .. }
            | TopologyError::TooDeep { file, .. }
            | TopologyError::Patch { file, .. } => file,
            TopologyError::ParamPath { .. } => "",
        }
    }

    /// The error as text under a heading that names `file` already: the error's own file is
    /// left out when it is that one (`builtin:` aside), so a message names each file once.
    pub fn detail_in(&self, file: &str) -> String {
        let full = self.to_string();
        let own = self.file();
        let same = !own.is_empty() && (own == file || own.strip_prefix("builtin:") == Some(file));
        match full.strip_prefix(&prefix(own)) {
            Some(rest) if same => rest.to_string(),
            _ => full,
        }
    }
}

/// `"<file>: "`, or nothing for text given without a file.
fn prefix(file: &str) -> String {
    if file.is_empty() {
        String::new()
    } else {
        format!("{}: ", clip_to(file, MAX_PATH))
    }
}
