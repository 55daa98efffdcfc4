//! The diagnosis: baseline, residual regression, screening and isolability, fits of the kept
//! candidates, ranking, a second cause, confidence, and the verdict in words.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use nalgebra::{DMatrix, DVector};
use plant_data::Log;
use plant_testbenches::bench::BenchDef;
use plant_testbenches::metrics::Metrics;
use plant_testbenches::run::Progress;
use plant_vehicle_assembly::Topology;
use rayon::prelude::*;
use serde::Serialize;

use crate::candidate::{apply, candidates, Candidate, Target};
use crate::fit::{fit, fit_from, fit_to_judge, Fitted};
use crate::problem::{gain, LogInput, Part, PerLog, Problem, Scored};
use crate::regress::{regress, regressors, signal_unit, Term};
use crate::screen::{isolability, screen, Isolability, ScreenRow, ISOLABILITY_THRESHOLD};
use crate::{
    DiagnosisError, EXPLAINED_RATIO, PRIMARY_MIN_GAIN_PCT, PRIMARY_TOLERANCE_PCT, SIGNIFICANT_GAIN,
};

/// One ranked cause of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Cause {
    /// Catalogue id.
    pub id: String,
    /// Unique key among the candidates (the id, with the component or signal in brackets
    /// where the id applies to several).
    pub key: String,
    /// Component (topology id) or input it applies to.
    pub component: String,
    /// The physical cause.
    pub cause: String,
    /// Fitted values, by parameter key (the key carries its unit as a suffix).
    pub params: BTreeMap<String, f64>,
    /// Each parameter's unit.
    pub units: BTreeMap<String, String>,
    /// 95 % interval of each fitted parameter, `[lo, hi]` (clipped to its bounds); a
    /// parameter the log does not determine is absent.
    pub interval: BTreeMap<String, [f64; 2]>,
    /// How each interval was found: `jacobian`, `profile` (the simulated error, where the
    /// Jacobian's prediction is far off) or `scan` (a delay).
    pub interval_method: BTreeMap<String, crate::fit::IntervalMethod>,
    /// Parameters whose fit lies on a bound of the catalogue's range.
    pub at_bound: Vec<String>,
    /// Held-out RMSE per signal before (baseline, or with the causes ranked above applied),
    /// pooled over the logs, in the signal's unit.
    pub heldout_before: BTreeMap<String, f64>,
    /// Held-out RMSE per signal after.
    pub heldout_after: BTreeMap<String, f64>,
    /// Held-out RMSE reduction of the bench's primary signal, %.
    pub gain_percent: f64,
    /// Reduction of the normalised held-out error of all compared signals, %.
    pub combined_gain_percent: f64,
    /// Whether the cause lowers the held-out error significantly.
    pub significant: bool,
    /// The significance rule applied, in one sentence.
    pub rule: String,
    /// Keys of the candidates this log cannot tell apart from this one.
    pub indistinguishable_from: Vec<String>,
    /// The cause's effect on each log.
    pub per_log: Vec<PerLog>,
    /// With `--bootstrap`: the share of block resamples of the training rows on which this
    /// cause is the best, %.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bootstrap_chosen_percent: Option<f64>,
}

/// One log of a diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct LogSplit {
    /// The log's file.
    pub data: String,
    /// Rows.
    pub rows: usize,
    /// Training rows (the first ones).
    pub train_rows: usize,
    /// Time of the first held-out row, s.
    pub split_time_s: f64,
    /// The whole log is held out.
    pub held_out: bool,
}

/// The diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    /// Version of this object's layout (`docs/DIAGNOSIS.md`).
    pub schema_version: u32,
    /// The bench's name.
    pub bench: String,
    /// The logs' file names.
    pub data: Vec<String>,
    /// The logs and their splits.
    pub logs: Vec<LogSplit>,
    /// `"explained"`, `"partly explained"` or `"no significant discrepancy"`.
    pub verdict: String,
    /// The verdict in plain words: what explains the logs, by how much, and what the data
    /// cannot tell apart.
    pub verdict_text: String,
    /// Ranked causes (accepted causes first, in the order they were accepted).
    pub causes: Vec<Cause>,
    /// The primary signal.
    pub primary: String,
    /// Canonical unit of each compared signal.
    pub signal_units: BTreeMap<String, String>,
    /// Baseline metrics per signal on the whole first log.
    pub baseline: BTreeMap<String, Metrics>,
    /// Training rows and held-out rows over all logs.
    pub split: [usize; 2],
    /// Residual regression of the primary signal (baseline, first log).
    pub regression: Vec<Term>,
    /// The screening of every candidate.
    pub screening: Vec<ScreenRow>,
    /// Which candidates this log can tell apart.
    pub isolability: Isolability,
    /// Simulations spent (baseline excluded).
    pub evaluations: usize,
    /// Wall-clock time of each stage, s.
    pub timing: BTreeMap<String, f64>,
    /// The baseline runs' warnings (loops that did not converge, simulated values outside
    /// their range, a log run in parts).
    pub warnings: Vec<String>,
    /// The extended topology of each log (baseline with the accepted causes applied).
    #[serde(skip)]
    pub extended: Option<Vec<Topology>>,
    /// The baseline topology of each log (prepared on its first second).
    #[serde(skip)]
    pub baseline_topologies: Vec<Topology>,
    /// The accepted candidates and their values, in order.
    #[serde(skip)]
    pub accepted: Vec<(Candidate, Vec<f64>)>,
}

/// Version of the diagnosis and calibration JSON layout.
pub const DIAGNOSIS_SCHEMA_VERSION: u32 = plant_testbenches::run::SCHEMA_VERSION;

