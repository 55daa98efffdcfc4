//! Topologies as overlays: a topology file may name a `"$base"` (another topology file) and
//! patch it, so that a variant (the stock engine, a bench driven by logged pedals) is a short
//! patch, never a copy. `docs/TOPOLOGY.md` is the user's description; this is the contract.
//!
//! ```json
//! {
//!   "$base": "wsu_p2.json",
//!   "name": "wsu_p2_stock",
//!   "components": {
//!     "hsc": {"params_merge": {"engine": "builtin:wsu_p2/engine_stock.json"}},
//!     "engine": {"params": "builtin:wsu_p2/engine_stock.json"}
//!   },
//!   "add_record": [ {"signal": "friction_brake_torque [Nm]", "from": "hsc.brake_torque"} ]
//! }
//! ```
//!
//! A file without `"$base"` is a complete [`Topology`]. A file with one is an [`Overlay`]:
//! - `"$base"`: the base topology file, relative to this file's folder, or `builtin:<path>`
//!   (as parameter references). The base may itself be an overlay; chains are at most
//!   [`MAX_OVERLAY_DEPTH`] deep and a loop is an error naming the file and the base. The
//!   parameter references of the base's components are rewritten to be relative to this file
//!   (a base in the same folder keeps them as written).
//! - `name`, `description`, `time_step_s`: replace the base's. `$comment`: text for the reader,
//!   ignored.
//! - `remove_components`: ids. A removed component takes with it every connection from or to
//!   one of its ports, every input binding to one of its inputs and every record entry of one of
//!   its outputs (do not list those again: a removal that finds nothing is an error).
//! - `components`: `{id: {"kind": K, "params": P}}` replaces the kind and/or the parameters of a
//!   component in place; `{"params_merge": {...}}` instead merges an object into the parameters
//!   as written (objects into objects, key by key, anything else replaced; parameters that are a
//!   file reference `"f.json"` become `{"$base": "f.json", ...}`, so the merge applies over the
//!   file's content).
//! - `add_components`: complete component entries, appended.
//! - `remove_connections`, `remove_inputs`: destination inputs (`"mcu.torque_request"`): the
//!   connection or log binding driving that input goes. `remove_record`: recorded signal names.
//! - `connections`: `{to: {"from": F, "delay": D}}` rewires the connection into input `to` in
//!   place (a new source, a new delay); `inputs`: `{to: {"signal", "interp", "default",
//!   "delay_s", "window_s"}}` changes the fields given of the binding of `to` in place; `record`:
//!   `{signal: {"from": F}}` records another output under the same name.
//! - `add_connections`, `add_inputs`, `add_record`: complete entries, appended.
//!
//! The patch applies in that order: removals of components, component patches, added
//! components, removals of entries, in-place changes of entries, added entries. Every list keeps
//! the base's order; added entries come last. Every entry that names something the topology
//! lacks is an error naming the overlay file, the JSON path of the entry and what there is.
//!
//! An [`Overlay`] value (the same fields, no `$base`) also applies to a topology in memory
//! ([`Overlay::apply`]): how a bench picks a variant by the log without editing by string.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::TopologyError;
use crate::resolve::{dir_of, merge, rebase_params, FileResolver};
use crate::topology::{split_path, ComponentSpec, Connection, InputBinding, Interp, RecordSpec};
use crate::Topology;

/// Deepest chain of `$base` files (as for parameter includes).
pub const MAX_OVERLAY_DEPTH: usize = 16;

/// A patch of a topology (the fields of an overlay file but `$base`; module docs).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Overlay {
    /// What the patch is for (ignored: a patch applied in memory keeps the description).
    #[serde(rename = "$comment", default, skip_serializing_if = "Option::is_none")]
    pub comment: Option<String>,
    /// Replaces the name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Replaces the description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Replaces the step, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step_s: Option<f64>,
    /// Components removed, with every entry naming them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub remove_components: Vec<String>,
    /// Kind or parameters replaced (or merged), by component id.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub components: BTreeMap<String, ComponentPatch>,
    /// Components appended.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub add_components: Vec<ComponentSpec>,
    /// Connections removed, by destination input `"<id>.<port>"`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub remove_connections: Vec<String>,
    /// Connections rewired in place, by destination input.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub connections: BTreeMap<String, ConnectionPatch>,
    /// Connections appended.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub add_connections: Vec<Connection>,
    /// Log bindings removed, by destination input.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub remove_inputs: Vec<String>,
    /// Log bindings changed in place, by destination input.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub inputs: BTreeMap<String, InputPatch>,
    /// Log bindings appended.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub add_inputs: Vec<InputBinding>,
    /// Record entries removed, by signal name.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub remove_record: Vec<String>,
    /// Record entries changed in place, by signal name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub record: BTreeMap<String, RecordPatch>,
    /// Record entries appended.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub add_record: Vec<RecordSpec>,
}

