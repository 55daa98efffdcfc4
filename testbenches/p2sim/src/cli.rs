//! The `p2sim` command line: argument definitions, the checks every command shares (files,
//! logs, limits) and the commands themselves. Results go to stdout, warnings to stderr (and
//! into `warnings` of `--json`); errors are one line with exit code 2 (`main.rs`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, CommandFactory, Parser, Subcommand};
use plant_core::text::num;
use plant_data::{ColumnMap, GapPolicy, Log, ReadOptions};
use plant_vehicle_assembly::{Topology, MAX_STEPS};
use serde_json::Value;

use crate::identify::IdentifyArgs;
pub use crate::logs::read_log;
use crate::out::{print, print_json, warn};
use plant_testbenches::bench::{self, BenchOptions};

/// The version `--version` prints: the package version and the git revision it was built from.
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (git ",
    env!("P2SIM_GIT_REV"),
    ")"
);

const MAIN_EXAMPLES: &str = "\
Examples:
  p2sim run
  p2sim run --cycle hwfet --mode cs --soc-init 25 --json
  p2sim list

Bad input prints one line naming the file, row and column (or the topology path) and exits
with code 2. Limits (steps, step size, file sizes, log gaps): docs/LIMITS.md; the log
schema and its plausible ranges: docs/LOG_SCHEMA.md; every --json field: docs/JSON_OUTPUT.md.";

const RUN_EXAMPLES: &str = "\
Examples:
  p2sim run
  p2sim run --vehicle wsu_p2_stock --cycle us06 --json
  p2sim run --cycle hwfet --mode cs --soc-init 25
  p2sim run --vehicle bmw_i3 --cycle wltc_3b
  p2sim run --cycle data/measured/vehicle_bmw_i3_tum_realdriving/TripA04.csv.gz --map bmw_i3_tum --vehicle bmw_i3";

const BENCH_EXAMPLES: &str = "\
Examples:
  p2sim bench ess --data data/measured/battery_panasonic_18650pf/pan18650pf_25C_us06.csv.gz --map panasonic_18650pf --params data/params/panasonic_18650pf_25C_rc2.json
  p2sim bench edrive --data data/measured/vehicle_bmw_i3_tum_realdriving/TripA04.csv.gz --map bmw_i3_tum --json
  p2sim bench ess --data data/measured/battery_panasonic_18650pf/pan18650pf_25C_hppc.csv.gz --map panasonic_18650pf --params data/params/panasonic_18650pf_25C_rc2.json --hold-gaps";

const IDENTIFY_EXAMPLES: &str = "\
Examples:
  p2sim identify ess --hppc data/measured/battery_panasonic_18650pf/pan18650pf_25C_hppc.csv.gz --ocv data/measured/battery_panasonic_18650pf/pan18650pf_25C_c20_ocv.csv --map panasonic_18650pf --model rc2 --out cell_rc2.json";

const VALIDATE_EXAMPLES: &str = "\
Examples:
  p2sim validate edrive --data data/measured/vehicle_bmw_i3_tum_realdriving/TripA04.csv.gz --map bmw_i3_tum --report report_a04
  p2sim validate ess --data data/measured/battery_panasonic_18650pf/pan18650pf_0C_us06.csv.gz --map panasonic_18650pf --params data/params/panasonic_18650pf_0C_rc2.json --json";

const DIAGNOSE_EXAMPLES: &str = "\
Examples:
  p2sim diagnose edrive --data data/measured/vehicle_bmw_i3_tum_realdriving/TripA04.csv.gz --map bmw_i3_tum
  p2sim diagnose edrive --data data/measured/vehicle_bmw_i3_tum_realdriving/TripA04.csv.gz --map bmw_i3_tum --extension accessory.load --write-extended a04_extended.json --json";

const CALIBRATE_EXAMPLES: &str = "\
Examples:
  p2sim calibrate edrive --data data/measured/vehicle_bmw_i3_tum_realdriving/TripA01.csv.gz --map bmw_i3_tum --param acc.hv_current_A=0..20 --out acc_calibrated.json";

/// p2sim: plant models of hybrid vehicles, validated against measured data.
#[derive(Debug, Parser)]
#[command(name = "p2sim", version = VERSION, about, after_help = MAIN_EXAMPLES)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands of `p2sim`.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Registered component kinds, benches, model extensions, vehicles, cycles, parameter sets
    /// and data maps.
    #[command(after_help = "Examples:\n  p2sim list\n  p2sim list --json")]
    List(ListArgs),
    /// Run a bench feed-forward on a measured log and compare.
    #[command(after_help = BENCH_EXAMPLES)]
    Bench(BenchArgs),
    /// Identify parameters from test data.
    #[command(after_help = IDENTIFY_EXAMPLES)]
    Identify(IdentifyArgs),
    /// Run the closed-loop vehicle over a drive cycle (default: wsu_p2 on UDDS, charge
    /// depleting).
    #[command(after_help = RUN_EXAMPLES)]
    Run(RunArgs),
    /// A bench's metrics per signal and per operating regime, optionally an HTML report.
    #[command(after_help = VALIDATE_EXAMPLES)]
    Validate(ValidateArgs),
    /// What the simulation gets wrong and why: residual regression, every applicable model
    /// extension calibrated on the first part of the log and scored on the rest.
    #[command(after_help = DIAGNOSE_EXAMPLES)]
    Diagnose(DiagnoseArgs),
    /// Fit chosen base parameters of a bench's components on the first part of a log.
    #[command(after_help = CALIBRATE_EXAMPLES)]
    Calibrate(CalibrateArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    #[command(after_help = "Examples:\n  p2sim completions bash")]
    Completions(CompletionsArgs),
    /// Print the man page (roff), or write one page per command into a folder.
    #[command(after_help = "Examples:\n  p2sim man")]
    Man(ManArgs),
}

