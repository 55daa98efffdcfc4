//! The residual regression: the primary signal's baseline residual regressed on named
//! physical regressors of the bench, each with its unit.

use plant_data::Log;
use serde::Serialize;

/// A named regressor's coefficient in the residual regression.
#[derive(Debug, Clone, Serialize)]
pub struct Term {
    /// Regressor name (`current`, `v^2`; `intercept` for the constant).
    pub name: String,
    /// The regressor's unit (`A`, `(m/s)^2`; `-` for the intercept).
    pub regressor_unit: String,
    /// The coefficient's unit: the residual's unit per regressor unit.
    pub unit: String,
    /// Coefficient.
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

/// A named regressor: its values per log row and its unit.
#[derive(Debug, Clone)]
pub struct Regressor {
    /// Name (`current`, `v^2`; `intercept` for the constant).
    pub name: String,
    /// Unit (`A`, `(m/s)^2`; `-` for the intercept).
    pub unit: String,
    /// Values per log row.
    pub values: Vec<f64>,
}

fn reg(name: &str, unit: &str, values: Vec<f64>) -> Regressor {
    Regressor {
        name: name.into(),
        unit: unit.into(),
        values,
    }
}

/// The unit of a log signal (its canonical LOG_SCHEMA unit).
pub fn signal_unit(name: &str) -> &'static str {
    plant_data::signals::signal(name)
        .map(|s| s.unit)
        .unwrap_or("-")
}

/// The named regressors of a bench, from the measured log columns present; the intercept
/// first.
pub fn regressors(bench: &str, log: &Log) -> Vec<Regressor> {
    let t = &log.time;
    let col = |n: &str| log.values(n).map(|v| v.to_vec());
    let mut r = vec![reg("intercept", "-", vec![1.0; t.len()])];
    match bench {
        "ess" => {
            if let Some(i) = col("battery_current") {
                r.push(reg("filtered current (30 s)", "A", low_pass(t, &i, 30.0)));
                r.push(reg("current", "A", i));
            }
            if let Some(s) = col("battery_soc") {
                r.push(reg("soc", "%", s));
            }
            if let Some(x) = col("battery_temp") {
                r.push(reg("temperature", "degC", x));
            }
        }
        "emachine" | "edrive" => {
            if let Some(c) = col("motor_torque_cmd").or_else(|| col("motor_torque")) {
                r.push(reg("torque rate", "Nm/s", smoothed_derivative(t, &c, 0.05)));
                if let Some(w) = col("motor_speed") {
                    let p = c
                        .iter()
                        .zip(&w)
                        .map(|(a, b)| a * b * std::f64::consts::PI / 30.0)
                        .collect();
                    r.push(reg("power", "W", p));
                    r.push(reg("speed", "rpm", w));
                }
                r.push(reg("torque", "Nm", c));
            }
        }
        "engine" => {
            for n in ["engine_speed", "throttle", "manifold_pressure"] {
                if let Some(c) = col(n) {
                    let unit = signal_unit(n);
                    if n == "throttle" {
                        r.push(reg(
                            "throttle rate",
                            &format!("{unit}/s"),
                            smoothed_derivative(t, &c, 0.1),
                        ));
                    }
                    r.push(reg(n, unit, c));
                }
            }
        }
        _ => {
            if let Some(v) = col("vehicle_speed") {
                let v: Vec<f64> = v.iter().map(|x| x / 3.6).collect();
                r.push(reg(
                    "acceleration",
                    "m/s^2",
                    smoothed_derivative(t, &v, 0.5),
                ));
                r.push(reg("v^2", "(m/s)^2", v.iter().map(|x| x * x).collect()));
                r.push(reg("v", "m/s", v));
            }
            if let Some(g) = col("road_grade") {
                r.push(reg("grade", "%", g));
            }
        }
    }
    r
}

/// Least squares of `y` (in `unit`) on the regressors (coefficients in the residual's unit
/// per regressor unit); terms with t statistics.
pub fn regress(y: &[f64], unit: &str, x: &[Regressor]) -> Vec<Term> {
    let n = y.len();
    let usable: Vec<&Regressor> = x
        .iter()
        .filter(|r| {
            r.name == "intercept" || {
                let m = r.values.iter().sum::<f64>() / n.max(1) as f64;
                r.values.iter().map(|a| (a - m).powi(2)).sum::<f64>() > 1e-12 * n as f64
            }
        })
        .collect();
    let k = usable.len();
    if n <= k + 2 || k == 0 {
        return Vec::new();
    }
    let rows: Vec<usize> = (0..n)
        .filter(|&i| y[i].is_finite() && usable.iter().all(|r| r.values[i].is_finite()))
        .collect();
    let m = rows.len();
    if m <= k + 2 {
        return Vec::new();
    }
    let a = nalgebra::DMatrix::from_fn(m, k, |i, j| usable[j].values[rows[i]]);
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
            let r = usable[j];
            Term {
                name: r.name.clone(),
                regressor_unit: r.unit.clone(),
                unit: if r.name == "intercept" {
                    unit.to_string()
                } else {
                    format!("{unit} per {}", r.unit)
                },
                coefficient: coef[j],
                t,
                significant: t.abs() > T_SIGNIFICANT,
            }
        })
        .collect()
}
