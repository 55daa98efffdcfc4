//! Benches: a shipped topology run feed-forward on a measured log, compared signal by signal.

use std::path::PathBuf;

use plant_core::text::num;
use plant_core::units;
use plant_data::writer::FileSink;
use plant_data::{Log, LogError, LogWriter};
use plant_vehicle_assembly::resolve::resolve_params;
use plant_vehicle_assembly::{
    step_count, Assembly, AssemblyError, BuildOptions, RowSink, Topology,
};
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
        /// The log's file name.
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
        /// The file being written.
        path: String,
        /// What failed.
        message: String,
    },
    /// A value of the log that sets an initial state is out of the component's range.
    #[error(transparent)]
    Seed(Box<SeedError>),
    /// The simulation left the range where its values are finite.
    #[error("{data}: the simulation became non-finite at t = {time} s (log row {row}): {port} = {value}; the model was driven outside its valid range (check the inputs near that row)")]
    NonFinite {
        /// The log (or cycle) the run was fed by.
        data: String,
        /// Time, s.
        time: String,
        /// 1-based line of the log row at that time.
        row: u64,
        /// The first non-finite output.
        port: String,
        /// Its value.
        value: String,
    },
    /// A vehicle name that is neither shipped nor a file.
    #[error("unknown vehicle \"{name}\": not a shipped vehicle ({known}) nor a file")]
    UnknownVehicle {
        /// The name given (clipped).
        name: String,
        /// The shipped vehicles.
        known: String,
    },
    /// A supervisory mode that is not one of the forceable ones.
    #[error("unknown mode \"{name}\"; modes: {known}")]
    UnknownMode {
        /// The name given (clipped).
        name: String,
        /// The modes a run takes.
        known: String,
    },
    /// A shipped topology a bench names is not in the binary (a build error).
    #[error("shipped topology {0} is missing")]
    MissingTopology(String),
    /// The topology lacks the component the job needs.
    #[error("{context}{owner} {topology} has no {what}{known}")]
    MissingComponent {
        /// What asked for it (`--mode: `), or empty.
        context: String,
        /// `vehicle` for a closed-loop run, else `topology`.
        owner: &'static str,
        /// Topology name.
        topology: String,
        /// The component: `component "ess"`, `supervisory controller`, `battery`.
        what: String,
        /// `; components: ...` when the job asked for an id, else empty.
        known: String,
    },
    /// An option value outside what the job accepts.
    #[error("{option} {value}: {message}")]
    BadOption {
        /// The option (`--soc-init`).
        option: String,
        /// The value as given.
        value: String,
        /// The rule it breaks.
        message: String,
    },
    /// The log does not suit the bench (a column or an operating point it needs).
    #[error("{file}: {message}")]
    UnsuitableLog {
        /// The log's file name.
        file: String,
        /// Why, with the row and column where there is one.
        message: String,
    },
    /// `--mode` on a bench without a supervisory controller.
    #[error("--mode {mode}: the {bench} bench has no supervisory controller (a {kind} component) in its topology {topology} to force a mode on; benches that take a mode: {known}")]
    NoMode {
        /// The mode asked for (command-line name).
        mode: &'static str,
        /// Bench name.
        bench: String,
        /// The topology's name.
        topology: String,
        /// The HSC's component kind.
        kind: &'static str,
        /// The shipped benches whose topology has one.
        known: String,
    },
    /// The unit of a log column does not measure the quantity of the output it is compared
    /// with.
    #[error("{signal}: unit {unit} does not match output {port}")]
    UnitMismatch {
        /// The compared signal.
        signal: String,
        /// The column's unit.
        unit: String,
        /// The compared output, `"<id>.<port>"`.
        port: String,
    },
}

/// A log value the component refuses as an initial state, named by the log's row and column.
#[derive(Debug, Error)]
#[error("{file}: row {row}, column {column}: {value} {unit} sets {target}, which {message}")]
pub struct SeedError {
    /// The log's file name.
    pub file: String,
    /// 1-based line number of the value.
    pub row: u64,
    /// Log column.
    pub column: String,
    /// The value, canonical unit.
    pub value: String,
    /// Its unit.
    pub unit: String,
    /// The parameter it sets, `id.param`.
    pub target: String,
    /// What the component says.
    pub message: String,
}

