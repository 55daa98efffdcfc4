//! # plant-synth
//!
//! For: test support, not shipped (a dev-dependency of the tests that need generated logs).
//! Depends on: the bench and diagnosis libraries.
//!
//! Synthetic measured logs: the reference model with hidden extensions, measurement noise and
//! quantisation, for testing `plant_diagnosis` on data whose cause is known.
//!
//! 1. An excitation: the bench's input signals at the logging rate ([`excitation`]: pulse and
//!    drive-like pack current with rests for `ess`; torque-command steps and ramps over a speed
//!    profile at a bus voltage near 360 V for `emachine`; pedal and speed profiles for `engine`,
//!    optionally idle-heavy), or a drive cycle for the closed-loop vehicle ([`cycle_head`]).
//! 2. The hidden extensions ([`Hidden`]) applied to the bench topology with
//!    [`plant_diagnosis::apply`] (every parameter not named stays neutral).
//! 3. The reference run (`bench::simulate` on the excitation, or `run::run_vehicle`), sampled
//!    at the logging rate.
//! 4. Measurement: every non-discrete column gets Gaussian noise of the size of a production
//!    sensor ([`sensor`]: absolute plus relative standard deviation) and is quantised to the
//!    sensor's resolution. Commands and pedals (digital values) are quantised only.
//!
//! The random numbers come from a SplitMix64 generator seeded by the caller: a seed gives the
//! same log on every machine.

use std::path::PathBuf;

use plant_cycles::Cycle;
use plant_data::{Column, Log};
use plant_vehicle_assembly::Topology;

use plant_diagnosis::DiagnosisError;
use plant_diagnosis::{apply, candidates, Candidate};
use plant_testbenches::bench::{simulate, BenchDef, BenchError, BenchOptions};
use plant_testbenches::run::{run_vehicle, RunOptions};

