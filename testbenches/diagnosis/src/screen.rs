//! Screening and isolability: one sensitivity run per parameter of every candidate before
//! any fit.
//!
//! Each parameter is moved from its start value by [`SCREEN_STEP`] of its range (toward the
//! inside; an effect that is off at its neutral value by a short scan of its range), and the
//! change of the weighted residual vector is its sensitivity on this log. A least-squares fit
//! of the baseline residual on the sensitivities of a candidate predicts how far a full fit
//! can lower the training and held-out errors; only candidates the prediction keeps are
//! fitted.
//!
//! The same sensitivities say which candidates this log can tell apart: two candidates whose
//! sensitivities span nearly the same direction (the cosine of the smallest angle between
//! their spans at or above [`ISOLABILITY_THRESHOLD`]) change the compared signals in the same
//! way, and any fit of one is matched by the other.

use nalgebra::{DMatrix, DVector};
use plant_vehicle_assembly::Topology;
use rayon::prelude::*;
use serde::Serialize;

use crate::candidate::Candidate;
use crate::fit::{evaluate, off_at_neutral, start_value};
use crate::problem::Problem;
use crate::DiagnosisError;

/// Step of a parameter's screening run, as a share of its range.
pub const SCREEN_STEP: f64 = 0.1;

/// Predicted reduction of the training or the held-out error (share) that keeps a
/// candidate for the full fit.
pub const SCREEN_GAIN: f64 = 0.03;

/// Share of the best candidate's predicted gain that another candidate's prediction must
/// reach to be fitted (with [`SCREEN_GAIN`] at least): a candidate that cannot explain a
/// third of what the best one explains does not rank first (and a second cause is screened
/// again on what the first leaves).
pub const SCREEN_RELATIVE: f64 = 0.3;

/// The candidates with the largest predicted training gain that are fitted whatever the
/// prediction (so that the ranking and the search for a second cause have alternatives).
pub const SCREEN_KEEP: usize = 3;

/// The cosine between two candidates' sensitivities at or above which this log cannot tell
/// them apart.
pub const ISOLABILITY_THRESHOLD: f64 = 0.97;

/// The screening of one candidate.
#[derive(Debug, Clone)]
pub struct Screened {
    /// Index into the candidate list.
    pub index: usize,
    /// Training sensitivities (columns, per unit of each parameter's range).
    pub train: DMatrix<f64>,
    /// Held-out sensitivities.
    pub held: DMatrix<f64>,
    /// Sensitivities (all rows of all logs) of each of the bench's compared signals no log
    /// has ([`Problem::unlogged`]), in its LOG_SCHEMA unit per unit of range.
    pub unlogged: Vec<(String, DMatrix<f64>)>,
    /// Predicted normalised training error after a fit (linearised).
    pub predicted_train: f64,
    /// Predicted normalised held-out error.
    pub predicted_held: f64,
    /// Kept for the full fit.
    pub kept: bool,
    /// Why it was kept or dropped.
    pub reason: String,
    /// Simulations spent.
    pub evaluations: usize,
}

/// One row of the screening table of the output.
#[derive(Debug, Clone, Serialize)]
pub struct ScreenRow {
    /// The candidate's key.
    pub key: String,
    /// Predicted reduction of the training error, %.
    pub predicted_train_gain_percent: f64,
    /// Predicted reduction of the held-out error, %.
    pub predicted_gain_percent: f64,
    /// Fitted in full.
    pub kept: bool,
    /// Why.
    pub reason: String,
}

/// The linear least-squares step `d` minimising `|r + J d|` and the resulting squared norm
/// (the pseudo-inverse, so that a zero column gets a zero step).
fn linear_step(r: &DVector<f64>, j: &DMatrix<f64>) -> (DVector<f64>, f64) {
    let svd = j.clone().svd(true, true);
    let d = svd
        .solve(&(-r), 1e-12 * svd.singular_values.max().max(1e-300))
        .unwrap_or_else(|_| DVector::zeros(j.ncols()));
    let after = (r + j * &d).norm_squared();
    (d, after)
}