/// The pack's initial SOC and cell temperature, set from the log by the benches that have a
/// pack (`ess`, the vehicle benches).
pub const PACK_SEEDS: &[Seed] = &[
    Seed {
        component: "ess",
        param: "initial_soc_pct",
        signal: "battery_soc",
    },
    Seed {
        component: "ess",
        param: "initial_temp_degC",
        signal: "battery_temp",
    },
];

/// A parameter a bench sets from the first value of a log column (an initial state).
#[derive(Debug, Clone, Copy)]
pub struct Seed {
    /// Component id.
    pub component: &'static str,
    /// Parameter path.
    pub param: &'static str,
    /// The log signal it comes from.
    pub signal: &'static str,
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
    /// The parameters `prepare` sets from the log's first values, so that a value the
    /// component refuses is reported as the log's row and column.
    pub seeds: &'static [Seed],
}

impl BenchDef {
    /// The primary compared signal.
    pub fn primary(&self) -> &'static str {
        self.compared[0].signal
    }

    /// The bench topology, with `params` (a file path) replacing the parameters of
    /// [`BenchDef::component`] when given.
    pub fn topology(&self, params: Option<&str>) -> Result<Topology, BenchError> {
        let text = crate::builtin::file(self.topology)
            .ok_or_else(|| BenchError::MissingTopology(self.topology.into()))?;
        let mut topo = Topology::from_json_in(
            text,
            &format!("builtin:{}", self.topology),
            &crate::resolver::Resolver,
        )
        .map_err(|message| AssemblyError::Topology {
            file: self.topology.into(),
            message,
        })?;
        if let Some(p) = params {
            let topo_name = topo.name.clone();
            let abs = std::fs::canonicalize(p).map_err(|e| BenchError::Io {
                path: p.into(),
                message: e.to_string(),
            })?;
            let spec =
                topo.component_mut(self.component)
                    .ok_or_else(|| BenchError::MissingComponent {
                        context: String::new(),
                        owner: "topology",
                        topology: topo_name.clone(),
                        what: format!("component \"{}\"", self.component),
                        known: String::new(),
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

/// Forces the supervisory mode `mode` on the HSC (the component of kind
/// `soft_ecus.hsc`) of `topo`, a topology of bench `def` after its `prepare`: its
/// `forced_mode` parameter becomes `mode` (`cs`, `engine_only`, `ev`), or goes away for `cd`,
/// the default strategy. This replaces the mode that `prepare` takes from a logged
/// `hsc_mode`. A topology without an HSC is refused with [`BenchError::NoMode`], which names
/// the benches that take a mode; `off` (not a strategy) with [`BenchError::BadOption`].
pub fn set_mode(
    def: &BenchDef,
    topo: &mut Topology,
    mode: plant_core::codes::HscMode,
) -> Result<(), BenchError> {
    use plant_core::codes::HscMode;
    let kind = plant_soft_ecus::hsc::Hsc::KIND;
    if !HscMode::FORCEABLE.contains(&mode) {
        return Err(BenchError::BadOption {
            option: "--mode".into(),
            value: mode.cli_name().into(),
            message: format!("modes: {}", HscMode::CLI_NAMES.join(", ")),
        });
    }
    let Some(hsc) = crate::run::component_of_kind(topo, kind) else {
        return Err(BenchError::NoMode {
            mode: mode.cli_name(),
            bench: def.name.into(),
            topology: topo.name.clone(),
            kind,
            known: mode_benches().join(", "),
        });
    };
    if let Some(obj) = inline_params(topo, &hsc)?.as_object_mut() {
        match crate::run::forced_mode(mode) {
            Some(forced) => {
                obj.insert("forced_mode".into(), Value::from(forced));
            }
            None => {
                obj.remove("forced_mode");
            }
        }
    }
    Ok(())
}

/// The shipped benches whose topology has a supervisory controller (those [`set_mode`]
/// takes a mode on).
pub fn mode_benches() -> Vec<&'static str> {
    let kind = plant_soft_ecus::hsc::Hsc::KIND;
    benches()
        .iter()
        .filter(|b| {
            b.topology(None)
                .is_ok_and(|t| crate::run::component_of_kind(&t, kind).is_some())
        })
        .map(|b| b.name)
        .collect()
}

/// Resolves a component's parameters to an inline object (so that initial values can be set).
pub fn inline_params<'a>(topo: &'a mut Topology, id: &str) -> Result<&'a mut Value, BenchError> {
    let (name, ids) = (
        topo.name.clone(),
        topo.components
            .iter()
            .map(|c| c.id.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    );
    let spec = topo
        .component_mut(id)
        .ok_or_else(|| BenchError::MissingComponent {
            context: String::new(),
            owner: "topology",
            topology: name,
            what: format!("component \"{id}\""),
            known: format!("; components: {ids}"),
        })?;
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
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Parameter file replacing the bench component's parameters.
    pub params: Option<String>,
    /// `--set` overrides.
    pub overrides: Vec<(String, Value)>,
    /// Write the simulated log here.
    pub out: Option<PathBuf>,
    /// Record every n-th step into `out` (>= 1).
    pub decimate: usize,
    /// Largest number of steps of the run ([`plant_vehicle_assembly::MAX_STEPS`] by default).
    pub max_steps: u64,
    /// Also simulate, at the log's rows, the bench's compared signals the log lacks
    /// ([`Trace::unlogged`]).
    pub unlogged: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            params: None,
            overrides: Vec::new(),
            out: None,
            decimate: 1,
            max_steps: plant_vehicle_assembly::MAX_STEPS,
            unlogged: false,
        }
    }
}

