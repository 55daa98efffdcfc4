//! Calibrating one candidate on the training rows, and the confidence of its parameters.
//!
//! A smooth candidate is fitted by Levenberg-Marquardt (the `levenberg-marquardt` crate) on
//! the weighted residual vector of the training rows, with forward-difference sensitivities
//! in the unit box of its bounds (each parameter mapped to 0..1). The 95 % interval of each
//! parameter comes from the Jacobian at the optimum: `cov = s^2 (J'J)^-1`, with `s^2` the
//! residual variance over an effective sample count that accounts for the residuals'
//! autocorrelation (`m (1 - rho) / (1 + rho)`, rho the lag-1 autocorrelation).
//!
//! A transport delay is quantised by the simulation's time step: its cost is a staircase on
//! whose treads a finite difference is zero. It is fitted by a coarse and a fine scan, the
//! estimate taken at the centre of the plateau it lands on, and its interval is the profile:
//! the values whose training cost lies within the 95 % chi-square margin of the best.

use std::collections::HashMap;
use std::sync::Mutex;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use plant_vehicle_assembly::Topology;
use rayon::prelude::*;

use crate::candidate::{apply, Candidate, SearchParam, Target};
use crate::problem::{Part, Problem, Scored};
use crate::DiagnosisError;

/// Forward-difference step in the unit box of a parameter's bounds.
pub const FD_STEP: f64 = 0.005;

/// Quantile of the standard normal for a two-sided 95 % interval.
const Z95: f64 = 1.959964;

/// Relative reduction of the training error below which Levenberg-Marquardt stops.
const FTOL: f64 = 1e-4;

/// Relative step (in the unit box) below which Levenberg-Marquardt stops: a thousandth of a
/// parameter's range is far inside any interval a log gives.
const XTOL: f64 = 1e-3;

/// Evaluations of the residual vector Levenberg-Marquardt may spend per parameter and one.
const LM_PATIENCE: usize = 5;

/// One calibrated candidate.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The candidate.
    pub cand: Candidate,
    /// Fitted values (in the order of the candidate's parameters).
    pub values: Vec<f64>,
    /// Scores per log with the fit applied.
    pub scored: Vec<Scored>,
    /// Normalised training error.
    pub train_cost: f64,
    /// Normalised held-out error (1 = baseline).
    pub held_cost: f64,
    /// Simulations spent.
    pub evaluations: usize,
    /// 95 % interval per parameter (clipped to its bounds); `None` where the log does not
    /// determine it (a zero sensitivity).
    pub interval: Vec<Option<(f64, f64)>>,
    /// Per parameter: the fit lies on a bound that is not the neutral value.
    pub at_bound: Vec<bool>,
    /// The weighted training residual at the fitted values.
    pub residual: DVector<f64>,
    /// The linearisation at the optimum (training residual and sensitivities per unit of each
    /// parameter's range), for the bootstrap and the check of the intervals.
    pub linear: Option<Linear>,
    /// Per parameter, how its interval was found ([`IntervalMethod`]).
    pub interval_method: Vec<IntervalMethod>,
}

/// How a parameter's 95 % interval was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IntervalMethod {
    /// From the Jacobian at the optimum (the training error is close to quadratic there).
    Jacobian,
    /// Widened from the simulated training error along the linearised profile path, where
    /// the simulated error rises less than the Jacobian predicts by more than a factor of
    /// [`NONLINEAR_RATIO`] (see [`check_intervals`]).
    Profile,
    /// From the scans of a transport delay.
    Scan,
}

/// The factor by which the simulated rise of the training error at an end of a Jacobian
/// interval may fall short of the rise the linearisation predicts before that end is found
/// from the simulation instead.
pub const NONLINEAR_RATIO: f64 = 2.0;

/// A fit's residual and Jacobian at its optimum (training rows, unit box).
#[derive(Debug, Clone)]
pub struct Linear {
    /// Weighted residual.
    pub r: DVector<f64>,
    /// Sensitivity per parameter (columns).
    pub j: DMatrix<f64>,
}

fn unit_to_value(p: &SearchParam, u: f64) -> f64 {
    p.lo + u.clamp(0.0, 1.0) * (p.hi - p.lo)
}