/// `p2sim list`.
#[derive(Debug, Args)]
pub struct ListArgs {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `p2sim completions`.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    pub shell: clap_complete::Shell,
}

/// `p2sim man`.
#[derive(Debug, Args)]
pub struct ManArgs {
    /// Write `p2sim.1` and `p2sim-<command>.1` into this folder instead of printing
    /// `p2sim.1`.
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

fn bench_help() -> String {
    let names: Vec<&str> = bench::benches().iter().map(|b| b.name).collect();
    format!("Bench name: {}", names.join(", "))
}

fn vehicle_help() -> String {
    format!(
        "Vehicle: a shipped name ({}) or a topology JSON file",
        plant_testbenches::builtin::VEHICLES.join(", ")
    )
}

fn cycle_help() -> String {
    format!(
        "Cycle: a shipped name ({}) or a CSV with time and vehicle_speed (a measured log's speed and grade, with --map for a logger's own columns)",
        plant_cycles::Cycle::builtin_names().join(", ")
    )
}

fn mode_help() -> String {
    format!(
        "Supervisory mode: {} (cd: charge depleting, the reference strategy)",
        plant_core::codes::HscMode::CLI_NAMES.join(", ")
    )
}

fn model_mode_help() -> String {
    format!(
        "{}; forced on the HSC of the benches that have one (vehicle, vehicle_mixed, vehicle_pedals), instead of the mode of the log's hsc_mode",
        mode_help()
    )
}

/// The limit on a job's steps.
#[derive(Debug, Args, Clone)]
pub struct LimitArgs {
    /// Largest number of simulation steps the job may take (docs/LIMITS.md).
    #[arg(long, value_name = "N", default_value_t = MAX_STEPS, allow_negative_numbers = true)]
    pub max_steps: u64,
}

/// Options naming a bench and its model.
#[derive(Debug, Args, Clone)]
pub struct ModelArgs {
    /// Bench name (see `p2sim list`).
    #[arg(help = bench_help())]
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
    #[arg(
        long = "set",
        value_name = "ID.PARAM=VALUE",
        allow_hyphen_values = true
    )]
    pub sets: Vec<String>,
    /// Supervisory mode forced on the bench's HSC (the vehicle benches), instead of the one
    /// of the log's `hsc_mode`.
    #[arg(long, help = model_mode_help())]
    pub mode: Option<String>,
    /// Step limit.
    #[command(flatten)]
    pub limits: LimitArgs,
}

