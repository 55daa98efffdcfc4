//! The `p2sim` command line.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use plant_data::{ColumnMap, Log};
use serde_json::Value;

use crate::bench::{self, BenchOptions};

/// p2sim: plant models of hybrid vehicles, validated against measured data.
#[derive(Debug, Parser)]
#[command(name = "p2sim", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Sub-commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Registered component kinds, benches, shipped parameter sets and data maps.
    List,
    /// Run a bench feed-forward on a measured log and compare.
    Bench(BenchArgs),
    /// Identify parameters from test data.
    Identify(IdentifyArgs),
    /// Run the closed-loop vehicle over a drive cycle (default: wsu_p2 on UDDS, charge
    /// depleting).
    Run(RunArgs),
    /// A bench's metrics per signal and per operating regime, optionally an HTML report.
    Validate(ValidateArgs),
    /// What the simulation gets wrong and why: residual regression, every applicable model
    /// extension calibrated on the first part of the log and scored on the rest.
    Diagnose(DiagnoseArgs),
    /// Fit chosen base parameters of a bench's components on the first part of a log.
    Calibrate(CalibrateArgs),
}

/// Options naming a bench and its model.
#[derive(Debug, Args, Clone)]
pub struct ModelArgs {
    /// Bench name (see `p2sim list`).
    pub bench: String,
    /// Log and map.
    #[command(flatten)]
    pub data: DataArgs,
    /// Parameter file for the bench component (default: the reference vehicle's).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// A bench topology file replacing the shipped one (e.g. one written by
    /// `diagnose --write-extended`).
    #[arg(long)]
    pub topology: Option<PathBuf>,
    /// Override one parameter: ID.PARAM=VALUE.
    #[arg(long = "set", value_name = "ID.PARAM=VALUE")]
    pub sets: Vec<String>,
}