/// What sets the step count of a run over rows `a..b` of `log`, for the limit's message: the
/// rows, their span and the largest interval between two of them.
pub fn duration_cause(log: &Log, a: usize, b: usize) -> String {
    let b = b.min(log.len()).max(a + 1);
    let span = log.time[b - 1] - log.time[a];
    let mut s = format!(
        "the log {}: rows {}-{} span {} s",
        log.source,
        log.line_number(a),
        log.line_number(b - 1),
        plant_core::text::sig(span, 9)
    );
    if let Some((gap, i)) = log.slice(a, b).largest_interval() {
        if gap > 0.1 * span {
            // A row held across a gap (--hold-gaps) carries the line of the row before it.
            let before = log.line_number(a + i - 1);
            let after = (a + i..b)
                .map(|j| log.line_number(j))
                .find(|&l| l != before)
                .unwrap_or(before);
            s.push_str(&format!(
                ", of which {} s between rows {before} and {after}",
                plant_core::text::sig(gap, 9)
            ));
        }
    }
    s
}

/// A LOG_SCHEMA CSV file as the sink of the assembly's [`Recorder`].
pub struct CsvSink {
    path: PathBuf,
    writer: LogWriter<FileSink>,
}

impl RowSink for CsvSink {
    fn write_row(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        self.writer.write_row(time, values)
    }
}

/// The recorded columns of an assembly (the topology's `record` list) streamed to a
/// LOG_SCHEMA CSV in canonical units.
pub type Recorder = plant_vehicle_assembly::Recorder<CsvSink>;