/// A change of one component.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ComponentPatch {
    /// The new registered kind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// The new parameters (inline or a file reference), replacing the old.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params: Option<Value>,
    /// An object merged into the parameters (module docs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params_merge: Option<Value>,
}

/// A rewiring of the connection into one input.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConnectionPatch {
    /// The new source output, `"<id>.<port>"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
    /// The new delay, steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<u32>,
}

/// A change of the log binding of one input (fields as [`InputBinding`]).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputPatch {
    /// The new log signal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<String>,
    /// The new sampling rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interp: Option<Interp>,
    /// The new value used when the log lacks the signal (canonical log unit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default: Option<f64>,
    /// The new transport delay, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_s: Option<f64>,
    /// The new slope window, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_s: Option<f64>,
}

/// A change of one record entry.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordPatch {
    /// The output recorded instead, `"<id>.<port>"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
}

/// A topology resolved from its file.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// The topology, every overlay of the chain applied.
    pub topology: Topology,
    /// The `$base` files read, outermost first, as the reader names them (the file itself is
    /// not listed): the inputs an output must not overwrite, with the parameter files.
    pub files: Vec<String>,
}

/// Reads topology file `file` through `reader` (from the working folder: base `""`) and
/// resolves it.
pub fn load(file: &str, reader: &dyn FileResolver) -> Result<Resolved, TopologyError> {
    let (text, name) = reader
        .read("", file)
        .map_err(|message| TopologyError::Read {
            file: String::new(),
            base: file.to_string(),
            message,
        })?;
    let mut r = resolve(&text, &name, reader)?;
    r.files.insert(0, name);
    Ok(r)
}

/// The topology files that reading `file` through `reader` reads (itself and its `$base`
/// chain, as far as the chain resolves: the load reports an error), `builtin:` files left
/// out: the inputs an output must not overwrite, next to the parameter files.
pub fn topology_files(file: &str, reader: &dyn FileResolver) -> Vec<std::path::PathBuf> {
    struct Recording<'a>(&'a dyn FileResolver, std::cell::RefCell<Vec<String>>);
    impl FileResolver for Recording<'_> {
        fn read(&self, base: &str, reference: &str) -> Result<(String, String), String> {
            let r = self.0.read(base, reference);
            if let Ok((_, name)) = &r {
                self.1.borrow_mut().push(name.clone());
            }
            r
        }
    }
    let rec = Recording(reader, Default::default());
    let _ = load(file, &rec);
    let mut names = rec.1.into_inner();
    names.dedup();
    names
        .into_iter()
        .filter(|n| !n.starts_with("builtin:"))
        .map(std::path::PathBuf::from)
        .collect()
}

/// Resolves the text of topology file `file` (named as `reader` names files): a complete
/// topology as it is, an overlay by loading its `$base` chain through `reader` and applying
/// the patches, innermost first.
pub fn resolve(
    text: &str,
    file: &str,
    reader: &dyn FileResolver,
) -> Result<Resolved, TopologyError> {
    let v = parse_value(text, file)?;
    let mut chain = vec![file.to_string()];
    let mut files = Vec::new();
    let topology = resolve_value(v, file, reader, &mut chain, &mut files)?;
    Ok(Resolved { topology, files })
}

/// A complete topology (no `$base`) from the text of `file`.
pub(crate) fn parse_full(text: &str, file: &str) -> Result<Topology, TopologyError> {
    from_value(&parse_value(text, file)?, file)
}

fn parse_value(text: &str, file: &str) -> Result<Value, TopologyError> {
    serde_json::from_str(text).map_err(|e| TopologyError::Json {
        file: file.to_string(),
        message: e.to_string(),
    })
}