/// Why a synthetic log cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The bench run behind the log.
    #[error(transparent)]
    Bench(#[from] BenchError),
    /// Applying the hidden extensions.
    #[error(transparent)]
    Diagnosis(#[from] DiagnosisError),
    /// Building the log.
    #[error(transparent)]
    Log(#[from] plant_data::LogError),
    /// Building the cycle.
    #[error(transparent)]
    Cycle(#[from] plant_cycles::CycleError),
    /// A hidden extension that the topology has no place for.
    #[error("hidden extension {id} does not apply to topology {topology}")]
    NotApplicable {
        /// Extension id.
        id: String,
        /// Topology name.
        topology: String,
    },
    /// A hidden value for a parameter the extension does not have.
    #[error("extension {id} has no parameter {key}")]
    NoSuchParameter {
        /// Extension id.
        id: String,
        /// The parameter named.
        key: String,
    },
    /// An argument of a generator out of its domain (a test's mistake).
    #[error("{0}")]
    Invalid(String),
}

/// Logging rate of the synthetic logs, Hz.
pub const LOG_RATE_HZ: f64 = 10.0;

/// A small deterministic random generator (SplitMix64).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x5DEE_CE66_D1CE_4E5B)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }
}

/// A measurement channel: noise standard deviation `abs + rel * |x|` and resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Absolute noise standard deviation, in the column's unit.
    pub abs: f64,
    /// Relative noise standard deviation (of |value|).
    pub rel: f64,
    /// Resolution (0: none).
    pub quantum: f64,
}

impl Sensor {
    const fn new(abs: f64, rel: f64, quantum: f64) -> Sensor {
        Sensor { abs, rel, quantum }
    }

    /// `x` measured.
    pub fn measure(&self, x: f64, rng: &mut Rng) -> f64 {
        if !x.is_finite() {
            return x;
        }
        let sd = self.abs + self.rel * x.abs();
        let y = if sd > 0.0 { x + sd * rng.normal() } else { x };
        if self.quantum > 0.0 {
            (y / self.quantum).round() * self.quantum
        } else {
            y
        }
    }
}

/// The sensor of a LOG_SCHEMA signal (canonical units), `None` for a value logged exactly
/// (indices, flags, ambient conditions).
pub fn sensor(signal: &str) -> Option<Sensor> {
    Some(match signal {
        "battery_voltage" => Sensor::new(0.3, 0.0, 0.01),
        "battery_current" | "mcu_dc_current" | "dcdc_current" => Sensor::new(0.1, 0.002, 0.1),
        "battery_temp" | "motor_temp" => Sensor::new(0.1, 0.0, 0.1),
        "battery_soc" => Sensor::new(0.1, 0.0, 0.01),
        "motor_torque" | "engine_torque" => Sensor::new(0.5, 0.0, 0.1),
        "motor_speed" | "engine_speed" | "trans_output_speed" => Sensor::new(1.0, 0.0, 0.25),
        "vehicle_speed" => Sensor::new(0.0, 0.0, 0.01),
        "distance" => Sensor::new(0.0, 0.0, 0.001),
        "fuel_rate" => Sensor::new(0.002, 0.01, 0.001),
        "fuel_used" => Sensor::new(0.0, 0.0, 0.01),
        "air_mass_flow" => Sensor::new(0.05, 0.01, 0.01),
        "manifold_pressure" => Sensor::new(0.2, 0.0, 0.1),
        "throttle" | "accel_pedal" | "brake_pedal" => Sensor::new(0.0, 0.0, 0.1),
        "motor_torque_cmd" => Sensor::new(0.0, 0.0, 0.1),
        "friction_brake_torque" => Sensor::new(1.0, 0.01, 1.0),
        _ => return None,
    })
}

/// A hidden extension: a catalogue id, optionally the component (or delayed signal) it
/// applies to, and the values of the named parameters (the others stay neutral).
#[derive(Debug, Clone)]
pub struct Hidden {
    /// Catalogue id.
    pub id: String,
    /// Component id or signal (`Candidate::component` minus `input `); `None`: the first
    /// applicable one.
    pub at: Option<String>,
    /// Parameter key and value.
    pub values: Vec<(String, f64)>,
}

impl Hidden {
    /// `id` with one parameter set.
    pub fn new(id: &str, key: &str, value: f64) -> Hidden {
        Hidden {
            id: id.into(),
            at: None,
            values: vec![(key.into(), value)],
        }
    }

    /// Applied at `at` (a component id, or the signal of a `signal.delay`).
    pub fn at(mut self, at: &str) -> Hidden {
        self.at = Some(at.into());
        self
    }

    /// The candidate of `topo` it applies to.
    pub fn candidate(&self, topo: &Topology) -> Result<Candidate, SynthError> {
        candidates(topo, &[])
            .into_iter()
            .find(|c| {
                c.id == self.id
                    && self.at.as_ref().is_none_or(|a| {
                        c.component() == *a || c.component() == format!("input {a}")
                    })
            })
            .ok_or_else(|| SynthError::NotApplicable {
                id: self.id.clone(),
                topology: topo.name.clone(),
            })
    }

    /// `topo` with the extension applied.
    pub fn apply(&self, topo: &Topology) -> Result<Topology, SynthError> {
        let c = self.candidate(topo)?;
        for (k, _) in &self.values {
            if !c.params.iter().any(|p| &p.key == k) {
                return Err(SynthError::NoSuchParameter {
                    id: self.id.clone(),
                    key: k.clone(),
                });
            }
        }
        let v: Vec<f64> = c
            .params
            .iter()
            .map(|p| {
                self.values
                    .iter()
                    .find(|(k, _)| *k == p.key)
                    .map(|(_, v)| *v)
                    .unwrap_or(p.neutral)
            })
            .collect();
        Ok(apply(topo, &c, &v)?)
    }
}

/// `topo` with every hidden extension applied.
pub fn hide(topo: &Topology, hidden: &[Hidden]) -> Result<Topology, SynthError> {
    let mut t = topo.clone();
    for h in hidden {
        t = h.apply(&t)?;
    }
    Ok(t)
}

/// Excitation profiles of the feed-forward benches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Excitation {
    /// Pack current: pulses and drive-like segments of -100..200 A with rests (10 Hz hold).
    Ess,
    /// Pack current: a 20 s rest, then one constant discharge of 30-60 A to the end (a
    /// capacity-test log, which excites the ohmic and the polarisation resistance alike).
    EssConstantCurrent,
    /// Torque-command steps and ramps (-150..180 Nm) over a slow speed profile, bus voltage
    /// near 360 V.
    Emachine,
    /// Pedal and speed profile of a driven engine (speed 900-4500 rpm).
    Engine,
    /// As `Engine` with half of the time at idle (pedal 0, speed near idle).
    EngineIdle,
}

fn column(name: &str, values: Vec<f64>) -> Column {
    let s = plant_data::signal(name);
    Column {
        name: name.into(),
        unit: s.map(|s| s.unit.to_string()).unwrap_or_default(),
        quantity: s.map(|s| s.quantity),
        values,
    }
}