fn value_to_unit(p: &SearchParam, v: f64) -> f64 {
    ((v - p.lo) / (p.hi - p.lo)).clamp(0.0, 1.0)
}

/// The start value of a parameter: the neutral value, or for an extension whose neutral
/// value means "off" outside its bounds (a torque slew rate of infinity), the bound nearest
/// to it.
pub fn start_value(p: &SearchParam) -> f64 {
    if p.neutral < p.lo {
        p.lo
    } else if p.neutral > p.hi {
        p.hi
    } else {
        p.neutral
    }
}

/// Whether a parameter is off at its neutral value (outside its bounds): no sensitivity at
/// the start, so it is scanned first.
pub fn off_at_neutral(p: &SearchParam) -> bool {
    p.neutral < p.lo || p.neutral > p.hi
}

/// Whether a candidate is fitted by scanning (a transport delay).
pub fn scanned(cand: &Candidate) -> bool {
    matches!(cand.target, Target::Delay { .. })
}

/// A simulation of a candidate at given values: residuals of both parts and scores.
#[derive(Clone)]
pub struct Eval {
    /// Training residual vector.
    pub train: DVector<f64>,
    /// Held-out residual vector.
    pub held: DVector<f64>,
    /// Scores per log.
    pub scored: Vec<Scored>,
    /// Normalised training error.
    pub train_cost: f64,
    /// The bench's compared signals no log has, simulated ([`Problem::unlogged`]).
    pub unlogged: Vec<(String, DVector<f64>)>,
}

/// Evaluates `cand` at `values` on top of `tops` (one topology per log); `None` when the
/// simulation fails (the fit treats it as infinitely bad).
pub fn evaluate(
    problem: &Problem<'_>,
    tops: &[Topology],
    cand: &Candidate,
    values: &[f64],
) -> Result<Option<Eval>, DiagnosisError> {
    let applied: Vec<Topology> = tops
        .iter()
        .map(|t| apply(t, cand, values))
        .collect::<Result<_, _>>()?;
    let Ok(runs) = problem.run(&applied) else {
        return Ok(None);
    };
    let scored = problem.score(&runs);
    let train_cost = problem.cost(&scored, Part::Train);
    Ok(Some(Eval {
        train: problem.residuals(&runs, Part::Train),
        held: problem.residuals(&runs, Part::Held),
        unlogged: problem.unlogged(&runs),
        scored,
        train_cost,
    }))
}

/// Cached evaluations of one fit in the unit box: full runs (both parts, scores) and runs
/// for the training rows alone ([`Problem::train_only`]), which is all a search needs.
struct Evaluator<'p, 'a> {
    problem: &'p Problem<'a>,
    tops: &'p [Topology],
    cand: &'p Candidate,
    cache: Mutex<HashMap<Vec<u64>, Option<Eval>>>,
    train_cache: Mutex<HashMap<Vec<u64>, Option<TrainEval>>>,
    count: Mutex<usize>,
    error: Mutex<Option<DiagnosisError>>,
}

/// A training residual vector and its normalised error.
type TrainEval = (DVector<f64>, f64);

/// Entries an evaluator's cache keeps before it starts again.
const CACHE_LEN: usize = 16;

/// Keeps `value` at `key` in `cache` (emptied first when full).
fn remember<T: Clone>(cache: &Mutex<HashMap<Vec<u64>, T>>, key: Vec<u64>, value: &T) {
    if let Ok(mut c) = cache.lock() {
        if c.len() > CACHE_LEN {
            c.clear();
        }
        c.insert(key, value.clone());
    }
}

impl Evaluator<'_, '_> {
    fn new<'p, 'a>(
        problem: &'p Problem<'a>,
        tops: &'p [Topology],
        cand: &'p Candidate,
    ) -> Evaluator<'p, 'a> {
        Evaluator {
            problem,
            tops,
            cand,
            cache: Mutex::new(HashMap::new()),
            train_cache: Mutex::new(HashMap::new()),
            count: Mutex::new(0),
            error: Mutex::new(None),
        }
    }

