//! The logs of a diagnosis or a calibration, their training and held-out rows, and the
//! weighted residual vector a fit minimises.
//!
//! Each log runs on its own prepared topology (initial states from that log). The error of a
//! simulation is normalised per log and per signal by the baseline's, so that logs of
//! different lengths and signals of different units weigh alike: on one log the primary
//! signal weighs as much as all the others together, and the logs of a part (training or
//! held-out) weigh equally. The squared norm of the residual vector of a part is exactly that
//! normalised error, 1 for the baseline.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::DVector;
use plant_data::Log;
use plant_testbenches::bench::{simulate, BenchDef, BenchError, BenchOptions, BenchRun};
use plant_testbenches::metrics::Metrics;
use plant_vehicle_assembly::Topology;
use rayon::prelude::*;
use serde::Serialize;

use crate::DiagnosisError;

/// Fewest rows in each part of a split log.
pub const MIN_ROWS: usize = 50;

/// The share of a log's rows a fit may train on: both parts keep rows to fit and to score.
pub const TRAIN_FRACTION_RANGE: (f64, f64) = (0.1, 0.9);

/// The rows of a log a figure covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// The rows the fit sees.
    Train,
    /// The rows that score it.
    Held,
}

/// One log given to a diagnosis or a calibration.
pub struct LogInput<'a> {
    /// The measured log.
    pub log: &'a Log,
    /// The bench topology prepared on this log (its initial states).
    pub topo: Topology,
    /// The whole log is held out (cross-log validation): no row of it enters the fit.
    pub held_out: bool,
}

/// Errors of one simulation of one log, split into training and held-out rows.
#[derive(Debug, Clone)]
pub struct Scored {
    /// Per compared signal of the log: metrics on the training rows (n = 0 for a held-out
    /// log).
    pub train: Vec<Metrics>,
    /// Per compared signal: metrics on the held-out rows.
    pub held: Vec<Metrics>,
}

impl Scored {
    /// The metrics of `part`.
    pub fn part(&self, part: Part) -> &[Metrics] {
        match part {
            Part::Train => &self.train,
            Part::Held => &self.held,
        }
    }
}

/// How far past its split a log is simulated for its training rows alone, s: more than any
/// look-ahead of a bench's inputs (a nearest-sample shift, a centred slope window), so that
/// the training rows come out exactly as in a run of the whole log.
pub const TRAIN_LOOKAHEAD_S: f64 = 10.0;

/// One log of a problem: its topology, split and baseline.
pub struct LogCase<'a> {
    /// The measured log.
    pub log: &'a Log,
    /// The rows a run for the training rows alone needs (to [`TRAIN_LOOKAHEAD_S`] past the
    /// split); `None` when that is the whole log or the log is held out.
    train_log: Option<Log>,
    /// The prepared baseline topology of this log.
    pub topo: Topology,
    /// First held-out row (0 when the whole log is held out).
    pub split: usize,
    /// The whole log is held out.
    pub held_out: bool,
    /// Compared signals (in the log), the primary first.
    pub signals: Vec<String>,
    /// Baseline scores.
    pub base: Scored,
    /// The baseline run.
    pub base_run: BenchRun,
    /// Per signal, the weight of a residual on a training / held-out row (0: left out).
    weights: [Vec<f64>; 2],
}

impl LogCase<'_> {
    /// Rows of `part`.
    pub fn range(&self, part: Part) -> std::ops::Range<usize> {
        match part {
            Part::Train => 0..self.split,
            Part::Held => self.split..self.log.len(),
        }
    }

    /// Time of the first held-out row, s.
    pub fn split_time(&self) -> f64 {
        self.log.time.get(self.split).copied().unwrap_or(f64::NAN)
    }
}

/// The logs and baselines of a fit.
pub struct Problem<'a> {
    /// The bench.
    pub def: &'a BenchDef,
    /// The logs.
    pub cases: Vec<LogCase<'a>>,
    /// Every compared signal of any log, the primary (of the first log) first.
    pub signals: Vec<String>,
    /// Canonical unit per signal.
    pub units: BTreeMap<String, String>,
    opts: BenchOptions,
    simulations: AtomicUsize,
    /// Per entry of the training residual vector, its block of contiguous rows
    /// ([`Problem::train_blocks`]).
    train_blocks: Vec<usize>,
}

