//! `p2sim run`: the closed-loop vehicle driven by a cycle, and its consumption figures.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use plant_core::codes::{BmsState, HscMode};
use plant_core::text::num;
use plant_cycles::{speed_band, Cycle};
use plant_vehicle_assembly::resolve::resolve_params;
use plant_vehicle_assembly::{step_count, Assembly, AssemblyError, BuildOptions, Topology};
use serde::Serialize;
use serde_json::Value;

use crate::bench::{inline_params, BenchError};
use crate::resolver::Resolver;
use crate::source::LogSource;

/// Parses `--mode`: one of [`HscMode::CLI_NAMES`] (`engine_only` also reads). `cd` is the
/// reference strategy, which forces nothing.
pub fn parse_mode(s: &str) -> Result<HscMode, BenchError> {
    s.parse::<HscMode>()
        .ok()
        .filter(|m| HscMode::FORCEABLE.contains(m))
        .ok_or_else(|| BenchError::UnknownMode {
            name: plant_core::text::clip(s),
            known: HscMode::CLI_NAMES.join(", "),
        })
}

/// The `forced_mode` parameter of the HSC for a run in `mode` (`None` for CD, the reference
/// strategy: nothing forced).
pub fn forced_mode(mode: HscMode) -> Option<&'static str> {
    (mode != HscMode::Cd && HscMode::FORCEABLE.contains(&mode)).then(|| mode.as_str())
}

/// Loads a vehicle topology: a shipped name (`wsu_p2`) or a JSON file.
pub fn load_vehicle(name_or_file: &str) -> Result<Topology, BenchError> {
    let builtin = format!("topologies/{name_or_file}.json");
    if let Some(text) = crate::builtin::file(&builtin) {
        let mut topo = Topology::from_json_in(
            text,
            &format!("builtin:{builtin}"),
            &crate::resolver::Resolver,
        )
        .map_err(|message| AssemblyError::Topology {
            file: builtin.clone(),
            message,
        })?;
        for c in &mut topo.components {
            absolutize(&mut c.params, "builtin:topologies", true);
        }
        return Ok(topo);
    }
    let path = std::path::Path::new(name_or_file);
    if !path.exists() {
        return Err(BenchError::UnknownVehicle {
            name: plant_core::text::clip(name_or_file),
            known: crate::builtin::VEHICLES.join(", "),
        });
    }
    load_topology_file(path)
}

/// Reads a topology file. Its parameter references are made absolute from the file's folder
/// (as the topology format says: relative to the topology), so the topology runs the same
/// from any working folder; its step is checked, naming the file.
pub fn load_topology_file(path: &std::path::Path) -> Result<Topology, BenchError> {
    let origin = path.display().to_string();
    let text = plant_data::files::read_json_text(path).map_err(|e| BenchError::Io {
        path: origin.clone(),
        message: e.to_string(),
    })?;
    let mut topo =
        Topology::from_json_in(&text, &origin, &crate::resolver::Resolver).map_err(|message| {
            AssemblyError::Topology {
                file: origin.clone(),
                message,
            }
        })?;
    plant_vehicle_assembly::limits::check_time_step(&origin, topo.time_step_s)?;
    let dir = path
        .parent()
        .map(|d| d.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = if dir.is_empty() { ".".to_string() } else { dir };
    for c in &mut topo.components {
        absolutize(&mut c.params, &dir, true);
    }
    Ok(topo)
}

/// Joins the file references of a component's `params` with `base`, by the resolver's rules
/// (`plant_vehicle_assembly::topology`): a string `params` names a file, so does a `$base`,
/// and so does any other member's string that ends in `.json`.
fn absolutize(v: &mut Value, base: &str, top: bool) {
    match v {
        Value::String(s) if top || s.ends_with(".json") => {
            *s = plant_vehicle_assembly::resolve::join(base, s)
        }
        Value::Object(m) => {
            for (k, x) in m.iter_mut() {
                if matches!(x, Value::String(_)) {
                    absolutize(x, base, k == "$base");
                }
            }
        }
        _ => {}
    }
}

/// The id of the first component of `kind`.
pub fn component_of_kind(topo: &Topology, kind: &str) -> Option<String> {
    topo.components
        .iter()
        .find(|c| c.kind == kind)
        .map(|c| c.id.clone())
}

/// The error of a vehicle without a component a job needs.
fn missing(context: &str, topo: &Topology, what: &str) -> BenchError {
    BenchError::MissingComponent {
        context: context.into(),
        owner: "vehicle",
        topology: topo.name.clone(),
        what: what.into(),
        known: String::new(),
    }
}

/// Options of `p2sim run`.
#[derive(Clone)]
pub struct RunOptions {
    /// Forced mode.
    pub mode: HscMode,
    /// Initial SOC, %.
    pub soc_init: Option<f64>,
    /// Cycle repetitions.
    pub repeat: usize,
    /// Write every signal here.
    pub out: Option<PathBuf>,
    /// Record every n-th step into `out`.
    pub decimate: usize,
    /// `--set` overrides.
    pub overrides: Vec<(String, Value)>,
    /// Told how far the run is (the command line draws a bar on a terminal).
    pub progress: Option<Arc<dyn Progress>>,
    /// Largest number of steps ([`plant_vehicle_assembly::MAX_STEPS`] by default).
    pub max_steps: u64,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            mode: HscMode::Cd,
            soc_init: None,
            repeat: 1,
            out: None,
            decimate: 10,
            overrides: Vec::new(),
            progress: None,
            max_steps: plant_vehicle_assembly::MAX_STEPS,
        }
    }
}