/// `p2sim validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Bench, log and model.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Write an HTML report (plots, residuals, histograms, regimes) and its JSON here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `p2sim diagnose`.
#[derive(Debug, Args)]
pub struct DiagnoseArgs {
    /// Bench, log and model.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Only these catalogue extensions (repeatable; default: every applicable one).
    #[arg(long = "extension", value_name = "ID")]
    pub extensions: Vec<String>,
    /// Share of the log (from its start) used for fitting; the rest is held out.
    #[arg(long, default_value_t = 0.6)]
    pub train_fraction: f64,
    /// Write the bench topology extended with the accepted causes (for `validate --topology`).
    #[arg(long)]
    pub write_extended: Option<PathBuf>,
    /// Write an HTML report of the extended model (or the baseline when nothing is found).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `p2sim calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Bench, log and model.
    #[command(flatten)]
    pub model: ModelArgs,
    /// A parameter to fit: ID.PARAM[=LO..HI] (a table is fitted as a scale of its values).
    #[arg(long = "param", value_name = "ID.PARAM[=LO..HI]", required = true)]
    pub params: Vec<String>,
    /// Share of the log (from its start) used for fitting.
    #[arg(long, default_value_t = 0.6)]
    pub train_fraction: f64,
    /// Output: the calibrated parameters of the component (or the topology when several
    /// components were calibrated).
    #[arg(long)]
    pub out: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `p2sim run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Vehicle: a shipped name (wsu_p2, wsu_p2_stock) or a topology JSON file.
    #[arg(long, default_value = "wsu_p2")]
    pub vehicle: String,
    /// Cycle: a shipped name (udds, hwfet, us06, wltc_3b, wltc_3a, nedc) or a CSV with
    /// time and vehicle_speed (a measured log's speed trace works too).
    #[arg(long, default_value = "udds")]
    pub cycle: String,
    /// Supervisory mode: cd (charge depleting, the reference strategy), cs, engine-only, ev.
    #[arg(long, default_value = "cd")]
    pub mode: String,
    /// Initial state of charge, %.
    #[arg(long)]
    pub soc_init: Option<f64>,
    /// Drive the cycle N times back to back.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Write every signal of LOG_SCHEMA the vehicle has.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Record every N-th step into --out.
    #[arg(long, default_value_t = 10)]
    pub decimate: usize,
    /// Override one parameter: ID.PARAM=VALUE.
    #[arg(long = "set", value_name = "ID.PARAM=VALUE")]
    pub sets: Vec<String>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Options shared by the commands that read a measured log.
#[derive(Debug, Args, Clone)]
pub struct DataArgs {
    /// Measured log (LOG_SCHEMA CSV, or any CSV with --map; .csv.gz read transparently).
    #[arg(long)]
    pub data: PathBuf,
    /// Column map: a shipped map's name or a JSON file.
    #[arg(long)]
    pub map: Option<String>,
    /// A signal the log lacks, as a constant in its canonical unit: NAME=VALUE.
    #[arg(long = "const", value_name = "NAME=VALUE")]
    pub consts: Vec<String>,
}

/// `p2sim bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Bench name (see `p2sim list`).
    pub bench: String,
    /// Log and map.
    #[command(flatten)]
    pub data: DataArgs,
    /// Parameter file for the bench component (default: the reference vehicle's).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Override one parameter: ID.PARAM=VALUE.
    #[arg(long = "set", value_name = "ID.PARAM=VALUE")]
    pub sets: Vec<String>,
    /// Write the simulated log (LOG_SCHEMA CSV).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Record every N-th step into --out.
    #[arg(long, default_value_t = 10)]
    pub decimate: usize,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// `p2sim identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// What to identify (`ess`).
    pub what: String,
    /// HPPC log(s); several files give several temperatures.
    #[arg(long, required = true)]
    pub hppc: Vec<PathBuf>,
    /// Low-rate OCV test (C/20 discharge and charge).
    #[arg(long)]
    pub ocv: Option<PathBuf>,
    /// Column map for the logs.
    #[arg(long)]
    pub map: Option<String>,
    /// Equivalent-circuit order.
    #[arg(long, default_value = "rc1", value_parser = ["rc1", "rc2"])]
    pub model: String,
    /// Output parameter file (cell level, 1s1p).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the identification report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::List => list(),
        Command::Bench(a) => bench_cmd(a),
        Command::Identify(a) => crate::identify::identify_cmd(a),
        Command::Run(a) => run_cmd(a),
        Command::Validate(a) => validate_cmd(a),
        Command::Diagnose(a) => diagnose_cmd(a),
        Command::Calibrate(a) => calibrate_cmd(a),
    }
}

fn list() -> Result<()> {
    println!("component kinds:");
    for k in plant_core::kinds() {
        println!("  {:<30} {}", k.kind, k.summary);
    }
    println!("benches:");
    for b in bench::benches() {
        println!("  {:<30} {}", b.name, b.summary);
    }
    println!("model extensions (diagnose):");
    for e in plant_core::extensions() {
        let params: Vec<String> = e
            .params
            .iter()
            .map(|p| format!("{} [{}..{}]", p.key, p.lo, p.hi))
            .collect();
        println!("  {:<30} {} ({})", e.id, e.kind, params.join(", "));
    }
    println!("vehicles:");
    for v in crate::builtin::VEHICLES {
        println!("  {v}");
    }
    println!("cycles:");
    println!("  {}", plant_cycles::Cycle::builtin_names().join(", "));
    println!("parameter sets:");
    for p in plant_data::parameter_sets() {
        println!("  {p}");
    }
    println!("data maps:");
    for m in ColumnMap::builtin_names() {
        println!("  {m}");
    }
    Ok(())
}

/// Reads a log with an optional map and `--const` values.
pub fn read_log(path: &Path, map: Option<&str>, consts: &[String]) -> Result<Log> {
    let map = match map {
        Some(m) => Some(ColumnMap::load(m)?),
        None => None,
    };
    let mut log = Log::read(path, map.as_ref())?;
    for c in consts {
        let (name, value) = c
            .split_once('=')
            .ok_or_else(|| anyhow!("--const {c}: expected NAME=VALUE"))?;
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| anyhow!("--const {c}: \"{value}\" is not a number"))?;
        if !v.is_finite() {
            bail!("--const {c}: the value must be finite");
        }
        log = log.with_constant(name.trim(), v);
    }
    Ok(log)
}