/// `p2sim validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Bench, log and model.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Write an HTML report (plots, residuals, histograms, regimes) and its JSON into this
    /// folder (new, empty, or an earlier report); with several logs, one page per log in
    /// log1/, log2/, … and a first page over them all.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write the report into a folder that holds other files (report files are replaced).
    #[arg(long)]
    pub force: bool,
    /// Print one line per stage of a long job on stderr (whether or not it is a terminal;
    /// replaces the bar).
    #[arg(long)]
    pub progress: bool,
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
    /// Share of each log (from its start) used for fitting; the rest is held out.
    #[arg(long, default_value_t = 0.6, allow_negative_numbers = true)]
    pub train_fraction: f64,
    /// A log held out whole (repeatable): scored only, never fitted on (cross-log
    /// validation); read with the same --map and --const as --data.
    #[arg(long, value_name = "LOG")]
    pub holdout: Vec<PathBuf>,
    /// Block resamples of the training rows: how often each cause is chosen (0: none).
    #[arg(long, default_value_t = 0, value_name = "K")]
    pub bootstrap: usize,
    /// Seed of the bootstrap's resampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the bench topology extended with the accepted causes (for `validate --topology`;
    /// with several logs, the topology prepared on the first).
    #[arg(long)]
    pub write_extended: Option<PathBuf>,
    /// Write an HTML report of the extended model (or the baseline when nothing is found)
    /// into this folder (new, empty, or an earlier report).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write the report into a folder that holds other files (report files are replaced).
    #[arg(long)]
    pub force: bool,
    /// Print one line per stage of a long job on stderr (whether or not it is a terminal;
    /// replaces the bar).
    #[arg(long)]
    pub progress: bool,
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
    #[arg(
        long = "param",
        id = "fit_param",
        value_name = "ID.PARAM[=LO..HI]",
        required = true,
        allow_hyphen_values = true
    )]
    pub fit: Vec<String>,
    /// Share of each log (from its start) used for fitting.
    #[arg(long, default_value_t = 0.6, allow_negative_numbers = true)]
    pub train_fraction: f64,
    /// A log held out whole (repeatable): scored only, never fitted on.
    #[arg(long, value_name = "LOG")]
    pub holdout: Vec<PathBuf>,
    /// Output: the calibrated parameters of the component (or the topology when several
    /// components were calibrated).
    #[arg(long)]
    pub out: PathBuf,
    /// Print one line per stage of a long job on stderr (whether or not it is a terminal;
    /// replaces the bar).
    #[arg(long)]
    pub progress: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `p2sim run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The vehicle: a shipped name or a topology file.
    #[arg(long, default_value = "wsu_p2", help = vehicle_help())]
    pub vehicle: String,
    /// The drive cycle: a shipped name or a file.
    #[arg(long, default_value = "udds", help = cycle_help())]
    pub cycle: String,
    /// Column map for a cycle read from a logger's file: a shipped map's name or a JSON file.
    #[arg(long)]
    pub map: Option<String>,
    /// Supervisory mode.
    #[arg(long, default_value = "cd", help = mode_help())]
    pub mode: String,
    /// Initial state of charge, %.
    #[arg(long, allow_negative_numbers = true)]
    pub soc_init: Option<f64>,
    /// Drive the cycle N times back to back.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub repeat: usize,
    /// Write every signal of LOG_SCHEMA the vehicle has.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Record every N-th step into --out.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    pub decimate: usize,
    /// Override one parameter: ID.PARAM=VALUE.
    #[arg(
        long = "set",
        value_name = "ID.PARAM=VALUE",
        allow_hyphen_values = true
    )]
    pub sets: Vec<String>,
    /// Accept cycle values outside their plausible range (docs/LOG_SCHEMA.md).
    #[arg(long)]
    pub allow_implausible: bool,
    /// Hold the cycle's speed across a gap in its time instead of refusing it.
    #[arg(long)]
    pub hold_gaps: bool,
    /// Step limit.
    #[command(flatten)]
    pub limits: LimitArgs,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Add the wall-clock time to the JSON object (`timing`); without it the JSON of two runs
    /// is identical.
    #[arg(long)]
    pub timing: bool,
}

/// Options shared by the commands that read a measured log.
#[derive(Debug, Args, Clone)]
pub struct DataArgs {
    /// Measured log (LOG_SCHEMA CSV, or any CSV with --map; a gzip-compressed file is read
    /// transparently). validate, diagnose and calibrate take several (repeat --data): one
    /// model fitted and scored on all of them.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Column map: a shipped map's name or a JSON file.
    #[arg(long)]
    pub map: Option<String>,
    /// A signal the log lacks, as a constant in its canonical unit: NAME=VALUE (a LOG_SCHEMA
    /// signal).
    #[arg(long = "const", value_name = "NAME=VALUE", allow_hyphen_values = true)]
    pub consts: Vec<String>,
    /// Accept log values outside their signal's plausible range (docs/LOG_SCHEMA.md).
    #[arg(long)]
    pub allow_implausible: bool,
    /// Hold the values of the row before a time gap until the row after it, instead of
    /// refusing the log (a gap is longer than 1000 times the median row interval).
    #[arg(long, conflicts_with = "split_at_gaps")]
    pub hold_gaps: bool,
    /// Run each part of a log between its time gaps on its own, from its own first row.
    #[arg(long)]
    pub split_at_gaps: bool,
}

impl DataArgs {
    /// The one log these options name (a command that takes one), with its `--const` values
    /// and the reader's checks, and the warnings of reading it (see [`read_log`]).
    pub fn read(&self, command: &str) -> Result<(Log, Vec<String>)> {
        let path = self.one(command)?;
        self.read_file(path)
    }

    /// The one `--data` file of a command that takes one.
    pub fn one(&self, command: &str) -> Result<&Path> {
        match self.data.as_slice() {
            [one] => Ok(one),
            _ => bail!(
                "--data: {command} takes one log ({} given); validate, diagnose and calibrate take several",
                self.data.len()
            ),
        }
    }

    /// The log at `path`, read with these options.
    pub fn read_file(&self, path: &Path) -> Result<(Log, Vec<String>)> {
        let mut warnings = Vec::new();
        let log = read_log(
            path,
            self.map.as_deref(),
            &self.consts,
            &self.read_options(),
            &mut warnings,
        )?;
        Ok((log, warnings))
    }

    /// The reader's checks these options ask for.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            allow_implausible: self.allow_implausible,
            gaps: if self.hold_gaps {
                GapPolicy::Hold
            } else if self.split_at_gaps {
                GapPolicy::Split
            } else {
                GapPolicy::Error
            },
        }
    }
}

/// `p2sim bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Bench name (see `p2sim list`).
    #[arg(help = bench_help())]
    pub bench: String,
    /// Log and map.
    #[command(flatten)]
    pub data: DataArgs,
    /// Parameter file for the bench component (default: the reference vehicle's).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Override one parameter: ID.PARAM=VALUE.
    #[arg(
        long = "set",
        value_name = "ID.PARAM=VALUE",
        allow_hyphen_values = true
    )]
    pub sets: Vec<String>,
    /// Write the simulated log (LOG_SCHEMA CSV, units in the header).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Record every N-th step into --out.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    pub decimate: usize,
    /// Step limit.
    #[command(flatten)]
    pub limits: LimitArgs,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::List(a) => list(a),
        Command::Bench(a) => bench_cmd(a),
        Command::Identify(a) => crate::identify::identify_cmd(a),
        Command::Run(a) => run_cmd(a),
        Command::Validate(a) => validate_cmd(a),
        Command::Diagnose(a) => diagnose_cmd(a),
        Command::Calibrate(a) => calibrate_cmd(a),
        Command::Completions(a) => {
            let mut buf = Vec::new();
            clap_complete::generate(a.shell, &mut Cli::command(), "p2sim", &mut buf);
            print(&String::from_utf8_lossy(&buf))
        }
        Command::Man(a) => man_cmd(a),
    }
}

fn man_cmd(a: ManArgs) -> Result<()> {
    let cmd = Cli::command();
    match a.dir {
        None => {
            let mut buf = Vec::new();
            clap_mangen::Man::new(cmd).render(&mut buf)?;
            print(&String::from_utf8_lossy(&buf))
        }
        Some(dir) => {
            std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
            let mut pages = vec![("p2sim.1".to_string(), cmd.clone())];
            for sub in cmd.get_subcommands() {
                let name = format!("p2sim-{}", sub.get_name());
                pages.push((format!("{name}.1"), sub.clone().name(name)));
            }
            for (file, c) in pages {
                let mut buf = Vec::new();
                clap_mangen::Man::new(c).render(&mut buf)?;
                let path = dir.join(&file);
                plant_data::write_atomic(&path, &buf)
                    .with_context(|| path.display().to_string())?;
            }
            print(&format!("man pages written to {}\n", dir.display()))
        }
    }
}