/// A piecewise profile at `rate`: segments of random length, each a level reached by a ramp
/// (`ramp_s` 0: a step).
struct Segments<'r> {
    rng: &'r mut Rng,
    out: Vec<f64>,
    dt: f64,
}

impl Segments<'_> {
    fn hold(&mut self, value: f64, seconds: f64) {
        let n = (seconds / self.dt).round().max(1.0) as usize;
        self.out.extend(std::iter::repeat_n(value, n));
    }
    fn ramp(&mut self, to: f64, seconds: f64) {
        let from = self.out.last().copied().unwrap_or(to);
        let n = (seconds / self.dt).round().max(1.0) as usize;
        for k in 1..=n {
            self.out.push(from + (to - from) * k as f64 / n as f64);
        }
    }
}

/// Smooth random walk between `lo` and `hi` (a speed profile): a new target every 5-20 s,
/// reached at a bounded rate.
fn smooth_profile(rng: &mut Rng, n: usize, dt: f64, lo: f64, hi: f64, max_rate: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(n);
    let mut x = rng.range(lo, hi);
    let mut target = x;
    let mut left = 0.0;
    for _ in 0..n {
        if left <= 0.0 {
            target = rng.range(lo, hi);
            left = rng.range(5.0, 20.0);
        }
        left -= dt;
        let step = (target - x).clamp(-max_rate * dt, max_rate * dt);
        x += step;
        out.push(x);
    }
    out
}

/// `log` resampled by zero-order hold onto rows `1 / rate_hz` apart over the same span: an
/// excitation written by a 10 Hz controller and logged at a faster CAN rate (100 Hz: the
/// 10 ms messages of the thesis's logs), where a transport delay shorter than the original
/// interval becomes observable.
pub fn resample_hold(log: &Log, rate_hz: f64) -> Result<Log, SynthError> {
    let (Some(&t0), Some(&t1)) = (log.time.first(), log.time.last()) else {
        return Err(SynthError::Invalid("resample_hold: empty log".into()));
    };
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(SynthError::Invalid(format!(
            "resample_hold: rate must be positive, found {rate_hz} Hz"
        )));
    }
    let dt = 1.0 / rate_hz;
    let n = ((t1 - t0) / dt + 1e-9).floor() as usize + 1;
    let time: Vec<f64> = (0..n).map(|i| t0 + i as f64 * dt).collect();
    let mut out = Log::new(log.source.clone(), time.clone()).map_err(SynthError::Log)?;
    for c in log.columns() {
        let mut sampler = plant_data::Sampler::new(log.time.clone(), c.values.clone());
        // A row time is matched to a source row within 1e-9 s (0.1 * 3 is not 0.3).
        let values = time.iter().map(|&t| sampler.hold(t + 1e-9)).collect();
        out.add_column(Column {
            values,
            ..c.clone()
        })
        .map_err(SynthError::Log)?;
    }
    Ok(out)
}

