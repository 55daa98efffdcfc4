//! # plant-diagnosis
//!
//! For: diagnosis and calibration of a bench against a measured log. Depends on: the bench
//! library (`plant-testbenches`), the assembly, the data reader; never on clap or a terminal.
//!
//! Diagnosis: what does the simulation get wrong, and why?
//!
//! 1. The baseline bench run on the whole log; residuals per compared signal.
//! 2. The primary residual regressed on named physical regressors of the bench.
//! 3. Every catalogue extension that applies to the bench topology calibrated on the first part
//!    of the log (the training rows) and scored on the rest (the held-out rows). The
//!    simulation always covers the whole log, so the held-out rows start from the state the
//!    model itself reaches; only the error on training rows enters the fit.
//! 4. Ranking by the held-out error, normalised per signal by the baseline's; an extension is
//!    significant when it lowers that error by at least [`SIGNIFICANT_GAIN`] and the primary
//!    signal's by [`PRIMARY_MIN_GAIN_PCT`] (or the combined error by twice as much; noise
//!    alone cannot be predicted on held-out data, so it earns no gain). An extension of several
//!    parameters is also fitted with each parameter alone; the simplest variant that explains
//!    the data as well is kept. A second cause is looked for with the first applied and then
//!    refitted jointly with it (forward selection).
//! 5. The report: verdict, ranked causes with fitted parameters and held-out errors before and
//!    after, and the extended topology.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentOpt;
use argmin::solver::neldermead::NelderMead;
use plant_core::extension::INPUT_DELAY;
use plant_core::{ExtParam, Extension};
use plant_data::Log;
use plant_testbenches::run::Progress;
use plant_vehicle_assembly::Topology;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::{json, Value};

use plant_testbenches::bench::{
    inline_params, simulate, BenchDef, BenchError, BenchOptions, BenchRun,
};
use plant_testbenches::metrics::Metrics;

/// Relative reduction of the held-out error (normalised, averaged over the compared
/// signals) that makes a cause significant.
pub const SIGNIFICANT_GAIN: f64 = 0.10;
/// Reduction that, once reached, counts as explaining the discrepancy (else "partly").
pub const EXPLAINED_RATIO: f64 = 0.6;
/// A cause may not make the primary signal's held-out RMSE worse by more than this, %.
pub const PRIMARY_TOLERANCE_PCT: f64 = 2.0;
/// A cause whose combined gain is below twice [`SIGNIFICANT_GAIN`] must also lower the primary
/// signal's held-out RMSE by at least this, %: on a closed-loop bench the other signals carry
/// discrete events (an engine start a step apart) whose spikes a wrong cause can shift around
/// on a noise-only log (a combined gain without any on the primary). A cause of a
/// signal independent of the primary (the cell temperature of the battery bench) still counts
/// when its combined gain is large.
pub const PRIMARY_MIN_GAIN_PCT: f64 = 5.0;
/// Fewest rows in each part of the split.
pub const MIN_ROWS: usize = 50;

/// How a calibrated base parameter enters the topology.
#[derive(Debug, Clone)]
pub struct PathTarget {
    /// Component id.
    pub id: String,
    /// JSON path inside its parameters.
    pub path: Vec<String>,
    /// The path holds a table (or list): the value scales all its numbers; else it is set.
    pub scale: bool,
    /// The value at the path before calibration (scale: the table itself).
    pub original: Value,
}

/// Where a candidate's parameters go in the topology.
#[derive(Debug, Clone)]
pub enum Target {
    /// `ext.<key>` of component `id`.
    Param {
        /// Component id.
        id: String,
    },
    /// The delay of the inputs bound to `signal`.
    Delay {
        /// Log signal.
        signal: String,
    },
    /// Base parameters (`p2sim calibrate`), one target per parameter.
    Paths(Vec<PathTarget>),
    /// Two candidates fitted jointly (the forward selection's refit): the values are the
    /// first's parameters, then the second's.
    Pair(Box<Candidate>, Box<Candidate>),
}

/// A parameter searched by a candidate.
#[derive(Debug, Clone)]
pub struct SearchParam {
    /// Reported key.
    pub key: String,
    /// The parameter's unit as the report prints it.
    pub unit: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Baseline value.
    pub neutral: f64,
}

impl From<&ExtParam> for SearchParam {
    fn from(p: &ExtParam) -> Self {
        SearchParam {
            key: p.key.to_string(),
            unit: p.unit.to_string(),
            lo: p.lo,
            hi: p.hi,
            neutral: p.neutral,
        }
    }
}

/// An applicable extension (bound to a component or an input of the bench), or a set of base
/// parameters to calibrate.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// Catalogue id (or `calibration`).
    pub id: String,
    /// The physical cause.
    pub cause: String,
    /// Parameters searched.
    pub params: Vec<SearchParam>,
    /// Parameters of the extension held at their neutral value (a nested variant that
    /// searches only some of them), by key; reported with the fitted ones.
    pub fixed: Vec<(String, f64)>,
    /// Where they apply.
    pub target: Target,
}

impl Candidate {
    /// A catalogue extension at `target`.
    pub fn of(ext: &'static Extension, target: Target) -> Self {
        Candidate {
            id: ext.id.to_string(),
            cause: ext.cause.to_string(),
            params: ext.params.iter().map(SearchParam::from).collect(),
            fixed: Vec::new(),
            target,
        }
    }

    /// The nested variants searched for the candidate: itself, and for an extension of
    /// several parameters also each parameter alone (the others neutral). Over one log the
    /// parameters of an extension often trade off (a constant drag against a speed-dependent
    /// one); the simplest variant that explains the data as well names the effect.
    pub fn variants(&self) -> Vec<Candidate> {
        let mut out = vec![self.clone()];
        if self.params.len() > 1 && matches!(self.target, Target::Param { .. }) {
            for (k, p) in self.params.iter().enumerate() {
                let mut v = self.clone();
                v.params = vec![p.clone()];
                v.fixed = self
                    .params
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != k)
                    .map(|(_, q)| (q.key.clone(), q.neutral))
                    .collect();
                out.push(v);
            }
        }
        out
    }

    /// The pair `first` then `second`, fitted jointly.
    pub fn pair(first: &Candidate, second: &Candidate) -> Candidate {
        Candidate {
            id: format!("{} + {}", first.id, second.id),
            cause: format!("{} {}", first.cause, second.cause),
            params: first.params.iter().chain(&second.params).cloned().collect(),
            fixed: Vec::new(),
            target: Target::Pair(Box::new(first.clone()), Box::new(second.clone())),
        }
    }

    /// The component id (or the delayed signal) it applies to.
    pub fn component(&self) -> String {
        match &self.target {
            Target::Param { id } => id.clone(),
            Target::Delay { signal } => format!("input {signal}"),
            Target::Paths(t) => {
                let mut ids: Vec<&str> = t.iter().map(|p| p.id.as_str()).collect();
                ids.dedup();
                ids.join(", ")
            }
            Target::Pair(a, b) => format!("{} + {}", a.component(), b.component()),
        }
    }
    fn params(&self) -> &[SearchParam] {
        &self.params
    }
}