/// Blocks of contiguous training rows each log is cut into for the variance of a fitted
/// parameter (the residuals of a model are correlated in time; blocks of a twentieth of a
/// log are taken as independent of each other).
pub const INTERVAL_BLOCKS: usize = 20;

/// The normalised error of `ms` against `base` (one log, one part): each signal's
/// mean-square error divided by the baseline's, the primary signal (the first) weighing as
/// much as all the others together. A signal the baseline reproduces exactly (an input
/// passed through) is left out, so that the baseline's own error is exactly 1.
pub fn normalised(ms: &[Metrics], base: &[Metrics]) -> f64 {
    let shares = shares(base);
    let mut cost = 0.0;
    for (k, s) in shares.iter().enumerate() {
        if *s == 0.0 {
            continue;
        }
        let (m, b) = (&ms[k], &base[k]);
        if !m.rmse.is_finite() {
            return f64::INFINITY;
        }
        cost += s * (m.rmse * m.rmse) / (b.rmse * b.rmse);
    }
    if shares.iter().all(|s| *s == 0.0) {
        // Nothing to normalise by: any error is worse than the exact baseline.
        return match ms.first() {
            Some(m) if m.rmse > 1e-12 => f64::INFINITY,
            _ => 1.0,
        };
    }
    cost
}

/// Each signal's share of the normalised error: the primary half (all of it when alone),
/// the others the other half equally; 0 for a signal the baseline reproduces exactly or
/// without rows.
fn shares(base: &[Metrics]) -> Vec<f64> {
    let usable = |b: &Metrics| b.n > 0 && b.rmse.is_finite() && b.rmse > 1e-12;
    let others = base.iter().skip(1).filter(|b| usable(b)).count();
    let raw: Vec<f64> = base
        .iter()
        .enumerate()
        .map(|(k, b)| {
            if !usable(b) {
                0.0
            } else if k == 0 {
                0.5
            } else {
                0.5 / others as f64
            }
        })
        .collect();
    let sum: f64 = raw.iter().sum();
    raw.iter()
        .map(|s| if sum > 0.0 { s / sum } else { 0.0 })
        .collect()
}

fn score(run: &BenchRun, split: usize) -> Scored {
    let n = run.trace.time.len();
    let train_mask: Vec<bool> = (0..n).map(|i| i < split).collect();
    let held_mask: Vec<bool> = (0..n).map(|i| i >= split).collect();
    let metrics = |mask: &[bool]| -> Vec<Metrics> {
        (0..run.trace.signals.len())
            .map(|k| Metrics::compute(&run.trace.sim[k], &run.trace.meas[k], Some(mask), false))
            .collect()
    };
    Scored {
        train: metrics(&train_mask),
        held: metrics(&held_mask),
    }
}

