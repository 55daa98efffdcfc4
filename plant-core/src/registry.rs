//! The registry of component kinds (`inventory`).
//!
//! A crate registers each model once with [`register_component!`](crate::register_component);
//! the assembly finds it by name. `inventory` drops the registrations of a crate no binary
//! names, so binaries name every component crate (`use plant_ess as _;`).

use crate::{Component, ParamError};

/// What a build function receives besides its parameters.
#[derive(Debug, Clone, Copy)]
pub struct BuildCtx<'a> {
    /// Component id in the topology (for error messages).
    pub id: &'a str,
    /// Fixed step of the run, s.
    pub dt: f64,
}

/// Builds a component from its (fully resolved) JSON parameters.
pub type BuildFn = fn(&BuildCtx<'_>, &serde_json::Value) -> Result<Box<dyn Component>, ParamError>;

/// A registered component kind.
pub struct ComponentKind {
    /// `"<crate>.<model>"`, e.g. `"ess.thevenin"`.
    pub kind: &'static str,
    /// One line on what the model is.
    pub summary: &'static str,
    /// Builds a component from its resolved parameters.
    pub build: BuildFn,
}

inventory::collect!(ComponentKind);

/// Every registered kind, sorted by name.
pub fn kinds() -> Vec<&'static ComponentKind> {
    let mut v: Vec<_> = inventory::iter::<ComponentKind>.into_iter().collect();
    v.sort_by_key(|k| k.kind);
    v
}

/// The kind registered under `name`.
pub fn find_kind(name: &str) -> Option<&'static ComponentKind> {
    inventory::iter::<ComponentKind>
        .into_iter()
        .find(|k| k.kind == name)
}

/// The four `Component` methods every wrapper writes the same way, inside its
/// `impl Component for X`: `kind` (the type's `KIND` constant), `input_ports` and
/// `output_ports` (the declarations of the `ports` module in scope, written by
/// [`ports!`](crate::ports)) and `clone_box`. A component whose declarations depend on its
/// parameters writes its own.
#[macro_export]
macro_rules! component_basics {
    () => {
        fn kind(&self) -> &'static str {
            Self::KIND
        }
        fn input_ports(&self) -> ::std::vec::Vec<$crate::InputPort> {
            ports::input_ports()
        }
        fn output_ports(&self) -> ::std::vec::Vec<$crate::OutputPort> {
            ports::output_ports()
        }
        fn clone_box(&self) -> ::std::boxed::Box<dyn $crate::Component> {
            ::std::boxed::Box::new(self.clone())
        }
    };
}

/// Registers a component kind: `register_component!("ess.thevenin", "summary", build_fn);`
/// The kind may be a constant (`register_component!(Pack::KIND, "summary", build_fn)`), the
/// one the component's `kind()` returns.
#[macro_export]
macro_rules! register_component {
    ($kind:expr, $summary:literal, $build:path) => {
        $crate::inventory::submit! {
            $crate::ComponentKind { kind: $kind, summary: $summary, build: $build }
        }
    };
}