fn scale_numbers(v: &Value, k: f64) -> Value {
    match v {
        Value::Number(n) => n
            .as_f64()
            .map(|x| Value::from(x * k))
            .unwrap_or(Value::Null),
        Value::Array(a) => Value::Array(a.iter().map(|x| scale_numbers(x, k)).collect()),
        Value::Object(o) => Value::Object(
            o.iter()
                // A table scales its values, not its axes.
                .map(|(key, x)| {
                    (
                        key.clone(),
                        if key == "axes" {
                            x.clone()
                        } else {
                            scale_numbers(x, k)
                        },
                    )
                })
                .collect(),
        ),
        other => other.clone(),
    }
}

/// The applicable candidates of a bench topology (one per component of the extension's kind;
/// one `signal.delay` per delayable log signal).
pub fn candidates(topo: &Topology) -> Vec<Candidate> {
    let mut out = Vec::new();
    for ext in plant_core::extensions() {
        if ext.kind == INPUT_DELAY {
            let mut seen: Vec<&str> = Vec::new();
            for b in &topo.inputs {
                let s = b.signal.as_str();
                let skip = matches!(
                    s,
                    "ambient_temp" | "ambient_pressure" | "road_grade" | "vehicle_speed"
                );
                if !skip && !seen.contains(&s) && b.interp != plant_vehicle_assembly::Interp::Slope
                {
                    seen.push(s);
                    out.push(Candidate::of(
                        ext,
                        Target::Delay {
                            signal: s.to_string(),
                        },
                    ));
                }
            }
        } else {
            for c in &topo.components {
                if c.kind == ext.kind {
                    out.push(Candidate::of(ext, Target::Param { id: c.id.clone() }));
                }
            }
        }
    }
    out
}

/// Why a diagnosis or a calibration cannot run.
#[derive(Debug, thiserror::Error)]
pub enum DiagnosisError {
    /// The bench itself cannot run (log, topology, parameters, limits).
    #[error(transparent)]
    Bench(#[from] BenchError),
    /// An extension's parameters cannot be set in the topology.
    #[error("{target}: {message}")]
    Params {
        /// The component (or `id.path`) whose parameters are wrong.
        target: String,
        /// What is wrong.
        message: String,
    },
    /// The optimiser failed.
    #[error("calibrating {id}: {message}")]
    Calibration {
        /// Extension id.
        id: String,
        /// The optimiser's error.
        message: String,
    },
    /// An asked-for extension is in the catalogue but not for this bench.
    #[error("extension {id} does not apply to the {bench} bench; applicable: {applicable}")]
    NotApplicable {
        /// Extension id.
        id: String,
        /// Bench name.
        bench: String,
        /// The extensions that apply.
        applicable: String,
    },
    /// An asked-for extension is not in the catalogue.
    #[error("unknown extension {id}; extensions: {known}")]
    UnknownExtension {
        /// The id given.
        id: String,
        /// The catalogue's ids.
        known: String,
    },
    /// A calibration without parameters.
    #[error("calibrate: give at least one --param ID.PARAM")]
    NoParameter,
    /// A `--param ID.PARAM` that names nothing calibratable.
    #[error("--param {param}: {message}")]
    Param {
        /// `id.path` as given.
        param: String,
        /// Why it cannot be calibrated.
        message: String,
    },
}

/// An optimiser's failure on `cand`.
fn calibration_error(cand: &Candidate, e: argmin::core::Error) -> DiagnosisError {
    DiagnosisError::Calibration {
        id: cand.id.clone(),
        message: e.to_string(),
    }
}

/// `topo` with `cand` applied at `values`.
pub fn apply(
    topo: &Topology,
    cand: &Candidate,
    values: &[f64],
) -> Result<Topology, DiagnosisError> {
    let mut t = topo.clone();
    match &cand.target {
        Target::Param { id } => {
            let params = inline_params(&mut t, id)?;
            let obj = params
                .as_object_mut()
                .ok_or_else(|| DiagnosisError::Params {
                    target: id.clone(),
                    message: "the parameters are not an object".into(),
                })?;
            let ext = obj.entry("ext").or_insert_with(|| json!({}));
            let ext = ext.as_object_mut().ok_or_else(|| DiagnosisError::Params {
                target: format!("{id}.ext"),
                message: "not an object".into(),
            })?;
            for (p, v) in cand.params().iter().zip(values) {
                ext.insert(p.key.to_string(), Value::from(*v));
            }
            for (key, v) in &cand.fixed {
                ext.insert(key.clone(), Value::from(*v));
            }
        }
        Target::Pair(a, b) => {
            let n = a.params.len().min(values.len());
            let t1 = apply(&t, a, &values[..n])?;
            return apply(&t1, b, &values[n..]);
        }
        Target::Delay { signal } => {
            // Added to the binding's own delay (a bench may bind a signal with one, such as
            // the half-interval lead of the vehicle bench's pedal replay).
            for b in t.inputs.iter_mut().filter(|b| &b.signal == signal) {
                b.delay_s += values[0].max(0.0);
            }
        }
        Target::Paths(targets) => {
            for (pt, v) in targets.iter().zip(values) {
                let params = inline_params(&mut t, &pt.id)?;
                let new = if pt.scale {
                    scale_numbers(&pt.original, *v)
                } else {
                    Value::from(*v)
                };
                let path = pt.path.join(".");
                plant_vehicle_assembly::resolve::set_path(params, &path, new).map_err(|m| {
                    DiagnosisError::Params {
                        target: format!("{}.{path}", pt.id),
                        message: m.to_string(),
                    }
                })?;
            }
        }
    }
    Ok(t)
}

/// Errors of one simulation, split into training and held-out rows.
#[derive(Debug, Clone)]
pub struct Scored {
    /// Per compared signal: metrics on the training rows.
    pub train: Vec<Metrics>,
    /// Per compared signal: metrics on the held-out rows.
    pub held: Vec<Metrics>,
}

/// The split and the baseline that normalises errors.
pub struct Problem<'a> {
    /// The bench being diagnosed.
    pub def: &'a BenchDef,
    /// Prepared topology (baseline).
    pub topo: Topology,
    /// The measured log.
    pub log: &'a Log,
    /// First held-out row.
    pub split: usize,
    /// Signals compared (in the log).
    pub signals: Vec<String>,
    /// Baseline scores.
    pub base: Scored,
    /// The baseline run itself.
    pub base_run: BenchRun,
    opts: BenchOptions,
}

fn score(run: &BenchRun, split: usize) -> Scored {
    let n = run.trace.time.len();
    let train_mask: Vec<bool> = (0..n).map(|i| i < split).collect();
    let held_mask: Vec<bool> = (0..n).map(|i| i >= split).collect();
    let mut train = Vec::new();
    let mut held = Vec::new();
    for k in 0..run.trace.signals.len() {
        train.push(Metrics::compute(
            &run.trace.sim[k],
            &run.trace.meas[k],
            Some(&train_mask),
            false,
        ));
        held.push(Metrics::compute(
            &run.trace.sim[k],
            &run.trace.meas[k],
            Some(&held_mask),
            false,
        ));
    }
    Scored { train, held }
}