fn list(a: ListArgs) -> Result<()> {
    let kinds: Vec<(&str, &str)> = plant_core::kinds()
        .iter()
        .map(|k| (k.kind, k.summary))
        .collect();
    let benches: Vec<(&str, &str)> = bench::benches()
        .iter()
        .map(|b| (b.name, b.summary))
        .collect();
    let exts: Vec<(&str, &str, String)> = plant_core::extensions()
        .iter()
        .map(|e| {
            let params: Vec<String> = e
                .params
                .iter()
                .map(|p| format!("{} [{}..{}]", p.key, num(p.lo), num(p.hi)))
                .collect();
            (e.id, e.kind, params.join(", "))
        })
        .collect();
    let cycles = plant_cycles::Cycle::builtin_names();
    let sets = plant_data::parameter_sets();
    let maps = ColumnMap::builtin_names();
    if a.json {
        let obj = |v: &[(&str, &str)]| -> Value {
            v.iter()
                .map(|(k, s)| (k.to_string(), Value::from(*s)))
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        let ext: serde_json::Map<String, Value> = exts
            .iter()
            .map(|(id, kind, p)| {
                (
                    id.to_string(),
                    serde_json::json!({"kind": kind, "params": p}),
                )
            })
            .collect();
        return print_json(
            serde_json::json!({
                "kinds": obj(&kinds),
                "benches": obj(&benches),
                "extensions": ext,
                "vehicles": plant_testbenches::builtin::VEHICLES,
                "cycles": cycles,
                "parameter_sets": sets,
                "maps": maps,
            }),
            &[],
        );
    }
    let mut s = String::from("component kinds:\n");
    for (k, d) in &kinds {
        s.push_str(&format!("  {k:<30} {d}\n"));
    }
    s.push_str("benches:\n");
    for (b, d) in &benches {
        s.push_str(&format!("  {b:<30} {d}\n"));
    }
    s.push_str("model extensions (diagnose):\n");
    for (id, kind, p) in &exts {
        s.push_str(&format!("  {id:<30} {kind} ({p})\n"));
    }
    s.push_str("vehicles:\n");
    for v in plant_testbenches::builtin::VEHICLES {
        s.push_str(&format!("  {v}\n"));
    }
    s.push_str(&format!("cycles:\n  {}\n", cycles.join(", ")));
    s.push_str("parameter sets:\n");
    for p in sets {
        s.push_str(&format!("  {p}\n"));
    }
    s.push_str("data maps:\n");
    for m in maps {
        s.push_str(&format!("  {m}\n"));
    }
    print(&s)
}

/// A map's file, when `map` names one rather than a shipped map.
fn map_file(map: Option<&str>) -> Option<PathBuf> {
    map.filter(|m| ColumnMap::builtin(m).is_none())
        .map(PathBuf::from)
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

/// Refuses outputs that are inputs of the command (or each other).
fn guard(inputs: &[(&str, PathBuf)], outputs: &[(&str, &Path)]) -> Result<()> {
    let inputs: Vec<(&str, &Path)> = inputs.iter().map(|(n, p)| (*n, p.as_path())).collect();
    plant_data::check_outputs(&inputs, outputs).map_err(|e| anyhow!(e))
}

/// Refuses a `--report` folder that holds files other than an earlier report (unless
/// `force`), and one where the report would overwrite an input.
fn guard_report(dir: &Path, force: bool, inputs: &[(&str, PathBuf)]) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("--report {}: is a file, not a folder", dir.display());
    }
    let nonempty = std::fs::read_dir(dir).is_ok_and(|mut e| e.next().is_some());
    if nonempty && !force && !plant_report::is_report_dir(dir) {
        bail!(
            "--report {}: the folder holds files that are not an earlier p2sim report; choose a new folder, or --force to write the report (index.html, report.json, *.svg) into it",
            dir.display()
        );
    }
    let canon_dir = std::fs::canonicalize(dir).ok();
    for (name, p) in inputs {
        let Some(resolved) = plant_data::files::resolve_output(p) else {
            continue;
        };
        let in_dir = canon_dir.is_some() && resolved.parent() == canon_dir.as_deref();
        let report_name = resolved
            .file_name()
            .is_some_and(|f| plant_report::is_report_file(&f.to_string_lossy()));
        if in_dir && report_name {
            bail!(
                "--report {}: the report would overwrite the input {name} {}",
                dir.display(),
                p.display()
            );
        }
    }
    Ok(())
}

/// The topology of a model command: `--topology FILE` (its references relative to its
/// folder) or the bench's own, with `--params FILE` as the bench component's parameters in
/// either case.
fn model_topology(def: &bench::BenchDef, m: &ModelArgs) -> Result<Topology> {
    let params = m.params.as_ref().map(|p| p.to_string_lossy().into_owned());
    match &m.topology {
        None => Ok(def.topology(params.as_deref())?),
        Some(p) => {
            let mut topo = plant_testbenches::run::load_topology_file(p)?;
            if let Some(file) = &m.params {
                let abs = std::fs::canonicalize(file)
                    .with_context(|| format!("--params {}", file.display()))?;
                let ids: Vec<String> = topo.components.iter().map(|c| c.id.clone()).collect();
                let spec = topo.component_mut(def.component).ok_or_else(|| {
                    anyhow!(
                        "--params {}: the topology {} has no component \"{}\" (the {} bench's) to take them; components: {}",
                        file.display(),
                        p.display(),
                        def.component,
                        def.name,
                        ids.join(", ")
                    )
                })?;
                spec.params = Value::String(abs.to_string_lossy().into_owned());
            }
            Ok(topo)
        }
    }
}