fn from_value<T: serde::de::DeserializeOwned>(v: &Value, file: &str) -> Result<T, TopologyError> {
    plant_core::params::from_value(v).map_err(|e| TopologyError::Schema {
        file: file.to_string(),
        path: e.path,
        message: e.message,
    })
}

fn resolve_value(
    v: Value,
    file: &str,
    reader: &dyn FileResolver,
    chain: &mut Vec<String>,
    files: &mut Vec<String>,
) -> Result<Topology, TopologyError> {
    let Value::Object(mut map) = v else {
        return from_value(&v, file);
    };
    let Some(base) = map.remove("$base") else {
        return from_value(&Value::Object(map), file);
    };
    let Value::String(base) = base else {
        return Err(TopologyError::Schema {
            file: file.to_string(),
            path: "$base".into(),
            message: format!("must be a string (a topology file), found {base}"),
        });
    };
    // The patch is checked before the base is read: a typo shows without the base's errors.
    let overlay: Overlay = from_value(&Value::Object(map), file)?;
    let (text, name) =
        reader
            .read(&dir_of(file), &base)
            .map_err(|message| TopologyError::Read {
                file: file.to_string(),
                base: base.clone(),
                message,
            })?;
    if chain.contains(&name) {
        return Err(TopologyError::Loop {
            file: file.to_string(),
            base: name,
            chain: chain.join(" -> "),
        });
    }
    if chain.len() >= MAX_OVERLAY_DEPTH {
        return Err(TopologyError::TooDeep {
            file: file.to_string(),
            depth: MAX_OVERLAY_DEPTH,
        });
    }
    files.push(name.clone());
    chain.push(name.clone());
    let base_value = parse_value(&text, &name)?;
    let mut topo = resolve_value(base_value, &name, reader, chain, files)?;
    chain.pop();
    let rel = dir_of(&base);
    for c in &mut topo.components {
        rebase_params(&mut c.params, &rel);
    }
    overlay.apply(&mut topo, file)?;
    Ok(topo)
}

/// The component ids, comma-separated.
fn ids(topo: &Topology) -> String {
    list(topo.components.iter().map(|c| c.id.as_str()))
}

fn list<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let v: Vec<&str> = names.collect();
    if v.is_empty() {
        "(none)".into()
    } else {
        v.join(", ")
    }
}

/// Whether `path` (`"<id>.<port>"`) is a port of component `id`.
fn on(path: &str, id: &str) -> bool {
    split_path(path).is_some_and(|(c, _)| c == id)
}

impl Overlay {
    /// Parses an overlay (no `$base`) from JSON text; `file` names it in errors.
    pub fn from_json(text: &str, file: &str) -> Result<Self, TopologyError> {
        from_value(&parse_value(text, file)?, file)
    }

    /// Whether `topo` already carries this patch: every removed component, connection, log
    /// binding and record entry is absent, every added one is present (by its id, input or
    /// signal), and every in-place change (also of the name, description and time step)
    /// holds. A component patch with `params_merge` never counts as applied (the merge cannot
    /// be compared).
    pub fn is_applied(&self, topo: &Topology) -> bool {
        let has_input = |to: &str| topo.inputs.iter().any(|b| b.to == to);
        let has_conn = |to: &str| topo.connections.iter().any(|c| c.to == to);
        let has_record = |sig: &str| topo.record.iter().any(|r| r.signal == sig);
        let removed = self
            .remove_components
            .iter()
            .all(|id| topo.component(id).is_none())
            && self.remove_connections.iter().all(|to| !has_conn(to))
            && self.remove_inputs.iter().all(|to| !has_input(to))
            && self.remove_record.iter().all(|sig| !has_record(sig));
        let added = self
            .add_components
            .iter()
            .all(|c| topo.component(&c.id).is_some())
            && self.add_connections.iter().all(|c| has_conn(&c.to))
            && self.add_inputs.iter().all(|b| has_input(&b.to))
            && self.add_record.iter().all(|r| has_record(&r.signal));
        let components = self.components.iter().all(|(id, p)| {
            topo.component(id).is_some_and(|c| {
                p.params_merge.is_none()
                    && p.kind.as_ref().is_none_or(|k| *k == c.kind)
                    && p.params.as_ref().is_none_or(|v| *v == c.params)
            })
        });
        let connections = self.connections.iter().all(|(to, p)| {
            topo.connections.iter().any(|c| {
                c.to == *to
                    && p.from.as_ref().is_none_or(|f| *f == c.from)
                    && p.delay.is_none_or(|d| d == c.delay)
            })
        });
        let inputs = self.inputs.iter().all(|(to, p)| {
            topo.inputs.iter().any(|b| {
                b.to == *to
                    && p.signal.as_ref().is_none_or(|s| *s == b.signal)
                    && p.interp.is_none_or(|i| i == b.interp)
                    && p.default.is_none_or(|d| Some(d) == b.default)
                    && p.delay_s.is_none_or(|d| d == b.delay_s)
                    && p.window_s.is_none_or(|w| w == b.window_s)
            })
        });
        let record = self.record.iter().all(|(sig, p)| {
            topo.record
                .iter()
                .any(|r| r.signal == *sig && p.from.as_ref().is_none_or(|f| *f == r.from))
        });
        let top = self.name.as_ref().is_none_or(|n| *n == topo.name)
            && self
                .description
                .as_ref()
                .is_none_or(|d| *d == topo.description)
            && self.time_step_s.is_none_or(|dt| dt == topo.time_step_s);
        top && removed && added && components && connections && inputs && record
    }