/// Parses `--set ID.PARAM=VALUE` options.
pub fn parse_sets(sets: &[String]) -> Result<Vec<(String, Value)>> {
    sets.iter()
        .map(|s| {
            let (path, value) = s
                .split_once('=')
                .ok_or_else(|| anyhow!("--set {s}: expected ID.PARAM=VALUE"))?;
            Ok((
                path.trim().to_string(),
                plant_vehicle_assembly::parse_value(value.trim()),
            ))
        })
        .collect()
}

fn bench_cmd(a: BenchArgs) -> Result<()> {
    let def = bench::bench(&a.bench)?;
    let log = read_log(&a.data.data, a.data.map.as_deref(), &a.data.consts)?;
    let opts = BenchOptions {
        params: a.params.as_ref().map(|p| p.to_string_lossy().into_owned()),
        overrides: parse_sets(&a.sets)?,
        out: a.out.clone(),
        decimate: a.decimate,
    };
    let run = bench::run_bench(def, &log, &opts).with_context(|| format!("{} bench", def.name))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&run.to_json())?);
    } else {
        print!("{}", run.table());
        if let Some(o) = &a.out {
            println!("simulated log written to {}", o.display());
        }
    }
    Ok(())
}

fn run_cmd(a: RunArgs) -> Result<()> {
    use crate::run::{load_vehicle, run_vehicle, Mode, RunOptions};
    if a.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    let mode = Mode::parse(&a.mode).map_err(|e| anyhow!("--mode: {e}"))?;
    let topo = load_vehicle(&a.vehicle)?;
    let cycle = plant_cycles::Cycle::load(&a.cycle)?;
    let opts = RunOptions {
        mode,
        soc_init: a.soc_init,
        repeat: a.repeat,
        out: a.out.clone(),
        decimate: a.decimate,
        overrides: parse_sets(&a.sets)?,
        progress: !a.json,
    };
    let s = run_vehicle(&topo, &cycle, &opts)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        print!("{}", s.table());
        if let Some(o) = &a.out {
            println!("log written to {}", o.display());
        }
    }
    Ok(())
}

/// The bench, its prepared topology, the log and the `--set` overrides of a model command.
type ModelSetup = (
    &'static bench::BenchDef,
    plant_vehicle_assembly::Topology,
    Log,
    Vec<(String, Value)>,
);

/// The bench, its prepared topology and the log of a model command.
fn model_setup(m: &ModelArgs) -> Result<ModelSetup> {
    let def = bench::bench(&m.bench)?;
    let log = read_log(&m.data.data, m.data.map.as_deref(), &m.data.consts)?;
    let refs: Vec<&str> = def.required.to_vec();
    log.require(&refs)?;
    let mut topo = match &m.topology {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| p.display().to_string())?;
            plant_vehicle_assembly::Topology::from_json(&text)
                .map_err(|e| anyhow!("topology {}: {e}", p.display()))?
        }
        None => def.topology(
            m.params
                .as_ref()
                .map(|p| p.to_string_lossy().into_owned())
                .as_deref(),
        )?,
    };
    (def.prepare)(&mut topo, &log)?;
    let sets = parse_sets(&m.sets)?;
    for (path, value) in &sets {
        let (id, rest) = path
            .split_once('.')
            .ok_or_else(|| anyhow!("--set {path}: expected ID.PARAM=VALUE"))?;
        if topo.component(id).is_none() {
            bail!("--set {path}: no component \"{id}\"");
        }
        let p = bench::inline_params(&mut topo, id)?;
        plant_vehicle_assembly::resolve::set_path(p, rest, value.clone())
            .map_err(|e| anyhow!("--set {path}: {e}"))?;
    }
    Ok((def, topo, log, sets))
}

