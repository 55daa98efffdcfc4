//! Error metrics of a simulated signal against a measured one.

use serde::Serialize;

/// Metrics of one signal, in its canonical log unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Root-mean-square error.
    pub rmse: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// Mean error (simulated minus measured).
    pub bias: f64,
    /// Samples compared.
    pub n: usize,
    /// For accumulated quantities (fuel, SOC, distance, energy): simulated minus measured at
    /// the end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_error: Option<f64>,
    /// The final error in percent of the measured change over the log.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_error_pct: Option<f64>,
}

impl Metrics {
    /// Metrics of `sim` against `meas` over the samples where both are finite (and `mask` is
    /// true, when given). `accumulated` adds the final error.
    pub fn compute(sim: &[f64], meas: &[f64], mask: Option<&[bool]>, accumulated: bool) -> Metrics {
        let mut n = 0usize;
        let (mut s2, mut s1, mut sa, mut mx) = (0.0, 0.0, 0.0, 0.0f64);
        for (k, (&a, &b)) in sim.iter().zip(meas).enumerate() {
            if let Some(m) = mask {
                if !m.get(k).copied().unwrap_or(false) {
                    continue;
                }
            }
            if !(a.is_finite() && b.is_finite()) {
                continue;
            }
            let e = a - b;
            n += 1;
            s1 += e;
            s2 += e * e;
            sa += e.abs();
            mx = mx.max(e.abs());
        }
        let nf = n.max(1) as f64;
        let (final_error, final_error_pct) =
            if accumulated && mask.is_none() && !sim.is_empty() && !meas.is_empty() {
                let fe = sim[sim.len() - 1] - meas[meas.len() - 1];
                let change = meas[meas.len() - 1] - meas[0];
                let pct = if change.abs() > 1e-12 {
                    Some(100.0 * fe / change.abs())
                } else {
                    None
                };
                (Some(fe), pct)
            } else {
                (None, None)
            };
        Metrics {
            rmse: if n > 0 { (s2 / nf).sqrt() } else { f64::NAN },
            mae: if n > 0 { sa / nf } else { f64::NAN },
            max_abs: if n > 0 { mx } else { f64::NAN },
            bias: if n > 0 { s1 / nf } else { f64::NAN },
            n,
            final_error,
            final_error_pct,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        let m = Metrics::compute(&[1.0, 2.0, 3.0, 4.0], &[1.0, 1.0, 4.0, 4.0], None, true);
        assert_eq!(m.n, 4);
        assert!((m.rmse - (2.0f64 / 4.0).sqrt()).abs() < 1e-12);
        assert_eq!(m.mae, 0.5);
        assert_eq!(m.max_abs, 1.0);
        assert_eq!(m.bias, 0.0);
        assert_eq!(m.final_error, Some(0.0));
        let masked = Metrics::compute(&[1.0, 2.0], &[0.0, 2.0], Some(&[false, true]), false);
        assert_eq!(masked.n, 1);
        assert_eq!(masked.rmse, 0.0);
    }
}