impl<'a> Problem<'a> {
    /// Runs the baseline of every log and prepares the splits: `train_fraction` of the rows
    /// of each log not held out train the fit, the rest score it; a held-out log scores only.
    pub fn new(
        def: &'a BenchDef,
        logs: Vec<LogInput<'a>>,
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
        if logs.iter().all(|l| l.held_out) {
            return Err(BenchError::BadOption {
                option: "--holdout".into(),
                value: format!("{} of {} logs", logs.len(), logs.len()),
                message: "every log is held out: at least one must be left to fit on".into(),
            }
            .into());
        }
        let opts = BenchOptions {
            decimate: 1,
            max_steps,
            unlogged: true,
            ..Default::default()
        };
        let mut splits = Vec::new();
        for l in &logs {
            let rows = l.log.len();
            let split = if l.held_out {
                0
            } else {
                ((rows as f64) * train_fraction).round() as usize
            };
            let short = if l.held_out {
                rows < MIN_ROWS
            } else {
                split < MIN_ROWS || rows - split < MIN_ROWS
            };
            if short {
                return Err(BenchError::UnsuitableLog {
                    file: l.log.source.clone(),
                    message: if l.held_out {
                        format!("the held-out log has {rows} rows, fewer than {MIN_ROWS}")
                    } else {
                        format!("the log has {rows} rows, too short to split into a training part and a held-out part of at least {MIN_ROWS} rows each")
                    },
                }
                .into());
            }
            splits.push(split);
        }
        let runs: Vec<Result<BenchRun, BenchError>> = logs
            .par_iter()
            .map(|l| simulate(def, &l.topo, l.log, &opts))
            .collect();
        let mut cases = Vec::new();
        let mut signals: Vec<String> = Vec::new();
        let mut units = BTreeMap::new();
        for ((l, split), run) in logs.into_iter().zip(splits).zip(runs) {
            let run = run?;
            let base = score(&run, split);
            for (s, u) in run.trace.signals.iter().zip(&run.trace.units) {
                if !signals.contains(s) {
                    signals.push(s.clone());
                }
                units.insert(s.clone(), u.clone());
            }
            let train_log = if l.held_out {
                None
            } else {
                let t_end = l.log.time[split] + TRAIN_LOOKAHEAD_S;
                let end = l.log.time.partition_point(|&t| t < t_end);
                (end < l.log.len()).then(|| l.log.slice(0, end))
            };
            cases.push(LogCase {
                log: l.log,
                train_log,
                topo: l.topo,
                split,
                held_out: l.held_out,
                signals: run.trace.signals.clone(),
                weights: [Vec::new(), Vec::new()],
                base,
                base_run: run,
            });
        }
        let n_part = |part: Part| {
            cases
                .iter()
                .filter(|c| !c.range(part).is_empty())
                .count()
                .max(1)
        };
        let (n_train, n_held) = (n_part(Part::Train), n_part(Part::Held));
        for c in &mut cases {
            for (slot, part, n) in [(0, Part::Train, n_train), (1, Part::Held, n_held)] {
                let base = c.base.part(part);
                c.weights[slot] = shares(base)
                    .iter()
                    .zip(base)
                    .map(|(s, b)| {
                        if *s == 0.0 {
                            0.0
                        } else {
                            (s / (b.n as f64 * b.rmse * b.rmse * n as f64)).sqrt()
                        }
                    })
                    .collect();
            }
        }
        let mut train_blocks = Vec::new();
        for (ci, c) in cases.iter().enumerate() {
            let len = c.range(Part::Train).len();
            for _ in &c.weights[0] {
                train_blocks
                    .extend((0..len).map(|i| ci * INTERVAL_BLOCKS + i * INTERVAL_BLOCKS / len));
            }
        }
        Ok(Problem {
            def,
            cases,
            signals,
            units,
            opts,
            simulations: AtomicUsize::new(0),
            train_blocks,
        })
    }

    /// The primary signal.
    pub fn primary(&self) -> &str {
        &self.signals[0]
    }

    /// The baseline topologies, one per log.
    pub fn base_topologies(&self) -> Vec<Topology> {
        self.cases.iter().map(|c| c.topo.clone()).collect()
    }

    /// The baseline scores, one per log.
    pub fn base_scores(&self) -> Vec<Scored> {
        self.cases.iter().map(|c| c.base.clone()).collect()
    }

    /// Simulations run so far (baseline excluded).
    pub fn simulations(&self) -> usize {
        self.simulations.load(Ordering::Relaxed)
    }

    /// Simulates every log on its topology in `tops` (in parallel).
    pub fn run(&self, tops: &[Topology]) -> Result<Vec<BenchRun>, DiagnosisError> {
        self.simulations.fetch_add(tops.len(), Ordering::Relaxed);
        let runs: Vec<Result<BenchRun, BenchError>> = self
            .cases
            .par_iter()
            .zip(tops)
            .map(|(c, t)| simulate(self.def, t, c.log, &self.opts))
            .collect();
        runs.into_iter()
            .map(|r| r.map_err(DiagnosisError::from))
            .collect()
    }