    /// Applies the patch, or, when `topo` already carries it ([`Overlay::is_applied`]), puts
    /// its additions in again in place of the earlier ones (a patch a bench applies on every
    /// preparation of the same topology, with values taken from the log): applying twice is
    /// applying once with the second patch's values.
    pub fn apply_again(&self, topo: &mut Topology, file: &str) -> Result<(), TopologyError> {
        if !self.is_applied(topo) {
            return self.apply(topo, file);
        }
        for c in &self.add_components {
            if let Some(old) = topo.components.iter_mut().find(|o| o.id == c.id) {
                *old = c.clone();
            }
        }
        for c in &self.add_connections {
            if let Some(old) = topo.connections.iter_mut().find(|o| o.to == c.to) {
                *old = c.clone();
            }
        }
        for b in &self.add_inputs {
            if let Some(old) = topo.inputs.iter_mut().find(|o| o.to == b.to) {
                *old = b.clone();
            }
        }
        for r in &self.add_record {
            if let Some(old) = topo.record.iter_mut().find(|o| o.signal == r.signal) {
                *old = r.clone();
            }
        }
        Ok(())
    }

    /// Applies the patch to `topo` (order and rules in the module docs); `file` names the
    /// overlay in errors. On an error `topo` may be partly patched.
    pub fn apply(&self, topo: &mut Topology, file: &str) -> Result<(), TopologyError> {
        let err = |path: String, message: String| TopologyError::Patch {
            file: file.to_string(),
            path,
            message,
        };
        if let Some(n) = &self.name {
            topo.name.clone_from(n);
        }
        if let Some(d) = &self.description {
            topo.description.clone_from(d);
        }
        if let Some(dt) = self.time_step_s {
            topo.time_step_s = dt;
        }
        for (i, id) in self.remove_components.iter().enumerate() {
            if topo.component(id).is_none() {
                return Err(err(
                    format!("remove_components[{i}]"),
                    format!("no component \"{id}\"; components: {}", ids(topo)),
                ));
            }
            topo.components.retain(|c| c.id != *id);
            topo.connections
                .retain(|c| !on(&c.from, id) && !on(&c.to, id));
            topo.inputs.retain(|b| !on(&b.to, id));
            topo.record.retain(|r| !on(&r.from, id));
        }
        for (id, patch) in &self.components {
            let known = ids(topo);
            let Some(spec) = topo.component_mut(id) else {
                return Err(err(
                    format!("components.{id}"),
                    format!("no component \"{id}\"; components: {known}"),
                ));
            };
            if let Some(k) = &patch.kind {
                spec.kind.clone_from(k);
            }
            match (&patch.params, &patch.params_merge) {
                (Some(_), Some(_)) => {
                    return Err(err(
                        format!("components.{id}"),
                        "give params (replace) or params_merge (merge), not both".into(),
                    ))
                }
                (Some(p), None) => spec.params = p.clone(),
                (None, Some(m)) => {
                    if !m.is_object() {
                        return Err(err(
                            format!("components.{id}.params_merge"),
                            format!("must be an object, found {m}"),
                        ));
                    }
                    if let Value::String(f) = &spec.params {
                        let mut o = serde_json::Map::new();
                        o.insert("$base".into(), Value::String(f.clone()));
                        spec.params = Value::Object(o);
                    }
                    if !spec.params.is_object() {
                        return Err(err(
                            format!("components.{id}.params_merge"),
                            format!(
                                "the parameters of \"{id}\" are neither an object nor a file, found {}",
                                spec.params
                            ),
                        ));
                    }
                    merge(&mut spec.params, m.clone());
                }
                (None, None) => {}
            }
        }
        for (i, c) in self.add_components.iter().enumerate() {
            if topo.component(&c.id).is_some() {
                return Err(err(
                    format!("add_components[{i}].id"),
                    format!(
                        "the topology has a component \"{}\" already (components.{} changes it)",
                        c.id, c.id
                    ),
                ));
            }
            topo.components.push(c.clone());
        }
        for (i, to) in self.remove_connections.iter().enumerate() {
            if !topo.connections.iter().any(|c| c.to == *to) {
                return Err(err(
                    format!("remove_connections[{i}]"),
                    format!(
                        "no connection into \"{to}\"; connected inputs: {}",
                        list(topo.connections.iter().map(|c| c.to.as_str()))
                    ),
                ));
            }
            topo.connections.retain(|c| c.to != *to);
        }
        for (i, to) in self.remove_inputs.iter().enumerate() {
            if !topo.inputs.iter().any(|b| b.to == *to) {
                return Err(err(
                    format!("remove_inputs[{i}]"),
                    format!(
                        "no log binding of \"{to}\"; bound inputs: {}",
                        list(topo.inputs.iter().map(|b| b.to.as_str()))
                    ),
                ));
            }
            topo.inputs.retain(|b| b.to != *to);
        }
        for (i, s) in self.remove_record.iter().enumerate() {
            if !topo.record.iter().any(|r| r.signal == *s) {
                return Err(err(
                    format!("remove_record[{i}]"),
                    format!(
                        "no record entry \"{s}\"; recorded signals: {}",
                        list(topo.record.iter().map(|r| r.signal.as_str()))
                    ),
                ));
            }
            topo.record.retain(|r| r.signal != *s);
        }
        for (to, patch) in &self.connections {
            let known = list(topo.connections.iter().map(|c| c.to.as_str()));
            let mut found = false;
            for c in topo.connections.iter_mut().filter(|c| c.to == *to) {
                found = true;
                if let Some(f) = &patch.from {
                    c.from.clone_from(f);
                }
                if let Some(d) = patch.delay {
                    c.delay = d;
                }
            }
            if !found {
                return Err(err(
                    format!("connections.{to}"),
                    format!("no connection into \"{to}\"; connected inputs: {known}"),
                ));
            }
        }
        for (to, patch) in &self.inputs {
            let known = list(topo.inputs.iter().map(|b| b.to.as_str()));
            let Some(b) = topo.input_binding_mut(to) else {
                return Err(err(
                    format!("inputs.{to}"),
                    format!("no log binding of \"{to}\"; bound inputs: {known}"),
                ));
            };
            if let Some(s) = &patch.signal {
                b.signal.clone_from(s);
            }
            if let Some(i) = patch.interp {
                b.interp = i;
            }
            if let Some(d) = patch.default {
                b.default = Some(d);
            }
            if let Some(d) = patch.delay_s {
                b.delay_s = d;
            }
            if let Some(w) = patch.window_s {
                b.window_s = w;
            }
        }
        for (signal, patch) in &self.record {
            let known = list(topo.record.iter().map(|r| r.signal.as_str()));
            let Some(r) = topo.record.iter_mut().find(|r| r.signal == *signal) else {
                return Err(err(
                    format!("record.{signal}"),
                    format!("no record entry \"{signal}\"; recorded signals: {known}"),
                ));
            };
            if let Some(f) = &patch.from {
                r.from.clone_from(f);
            }
        }
        topo.connections
            .extend(self.add_connections.iter().cloned());
        topo.inputs.extend(self.add_inputs.iter().cloned());
        topo.record.extend(self.add_record.iter().cloned());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::resolve::join;
    use std::collections::HashMap;

    struct Mem(HashMap<String, String>);
    impl FileResolver for Mem {
        fn read(&self, base: &str, reference: &str) -> Result<(String, String), String> {
            let name = join(base, reference);
            self.0
                .get(&name)
                .cloned()
                .map(|t| (t, name.clone()))
                .ok_or(format!("{name}: no such file"))
        }
    }

    const BASE: &str = r#"{
        "name": "base", "time_step_s": 0.01,
        "components": [
            {"id": "a", "kind": "k.a", "params": "a.json"},
            {"id": "b", "kind": "k.b", "params": {"x": "x.json", "y": {"z": 1, "w": 2}}},
            {"id": "c", "kind": "k.c"}
        ],
        "connections": [
            {"from": "a.out", "to": "b.in"},
            {"from": "b.out", "to": "c.in", "delay": 1},
            {"from": "c.out", "to": "a.in"}
        ],
        "inputs": [ {"to": "a.u", "signal": "s"}, {"to": "c.u", "signal": "t", "default": 1.0} ],
        "record": [ {"signal": "ra", "from": "a.out"}, {"signal": "rc", "from": "c.out"} ]
    }"#;