/// Screens every candidate on `problem` (baseline `tops`): sensitivities, predicted gains
/// and the kept set.
pub fn screen(
    problem: &Problem<'_>,
    tops: &[Topology],
    cands: &[Candidate],
    r0_train: &DVector<f64>,
    r0_held: &DVector<f64>,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<Screened>, DiagnosisError> {
    let jobs: Vec<(usize, usize)> = cands
        .iter()
        .enumerate()
        .flat_map(|(i, c)| (0..c.params.len()).map(move |k| (i, k)))
        .collect();
    // One column per parameter: training column, held-out column, simulations, for an
    // effect off at neutral the normalised errors of its best probe, and the columns of the
    // unlogged signals.
    type Unlogged = Vec<(String, DVector<f64>)>;
    type Column = (
        DVector<f64>,
        DVector<f64>,
        usize,
        Option<(f64, f64)>,
        Unlogged,
    );
    let base_unlogged = problem.base_unlogged();
    let cols: Vec<Result<Column, DiagnosisError>> = jobs
        .par_iter()
        .map(|&(i, k)| {
            let c = &cands[i];
            let p = &c.params[k];
            let base: Vec<f64> = c.params.iter().map(start_value).collect();
            let unit = |v: f64| (v - p.lo) / (p.hi - p.lo);
            let u0 = unit(base[k]);
            let probes: Vec<f64> = if off_at_neutral(p) {
                // Off at its neutral value: the best of a short scan of the range.
                [0.1, 0.3, 0.6]
                    .iter()
                    .map(|x| if u0 > 0.5 { 1.0 - x } else { *x })
                    .collect()
            } else {
                vec![if u0 + SCREEN_STEP <= 1.0 {
                    u0 + SCREEN_STEP
                } else {
                    u0 - SCREEN_STEP
                }]
            };
            let mut best: Option<(f64, DVector<f64>, DVector<f64>, Unlogged)> = None;
            let mut runs = 0;
            // The reference of the secant: the baseline, or a start of its own (below).
            let mut own_start: Option<(DVector<f64>, DVector<f64>, Unlogged)> = None;
            if off_at_neutral(p) {
                // The start (the bound) differs from the baseline (neutral outside the
                // bounds): its own residual is the reference of the secant.
                let e = evaluate(problem, tops, c, &base)?;
                runs += 1;
                if let Some(e) = e {
                    own_start = Some((e.train, e.held, e.unlogged));
                }
            }
            for u in probes {
                let mut v = base.clone();
                v[k] = p.lo + u * (p.hi - p.lo);
                let e = evaluate(problem, tops, c, &v)?;
                runs += 1;
                let Some(e) = e else { continue };
                let better = best
                    .as_ref()
                    .is_none_or(|(_, t, _, _)| e.train.norm_squared() < t.norm_squared());
                if better {
                    best = Some((u, e.train, e.held, e.unlogged));
                }
            }
            done();
            let Some((u, rt, rh, ul)) = best else {
                return Ok((
                    DVector::zeros(r0_train.len()),
                    DVector::zeros(r0_held.len()),
                    runs,
                    None,
                    Vec::new(),
                ));
            };
            let probe = off_at_neutral(p).then(|| {
                (
                    rt.norm_squared() / r0_train.norm_squared().max(1e-300),
                    rh.norm_squared() / r0_held.norm_squared().max(1e-300),
                )
            });
            let (s_train, s_held, s_unlogged) = match &own_start {
                Some((t, h, ul)) => (t, h, ul),
                None => (r0_train, r0_held, &base_unlogged),
            };
            let du = u - u0;
            let ul: Unlogged = ul
                .into_iter()
                .filter_map(|(name, v)| {
                    let (_, v0) = s_unlogged.iter().find(|(n, _)| *n == name)?;
                    (v0.len() == v.len()).then(|| (name, (v - v0) / du))
                })
                .collect();
            Ok(((rt - s_train) / du, (rh - s_held) / du, runs, probe, ul))
        })
        .collect();
    type Columns = Vec<(DVector<f64>, DVector<f64>, Unlogged)>;
    let mut per_cand: Vec<Columns> = vec![Vec::new(); cands.len()];
    let mut runs_per = vec![0usize; cands.len()];
    let mut probes: Vec<(f64, f64)> = vec![(f64::INFINITY, f64::INFINITY); cands.len()];
    for ((i, _), col) in jobs.iter().zip(cols) {
        let (t, h, n, probe, ul) = col?;
        per_cand[*i].push((t, h, ul));
        runs_per[*i] += n;
        if let Some((a, b)) = probe {
            probes[*i] = (probes[*i].0.min(a), probes[*i].1.min(b));
        }
    }
    let mut out: Vec<Screened> = per_cand
        .into_iter()
        .enumerate()
        .map(|(i, cols)| {
            let jt = DMatrix::from_columns(&cols.iter().map(|c| c.0.clone()).collect::<Vec<_>>());
            let jh = DMatrix::from_columns(&cols.iter().map(|c| c.1.clone()).collect::<Vec<_>>());
            // An unlogged signal's columns, where every parameter has one.
            let unlogged: Vec<(String, DMatrix<f64>)> = cols
                .first()
                .map(|c| c.2.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>())
                .unwrap_or_default()
                .into_iter()
                .filter_map(|name| {
                    let cs: Option<Vec<DVector<f64>>> = cols
                        .iter()
                        .map(|c| c.2.iter().find(|(n, _)| *n == name).map(|(_, v)| v.clone()))
                        .collect();
                    Some((name, DMatrix::from_columns(&cs?)))
                })
                .collect();
            let (d, _) = linear_step(r0_train, &jt);
            // The step stays inside the bounds: the prediction is of a fit the bounds allow.
            let c = &cands[i];
            let d = DVector::from_iterator(
                d.len(),
                d.iter().zip(&c.params).map(|(x, p)| {
                    let u0 = (start_value(p) - p.lo) / (p.hi - p.lo);
                    x.clamp(-u0, 1.0 - u0)
                }),
            );
            let after = (r0_train + &jt * &d).norm_squared();
            let base_t = r0_train.norm_squared().max(1e-300);
            let base_h = r0_held.norm_squared().max(1e-300);
            let held_after = (r0_held + &jh * &d).norm_squared();
            Screened {
                index: i,
                train: jt,
                held: jh.clone(),
                unlogged,
                // An effect off at neutral is far from linear: its best probe, a real
                // simulation, counts where it predicts more.
                predicted_train: (after / base_t).min(probes[i].0),
                predicted_held: (held_after / base_h).min(probes[i].1),
                kept: false,
                reason: String::new(),
                evaluations: runs_per[i],
            }
        })
        .collect();
    // Keep: a predicted gain of SCREEN_GAIN on either part, or among the SCREEN_KEEP best.
    let mut order: Vec<usize> = (0..out.len()).collect();
    order.sort_by(|&a, &b| out[a].predicted_train.total_cmp(&out[b].predicted_train));
    let gain_of = |s: &Screened| (1.0 - s.predicted_train).max(1.0 - s.predicted_held);
    let best_gain = out.iter().map(gain_of).fold(0.0, f64::max);
    let floor = SCREEN_GAIN.max(SCREEN_RELATIVE * best_gain);
    for (rank, &k) in order.iter().enumerate() {
        let s = &mut out[k];
        let gain_t = 1.0 - s.predicted_train;
        let gain_h = 1.0 - s.predicted_held;
        if gain_t.max(gain_h) >= floor {
            s.kept = true;
            s.reason = format!(
                "a linear fit on the sensitivities lowers the error by {:.1} % (training) and {:.1} % (held out), at least {:.1} % on one",
                100.0 * gain_t,
                100.0 * gain_h,
                100.0 * floor
            );
        } else if rank < SCREEN_KEEP {
            s.kept = true;
            s.reason = format!(
                "among the {SCREEN_KEEP} largest predicted training gains ({:.1} %)",
                100.0 * gain_t
            );
        } else {
            s.reason = format!(
                "a linear fit predicts {:.1} % (training) and {:.1} % (held out), below {:.1} %: not fitted",
                100.0 * gain_t,
                100.0 * gain_h,
                100.0 * floor
            );
        }
    }
    Ok(out)
}

/// The start of a full fit of `variant` (a nested variant of the screened candidate `cand`):
/// the linearised fit on the screening's sensitivities of its parameters, from their start
/// values, clipped to the bounds (values in the order of the variant's parameters).
pub fn linear_start(
    screened: &Screened,
    cand: &Candidate,
    variant: &Candidate,
    r0_train: &DVector<f64>,
) -> Vec<f64> {
    let cols: Vec<usize> = variant
        .params
        .iter()
        .filter_map(|p| cand.params.iter().position(|q| q.key == p.key))
        .collect();
    let starts: Vec<f64> = variant.params.iter().map(start_value).collect();
    if cols.len() != variant.params.len() {
        return starts;
    }
    let j = DMatrix::from_columns(
        &cols
            .iter()
            .map(|&c| screened.train.column(c).into_owned())
            .collect::<Vec<_>>(),
    );
    let (d, _) = linear_step(r0_train, &j);
    variant
        .params
        .iter()
        .zip(&starts)
        .zip(d.iter())
        .map(|((p, v), du)| {
            let du = if du.is_finite() { *du } else { 0.0 };
            (v + du * (p.hi - p.lo)).clamp(p.lo, p.hi)
        })
        .collect()
}

/// The predicted normalised held-out error of `variant` (a nested variant of the screened
/// `cand`) after its linearised fit on the screening's sensitivities.
pub fn predicted_held(
    screened: &Screened,
    cand: &Candidate,
    variant: &Candidate,
    r0_train: &DVector<f64>,
    r0_held: &DVector<f64>,
) -> f64 {
    let cols: Vec<usize> = variant
        .params
        .iter()
        .filter_map(|p| cand.params.iter().position(|q| q.key == p.key))
        .collect();
    let pick = |m: &DMatrix<f64>| {
        DMatrix::from_columns(
            &cols
                .iter()
                .map(|&c| m.column(c).into_owned())
                .collect::<Vec<_>>(),
        )
    };
    let (d, _) = linear_step(r0_train, &pick(&screened.train));
    (r0_held + pick(&screened.held) * d).norm_squared() / r0_held.norm_squared().max(1e-300)
}

/// The predicted reduction (share) of `r` (a training residual, as the one the first cause
/// leaves) by a linearised fit on the screening's sensitivities of a candidate.
pub fn predicted_gain_on(screened: &Screened, r: &DVector<f64>) -> f64 {
    let (_, after) = linear_step(r, &screened.train);
    1.0 - after / r.norm_squared().max(1e-300)
}

/// Orthonormal basis of the non-zero span of `j`'s columns.
fn basis(j: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if j.ncols() == 0 || j.iter().all(|x| *x == 0.0) {
        return None;
    }
    let svd = j.clone().svd(true, false);
    let u = svd.u?;
    let smax = svd.singular_values.max();
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&k| svd.singular_values[k] > 1e-9 * smax)
        .collect();
    Some(DMatrix::from_columns(
        &keep
            .iter()
            .map(|&k| u.column(k).into_owned())
            .collect::<Vec<_>>(),
    ))
}

