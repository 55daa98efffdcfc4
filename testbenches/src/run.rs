//! `p2sim run`: the closed-loop vehicle driven by a cycle, and its consumption figures.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use plant_cycles::{speed_band, Cycle};
use plant_vehicle_assembly::resolve::resolve_params;
use plant_vehicle_assembly::{Assembly, AssemblyError, BuildOptions, Topology};
use serde::Serialize;
use serde_json::Value;

use crate::bench::{inline_params, BenchError, Recorder};
use crate::resolver::Resolver;
use crate::source::LogSource;

/// Supervisory mode forced on a run (`--mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Charge depleting, then charge sustaining (the reference strategy; nothing forced).
    Cd,
    /// Charge sustaining from the start.
    Cs,
    /// Engine only: no assist, regeneration or charging.
    EngineOnly,
    /// Electric only.
    Ev,
}

impl Mode {
    /// Parses `cd`, `cs`, `engine-only`, `ev`.
    pub fn parse(s: &str) -> Result<Mode, String> {
        match s {
            "cd" => Ok(Mode::Cd),
            "cs" => Ok(Mode::Cs),
            "engine-only" | "engine_only" => Ok(Mode::EngineOnly),
            "ev" => Ok(Mode::Ev),
            _ => Err(format!(
                "unknown mode \"{s}\"; modes: cd, cs, engine-only, ev"
            )),
        }
    }

    fn forced(self) -> Option<&'static str> {
        match self {
            Mode::Cd => None,
            Mode::Cs => Some("cs"),
            Mode::EngineOnly => Some("engine_only"),
            Mode::Ev => Some("ev"),
        }
    }
}

/// Loads a vehicle topology: a shipped name (`wsu_p2`) or a JSON file.
pub fn load_vehicle(name_or_file: &str) -> Result<Topology, BenchError> {
    let builtin = format!("topologies/{name_or_file}.json");
    let (text, origin, base) = match crate::builtin::file(&builtin) {
        Some(t) => (
            t.to_string(),
            builtin.clone(),
            "builtin:topologies".to_string(),
        ),
        None => {
            let path = std::path::Path::new(name_or_file);
            if !path.exists() {
                return Err(BenchError::Other(format!(
                    "unknown vehicle \"{name_or_file}\": not a shipped vehicle ({}) nor a file",
                    crate::builtin::VEHICLES.join(", ")
                )));
            }
            let text = std::fs::read_to_string(path).map_err(|e| BenchError::Io {
                path: name_or_file.into(),
                message: e.to_string(),
            })?;
            let dir = path
                .parent()
                .map(|d| d.to_string_lossy().into_owned())
                .unwrap_or_default();
            let dir = if dir.is_empty() { ".".to_string() } else { dir };
            (text, name_or_file.to_string(), dir)
        }
    };
    let mut topo = Topology::from_json(&text).map_err(|message| AssemblyError::Topology {
        file: origin,
        message,
    })?;
    // Make relative parameter references absolute, so the topology can be edited and run
    // from anywhere.
    for c in &mut topo.components {
        absolutize(&mut c.params, &base);
    }
    Ok(topo)
}

