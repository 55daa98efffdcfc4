//! Nonlinear least-squares fit of the RC branches to one pulse and its relaxation.
//!
//! Model over the window (sample 0 = the last rest sample before the pulse edge):
//!
//! ```text
//! v_k = v0 - k_ocv * q_k - R0 * i_k - sum_j V_j,k
//! V_j,k = V_j,k-1 * exp(-dt/tau_j) + R_j * i_mid * (1 - exp(-dt/tau_j)),  V_j,0 = 0
//! ```
//!
//! with `i` positive = discharge (A), `q_k` the charge discharged since sample 0 (Ah),
//! `i_mid = (i_k-1 + i_k) / 2` the current held over the step, `R0` fixed (from the edges),
//! `k_ocv = -dOCV/dq` fixed (from the OCV curve, V/Ah) and `v0` (the open-circuit voltage at
//! the pulse start), `R_j`, `tau_j` fitted with Levenberg-Marquardt. Resistances and time
//! constants are fitted as logarithms, which keeps them positive.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

/// One pulse window, ready for fitting.
#[derive(Debug, Clone)]
pub(crate) struct Window {
    /// Time from the window start, s.
    pub t: Vec<f64>,
    /// Current, A, positive = discharge.
    pub i: Vec<f64>,
    /// Terminal voltage, V.
    pub v: Vec<f64>,
    /// Discharged charge since the window start, Ah.
    pub q: Vec<f64>,
    /// Residual weight of each sample (sqrt of its share of the window).
    pub w: Vec<f64>,
}

/// Result of one fit.
#[derive(Debug, Clone)]
pub(crate) struct RcFit {
    /// Open-circuit voltage at the window start, V.
    #[allow(dead_code)]
    pub v0: f64,
    /// Branch resistances, ohm, ordered by increasing time constant.
    pub r: Vec<f64>,
    /// Branch time constants, s, increasing.
    pub tau: Vec<f64>,
    /// Unweighted RMSE of the fitted window, V.
    pub rmse_v: f64,
    /// Weighted RMSE (the fit's objective, weights of mean square 1), V.
    pub wrmse_v: f64,
    /// Series resistance: fitted, or the fixed value given, ohm.
    pub r0: f64,
}

const LN_TAU_MIN: f64 = -3.0; // 0.05 s
const LN_TAU_MAX: f64 = 9.9; // ~20000 s
const LN_R_MIN: f64 = -16.0; // ~1e-7 ohm
const LN_R_MAX: f64 = 2.3; // 10 ohm

/// Predicted voltages for parameters `x = [v0, ln R1, ln tau1, (ln R2, ln tau2, (ln R3,
/// ln tau3)), (ln R0)]`
/// (an even length: R0 is fitted, the last entry; else `r0` is used).
pub(crate) fn predict(w: &Window, r0: f64, k_ocv: f64, x: &[f64], out: &mut Vec<f64>) {
    out.clear();
    let nb = (x.len() - 1) / 2;
    let r0 = if x.len() % 2 == 0 {
        x[x.len() - 1].clamp(LN_R_MIN, LN_R_MAX).exp()
    } else {
        r0
    };
    let mut r = [0.0; 3];
    let mut tau = [1.0; 3];
    for j in 0..nb {
        r[j] = x[1 + 2 * j].clamp(LN_R_MIN, LN_R_MAX).exp();
        tau[j] = x[2 + 2 * j].clamp(LN_TAU_MIN, LN_TAU_MAX).exp();
    }
    let mut vb = [0.0; 3];
    for k in 0..w.t.len() {
        if k > 0 {
            let dt = w.t[k] - w.t[k - 1];
            let im = 0.5 * (w.i[k - 1] + w.i[k]);
            for j in 0..nb {
                let a = (-dt / tau[j]).exp();
                vb[j] = vb[j] * a + r[j] * im * (1.0 - a);
            }
        }
        let pol: f64 = vb[..nb].iter().sum();
        out.push(x[0] - k_ocv * w.q[k] - r0 * w.i[k] - pol);
    }
}

struct Problem<'a> {
    w: &'a Window,
    r0: f64,
    k_ocv: f64,
    x: DVector<f64>,
    res: DVector<f64>,
    buf: Vec<f64>,
}