/// A recorder of `asm`'s record columns writing `path`, one row every `decimate` steps.
/// Each column is in the canonical unit of its LOG_SCHEMA signal, else in the unit its record
/// name brackets (`friction_brake_torque [Nm]`) when that measures its quantity, else in the
/// bus unit.
pub fn recorder(
    asm: &Assembly,
    path: &std::path::Path,
    decimate: usize,
) -> Result<Recorder, BenchError> {
    let cols: Vec<(&str, &str, units::Conversion)> = asm
        .record_columns()
        .iter()
        .map(|c| {
            let (name, bracket) = plant_data::signals::split_header(&c.name);
            let unit = match plant_data::signal(name) {
                Some(s) => s.unit,
                None => bracket
                    .filter(|u| units::conversion(c.quantity, u).is_some())
                    .unwrap_or(c.quantity.bus_unit()),
            };
            let conv = units::conversion(c.quantity, unit).unwrap_or(units::Conversion::IDENTITY);
            (name, unit, conv)
        })
        .collect();
    let names: Vec<(&str, &str)> = cols.iter().map(|(n, u, _)| (*n, *u)).collect();
    let writer = LogWriter::create(path, &names).map_err(|e| BenchError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let columns: Vec<(usize, units::Conversion)> = asm
        .record_columns()
        .iter()
        .zip(&cols)
        .map(|(c, (_, _, conv))| (c.slot, *conv))
        .collect();
    let sink = CsvSink {
        path: path.to_path_buf(),
        writer,
    };
    Ok(Recorder::new(sink, columns, decimate as u64))
}

/// Finishes a recorder's file and puts it in place (it replaces an earlier file only now,
/// whole); the first write error, if any, and then nothing is replaced.
pub fn finish_recording(recorder: Recorder, path: &std::path::Path) -> Result<(), BenchError> {
    let io = |e: std::io::Error| BenchError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let sink = recorder.finish().map_err(io)?;
    sink.writer.close().map_err(|e| BenchError::Io {
        path: sink.path.display().to_string(),
        message: e.to_string(),
    })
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
    /// With [`BenchOptions::unlogged`]: the bench's compared signals the log lacks, each
    /// with its simulated values per row in its LOG_SCHEMA unit (what a log of it would
    /// show).
    pub unlogged: Vec<(String, Vec<f64>)>,
}

/// Metrics of one compared signal.
#[derive(Debug, Clone, Serialize)]
pub struct SignalReport {
    /// Log signal.
    pub signal: String,
    /// Canonical unit.
    pub unit: String,
    /// The errors of the simulated against the measured signal.
    #[serde(flatten)]
    pub metrics: Metrics,
}

/// The RMSE of each compared signal pooled over `runs`: the root of the row-weighted mean
/// square of their RMSEs (runs without rows or with a non-finite RMSE of a signal left out
/// of it).
pub fn pooled_rmse(runs: &[&BenchRun]) -> std::collections::BTreeMap<String, f64> {
    let mut acc: std::collections::BTreeMap<String, (f64, usize)> = Default::default();
    for r in runs {
        for s in &r.signals {
            let m = &s.metrics;
            if m.rmse.is_finite() && m.n > 0 {
                let e = acc.entry(s.signal.clone()).or_insert((0.0, 0));
                e.0 += m.rmse * m.rmse * m.n as f64;
                e.1 += m.n;
            }
        }
    }
    acc.into_iter()
        .map(|(k, (s2, n))| (k, (s2 / n as f64).sqrt()))
        .collect()
}

/// Result of a bench run.
#[derive(Debug, Clone)]
pub struct BenchRun {
    /// Bench name.
    pub bench: String,
    /// The log's file name.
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
    /// What the user should know about the run (loops that did not converge, simulated
    /// values outside their plausible range, the parts of a log split at its gaps).
    pub warnings: Vec<String>,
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
            "warnings": self.warnings,
        })
    }

    /// A human-readable table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} bench on {} ({} steps, {:.1} s simulated)\n{:<20} {:<6} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
            self.bench, self.data, self.steps, self.duration_s, "signal", "unit", "rmse", "mae", "max|err|", "bias", "final err"
        );
        // Fixed decimals in the everyday range, scientific notation outside it (a run driven
        // far outside its range stays one readable line).
        let cell = |v: f64| {
            if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
                format!("{v:.5}")
            } else {
                format!("{v:.4e}")
            }
        };
        for r in &self.signals {
            let m = &r.metrics;
            let fe = m.final_error.map(cell).unwrap_or_else(|| "-".into());
            s.push_str(&format!(
                "{:<20} {:<6} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
                r.signal,
                r.unit,
                cell(m.rmse),
                cell(m.mae),
                cell(m.max_abs),
                cell(m.bias),
                fe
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
    (def.prepare)(&mut topo, log).map_err(|e| seed_error(def, log, None, named(e)))?;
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
        ) if id == component && file.is_none() => BenchError::Assembly(AssemblyError::Param {
            id,
            kind,
            file: Some(p.to_string()),
            path,
            message,
        }),
        (e, _) => e,
    }
}