/// How far a long job is: the library reports, the caller shows (the command line draws a
/// bar on a terminal, or prints a line per stage). Calls come from the job's threads.
///
/// A job is one run of `start` (or a sequence of [`Progress::stage`]s), `set`s and one
/// `finish`.
pub trait Progress: Send + Sync {
    /// The job (or its next stage without a name) starts with `total` units of work (steps,
    /// simulations).
    fn start(&self, total: u64);
    /// A stage of the job named `name` (`screening`) begins with `total` units; the `set`s
    /// that follow count within it, and the next stage or `finish` ends it. Without a
    /// display of stages this is [`Progress::start`].
    fn stage(&self, name: &str, total: u64) {
        let _ = name;
        self.start(total)
    }
    /// `done` units (of the current stage) are finished.
    fn set(&self, done: u64);
    /// The whole job is over (finished or stopped).
    fn finish(&self);
}

/// How often (in steps) a run reports its progress.
pub const PROGRESS_STEPS: u64 = 8192;

/// Version of the JSON objects the command line prints (`schema_version`); it changes when a
/// field changes meaning or goes away (`docs/JSON_OUTPUT.md`).
pub const SCHEMA_VERSION: u32 = 3;

/// The figures of a run (`--json` emits this object). A figure that cannot be computed is
/// left out (`None`) and `omitted` says why.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// The vehicle topology's name (`wsu_p2`).
    pub vehicle: String,
    /// The drive cycle's name, or the log file a cycle was taken from.
    pub cycle: String,
    /// Time of the cycle's first point, s (the run starts there).
    pub start_time_s: f64,
    /// Distance travelled, km.
    pub distance_km: f64,
    /// Distance of the cycle's speed trace (all repeats), km.
    pub cycle_distance_km: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Fuel used, g.
    pub fuel_g: f64,
    /// Fuel volume per distance, L/100 km.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fuel_l_per_100km: Option<f64>,
    /// Fuel energy (LHV) per distance, Wh/km.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fuel_energy_wh_per_km: Option<f64>,
    /// Battery terminal energy out minus in, per distance, Wh/km.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub electric_energy_wh_per_km: Option<f64>,
    /// Battery terminal energy out minus in, kWh.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub electric_energy_kwh: Option<f64>,
    /// SOC at the start, %.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub soc_start_pct: Option<f64>,
    /// SOC at the end, %.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub soc_end_pct: Option<f64>,
    /// RMS of simulated minus cycle speed, km/h.
    pub speed_rmse_kmh: f64,
    /// Largest |speed error|, km/h.
    pub speed_max_error_kmh: f64,
    /// Largest |speed error| where the driver was not at full pedal (the vehicle had the
    /// power to follow), km/h.
    pub speed_max_error_followable_kmh: f64,
    /// Largest distance of the speed from the cycle's speed band within +-1 s of the same
    /// time (the drive-trace tolerance of the US certification procedure, 40 CFR
    /// 86.115-78: +-2 mph within +-1 s), km/h: a launch that is a few tenths of a second late
    /// or early is not counted as a speed error.
    pub speed_max_error_1s_window_kmh: f64,
    /// Time the speed was more than 3.2 km/h (2 mph) outside the +-1 s band, s.
    pub time_off_trace_s: f64,
    /// Share of the time at full accelerator pedal, %.
    pub full_pedal_time_pct: f64,
    /// Simulation steps over all repeats.
    pub steps: u64,
    /// Algebraic-loop solves that did not converge.
    pub loop_failures: u64,
    /// Loop evaluations per solve (the cost of the pack-current loop).
    pub loop_evaluations_per_solve: f64,
    /// The figures left out, with the reason (`fuel_l_per_100km`: `the vehicle travelled 0 km`).
    pub omitted: BTreeMap<String, String>,
    /// What the user should know about the run: loops that did not converge, a vehicle that
    /// did not follow the trace or did not move (with what was found), a charge-sustaining
    /// figure that includes depletion.
    pub warnings: Vec<String>,
    /// Wall-clock time of the simulation, s (not in `--json` unless `--timing`: the JSON of
    /// two runs is identical).
    #[serde(skip)]
    pub wall_time_s: f64,
}