/// The error of `ms` relative to `base`: each signal's mean-square error divided by the
/// baseline's, the primary signal (the first) weighing as much as all the others together.
fn normalised(ms: &[Metrics], base: &[Metrics]) -> f64 {
    // A signal the baseline already reproduces exactly (an input passed through, say) can
    // only get worse: it is left out, so that the baseline's own error is exactly 1.
    let ratio = |m: &Metrics, b: &Metrics| -> Option<f64> {
        if m.n == 0 || !m.rmse.is_finite() || b.rmse.is_nan() || b.rmse <= 1e-12 {
            return None;
        }
        Some((m.rmse * m.rmse) / (b.rmse * b.rmse))
    };
    let primary = match (ms.first(), base.first()) {
        (Some(m), Some(b)) if m.rmse.is_finite() => {
            ratio(m, b).unwrap_or(if m.rmse > 1e-12 { f64::INFINITY } else { 1.0 })
        }
        _ => return f64::INFINITY,
    };
    let others: Vec<f64> = ms
        .iter()
        .zip(base)
        .skip(1)
        .filter_map(|(m, b)| ratio(m, b))
        .collect();
    if others.is_empty() {
        primary
    } else {
        0.5 * primary + 0.5 * others.iter().sum::<f64>() / others.len() as f64
    }
}

/// The share of a log's rows a fit may train on: both parts keep rows to fit and to score.
pub const TRAIN_FRACTION_RANGE: (f64, f64) = (0.1, 0.9);

impl<'a> Problem<'a> {
    /// Runs the baseline and prepares the split (`train_fraction` of the rows for fitting).
    pub fn new(
        def: &'a BenchDef,
        topo: Topology,
        log: &'a Log,
        train_fraction: f64,
    ) -> Result<Problem<'a>, DiagnosisError> {
        Problem::with_limit(
            def,
            topo,
            log,
            train_fraction,
            plant_vehicle_assembly::MAX_STEPS,
        )
    }

    /// [`Problem::new`] with every simulation limited to `max_steps` steps.
    pub fn with_limit(
        def: &'a BenchDef,
        topo: Topology,
        log: &'a Log,
        train_fraction: f64,
        max_steps: u64,
    ) -> Result<Problem<'a>, DiagnosisError> {
        let (lo, hi) = TRAIN_FRACTION_RANGE;
        if !(lo..=hi).contains(&train_fraction) {
            return Err(BenchError::BadOption {
                option: "--train-fraction".into(),
                value: plant_core::text::num(train_fraction),
                message: format!(
                    "must lie in {lo}..{hi} (both parts need rows to fit and to score)"
                ),
            }
            .into());
        }
        let rows = log.len();
        let split = ((rows as f64) * train_fraction).round() as usize;
        if split < MIN_ROWS || rows - split < MIN_ROWS {
            return Err(BenchError::UnsuitableLog {
                file: log.source.clone(),
                message: format!("the log has {rows} rows, too short to split into a training part and a held-out part of at least {MIN_ROWS} rows each"),
            }
            .into());
        }
        let opts = BenchOptions {
            decimate: 1,
            max_steps,
            ..Default::default()
        };
        let run = simulate(def, &topo, log, &opts)?;
        let base = score(&run, split);
        Ok(Problem {
            def,
            topo,
            log,
            split,
            signals: run.trace.signals.clone(),
            base,
            base_run: run,
            opts,
        })
    }

    /// Simulates `topo` and scores it.
    pub fn run(&self, topo: &Topology) -> Result<(Scored, BenchRun), DiagnosisError> {
        let run = simulate(self.def, topo, self.log, &self.opts)?;
        Ok((score(&run, self.split), run))
    }

    /// Normalised training error of `topo` (1 = baseline).
    fn train_cost(&self, topo: &Topology) -> f64 {
        match self.run(topo) {
            Ok((s, _)) => normalised(&s.train, &self.base.train),
            Err(_) => f64::INFINITY,
        }
    }
}

/// One calibrated candidate.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The candidate.
    pub cand: Candidate,
    /// Fitted values (in the order of the extension's parameters).
    pub values: Vec<f64>,
    /// Scores with the fit applied.
    pub scored: Scored,
    /// Normalised training error.
    pub train_cost: f64,
    /// Normalised held-out error (1 = baseline).
    pub held_cost: f64,
    /// Evaluations spent.
    pub evaluations: usize,
}

struct Cost1<'p, 'a> {
    problem: &'p Problem<'a>,
    topo: &'p Topology,
    cand: &'p Candidate,
    fixed: &'p [f64],
    index: usize,
}

impl CostFunction for Cost1<'_, '_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, x: &f64) -> Result<f64, argmin::core::Error> {
        let mut v = self.fixed.to_vec();
        v[self.index] = *x;
        Ok(match apply(self.topo, self.cand, &v) {
            Ok(t) => self.problem.train_cost(&t),
            Err(_) => f64::INFINITY,
        })
    }
}

struct CostN<'p, 'a> {
    problem: &'p Problem<'a>,
    topo: &'p Topology,
    cand: &'p Candidate,
}

fn unit_to_value(p: &SearchParam, u: f64) -> f64 {
    p.lo + u.clamp(0.0, 1.0) * (p.hi - p.lo)
}

fn value_to_unit(p: &SearchParam, v: f64) -> f64 {
    ((v - p.lo) / (p.hi - p.lo)).clamp(0.0, 1.0)
}

impl CostFunction for CostN<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let ps = self.cand.params();
        // Outside the unit box: the clamped point plus a penalty, so the simplex comes back.
        let mut out = 0.0;
        for x in u {
            out += (x - x.clamp(0.0, 1.0)).powi(2);
        }
        let v: Vec<f64> = ps
            .iter()
            .zip(u)
            .map(|(p, x)| unit_to_value(p, *x))
            .collect();
        Ok(match apply(self.topo, self.cand, &v) {
            Ok(t) => self.problem.train_cost(&t) + 10.0 * out,
            Err(_) => f64::INFINITY,
        })
    }
}

/// The start value of a parameter for the search: the neutral value, or for an extension
/// whose neutral value means "off" at a bound's edge (a slew rate of 0), the bound.
fn start_value(p: &SearchParam) -> f64 {
    if p.neutral < p.lo || p.neutral > p.hi {
        p.hi
    } else {
        p.neutral
    }
}

/// Calibrates `cand` on the training rows of `problem`, on top of `topo` (the baseline, or
/// the baseline with causes already accepted).
pub fn fit(
    problem: &Problem<'_>,
    topo: &Topology,
    cand: &Candidate,
) -> Result<Fitted, DiagnosisError> {
    fit_from(problem, topo, cand, None)
}

