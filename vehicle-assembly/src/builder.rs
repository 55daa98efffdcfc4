//! A typed builder: the same [`Topology`] the JSON describes, assembled in Rust from the
//! components' typed port handles (JSON is one front end over the structure, this is another).
//!
//! ```ignore
//! use plant_ess::pack::ports as pack;
//! let mut b = TopologyBuilder::new("ess_bench");
//! let ess = b.component("ess", plant_ess::Pack::KIND, ports_of!(plant_ess::pack::ports), json!("builtin:wsu_p2/ess.json"));
//! b.input(ess.inp(pack::input::current), "battery_current", Interp::Hold);
//! b.record("battery_voltage", ess.out(pack::output::voltage));
//! b.connect(ess.out(pack::output::voltage), bus.inp(bus::input::pack_voltage)); // Voltage -> Voltage
//! let topo = b.build();
//! ```
//!
//! A [`Source<Q>`] connects only to a [`Sink<Q>`] of the same quantity `Q`: connecting a
//! voltage to a current does not compile. Port names come from the component's port
//! declarations (the `input_ports()` / `output_ports()` the `plant_core::ports!` macro writes
//! next to the handle constants, [`ports_of!`](crate::ports_of)), so the builder needs the component's `ports`
//! module and never spells a port. A handle used with another component's declarations (whose
//! port at that index carries another quantity, or which has no port there) gives a path the
//! assembly rejects (`"<id>.#<index>"`), naming the component's ports.

use std::borrow::Cow;
use std::marker::PhantomData;

use plant_core::{In, InputPort, Out, OutputPort, QuantityType};
use serde_json::Value;

use crate::topology::{ComponentSpec, Connection, InputBinding, Interp, RecordSpec, Topology};

/// The port declarations of a component: the functions of its `ports` module.
#[derive(Debug, Clone, Copy)]
pub struct Ports {
    /// `ports::input_ports`.
    pub inputs: fn() -> Vec<InputPort>,
    /// `ports::output_ports`.
    pub outputs: fn() -> Vec<OutputPort>,
}

/// The [`Ports`] of a `ports` module: `ports_of!(plant_ess::pack::ports)`.
#[macro_export]
macro_rules! ports_of {
    ($($m:ident)::+) => {
        $crate::builder::Ports {
            inputs: $($m)::+::input_ports,
            outputs: $($m)::+::output_ports,
        }
    };
}

/// An output of a built component, carrying quantity `Q`.
#[derive(Debug, Clone)]
pub struct Source<Q> {
    path: String,
    _q: PhantomData<Q>,
}

/// An input of a built component, carrying quantity `Q`.
#[derive(Debug, Clone)]
pub struct Sink<Q> {
    path: String,
    _q: PhantomData<Q>,
}

impl<Q> Source<Q> {
    /// `"<id>.<port>"`.
    pub fn path(&self) -> &str {
        &self.path
    }
}

impl<Q> Sink<Q> {
    /// `"<id>.<port>"`.
    pub fn path(&self) -> &str {
        &self.path
    }
}

/// A component added to a [`TopologyBuilder`]: turns its typed handles into ports.
#[derive(Debug, Clone)]
pub struct Part {
    id: String,
    inputs: Vec<InputPort>,
    outputs: Vec<OutputPort>,
}