/// Speed error, km/h, beyond which a point counts as off the trace (2 mph, 40 CFR 86.115-78).
pub const TRACE_TOLERANCE_KMH: f64 = 3.2;

/// Time off the trace, s, beyond which a run warns that the vehicle did not follow it.
pub const OFF_TRACE_WARNING_S: f64 = 2.0;

/// Optional probes of a run, by the LOG_SCHEMA names of the topology's `record` list and the
/// ports of its controllers.
struct Probe {
    speed: usize,
    distance: usize,
    fuel: Option<usize>,
    soc: Option<usize>,
    voltage: Option<usize>,
    current: Option<usize>,
    accel: Option<usize>,
    engine_speed: Option<usize>,
    discharge_limit: Option<usize>,
    bms_state: Option<usize>,
    mode: Option<usize>,
}

fn slot(asm: &Assembly, id: &Option<String>, port: &str) -> Option<usize> {
    id.as_ref()
        .and_then(|id| asm.output_slot(&format!("{id}.{port}")).ok())
}

/// The slot of the output the topology records as log signal `signal`.
fn recorded(asm: &Assembly, topo: &Topology, signal: &str) -> Option<usize> {
    topo.record
        .iter()
        .find(|r| r.signal == signal)
        .and_then(|r| asm.output_slot(&r.from).ok())
}

/// Running extremes of a probe.
#[derive(Debug, Clone, Copy)]
struct Extremes {
    first: f64,
    min: f64,
    max: f64,
    last: f64,
}

impl Extremes {
    fn new() -> Self {
        Extremes {
            first: f64::NAN,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            last: f64::NAN,
        }
    }
    fn add(&mut self, v: f64) {
        if self.first.is_nan() {
            self.first = v;
        }
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        self.last = v;
    }
}