/// A component's refusal of a parameter the bench set from the log ([`BenchDef::seeds`]),
/// reported as the log's row and column of the value.
///
/// Only a value that is the log's: none when `--set` overrides the parameter, nor when the
/// topology's value differs from the log's (it came from a parameter file or `--set`).
fn seed_error(
    def: &BenchDef,
    log: &Log,
    built: Option<(&Topology, &[(String, Value)])>,
    e: BenchError,
) -> BenchError {
    let BenchError::Assembly(AssemblyError::Param {
        id, path, message, ..
    }) = &e
    else {
        return e;
    };
    let Some(seed) = def
        .seeds
        .iter()
        .find(|s| s.component == id && s.param == path && log.has(s.signal))
    else {
        return e;
    };
    let (Some(col), Some(row)) = (log.column(seed.signal), log.first_sampled(seed.signal)) else {
        return e;
    };
    let Some(&value) = col.values.get(row) else {
        return e;
    };
    if let Some((topo, overrides)) = built {
        let target = format!("{id}.{path}");
        let set_value = topo
            .component(id)
            .and_then(|c| c.params.get(seed.param))
            .and_then(Value::as_f64);
        if overrides.iter().any(|(p, _)| *p == target) || set_value != Some(col.values[0]) {
            return e;
        }
    }
    BenchError::Seed(Box::new(SeedError {
        file: log.source.clone(),
        row: log.line_number(row),
        column: seed.signal.into(),
        value: num(value),
        unit: col.unit.clone(),
        target: format!("{id}.{path}"),
        message: message.clone(),
    }))
}

/// The step count of each part of `log` ([`Log::segments`]) at the step `dt` of topology
/// `name`, refused (naming the log's rows, its largest gap and the parts) when the whole job
/// exceeds `max_steps`.
pub fn step_counts(log: &Log, name: &str, dt: f64, max_steps: u64) -> Result<Vec<u64>, BenchError> {
    plant_vehicle_assembly::limits::check_time_step(name, dt)?;
    let segments = log.segments();
    let cause = || {
        let mut c = duration_cause(log, 0, log.len());
        if segments.len() > 1 {
            c.push_str(&format!(", run in {} parts", segments.len()));
        }
        c
    };
    let mut counts = Vec::with_capacity(segments.len());
    let mut total = 0u64;
    for seg in &segments {
        let span = log.time[seg.end - 1] - log.time[seg.start];
        let n = step_count(span, dt, u64::MAX, cause)?;
        total = total.saturating_add(n);
        counts.push(n);
    }
    if total > max_steps {
        return Err(AssemblyError::TooManySteps {
            steps: total.to_string(),
            dt: num(dt),
            limit: max_steps,
            cause: cause(),
        }
        .into());
    }
    Ok(counts)
}