/// The window at the start of a log whose mean gives the initial states, s.
pub const START_WINDOW_S: f64 = 1.0;

/// `log` with the first value of every continuous column replaced by its mean over the first
/// `window` seconds (the value a bench's preparation takes the initial states from).
pub fn robust_start(log: &Log, window: f64) -> Log {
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
    out
}

/// Options of a diagnosis.
#[derive(Clone)]
pub struct DiagnoseOptions {
    /// Share of the rows of each log not held out used for fitting.
    pub train_fraction: f64,
    /// Only these catalogue ids (all applicable when empty).
    pub only: Vec<String>,
    /// Look for a second cause with the first applied.
    pub second_cause: bool,
    /// Told the stages and how far each is (the command line draws a bar).
    pub progress: Option<Arc<dyn Progress>>,
    /// Largest number of steps of each simulation.
    pub max_steps: u64,
    /// Block resamples of the training rows (0: none).
    pub bootstrap: usize,
    /// Seed of the resampling.
    pub seed: u64,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        DiagnoseOptions {
            train_fraction: 0.6,
            only: Vec::new(),
            second_cause: true,
            progress: None,
            max_steps: plant_vehicle_assembly::MAX_STEPS,
            bootstrap: 0,
            seed: 1,
        }
    }
}

/// Stage reports and their wall-clock times.
struct Stages {
    progress: Option<Arc<dyn Progress>>,
    timing: BTreeMap<String, f64>,
    start: Instant,
    stage: Option<(String, Instant)>,
    done: Arc<AtomicU64>,
}

impl Stages {
    fn new(progress: Option<Arc<dyn Progress>>) -> Stages {
        Stages {
            progress,
            timing: BTreeMap::new(),
            start: Instant::now(),
            stage: None,
            done: Arc::new(AtomicU64::new(0)),
        }
    }

    fn begin(&mut self, name: &str, total: u64) {
        self.end();
        self.done.store(0, Ordering::Relaxed);
        if let Some(p) = &self.progress {
            p.stage(name, total);
        }
        self.stage = Some((name.to_string(), Instant::now()));
    }

    fn tick(&self) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(p) = &self.progress {
            p.set(n);
        }
    }

    fn end(&mut self) {
        if let Some((name, t)) = self.stage.take() {
            *self.timing.entry(format!("{name}_s")).or_insert(0.0) += t.elapsed().as_secs_f64();
        }
    }

    fn finish(mut self) -> BTreeMap<String, f64> {
        self.end();
        self.timing
            .insert("total_s".into(), self.start.elapsed().as_secs_f64());
        if let Some(p) = &self.progress {
            p.finish();
        }
        self.timing
    }
}

/// The significance of a fit against `before` (scores per log and their normalised
/// held-out error): `(primary gain %, combined gain %, significant, the rule in words)`.
fn judge(
    problem: &Problem<'_>,
    f: &Fitted,
    before: &[Scored],
    before_cost: f64,
) -> (f64, f64, bool, String) {
    let p = problem.primary();
    let b = problem.pooled(before, Part::Held);
    let a = problem.pooled(&f.scored, Part::Held);
    let g = gain(
        b.get(p).copied().unwrap_or(f64::NAN),
        a.get(p).copied().unwrap_or(f64::NAN),
    );
    let combined = if before_cost > 0.0 {
        100.0 * (before_cost - f.held_cost) / before_cost
    } else {
        0.0
    };
    let s = 100.0 * SIGNIFICANT_GAIN;
    let fits_training = f.train_cost < 1.0;
    let both = combined >= s && g >= PRIMARY_MIN_GAIN_PCT;
    let large = combined >= 2.0 * s;
    let not_worse = g > -PRIMARY_TOLERANCE_PCT;
    let significant = fits_training && not_worse && (both || large);
    let rule = if !fits_training {
        "not significant: the fit does not lower the error on the training rows".to_string()
    } else if !not_worse {
        format!(
            "not significant: it makes the held-out RMSE of {p} {:.1} % worse (more than {PRIMARY_TOLERANCE_PCT} % is not allowed)",
            -g
        )
    } else if both {
        format!(
            "significant: the held-out error over all signals falls {combined:.1} % (at least {s:.0} %) and that of {p} {g:.1} % (at least {PRIMARY_MIN_GAIN_PCT:.0} %)"
        )
    } else if large {
        format!(
            "significant: the held-out error over all signals falls {combined:.1} % (at least {:.0} %, so {p} may change less)",
            2.0 * s
        )
    } else {
        format!(
            "not significant: the held-out error over all signals falls {combined:.1} % and that of {p} {g:.1} %; it needs {s:.0} % and {PRIMARY_MIN_GAIN_PCT:.0} %, or {:.0} % over all signals",
            2.0 * s
        )
    };
    (g, combined, significant, rule)
}