fn absolutize(v: &mut Value, base: &str) {
    match v {
        Value::String(s) if s.ends_with(".json") => {
            *s = plant_vehicle_assembly::resolve::join(base, s)
        }
        Value::Object(m) => {
            for (k, x) in m.iter_mut() {
                if k == "$base" || matches!(x, Value::String(_)) {
                    absolutize(x, base);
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

/// Options of `p2sim run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Forced mode.
    pub mode: Mode,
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
    /// Show a progress bar (runs longer than a second, when stdout and stderr are terminals).
    pub progress: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            mode: Mode::Cd,
            soc_init: None,
            repeat: 1,
            out: None,
            decimate: 10,
            overrides: Vec::new(),
            progress: false,
        }
    }
}

/// The figures of a run (`--json` emits this object).
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Vehicle.
    pub vehicle: String,
    /// Cycle.
    pub cycle: String,
    /// Distance travelled, km.
    pub distance_km: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Fuel used, g.
    pub fuel_g: f64,
    /// Fuel volume per distance, L/100 km.
    pub fuel_l_per_100km: f64,
    /// Fuel energy (LHV) per distance, Wh/km.
    pub fuel_energy_wh_per_km: f64,
    /// Battery terminal energy out minus in, per distance, Wh/km.
    pub electric_energy_wh_per_km: f64,
    /// SOC at the start, %.
    pub soc_start_pct: f64,
    /// SOC at the end, %.
    pub soc_end_pct: f64,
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
    /// Share of the time at full accelerator pedal, %.
    pub full_pedal_time_pct: f64,
    /// Simulation steps over all repeats.
    pub steps: u64,
    /// Algebraic-loop solves that did not converge.
    pub loop_failures: u64,
    /// Loop evaluations per solve (the cost of the pack-current loop).
    pub loop_evaluations_per_solve: f64,
    /// Wall-clock time of the simulation, s.
    pub wall_time_s: f64,
}

struct Probe {
    speed: usize,
    distance: usize,
    fuel: Option<usize>,
    soc: Option<usize>,
    voltage: Option<usize>,
    current: Option<usize>,
    accel: Option<usize>,
}

fn slot(asm: &Assembly, id: &Option<String>, port: &str) -> Option<usize> {
    id.as_ref()
        .and_then(|id| asm.output_slot(&format!("{id}.{port}")).ok())
}

/// Runs `topo` over `cycle`.
pub fn run_vehicle(
    topo: &Topology,
    cycle: &Cycle,
    opts: &RunOptions,
) -> Result<RunSummary, BenchError> {
    let mut topo = topo.clone();
    if let Some(forced) = opts.mode.forced() {
        let hsc = component_of_kind(&topo, "soft_ecus.hsc").ok_or_else(|| {
            BenchError::Other(format!(
                "--mode: vehicle {} has no supervisory controller",
                topo.name
            ))
        })?;
        if let Some(o) = inline_params(&mut topo, &hsc)?.as_object_mut() {
            o.insert("forced_mode".into(), Value::from(forced));
        }
    }
    let ess_id = component_of_kind(&topo, "ess.thevenin");
    if let Some(soc) = opts.soc_init {
        if !(0.0..=100.0).contains(&soc) {
            return Err(BenchError::Other(format!(
                "--soc-init {soc}: must lie in 0..100 %"
            )));
        }
        let id = ess_id
            .clone()
            .ok_or_else(|| BenchError::Other("--soc-init: the vehicle has no battery".into()))?;
        if let Some(o) = inline_params(&mut topo, &id)?.as_object_mut() {
            o.insert("initial_soc_pct".into(), Value::from(soc));
        }
    }
    let engine_id = component_of_kind(&topo, "engine.mean_value");
    let (density, lhv) = match &engine_id {
        Some(id) => {
            let spec = topo
                .component(id)
                .ok_or_else(|| BenchError::Other("engine vanished".into()))?;
            let (p, _) = resolve_params(&Resolver, id, "", &spec.params)?;
            let d = p
                .pointer("/fuel/density_kg_per_m3")
                .and_then(Value::as_f64)
                .unwrap_or(f64::NAN);
            let l = p
                .pointer("/fuel/lower_heating_value_J_per_kg")
                .and_then(Value::as_f64)
                .unwrap_or(f64::NAN);
            (d, l)
        }
        None => (f64::NAN, f64::NAN),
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
    let duration = if repeats > 1 {
        cycle.duration() + (repeats - 1) as f64 * period
    } else {
        cycle.duration()
    };
    if repeats > 1 {
        asm.set_input_period(period);
    }
    let n_steps = (duration / dt + 1e-9).floor() as u64 + 1;

    let chassis = component_of_kind(&topo, "drivetrain.chassis");
    let bus = component_of_kind(&topo, "ess.hv_bus");
    let driver = component_of_kind(&topo, "driver.pi");
    let probe = Probe {
        speed: slot(&asm, &chassis, "vehicle_speed")
            .ok_or_else(|| BenchError::Other("the vehicle has no chassis".into()))?,
        distance: slot(&asm, &chassis, "distance")
            .ok_or_else(|| BenchError::Other("the vehicle has no chassis".into()))?,
        fuel: slot(&asm, &engine_id, "fuel_used"),
        soc: slot(&asm, &ess_id, "soc"),
        voltage: slot(&asm, &ess_id, "voltage"),
        current: slot(&asm, &bus, "pack_current"),
        accel: slot(&asm, &driver, "accel_pedal"),
    };

    let mut recorder = match &opts.out {
        Some(path) => Some(Recorder::create(&asm, path, opts.decimate)?),
        None => None,
    };

    let mut ref_speed = plant_data::Sampler::new(cycle.time.clone(), cycle.speed.clone());
    let (mut se2, mut se_max, mut se_max_follow, mut full_pedal) = (0.0f64, 0.0f64, 0.0f64, 0u64);
    let mut se_max_window = 0.0f64;
    let mut e_batt = 0.0f64;
    let mut soc_start = f64::NAN;
    let start = Instant::now();
    // On a terminal only: no bar when the output is piped or redirected (nor on a piped
    // stderr, where the bar is drawn).
    let show = opts.progress && std::io::stdout().is_terminal() && std::io::stderr().is_terminal();
    let bar = indicatif::ProgressBar::hidden();
    bar.set_length(n_steps);
    let mut shown = false;
    for k in 0..n_steps {
        asm.evaluate();
        let t = asm.time();
        let v = asm.value(probe.speed);
        let tr = if repeats > 1 { t.rem_euclid(period) } else { t };
        let e = (v - ref_speed.linear(tr)) * 3.6;
        se2 += e * e;
        se_max = se_max.max(e.abs());
        if e.abs() > se_max_window {
            // Only a point that could raise the maximum needs the band.
            let (lo, hi) = speed_band(&cycle.time, &cycle.speed, tr, 1.0);
            let d = if v < lo {
                lo - v
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            se_max_window = se_max_window.max(d * 3.6);
        }
        let pedal = probe.accel.map(|s| asm.value(s)).unwrap_or(0.0);
        if pedal >= 99.5 {
            full_pedal += 1;
        } else {
            se_max_follow = se_max_follow.max(e.abs());
        }
        if let (Some(vs), Some(is)) = (probe.voltage, probe.current) {
            e_batt += asm.value(vs) * asm.value(is) * dt;
        }
        if k == 0 {
            soc_start = probe.soc.map(|s| asm.value(s)).unwrap_or(f64::NAN);
        }
        if let Some(r) = recorder.as_mut() {
            r.observe(&asm);
        }
        asm.commit();
        if show && k % 8192 == 0 {
            if !shown && start.elapsed().as_secs_f64() > 1.0 {
                bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                shown = true;
            }
            bar.set_position(k);
        }
    }
    bar.finish_and_clear();
    if let Some(r) = recorder {
        r.finish()?;
    }
    let wall = start.elapsed().as_secs_f64();
    // Final states after the last step: evaluate once more to read them.
    asm.evaluate();
    let km = asm.value(probe.distance) / 1000.0;
    let fuel_g = probe.fuel.map(|s| asm.value(s) * 1000.0).unwrap_or(0.0);
    let per_km = |x: f64| if km > 1e-9 { x / km } else { f64::NAN };
    Ok(RunSummary {
        vehicle: topo.name.clone(),
        cycle: if repeats > 1 {
            format!("{}x{repeats}", cycle.name)
        } else {
            cycle.name.clone()
        },
        distance_km: km,
        duration_s: n_steps as f64 * dt,
        fuel_g,
        fuel_l_per_100km: if density.is_finite() {
            per_km(fuel_g / density * 100.0)
        } else {
            f64::NAN
        },
        fuel_energy_wh_per_km: if lhv.is_finite() {
            per_km(fuel_g / 1000.0 * lhv / 3600.0)
        } else {
            f64::NAN
        },
        electric_energy_wh_per_km: per_km(e_batt / 3600.0),
        soc_start_pct: soc_start,
        soc_end_pct: probe.soc.map(|s| asm.value(s)).unwrap_or(f64::NAN),
        speed_rmse_kmh: (se2 / n_steps.max(1) as f64).sqrt(),
        speed_max_error_kmh: se_max,
        speed_max_error_followable_kmh: se_max_follow,
        speed_max_error_1s_window_kmh: se_max_window,
        full_pedal_time_pct: 100.0 * full_pedal as f64 / n_steps.max(1) as f64,
        steps: n_steps,
        loop_failures: asm.loop_stats().failures,
        loop_evaluations_per_solve: {
            let l = asm.loop_stats();
            l.evaluations as f64 / l.solves.max(1) as f64
        },
        wall_time_s: wall,
    })
}

impl RunSummary {
    /// Human-readable lines.
    pub fn table(&self) -> String {
        format!(
            "{} on {}\n  distance            {:>10.3} km\n  duration            {:>10.1} s\n  fuel                {:>10.1} g  ({:.2} L/100 km, {:.1} Wh/km)\n  electric energy     {:>10.1} Wh/km\n  SOC                 {:>10.2} -> {:.2} %\n  speed error         {:>10.3} km/h RMS, max {:.2} km/h ({:.2} km/h where not at full pedal; full pedal {:.1} % of the time; {:.2} km/h outside the +-1 s band)\n  steps               {:>10}  ({:.0} steps/s)\n",
            self.vehicle,
            self.cycle,
            self.distance_km,
            self.duration_s,
            self.fuel_g,
            self.fuel_l_per_100km,
            self.fuel_energy_wh_per_km,
            self.electric_energy_wh_per_km,
            self.soc_start_pct,
            self.soc_end_pct,
            self.speed_rmse_kmh,
            self.speed_max_error_kmh,
            self.speed_max_error_followable_kmh,
            self.full_pedal_time_pct,
            self.speed_max_error_1s_window_kmh,
            self.steps,
            self.steps as f64 / self.wall_time_s.max(1e-9),
        )
    }
}