    fn values(&self, u: &[f64]) -> Vec<f64> {
        self.cand
            .params
            .iter()
            .zip(u)
            .map(|(p, x)| unit_to_value(p, *x))
            .collect()
    }

    fn key(u: &[f64]) -> Vec<u64> {
        u.iter().map(|x| x.clamp(0.0, 1.0).to_bits()).collect()
    }

    fn note_error(&self, e: DiagnosisError) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(e);
        }
    }

    fn counted(&self) {
        if let Ok(mut n) = self.count.lock() {
            *n += 1;
        }
    }

    /// The full evaluation at `u`.
    fn at(&self, u: &[f64]) -> Option<Eval> {
        let key = Self::key(u);
        if let Some(e) = self.cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return e;
        }
        let r = match evaluate(self.problem, self.tops, self.cand, &self.values(u)) {
            Ok(e) => e,
            Err(e) => {
                self.note_error(e);
                None
            }
        };
        self.counted();
        remember(&self.cache, key, &r);
        r
    }

    /// The training residual vector and normalised training error at `u` (a full
    /// evaluation's when there is one).
    fn train(&self, u: &[f64]) -> Option<TrainEval> {
        let key = Self::key(u);
        if let Some(e) = self.cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return e.map(|e| (e.train, e.train_cost));
        }
        if let Some(e) = self
            .train_cache
            .lock()
            .ok()
            .and_then(|c| c.get(&key).cloned())
        {
            return e;
        }
        let applied: Result<Vec<Topology>, _> = self
            .tops
            .iter()
            .map(|t| apply(t, self.cand, &self.values(u)))
            .collect();
        let r = match applied {
            Ok(applied) => self.problem.train_only(&applied).ok(),
            Err(e) => {
                self.note_error(e);
                None
            }
        };
        self.counted();
        remember(&self.train_cache, key, &r);
        r
    }

    fn cost(&self, u: &[f64]) -> f64 {
        self.train(u).map(|e| e.1).unwrap_or(f64::INFINITY)
    }

    /// Forward-difference sensitivities of the training residual at `u` (columns per unit of
    /// each parameter's range), the step growing where the residual does not move (a
    /// plateau of a closed-loop event); `None` when `u` itself fails.
    fn jacobian(&self, u: &[f64]) -> Option<DMatrix<f64>> {
        let r0 = self.train(u)?.0;
        let cols: Vec<Option<DVector<f64>>> = (0..u.len())
            .into_par_iter()
            .map(|k| {
                let mut h = FD_STEP;
                for _ in 0..3 {
                    let mut v = u.to_vec();
                    let step = if v[k] + h <= 1.0 { h } else { -h };
                    v[k] += step;
                    let r = self.train(&v)?.0;
                    let col = (r - &r0) / step;
                    if col.iter().any(|x| *x != 0.0) {
                        return Some(col);
                    }
                    h *= 4.0;
                }
                Some(DVector::zeros(r0.len()))
            })
            .collect();
        let cols: Vec<DVector<f64>> = cols.into_iter().collect::<Option<_>>()?;
        Some(DMatrix::from_columns(&cols))
    }

    fn count(&self) -> usize {
        self.count.lock().map(|n| *n).unwrap_or(0)
    }
}

/// The least-squares problem Levenberg-Marquardt sees: the unit box, clamped.
struct Lsq<'e, 'p, 'a> {
    ev: &'e Evaluator<'p, 'a>,
    u: DVector<f64>,
    fail_len: usize,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Lsq<'_, '_, '_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.u = x.map(|v| v.clamp(0.0, 1.0));
    }

    fn params(&self) -> DVector<f64> {
        self.u.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let u: Vec<f64> = self.u.iter().copied().collect();
        // A failed simulation is a point far worse than any other, not the end of the fit.
        Some(
            self.ev
                .train(&u)
                .map(|e| e.0)
                .unwrap_or_else(|| DVector::from_element(self.fail_len, 1e3)),
        )
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let u: Vec<f64> = self.u.iter().copied().collect();
        self.ev.jacobian(&u)
    }
}

/// Calibrates `cand` on the training rows of `problem`, on top of `tops` (the baseline
/// topologies, or the baseline with causes already accepted).
pub fn fit(
    problem: &Problem<'_>,
    tops: &[Topology],
    cand: &Candidate,
    linear: bool,
) -> Result<Fitted, DiagnosisError> {
    fit_from(problem, tops, cand, None, linear)
}