    /// The training residual vector ([`Problem::residuals`]) and the normalised training
    /// error ([`Problem::cost`]) of `tops`, with only what the training rows need simulated:
    /// each log not held out up to [`TRAIN_LOOKAHEAD_S`] past its split, no held-out log.
    /// Both equal those of a full run exactly.
    pub fn train_only(&self, tops: &[Topology]) -> Result<(DVector<f64>, f64), DiagnosisError> {
        let todo: Vec<(usize, &LogCase<'_>)> = self
            .cases
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.held_out)
            .collect();
        self.simulations.fetch_add(todo.len(), Ordering::Relaxed);
        let runs: Vec<Result<(usize, BenchRun), BenchError>> = todo
            .par_iter()
            .map(|&(k, c)| {
                let log = c.train_log.as_ref().unwrap_or(c.log);
                simulate(self.def, &tops[k], log, &self.opts).map(|r| (k, r))
            })
            .collect();
        let mut by_case: Vec<Option<BenchRun>> = (0..self.cases.len()).map(|_| None).collect();
        for r in runs {
            let (k, run) = r?;
            by_case[k] = Some(run);
        }
        let mut out = Vec::with_capacity(self.residual_len(Part::Train));
        let mut sum = 0.0;
        let mut n = 0;
        for (c, run) in self.cases.iter().zip(&by_case) {
            let Some(run) = run else { continue };
            if c.range(Part::Train).is_empty() {
                continue;
            }
            self.push_residuals(c, run, Part::Train, &mut out);
            let s = score(run, c.split);
            sum += normalised(&s.train, &c.base.train);
            n += 1;
        }
        let cost = if n == 0 { 1.0 } else { sum / n as f64 };
        Ok((DVector::from_vec(out), cost))
    }

    /// The bench's compared signals that no log has, each with its simulated values in
    /// `runs` over the rows of all logs (what logs of it would show), in the order of the
    /// bench's comparison.
    pub fn unlogged(&self, runs: &[BenchRun]) -> Vec<(String, DVector<f64>)> {
        unlogged_of(&runs.iter().collect::<Vec<_>>())
    }

    /// [`Problem::unlogged`] of the baseline runs.
    pub fn base_unlogged(&self) -> Vec<(String, DVector<f64>)> {
        unlogged_of(&self.cases.iter().map(|c| &c.base_run).collect::<Vec<_>>())
    }

    /// The scores of `runs` (one per log).
    pub fn score(&self, runs: &[BenchRun]) -> Vec<Scored> {
        self.cases
            .iter()
            .zip(runs)
            .map(|(c, r)| score(r, c.split))
            .collect()
    }

    /// The normalised error of `scored` on `part` (1 = baseline): the mean over the logs
    /// that have rows in the part.
    pub fn cost(&self, scored: &[Scored], part: Part) -> f64 {
        let mut sum = 0.0;
        let mut n = 0;
        for (c, s) in self.cases.iter().zip(scored) {
            if c.range(part).is_empty() {
                continue;
            }
            sum += normalised(s.part(part), c.base.part(part));
            n += 1;
        }
        if n == 0 {
            1.0
        } else {
            sum / n as f64
        }
    }

    /// Per entry of the training residual vector ([`Problem::residuals`]), the block of
    /// contiguous rows it belongs to: [`INTERVAL_BLOCKS`] per log, the same block for every
    /// signal at a row.
    pub fn train_blocks(&self) -> &[usize] {
        &self.train_blocks
    }

    /// Length of the residual vector of `part`.
    pub fn residual_len(&self, part: Part) -> usize {
        self.cases
            .iter()
            .map(|c| c.signals.len() * c.range(part).len())
            .sum()
    }

    /// The weighted residual vector of `runs` on `part`: per log, per signal, per row
    /// `w (simulated - measured)`, 0 where either is not finite; its squared norm is
    /// [`Problem::cost`].
    pub fn residuals(&self, runs: &[BenchRun], part: Part) -> DVector<f64> {
        let mut out = Vec::with_capacity(self.residual_len(part));
        for (c, run) in self.cases.iter().zip(runs) {
            self.push_residuals(c, run, part, &mut out);
        }
        DVector::from_vec(out)
    }