fn validate_cmd(a: ValidateArgs) -> Result<()> {
    let (def, topo, log, _) = model_setup(&a.model)?;
    let run = bench::simulate(
        def,
        &topo,
        &log,
        &BenchOptions {
            decimate: 1,
            ..Default::default()
        },
    )
    .with_context(|| format!("{} bench", def.name))?;
    let regimes = crate::regimes::split(&log, &run.trace);
    let mut out = run.to_json();
    out["regimes"] = serde_json::to_value(&regimes)?;
    if let Some(dir) = &a.report {
        let title = format!("{} bench on {}", def.name, log.source);
        let page = crate::report::write_report(dir, &title, &run, &regimes, None)
            .with_context(|| dir.display().to_string())?;
        out["report"] = Value::from(page.display().to_string());
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print!("{}", run.table());
        println!("by regime (rmse of each signal):");
        for r in &regimes {
            let cells: Vec<String> = r
                .signals
                .iter()
                .map(|(s, m)| format!("{s} {:.4}", m.rmse))
                .collect();
            println!(
                "  {:<14} {:<16} {:>6.1} %  {}",
                r.family,
                r.regime,
                r.share_pct,
                cells.join(", ")
            );
        }
        if let Some(p) = out.get("report") {
            println!("report: {}", p.as_str().unwrap_or_default());
        }
    }
    Ok(())
}

fn diagnose_cmd(a: DiagnoseArgs) -> Result<()> {
    let (def, topo, log, _) = model_setup(&a.model)?;
    let opts = crate::diagnose::DiagnoseOptions {
        train_fraction: a.train_fraction,
        only: a.extensions.clone(),
        second_cause: true,
        progress: !a.json,
    };
    let d = crate::diagnose::diagnose(def, topo.clone(), &log, &opts)?;
    if let Some(path) = &a.write_extended {
        let t = d.extended.as_ref().unwrap_or(&topo);
        std::fs::write(path, serde_json::to_string_pretty(t)? + "\n")
            .with_context(|| path.display().to_string())?;
    }
    let mut out = serde_json::to_value(&d)?;
    if let Some(dir) = &a.report {
        let t = d.extended.as_ref().unwrap_or(&topo);
        let run = bench::simulate(
            def,
            t,
            &log,
            &BenchOptions {
                decimate: 1,
                ..Default::default()
            },
        )?;
        let regimes = crate::regimes::split(&log, &run.trace);
        let title = format!(
            "{} bench on {}: diagnosis ({})",
            def.name, log.source, d.verdict
        );
        let page = crate::report::write_report(
            dir,
            &title,
            &run,
            &regimes,
            Some(&serde_json::json!({"diagnosis": out.clone()})),
        )
        .with_context(|| dir.display().to_string())?;
        out["report"] = Value::from(page.display().to_string());
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print!("{}", d.table());
        if let Some(p) = &a.write_extended {
            println!("extended topology written to {}", p.display());
        }
    }
    Ok(())
}

fn calibrate_cmd(a: CalibrateArgs) -> Result<()> {
    let (def, topo, log, _) = model_setup(&a.model)?;
    let specs: Vec<crate::diagnose::CalibrateSpec> = a
        .params
        .iter()
        .map(|p| crate::diagnose::CalibrateSpec::parse(p).map_err(|e| anyhow!(e)))
        .collect::<Result<_>>()?;
    let c = crate::diagnose::calibrate(def, topo, &log, &specs, a.train_fraction)?;
    let mut ids: Vec<&str> = specs.iter().map(|s| s.id.as_str()).collect();
    ids.dedup();
    let written = if ids.len() == 1 {
        c.topology
            .component(ids[0])
            .map(|s| s.params.clone())
            .unwrap_or(Value::Null)
    } else {
        serde_json::to_value(&c.topology)?
    };
    std::fs::write(&a.out, serde_json::to_string_pretty(&written)? + "\n")
        .with_context(|| a.out.display().to_string())?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&c.result)?);
    } else {
        for (k, v) in &c.result.params {
            println!("{k} = {v:.6}");
        }
        println!(
            "held-out RMSE of {}: {:.1} % lower",
            def.primary(),
            c.result.gain_percent
        );
        println!("written to {}", a.out.display());
    }
    Ok(())
}
