//! The topology JSON: components, connections, external inputs and what to record.
//!
//! ```json
//! {
//!   "name": "ess_bench",
//!   "time_step_s": 0.01,
//!   "components": [
//!     {"id": "ess", "kind": "ess.thevenin", "params": "ess.json"}
//!   ],
//!   "connections": [ {"from": "ess.voltage", "to": "bms.pack_voltage_prev", "delay": 1} ],
//!   "inputs": [ {"to": "ess.current", "signal": "battery_current", "interp": "hold"} ],
//!   "record": [ {"signal": "battery_voltage", "from": "ess.voltage"} ]
//! }
//! ```
//!
//! Parameter references (`params`) are resolved before a component is built:
//! 1. a string names a JSON file, relative to the topology (or `builtin:<path>` for a file
//!    shipped inside p2sim);
//! 2. an object with a `"$base"` key loads that file and merges the other keys over it
//!    (recursively for nested objects);
//! 3. in an object, every top-level string value ending in `.json` is replaced by that file,
//!    resolved by the same rules (how a controller receives several reference files).
//!
//! A topology file may instead name a `"$base"` topology file and patch it (an overlay:
//! [`crate::overlay`], `docs/TOPOLOGY.md`); [`Topology::from_json_in`] and [`Topology::load`]
//! resolve it, [`Topology::from_json`] takes complete topologies only. The typed builder
//! ([`crate::builder`]) produces the same structure in Rust.

use serde::{Deserialize, Serialize};

use crate::error::TopologyError;
use crate::resolve::FileResolver;

/// A complete topology.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Topology {
    /// Identifier (`wsu_p2`).
    pub name: String,
    /// Human text.
    #[serde(default)]
    pub description: String,
    /// Fixed step, s.
    #[serde(default = "default_dt")]
    pub time_step_s: f64,
    /// The parts.
    pub components: Vec<ComponentSpec>,
    /// Port-to-port connections.
    #[serde(default)]
    pub connections: Vec<Connection>,
    /// Inputs bound to log signals (a measured log or a drive cycle).
    #[serde(default)]
    pub inputs: Vec<InputBinding>,
    /// Signals to record, by log name.
    #[serde(default)]
    pub record: Vec<RecordSpec>,
}

fn default_dt() -> f64 {
    0.01
}

/// One part.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ComponentSpec {
    /// Unique id (`ess`).
    pub id: String,
    /// Registered kind (`ess.thevenin`).
    pub kind: String,
    /// Parameters: inline object or file reference (see the module docs).
    #[serde(default = "empty_object")]
    pub params: serde_json::Value,
}

fn empty_object() -> serde_json::Value {
    serde_json::Value::Object(Default::default())
}

/// A connection `from` an output `to` an input, both `"<id>.<port>"`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Connection {
    /// Source output, `"<id>.<port>"`.
    pub from: String,
    /// Destination input, `"<id>.<port>"`.
    pub to: String,
    /// Delay in steps: the input reads the value the output had `delay` steps earlier (its
    /// start value before). A delay breaks an algebraic loop.
    #[serde(default)]
    pub delay: u32,
}

/// How an external input samples its series at the step time.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Interp {
    /// Zero-order hold: the last sample at or before t.
    #[default]
    Hold,
    /// Linear between the neighbouring samples.
    Linear,
    /// The slope of the segment [t_j, t_j+1] containing t (after the last sample: the last
    /// segment), in the signal's unit per second.
    Slope,
}

/// An input bound to a log signal.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputBinding {
    /// Destination input, `"<id>.<port>"`.
    pub to: String,
    /// Log signal name (LOG_SCHEMA), e.g. `battery_current`.
    pub signal: String,
    /// Sampling rule.
    #[serde(default)]
    pub interp: Interp,
    /// Value (in the signal's canonical log unit) used when the log lacks the signal; without
    /// it a missing signal is an error (or, for an optional input, the input's start value).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default: Option<f64>,
    /// Transport delay, s: the input reads the signal at `t - delay_s` (CAN latency). A
    /// negative value reads ahead, which a recorded log allows (a reference that leads).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub delay_s: f64,
    /// For `slope`: the slope over a centred window of this length, s, instead of the segment
    /// containing t (a speed trace logged at a high rate with noise, read as a reference).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub window_s: f64,
}

impl InputBinding {
    /// Input `to` reads log signal `signal` by `interp`, with no default, delay or window.
    pub fn new(to: impl Into<String>, signal: impl Into<String>, interp: Interp) -> Self {
        InputBinding {
            to: to.into(),
            signal: signal.into(),
            interp,
            default: None,
            delay_s: 0.0,
            window_s: 0.0,
        }
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// A recorded signal.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Column name in the written log (a LOG_SCHEMA signal or any name).
    pub signal: String,
    /// Output recorded, `"<id>.<port>"`.
    pub from: String,
}

impl Topology {
    /// Parses a complete topology from JSON text (no `$base`: an overlay needs its file's
    /// location, [`Topology::from_json_in`]).
    pub fn from_json(text: &str) -> Result<Self, TopologyError> {
        crate::overlay::parse_full(text, "")
    }

    /// Parses the text of topology file `file` (named as `reader` names files: a path or
    /// `builtin:<path>`), resolving its `$base` chain through `reader` ([`crate::overlay`]).
    pub fn from_json_in(
        text: &str,
        file: &str,
        reader: &dyn FileResolver,
    ) -> Result<Self, TopologyError> {
        Ok(crate::overlay::resolve(text, file, reader)?.topology)
    }

    /// Reads topology file `file` through `reader` and resolves its `$base` chain.
    pub fn load(file: &str, reader: &dyn FileResolver) -> Result<Self, TopologyError> {
        Ok(crate::overlay::load(file, reader)?.topology)
    }

    /// The component with id `id`.
    pub fn component(&self, id: &str) -> Option<&ComponentSpec> {
        self.components.iter().find(|c| c.id == id)
    }

    /// Mutable access to the component with id `id`.
    pub fn component_mut(&mut self, id: &str) -> Option<&mut ComponentSpec> {
        self.components.iter_mut().find(|c| c.id == id)
    }

    /// The input binding feeding `to`, if any.
    pub fn input_binding_mut(&mut self, to: &str) -> Option<&mut InputBinding> {
        self.inputs.iter_mut().find(|b| b.to == to)
    }
}

/// Splits `"id.port"` at the first dot.
pub fn split_path(path: &str) -> Option<(&str, &str)> {
    let (a, b) = path.split_once('.')?;
    if a.is_empty() || b.is_empty() {
        None
    } else {
        Some((a, b))
    }
}