/// [`fit`], with the multi-parameter search started from `start` (values in the order of the
/// candidate's parameters) and a smaller initial simplex, for a refit near a known point.
pub fn fit_from(
    problem: &Problem<'_>,
    topo: &Topology,
    cand: &Candidate,
    start: Option<&[f64]>,
) -> Result<Fitted, DiagnosisError> {
    let ps = cand.params();
    let evaluations;
    let values: Vec<f64> = if ps.len() == 1 {
        let p = &ps[0];
        let cost = Cost1 {
            problem,
            topo,
            cand,
            fixed: &[0.0],
            index: 0,
        };
        // A coarse scan finds the basin (the cost can be flat or multimodal), a finer scan of
        // the bracket around its best point the right step of a staircase (an effect that the
        // time step quantises, such as a delay), then Brent.
        let scan = |a: f64, b: f64, n: usize| -> Vec<(f64, f64)> {
            (0..=n)
                .map(|k| {
                    let x = a + (b - a) * k as f64 / n as f64;
                    (x, cost.cost(&x).unwrap_or(f64::INFINITY))
                })
                .collect()
        };
        let argmin = |v: &[(f64, f64)]| {
            v.iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (k, &(_, c))| if c < acc.1 { (k, c) } else { acc },
                )
                .0
        };
        let coarse = scan(p.lo, p.hi, 8);
        let k = argmin(&coarse);
        let (a, b) = (
            coarse[k.saturating_sub(1)].0,
            coarse[(k + 1).min(coarse.len() - 1)].0,
        );
        let fine = scan(a, b, 12);
        let kf = argmin(&fine);
        let (mut x_best, mut c_best) = if fine[kf].1 < coarse[k].1 {
            fine[kf]
        } else {
            coarse[k]
        };
        let lo = fine[kf.saturating_sub(1)].0;
        let hi = fine[(kf + 1).min(fine.len() - 1)].0;
        let mut evals = coarse.len() + fine.len();
        if hi > lo {
            let solver = BrentOpt::new(lo, hi).set_tolerance(1e-4, 1e-6);
            let res = Executor::new(
                Cost1 {
                    problem,
                    topo,
                    cand,
                    fixed: &[0.0],
                    index: 0,
                },
                solver,
            )
            .configure(|s| s.param(x_best).max_iters(30))
            .run()
            .map_err(|e| calibration_error(cand, e))?;
            let st = res.state();
            evals += st.get_iter() as usize;
            if let Some(x) = st.get_best_param().copied() {
                if st.get_best_cost() < c_best {
                    (x_best, c_best) = (x, st.get_best_cost());
                }
            }
        }
        // On a plateau (the same cost over an interval: the simulation cannot tell the values
        // apart) the estimate is the plateau's centre, not wherever the search stopped.
        let (x_mid, n_plateau) = plateau_centre(
            &|x: f64| cost.cost(&x).unwrap_or(f64::INFINITY),
            x_best,
            c_best,
            p.lo,
            p.hi,
        );
        evals += n_plateau;
        evaluations = evals;
        let best = x_mid;
        vec![best]
    } else {
        let cost = CostN {
            problem,
            topo,
            cand,
        };
        let (start, step): (Vec<f64>, f64) = match start {
            Some(s) if s.len() == ps.len() => (
                ps.iter()
                    .zip(s)
                    .map(|(p, v)| value_to_unit(p, *v))
                    .collect(),
                0.08,
            ),
            _ => (
                ps.iter()
                    .map(|p| value_to_unit(p, start_value(p)))
                    .collect(),
                0.25,
            ),
        };
        let mut simplex = vec![start.clone()];
        for k in 0..ps.len() {
            let mut v = start.clone();
            v[k] = if v[k] > 0.5 { v[k] - step } else { v[k] + step };
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-5)
            .map_err(|e| calibration_error(cand, e))?;
        let res = Executor::new(cost, solver)
            .configure(|s| s.max_iters(40 * ps.len() as u64))
            .run()
            .map_err(|e| calibration_error(cand, e))?;
        let st = res.state();
        evaluations = st.get_iter() as usize * 2 + ps.len() + 1;
        let u = st.get_best_param().cloned().unwrap_or(start);
        ps.iter()
            .zip(&u)
            .map(|(p, x)| unit_to_value(p, *x))
            .collect()
    };
    let t = apply(topo, cand, &values)?;
    let (scored, _) = problem.run(&t)?;
    let train_cost = normalised(&scored.train, &problem.base.train);
    let held_cost = normalised(&scored.held, &problem.base.held);
    Ok(Fitted {
        cand: cand.clone(),
        values,
        scored,
        train_cost,
        held_cost,
        evaluations,
    })
}

/// The centre of the interval around `x` (within `lo..hi`) where `f` equals `c` (a plateau of
/// a cost that the simulation's time step quantises), and the evaluations spent. Without a
/// plateau, `x`.
fn plateau_centre(f: &dyn Fn(f64) -> f64, x: f64, c: f64, lo: f64, hi: f64) -> (f64, usize) {
    let same = |v: f64| (v - c).abs() <= 1e-12 * c.abs().max(1e-300);
    let d0 = 1e-3 * (hi - lo);
    let mut evals = 0;
    let mut edge = |dir: f64| -> f64 {
        // Inside: the farthest point known on the plateau; outside: the nearest known off it.
        let limit = if dir > 0.0 { hi } else { lo };
        let mut inside = x;
        let mut d = d0;
        let mut outside = None;
        for k in 0..8 {
            let y = (x + dir * d).clamp(lo, hi);
            evals += 1;
            if same(f(y)) {
                inside = y;
                if y == limit {
                    return y;
                }
                d *= 2.0;
            } else {
                if k == 0 {
                    // The cost changes within d0 of x: no plateau on this side.
                    return x;
                }
                outside = Some(y);
                break;
            }
        }
        let Some(mut out) = outside else {
            return inside;
        };
        for _ in 0..6 {
            let m = 0.5 * (inside + out);
            evals += 1;
            if same(f(m)) {
                inside = m;
            } else {
                out = m;
            }
        }
        0.5 * (inside + out)
    };
    let right = edge(1.0);
    let left = edge(-1.0);
    (0.5 * (left + right), evals)
}

/// A named regressor's coefficient in the residual regression.
#[derive(Debug, Clone, Serialize)]
pub struct Term {
    /// Regressor name (`current`, `v^2`).
    pub name: String,
    /// Coefficient (residual unit per regressor unit).
    pub coefficient: f64,
    /// t statistic.
    pub t: f64,
    /// |t| above [`T_SIGNIFICANT`].
    pub significant: bool,
}

/// |t| above which a regression term is reported significant (high, because residuals are
/// autocorrelated).
pub const T_SIGNIFICANT: f64 = 5.0;

fn smoothed_derivative(t: &[f64], y: &[f64], half: f64) -> Vec<f64> {
    let n = t.len();
    let mut out = vec![0.0; n];
    let (mut a, mut b) = (0usize, 0usize);
    for i in 0..n {
        while a < i && t[i] - t[a] > half {
            a += 1;
        }
        while b + 1 < n && t[b + 1] - t[i] <= half {
            b += 1;
        }
        if b > a && t[b] > t[a] {
            out[i] = (y[b] - y[a]) / (t[b] - t[a]);
        }
    }
    out
}

