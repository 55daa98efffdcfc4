//! Benches: a shipped topology run feed-forward on a measured log, compared signal by signal.

use std::path::PathBuf;

use plant_core::units;
use plant_data::{Log, LogError, LogWriter};
use plant_vehicle_assembly::resolve::resolve_params;
use plant_vehicle_assembly::{Assembly, AssemblyError, BuildOptions, Topology};
use serde::Serialize;
use serde_json::Value;
use thiserror::Error;

use crate::metrics::Metrics;
use crate::resolver::Resolver;
use crate::source::LogSource;

/// Why a bench cannot run.
#[derive(Debug, Error)]
pub enum BenchError {
    /// The log is unreadable or lacks a required column.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The topology or a parameter is wrong.
    #[error(transparent)]
    Assembly(#[from] AssemblyError),
    /// None of the bench's compared signals is in the log.
    #[error("{data}: the log has none of the signals the {bench} bench compares ({signals})")]
    NothingToCompare {
        /// Bench name.
        bench: String,
        /// Log.
        data: String,
        /// The compared signals.
        signals: String,
    },
    /// Unknown bench.
    #[error("unknown bench \"{0}\"; benches: {1}")]
    UnknownBench(String, String),
    /// Writing the simulated log failed.
    #[error("{path}: {message}")]
    Io {
        /// File.
        path: String,
        /// What failed.
        message: String,
    },
    /// Anything else with a clear message.
    #[error("{0}")]
    Other(String),
}

/// A compared signal: the log column and the output that simulates it.
#[derive(Debug, Clone, Copy)]
pub struct Compared {
    /// Log signal name.
    pub signal: &'static str,
    /// Output `"id.port"`.
    pub port: &'static str,
    /// Accumulated quantity (fuel used, SOC, distance): the final error is reported too.
    pub accumulated: bool,
}

/// Prepares a bench topology for one log (initial states from its first values).
pub type PrepareFn = fn(&mut Topology, &Log) -> Result<(), BenchError>;

/// A bench definition.
#[derive(Clone, Copy)]
pub struct BenchDef {
    /// Name on the command line (`ess`).
    pub name: &'static str,
    /// One line.
    pub summary: &'static str,
    /// Shipped topology (`topologies/ess_bench.json`).
    pub topology: &'static str,
    /// The component whose parameters `--params FILE` replaces.
    pub component: &'static str,
    /// Log columns the bench cannot run without.
    pub required: &'static [&'static str],
    /// Compared outputs; the first one is the primary signal.
    pub compared: &'static [Compared],
    /// Per-log preparation.
    pub prepare: PrepareFn,
}

impl BenchDef {
    /// The primary compared signal.
    pub fn primary(&self) -> &'static str {
        self.compared[0].signal
    }

    /// The bench topology, with `params` (a file path) replacing the parameters of
    /// [`BenchDef::component`] when given.
    pub fn topology(&self, params: Option<&str>) -> Result<Topology, BenchError> {
        let text = crate::builtin::file(self.topology).ok_or_else(|| {
            BenchError::Other(format!("shipped topology {} is missing", self.topology))
        })?;
        let mut topo = Topology::from_json(text).map_err(|message| AssemblyError::Topology {
            file: self.topology.into(),
            message,
        })?;
        if let Some(p) = params {
            let abs = std::fs::canonicalize(p).map_err(|e| BenchError::Io {
                path: p.into(),
                message: e.to_string(),
            })?;
            let spec = topo.component_mut(self.component).ok_or_else(|| {
                BenchError::Other(format!(
                    "bench topology has no component {}",
                    self.component
                ))
            })?;
            spec.params = Value::String(abs.to_string_lossy().into_owned());
        }
        Ok(topo)
    }
}

/// The shipped benches.
pub fn benches() -> &'static [BenchDef] {
    crate::benches::ALL
}

/// The bench named `name`.
pub fn bench(name: &str) -> Result<&'static BenchDef, BenchError> {
    benches().iter().find(|b| b.name == name).ok_or_else(|| {
        BenchError::UnknownBench(
            name.into(),
            benches()
                .iter()
                .map(|b| b.name)
                .collect::<Vec<_>>()
                .join(", "),
        )
    })
}

/// Resolves a component's parameters to an inline object (so that initial values can be set).
pub fn inline_params<'a>(topo: &'a mut Topology, id: &str) -> Result<&'a mut Value, BenchError> {
    let spec = topo
        .component_mut(id)
        .ok_or_else(|| BenchError::Other(format!("no component {id}")))?;
    let (params, _) = resolve_params(&Resolver, id, "", &spec.params)?;
    spec.params = params;
    Ok(&mut spec.params)
}

/// The first value of a log column, when finite.
pub fn first(log: &Log, name: &str) -> Option<f64> {
    log.column(name)
        .and_then(|c| c.values.first().copied())
        .filter(|v| v.is_finite())
}