/// [`fit`] for judging a candidate rather than reporting it: a scanned candidate keeps the
/// best point of its scans, without the search for the centre of the plateau there (the
/// training error is the same on the whole plateau; only the reported value and its
/// interval need the centre).
pub fn fit_to_judge(
    problem: &Problem<'_>,
    tops: &[Topology],
    cand: &Candidate,
) -> Result<Fitted, DiagnosisError> {
    fit_with(problem, tops, cand, None, false, false)
}

/// [`fit`] started from `start` (values in the order of the candidate's parameters), for a
/// refit near a known point. `linear` keeps the linearisation at the optimum.
pub fn fit_from(
    problem: &Problem<'_>,
    tops: &[Topology],
    cand: &Candidate,
    start: Option<&[f64]>,
    linear: bool,
) -> Result<Fitted, DiagnosisError> {
    fit_with(problem, tops, cand, start, linear, true)
}

/// [`fit_from`]; `centre` finds the centre of a scanned candidate's plateau.
fn fit_with(
    problem: &Problem<'_>,
    tops: &[Topology],
    cand: &Candidate,
    start: Option<&[f64]>,
    linear: bool,
    centre: bool,
) -> Result<Fitted, DiagnosisError> {
    let ev = Evaluator::new(problem, tops, cand);
    let ps = &cand.params;
    let neutral: Vec<f64> = ps
        .iter()
        .map(|p| value_to_unit(p, start_value(p)))
        .collect();
    let mut u0: Vec<f64> = match start {
        Some(s) if s.len() == ps.len() => ps
            .iter()
            .zip(s)
            .map(|(p, v)| value_to_unit(p, *v))
            .collect(),
        _ => neutral.clone(),
    };
    // A suggested start that is worse than the neutral point is not taken (a linearised
    // guess far from the optimum of a nonlinear effect).
    if start.is_some() && !scanned(cand) && ev.cost(&neutral) < ev.cost(&u0) {
        u0 = neutral.clone();
    }
    let (u, profile) = if scanned(cand) && ps.len() == 1 {
        let (x, profile) = scan_fit(&ev, centre);
        (vec![x], Some(profile))
    } else {
        {
            // An effect off at its neutral value has no slope there: a coarse scan of its
            // range finds the basin first.
            for (k, p) in ps.iter().enumerate() {
                if off_at_neutral(p) {
                    let mut best = (u0[k], ev.cost(&u0));
                    for x in [0.05, 0.15, 0.3, 0.5, 0.75] {
                        let mut v = u0.clone();
                        v[k] = x;
                        let c = ev.cost(&v);
                        if c < best.1 {
                            best = (x, c);
                        }
                    }
                    u0[k] = best.0;
                }
            }
        }
        let fail_len = problem.residual_len(Part::Train);
        let lsq = Lsq {
            ev: &ev,
            u: DVector::from_vec(u0.clone()),
            fail_len,
        };
        let (lsq, _report) = LevenbergMarquardt::new()
            .with_patience(LM_PATIENCE)
            .with_ftol(FTOL)
            .with_xtol(XTOL)
            .with_gtol(1e-10)
            .with_stepbound(1.0)
            .minimize(lsq);
        let mut u: Vec<f64> = lsq.u.iter().copied().collect();
        // Levenberg-Marquardt only accepts improvements; the start may still be the best
        // point seen when the residual jumps (closed-loop events).
        if ev.cost(&u0) < ev.cost(&u) {
            u = u0.clone();
        }
        (u, None)
    };
    if let Some(e) = ev.error.lock().ok().and_then(|mut e| e.take()) {
        return Err(e);
    }
    let values = ev.values(&u);
    let at = ev.at(&u).ok_or_else(|| DiagnosisError::Calibration {
        id: cand.id.clone(),
        message: format!("the simulation fails at the fitted values {values:?}"),
    })?;
    let held_cost = problem.cost(&at.scored, Part::Held);
    let at_bound: Vec<bool> = ps
        .iter()
        .zip(&u)
        .map(|(p, x)| {
            let edge = *x <= 1e-3 || *x >= 1.0 - 1e-3;
            let neutral_there = (value_to_unit(p, p.neutral) - x).abs() <= 1e-3;
            edge && !neutral_there
        })
        .collect();
    let (interval, lin) = match profile {
        Some(profile) => (vec![profile_interval(&profile, ps, &at.train)], None),
        None => {
            let j = ev.jacobian(&u);
            let interval = match &j {
                Some(j) => jacobian_intervals(&at.train, j, &u, ps, problem.train_blocks()),
                None => vec![None; ps.len()],
            };
            let lin = if linear {
                j.map(|j| Linear {
                    r: at.train.clone(),
                    j,
                })
            } else {
                None
            };
            (interval, lin)
        }
    };
    let method = if scanned(cand) {
        IntervalMethod::Scan
    } else {
        IntervalMethod::Jacobian
    };
    Ok(Fitted {
        cand: cand.clone(),
        values,
        train_cost: at.train_cost,
        held_cost,
        scored: at.scored,
        residual: at.train,
        evaluations: ev.count(),
        interval_method: vec![method; interval.len()],
        interval,
        at_bound,
        linear: lin,
    })
}