fn low_pass(t: &[f64], y: &[f64], tau: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(y.len());
    let mut s = y.first().copied().unwrap_or(0.0);
    for i in 0..y.len() {
        if i > 0 {
            let a = (-(t[i] - t[i - 1]).max(0.0) / tau).exp();
            s = a * s + (1.0 - a) * y[i];
        }
        out.push(s);
    }
    out
}

/// The named regressors of a bench, from the measured log columns present.
pub fn regressors(bench: &str, log: &Log) -> Vec<(String, Vec<f64>)> {
    let t = &log.time;
    let col = |n: &str| log.values(n).map(|v| v.to_vec());
    let mut r: Vec<(String, Vec<f64>)> = vec![("1".into(), vec![1.0; t.len()])];
    match bench {
        "ess" => {
            if let Some(i) = col("battery_current") {
                r.push(("filtered current (30 s)".into(), low_pass(t, &i, 30.0)));
                r.push(("current".into(), i));
            }
            if let Some(s) = col("battery_soc") {
                r.push(("soc".into(), s));
            }
            if let Some(x) = col("battery_temp") {
                r.push(("temperature".into(), x));
            }
        }
        "emachine" | "edrive" => {
            if let Some(c) = col("motor_torque_cmd").or_else(|| col("motor_torque")) {
                r.push(("torque rate".into(), smoothed_derivative(t, &c, 0.05)));
                if let Some(w) = col("motor_speed") {
                    r.push((
                        "power".into(),
                        c.iter()
                            .zip(&w)
                            .map(|(a, b)| a * b * std::f64::consts::PI / 30.0)
                            .collect(),
                    ));
                    r.push(("speed".into(), w));
                }
                r.push(("torque".into(), c));
            }
        }
        "engine" => {
            for n in ["engine_speed", "throttle", "manifold_pressure"] {
                if let Some(c) = col(n) {
                    if n == "throttle" {
                        r.push(("throttle rate".into(), smoothed_derivative(t, &c, 0.1)));
                    }
                    r.push((n.into(), c));
                }
            }
        }
        _ => {
            if let Some(v) = col("vehicle_speed") {
                let v: Vec<f64> = v.iter().map(|x| x / 3.6).collect();
                r.push(("acceleration".into(), smoothed_derivative(t, &v, 0.5)));
                r.push(("v^2".into(), v.iter().map(|x| x * x).collect()));
                r.push(("v".into(), v));
            }
            if let Some(g) = col("road_grade") {
                r.push(("grade".into(), g));
            }
        }
    }
    r
}

/// Least squares of `y` on the regressors (coefficients in the regressors' own units); terms
/// with t statistics.
pub fn regress(y: &[f64], x: &[(String, Vec<f64>)]) -> Vec<Term> {
    let n = y.len();
    let usable: Vec<&(String, Vec<f64>)> = x
        .iter()
        .filter(|(name, v)| {
            name == "1" || {
                let m = v.iter().sum::<f64>() / n.max(1) as f64;
                v.iter().map(|a| (a - m).powi(2)).sum::<f64>() > 1e-12 * n as f64
            }
        })
        .collect();
    let k = usable.len();
    if n <= k + 2 || k == 0 {
        return Vec::new();
    }
    let rows: Vec<usize> = (0..n)
        .filter(|&i| y[i].is_finite() && usable.iter().all(|(_, v)| v[i].is_finite()))
        .collect();
    let m = rows.len();
    if m <= k + 2 {
        return Vec::new();
    }
    let a = nalgebra::DMatrix::from_fn(m, k, |i, j| usable[j].1[rows[i]]);
    let b = nalgebra::DVector::from_fn(m, |i, _| y[rows[i]]);
    let ata = a.transpose() * &a;
    let Some(inv) = ata.clone().try_inverse() else {
        return Vec::new();
    };
    let coef = &inv * a.transpose() * &b;
    let resid = &b - &a * &coef;
    let s2 = resid.dot(&resid) / (m - k) as f64;
    (0..k)
        .map(|j| {
            let se = (s2 * inv[(j, j)]).max(0.0).sqrt();
            let t = if se > 0.0 { coef[j] / se } else { 0.0 };
            Term {
                name: usable[j].0.clone(),
                coefficient: coef[j],
                t,
                significant: t.abs() > T_SIGNIFICANT,
            }
        })
        .collect()
}

/// One ranked cause of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Cause {
    /// Catalogue id.
    pub id: String,
    /// Component (topology id) or input it applies to.
    pub component: String,
    /// The physical cause.
    pub cause: String,
    /// Fitted values, by unit-suffixed key.
    pub params: BTreeMap<String, f64>,
    /// Held-out RMSE per signal before (baseline, or with the causes ranked above applied).
    pub heldout_before: BTreeMap<String, f64>,
    /// Held-out RMSE per signal after.
    pub heldout_after: BTreeMap<String, f64>,
    /// Held-out RMSE reduction of the bench's primary signal, %.
    pub gain_percent: f64,
    /// Reduction of the normalised held-out error of all compared signals, %.
    pub combined_gain_percent: f64,
    /// Whether the cause lowers the held-out error significantly.
    pub significant: bool,
}

/// The diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    /// The bench's name.
    pub bench: String,
    /// The log's file name.
    pub data: String,
    /// `"explained"`, `"partly explained"` or `"no significant discrepancy"`.
    pub verdict: String,
    /// Ranked causes (accepted causes first, in the order they were accepted).
    pub causes: Vec<Cause>,
    /// Baseline metrics per signal on the whole log.
    pub baseline: BTreeMap<String, Metrics>,
    /// Rows used for fitting / held out.
    pub split: [usize; 2],
    /// Residual regression of the primary signal.
    pub regression: Vec<Term>,
    /// Calibration evaluations spent.
    pub evaluations: usize,
    /// The baseline run's warnings (loops that did not converge, simulated values outside
    /// their range, a log run in parts).
    pub warnings: Vec<String>,
    /// The extended topology (baseline with the accepted causes applied).
    #[serde(skip)]
    pub extended: Option<Topology>,
}

fn rmse_map(signals: &[String], ms: &[Metrics]) -> BTreeMap<String, f64> {
    signals
        .iter()
        .zip(ms)
        .map(|(s, m)| (s.clone(), m.rmse))
        .collect()
}

fn cause_of(problem: &Problem<'_>, f: &Fitted, before: &Scored, before_cost: f64) -> Cause {
    let primary = 0;
    let b = before.held[primary].rmse;
    let a = f.scored.held[primary].rmse;
    let gain = if b > 0.0 { 100.0 * (b - a) / b } else { 0.0 };
    let combined = if before_cost > 0.0 {
        100.0 * (before_cost - f.held_cost) / before_cost
    } else {
        0.0
    };
    Cause {
        id: f.cand.id.clone(),
        component: f.cand.component(),
        cause: f.cand.cause.clone(),
        params: f
            .cand
            .params()
            .iter()
            .zip(&f.values)
            .map(|(p, v)| (p.key.to_string(), *v))
            .chain(f.cand.fixed.iter().cloned())
            .collect(),
        heldout_before: rmse_map(&problem.signals, &before.held),
        heldout_after: rmse_map(&problem.signals, &f.scored.held),
        gain_percent: gain,
        combined_gain_percent: combined,
        significant: f.train_cost < 1.0
            && gain > -PRIMARY_TOLERANCE_PCT
            && ((combined >= 100.0 * SIGNIFICANT_GAIN && gain >= PRIMARY_MIN_GAIN_PCT)
                || combined >= 200.0 * SIGNIFICANT_GAIN),
    }
}