/// Runs `topo` over `cycle`. The run starts at the cycle's first time (a cycle cut from a
/// longer trace keeps its time stamps).
pub fn run_vehicle(
    topo: &Topology,
    cycle: &Cycle,
    opts: &RunOptions,
) -> Result<RunSummary, BenchError> {
    let mut topo = topo.clone();
    if let Some(forced) = forced_mode(opts.mode) {
        let hsc = component_of_kind(&topo, plant_soft_ecus::hsc::Hsc::KIND)
            .ok_or_else(|| missing("--mode: ", &topo, "supervisory controller"))?;
        if let Some(o) = inline_params(&mut topo, &hsc)?.as_object_mut() {
            o.insert("forced_mode".into(), Value::from(forced));
        }
    }
    let ess_id = component_of_kind(&topo, plant_ess::Pack::KIND);
    if let Some(soc) = opts.soc_init {
        if !(0.0..=100.0).contains(&soc) {
            return Err(BenchError::BadOption {
                option: "--soc-init".into(),
                value: num(soc),
                message: "must lie in 0..100 %".into(),
            });
        }
        let id = ess_id
            .clone()
            .ok_or_else(|| missing("--soc-init: ", &topo, "battery"))?;
        if let Some(o) = inline_params(&mut topo, &id)?.as_object_mut() {
            o.insert("initial_soc_pct".into(), Value::from(soc));
        }
    }
    let engine_id = component_of_kind(&topo, plant_engine::MeanValueEngine::KIND);
    let (density, lhv) = match &engine_id {
        Some(id) => {
            let spec = topo
                .component(id)
                .ok_or_else(|| missing("", &topo, "engine"))?;
            let (p, _) = resolve_params(&Resolver, id, "", &spec.params)?;
            // Parameters the assembly refuses are reported by the build below.
            match plant_core::params::from_value::<plant_engine::EngineParams>(&p) {
                Ok(e) => (
                    Some(e.fuel.density_kg_per_m3),
                    Some(e.fuel.lower_heating_value_J_per_kg),
                ),
                Err(_) => (None, None),
            }
        }
        None => (None, None),
    };
    let hsc_id = component_of_kind(&topo, plant_soft_ecus::hsc::Hsc::KIND);
    let cs_target = match &hsc_id {
        Some(id) => {
            let spec = topo
                .component(id)
                .ok_or_else(|| missing("", &topo, "supervisory controller"))?;
            let (p, _) = resolve_params(&Resolver, id, "", &spec.params)?;
            plant_core::params::from_value::<plant_soft_ecus::hsc::HscParams>(&p)
                .ok()
                .map(|h| h.hsc.cs.soc_target_pct)
        }
        None => None,
    };
    // Repeats read the cycle periodically instead of copying it: memory stays flat.
    let repeats = opts.repeat.max(1);
    let period = cycle.period();
    let log = cycle.to_log()?;
    let source = LogSource::new(&log);
    let build = BuildOptions {
        base: String::new(),
        overrides: opts.overrides.clone(),
    };
    let mut asm = Assembly::build(&topo, &Resolver, &source, &build)?;
    let dt = asm.dt();
    let t0 = cycle.time.first().copied().unwrap_or(0.0);
    asm.set_start_time(t0);
    let duration = if repeats > 1 {
        cycle.duration() + (repeats - 1) as f64 * period
    } else {
        cycle.duration()
    };
    if repeats > 1 {
        asm.set_input_period(period);
    }
    let n_steps = step_count(duration, dt, opts.max_steps, || {
        let mut c = format!(
            "the cycle {}: {} points over {} s",
            cycle.name,
            cycle.len(),
            num(cycle.duration())
        );
        if repeats > 1 {
            c.push_str(&format!(", driven {repeats} times (--repeat)"));
        }
        if let Some((gap, i)) = (1..cycle.len())
            .map(|i| (cycle.time[i] - cycle.time[i - 1], i))
            .max_by(|a, b| a.0.total_cmp(&b.0))
        {
            if gap > 0.1 * cycle.duration() {
                c.push_str(&format!(
                    ", {} s of it between points {} and {}",
                    num(gap),
                    i,
                    i + 1
                ));
            }
        }
        c
    })?;

    let chassis = component_of_kind(&topo, plant_drivetrain::Chassis::KIND);
    let bus = component_of_kind(&topo, plant_ess::HvBus::KIND);
    let driver = component_of_kind(&topo, plant_driver::Driver::KIND);
    let bms = component_of_kind(&topo, plant_soft_ecus::bms::Bms::KIND);
    let probe = Probe {
        speed: slot(&asm, &chassis, "vehicle_speed")
            .ok_or_else(|| missing("", &topo, "chassis"))?,
        distance: slot(&asm, &chassis, "distance").ok_or_else(|| missing("", &topo, "chassis"))?,
        fuel: slot(&asm, &engine_id, "fuel_used"),
        soc: slot(&asm, &ess_id, "soc"),
        voltage: slot(&asm, &ess_id, "voltage"),
        current: slot(&asm, &bus, "pack_current"),
        accel: slot(&asm, &driver, "accel_pedal"),
        engine_speed: recorded(&asm, &topo, "engine_speed"),
        discharge_limit: slot(&asm, &bms, "discharge_limit"),
        bms_state: slot(&asm, &bms, "state"),
        mode: slot(&asm, &hsc_id, "mode"),
    };

    let mut recorder = match &opts.out {
        Some(path) => Some(crate::bench::recorder(&asm, path, opts.decimate)?),
        None => None,
    };

    let mut ref_speed = plant_data::Sampler::new(cycle.time.clone(), cycle.speed.clone());
    let (mut se2, mut se_max, mut se_max_follow, mut full_pedal) = (0.0f64, 0.0f64, 0.0f64, 0u64);
    let mut se_max_window = 0.0f64;
    let mut off_trace = 0u64;
    let tol = TRACE_TOLERANCE_KMH / 3.6;
    let mut e_batt = 0.0f64;
    let (mut x_engine, mut x_limit, mut x_state, mut x_mode) = (
        Extremes::new(),
        Extremes::new(),
        Extremes::new(),
        Extremes::new(),
    );
    let mut soc_start = None;
    let start = Instant::now();
    let progress = opts.progress.as_deref();
    if let Some(p) = progress {
        p.start(n_steps);
    }
    let run = asm.run_observed(n_steps, recorder.as_mut(), |step| {
        let (asm, k) = (step.asm, step.index);
        if step.checked {
            // The controllers' extremes, for the message of a vehicle that did not move
            // (sampled: they describe the run, they are not figures of it).
            for (x, p) in [
                (&mut x_engine, probe.engine_speed),
                (&mut x_limit, probe.discharge_limit),
                (&mut x_state, probe.bms_state),
                (&mut x_mode, probe.mode),
            ] {
                if let Some(s) = p {
                    x.add(asm.value(s));
                }
            }
        }
        let t = asm.time();
        let v = asm.value(probe.speed);
        let tr = if repeats > 1 {
            t0 + (t - t0).rem_euclid(period)
        } else {
            t
        };
        let e = v - ref_speed.linear(tr);
        let ea = e.abs();
        se2 += e * e;
        se_max = se_max.max(ea);
        if ea > se_max_window || ea > tol {
            // Only a point that could raise the maximum or be off the trace needs the band.
            let (lo, hi) = speed_band(&cycle.time, &cycle.speed, tr, 1.0);
            let d = if v < lo {
                lo - v
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            se_max_window = se_max_window.max(d);
            if d > tol {
                off_trace += 1;
            }
        }
        let pedal = probe.accel.map(|s| asm.value(s)).unwrap_or(0.0);
        if pedal >= 99.5 {
            full_pedal += 1;
        } else {
            se_max_follow = se_max_follow.max(ea);
        }
        if let (Some(vs), Some(is)) = (probe.voltage, probe.current) {
            e_batt += asm.value(vs) * asm.value(is) * dt;
        }
        if k == 0 {
            soc_start = probe.soc.map(|s| asm.value(s));
        }
        if k % PROGRESS_STEPS == 0 {
            if let Some(p) = progress {
                p.set(k);
            }
        }
    });
    if let Some(p) = progress {
        p.finish();
    }
    if let Err(bad) = run {
        return Err(BenchError::NonFinite {
            data: cycle.name.clone(),
            time: num(bad.time),
            row: log.line_number(
                log.time
                    .partition_point(|&x| x <= bad.time)
                    .saturating_sub(1),
            ),
            port: bad.port,
            value: num(bad.value),
        });
    }
    if let (Some(r), Some(path)) = (recorder, opts.out.as_deref()) {
        crate::bench::finish_recording(r, path)?;
    }
    let wall = start.elapsed().as_secs_f64();
    // Final states after the last step: evaluate once more to read them.
    asm.evaluate();
    let km = asm.value(probe.distance) / 1000.0;
    let fuel_g = probe.fuel.map(|s| asm.value(s) * 1000.0).unwrap_or(0.0);
    let cycle_km = cycle.distance_km() * repeats as f64
        + if repeats > 1 {
            // The step from the last point back to the first of the next repeat.
            0.5 * (cycle.speed[0] + cycle.speed[cycle.len() - 1])
                * (period - cycle.duration())
                * (repeats - 1) as f64
                / 1000.0
        } else {
            0.0
        };
    let mut omitted = BTreeMap::new();
    let mut warnings = Vec::new();
    let moved = km > 1e-6;
    let per_km = |x: f64| if moved { Some(x / km) } else { None };
    let no_distance = format!("the vehicle travelled {} km", num(km));
    let soc_end = probe.soc.map(|s| asm.value(s));
    let fuel_l = density.and_then(|d| per_km(fuel_g / d * 100.0));
    let fuel_wh = lhv.and_then(|l| per_km(fuel_g / 1000.0 * l / 3600.0));
    let elec_kwh = probe.current.and(probe.voltage).map(|_| e_batt / 3.6e6);
    let elec_wh = elec_kwh.and_then(|e| per_km(e * 1000.0));
    for (name, value, why_absent) in [
        (
            "fuel_l_per_100km",
            fuel_l,
            if engine_id.is_none() {
                "the vehicle has no engine"
            } else if density.is_none() {
                "the engine parameters give no fuel density"
            } else {
                ""
            },
        ),
        (
            "fuel_energy_wh_per_km",
            fuel_wh,
            if engine_id.is_none() {
                "the vehicle has no engine"
            } else if lhv.is_none() {
                "the engine parameters give no heating value"
            } else {
                ""
            },
        ),
        (
            "electric_energy_wh_per_km",
            elec_wh,
            if elec_kwh.is_none() {
                "the vehicle has no battery"
            } else {
                ""
            },
        ),
    ] {
        if value.is_none() {
            let why = if why_absent.is_empty() {
                no_distance.clone()
            } else {
                why_absent.to_string()
            };
            omitted.insert(name.to_string(), why);
        }
    }
    if soc_end.is_none() {
        omitted.insert("soc_start_pct".into(), "the vehicle has no battery".into());
        omitted.insert("soc_end_pct".into(), "the vehicle has no battery".into());
    }
    if elec_kwh.is_none() {
        omitted.insert(
            "electric_energy_kwh".into(),
            "the vehicle has no battery".into(),
        );
    }
    let loop_failures = asm.loop_stats().failures;
    if loop_failures > 0 {
        warnings.push(format!(
            "{loop_failures} algebraic-loop solves did not converge (the best iterate was kept)"
        ));
    }
    let off_trace_s = off_trace as f64 * dt;
    if !moved && cycle_km > 0.01 {
        let mut found = Vec::new();
        if let (Some(a), Some(b)) = (soc_start, soc_end) {
            found.push(format!("SOC {:.1} -> {:.1} %", a, b));
        }
        if x_engine.max.is_finite() {
            found.push(format!(
                "engine speed at most {:.0} rpm",
                x_engine.max * plant_core::units::RPM_PER_RAD_S
            ));
        }
        if x_limit.first.is_finite() {
            found.push(format!(
                "BMS discharge limit {:.0} A at the start ({:.0}..{:.0} A over the run)",
                x_limit.first, x_limit.min, x_limit.max
            ));
        }
        if x_state.last.is_finite() {
            found.push(format!(
                "BMS state {} at the end ({})",
                x_state.last,
                bms_state_name(x_state.last)
            ));
        }
        if x_mode.last.is_finite() {
            found.push(format!("HSC mode {} at the end", x_mode.last));
        }
        found.push(format!(
            "full accelerator pedal {:.0} % of the time",
            100.0 * full_pedal as f64 / n_steps.max(1) as f64
        ));
        warnings.push(format!(
            "the vehicle did not move ({} of the cycle's {:.2} km): {}",
            if km == 0.0 {
                "0 km".to_string()
            } else {
                format!("{} km", num(km))
            },
            cycle_km,
            found.join("; ")
        ));
    } else if off_trace_s > OFF_TRACE_WARNING_S {
        warnings.push(format!(
            "the vehicle did not follow the trace: {:.1} s more than {} km/h outside the +-1 s band (largest {:.1} km/h; full accelerator pedal {:.1} % of the time)",
            off_trace_s,
            TRACE_TOLERANCE_KMH,
            se_max_window * 3.6,
            100.0 * full_pedal as f64 / n_steps.max(1) as f64
        ));
    }
    if opts.mode == HscMode::Cs {
        if let (Some(a), Some(b), Some(target)) = (soc_start, soc_end, cs_target) {
            if a - b > 1.0 && a > target + 2.0 {
                warnings.push(format!(
                    "--mode cs from {a:.1} % SOC, above the CS target of {target:.1} %: the pack depleted to {b:.1} %, so the fuel figure includes that depletion; start at the target (--soc-init {target}) for a charge-sustaining figure"
                ));
            }
        }
    }
    Ok(RunSummary {
        vehicle: topo.name.clone(),
        cycle: if repeats > 1 {
            format!("{}x{repeats}", cycle.name)
        } else {
            cycle.name.clone()
        },
        start_time_s: t0,
        distance_km: km,
        cycle_distance_km: cycle_km,
        duration_s: n_steps as f64 * dt,
        fuel_g,
        fuel_l_per_100km: fuel_l,
        fuel_energy_wh_per_km: fuel_wh,
        electric_energy_wh_per_km: elec_wh,
        electric_energy_kwh: elec_kwh,
        soc_start_pct: soc_start.filter(|_| soc_end.is_some()),
        soc_end_pct: soc_end,
        speed_rmse_kmh: (se2 / n_steps.max(1) as f64).sqrt() * 3.6,
        speed_max_error_kmh: se_max * 3.6,
        speed_max_error_followable_kmh: se_max_follow * 3.6,
        speed_max_error_1s_window_kmh: se_max_window * 3.6,
        time_off_trace_s: off_trace_s,
        full_pedal_time_pct: 100.0 * full_pedal as f64 / n_steps.max(1) as f64,
        steps: n_steps,
        loop_failures,
        loop_evaluations_per_solve: {
            let l = asm.loop_stats();
            l.evaluations as f64 / l.solves.max(1) as f64
        },
        omitted,
        warnings,
        wall_time_s: wall,
    })
}

/// The BMS state's name for a bus value (`unknown` for none of the codes).
fn bms_state_name(v: f64) -> &'static str {
    BmsState::from_code(v).map_or("unknown", BmsState::as_str)
}