/// The isolability of candidates on this log.
#[derive(Debug, Clone, Serialize)]
pub struct Isolability {
    /// Candidate keys (rows and columns).
    pub ids: Vec<String>,
    /// Cosine of the smallest angle between the spans of two candidates' sensitivities
    /// (0: independent, 1: the same effect on the compared signals); 0 for a candidate this
    /// log does not excite.
    pub correlation: Vec<Vec<f64>>,
    /// The threshold at or above which two candidates are indistinguishable.
    pub threshold: f64,
    /// Sets of candidates that cannot be told apart on this log (two or more each).
    pub groups: Vec<Vec<String>>,
    /// Per group: the bench's compared signals, simulated by the model but in no log, on
    /// which every two candidates of the group differ (one changes the signal and the other
    /// does not, or their sensitivities on it correlate below the threshold): a log of one
    /// of them would separate the group.
    pub separated_by: Vec<Vec<String>>,
}

/// Share of the larger of two sensitivities on a signal below which the smaller one counts
/// as no effect on it.
pub const NO_EFFECT: f64 = 1e-3;

/// Whether an unlogged signal tells two candidates apart: one changes it and the other does
/// not, or the spans of their sensitivities on it correlate below the threshold.
fn separates(a: &DMatrix<f64>, b: &DMatrix<f64>) -> bool {
    let (na, nb) = (a.norm(), b.norm());
    if !(na.is_finite() && nb.is_finite()) || na.max(nb) == 0.0 {
        return false;
    }
    if na.min(nb) < NO_EFFECT * na.max(nb) {
        return true;
    }
    match (basis(a), basis(b)) {
        (Some(qa), Some(qb)) => {
            let m = qa.transpose() * qb;
            m.svd(false, false).singular_values.max() < ISOLABILITY_THRESHOLD
        }
        _ => false,
    }
}