/// The window at the start of a log whose mean gives the initial states, s.
pub const START_WINDOW_S: f64 = 1.0;

/// `log` with the first value of every continuous column replaced by its mean over the first
/// `window` seconds (the value a bench's preparation takes the initial states from).
pub fn robust_start(log: &Log, window: f64) -> Result<Log, DiagnosisError> {
    let t0 = log.time.first().copied().unwrap_or(0.0);
    let n = log
        .time
        .iter()
        .take_while(|&&t| t - t0 <= window + 1e-9)
        .count()
        .max(1);
    let mut out = log.clone();
    out.map_columns(|c| {
        if !c.is_discrete() && n > 1 {
            let head: Vec<f64> = c.values[..n]
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            if !head.is_empty() {
                c.values[0] = head.iter().sum::<f64>() / head.len() as f64;
            }
        }
    });
    Ok(out)
}

/// Options of a diagnosis.
#[derive(Clone)]
pub struct DiagnoseOptions {
    /// Share of the rows used for fitting.
    pub train_fraction: f64,
    /// Only these catalogue ids (all applicable when empty).
    pub only: Vec<String>,
    /// Look for a second cause with the first applied.
    pub second_cause: bool,
    /// Told how many of the calibrations are done (the command line draws a bar).
    pub progress: Option<Arc<dyn Progress>>,
    /// Largest number of steps of each simulation.
    pub max_steps: u64,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        DiagnoseOptions {
            train_fraction: 0.6,
            only: Vec::new(),
            second_cause: true,
            progress: None,
            max_steps: plant_vehicle_assembly::MAX_STEPS,
        }
    }
}

/// Runs the diagnosis of `def` (with the prepared topology `topo`) on `log`.
pub fn diagnose(
    def: &BenchDef,
    topo: Topology,
    log: &Log,
    opts: &DiagnoseOptions,
) -> Result<Diagnosis, DiagnosisError> {
    // Initial states from the first second of the log, not from one noisy sample: an initial
    // SOC or temperature off by one sample's noise is an offset that every candidate can
    // partly absorb (an OCV offset, a capacity tilt), i.e. a false cause.
    let mut topo = topo;
    (def.prepare)(&mut topo, &robust_start(log, START_WINDOW_S)?)?;
    let problem = Problem::with_limit(def, topo, log, opts.train_fraction, opts.max_steps)?;
    let mut cands = candidates(&problem.topo);
    if !opts.only.is_empty() {
        for id in &opts.only {
            if !cands.iter().any(|c| &c.id == id) {
                let known: Vec<&str> = plant_core::extensions().iter().map(|e| e.id).collect();
                let applicable: Vec<&str> = cands.iter().map(|c| c.id.as_str()).collect();
                return Err(if known.contains(&id.as_str()) {
                    DiagnosisError::NotApplicable {
                        id: id.clone(),
                        bench: def.name.into(),
                        applicable: applicable.join(", "),
                    }
                } else {
                    DiagnosisError::UnknownExtension {
                        id: id.clone(),
                        known: known.join(", "),
                    }
                });
            }
        }
        cands.retain(|c| opts.only.contains(&c.id));
    }
    // The baseline was run once when the problem was set up.
    let base_run = &problem.base_run;
    let baseline: BTreeMap<String, Metrics> = base_run
        .signals
        .iter()
        .map(|s| (s.signal.clone(), s.metrics))
        .collect();
    // Residual regression of the primary signal on the named regressors.
    let resid: Vec<f64> = base_run.trace.sim[0]
        .iter()
        .zip(&base_run.trace.meas[0])
        .map(|(a, b)| a - b)
        .collect();
    let regression = regress(&resid, &regressors(def.name, log));

    // Every candidate in each of its nested variants; per candidate the simplest variant
    // that explains the data as well (see `choose_variant`).
    let jobs: Vec<(usize, Candidate)> = cands
        .iter()
        .enumerate()
        .flat_map(|(k, c)| c.variants().into_iter().map(move |v| (k, v)))
        .collect();
    let progress = opts.progress.as_deref();
    let done = AtomicU64::new(0);
    if let Some(p) = progress {
        p.start(jobs.len() as u64);
    }
    let fitted: Vec<Result<(usize, Fitted), DiagnosisError>> = jobs
        .par_iter()
        .map(|(k, c)| {
            let r = fit(&problem, &problem.topo, c).map(|f| (*k, f));
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            if let Some(p) = progress {
                p.set(n);
            }
            r
        })
        .collect();
    if let Some(p) = progress {
        p.finish();
    }
    let fitted: Vec<(usize, Fitted)> = fitted.into_iter().collect::<Result<_, _>>()?;
    let mut evaluations: usize = fitted.iter().map(|(_, f)| f.evaluations).sum();
    let mut groups: Vec<Vec<Fitted>> = vec![Vec::new(); cands.len()];
    for (k, f) in fitted {
        groups[k].push(f);
    }
    let fits: Vec<Fitted> = groups.into_iter().filter_map(choose_variant).collect();
    // Rank by held-out error with a penalty per parameter.
    let penalty = |f: &Fitted| f.held_cost + 0.01 * f.cand.params().len() as f64;
    // Significant causes first (in that order): a candidate that lowers only signals the
    // criteria do not credit must not hide one that is significant. One sort; the
    // significance (which scores the fit) is computed once per candidate.
    let mut keyed: Vec<(bool, f64, Fitted)> = fits
        .into_iter()
        .map(|f| {
            let insignificant = !cause_of(&problem, &f, &problem.base, 1.0).significant;
            (insignificant, penalty(&f), f)
        })
        .collect();
    keyed.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let fits: Vec<Fitted> = keyed.into_iter().map(|(_, _, f)| f).collect();

    let base_scored = problem.base.clone();
    let mut causes = Vec::new();
    let mut extended = None;
    let mut accepted_cost = 1.0;
    if let Some(best) = fits.first() {
        let c1 = cause_of(&problem, best, &base_scored, 1.0);
        if c1.significant {
            accepted_cost = best.held_cost;
            extended = Some(apply(&problem.topo, &best.cand, &best.values)?);
            // Forward selection: a second cause, refitted jointly with the first (a first
            // cause fitted alone has absorbed part of the second's effect).
            let second = if opts.second_cause && fits.len() > 1 {
                let (s, n) = second_cause(&problem, best, &fits[1..])?;
                evaluations += n;
                s
            } else {
                None
            };
            match second {
                Some((first_alone, pair)) => {
                    let n1 = best.cand.params.len();
                    let mut c1 = cause_of(&problem, &first_alone, &base_scored, 1.0);
                    c1.significant = true;
                    let second_part = Fitted {
                        cand: match &pair.cand.target {
                            Target::Pair(_, b) => (**b).clone(),
                            _ => pair.cand.clone(),
                        },
                        values: pair.values[n1..].to_vec(),
                        ..pair.clone()
                    };
                    let mut c2 = cause_of(&problem, &second_part, &first_alone.scored, 1.0);
                    c2.combined_gain_percent =
                        100.0 * (best.held_cost - pair.held_cost) / best.held_cost.max(1e-300);
                    c2.significant = true;
                    accepted_cost = pair.held_cost;
                    extended = Some(apply(&problem.topo, &pair.cand, &pair.values)?);
                    causes.push(c1);
                    causes.push(c2);
                }
                None => causes.push(c1),
            }
        }
    }
    // The other candidates, ranked, each judged alone against the baseline.
    for f in &fits {
        if causes
            .iter()
            .any(|c| c.id == f.cand.id && c.component == f.cand.component())
        {
            continue;
        }
        let mut c = cause_of(&problem, f, &base_scored, 1.0);
        if causes.is_empty() {
            // Nothing accepted: report significance as judged alone.
        } else {
            c.significant = false;
        }
        causes.push(c);
    }
    let verdict = if causes.first().map(|c| c.significant).unwrap_or(false) {
        if accepted_cost <= EXPLAINED_RATIO {
            "explained"
        } else {
            "partly explained"
        }
    } else {
        "no significant discrepancy"
    };
    Ok(Diagnosis {
        bench: def.name.to_string(),
        data: log.source.clone(),
        verdict: verdict.to_string(),
        causes,
        baseline,
        split: [problem.split, log.len() - problem.split],
        regression,
        evaluations,
        warnings: problem.base_run.warnings.clone(),
        extended,
    })
}

