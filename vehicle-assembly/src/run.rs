//! The one run loop: every bench and the closed-loop `run` step an assembly through
//! [`Assembly::run_observed`], which evaluates, checks the bus for non-finite values, hands
//! the step to an observer and a [`Recorder`], and commits.

use std::io;

use plant_core::units::Conversion;

use crate::assembly::Assembly;

/// How often (in steps) the loop checks that every value on the bus is finite; the last step
/// of a run is always checked.
pub const FINITE_CHECK_STEPS: u64 = 16;

/// A non-finite value found on the bus: the run stops at the step it appears in.
#[derive(Debug, Clone, PartialEq)]
pub struct NonFinite {
    /// Simulation time of the step, s.
    pub time: f64,
    /// The first output port holding it, `"<id>.<port>"`.
    pub port: String,
    /// The value (NaN or an infinity).
    pub value: f64,
}

/// One step as the observer sees it, after the evaluation and before the commit (the moment a
/// log row of that step is taken, SPEC section 2).
#[derive(Clone, Copy)]
pub struct Step<'a> {
    /// The assembly with the step's evaluated outputs on its bus.
    pub asm: &'a Assembly,
    /// Index of the step in this run, from 0.
    pub index: u64,
    /// Whether the bus was checked for non-finite values at this step (every
    /// [`FINITE_CHECK_STEPS`] steps and the last): the steps to sample slow checks at.
    pub checked: bool,
}

/// Where a [`Recorder`] writes its rows (a CSV writer, a buffer in a test).
pub trait RowSink {
    /// Writes one row: the time, s, and the column values in the units of the recorder's
    /// conversions.
    fn write_row(&mut self, time: f64, values: &[f64]) -> io::Result<()>;
}

/// Records the topology's `record` columns every n-th step into a [`RowSink`], each converted
/// from the bus unit, without keeping rows in memory. A write error is kept and reported by
/// [`Recorder::finish`]; the rows after it are not written.
pub struct Recorder<S: RowSink> {
    sink: S,
    columns: Vec<(usize, Conversion)>,
    row: Vec<f64>,
    every: u64,
    error: Option<io::Error>,
}

impl<S: RowSink> Recorder<S> {
    /// A recorder of the bus `slots` (each with the conversion from its bus unit) writing one
    /// row every `decimate` steps (0 counts as 1).
    pub fn new(sink: S, columns: Vec<(usize, Conversion)>, decimate: u64) -> Recorder<S> {
        let row = vec![0.0; columns.len()];
        Recorder {
            sink,
            columns,
            row,
            every: decimate.max(1),
            error: None,
        }
    }

    /// Writes the row of the present step when it is due (after an evaluation).
    pub fn observe(&mut self, asm: &Assembly) {
        if asm.steps() % self.every != 0 || self.error.is_some() {
            return;
        }
        for (k, (slot, conv)) in self.columns.iter().enumerate() {
            self.row[k] = conv.from_bus(asm.value(*slot));
        }
        if let Err(e) = self.sink.write_row(asm.time(), &self.row) {
            self.error = Some(e);
        }
    }

    /// The sink, or the first write error.
    pub fn finish(self) -> io::Result<S> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.sink),
        }
    }
}

/// A recorder that records nothing: the `R` of [`Assembly::run_observed`] for a run without
/// one.
pub struct NoSink;

impl RowSink for NoSink {
    fn write_row(&mut self, _time: f64, _values: &[f64]) -> io::Result<()> {
        Ok(())
    }
}

impl Assembly {
    /// Runs `n` steps: evaluate, check the bus every [`FINITE_CHECK_STEPS`] steps and at the
    /// last, `observe` the step, record it, commit. Stops at the first step whose bus holds a
    /// non-finite value (that step is neither observed nor committed) and returns it; `Ok`
    /// with the steps run otherwise.
    pub fn run_observed<S: RowSink>(
        &mut self,
        n: u64,
        mut recorder: Option<&mut Recorder<S>>,
        mut observe: impl FnMut(Step<'_>),
    ) -> Result<u64, NonFinite> {
        for k in 0..n {
            self.evaluate();
            let checked = k % FINITE_CHECK_STEPS == 0 || k + 1 == n;
            if checked && !self.bus_is_finite() {
                if let Some((port, value)) = self.first_non_finite() {
                    return Err(NonFinite {
                        time: self.time(),
                        port,
                        value,
                    });
                }
            }
            observe(Step {
                asm: self,
                index: k,
                checked,
            });
            if let Some(r) = recorder.as_deref_mut() {
                r.observe(self);
            }
            self.commit();
        }
        Ok(n)
    }
}
