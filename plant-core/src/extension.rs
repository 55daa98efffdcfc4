//! The model-extension catalogue: registered changes to a component's equations that the
//! diagnosis calibrates against measured data.
//!
//! An extension names the component kind whose parameters carry it, its parameters (each
//! the key of the component's optional `ext` object, with unit, bounds and the neutral value
//! at which the extension changes nothing), and one sentence naming the physical cause. The
//! equations live in the component; the catalogue is what `diagnose` searches.

/// One parameter of an extension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtParam {
    /// Key under the component's `ext` object, unit-suffixed (`torque_slew_Nm_per_s`).
    pub key: &'static str,
    /// Unit of the value (`Nm/s`, `-`).
    pub unit: &'static str,
    /// Lower bound searched.
    pub lo: f64,
    /// Upper bound searched.
    pub hi: f64,
    /// Value at which the model is the baseline.
    pub neutral: f64,
}

/// A registered extension.
#[derive(Debug, Clone, Copy)]
pub struct Extension {
    /// Catalogue id (`emachine.torque_slew`).
    pub id: &'static str,
    /// Component kind whose `ext` parameters carry it (`soft_ecus.mcu`); [`INPUT_DELAY`] for
    /// a transport delay on an input bound to a log signal.
    pub kind: &'static str,
    /// The physical cause, one sentence.
    pub cause: &'static str,
    /// The excitation (or logged signal) that shows this effect apart from the others, as it
    /// completes "a log with ... would separate them".
    pub reveals: &'static str,
    /// Its parameters, each a key of the component's `ext` object.
    pub params: &'static [ExtParam],
}

/// The `kind` of an extension that delays an input bound to a log signal (applied by the
/// assembly, not by a component).
pub const INPUT_DELAY: &str = "assembly.input_delay";

inventory::collect!(Extension);

/// Every registered extension, sorted by id.
pub fn extensions() -> Vec<&'static Extension> {
    let mut v: Vec<_> = inventory::iter::<Extension>.into_iter().collect();
    v.sort_by_key(|e| e.id);
    v
}

/// The extension registered as `id`.
pub fn find_extension(id: &str) -> Option<&'static Extension> {
    inventory::iter::<Extension>
        .into_iter()
        .find(|e| e.id == id)
}

/// Registers an extension: `register_extension!(Extension { id: ..., ... });`
#[macro_export]
macro_rules! register_extension {
    ($ext:expr) => {
        $crate::inventory::submit! { $ext }
    };
}

inventory::submit! {
    Extension {
        id: "signal.delay",
        kind: INPUT_DELAY,
        cause: "An input reaches the component later than the log shows (CAN latency, a controller cycle): a transport delay on the signal.",
        reveals: "fast steps of the delayed signal, logged faster than the delay",
        params: &[ExtParam { key: "delay_s", unit: "s", lo: 0.0, hi: 0.5, neutral: 0.0 }],
    }
}