pub(crate) fn cause_of(
    problem: &Problem<'_>,
    f: &Fitted,
    before: &[Scored],
    before_cost: f64,
) -> Cause {
    let (g, combined, significant, rule) = judge(problem, f, before, before_cost);
    let ps = f.cand.params();
    Cause {
        id: f.cand.id.clone(),
        key: f.cand.key.clone(),
        component: f.cand.component(),
        cause: f.cand.cause.clone(),
        params: ps
            .iter()
            .zip(&f.values)
            .map(|(p, v)| (p.key.to_string(), *v))
            .chain(f.cand.fixed.iter().cloned())
            .collect(),
        units: ps.iter().map(|p| (p.key.clone(), p.unit.clone())).collect(),
        interval: ps
            .iter()
            .zip(&f.interval)
            .filter_map(|(p, i)| i.map(|(a, b)| (p.key.clone(), [a, b])))
            .collect(),
        interval_method: ps
            .iter()
            .zip(&f.interval)
            .zip(&f.interval_method)
            .filter(|((_, i), _)| i.is_some())
            .map(|((p, _), m)| (p.key.clone(), *m))
            .collect(),
        at_bound: ps
            .iter()
            .zip(&f.at_bound)
            .filter(|(_, b)| **b)
            .map(|(p, _)| p.key.clone())
            .collect(),
        heldout_before: problem.pooled(before, Part::Held),
        heldout_after: problem.pooled(&f.scored, Part::Held),
        gain_percent: g,
        combined_gain_percent: combined,
        significant,
        rule,
        indistinguishable_from: Vec::new(),
        per_log: problem.per_log(before, &f.scored),
        bootstrap_chosen_percent: None,
    }
}

/// Runs the diagnosis of `def` on one log (`topo` prepared on it).
pub fn diagnose(
    def: &BenchDef,
    topo: Topology,
    log: &Log,
    opts: &DiagnoseOptions,
) -> Result<Diagnosis, DiagnosisError> {
    diagnose_logs(
        def,
        vec![LogInput {
            log,
            topo,
            held_out: false,
        }],
        opts,
    )
}