/// The inputs of a command that reads a log: `--data`, a map file, `--params`, `--topology`
/// and every parameter file the topology reads.
fn model_inputs(m: &ModelArgs) -> Result<Vec<(&'static str, PathBuf)>> {
    let def = bench::bench(&m.bench)?;
    let mut v: Vec<(&'static str, PathBuf)> =
        m.data.data.iter().map(|d| ("--data", d.clone())).collect();
    if let Some(f) = map_file(m.data.map.as_deref()) {
        v.push(("--map", f));
    }
    if let Some(p) = &m.params {
        v.push(("--params", p.clone()));
    }
    if let Some(t) = &m.topology {
        v.push(("--topology", t.clone()));
        for f in base_topologies(t) {
            v.push(("a topology file it reads", f));
        }
    }
    for f in plant_testbenches::resolver::parameter_files(&model_topology(def, m)?) {
        v.push(("a parameter file it reads", f));
    }
    Ok(v)
}

/// The `$base` topologies an overlay file reads (the file itself left out).
fn base_topologies(file: &Path) -> Vec<PathBuf> {
    plant_vehicle_assembly::overlay::topology_files(
        &file.to_string_lossy(),
        &plant_testbenches::resolver::Resolver,
    )
    .into_iter()
    .skip(1)
    .collect()
}

/// `value` with `first` (the warnings of reading the log) ahead of the warnings it carries.
fn with_warnings_first(mut value: Value, first: &[String]) -> Value {
    let mut all: Vec<Value> = first.iter().map(|w| Value::from(w.as_str())).collect();
    if let Some(Value::Array(w)) = value.get("warnings") {
        all.extend(w.iter().cloned());
    }
    value["warnings"] = Value::from(all);
    value
}

fn print_warnings(warnings: &[String]) {
    for w in warnings {
        warn(w);
    }
}

fn bench_cmd(a: BenchArgs) -> Result<()> {
    if a.decimate == 0 {
        bail!("--decimate must be at least 1");
    }
    let mut inputs = vec![("--data", a.data.one("bench")?.to_path_buf())];
    if let Some(f) = map_file(a.data.map.as_deref()) {
        inputs.push(("--map", f));
    }
    if let Some(p) = &a.params {
        inputs.push(("--params", p.clone()));
    }
    let def = bench::bench(&a.bench)?;
    if let Some(o) = &a.out {
        let params = a.params.as_ref().map(|p| p.to_string_lossy().into_owned());
        for f in plant_testbenches::resolver::parameter_files(&def.topology(params.as_deref())?) {
            inputs.push(("a parameter file it reads", f));
        }
        guard(&inputs, &[("--out", o)])?;
    }
    let (log, warnings) = a.data.read("bench")?;
    let opts = BenchOptions {
        params: a.params.as_ref().map(|p| p.to_string_lossy().into_owned()),
        overrides: parse_sets(&a.sets)?,
        out: a.out.clone(),
        decimate: a.decimate,
        max_steps: a.limits.max_steps,
        unlogged: false,
    };
    let run = bench::run_bench(def, &log, &opts).with_context(|| format!("{} bench", def.name))?;
    print_warnings(&run.warnings);
    if a.json {
        print_json(with_warnings_first(run.to_json(), &warnings), &[])
    } else {
        let mut s = run.table();
        if let Some(o) = &a.out {
            s.push_str(&format!("simulated log written to {}\n", o.display()));
        }
        print(&s)
    }
}

fn run_cmd(a: RunArgs) -> Result<()> {
    use plant_testbenches::run::{load_vehicle, parse_mode, run_vehicle, RunOptions};
    if a.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    if a.decimate == 0 {
        bail!("--decimate must be at least 1");
    }
    let mode = parse_mode(&a.mode).map_err(|e| anyhow!("--mode: {e}"))?;
    let topo = load_vehicle(&a.vehicle)?;
    let mut inputs = Vec::new();
    if Path::new(&a.vehicle).is_file() {
        inputs.push(("--vehicle", PathBuf::from(&a.vehicle)));
        for f in base_topologies(Path::new(&a.vehicle)) {
            inputs.push(("a topology file of --vehicle", f));
        }
    }
    for f in plant_testbenches::resolver::parameter_files(&topo) {
        inputs.push(("a parameter file of --vehicle", f));
    }
    if Path::new(&a.cycle).exists() {
        inputs.push(("--cycle", PathBuf::from(&a.cycle)));
    }
    if let Some(f) = map_file(a.map.as_deref()) {
        inputs.push(("--map", f));
    }
    if let Some(o) = &a.out {
        guard(&inputs, &[("--out", o)])?;
    }
    let map = match &a.map {
        Some(m) => Some(ColumnMap::load(m)?),
        None => None,
    };
    let ropts = ReadOptions {
        allow_implausible: a.allow_implausible,
        gaps: if a.hold_gaps {
            GapPolicy::Hold
        } else {
            GapPolicy::Error
        },
    };
    if map.is_some()
        && plant_cycles::Cycle::builtin(&a.cycle).is_some()
        && !Path::new(&a.cycle).is_file()
    {
        bail!(
            "--map {}: the cycle {} is a shipped cycle, not a file to read through a map",
            a.map.as_deref().unwrap_or_default(),
            a.cycle
        );
    }
    let cycle = plant_cycles::Cycle::load_with(&a.cycle, map.as_ref(), &ropts)?;
    let opts = RunOptions {
        mode,
        soc_init: a.soc_init,
        repeat: a.repeat,
        out: a.out.clone(),
        decimate: a.decimate,
        overrides: parse_sets(&a.sets)?,
        progress: crate::progress::Bar::for_job(!a.json, true, "running", Duration::from_secs(1)),
        max_steps: a.limits.max_steps,
    };
    let s = run_vehicle(&topo, &cycle, &opts)?;
    print_warnings(&s.warnings);
    if a.json {
        let mut v = serde_json::to_value(&s)?;
        if a.timing {
            v["timing"] = serde_json::json!({
                "wall_s": s.wall_time_s,
                "steps_per_s": s.steps as f64 / s.wall_time_s.max(1e-9),
            });
        }
        print_json(v, &[])
    } else {
        let mut text = s.table();
        if let Some(o) = &a.out {
            text.push_str(&format!("log written to {}\n", o.display()));
        }
        print(&text)
    }
}

/// One log of a model command and the bench topology prepared on it.
struct LogSetup {
    log: Log,
    topo: Topology,
    /// Given with `--holdout`: scored only.
    held_out: bool,
}

/// The bench, a topology prepared on each log, and the warnings of reading them.
type ModelSetup = (&'static bench::BenchDef, Vec<LogSetup>, Vec<String>);

/// The bench and the logs of a model command (`--data`, then the `holdout` logs), each with
/// the bench topology prepared on it and the `--set` overrides applied.
fn model_setup(m: &ModelArgs, holdout: &[PathBuf]) -> Result<ModelSetup> {
    let def = bench::bench(&m.bench)?;
    let mode = m
        .mode
        .as_deref()
        .map(|s| plant_testbenches::run::parse_mode(s).map_err(|e| anyhow!("--mode: {e}")))
        .transpose()?;
    for h in holdout {
        let same = |d: &PathBuf| match (std::fs::canonicalize(d), std::fs::canonicalize(h)) {
            (Ok(a), Ok(b)) => a == b,
            _ => d == h,
        };
        if m.data.data.iter().any(same) {
            bail!(
                "--holdout {}: the log is also given with --data; a held-out log is only scored, so give it once, with --holdout",
                h.display()
            );
        }
    }
    let base = model_topology(def, m)?;
    let sets = parse_sets(&m.sets)?;
    let mut out = Vec::new();
    let mut warnings = Vec::new();
    let files = m.data.data.iter().map(|p| (p, false));
    for (path, held_out) in files.chain(holdout.iter().map(|p| (p, true))) {
        let (log, w) = m.data.read_file(path)?;
        warnings.extend(w);
        let refs: Vec<&str> = def.required.to_vec();
        log.require(&refs)?;
        let mut topo = base.clone();
        // The step count of the whole job before anything runs.
        bench::step_counts(&log, &topo.name, topo.time_step_s, m.limits.max_steps)?;
        (def.prepare)(&mut topo, &log)?;
        // An explicit --mode replaces the mode `prepare` took from the log's hsc_mode.
        if let Some(mode) = mode {
            bench::set_mode(def, &mut topo, mode)?;
        }
        apply_sets(&mut topo, &sets)?;
        out.push(LogSetup {
            log,
            topo,
            held_out,
        });
    }
    Ok((def, out, warnings))
}

/// The logs of a model command as the diagnosis library takes them.
fn log_inputs(setups: &[LogSetup]) -> Vec<plant_diagnosis::LogInput<'_>> {
    setups
        .iter()
        .map(|s| plant_diagnosis::LogInput {
            log: &s.log,
            topo: s.topo.clone(),
            held_out: s.held_out,
        })
        .collect()
}

/// Applies `--set` overrides to `topo`.
fn apply_sets(topo: &mut Topology, sets: &[(String, Value)]) -> Result<()> {
    for (full, value) in sets {
        let path = plant_core::text::clip(full);
        let (id, rest) = full
            .split_once('.')
            .ok_or_else(|| anyhow!("--set {path}: expected ID.PARAM=VALUE"))?;
        if topo.component(id).is_none() {
            let ids: Vec<&str> = topo.components.iter().map(|c| c.id.as_str()).collect();
            bail!(
                "--set {path}: no component \"{}\"; components: {}",
                plant_core::text::clip(id),
                ids.join(", ")
            );
        }
        let p = bench::inline_params(topo, id)?;
        plant_vehicle_assembly::resolve::set_path(p, rest, value.clone()).map_err(|e| {
            anyhow!(
                "--set {path}: {}",
                plant_core::text::clip_marked(&e.to_string())
            )
        })?;
    }
    Ok(())
}

fn bench_options(m: &ModelArgs) -> BenchOptions {
    BenchOptions {
        max_steps: m.limits.max_steps,
        ..Default::default()
    }
}

fn validate_cmd(a: ValidateArgs) -> Result<()> {
    let inputs = model_inputs(&a.model)?;
    if let Some(dir) = &a.report {
        guard_report(dir, a.force, &inputs)?;
    }
    let (def, setups, read_warnings) = model_setup(&a.model, &[])?;
    let mut logs = Vec::new();
    let mut runs = Vec::new();
    let mut text = String::new();
    // Several logs with --report: one page per log in a folder of its own, and a first page
    // over them all.
    let several = setups.len() > 1;
    for (k, setup) in setups.iter().enumerate() {
        let page_dir = a.report.as_ref().map(|d| {
            if several {
                d.join(plant_report::log_page_dir(k))
            } else {
                d.clone()
            }
        });
        let data = a.model.data.data.get(k).cloned().unwrap_or_default();
        let (out, t, run) = validate_one(def, setup, &a, page_dir.as_deref(), &data)?;
        logs.push(out);
        runs.push(run);
        text.push_str(&t);
    }
    let mut index_page = None;
    if let (Some(dir), true) = (&a.report, several) {
        let pages: Vec<plant_report::LogPage> = setups
            .iter()
            .zip(&runs)
            .enumerate()
            .map(|(k, (setup, run))| plant_report::LogPage {
                data: &setup.log.source,
                dir: plant_report::log_page_dir(k),
                run,
            })
            .collect();
        let prov = crate::out::provenance(&a.model.data.data)?;
        let title = format!("{} bench on {} logs", def.name, setups.len());
        let page = plant_report::write_report_index(dir, &title, &pages, Some(&prov))
            .with_context(|| dir.display().to_string())?;
        index_page = Some(page.display().to_string());
    }
    if logs.len() == 1 {
        let out = logs.pop().unwrap_or(Value::Null);
        if a.json {
            return print_json(with_warnings_first(out, &read_warnings), &[]);
        }
        return print(&text);
    }
    // Several logs: each log's figures, and the RMSE of each signal pooled over them.
    let pooled = bench::pooled_rmse(&runs.iter().collect::<Vec<_>>());
    if a.json {
        let mut out = serde_json::json!({
            "schema_version": plant_testbenches::run::SCHEMA_VERSION,
            "bench": def.name,
            "per_log": logs,
            "pooled_rmse": pooled,
            "warnings": [],
        });
        if let Some(p) = &index_page {
            out["report"] = Value::from(p.as_str());
        }
        return print_json(with_warnings_first(out, &read_warnings), &[]);
    }
    text.push_str("pooled over the logs (rmse of each signal):\n");
    for (k, v) in &pooled {
        text.push_str(&format!("  {k:<22} {v:.6}\n"));
    }
    if let Some(p) = &index_page {
        text.push_str(&format!("report: {p}\n"));
    }
    print(&text)
}

/// Validates one log (read from `data`): its JSON, its text and its run; with `report`, its
/// page there.
fn validate_one(
    def: &bench::BenchDef,
    setup: &LogSetup,
    a: &ValidateArgs,
    report: Option<&Path>,
    data: &Path,
) -> Result<(Value, String, bench::BenchRun)> {
    let (topo, log) = (&setup.topo, &setup.log);
    // The bench's simulation reports no progress: one stage for the whole of it.
    let progress = crate::progress::Bar::for_job_with(
        false,
        a.progress,
        false,
        "validate",
        "simulations",
        Duration::ZERO,
    );
    let run = crate::progress::one_stage(progress.as_ref(), "simulating", || {
        bench::simulate(def, topo, log, &bench_options(&a.model))
    })
    .with_context(|| format!("{} bench", def.name))?;
    print_warnings(&run.warnings);
    let regimes = plant_testbenches::regimes::split(log, &run.trace);
    let mut out = run.to_json();
    out["regimes"] = serde_json::to_value(&regimes)?;
    if let Some(dir) = report {
        let title = format!("{} bench on {}", def.name, log.source);
        let prov = crate::out::provenance(&[data.to_path_buf()])?;
        let page = plant_report::write_report(dir, &title, &run, &regimes, None, Some(&prov))
            .with_context(|| dir.display().to_string())?;
        out["report"] = Value::from(page.display().to_string());
    }
    let mut s = run.table();
    s.push_str("by regime (rmse of each signal):\n");
    for r in &regimes {
        let cells: Vec<String> = r
            .signals
            .iter()
            .map(|(s, m)| format!("{s} {:.4}", m.rmse))
            .collect();
        s.push_str(&format!(
            "  {:<14} {:<16} {:>6.1} %  {}\n",
            r.family,
            r.regime,
            r.share_pct,
            cells.join(", ")
        ));
    }
    if let Some(p) = out.get("report") {
        s.push_str(&format!("report: {}\n", p.as_str().unwrap_or_default()));
    }
    Ok((out, s, run))
}

fn check_train_fraction(f: f64) -> Result<()> {
    let (lo, hi) = plant_diagnosis::TRAIN_FRACTION_RANGE;
    if !(f.is_finite() && (lo..=hi).contains(&f)) {
        bail!(
            "--train-fraction {}: must lie in {lo}..{hi} (both parts need rows to fit and to score)",
            num(f)
        );
    }
    Ok(())
}

fn diagnose_cmd(a: DiagnoseArgs) -> Result<()> {
    check_train_fraction(a.train_fraction)?;
    let mut inputs = model_inputs(&a.model)?;
    inputs.extend(a.holdout.iter().map(|h| ("--holdout", h.clone())));
    if let Some(p) = &a.write_extended {
        guard(&inputs, &[("--write-extended", p)])?;
    }
    if let Some(dir) = &a.report {
        guard_report(dir, a.force, &inputs)?;
        if let Some(p) = &a.write_extended {
            guard_report(dir, true, &[("--write-extended", p.clone())])?;
        }
    }
    let (def, setups, read_warnings) = model_setup(&a.model, &a.holdout)?;
    let opts = plant_diagnosis::DiagnoseOptions {
        train_fraction: a.train_fraction,
        only: a.extensions.clone(),
        second_cause: true,
        progress: crate::progress::Bar::for_job_with(
            !a.json,
            a.progress,
            false,
            "diagnose",
            "tasks",
            Duration::ZERO,
        ),
        max_steps: a.model.limits.max_steps,
        bootstrap: a.bootstrap,
        seed: a.seed,
    };
    let logs = log_inputs(&setups);
    let d = plant_diagnosis::diagnose_logs(def, logs, &opts)?;
    print_warnings(&d.warnings);
    if let Some(path) = &a.write_extended {
        let t = d
            .extended
            .as_ref()
            .and_then(|e| e.first())
            .unwrap_or(&setups[0].topo);
        plant_data::write_atomic(path, (serde_json::to_string_pretty(t)? + "\n").as_bytes())
            .with_context(|| path.display().to_string())?;
    }
    let mut out = serde_json::to_value(&d)?;
    if let Some(dir) = &a.report {
        let mut files = a.model.data.data.clone();
        files.extend(a.holdout.iter().cloned());
        let prov = crate::out::provenance(&files)?;
        let page = diagnosis_report(dir, def, &d, &out, &setups, &prov, &bench_options(&a.model))?;
        out["report"] = Value::from(page.display().to_string());
    }
    if a.json {
        return print_json(with_warnings_first(out, &read_warnings), &[]);
    }
    let mut s = d.table();
    if let Some(p) = &a.write_extended {
        s.push_str(&format!("extended topology written to {}\n", p.display()));
    }
    if let Some(p) = out.get("report") {
        s.push_str(&format!("report: {}\n", p.as_str().unwrap_or_default()));
    }
    print(&s)
}

/// Writes the diagnosis page: per log the baseline and the extended runs, the split, and
/// the baseline residual against the regressor the regression finds strongest.
fn diagnosis_report(
    dir: &Path,
    def: &bench::BenchDef,
    d: &plant_diagnosis::Diagnosis,
    json: &Value,
    setups: &[LogSetup],
    prov: &plant_report::Provenance,
    opts: &BenchOptions,
) -> Result<PathBuf> {
    let strongest = d
        .regression
        .iter()
        .filter(|t| t.name != "intercept")
        .max_by(|a, b| a.t.abs().total_cmp(&b.t.abs()));
    let mut runs = Vec::new();
    for (k, s) in setups.iter().enumerate().take(plant_report::MAX_LOGS) {
        let base_topo = d.baseline_topologies.get(k).unwrap_or(&s.topo);
        let base = bench::simulate(def, base_topo, &s.log, opts)?;
        let ext = match d.extended.as_ref().and_then(|e| e.get(k)) {
            Some(t) => Some(bench::simulate(def, t, &s.log, opts)?),
            None => None,
        };
        let regressor = strongest.and_then(|t| {
            plant_diagnosis::regressors(def.name, &s.log)
                .into_iter()
                .find(|r| r.name == t.name)
                .map(|r| (format!("{} [{}]", r.name, r.unit), r.values))
        });
        let split = d.logs.get(k);
        runs.push((base, ext, regressor, split));
    }
    let logs: Vec<plant_report::DiagnosisLog> = runs
        .iter()
        .zip(setups)
        .map(
            |((base, ext, regressor, split), s)| plant_report::DiagnosisLog {
                data: s.log.source.clone(),
                baseline: base,
                extended: ext.as_ref(),
                split_time_s: split.filter(|l| !l.held_out).map(|l| l.split_time_s),
                whole_log_held_out: s.held_out,
                regressor: regressor.clone(),
            },
        )
        .collect();
    let title = format!(
        "{} bench on {}: diagnosis ({})",
        def.name,
        d.data.join(", "),
        d.verdict
    );
    plant_report::write_diagnosis_report(dir, &title, prov, json, &logs)
        .with_context(|| dir.display().to_string())
}

fn calibrate_cmd(a: CalibrateArgs) -> Result<()> {
    check_train_fraction(a.train_fraction)?;
    let mut inputs = model_inputs(&a.model)?;
    inputs.extend(a.holdout.iter().map(|h| ("--holdout", h.clone())));
    guard(&inputs, &[("--out", &a.out)])?;
    let (def, setups, mut read_warnings) = model_setup(&a.model, &a.holdout)?;
    let specs: Vec<plant_diagnosis::CalibrateSpec> = a
        .fit
        .iter()
        .map(|p| Ok(plant_diagnosis::CalibrateSpec::parse(p)?))
        .collect::<Result<_>>()?;
    let logs = log_inputs(&setups);
    // The calibration reports no stages: one stage for the whole fit.
    let progress = crate::progress::Bar::for_job_with(
        false,
        a.progress,
        false,
        "calibrate",
        "fits",
        Duration::ZERO,
    );
    let c = crate::progress::one_stage(progress.as_ref(), "fitting", || {
        plant_diagnosis::calibrate_logs(
            def,
            logs,
            &specs,
            a.train_fraction,
            a.model.limits.max_steps,
        )
    })?;
    print_warnings(&c.warnings);
    let mut ids: Vec<&str> = specs.iter().map(|s| s.id.as_str()).collect();
    ids.sort_unstable();
    ids.dedup();
    let written = if ids.len() == 1 {
        c.topology
            .component(ids[0])
            .map(|s| s.params.clone())
            .ok_or_else(|| anyhow!("calibrate: component {} vanished", ids[0]))?
    } else {
        serde_json::to_value(&c.topology)?
    };
    plant_data::write_atomic(
        &a.out,
        (serde_json::to_string_pretty(&written)? + "\n").as_bytes(),
    )
    .with_context(|| a.out.display().to_string())?;
    if a.json {
        let mut v = serde_json::to_value(&c.result)?;
        v["written"] = Value::from(a.out.display().to_string());
        read_warnings.extend(c.warnings.iter().cloned());
        return print_json(v, &read_warnings);
    }
    let mut s = String::new();
    for (k, v) in &c.result.params {
        let iv = match c.result.interval.get(k) {
            Some([lo, hi]) => format!("  (95 %: {lo:.6} .. {hi:.6})"),
            None => "  (not determined by the logs)".into(),
        };
        s.push_str(&format!("{k} = {v:.6}{iv}\n"));
    }
    let g = c.result.gain_percent;
    s.push_str(&format!(
        "held-out RMSE of {}: {:.1} % {}\n",
        def.primary(),
        g.abs(),
        if g >= 0.0 { "lower" } else { "higher" }
    ));
    if c.result.per_log.len() > 1 {
        for l in &c.result.per_log {
            s.push_str(&format!(
                "  {}{}: {:.1} %\n",
                l.data,
                if l.held_out { " (held out)" } else { "" },
                l.gain_percent
            ));
        }
    }
    s.push_str(&format!("written to {}\n", a.out.display()));
    print(&s)
}