/// Runs a prepared bench topology on `log` and compares. A log split at its gaps
/// ([`plant_data::GapPolicy::Split`]) runs part by part, each from its own first row (the
/// topology prepared again on the part); accumulated signals (fuel, distance) continue from
/// the log's value at the part's first row.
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
    let segments = log.segments();
    // Every part's step count first: a job past the limit is refused before it starts.
    let dt = topo.time_step_s;
    let counts = step_counts(log, &topo.name, dt, opts.max_steps)?;

    let mut trace = Trace {
        time: log.time.clone(),
        ..Default::default()
    };
    for c in &compared {
        let col = log.column(c.signal).ok_or(LogError::MissingColumn {
            file: log.source.clone(),
            column: c.signal.into(),
        })?;
        trace.signals.push(c.signal.to_string());
        trace.units.push(col.unit.clone());
        trace.meas.push(col.values.clone());
        trace.sim.push(Vec::with_capacity(log.len()));
        trace.accumulated.push(c.accumulated);
    }
    let unlogged: Vec<&Compared> = if opts.unlogged {
        def.compared
            .iter()
            .filter(|c| !log.has(c.signal) && plant_data::signal(c.signal).is_some())
            .collect()
    } else {
        Vec::new()
    };
    let mut unlogged_sim: Vec<Vec<f64>> = (0..unlogged.len())
        .map(|_| Vec::with_capacity(log.len()))
        .collect();
    let mut warnings = Vec::new();
    let mut recorder: Option<Recorder> = None;
    let mut loop_failures = 0u64;
    let mut steps = 0u64;
    for (k, seg) in segments.iter().enumerate() {
        let part;
        let (seg_log, seg_topo) = if segments.len() == 1 {
            (log, std::borrow::Cow::Borrowed(topo))
        } else {
            part = log.slice(seg.start, seg.end);
            let mut t = topo.clone();
            if k > 0 {
                (def.prepare)(&mut t, &part).map_err(|e| seed_error(def, &part, None, e))?;
            }
            (&part, std::borrow::Cow::Owned(t))
        };
        let first_sim = trace.sim.iter().map(Vec::len).collect::<Vec<_>>();
        let failures = simulate_part(
            def,
            &seg_topo,
            seg_log,
            opts,
            &compared,
            &unlogged,
            counts[k],
            &mut trace.sim,
            &mut unlogged_sim,
            &mut recorder,
            &mut warnings,
        )?;
        loop_failures += failures;
        steps += counts[k];
        // An accumulated counter the model starts at zero (distance, fuel used; not the SOC,
        // which the bench sets from the log) continues from the log's value at the part's
        // first row: an odometer or a fuel counter that was not reset compares as increments.
        for (j, c) in compared.iter().enumerate() {
            if !c.accumulated || def.seeds.iter().any(|s| s.signal == c.signal) {
                continue;
            }
            let i0 = first_sim[j];
            if let (Some(&sim0), Some(&meas0)) = (trace.sim[j].get(i0), trace.meas[j].get(i0)) {
                let off = meas0 - sim0;
                if off != 0.0 {
                    trace.sim[j][i0..].iter_mut().for_each(|v| *v += off);
                }
            }
        }
    }
    trace.unlogged = unlogged
        .iter()
        .zip(unlogged_sim)
        .filter(|(_, v)| v.len() == log.len())
        .map(|(c, v)| (c.signal.to_string(), v))
        .collect();
    if let (Some(r), Some(path)) = (recorder, opts.out.as_deref()) {
        finish_recording(r, path)?;
    }
    if segments.len() > 1 {
        let rows: Vec<String> = segments
            .iter()
            .map(|s| {
                format!(
                    "rows {}-{}",
                    log.line_number(s.start),
                    log.line_number(s.end - 1)
                )
            })
            .collect();
        warnings.push(format!(
            "the log is split at its gaps into {} parts run one by one, each from its own first row: {}",
            segments.len(),
            rows.join(", ")
        ));
    }
    if loop_failures > 0 {
        warnings.push(format!(
            "{loop_failures} algebraic-loop solves did not converge (the best iterate was kept)"
        ));
    }
    warnings.extend(ambient_contradiction(log));
    // Simulated values a log of this signal could not hold.
    for (j, name) in trace.signals.iter().enumerate() {
        let Some(sig) = plant_data::signal(name) else {
            continue;
        };
        if let Some(i) = trace.sim[j].iter().position(|&v| !sig.plausible(v)) {
            warnings.push(format!(
                "the simulated {name} reaches {} {} at t = {} s, outside its plausible range {}..{} {}: the model is outside the conditions it was made for",
                plant_core::text::sig(trace.sim[j][i], 4),
                sig.unit,
                num(trace.time[i]),
                num(sig.range.0),
                num(sig.range.1),
                sig.unit
            ));
        }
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
        steps,
        duration_s: steps as f64 * dt,
        loop_failures,
        signals,
        trace,
        warnings,
    })
}