/// Options of a bench run.
#[derive(Debug, Clone, Default)]
pub struct BenchOptions {
    /// Parameter file replacing the bench component's parameters.
    pub params: Option<String>,
    /// `--set` overrides.
    pub overrides: Vec<(String, Value)>,
    /// Write the simulated log here.
    pub out: Option<PathBuf>,
    /// Record every n-th step into `out` (>= 1).
    pub decimate: usize,
}

/// Streams the recorded columns of an assembly (the topology's `record` list) to a
/// LOG_SCHEMA CSV in canonical units, every n-th step, without keeping rows in memory.
pub struct Recorder {
    path: PathBuf,
    writer: LogWriter<Box<dyn std::io::Write>>,
    columns: Vec<(usize, units::Conversion)>,
    row: Vec<f64>,
    every: u64,
    error: Option<String>,
}

impl Recorder {
    /// A recorder writing `path`, one row every `decimate` steps (>= 1).
    pub fn create(
        asm: &Assembly,
        path: &std::path::Path,
        decimate: usize,
    ) -> Result<Recorder, BenchError> {
        let names: Vec<&str> = asm
            .record_columns()
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        let writer = LogWriter::create(path, &names).map_err(|e| BenchError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let columns: Vec<(usize, units::Conversion)> = asm
            .record_columns()
            .iter()
            .map(|c| {
                let unit = plant_data::signal(&c.name)
                    .map(|s| s.unit)
                    .unwrap_or(c.quantity.bus_unit());
                (
                    c.slot,
                    units::conversion(c.quantity, unit).unwrap_or(units::Conversion::IDENTITY),
                )
            })
            .collect();
        let row = vec![0.0; columns.len()];
        Ok(Recorder {
            path: path.to_path_buf(),
            writer,
            columns,
            row,
            every: decimate.max(1) as u64,
            error: None,
        })
    }

    /// Writes the row of the present step when it is due (call after `evaluate`).
    pub fn observe(&mut self, asm: &Assembly) {
        if asm.steps() % self.every != 0 || self.error.is_some() {
            return;
        }
        for (k, (slot, conv)) in self.columns.iter().enumerate() {
            self.row[k] = conv.from_bus(asm.value(*slot));
        }
        if let Err(e) = self.writer.write_row(asm.time(), &self.row) {
            self.error = Some(e.to_string());
        }
    }

    /// Flushes the file; the first write error, if any.
    pub fn finish(self) -> Result<(), BenchError> {
        let path = self.path.display().to_string();
        if let Some(message) = self.error {
            return Err(BenchError::Io { path, message });
        }
        self.writer
            .finish()
            .map(|_| ())
            .map_err(|e| BenchError::Io {
                path,
                message: e.to_string(),
            })
    }
}

/// Simulated and measured values of the compared signals at the log's rows.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Row times, s.
    pub time: Vec<f64>,
    /// Compared signal names (present in the log).
    pub signals: Vec<String>,
    /// Canonical units.
    pub units: Vec<String>,
    /// Simulated values per signal, per row.
    pub sim: Vec<Vec<f64>>,
    /// Measured values per signal, per row.
    pub meas: Vec<Vec<f64>>,
    /// Whether the signal is accumulated.
    pub accumulated: Vec<bool>,
}

/// Metrics of one compared signal.
#[derive(Debug, Clone, Serialize)]
pub struct SignalReport {
    /// Log signal.
    pub signal: String,
    /// Canonical unit.
    pub unit: String,
    /// Metrics.
    #[serde(flatten)]
    pub metrics: Metrics,
}

/// Result of a bench run.
#[derive(Debug, Clone)]
pub struct BenchRun {
    /// Bench name.
    pub bench: String,
    /// Log.
    pub data: String,
    /// Steps simulated.
    pub steps: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Algebraic loops that did not converge.
    pub loop_failures: u64,
    /// Per signal.
    pub signals: Vec<SignalReport>,
    /// The aligned values.
    pub trace: Trace,
}

impl BenchRun {
    /// The JSON object of `--json`.
    pub fn to_json(&self) -> Value {
        let mut sig = serde_json::Map::new();
        for s in &self.signals {
            sig.insert(
                s.signal.clone(),
                serde_json::to_value(s).unwrap_or(Value::Null),
            );
        }
        serde_json::json!({
            "bench": self.bench,
            "data": self.data,
            "steps": self.steps,
            "duration_s": self.duration_s,
            "loop_failures": self.loop_failures,
            "signals": sig,
        })
    }

    /// A human-readable table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} bench on {} ({} steps, {:.1} s simulated)\n{:<20} {:<6} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
            self.bench, self.data, self.steps, self.duration_s, "signal", "unit", "rmse", "mae", "max|err|", "bias", "final err"
        );
        for r in &self.signals {
            let m = &r.metrics;
            let fe = m
                .final_error
                .map(|v| format!("{v:.5}"))
                .unwrap_or_else(|| "-".into());
            s.push_str(&format!(
                "{:<20} {:<6} {:>12.5} {:>12.5} {:>12.5} {:>12.5} {:>12}\n",
                r.signal, r.unit, m.rmse, m.mae, m.max_abs, m.bias, fe
            ));
        }
        if self.loop_failures > 0 {
            s.push_str(&format!(
                "warning: {} algebraic-loop solves did not converge\n",
                self.loop_failures
            ));
        }
        s
    }
}