    fn mem(files: &[(&str, &str)]) -> Mem {
        Mem(files
            .iter()
            .map(|(n, t)| (n.to_string(), t.to_string()))
            .collect())
    }

    #[test]
    fn patches_apply_in_place_and_removals_cascade() {
        let r = mem(&[("d/base.json", BASE)]);
        let over = r#"{
            "$base": "base.json", "name": "v", "time_step_s": 0.02,
            "remove_components": ["c"],
            "components": {"a": {"kind": "k.a2", "params_merge": {"m": 3}},
                           "b": {"params_merge": {"y": {"z": 5}}}},
            "add_components": [{"id": "d", "kind": "k.d"}],
            "connections": {"b.in": {"from": "d.out", "delay": 2}},
            "inputs": {"a.u": {"default": 4.0, "interp": "linear"}},
            "add_inputs": [{"to": "d.u", "signal": "q"}],
            "record": {"ra": {"from": "d.out"}},
            "add_record": [{"signal": "rd", "from": "d.out"}]
        }"#;
        let t = resolve(over, "d/v.json", &r).unwrap();
        assert_eq!(t.files, vec!["d/base.json".to_string()]);
        let t = t.topology;
        assert_eq!((t.name.as_str(), t.time_step_s), ("v", 0.02));
        let ids: Vec<&str> = t.components.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["a", "b", "d"]);
        assert_eq!(t.components[0].kind, "k.a2");
        assert_eq!(
            t.components[0].params,
            serde_json::json!({"$base": "a.json", "m": 3})
        );
        assert_eq!(
            t.components[1].params["y"],
            serde_json::json!({"z": 5, "w": 2})
        );
        assert_eq!(t.connections.len(), 1);
        assert_eq!(
            (t.connections[0].from.as_str(), t.connections[0].delay),
            ("d.out", 2)
        );
        assert_eq!(t.inputs.len(), 2);
        assert_eq!(
            (t.inputs[0].default, t.inputs[0].interp),
            (Some(4.0), Interp::Linear)
        );
        assert_eq!(t.inputs[1].to, "d.u");
        let rec: Vec<(&str, &str)> = t
            .record
            .iter()
            .map(|r| (r.signal.as_str(), r.from.as_str()))
            .collect();
        assert_eq!(rec, [("ra", "d.out"), ("rd", "d.out")]);
    }

    #[test]
    fn a_base_elsewhere_keeps_its_parameter_files() {
        let r = mem(&[
            ("d/sub/base.json", BASE),
            ("d/o1.json", r#"{"$base": "sub/base.json"}"#),
        ]);
        let t = resolve(r#"{"$base": "o1.json"}"#, "d/o2.json", &r).unwrap();
        assert_eq!(t.files, ["d/o1.json", "d/sub/base.json"]);
        assert_eq!(t.topology.components[0].params, "sub/a.json");
        assert_eq!(t.topology.components[1].params["x"], "sub/x.json");
        assert_eq!(t.topology.components[1].params["y"]["z"], 1);
    }

    #[test]
    fn bad_entries_name_the_file_the_path_and_what_there_is() {
        let r = mem(&[("d/base.json", BASE)]);
        let cases = [
            (r#"{"$base": "base.json", "remove_components": ["a", "zz"]}"#,
             "d/v.json: remove_components[1]: no component \"zz\"; components: b, c"),
            (r#"{"$base": "base.json", "components": {"q": {"kind": "x"}}}"#,
             "d/v.json: components.q: no component \"q\"; components: a, b, c"),
            (r#"{"$base": "base.json", "remove_connections": ["a.u"]}"#,
             "d/v.json: remove_connections[0]: no connection into \"a.u\"; connected inputs: b.in, c.in, a.in"),
            (r#"{"$base": "base.json", "remove_inputs": ["b.in"]}"#,
             "d/v.json: remove_inputs[0]: no log binding of \"b.in\"; bound inputs: a.u, c.u"),
            (r#"{"$base": "base.json", "remove_record": ["x"]}"#,
             "d/v.json: remove_record[0]: no record entry \"x\"; recorded signals: ra, rc"),
            (r#"{"$base": "base.json", "add_components": [{"id": "a", "kind": "k"}]}"#,
             "d/v.json: add_components[0].id: the topology has a component \"a\" already"),
            (r#"{"$base": "base.json", "components": {"a": {"params": {}, "params_merge": {}}}}"#,
             "not both"),
            (r#"{"$base": "base.json", "components": {"a": {"parms": {}}}}"#,
             "d/v.json: components.a.parms: unknown field `parms`"),
            (r#"{"$base": "nope.json"}"#, "d/v.json: $base nope.json: d/nope.json: no such file"),
            (r#"{"$base": 3}"#, "d/v.json: $base: must be a string"),
        ];
        for (text, want) in cases {
            let e = resolve(text, "d/v.json", &r).unwrap_err().to_string();
            assert!(e.contains(want), "{e}\nwanted {want}");
        }
    }

    #[test]
    fn loops_name_both_files_and_chains_are_bounded() {
        let r = mem(&[
            ("d/a.json", r#"{"$base": "b.json"}"#),
            ("d/b.json", r#"{"$base": "a.json"}"#),
        ]);
        let e = load("d/a.json", &r).unwrap_err().to_string();
        assert!(
            e.contains(
                "d/b.json: $base d/a.json, which is already in this chain (d/a.json -> d/b.json)"
            ),
            "{e}"
        );
        let mut files: Vec<(String, String)> = (0..20)
            .map(|k| {
                (
                    format!("d/f{k}.json"),
                    format!(r#"{{"$base": "f{}.json"}}"#, k + 1),
                )
            })
            .collect();
        files.push(("d/f20.json".into(), BASE.into()));
        let r = Mem(files.into_iter().collect());
        let e = load("d/f0.json", &r).unwrap_err().to_string();
        assert!(
            e.contains("d/f15.json: $base chain nests more than 16 deep"),
            "{e}"
        );
        // An error inside a base names the base.
        let r = mem(&[("d/base.json", r#"{"name": 1}"#)]);
        let e = resolve(r#"{"$base": "base.json"}"#, "d/v.json", &r).unwrap_err();
        assert!(
            e.to_string().starts_with("d/base.json: name: invalid type"),
            "{e}"
        );
        let whole = crate::AssemblyError::Topology {
            file: "d/v.json".into(),
            message: e,
        };
        assert!(
            whole
                .to_string()
                .starts_with("topology d/v.json: d/base.json: name"),
            "{whole}"
        );
    }

    #[test]
    fn topology_files_follow_the_chain_as_far_as_it_reads() {
        let r = mem(&[
            ("d/a.json", r#"{"$base": "b.json"}"#),
            ("d/b.json", r#"{"$base": "builtin:t/c.json"}"#),
            ("builtin:t/c.json", r#"{"$base": "missing.json"}"#),
        ]);
        let files = topology_files("d/a.json", &r);
        assert_eq!(
            files,
            [std::path::PathBuf::from("d/a.json"), "d/b.json".into()]
        );
    }

    #[test]
    fn an_overlay_value_applies_in_memory() {
        let mut t = Topology::from_json(BASE).unwrap();
        let o = Overlay::from_json(
            r#"{"remove_connections": ["a.in"], "add_inputs": [{"to": "a.in", "signal": "z"}]}"#,
            "mem",
        )
        .unwrap();
        o.apply(&mut t, "mem").unwrap();
        assert_eq!(t.connections.len(), 2);
        assert_eq!(t.inputs.last().unwrap().to, "a.in");
        let e = o.apply(&mut t, "mem").unwrap_err();
        let whole = crate::AssemblyError::Topology {
            file: "mem".into(),
            message: e,
        };
        assert!(
            whole
                .to_string()
                .starts_with("topology mem: remove_connections[0]"),
            "{whole}"
        );
    }
}