/// Runs the diagnosis of `def` on several logs at once: one extension fitted jointly on the
/// training rows of every log not held out, scored on the held-out rows of each.
pub fn diagnose_logs(
    def: &BenchDef,
    logs: Vec<LogInput<'_>>,
    opts: &DiagnoseOptions,
) -> Result<Diagnosis, DiagnosisError> {
    let mut stages = Stages::new(opts.progress.clone());
    stages.begin("baseline", logs.len() as u64);
    // Initial states from the first second of each log, not from one noisy sample: an
    // initial SOC or temperature off by one sample's noise is an offset that every
    // candidate can partly absorb (an OCV offset, a capacity tilt), i.e. a false cause.
    let mut prepared = Vec::new();
    for mut l in logs {
        (def.prepare)(&mut l.topo, &robust_start(l.log, START_WINDOW_S))?;
        prepared.push(l);
    }
    let all_logs: Vec<&Log> = prepared.iter().map(|l| l.log).collect();
    let problem = Problem::new(def, prepared, opts.train_fraction, opts.max_steps)?;
    let mut cands = candidates(&problem.cases[0].topo, &all_logs);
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
    let first = &problem.cases[0];
    let baseline: BTreeMap<String, Metrics> = first
        .base_run
        .signals
        .iter()
        .map(|s| (s.signal.clone(), s.metrics))
        .collect();
    // Residual regression of the primary signal of the first log.
    let resid: Vec<f64> = first.base_run.trace.sim[0]
        .iter()
        .zip(&first.base_run.trace.meas[0])
        .map(|(a, b)| a - b)
        .collect();
    let regression = regress(
        &resid,
        signal_unit(problem.primary()),
        &regressors(def.name, first.log),
    );
    let base_runs: Vec<_> = problem.cases.iter().map(|c| c.base_run.clone()).collect();
    let r0_train = problem.residuals(&base_runs, Part::Train);
    let r0_held = problem.residuals(&base_runs, Part::Held);
    drop(base_runs);
    let tops = problem.base_topologies();

    // Screening: one sensitivity run per parameter.
    let n_params: usize = cands.iter().map(|c| c.params.len()).sum();
    stages.begin("screening", n_params as u64);
    let tick = || stages.tick();
    let screened = screen(&problem, &tops, &cands, &r0_train, &r0_held, &tick)?;
    let keys: Vec<String> = cands.iter().map(|c| c.key.clone()).collect();
    let iso = isolability(&keys, &screened);
    let screening: Vec<ScreenRow> = screened
        .iter()
        .map(|s| ScreenRow {
            key: keys[s.index].clone(),
            predicted_train_gain_percent: 100.0 * (1.0 - s.predicted_train),
            predicted_gain_percent: 100.0 * (1.0 - s.predicted_held),
            kept: s.kept,
            reason: s.reason.clone(),
        })
        .collect();

    // Every kept candidate in each of its nested variants; per candidate the simplest
    // variant that explains the data as well (see `choose_variant`).
    let kept: Vec<usize> = screened
        .iter()
        .filter(|s| s.kept)
        .map(|s| s.index)
        .collect();
    // Each fit starts from the screening's linearised fit of its parameters (closed-loop
    // benches have residuals with jumps where a local slope misleads; the screening's
    // secants span a tenth of the range).
    let jobs: Vec<(usize, Candidate, Vec<f64>)> = kept
        .iter()
        .flat_map(|&k| {
            let s = screened.iter().find(|s| s.index == k);
            let cand = &cands[k];
            let (r0, r0h) = (&r0_train, &r0_held);
            // Of the one-parameter variants of a multi-parameter extension only the one the
            // screening predicts best on the held-out rows is fitted, beside the full set.
            let mut variants = cand.variants();
            if let (Some(s), true) = (s, variants.len() > 2) {
                let best = (1..variants.len())
                    .min_by(|&a, &b| {
                        let pa = crate::screen::predicted_held(s, cand, &variants[a], r0, r0h);
                        let pb = crate::screen::predicted_held(s, cand, &variants[b], r0, r0h);
                        pa.total_cmp(&pb)
                    })
                    .unwrap_or(1);
                let single = variants.swap_remove(best);
                variants.truncate(1);
                variants.push(single);
            }
            variants.into_iter().map(move |v| {
                let start = match s {
                    Some(s) => crate::screen::linear_start(s, cand, &v, r0),
                    None => v.params.iter().map(crate::fit::start_value).collect(),
                };
                (k, v, start)
            })
        })
        .collect();
    stages.begin("fitting", jobs.len() as u64);
    let fitted: Vec<Result<(usize, Fitted), DiagnosisError>> = jobs
        .par_iter()
        .map(|(k, c, start)| {
            let start = if crate::fit::scanned(c) {
                None
            } else {
                Some(start.as_slice())
            };
            // The linearisation at the optimum is kept: the bootstrap and the check of the
            // intervals of an accepted cause use it.
            let r = fit_from(&problem, &tops, c, start, true).map(|f| (*k, f));
            stages.tick();
            r
        })
        .collect();
    let fitted: Vec<(usize, Fitted)> = fitted.into_iter().collect::<Result<_, _>>()?;
    let mut groups: Vec<Vec<Fitted>> = vec![Vec::new(); cands.len()];
    for (k, f) in fitted {
        groups[k].push(f);
    }
    let fits: Vec<Fitted> = groups.into_iter().filter_map(choose_variant).collect();
    // Rank by held-out error with a penalty per parameter; significant causes first (a
    // candidate that lowers only signals the criteria do not credit must not hide one that
    // is significant).
    let base_scored = problem.base_scores();
    let penalty = |f: &Fitted| f.held_cost + 0.01 * f.cand.params().len() as f64;
    let mut keyed: Vec<(bool, f64, Fitted)> = fits
        .into_iter()
        .map(|f| {
            let insignificant = !judge(&problem, &f, &base_scored, 1.0).2;
            (insignificant, penalty(&f), f)
        })
        .collect();
    keyed.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut fits: Vec<Fitted> = keyed.into_iter().map(|(_, _, f)| f).collect();
    // The first cause, if significant, gets its intervals checked against the simulation.
    if let Some(first) = fits.first_mut() {
        if judge(&problem, first, &base_scored, 1.0).2 {
            crate::fit::check_intervals(&problem, &tops, first)?;
        }
    }
    let fits = fits;

    let mut causes = Vec::new();
    let mut accepted: Vec<(Candidate, Vec<f64>)> = Vec::new();
    let mut accepted_cost = 1.0;
    if let Some(best) = fits.first() {
        let c1 = cause_of(&problem, best, &base_scored, 1.0);
        if c1.significant {
            accepted_cost = best.held_cost;
            accepted.push((best.cand.clone(), best.values.clone()));
            // Forward selection: a second cause, refitted jointly with the first (a first
            // cause fitted alone has absorbed part of the second's effect).
            // The candidates for it: screened again on the residual the first leaves (the
            // baseline's sensitivities, linearised), each as the variant fitted above or, when
            // it was not fitted, its parameter that predicts best.
            let mut rest: Vec<(f64, Candidate)> = Vec::new();
            for sc in &screened {
                let cand = &cands[sc.index];
                if cand.key == best.cand.key {
                    continue;
                }
                let variant = match fits.iter().find(|f| f.cand.key == cand.key) {
                    Some(f) => f.cand.clone(),
                    None => {
                        let vs = cand.variants();
                        let score = |v: &Candidate| {
                            let cols: Vec<usize> = v
                                .params
                                .iter()
                                .filter_map(|p| cand.params.iter().position(|q| q.key == p.key))
                                .collect();
                            let sub = crate::screen::Screened {
                                train: DMatrix::from_columns(
                                    &cols
                                        .iter()
                                        .map(|&c| sc.train.column(c).into_owned())
                                        .collect::<Vec<_>>(),
                                ),
                                ..sc.clone()
                            };
                            crate::screen::predicted_gain_on(&sub, &best.residual)
                        };
                        let start = usize::from(vs.len() > 1);
                        vs[start..]
                            .iter()
                            .max_by(|a, b| score(a).total_cmp(&score(b)))
                            .cloned()
                            .unwrap_or_else(|| cand.clone())
                    }
                };
                let g = crate::screen::predicted_gain_on(sc, &best.residual);
                if g >= SECOND_SCREEN_GAIN {
                    rest.push((g, variant));
                }
            }
            rest.sort_by(|a, b| b.0.total_cmp(&a.0));
            let rest: Vec<Candidate> = rest.into_iter().map(|(_, c)| c).collect();
            let second = if opts.second_cause && !rest.is_empty() {
                stages.begin("second_cause", 2 * crate::SECOND_CAUSE_CANDIDATES as u64);
                second_cause(&problem, &tops, best, &rest, &|| stages.tick())?
            } else {
                None
            };
            match second {
                Some((first_alone, pair)) => {
                    let n1 = best.cand.params.len();
                    let mut c1 = cause_of(&problem, &first_alone, &base_scored, 1.0);
                    c1.significant = true;
                    let (second_cand, second_values) = match &pair.cand.target {
                        Target::Pair(_, b) => ((**b).clone(), pair.values[n1..].to_vec()),
                        _ => (pair.cand.clone(), pair.values.clone()),
                    };
                    let second_part = Fitted {
                        cand: second_cand.clone(),
                        values: second_values.clone(),
                        interval: pair.interval[n1.min(pair.interval.len())..].to_vec(),
                        interval_method: pair.interval_method[n1.min(pair.interval_method.len())..]
                            .to_vec(),
                        at_bound: pair.at_bound[n1.min(pair.at_bound.len())..].to_vec(),
                        ..pair.clone()
                    };
                    let mut c2 = cause_of(
                        &problem,
                        &second_part,
                        &first_alone.scored,
                        first_alone.held_cost,
                    );
                    c2.combined_gain_percent =
                        100.0 * (best.held_cost - pair.held_cost) / best.held_cost.max(1e-300);
                    c2.significant = true;
                    c2.rule = format!(
                        "significant as a second cause: refitted jointly with {}, it lowers the held-out error left by it {:.1} % over all signals or {:.0} % on {} (rule in docs/DIAGNOSIS.md)",
                        c1.key, c2.combined_gain_percent, 100.0 * crate::SECOND_PRIMARY_GAIN, problem.primary()
                    );
                    accepted_cost = pair.held_cost;
                    accepted = vec![
                        (first_alone.cand.clone(), first_alone.values.clone()),
                        (second_cand, second_values),
                    ];
                    causes.push(c1);
                    causes.push(c2);
                }
                None => causes.push(c1),
            }
        }
    }
    // The other candidates, ranked, each judged alone against the baseline.
    for f in &fits {
        if causes.iter().any(|c: &Cause| c.key == f.cand.key) {
            continue;
        }
        let mut c = cause_of(&problem, f, &base_scored, 1.0);
        if !causes.is_empty() && c.significant {
            c.significant = false;
            c.rule = format!(
                "not counted: judged alone it would be significant ({}), but it does not add to the causes accepted above",
                c.rule
            );
        }
        causes.push(c);
    }
    // Isolability per cause.
    for c in &mut causes {
        c.indistinguishable_from = iso
            .groups
            .iter()
            .filter(|g| g.contains(&c.key))
            .flat_map(|g| g.iter().filter(|k| **k != c.key).cloned())
            .collect();
    }
    if opts.bootstrap > 0 {
        stages.begin("bootstrap", opts.bootstrap as u64);
        let shares = bootstrap(&problem, &r0_train, &fits, opts.bootstrap, opts.seed);
        for c in &mut causes {
            c.bootstrap_chosen_percent = Some(shares.get(&c.key).copied().unwrap_or(0.0));
        }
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
    let extended = if accepted.is_empty() {
        None
    } else {
        let mut out = Vec::new();
        for t in &tops {
            let mut t = t.clone();
            for (c, v) in &accepted {
                t = apply(&t, c, v)?;
            }
            out.push(t);
        }
        Some(out)
    };
    let logs: Vec<LogSplit> = problem
        .cases
        .iter()
        .map(|c| LogSplit {
            data: c.log.source.clone(),
            rows: c.log.len(),
            train_rows: c.split,
            split_time_s: c.split_time(),
            held_out: c.held_out,
        })
        .collect();
    let train_rows: usize = logs.iter().map(|l| l.train_rows).sum();
    let all_rows: usize = logs.iter().map(|l| l.rows).sum();
    let mut d = Diagnosis {
        schema_version: DIAGNOSIS_SCHEMA_VERSION,
        bench: def.name.to_string(),
        data: logs.iter().map(|l| l.data.clone()).collect(),
        logs,
        verdict: verdict.to_string(),
        verdict_text: String::new(),
        causes,
        primary: problem.primary().to_string(),
        signal_units: problem.units.clone(),
        baseline,
        split: [train_rows, all_rows - train_rows],
        regression,
        screening,
        isolability: iso,
        evaluations: problem.simulations(),
        timing: BTreeMap::new(),
        warnings: problem
            .cases
            .iter()
            .flat_map(|c| c.base_run.warnings.iter().cloned())
            .collect(),
        extended,
        baseline_topologies: tops.clone(),
        accepted,
    };
    d.verdict_text = verdict_text(&d);
    d.timing = stages.finish();
    Ok(d)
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

/// The forward selection's second cause: each of the next-ranked candidates `rest` is fitted
/// with `best` applied, then the pair is refitted jointly from there. A pair qualifies when it
/// lowers the training error and does not raise the combined held-out error by more than
/// [`SIGNIFICANT_GAIN`]; the best qualifying pair (by the smaller of its two held-out ratios,
/// primary and combined) is accepted when it lowers the held-out error left by `best` by
/// [`SIGNIFICANT_GAIN`] combined or by [`crate::SECOND_PRIMARY_GAIN`] on the primary signal.
/// Returns the first cause alone at its jointly fitted values, and the pair.
fn second_cause(
    problem: &Problem<'_>,
    tops: &[Topology],
    best: &Fitted,
    rest: &[Candidate],
    tick: &(dyn Fn() + Sync),
) -> Result<Option<(Fitted, Fitted)>, DiagnosisError> {
    let topo1: Vec<Topology> = tops
        .iter()
        .map(|t| apply(t, &best.cand, &best.values))
        .collect::<Result<_, _>>()?;
    let pairs: Vec<Result<Fitted, DiagnosisError>> = rest
        .iter()
        .filter(|c| c.key != best.cand.key)
        .take(crate::SECOND_CAUSE_CANDIDATES)
        .collect::<Vec<_>>()
        .par_iter()
        .map(|c| {
            let s = fit_to_judge(problem, &topo1, c)?;
            tick();
            let pair = Candidate::pair(&best.cand, c);
            // Stop early: a second cause that does not lower the training error left by the
            // first by SECOND_MIN_TRAIN_GAIN cannot be significant; no joint refit.
            if s.train_cost > (1.0 - SECOND_MIN_TRAIN_GAIN) * best.train_cost {
                tick();
                let mut seq = sequential(best, s, pair);
                // Marks the pair as not qualifying (see the filter below).
                seq.train_cost = f64::INFINITY;
                return Ok(seq);
            }
            // A delay is quantised by the time step: finite differences cannot move it in a
            // joint search, so the sequential point stands.
            if crate::fit::scanned(c) {
                tick();
                return Ok(sequential(best, s, pair));
            }
            let start: Vec<f64> = best.values.iter().chain(&s.values).copied().collect();
            let mut j = fit_from(problem, tops, &pair, Some(&start), true)?;
            tick();
            // The joint search starts at the sequential point and may only improve on it.
            if j.train_cost > s.train_cost {
                let mut seq = sequential(best, s, pair);
                seq.evaluations += j.evaluations;
                return Ok(seq);
            }
            j.evaluations += s.evaluations;
            Ok(j)
        })
        .collect();
    let pairs: Vec<Fitted> = pairs.into_iter().filter_map(Result::ok).collect();
    // Each pair relative to the first cause alone, on the held-out rows: the primary signal's
    // mean-square error and the combined error. The primary is the signal the bench is built
    // to explain; the other signals of a closed-loop bench carry discrete events (an engine
    // start one step earlier, a shift) whose spikes no parameter removes and which dilute
    // the combined figure.
    let p = problem.primary();
    let prim_of = |f: &Fitted| {
        problem
            .pooled(&f.scored, Part::Held)
            .get(p)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let prim0 = prim_of(best);
    let rel = |f: &Fitted| -> (f64, f64) {
        let prim = if prim0 > 1e-12 {
            (prim_of(f) / prim0).powi(2)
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
    let Some(mut pair) = pair else {
        return Ok(None);
    };
    let accepted = |f: &Fitted| {
        let (prim, comb) = rel(f);
        // As for a first cause: a second one may not make the primary signal's held-out
        // RMSE worse (than with the first alone) by more than PRIMARY_TOLERANCE_PCT.
        !(prim > 1.0 - crate::SECOND_PRIMARY_GAIN && comb > 1.0 - SIGNIFICANT_GAIN)
            && prim.sqrt() <= 1.0 + PRIMARY_TOLERANCE_PCT / 100.0
    };
    if !accepted(&pair) {
        return Ok(None);
    }
    // A scanned second cause was judged at the best point of its scans; the one accepted is
    // reported at the centre of its plateau, with its profile interval, and judged again
    // there.
    let n1 = best.cand.params.len();
    if let Target::Pair(_, second) = &pair.cand.target {
        if crate::fit::scanned(second) {
            let s = fit(problem, &topo1, second, false)?;
            let evaluations = pair.evaluations + s.evaluations;
            pair = sequential(best, s, pair.cand.clone());
            pair.evaluations = evaluations;
            if !accepted(&pair) {
                return Ok(None);
            }
        }
    }
    crate::fit::check_intervals(problem, tops, &mut pair)?;
    let values1 = pair.values[..n1].to_vec();
    let t1: Vec<Topology> = tops
        .iter()
        .map(|t| apply(t, &best.cand, &values1))
        .collect::<Result<_, _>>()?;
    let runs = problem.run(&t1)?;
    let scored = problem.score(&runs);
    let first_alone = Fitted {
        cand: best.cand.clone(),
        values: values1,
        train_cost: problem.cost(&scored, Part::Train),
        held_cost: problem.cost(&scored, Part::Held),
        scored,
        residual: DVector::zeros(0),
        evaluations: 0,
        interval: pair.interval[..n1.min(pair.interval.len())].to_vec(),
        interval_method: pair.interval_method[..n1.min(pair.interval_method.len())].to_vec(),
        at_bound: pair.at_bound[..n1.min(pair.at_bound.len())].to_vec(),
        linear: None,
    };
    Ok(Some((first_alone, pair)))
}

/// The pair `pair` at the first cause's values and those of the second fitted on top of them
/// (`s`, whose run is the pair's): values, intervals and bounds of the two joined.
fn sequential(best: &Fitted, s: Fitted, pair: Candidate) -> Fitted {
    Fitted {
        cand: pair,
        values: best.values.iter().chain(&s.values).copied().collect(),
        interval: best.interval.iter().chain(&s.interval).copied().collect(),
        interval_method: best
            .interval_method
            .iter()
            .chain(&s.interval_method)
            .copied()
            .collect(),
        at_bound: best.at_bound.iter().chain(&s.at_bound).copied().collect(),
        ..s
    }
}

/// Reduction of the training error left by the first cause that a second cause, fitted on
/// top of it, must reach before it is refitted jointly with the first.
pub const SECOND_MIN_TRAIN_GAIN: f64 = 0.02;

/// Predicted reduction (linearised, on the screening's sensitivities) of the training error
/// the first cause leaves that makes a candidate a candidate for the second cause: one that
/// cannot lower it by this much cannot lower the held-out error by [`SIGNIFICANT_GAIN`].
pub const SECOND_SCREEN_GAIN: f64 = 0.05;

/// A small deterministic generator for the resampling (splitmix64).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Blocks per log of a bootstrap resample: each resample draws this many blocks of
/// consecutive training rows (with replacement), so that the residuals' autocorrelation
/// within a block survives.
pub const BOOTSTRAP_BLOCKS: usize = 20;

/// Moving-block bootstrap of the training rows: on each resample every fitted candidate is
/// refitted in its linearisation at the optimum, and the one with the lowest error (with the
/// ranking's penalty per parameter) is chosen. Returns the share of resamples each key is
/// chosen on, %.
fn bootstrap(
    problem: &Problem<'_>,
    r0: &DVector<f64>,
    fits: &[Fitted],
    resamples: usize,
    seed: u64,
) -> BTreeMap<String, f64> {
    // The layout of the training residual: per log, per signal, the training rows.
    let mut blocks: Vec<(usize, usize, usize)> = Vec::new(); // (offset, signals, rows)
    let mut offset = 0;
    for c in &problem.cases {
        let rows = c.range(Part::Train).len();
        blocks.push((offset, c.signals.len(), rows));
        offset += rows * c.signals.len();
    }
    let mut rng = SplitMix(seed);
    let mut chosen: BTreeMap<String, f64> = BTreeMap::new();
    for _ in 0..resamples {
        let mut counts = vec![0.0; r0.len()];
        for &(off, nsig, rows) in &blocks {
            if rows == 0 {
                continue;
            }
            let len = rows.div_ceil(BOOTSTRAP_BLOCKS).max(1);
            for _ in 0..BOOTSTRAP_BLOCKS {
                let start = rng.below(rows.saturating_sub(len) + 1);
                for i in start..(start + len).min(rows) {
                    for s in 0..nsig {
                        counts[off + s * rows + i] += 1.0;
                    }
                }
            }
        }
        let w = DVector::from_iterator(counts.len(), counts.iter().map(|c: &f64| c.sqrt()));
        let base = r0.component_mul(&w).norm_squared().max(1e-300);
        let mut best: Option<(f64, &str)> = None;
        for f in fits {
            let cost = match &f.linear {
                Some(l) => {
                    let r = l.r.component_mul(&w);
                    let j = DMatrix::from_fn(l.j.nrows(), l.j.ncols(), |i, k| l.j[(i, k)] * w[i]);
                    let svd = j.clone().svd(true, true);
                    let d = svd
                        .solve(&(-&r), 1e-12 * svd.singular_values.max().max(1e-300))
                        .unwrap_or_else(|_| DVector::zeros(j.ncols()));
                    (&r + &j * d).norm_squared()
                }
                None => continue,
            } / base
                + 0.01 * f.cand.params.len() as f64;
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, &f.cand.key));
            }
        }
        if let Some((cost, key)) = best {
            if cost < 1.0 - SIGNIFICANT_GAIN {
                *chosen.entry(key.to_string()).or_insert(0.0) += 100.0 / resamples as f64;
            }
        }
    }
    chosen
}

pub(crate) fn fmt_value(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        let digits = (4 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.digits$}")
    }
}

fn param_text(c: &Cause) -> Vec<String> {
    c.params
        .iter()
        .map(|(k, v)| {
            let unit = c.units.get(k).map(String::as_str).unwrap_or("");
            let unit = if unit.is_empty() || unit == "-" {
                String::new()
            } else {
                format!(" {unit}")
            };
            let iv = match c.interval.get(k) {
                Some([a, b]) => format!(
                    " (95 %{}: {} .. {})",
                    match c.interval_method.get(k) {
                        Some(crate::fit::IntervalMethod::Profile) => ", profile",
                        Some(crate::fit::IntervalMethod::Scan) => ", scan",
                        _ => "",
                    },
                    fmt_value(*a),
                    fmt_value(*b)
                ),
                None if c.units.contains_key(k) => " (not determined by the log)".into(),
                None => " (held at neutral)".into(),
            };
            let bound = if c.at_bound.contains(k) {
                " AT ITS BOUND"
            } else {
                ""
            };
            format!("{k} = {}{unit}{iv}{bound}", fmt_value(*v))
        })
        .collect()
}

/// The verdict in plain words.
fn verdict_text(d: &Diagnosis) -> String {
    let p = &d.primary;
    let pu = d.signal_units.get(p).cloned().unwrap_or_default();
    let mut s = String::new();
    let Some(c0) = d.causes.first() else {
        return "No candidate of the catalogue applies to this bench.".into();
    };
    if !c0.significant {
        s.push_str(&format!(
            "No candidate lowers the held-out error significantly: the model reproduces the log within what a fit can predict, or the discrepancy lies outside the catalogue. The best candidate, {}, changes the held-out RMSE of {p} by {:.1} % ({:.1} % over all signals).",
            c0.key, c0.gain_percent, c0.combined_gain_percent
        ));
    } else {
        let accepted: Vec<&Cause> = d.causes.iter().take_while(|c| c.significant).collect();
        let names: Vec<String> = accepted.iter().map(|c| c.key.clone()).collect();
        let before = accepted[0]
            .heldout_before
            .get(p)
            .copied()
            .unwrap_or(f64::NAN);
        let after = accepted
            .last()
            .and_then(|c| c.heldout_after.get(p).copied())
            .unwrap_or(f64::NAN);
        s.push_str(&format!(
            "{} {} the discrepancy{}: the held-out RMSE of {p} falls from {} to {} {pu}.",
            names.join(" and "),
            if d.verdict == "explained" {
                if names.len() > 1 {
                    "explain"
                } else {
                    "explains"
                }
            } else if names.len() > 1 {
                "partly explain"
            } else {
                "partly explains"
            },
            if d.verdict == "explained" {
                ""
            } else {
                " (part of it remains)"
            },
            fmt_value(before),
            fmt_value(after)
        ));
        for c in &accepted {
            if !c.at_bound.is_empty() {
                s.push_str(&format!(
                    " {}: {} lies at the bound of the catalogue's range, so the cause may be larger than the catalogue allows, or another one.",
                    c.key,
                    c.at_bound.join(", ")
                ));
            }
        }
    }
    for c in d.causes.iter().take(2) {
        if c.indistinguishable_from.is_empty() || (!c.significant && c0.significant) {
            continue;
        }
        let mut all = vec![c.key.clone()];
        all.extend(c.indistinguishable_from.iter().cloned());
        let hints: Vec<String> = all
            .iter()
            .filter_map(|k| {
                let id = k.split('[').next().unwrap_or(k);
                plant_core::find_extension(id).map(|e| e.reveals.to_string())
            })
            .filter(|h| !h.is_empty())
            .collect();
        let signals: Vec<String> = d
            .isolability
            .groups
            .iter()
            .zip(&d.isolability.separated_by)
            .find(|(g, _)| g.contains(&c.key))
            .map(|(_, s)| s.clone())
            .unwrap_or_default();
        let mut ways = Vec::new();
        if !hints.is_empty() {
            ways.push(format!("a log with {}", hints.join(", or with ")));
        }
        if !signals.is_empty() {
            ways.push(format!(
                "a log that also records {} (the model computes it, {} it, and the candidates change it differently)",
                signals.join(" or "),
                if d.data.len() > 1 { "these logs lack" } else { "this log lacks" }
            ));
        }
        s.push_str(&format!(
            " {} explain this log equally (their sensitivities correlate at {} or more){}.",
            all.join(" and "),
            ISOLABILITY_THRESHOLD,
            if ways.is_empty() {
                String::new()
            } else {
                format!(": {} would separate them", ways.join("; or "))
            }
        ));
        break;
    }
    s
}

impl Diagnosis {
    /// Human-readable summary.
    pub fn table(&self) -> String {
        let unit = |s: &str| self.signal_units.get(s).cloned().unwrap_or_default();
        let mut s = format!(
            "diagnosis of the {} bench on {} ({} training rows, {} held out): {}\n",
            self.bench,
            self.data.join(", "),
            self.split[0],
            self.split[1],
            self.verdict
        );
        s.push_str(&wrap(&self.verdict_text, 96, ""));
        s.push_str(&format!(
            "residual regression of {} (simulated - measured, {}) on the logged regressors:\n",
            self.primary,
            unit(&self.primary)
        ));
        for t in &self.regression {
            s.push_str(&format!(
                "  {:<26} {:>13} {:<22} t = {:>8.1}{}\n",
                t.name,
                format!("{:.4e}", t.coefficient),
                t.unit,
                t.t,
                if t.significant { "  *" } else { "" }
            ));
        }
        s.push_str(&format!(
            "  (* |t| > {}: the residual depends on that regressor)\n",
            crate::regress::T_SIGNIFICANT
        ));
        s.push_str("causes (best first; RMSE on the held-out rows):\n");
        for (k, c) in self.causes.iter().enumerate() {
            s.push_str(&format!(
                "{:>2}. {} on {}{}\n    {}\n",
                k + 1,
                c.key,
                c.component,
                if c.significant { ": SIGNIFICANT" } else { "" },
                c.cause
            ));
            for p in param_text(c) {
                s.push_str(&format!("    {p}\n"));
            }
            for (sig, b) in &c.heldout_before {
                let a = c.heldout_after.get(sig).copied().unwrap_or(f64::NAN);
                s.push_str(&format!(
                    "    {sig}: {} -> {} {} ({:+.1} %)\n",
                    fmt_value(*b),
                    fmt_value(a),
                    unit(sig),
                    -gain(*b, a)
                ));
            }
            if c.per_log.len() > 1 {
                for l in &c.per_log {
                    s.push_str(&format!(
                        "    {}{}: {} gain {:.1} %\n",
                        l.data,
                        if l.held_out { " (held out)" } else { "" },
                        self.primary,
                        l.gain_percent
                    ));
                }
            }
            if !c.indistinguishable_from.is_empty() {
                s.push_str(&format!(
                    "    indistinguishable on this log from: {}\n",
                    c.indistinguishable_from.join(", ")
                ));
            }
            if let Some(b) = c.bootstrap_chosen_percent {
                s.push_str(&format!(
                    "    chosen in {b:.0} % of the bootstrap resamples\n"
                ));
            }
            s.push_str(&wrap(&c.rule, 92, "    "));
        }
        let dropped: Vec<&ScreenRow> = self.screening.iter().filter(|r| !r.kept).collect();
        if !dropped.is_empty() {
            let names: Vec<String> = dropped
                .iter()
                .map(|r| format!("{} ({:.1} %)", r.key, r.predicted_gain_percent))
                .collect();
            s.push_str(&wrap(
                &format!(
                    "not fitted (screening predicts less than {:.0} % gain): {}",
                    100.0 * crate::screen::SCREEN_GAIN,
                    names.join(", ")
                ),
                96,
                "",
            ));
        }
        if let Some(t) = self.timing.get("total_s") {
            s.push_str(&format!("{} simulations in {t:.1} s\n", self.evaluations));
        }
        s
    }
}

/// `text` wrapped at `width` columns, each line starting with `indent`.
fn wrap(text: &str, width: usize, indent: &str) -> String {
    let mut out = String::new();
    let mut line = String::from(indent);
    for w in text.split_whitespace() {
        if line.len() > indent.len() && line.len() + 1 + w.len() > width {
            out.push_str(&line);
            out.push('\n');
            line = String::from(indent);
        }
        if line.len() > indent.len() {
            line.push(' ');
        }
        line.push_str(w);
    }
    if line.len() > indent.len() {
        out.push_str(&line);
        out.push('\n');
    }
    out
}