/// The excitation log (true inputs, no noise) of `kind`, `duration_s` long at [`LOG_RATE_HZ`].
pub fn excitation(kind: Excitation, duration_s: f64, seed: u64) -> Result<Log, SynthError> {
    let mut rng = Rng::new(seed.wrapping_mul(0x2545_F491_4F6C_DD1D).wrapping_add(17));
    let dt = 1.0 / LOG_RATE_HZ;
    let n = (duration_s * LOG_RATE_HZ).round() as usize + 1;
    let time: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let mut log = Log::new("synthetic", time).map_err(SynthError::Log)?;
    let add = |log: &mut Log, name: &str, mut v: Vec<f64>| -> Result<(), SynthError> {
        v.resize(n, v.last().copied().unwrap_or(0.0));
        v.truncate(n);
        log.add_column(column(name, v)).map_err(SynthError::Log)
    };
    match kind {
        Excitation::Ess => {
            let mut s = Segments {
                rng: &mut rng,
                out: Vec::with_capacity(n),
                dt,
            };
            s.hold(0.0, 20.0);
            while s.out.len() < n {
                let r = s.rng.uniform();
                if r < 0.25 {
                    // Rest: the polarisation relaxes.
                    let d = s.rng.range(20.0, 120.0);
                    s.hold(0.0, d);
                } else if r < 0.55 {
                    // A pulse (discharge or charge) of 5-30 s.
                    let i = if s.rng.chance(0.65) {
                        s.rng.range(30.0, 200.0)
                    } else {
                        -s.rng.range(20.0, 100.0)
                    };
                    let d = s.rng.range(5.0, 30.0);
                    s.hold(i, d);
                } else {
                    // Drive-like: 30-90 s of changing current around a mean.
                    let mean = s.rng.range(-10.0, 60.0);
                    let d = s.rng.range(30.0, 90.0);
                    let mut t = 0.0;
                    while t < d {
                        let seg = s.rng.range(0.5, 4.0);
                        let i = (mean + s.rng.normal() * 60.0).clamp(-100.0, 200.0);
                        let ramp = s.rng.range(0.1, 1.0);
                        s.ramp(i, ramp);
                        s.hold(i, seg);
                        t += seg + ramp;
                    }
                }
            }
            let i = s.out;
            add(&mut log, "battery_current", i)?;
            add(&mut log, "battery_soc", vec![85.0])?;
            add(&mut log, "battery_temp", vec![25.0])?;
            add(&mut log, "battery_voltage", vec![0.0])?;
        }
        Excitation::EssConstantCurrent => {
            let mut s = Segments {
                rng: &mut rng,
                out: Vec::with_capacity(n),
                dt,
            };
            s.hold(0.0, 20.0);
            let i = s.rng.range(30.0, 60.0);
            s.hold(i, duration_s);
            let i = s.out;
            add(&mut log, "battery_current", i)?;
            add(&mut log, "battery_soc", vec![85.0])?;
            add(&mut log, "battery_temp", vec![25.0])?;
            add(&mut log, "battery_voltage", vec![0.0])?;
        }
        Excitation::Emachine => {
            let speed = smooth_profile(&mut rng, n, dt, 500.0, 6000.0, 400.0);
            let voltage: Vec<f64> = {
                let base = smooth_profile(&mut rng, n, dt, 345.0, 375.0, 2.0);
                base.iter().map(|v| v + 1.5 * rng.normal()).collect()
            };
            let mut s = Segments {
                rng: &mut rng,
                out: Vec::with_capacity(n),
                dt,
            };
            s.hold(0.0, 2.0);
            while s.out.len() < n {
                let r = s.rng.uniform();
                let target = if s.rng.chance(0.7) {
                    s.rng.range(0.0, 180.0)
                } else {
                    -s.rng.range(0.0, 150.0)
                };
                if r < 0.5 {
                    s.hold(target, 0.1);
                } else if r < 0.8 {
                    let d = s.rng.range(0.2, 2.0);
                    s.ramp(target, d);
                } else {
                    s.hold(0.0, 0.1);
                }
                let d = s.rng.range(0.5, 4.0);
                let last = *s.out.last().unwrap_or(&0.0);
                s.hold(last, d);
            }
            let cmd = s.out;
            add(&mut log, "motor_torque_cmd", cmd)?;
            add(&mut log, "motor_speed", speed)?;
            add(&mut log, "battery_voltage", voltage)?;
            add(&mut log, "mcu_dc_current", vec![0.0])?;
            add(&mut log, "motor_torque", vec![0.0])?;
        }
        Excitation::Engine | Excitation::EngineIdle => {
            let idle = kind == Excitation::EngineIdle;
            let mut speed = Vec::with_capacity(n);
            let mut pedal = Vec::with_capacity(n);
            let mut x = 900.0f64;
            while speed.len() < n {
                let at_idle = idle && rng.chance(0.5);
                let d = rng.range(5.0, 25.0);
                let m = (d / dt) as usize;
                if at_idle {
                    // Idle: pedal 0, the speed near idle with small fluctuations.
                    let target = rng.range(700.0, 820.0);
                    for _ in 0..m {
                        x += (target - x).clamp(-300.0 * dt, 300.0 * dt) + 2.0 * rng.normal();
                        speed.push(x);
                        pedal.push(0.0);
                    }
                } else {
                    let target = rng.range(1000.0, 4500.0);
                    let p_target = if rng.chance(0.15) {
                        0.0
                    } else {
                        rng.range(5.0, 80.0)
                    };
                    let mut p = pedal.last().copied().unwrap_or(0.0f64);
                    let rate = rng.range(20.0, 200.0);
                    for _ in 0..m {
                        x += (target - x).clamp(-500.0 * dt, 500.0 * dt);
                        p += (p_target - p).clamp(-rate * dt, rate * dt);
                        speed.push(x);
                        pedal.push(p);
                    }
                }
            }
            add(&mut log, "engine_speed", speed)?;
            add(&mut log, "accel_pedal", pedal)?;
            for c in [
                "fuel_rate",
                "manifold_pressure",
                "air_mass_flow",
                "engine_torque",
                "fuel_used",
            ] {
                add(&mut log, c, vec![0.0])?;
            }
        }
    }
    Ok(log)
}