/// Of the nested variants of one candidate (the full set first), the simplest that explains
/// the data as well: the one-parameter variant with the lowest held-out error unless the full
/// set lowers the error left by it by at least [`SIGNIFICANT_GAIN`] on both the training and
/// the held-out rows.
fn choose_variant(mut variants: Vec<Fitted>) -> Option<Fitted> {
    if variants.len() <= 1 {
        return variants.pop();
    }
    let full_at = variants
        .iter()
        .position(|f| f.cand.fixed.is_empty())
        .unwrap_or(0);
    let full = variants.swap_remove(full_at);
    let single = variants
        .into_iter()
        .min_by(|a, b| a.held_cost.total_cmp(&b.held_cost))?;
    let better = |a: f64, b: f64| a < (1.0 - SIGNIFICANT_GAIN) * b;
    if better(full.held_cost, single.held_cost) && better(full.train_cost, single.train_cost) {
        Some(full)
    } else {
        Some(single)
    }
}

/// Reduction of the primary signal's held-out mean-square error (relative to the first cause
/// alone) that makes a second cause significant, when the combined error does not drop by
/// [`SIGNIFICANT_GAIN`] (and does not rise by more than that).
pub const SECOND_PRIMARY_GAIN: f64 = 0.2;

/// How many of the next-ranked candidates the forward selection refits with the first.
pub const SECOND_CAUSE_CANDIDATES: usize = 4;

/// The forward selection's second cause: each of the next-ranked candidates `rest` is fitted
/// with `best` applied, then the pair is refitted jointly from there. A pair qualifies when it
/// lowers the training error and does not raise the combined held-out error by more than
/// [`SIGNIFICANT_GAIN`]; the best qualifying pair (by the smaller of its two held-out ratios,
/// primary and combined) is accepted when it lowers the held-out error left by `best` by
/// [`SIGNIFICANT_GAIN`] combined or by [`SECOND_PRIMARY_GAIN`] on the primary signal. Returns the first cause alone at its jointly fitted values, the pair,
/// and the evaluations spent.
#[allow(clippy::type_complexity)]
fn second_cause(
    problem: &Problem<'_>,
    best: &Fitted,
    rest: &[Fitted],
) -> Result<(Option<(Fitted, Fitted)>, usize), DiagnosisError> {
    let topo1 = apply(&problem.topo, &best.cand, &best.values)?;
    let pairs: Vec<Result<Fitted, DiagnosisError>> = rest
        .iter()
        .filter(|f| f.cand.component() != best.cand.component() || f.cand.id != best.cand.id)
        .take(SECOND_CAUSE_CANDIDATES)
        .collect::<Vec<_>>()
        .par_iter()
        .map(|f| {
            let s = fit(problem, &topo1, &f.cand)?;
            let pair = Candidate::pair(&best.cand, &f.cand);
            let start: Vec<f64> = best.values.iter().chain(&s.values).copied().collect();
            let mut j = fit_from(problem, &problem.topo, &pair, Some(&start))?;
            j.evaluations += s.evaluations;
            // The joint search starts at the sequential point and may only improve on it.
            if j.train_cost > s.train_cost {
                let mut seq = s.clone();
                seq.cand = pair;
                seq.values = start;
                seq.evaluations = j.evaluations;
                return Ok(seq);
            }
            Ok(j)
        })
        .collect();
    let pairs: Vec<Fitted> = pairs.into_iter().filter_map(Result::ok).collect();
    let evaluations: usize = pairs.iter().map(|f| f.evaluations).sum();
    // Each pair relative to the first cause alone, on the held-out rows: the primary signal's
    // mean-square error and the combined error. The primary is the signal the bench is built
    // to explain; the other signals of a closed-loop bench carry discrete events (an engine
    // start one step earlier, a shift) whose spikes no parameter removes and which dilute
    // the combined figure.
    let prim0 = best.scored.held.first().map(|m| m.rmse).unwrap_or(f64::NAN);
    let rel = |f: &Fitted| -> (f64, f64) {
        let p = f.scored.held.first().map(|m| m.rmse).unwrap_or(f64::NAN);
        let prim = if prim0 > 1e-12 {
            (p / prim0).powi(2)
        } else {
            1.0
        };
        let comb = if best.held_cost > 0.0 {
            f.held_cost / best.held_cost
        } else {
            1.0
        };
        (prim, comb)
    };
    let pair = pairs
        .into_iter()
        .filter(|f| {
            let (prim, comb) = rel(f);
            f.train_cost < best.train_cost && prim.is_finite() && comb <= 1.0 + SIGNIFICANT_GAIN
        })
        .min_by(|a, b| {
            let (pa, ca) = rel(a);
            let (pb, cb) = rel(b);
            pa.min(ca).total_cmp(&pb.min(cb))
        });
    let Some(pair) = pair else {
        return Ok((None, evaluations));
    };
    let (prim, comb) = rel(&pair);
    if prim > 1.0 - SECOND_PRIMARY_GAIN && comb > 1.0 - SIGNIFICANT_GAIN {
        return Ok((None, evaluations));
    }
    let mut evaluations = evaluations;
    let n1 = best.cand.params.len();
    let values1 = pair.values[..n1].to_vec();
    let t1 = apply(&problem.topo, &best.cand, &values1)?;
    let (scored, _) = problem.run(&t1)?;
    evaluations += 1;
    let first_alone = Fitted {
        cand: best.cand.clone(),
        values: values1,
        train_cost: normalised(&scored.train, &problem.base.train),
        held_cost: normalised(&scored.held, &problem.base.held),
        scored,
        evaluations: 0,
    };
    Ok((Some((first_alone, pair)), evaluations))
}