/// Checks the Jacobian intervals of `f` (fitted with its linearisation kept) against the
/// simulation: along each parameter's linearised profile path (the others moving as the
/// linearisation re-optimises them), the training error at the interval's ends should rise
/// by `h^2 / (J^T J)^-1_kk` for the half-width `h`, as the linearisation predicts. Where the
/// simulated rise on a side is smaller than that by more than
/// [`NONLINEAR_RATIO`], the end on that side moves out to where the simulated error does
/// rise by that much (or to the bound), and the interval is marked
/// [`IntervalMethod::Profile`]. An interval is only widened, never narrowed: a closed-loop
/// event (an engine start a step earlier) can raise the error in a step that says nothing
/// about the parameter.
pub fn check_intervals(
    problem: &Problem<'_>,
    tops: &[Topology],
    f: &mut Fitted,
) -> Result<(), DiagnosisError> {
    let Some(lin) = &f.linear else {
        return Ok(());
    };
    let Some((halves, inv)) = interval_halves(&lin.r, &lin.j, problem.train_blocks()) else {
        return Ok(());
    };
    let c0 = lin.r.norm_squared();
    let ps = &f.cand.params;
    let p = ps.len();
    let u: Vec<f64> = ps
        .iter()
        .zip(&f.values)
        .map(|(q, v)| value_to_unit(q, *v))
        .collect();
    let ev = Evaluator::new(problem, tops, &f.cand);
    let point = |k: usize, t: f64| -> (Vec<f64>, bool) {
        // Along the path with the step of parameter k set to t (unit of range): the others
        // follow column k of the inverse. Clamped to the box; `true` when clamped.
        let scale = t / inv[(k, k)];
        let mut clamped = false;
        let v: Vec<f64> = (0..p)
            .map(|i| {
                let x = u[i] + scale * inv[(i, k)];
                if !(0.0..=1.0).contains(&x) {
                    clamped = true;
                }
                x.clamp(0.0, 1.0)
            })
            .collect();
        (v, clamped)
    };
    for k in 0..p {
        if f.interval[k].is_none() || f.interval_method[k] != IntervalMethod::Jacobian {
            continue;
        }
        let Some(half) = halves[k].filter(|h| *h > 0.0 && h.is_finite()) else {
            continue;
        };
        // The rise of the training error the linearisation predicts at the interval's ends
        // along this path.
        let rise = half * half / inv[(k, k)];
        if !(rise > 0.0 && rise.is_finite()) {
            continue;
        }
        let sides: Vec<(f64, f64, bool)> = [-1.0, 1.0]
            .par_iter()
            .map(|&sign| {
                let (v, clamped) = point(k, sign * half);
                (sign, ev.cost(&v) - c0, clamped)
            })
            .collect();
        let flat = |r: f64, clamped: bool| r < rise / NONLINEAR_RATIO && !clamped;
        if !sides.iter().any(|&(_, r, clamped)| flat(r, clamped)) {
            continue;
        }
        let ends: Vec<f64> = sides
            .par_iter()
            .map(|&(sign, r_half, clamped)| {
                if !flat(r_half, clamped) {
                    return unit_to_value(&ps[k], point(k, sign * half).0[k]);
                }
                // Bracket the step where the rise reaches `rise` beyond `half` (to the
                // bound), then bisect the bracket.
                let (mut lo, mut hi) = (half, 2.0 * half);
                let mut at_edge = false;
                loop {
                    let (v, clamped) = point(k, sign * hi);
                    if ev.cost(&v) - c0 >= rise {
                        break;
                    }
                    if clamped || hi > 1.0 {
                        at_edge = true;
                        break;
                    }
                    lo = hi;
                    hi *= 2.0;
                }
                if !at_edge {
                    for _ in 0..5 {
                        let mid = 0.5 * (lo + hi);
                        let (v, _) = point(k, sign * mid);
                        if ev.cost(&v) - c0 < rise {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                }
                let t = if at_edge { hi } else { 0.5 * (lo + hi) };
                unit_to_value(&ps[k], point(k, sign * t).0[k])
            })
            .collect();
        f.interval[k] = Some((ends[0].min(ends[1]), ends[0].max(ends[1])));
        f.interval_method[k] = IntervalMethod::Profile;
    }
    if let Some(e) = ev.error.lock().ok().and_then(|mut e| e.take()) {
        return Err(e);
    }
    f.evaluations += ev.count();
    Ok(())
}

/// The effective number of independent residuals of `r` (non-zero entries), from the lag-1
/// autocorrelation of consecutive entries.
pub fn effective_count(r: &DVector<f64>) -> f64 {
    let v: Vec<f64> = r.iter().copied().filter(|x| *x != 0.0).collect();
    let m = v.len();
    if m < 3 {
        return m as f64;
    }
    let mean = v.iter().sum::<f64>() / m as f64;
    let var: f64 = v.iter().map(|x| (x - mean).powi(2)).sum();
    let cov: f64 = v.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum();
    let rho = if var > 0.0 {
        (cov / var).clamp(0.0, 0.999)
    } else {
        0.0
    };
    (m as f64 * (1.0 - rho) / (1.0 + rho)).max(1.0)
}

/// The two-sided 97.5 % quantile of Student's t with `df` degrees of freedom (a Cornish-Fisher
/// expansion about the normal quantile; within 0.002 of the exact value from 10 degrees of
/// freedom up).
fn t975(df: f64) -> f64 {
    let z = Z95;
    let df = df.max(1.0);
    z + (z.powi(3) + z) / (4.0 * df)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * df * df)
}

/// The covariance of fitted parameters (unit box) and the inverse of `J^T J`: a sandwich
/// `(J^T J)^-1 M (J^T J)^-1` whose middle `M` sums the outer products of the blocks' gradients
/// `J_b^T r_b` (`blocks`: each residual's block of contiguous rows), so that residuals
/// correlated in time, or larger in one part of a log than in another, widen the interval as
/// they should; and the number of blocks that carry a gradient.
fn sandwich(
    r: &DVector<f64>,
    j: &DMatrix<f64>,
    blocks: &[usize],
) -> Option<(DMatrix<f64>, DMatrix<f64>, usize)> {
    let p = j.ncols();
    let inv = (j.transpose() * j).try_inverse()?;
    let nb = blocks.iter().copied().max().map_or(0, |m| m + 1);
    if blocks.len() != r.len() || nb == 0 {
        return None;
    }
    let mut g = DMatrix::<f64>::zeros(nb, p);
    for (e, &b) in blocks.iter().enumerate() {
        if r[e] != 0.0 {
            for k in 0..p {
                g[(b, k)] += r[e] * j[(e, k)];
            }
        }
    }
    let used = (0..nb)
        .filter(|&b| g.row(b).iter().any(|x| *x != 0.0))
        .count();
    if used < 2 {
        return None;
    }
    let meat = g.transpose() * &g * (used as f64 / (used as f64 - 1.0));
    let cov = &inv * meat * &inv;
    Some((cov, inv, used))
}

/// Half-widths (unit box) of each parameter's 95 % interval from [`sandwich`], with Student's
/// t on one degree of freedom less than the blocks; and the inverse of `J^T J`.
fn interval_halves(
    r: &DVector<f64>,
    j: &DMatrix<f64>,
    blocks: &[usize],
) -> Option<(Vec<Option<f64>>, DMatrix<f64>)> {
    let (cov, inv, used) = sandwich(r, j, blocks)?;
    let t = t975(used as f64 - 1.0);
    let halves = (0..j.ncols())
        .map(|k| {
            let var = cov[(k, k)];
            (var.is_finite() && var >= 0.0).then(|| t * var.sqrt())
        })
        .collect();
    Some((halves, inv))
}

fn jacobian_intervals(
    r: &DVector<f64>,
    j: &DMatrix<f64>,
    u: &[f64],
    ps: &[SearchParam],
    blocks: &[usize],
) -> Vec<Option<(f64, f64)>> {
    let Some((halves, _)) = interval_halves(r, j, blocks) else {
        return vec![None; ps.len()];
    };
    halves
        .iter()
        .enumerate()
        .map(|(k, h)| {
            let half = (*h)?;
            let (a, b) = (
                unit_to_value(&ps[k], u[k] - half),
                unit_to_value(&ps[k], u[k] + half),
            );
            Some((a.min(b), a.max(b)))
        })
        .collect()
}

/// The interval of a scanned parameter: the values whose training cost stays within the 95 %
/// margin of the best (`cost <= best (1 + 3.84 / dof)`), out to the first scanned value
/// beyond it on each side.
fn profile_interval(
    profile: &[(f64, f64)],
    ps: &[SearchParam],
    r: &DVector<f64>,
) -> Option<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = profile
        .iter()
        .copied()
        .filter(|p| p.1.is_finite())
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts.dedup_by(|a, b| a.0 == b.0);
    let best = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        return None;
    }
    let dof = (effective_count(r) - 1.0).max(1.0);
    let limit = best * (1.0 + 3.841 / dof);
    let inside: Vec<usize> = (0..pts.len()).filter(|&i| pts[i].1 <= limit).collect();
    let (&first, &last) = (inside.first()?, inside.last()?);
    let lo = if first > 0 {
        pts[first - 1].0
    } else {
        pts[first].0
    };
    let hi = if last + 1 < pts.len() {
        pts[last + 1].0
    } else {
        pts[last].0
    };
    let p = &ps[0];
    Some((unit_to_value(p, lo), unit_to_value(p, hi)))
}