/// The measured version of `log`: noise and quantisation on every column with a [`sensor`].
pub fn measure(log: &Log, rng: &mut Rng) -> Result<Log, SynthError> {
    let mut out = Log::new(log.source.clone(), log.time.clone()).map_err(SynthError::Log)?;
    for c in log.columns() {
        let s = if c.is_discrete() {
            None
        } else {
            sensor(&c.name)
        };
        let values = match s {
            Some(s) => c.values.iter().map(|&x| s.measure(x, rng)).collect(),
            None => c.values.clone(),
        };
        out.add_column(Column {
            values,
            ..c.clone()
        })
        .map_err(SynthError::Log)?;
    }
    Ok(out)
}

/// A synthetic measured log of a feed-forward bench: `def` (its shipped topology, prepared on
/// the excitation) with `hidden` applied, run on `excitation`; the inputs and the compared
/// outputs measured (noise and quantisation, seeded by `seed`).
pub fn bench_log(
    def: &BenchDef,
    excitation: &Log,
    hidden: &[Hidden],
    seed: u64,
) -> Result<Log, SynthError> {
    let mut topo = def.topology(None)?;
    (def.prepare)(&mut topo, excitation)?;
    let topo = hide(&topo, hidden)?;
    let run = simulate(
        def,
        &topo,
        excitation,
        &BenchOptions {
            decimate: 1,
            ..Default::default()
        },
    )?;
    let mut truth = Log::new(
        format!("synthetic {} (seed {seed})", def.name),
        excitation.time.clone(),
    )
    .map_err(SynthError::Log)?;
    for c in excitation.columns() {
        if !run.trace.signals.contains(&c.name) {
            truth.add_column(c.clone()).map_err(SynthError::Log)?;
        }
    }
    for (k, name) in run.trace.signals.iter().enumerate() {
        truth
            .add_column(column(name, run.trace.sim[k].clone()))
            .map_err(SynthError::Log)?;
    }
    measure(&truth, &mut Rng::new(seed))
}

/// The first `seconds` of a shipped cycle (`udds`, `us06`, `hwfet`).
pub fn cycle_head(name: &str, seconds: f64) -> Result<Cycle, SynthError> {
    let c = Cycle::builtin(name)
        .ok_or_else(|| SynthError::Invalid(format!("no shipped cycle {name}")))?;
    let n = c.time.iter().take_while(|&&t| t <= seconds + 1e-9).count();
    Cycle::new(
        format!("{name}{seconds:.0}"),
        c.time[..n].to_vec(),
        c.speed[..n].to_vec(),
        c.grade.as_ref().map(|g| g[..n].to_vec()),
    )
    .map_err(SynthError::Cycle)
}

/// A synthetic measured log of the closed-loop vehicle `topo` with `hidden` applied on
/// `cycle`, recorded at [`LOG_RATE_HZ`] and measured (seeded by `seed`).
pub fn vehicle_log(
    topo: &Topology,
    cycle: &Cycle,
    hidden: &[Hidden],
    seed: u64,
) -> Result<Log, SynthError> {
    let topo = hide(topo, hidden)?;
    let decimate = ((1.0 / LOG_RATE_HZ) / topo.time_step_s).round().max(1.0) as usize;
    let path: PathBuf = std::env::temp_dir().join(format!(
        "p2sim_synth_{}_{}_{seed}.csv",
        std::process::id(),
        Rng::new(seed ^ hidden.len() as u64).next_u64()
            ^ std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(0)
    ));
    let opts = RunOptions {
        out: Some(path.clone()),
        decimate,
        ..Default::default()
    };
    let r = run_vehicle(&topo, cycle, &opts);
    let log = r
        .map_err(SynthError::Bench)
        .and_then(|_| Log::read(&path, None).map_err(SynthError::Log));
    let _ = std::fs::remove_file(&path);
    let mut log = log?;
    log.source = format!("synthetic {} on {} (seed {seed})", topo.name, cycle.name);
    measure(&log, &mut Rng::new(seed))
}