impl Diagnosis {
    /// Human-readable summary.
    pub fn table(&self) -> String {
        let mut s = format!(
            "diagnosis of the {} bench on {} ({} training rows, {} held out): {}\n",
            self.bench, self.data, self.split[0], self.split[1], self.verdict
        );
        s.push_str("residual regression of the primary signal:\n");
        for t in &self.regression {
            s.push_str(&format!(
                "  {:<26} {:>14.6e}  t = {:>8.1}{}\n",
                t.name,
                t.coefficient,
                t.t,
                if t.significant { "  *" } else { "" }
            ));
        }
        s.push_str("causes (best first):\n");
        for (k, c) in self.causes.iter().enumerate() {
            let params: Vec<String> = c
                .params
                .iter()
                .map(|(k, v)| format!("{k} = {v:.5}"))
                .collect();
            s.push_str(&format!(
                "{:>2}. {:<22} on {:<18} gain {:>6.1} % (all signals {:>6.1} %){}\n    {}\n    {}\n",
                k + 1,
                c.id,
                c.component,
                c.gain_percent,
                c.combined_gain_percent,
                if c.significant { "  significant" } else { "" },
                params.join(", "),
                c.cause
            ));
        }
        s
    }
}

/// One base parameter to calibrate: `ID.PATH[=LO..HI]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateSpec {
    /// Component id.
    pub id: String,
    /// JSON path in its parameters (dot-separated). A number is searched directly; a table
    /// (or list) is searched as a scale factor of its values.
    pub path: String,
    /// Search bounds (value, or scale for a table); default: 0.5x..1.5x the value (0.5..2 for a
    /// scale).
    pub bounds: Option<(f64, f64)>,
}

impl CalibrateSpec {
    /// Parses `ID.PATH` or `ID.PATH=LO..HI`.
    pub fn parse(text: &str) -> Result<CalibrateSpec, DiagnosisError> {
        let bad = |message: String| DiagnosisError::Param {
            param: text.into(),
            message,
        };
        let (lhs, bounds) = match text.split_once('=') {
            Some((l, r)) => {
                let (a, b) = r
                    .split_once("..")
                    .ok_or_else(|| bad("bounds must read LO..HI".into()))?;
                let lo: f64 = a
                    .trim()
                    .parse()
                    .map_err(|_| bad(format!("\"{a}\" is not a number")))?;
                let hi: f64 = b
                    .trim()
                    .parse()
                    .map_err(|_| bad(format!("\"{b}\" is not a number")))?;
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(bad("need finite bounds with LO < HI".into()));
                }
                (l, Some((lo, hi)))
            }
            None => (text, None),
        };
        let (id, path) = lhs
            .split_once('.')
            .ok_or_else(|| bad("expected ID.PARAM".into()))?;
        Ok(CalibrateSpec {
            id: id.trim().into(),
            path: path.trim().into(),
            bounds,
        })
    }
}

/// The result of `p2sim calibrate`.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// The calibrated parameters and their held-out effect (as a diagnosis cause).
    pub result: Cause,
    /// The baseline run's warnings.
    #[serde(skip)]
    pub warnings: Vec<String>,
    /// The calibrated topology.
    #[serde(skip)]
    pub topology: Topology,
}

/// Calibrates base parameters of the bench topology on the training rows of `log`.
pub fn calibrate(
    def: &BenchDef,
    topo: Topology,
    log: &Log,
    specs: &[CalibrateSpec],
    train_fraction: f64,
    max_steps: u64,
) -> Result<Calibration, DiagnosisError> {
    if specs.is_empty() {
        return Err(DiagnosisError::NoParameter);
    }
    let mut t = topo.clone();
    let mut targets = Vec::new();
    let mut params = Vec::new();
    for s in specs {
        if t.component(&s.id).is_none() {
            let ids: Vec<&str> = t.components.iter().map(|c| c.id.as_str()).collect();
            return Err(DiagnosisError::Param {
                param: format!("{}.{}", s.id, s.path),
                message: format!("no component \"{}\"; components: {}", s.id, ids.join(", ")),
            });
        }
        let p = inline_params(&mut t, &s.id)?;
        let mut cur = &*p;
        for part in s.path.split('.') {
            cur = match cur {
                Value::Object(m) => m.get(part),
                Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
                _ => None,
            }
            .ok_or_else(|| DiagnosisError::Param {
                param: format!("{}.{}", s.id, s.path),
                message: format!("no parameter \"{part}\" there"),
            })?;
        }
        let (scale, neutral) = match cur {
            Value::Number(n) => (false, n.as_f64().unwrap_or(0.0)),
            Value::Object(_) | Value::Array(_) => (true, 1.0),
            _ => {
                return Err(DiagnosisError::Param {
                    param: format!("{}.{}", s.id, s.path),
                    message: "not a number or a table".into(),
                })
            }
        };
        let (lo, hi) = s.bounds.unwrap_or(if scale {
            (0.5, 2.0)
        } else if neutral != 0.0 {
            let (a, b) = (0.5 * neutral, 1.5 * neutral);
            (a.min(b), a.max(b))
        } else {
            (-1.0, 1.0)
        });
        params.push(SearchParam {
            key: format!("{}.{}{}", s.id, s.path, if scale { " (scale)" } else { "" }),
            unit: if scale { "-".into() } else { String::new() },
            lo,
            hi,
            neutral: neutral.clamp(lo, hi),
        });
        targets.push(PathTarget {
            id: s.id.clone(),
            path: s.path.split('.').map(String::from).collect(),
            scale,
            original: cur.clone(),
        });
    }
    let cand = Candidate {
        id: "calibration".into(),
        cause: "base parameters calibrated on the training rows".into(),
        params,
        fixed: Vec::new(),
        target: Target::Paths(targets),
    };
    let problem = Problem::with_limit(def, t.clone(), log, train_fraction, max_steps)?;
    let f = fit(&problem, &problem.topo, &cand)?;
    let result = cause_of(&problem, &f, &problem.base, 1.0);
    let topology = apply(&t, &cand, &f.values)?;
    let mut warnings = problem.base_run.warnings.clone();
    if result.gain_percent < 0.0 {
        warnings.push(format!(
            "the calibrated parameters make the held-out error of {} {:.1} % worse than the parameters they start from: the fit on the training rows does not carry over (narrower bounds, another parameter, or more data)",
            def.primary(),
            -result.gain_percent
        ));
    }
    Ok(Calibration {
        result,
        warnings,
        topology,
    })
}