/// How far below the logged ambient a battery must be, K, for [`ambient_contradiction`] to
/// doubt the ambient column.
pub const AMBIENT_MARGIN_K: f64 = 2.0;

/// How much a battery below its logged ambient must still cool within [`AMBIENT_CHECK_S`], K.
pub const AMBIENT_COOLING_K: f64 = 0.5;

/// The span over which [`ambient_contradiction`] looks for a cell cooling below its ambient, s.
pub const AMBIENT_CHECK_S: f64 = 60.0;

/// A warning when the log's `ambient_temp` cannot be the battery's ambient: the battery is
/// more than [`AMBIENT_MARGIN_K`] colder than it and still cools by [`AMBIENT_COOLING_K`]
/// within [`AMBIENT_CHECK_S`]. A battery that only makes heat (the models have no cooler)
/// warms toward its ambient from below;
/// one that keeps cooling there sits in a colder place than the column says (a chamber
/// channel stuck at 0 degC while the chamber runs at -10 degC), and a model fed that
/// ambient warms the cell to the wrong temperature.
pub fn ambient_contradiction(log: &Log) -> Option<String> {
    let (cell, amb) = (log.values("battery_temp")?, log.values("ambient_temp")?);
    let t = &log.time;
    let mut j = 0;
    for i in 0..t.len() {
        if !(cell[i].is_finite() && amb[i].is_finite()) || cell[i] > amb[i] - AMBIENT_MARGIN_K {
            continue;
        }
        j = j.max(i);
        while j + 1 < t.len() && t[j] < t[i] + AMBIENT_CHECK_S {
            j += 1;
        }
        if t[j] < t[i] + AMBIENT_CHECK_S || !cell[j].is_finite() {
            break;
        }
        if cell[j] < cell[i] - AMBIENT_COOLING_K {
            return Some(format!(
                "{}: at t = {} s (row {}) battery_temp is {} degC, {} K below ambient_temp ({} degC), and it is still falling ({} degC {} s later): a battery that only makes heat warms toward its ambient from below, so ambient_temp is not its ambient (or something cools it that the model does not have). Give the real one with --const ambient_temp=VALUE (it replaces the column)",
                log.source,
                num(t[i]),
                log.line_number(i),
                num(cell[i]),
                num(amb[i] - cell[i]),
                num(amb[i]),
                num(cell[j]),
                (t[j] - t[i]).round()
            ));
        }
    }
    None
}