/// `"<id>.<name>"` of the port at `index` when it carries `q`, else `"<id>.#<index>"`.
fn port_path(
    id: &str,
    index: usize,
    port: Option<(&Cow<'static, str>, plant_core::Quantity)>,
    q: plant_core::Quantity,
) -> String {
    match port {
        Some((name, quantity)) if quantity == q => format!("{id}.{name}"),
        _ => format!("{id}.#{index}"),
    }
}

impl Part {
    /// The component id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The input of handle `h` (from this component's `ports::input`).
    pub fn inp<Q: QuantityType>(&self, h: In<Q>) -> Sink<Q> {
        let i = h.index();
        let port = self.inputs.get(i).map(|p| (&p.name, p.quantity));
        Sink {
            path: port_path(&self.id, i, port, Q::Q),
            _q: PhantomData,
        }
    }

    /// The output of handle `h` (from this component's `ports::output`).
    pub fn out<Q: QuantityType>(&self, h: Out<Q>) -> Source<Q> {
        let i = h.index();
        let port = self.outputs.get(i).map(|p| (&p.name, p.quantity));
        Source {
            path: port_path(&self.id, i, port, Q::Q),
            _q: PhantomData,
        }
    }
}

/// Assembles a [`Topology`] (module docs). Entries keep the order they are added in.
#[derive(Debug, Clone)]
pub struct TopologyBuilder {
    topo: Topology,
}

impl TopologyBuilder {
    /// An empty topology named `name`, step 0.01 s (the JSON default).
    pub fn new(name: impl Into<String>) -> Self {
        TopologyBuilder {
            topo: Topology {
                name: name.into(),
                description: String::new(),
                time_step_s: 0.01,
                components: Vec::new(),
                connections: Vec::new(),
                inputs: Vec::new(),
                record: Vec::new(),
            },
        }
    }

    /// Sets the description.
    pub fn description(&mut self, text: impl Into<String>) -> &mut Self {
        self.topo.description = text.into();
        self
    }

    /// Sets the step, s.
    pub fn time_step_s(&mut self, dt: f64) -> &mut Self {
        self.topo.time_step_s = dt;
        self
    }

    /// Adds component `id` of registered `kind` with `params` (inline or a file reference, as
    /// in JSON); `ports` are its declarations ([`ports_of!`](crate::ports_of)).
    pub fn component(
        &mut self,
        id: impl Into<String>,
        kind: impl Into<String>,
        ports: Ports,
        params: Value,
    ) -> Part {
        let id = id.into();
        self.topo.components.push(ComponentSpec {
            id: id.clone(),
            kind: kind.into(),
            params,
        });
        Part {
            id,
            inputs: (ports.inputs)(),
            outputs: (ports.outputs)(),
        }
    }

    /// Connects `from` to `to` (same quantity); the returned entry takes a `delay`.
    pub fn connect<Q>(&mut self, from: Source<Q>, to: Sink<Q>) -> &mut Connection {
        self.topo.connections.push(Connection {
            from: from.path,
            to: to.path,
            delay: 0,
        });
        let n = self.topo.connections.len();
        &mut self.topo.connections[n - 1]
    }

    /// Binds input `to` to log signal `signal`; the returned entry takes a default, a delay,
    /// a window.
    pub fn input<Q>(
        &mut self,
        to: Sink<Q>,
        signal: impl Into<String>,
        interp: Interp,
    ) -> &mut InputBinding {
        self.topo
            .inputs
            .push(InputBinding::new(to.path, signal, interp));
        let n = self.topo.inputs.len();
        &mut self.topo.inputs[n - 1]
    }

    /// Records output `from` as column `signal`.
    pub fn record<Q>(&mut self, signal: impl Into<String>, from: Source<Q>) -> &mut Self {
        self.topo.record.push(RecordSpec {
            signal: signal.into(),
            from: from.path,
        });
        self
    }

    /// The topology assembled so far, the same structure a JSON file gives.
    pub fn build(self) -> Topology {
        self.topo
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    mod ports {
        plant_core::ports! {
            inputs {
                /// A current.
                current: Current = 0.0;
            }
            outputs {
                /// A voltage.
                voltage: Voltage = 0.0 => [current];
            }
        }
    }

    mod other {
        plant_core::ports! {
            inputs {
                /// A voltage.
                v: Voltage = 0.0;
            }
            outputs {
                /// A current.
                i: Current = 0.0 => [];
            }
        }
    }

    #[test]
    fn handles_become_port_paths() {
        let mut b = TopologyBuilder::new("t");
        let a = b.component("a", "k", ports_of!(ports), Value::Null);
        let o = b.component("o", "k", ports_of!(other), Value::Null);
        b.connect(a.out(ports::output::voltage), o.inp(other::input::v))
            .delay = 1;
        b.connect(o.out(other::output::i), a.inp(ports::input::current));
        b.input(
            a.inp(ports::input::current),
            "battery_current",
            Interp::Hold,
        )
        .default = Some(1.0);
        b.record("u", a.out(ports::output::voltage));
        // A handle of another component's declarations: a path the assembly rejects.
        assert_eq!(a.inp(other::input::v).path(), "a.#0");
        let t = b.build();
        assert_eq!(t.connections[0].from, "a.voltage");
        assert_eq!(
            (t.connections[0].to.as_str(), t.connections[0].delay),
            ("o.v", 1)
        );
        assert_eq!(t.connections[1].to, "a.current");
        assert_eq!(t.inputs[0].default, Some(1.0));
        assert_eq!(t.record[0].from, "a.voltage");
    }
}