impl RunSummary {
    /// Human-readable lines (a figure left out shows its reason; warnings are printed apart).
    pub fn table(&self) -> String {
        let why = |name: &str| {
            self.omitted
                .get(name)
                .map(String::as_str)
                .unwrap_or("not computed")
                .to_string()
        };
        let fuel = match (self.fuel_l_per_100km, self.fuel_energy_wh_per_km) {
            (Some(l), Some(w)) => format!("({l:.2} L/100 km, {w:.1} Wh/km)"),
            (Some(l), None) => format!("({l:.2} L/100 km)"),
            _ => format!("(per distance: -, {})", why("fuel_l_per_100km")),
        };
        let elec = match self.electric_energy_wh_per_km {
            Some(e) => format!("{e:>10.1} Wh/km"),
            None => format!("         - ({})", why("electric_energy_wh_per_km")),
        };
        let soc = match (self.soc_start_pct, self.soc_end_pct) {
            (Some(a), Some(b)) => format!("{a:>10.2} -> {b:.2} %"),
            _ => "         - (no battery)".to_string(),
        };
        let start = if self.start_time_s != 0.0 {
            format!("  start time          {:>10.1} s\n", self.start_time_s)
        } else {
            String::new()
        };
        format!(
            "{} on {}\n{start}  distance            {:>10.3} km (cycle {:.3} km)\n  duration            {:>10.1} s\n  fuel                {:>10.1} g  {fuel}\n  electric energy     {elec}\n  SOC                 {soc}\n  speed error         {:>10.3} km/h RMS, max {:.2} km/h ({:.2} km/h where not at full pedal; full pedal {:.1} % of the time; {:.2} km/h outside the +-1 s band, {:.1} s more than {} km/h outside it)\n  steps               {:>10}  ({:.0} steps/s)\n",
            self.vehicle,
            self.cycle,
            self.distance_km,
            self.cycle_distance_km,
            self.duration_s,
            self.fuel_g,
            self.speed_rmse_kmh,
            self.speed_max_error_kmh,
            self.speed_max_error_followable_kmh,
            self.full_pedal_time_pct,
            self.speed_max_error_1s_window_kmh,
            self.time_off_trace_s,
            TRACE_TOLERANCE_KMH,
            self.steps,
            self.steps as f64 / self.wall_time_s.max(1e-9),
        )
    }
}