/// Runs `def` on `log`.
pub fn run_bench(def: &BenchDef, log: &Log, opts: &BenchOptions) -> Result<BenchRun, BenchError> {
    let refs: Vec<&str> = def.required.to_vec();
    log.require(&refs)?;
    let mut topo = def.topology(opts.params.as_deref())?;
    let named = |e| name_params_file(e, def.component, opts.params.as_deref());
    (def.prepare)(&mut topo, log).map_err(named)?;
    simulate(def, &topo, log, opts).map_err(named)
}

/// Names the `--params` file in an error about the bench component's parameters: `prepare`
/// inlines them (to set initial values), which loses the file name the assembly would report.
fn name_params_file(e: BenchError, component: &str, params: Option<&str>) -> BenchError {
    match (e, params) {
        (
            BenchError::Assembly(AssemblyError::Param {
                id,
                kind,
                file,
                path,
                message,
            }),
            Some(p),
        ) if id == component && file.is_empty() => BenchError::Assembly(AssemblyError::Param {
            id,
            kind,
            file: format!(" in {p}"),
            path,
            message,
        }),
        (e, _) => e,
    }
}

/// Runs a prepared bench topology on `log` and compares.
pub fn simulate(
    def: &BenchDef,
    topo: &Topology,
    log: &Log,
    opts: &BenchOptions,
) -> Result<BenchRun, BenchError> {
    let compared: Vec<&Compared> = def.compared.iter().filter(|c| log.has(c.signal)).collect();
    if compared.is_empty() {
        return Err(BenchError::NothingToCompare {
            bench: def.name.into(),
            data: log.source.clone(),
            signals: def
                .compared
                .iter()
                .map(|c| c.signal)
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let source = LogSource::new(log);
    let build = BuildOptions {
        base: String::new(),
        overrides: opts.overrides.clone(),
    };
    let mut asm = Assembly::build(topo, &Resolver, &source, &build)?;
    let t0 = log.time[0];
    let t_end = log.time[log.time.len() - 1];
    asm.set_start_time(t0);
    let dt = asm.dt();
    let n_steps = ((t_end - t0) / dt + 1e-9).floor() as u64 + 1;

    // Probes and canonical conversions of the compared signals.
    let mut probes = Vec::new();
    let mut trace = Trace::default();
    for c in &compared {
        let slot = asm.output_slot(c.port)?;
        let q = asm
            .output_quantity(c.port)
            .unwrap_or(plant_core::Quantity::Dimensionless);
        let col = log
            .column(c.signal)
            .ok_or_else(|| BenchError::Other(format!("log lost column {}", c.signal)))?;
        let conv = units::conversion(q, &col.unit).ok_or_else(|| {
            BenchError::Other(format!(
                "{}: unit {} does not match output {}",
                c.signal, col.unit, c.port
            ))
        })?;
        probes.push((slot, conv));
        trace.signals.push(c.signal.to_string());
        trace.units.push(col.unit.clone());
        trace.meas.push(col.values.clone());
        trace.sim.push(Vec::with_capacity(log.len()));
        trace.accumulated.push(c.accumulated);
    }
    trace.time = log.time.clone();

    // Optional streamed output of the recorded columns.
    let mut recorder = match &opts.out {
        Some(path) => Some(Recorder::create(&asm, path, opts.decimate)?),
        None => None,
    };
    let mut row = 0usize;
    let nrows = log.len();
    asm.run_steps(n_steps, |a| {
        let t = a.time();
        while row < nrows && log.time[row] < t + dt - 1e-9 {
            for (k, (slot, conv)) in probes.iter().enumerate() {
                trace.sim[k].push(conv.from_bus(a.value(*slot)));
            }
            row += 1;
        }
        if let Some(r) = recorder.as_mut() {
            r.observe(a);
        }
    });
    if let Some(r) = recorder {
        r.finish()?;
    }
    // Rows at the very end (after the last step) take the last simulated value.
    for s in &mut trace.sim {
        let last = s.last().copied().unwrap_or(f64::NAN);
        s.resize(nrows, last);
    }
    let signals = (0..trace.signals.len())
        .map(|k| SignalReport {
            signal: trace.signals[k].clone(),
            unit: trace.units[k].clone(),
            metrics: Metrics::compute(&trace.sim[k], &trace.meas[k], None, trace.accumulated[k]),
        })
        .collect();
    Ok(BenchRun {
        bench: def.name.into(),
        data: log.source.clone(),
        steps: n_steps,
        duration_s: n_steps as f64 * dt,
        loop_failures: asm.loop_stats().failures,
        signals,
        trace,
    })
}