/// One part of [`simulate`]: builds the assembly on `log` (a part of the whole), runs `n_steps`
/// and appends the simulated values at the part's rows to `sim` (and those of the `unlogged`
/// signals, where this topology has their output, to `unlogged_sim`). Returns the loop
/// failures.
#[allow(clippy::too_many_arguments)]
fn simulate_part(
    def: &BenchDef,
    topo: &Topology,
    log: &Log,
    opts: &BenchOptions,
    compared: &[&Compared],
    unlogged: &[&Compared],
    n_steps: u64,
    sim: &mut [Vec<f64>],
    unlogged_sim: &mut [Vec<f64>],
    recorder: &mut Option<Recorder>,
    warnings: &mut Vec<String>,
) -> Result<u64, BenchError> {
    let source = LogSource::new(log);
    let build = BuildOptions {
        base: String::new(),
        overrides: opts.overrides.clone(),
    };
    let mut asm = Assembly::build(topo, &Resolver, &source, &build)
        .map_err(|e| seed_error(def, log, Some((topo, &opts.overrides)), e.into()))?;
    let t0 = log.time[0];
    asm.set_start_time(t0);
    let dt = asm.dt();

    // Probes and canonical conversions of the compared signals.
    let mut probes = Vec::new();
    for c in compared {
        let slot = asm.output_slot(c.port)?;
        let q = asm
            .output_quantity(c.port)
            .unwrap_or(plant_core::Quantity::Dimensionless);
        let col = log.column(c.signal).ok_or(LogError::MissingColumn {
            file: log.source.clone(),
            column: c.signal.into(),
        })?;
        let conv = units::conversion(q, &col.unit).ok_or_else(|| BenchError::UnitMismatch {
            signal: c.signal.into(),
            unit: col.unit.clone(),
            port: c.port.into(),
        })?;
        probes.push((slot, conv));
    }
    // The unlogged signals this topology simulates, converted to their LOG_SCHEMA unit.
    let unlogged_probes: Vec<(usize, usize, units::Conversion)> = unlogged
        .iter()
        .enumerate()
        .filter_map(|(j, c)| {
            let slot = asm.output_slot(c.port).ok()?;
            let q = asm.output_quantity(c.port)?;
            let conv = units::conversion(q, plant_data::signal(c.signal)?.unit)?;
            Some((j, slot, conv))
        })
        .collect();
    if let (Some(path), None) = (&opts.out, recorder.as_ref()) {
        *recorder = Some(self::recorder(&asm, path, opts.decimate)?);
    }
    // Recorded LOG_SCHEMA signals the log does not compare: watched (with the finite check,
    // every FINITE_CHECK_STEPS steps) for values no log of that signal could hold (a cell
    // temperature of 1e50 degC under an absurd current).
    let watched: Vec<(usize, &'static plant_data::Signal, units::Conversion)> = asm
        .record_columns()
        .iter()
        .filter_map(|c| {
            let sig = plant_data::signal(&c.name)?;
            if compared.iter().any(|k| k.signal == sig.name) {
                return None;
            }
            let conv = units::conversion(c.quantity, sig.unit)?;
            Some((c.slot, sig, conv))
        })
        .collect();
    let mut left_range = vec![false; watched.len()];
    let mut row = 0usize;
    let nrows = log.len();
    let run = asm.run_observed(n_steps, recorder.as_mut(), |step| {
        let (asm, t) = (step.asm, step.asm.time());
        while row < nrows && log.time[row] < t + dt - 1e-9 {
            for (j, (slot, conv)) in probes.iter().enumerate() {
                sim[j].push(conv.from_bus(asm.value(*slot)));
            }
            for (j, slot, conv) in &unlogged_probes {
                unlogged_sim[*j].push(conv.from_bus(asm.value(*slot)));
            }
            row += 1;
        }
        for (j, (slot, sig, conv)) in watched.iter().enumerate().filter(|_| step.checked) {
            let v = conv.from_bus(asm.value(*slot));
            if !left_range[j] && !sig.plausible(v) {
                left_range[j] = true;
                warnings.push(format!(
                    "the simulated {} (not in the log) reaches {} {} at t = {} s, outside its plausible range {}..{} {}: the model is outside the conditions it was made for",
                    sig.name,
                    plant_core::text::sig(v, 4),
                    sig.unit,
                    num(t),
                    num(sig.range.0),
                    num(sig.range.1),
                    sig.unit
                ));
            }
        }
    });
    if let Err(bad) = run {
        let row = log
            .time
            .partition_point(|&x| x <= bad.time)
            .saturating_sub(1);
        return Err(BenchError::NonFinite {
            data: log.source.clone(),
            time: num(bad.time),
            row: log.line_number(row),
            port: bad.port,
            value: num(bad.value),
        });
    }
    // Rows at the very end (after the last step) take the last simulated value.
    let tail = |s: &mut Vec<f64>| {
        let last = s.last().copied().unwrap_or(f64::NAN);
        s.resize(s.len() + (nrows - row.min(nrows)), last);
    };
    sim.iter_mut().for_each(tail);
    for (j, _, _) in &unlogged_probes {
        tail(&mut unlogged_sim[*j]);
    }
    Ok(asm.loop_stats().failures)
}