impl Problem<'_> {
    fn residuals_of(&mut self, x: &[f64]) -> DVector<f64> {
        let mut buf = std::mem::take(&mut self.buf);
        predict(self.w, self.r0, self.k_ocv, x, &mut buf);
        let r = DVector::from_iterator(
            buf.len(),
            buf.iter()
                .zip(&self.w.v)
                .zip(&self.w.w)
                .map(|((p, m), wt)| wt * (p - m)),
        );
        self.buf = buf;
        r
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x = x.clone();
        let xs: Vec<f64> = x.iter().copied().collect();
        self.res = self.residuals_of(&xs);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        if self.res.iter().all(|v| v.is_finite()) {
            Some(self.res.clone())
        } else {
            None
        }
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // Central finite differences (the model is cheap: one pass over the window).
        let n = self.x.len();
        let m = self.res.len();
        let mut jac = DMatrix::zeros(m, n);
        let mut me = Problem {
            w: self.w,
            r0: self.r0,
            k_ocv: self.k_ocv,
            x: self.x.clone(),
            res: DVector::zeros(0),
            buf: Vec::new(),
        };
        let base: Vec<f64> = self.x.iter().copied().collect();
        for p in 0..n {
            let h = if p == 0 {
                1e-5
            } else {
                1e-5 * (1.0 + base[p].abs())
            };
            let mut xp = base.clone();
            xp[p] += h;
            let rp = me.residuals_of(&xp);
            xp[p] -= 2.0 * h;
            let rm = me.residuals_of(&xp);
            for k in 0..m {
                jac[(k, p)] = (rp[k] - rm[k]) / (2.0 * h);
            }
        }
        if jac.iter().all(|v| v.is_finite()) {
            Some(jac)
        } else {
            None
        }
    }
}

fn sse(w: &Window, r0: f64, k_ocv: f64, x: &[f64]) -> f64 {
    let mut buf = Vec::with_capacity(w.t.len());
    predict(w, r0, k_ocv, x, &mut buf);
    buf.iter()
        .zip(&w.v)
        .zip(&w.w)
        .map(|((p, m), wt)| (wt * (p - m)).powi(2))
        .sum()
}

/// Fits `n_branches` (1 to 3) RC branches to the window. `i_pulse` is the mean pulse current
/// (A) and `t_pulse` its duration (s), used for the starting values only. `r0` is fixed, or
/// with `fit_r0` the starting value of a fitted R0.
pub(crate) fn fit_rc(
    w: &Window,
    r0: f64,
    k_ocv: f64,
    n_branches: usize,
    i_pulse: f64,
    t_pulse: f64,
    fit_r0: bool,
) -> Option<RcFit> {
    let v0 = w.v[0];
    let n = w.v.len();
    // Total polarisation recovered during the relaxation, as a scale for the resistances.
    let recov = (w.v[n - 1]
        - w.v
            .iter()
            .rev()
            .take(n / 2)
            .fold(f64::INFINITY, |a, b| a.min(*b)))
    .abs();
    let r_scale = (recov / i_pulse.abs().max(1e-6)).max(1e-4);
    let starts: Vec<Vec<f64>> = if n_branches == 1 {
        [3.0, 15.0, 60.0, 200.0]
            .iter()
            .map(|&tau: &f64| vec![tau])
            .collect()
    } else if n_branches == 2 {
        [[0.7, 15.0], [2.0, 40.0], [5.0, 150.0], [1.0, 400.0]]
            .iter()
            .map(|p| p.to_vec())
            .collect()
    } else {
        [
            [0.5, 15.0, 200.0],
            [1.0, 40.0, 500.0],
            [2.0, 60.0, 1000.0],
            [0.7, 20.0, 400.0],
        ]
        .iter()
        .map(|p| p.to_vec())
        .collect()
    };
    let lm = LevenbergMarquardt::new().with_patience(200);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for taus in starts {
        let mut x0 = vec![v0];
        for &tau in &taus {
            let frac = (1.0 - (-t_pulse / tau).exp()).max(1e-3);
            x0.push((r_scale / n_branches as f64 / frac).clamp(1e-6, 1.0).ln());
            x0.push(tau.ln());
        }
        if fit_r0 {
            x0.push(r0.max(1e-6).ln());
        }
        let mut p = Problem {
            w,
            r0,
            k_ocv,
            x: DVector::zeros(x0.len()),
            res: DVector::zeros(0),
            buf: Vec::new(),
        };
        p.set_params(&DVector::from_vec(x0.clone()));
        let (p, _rep) = lm.minimize(p);
        let x: Vec<f64> = p.x.iter().copied().collect();
        let s = sse(w, r0, k_ocv, &x);
        if s.is_finite() && best.as_ref().is_none_or(|(b, _)| s < *b) {
            best = Some((s, x));
        }
    }
    let (_, x) = best?;
    let mut pairs: Vec<(f64, f64)> = (0..n_branches)
        .map(|j| {
            (
                x[1 + 2 * j].clamp(LN_R_MIN, LN_R_MAX).exp(),
                x[2 + 2 * j].clamp(LN_TAU_MIN, LN_TAU_MAX).exp(),
            )
        })
        .collect();
    pairs.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut buf = Vec::new();
    predict(w, r0, k_ocv, &x, &mut buf);
    let rmse = (buf
        .iter()
        .zip(&w.v)
        .map(|(p, m)| (p - m).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let wrmse = (sse(w, r0, k_ocv, &x) / n as f64).sqrt();
    let r0_used = if fit_r0 {
        x[x.len() - 1].clamp(LN_R_MIN, LN_R_MAX).exp()
    } else {
        r0
    };
    Some(RcFit {
        v0: x[0],
        wrmse_v: wrmse,
        r0: r0_used,
        r: pairs.iter().map(|p| p.0).collect(),
        tau: pairs.iter().map(|p| p.1).collect(),
        rmse_v: rmse,
    })
}