    /// Appends the weighted residuals of `run` of log `c` on `part` to `out`.
    fn push_residuals(&self, c: &LogCase<'_>, run: &BenchRun, part: Part, out: &mut Vec<f64>) {
        let range = c.range(part);
        let slot = usize::from(part == Part::Held);
        for (k, w) in c.weights[slot].iter().enumerate() {
            let (sim, meas) = (&run.trace.sim[k], &run.trace.meas[k]);
            for i in range.clone() {
                let (a, b) = (sim[i], meas[i]);
                out.push(if *w > 0.0 && a.is_finite() && b.is_finite() {
                    w * (a - b)
                } else {
                    0.0
                });
            }
        }
    }

    /// The held-out RMSE per signal of `scored`, pooled over the logs (the root of the
    /// row-weighted mean square).
    pub fn pooled(&self, scored: &[Scored], part: Part) -> BTreeMap<String, f64> {
        let mut acc: BTreeMap<String, (f64, usize)> = BTreeMap::new();
        for (c, s) in self.cases.iter().zip(scored) {
            for (name, m) in c.signals.iter().zip(s.part(part)) {
                if m.n > 0 && m.rmse.is_finite() {
                    let e = acc.entry(name.clone()).or_insert((0.0, 0));
                    e.0 += m.rmse * m.rmse * m.n as f64;
                    e.1 += m.n;
                }
            }
        }
        acc.into_iter()
            .map(|(k, (s2, n))| (k, (s2 / n.max(1) as f64).sqrt()))
            .collect()
    }

    /// Per log: the held-out RMSE per signal before (`before`) and after (`after`), and the
    /// primary signal's reduction, %.
    pub fn per_log(&self, before: &[Scored], after: &[Scored]) -> Vec<PerLog> {
        self.cases
            .iter()
            .zip(before.iter().zip(after))
            .map(|(c, (b, a))| {
                let map = |s: &Scored| -> BTreeMap<String, f64> {
                    c.signals
                        .iter()
                        .zip(&s.held)
                        .map(|(n, m)| (n.clone(), m.rmse))
                        .collect()
                };
                let (pb, pa) = (b.held[0].rmse, a.held[0].rmse);
                PerLog {
                    data: c.log.source.clone(),
                    held_out: c.held_out,
                    heldout_before: map(b),
                    heldout_after: map(a),
                    gain_percent: gain(pb, pa),
                }
            })
            .collect()
    }
}

fn unlogged_of(runs: &[&BenchRun]) -> Vec<(String, DVector<f64>)> {
    let Some(first) = runs.first() else {
        return Vec::new();
    };
    first
        .trace
        .unlogged
        .iter()
        .filter_map(|(name, _)| {
            let mut all = Vec::new();
            for r in runs {
                let (_, v) = r.trace.unlogged.iter().find(|(n, _)| n == name)?;
                all.extend_from_slice(v);
            }
            Some((name.clone(), DVector::from_vec(all)))
        })
        .collect()
}

/// Reduction from `before` to `after`, % (0 when `before` is 0 or either is not finite).
pub fn gain(before: f64, after: f64) -> f64 {
    if before > 0.0 && before.is_finite() && after.is_finite() {
        100.0 * (before - after) / before
    } else {
        0.0
    }
}

/// A cause's effect on one log.
#[derive(Debug, Clone, Serialize)]
pub struct PerLog {
    /// The log's file.
    pub data: String,
    /// The whole log is held out (else its last rows are).
    pub held_out: bool,
    /// Held-out RMSE per signal before the cause.
    pub heldout_before: BTreeMap<String, f64>,
    /// Held-out RMSE per signal after.
    pub heldout_after: BTreeMap<String, f64>,
    /// Reduction of the primary signal's held-out RMSE, %.
    pub gain_percent: f64,
}