/// Fits a scanned one-parameter candidate: a coarse scan of the unit box, a fine scan of the
/// bracket around its best point (the right step of a staircase), then the centre of the
/// plateau there (with `centre`; else the best point scanned). Returns the unit value and the
/// profile scanned.
fn scan_fit(ev: &Evaluator<'_, '_>, centre: bool) -> (f64, Vec<(f64, f64)>) {
    let scan = |a: f64, b: f64, n: usize| -> Vec<(f64, f64)> {
        let xs: Vec<f64> = (0..=n).map(|k| a + (b - a) * k as f64 / n as f64).collect();
        xs.par_iter().map(|&x| (x, ev.cost(&[x]))).collect()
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
    let coarse = scan(0.0, 1.0, 8);
    let k = argmin(&coarse);
    let mut profile = coarse.clone();
    // Stop early: no point of the range lowers the training error by a percent.
    if coarse[k].1
        > 0.99
            * ev.cost(&[value_to_unit(
                &ev.cand.params[0],
                start_value(&ev.cand.params[0]),
            )])
    {
        return (coarse[k].0, profile);
    }
    let (a, b) = (
        coarse[k.saturating_sub(1)].0,
        coarse[(k + 1).min(coarse.len() - 1)].0,
    );
    let fine = scan(a, b, 8);
    profile.extend_from_slice(&fine);
    let kf = argmin(&fine);
    let (x_best, c_best) = if fine[kf].1 < coarse[k].1 {
        fine[kf]
    } else {
        coarse[k]
    };
    if !centre {
        return (x_best, profile);
    }
    let (x, pts) = plateau_centre(&|x| ev.cost(&[x]), x_best, c_best, 0.0, 1.0);
    profile.extend(pts);
    (x, profile)
}

/// The centre of the interval around `x` (within `lo..hi`) where `f` equals `c` (a plateau
/// of a cost that the simulation's time step quantises), and the points evaluated. Without a
/// plateau, `x`.
fn plateau_centre(
    f: &dyn Fn(f64) -> f64,
    x: f64,
    c: f64,
    lo: f64,
    hi: f64,
) -> (f64, Vec<(f64, f64)>) {
    let same = |v: f64| (v - c).abs() <= 1e-12 * c.abs().max(1e-300);
    let d0 = 1e-3 * (hi - lo);
    let mut pts = Vec::new();
    let mut edge = |dir: f64| -> f64 {
        // Inside: the farthest point known on the plateau; outside: the nearest known off it.
        let limit = if dir > 0.0 { hi } else { lo };
        let mut inside = x;
        let mut d = d0;
        let mut outside = None;
        for k in 0..8 {
            let y = (x + dir * d).clamp(lo, hi);
            let fy = f(y);
            pts.push((y, fy));
            if same(fy) {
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
        for _ in 0..5 {
            let m = 0.5 * (inside + out);
            let fm = f(m);
            pts.push((m, fm));
            if same(fm) {
                inside = m;
            } else {
                out = m;
            }
        }
        0.5 * (inside + out)
    };
    let right = edge(1.0);
    let left = edge(-1.0);
    (0.5 * (left + right), pts)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gaussian samples from a seeded splitmix64 (Box-Muller).
    fn gauss(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let (a, b) = (next().max(1e-300), next());
                (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
            })
            .collect()
    }

    #[test]
    fn t_quantile() {
        assert!((t975(19.0) - 2.093).abs() < 0.003, "{}", t975(19.0));
        assert!((t975(10.0) - 2.228).abs() < 0.005, "{}", t975(10.0));
        assert!((t975(1e9) - 1.95996).abs() < 1e-4);
    }

    /// A straight line through white noise: the block sandwich agrees with the classical
    /// `s^2 (J'J)^-1` to sampling error. The same line through noise that is correlated over
    /// a block's length (a slow random wander): the sandwich is several times wider than the
    /// classical variance, which treats every residual as independent.
    #[test]
    fn sandwich_widens_for_correlated_residuals() {
        let m = 4000;
        let blocks: Vec<usize> = (0..m).map(|i| i * 20 / m).collect();
        let x: Vec<f64> = (0..m).map(|i| i as f64 / m as f64 - 0.5).collect();
        let j = DMatrix::from_fn(m, 2, |i, k| if k == 0 { 1.0 } else { x[i] });
        let classical = |r: &DVector<f64>| {
            let s2 = r.norm_squared() / (m as f64 - 2.0);
            (j.transpose() * &j).try_inverse().expect("inverse") * s2
        };
        let mut ratios = Vec::new();
        for seed in 0..8 {
            let r = DVector::from_vec(gauss(m, seed));
            // Residual at the optimum: orthogonal to the columns.
            let r =
                &r - &j * (j.transpose() * &j).try_inverse().expect("inv") * (j.transpose() * &r);
            let (cov, _, used) = sandwich(&r, &j, &blocks).expect("sandwich");
            assert_eq!(used, 20);
            ratios.push(cov[(1, 1)] / classical(&r)[(1, 1)]);
        }
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        assert!(
            (0.6..1.5).contains(&mean),
            "white noise: ratio {mean} ({ratios:?})"
        );

        // Correlated: an AR(1) process with a time constant of 200 samples.
        let e = gauss(m, 99);
        let mut v = vec![0.0; m];
        for i in 1..m {
            v[i] = 0.995 * v[i - 1] + e[i];
        }
        let r = DVector::from_vec(v);
        let r = &r - &j * (j.transpose() * &j).try_inverse().expect("inv") * (j.transpose() * &r);
        let (cov, _, _) = sandwich(&r, &j, &blocks).expect("sandwich");
        let ratio = cov[(1, 1)] / classical(&r)[(1, 1)];
        assert!(ratio > 5.0, "correlated noise: ratio {ratio}");
    }
}