/// The isolability matrix of the screened candidates (`keys` in the order of `screened`).
pub fn isolability(keys: &[String], screened: &[Screened]) -> Isolability {
    let bases: Vec<Option<DMatrix<f64>>> = screened.par_iter().map(|s| basis(&s.train)).collect();
    let n = screened.len();
    let mut corr = vec![vec![0.0; n]; n];
    for a in 0..n {
        for b in a..n {
            let c = match (&bases[a], &bases[b]) {
                (Some(qa), Some(qb)) => {
                    let m = qa.transpose() * qb;
                    m.svd(false, false).singular_values.max().clamp(0.0, 1.0)
                }
                _ => 0.0,
            };
            let c = if a == b && bases[a].is_some() { 1.0 } else { c };
            corr[a][b] = c;
            corr[b][a] = c;
        }
    }
    // Connected sets over the pairs at or above the threshold.
    let mut group: Vec<usize> = (0..n).collect();
    fn root(g: &mut [usize], mut i: usize) -> usize {
        while g[i] != i {
            g[i] = g[g[i]];
            i = g[i];
        }
        i
    }
    for (a, row) in corr.iter().enumerate() {
        for (b, c) in row.iter().enumerate().skip(a + 1) {
            if *c >= ISOLABILITY_THRESHOLD {
                let (ra, rb) = (root(&mut group, a), root(&mut group, b));
                group[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut groups: Vec<Vec<String>> = Vec::new();
    let mut roots: Vec<usize> = Vec::new();
    for (i, key) in keys.iter().enumerate().take(n) {
        let r = root(&mut group, i);
        match roots.iter().position(|&x| x == r) {
            Some(k) => groups[k].push(key.clone()),
            None => {
                roots.push(r);
                groups.push(vec![key.clone()]);
            }
        }
    }
    groups.retain(|g| g.len() > 1);
    let index = |k: &String| keys.iter().position(|x| x == k);
    let separated_by = groups
        .iter()
        .map(|g| {
            let members: Vec<&Screened> =
                g.iter().filter_map(&index).map(|i| &screened[i]).collect();
            let names: Vec<String> = members
                .first()
                .map(|m| m.unlogged.iter().map(|(n, _)| n.clone()).collect())
                .unwrap_or_default();
            names
                .into_iter()
                .filter(|name| {
                    let js: Option<Vec<&DMatrix<f64>>> = members
                        .iter()
                        .map(|m| m.unlogged.iter().find(|(n, _)| n == name).map(|(_, j)| j))
                        .collect();
                    let Some(js) = js else { return false };
                    (0..js.len()).all(|a| (a + 1..js.len()).all(|b| separates(js[a], js[b])))
                })
                .collect()
        })
        .collect();
    Isolability {
        ids: keys.to_vec(),
        correlation: corr,
        threshold: ISOLABILITY_THRESHOLD,
        groups,
        separated_by,
    }
}
