//! Bench metrics split by operating regime.
//!
//! Every regime is defined from the MEASURED log columns (never from simulated values), so
//! that two models compared on the same log are split the same way. A family whose defining
//! column the log lacks is left out; a row whose defining value is not finite belongs to no
//! regime of that family.
//!
//! | family           | column(s)                    | regimes                                                       |
//! |------------------|------------------------------|---------------------------------------------------------------|
//! | `speed`          | `vehicle_speed`              | standstill (< 0.5 km/h), 0-30, 30-60, 60-90, 90-120, > 120 km/h |
//! | `phase`          | `vehicle_speed`              | standstill, accelerating (> +0.1 m/s2), cruising, braking (< -0.1 m/s2) |
//! | `soc`            | `battery_soc`                | < 20, 20-40, 40-60, 60-80, > 80 %                              |
//! | `battery_temp`   | `battery_temp`               | < 0, 0-15, 15-30, 30-45, > 45 degC                            |
//! | `gear`           | `gear`                       | one regime per gear value                                     |
//! | `engine`         | `engine_speed`, `fuel_rate`  | on (> 300 rpm or fuel flowing), off                           |
//! | `current`        | `battery_current`            | discharge (> 0.05 A), charge (< -0.05 A), rest                |
//!
//! Bands are half-open, `[low, high)`. The acceleration of `phase` is a smoothed derivative
//! of `vehicle_speed`: the mean speed over `[t, t + 0.5 s]` minus the mean over
//! `[t - 0.5 s, t]`, divided by the difference of the mean times.

use plant_data::Log;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use crate::bench::Trace;
use crate::metrics::Metrics;

/// A family: its name, the regime index of each row (`None`: undefined) and the regime labels.
type Family = (&'static str, Vec<Option<usize>>, Vec<String>);

/// Regimes with fewer rows than this are not reported.
pub const MIN_SAMPLES: usize = 10;

/// Half width of the speed-derivative window of the `phase` family, s.
pub const ACCEL_HALF_WINDOW_S: f64 = 0.5;

/// Acceleration threshold of the `phase` family, m/s2.
pub const ACCEL_THRESHOLD: f64 = 0.1;

/// Speed below which the vehicle stands still, km/h.
pub const STANDSTILL_KMH: f64 = 0.5;

/// Engine speed above which the engine runs, rpm.
pub const ENGINE_ON_RPM: f64 = 300.0;

/// Battery current magnitude below which the battery rests, A.
pub const REST_CURRENT_A: f64 = 0.05;

/// The metrics of every compared signal over the rows of one regime.
#[derive(Debug, Clone, Serialize)]
pub struct RegimeReport {
    /// Regime family: `speed`, `phase`, `soc`, `battery_temp`, `gear`, `engine`, `current`.
    pub family: String,
    /// Regime within the family (`30-60 km/h`, `braking`, `gear 3`, ...).
    pub regime: String,
    /// Rows of the trace in the regime.
    pub samples: usize,
    /// `samples` in percent of all rows of the trace.
    pub share_pct: f64,
    /// Per compared signal, in trace order (serialized as an object `{signal: metrics}`).
    #[serde(serialize_with = "signals_as_map")]
    pub signals: Vec<(String, Metrics)>,
}

impl RegimeReport {
    /// The metrics of `signal` in this regime.
    pub fn metrics(&self, signal: &str) -> Option<&Metrics> {
        self.signals
            .iter()
            .find(|(s, _)| s == signal)
            .map(|(_, m)| m)
    }
}

fn signals_as_map<S: Serializer>(signals: &[(String, Metrics)], ser: S) -> Result<S::Ok, S::Error> {
    let mut map = ser.serialize_map(Some(signals.len()))?;
    for (s, m) in signals {
        map.serialize_entry(s, m)?;
    }
    map.end()
}

/// The per-signal metrics of `trace` split by operating regime, families in the order of the
/// module table, regimes in band order (gears ascending). Regimes with fewer than
/// [`MIN_SAMPLES`] rows are skipped.
///
/// The trace rows are expected to be the log rows (`trace.time == log.time`, as
/// [`crate::bench::simulate`] builds them); otherwise the log columns are sampled at the trace
/// times (zero-order hold for indices such as `gear`, linear otherwise).
pub fn split(log: &Log, trace: &Trace) -> Vec<RegimeReport> {
    let n = trace.time.len();
    if n == 0 {
        return Vec::new();
    }
    let aligned = log.time.len() == n
        && log
            .time
            .iter()
            .zip(&trace.time)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * (1.0 + a.abs()));
    let column = |name: &str| -> Option<Vec<f64>> {
        if aligned {
            log.values(name).map(<[f64]>::to_vec)
        } else {
            log.column(name)?;
            Some(
                trace
                    .time
                    .iter()
                    .map(|&t| log.value_at(name, t).unwrap_or(f64::NAN))
                    .collect(),
            )
        }
    };

    let mut families: Vec<Family> = Vec::new();
    if let Some(v) = column("vehicle_speed") {
        families.push(speed_family(&v));
        families.push(phase_family(&trace.time, &v));
    }
    if let Some(v) = column("battery_soc") {
        let edges = [20.0, 40.0, 60.0, 80.0];
        families.push(("soc", bands(&v, &edges), band_labels(&edges, "%")));
    }
    if let Some(v) = column("battery_temp") {
        let edges = [0.0, 15.0, 30.0, 45.0];
        families.push((
            "battery_temp",
            bands(&v, &edges),
            band_labels(&edges, "degC"),
        ));
    }
    if let Some(v) = column("gear") {
        families.push(gear_family(&v));
    }
    let engine_speed = column("engine_speed");
    let fuel_rate = column("fuel_rate");
    if engine_speed.is_some() || fuel_rate.is_some() {
        families.push(engine_family(
            n,
            engine_speed.as_deref(),
            fuel_rate.as_deref(),
        ));
    }
    if let Some(v) = column("battery_current") {
        let idx = v
            .iter()
            .map(|&i| {
                if !i.is_finite() {
                    None
                } else if i > REST_CURRENT_A {
                    Some(0)
                } else if i < -REST_CURRENT_A {
                    Some(1)
                } else {
                    Some(2)
                }
            })
            .collect();
        families.push((
            "current",
            idx,
            vec!["discharge".into(), "charge".into(), "rest".into()],
        ));
    }

    let mut out = Vec::new();
    for (family, idx, labels) in families {
        for (r, label) in labels.iter().enumerate() {
            let mask: Vec<bool> = idx.iter().map(|&i| i == Some(r)).collect();
            let samples = mask.iter().filter(|&&m| m).count();
            if samples < MIN_SAMPLES {
                continue;
            }
            let signals = (0..trace.signals.len())
                .map(|k| {
                    (
                        trace.signals[k].clone(),
                        Metrics::compute(&trace.sim[k], &trace.meas[k], Some(&mask), false),
                    )
                })
                .collect();
            out.push(RegimeReport {
                family: family.to_string(),
                regime: label.clone(),
                samples,
                share_pct: 100.0 * samples as f64 / n as f64,
                signals,
            });
        }
    }
    out
}

/// Band index of each value for the ascending `edges` (`edges.len() + 1` bands, half-open).
fn bands(values: &[f64], edges: &[f64]) -> Vec<Option<usize>> {
    values
        .iter()
        .map(|&v| {
            if v.is_finite() {
                Some(edges.iter().take_while(|&&e| v >= e).count())
            } else {
                None
            }
        })
        .collect()
}

fn fmt_edge(e: f64) -> String {
    if e.fract() == 0.0 {
        format!("{e:.0}")
    } else {
        format!("{e}")
    }
}

/// `<20 %`, `20-40 %`, ..., `>80 %`.
fn band_labels(edges: &[f64], unit: &str) -> Vec<String> {
    let mut l = Vec::with_capacity(edges.len() + 1);
    l.push(format!("<{} {unit}", fmt_edge(edges[0])));
    for w in edges.windows(2) {
        l.push(format!("{}-{} {unit}", fmt_edge(w[0]), fmt_edge(w[1])));
    }
    l.push(format!(">{} {unit}", fmt_edge(edges[edges.len() - 1])));
    l
}

fn speed_family(v: &[f64]) -> Family {
    let edges = [STANDSTILL_KMH, 30.0, 60.0, 90.0, 120.0];
    let labels = vec![
        "standstill".to_string(),
        "0-30 km/h".into(),
        "30-60 km/h".into(),
        "60-90 km/h".into(),
        "90-120 km/h".into(),
        ">120 km/h".into(),
    ];
    ("speed", bands(v, &edges), labels)
}

fn phase_family(time: &[f64], v: &[f64]) -> Family {
    let a = acceleration(time, v, ACCEL_HALF_WINDOW_S);
    let idx = v
        .iter()
        .zip(&a)
        .map(|(&v, &a)| {
            if !v.is_finite() {
                None
            } else if v < STANDSTILL_KMH {
                Some(3)
            } else if !a.is_finite() {
                None
            } else if a > ACCEL_THRESHOLD {
                Some(0)
            } else if a < -ACCEL_THRESHOLD {
                Some(2)
            } else {
                Some(1)
            }
        })
        .collect();
    (
        "phase",
        idx,
        vec![
            "accelerating".into(),
            "cruising".into(),
            "braking".into(),
            "standstill".into(),
        ],
    )
}

fn gear_family(v: &[f64]) -> Family {
    let mut gears: Vec<i64> = v
        .iter()
        .filter(|g| g.is_finite())
        .map(|g| g.round() as i64)
        .collect();
    gears.sort_unstable();
    gears.dedup();
    let idx = v
        .iter()
        .map(|g| {
            if g.is_finite() {
                gears.binary_search(&(g.round() as i64)).ok()
            } else {
                None
            }
        })
        .collect();
    let labels = gears
        .iter()
        .map(|g| {
            if *g == 0 {
                "neutral".to_string()
            } else {
                format!("gear {g}")
            }
        })
        .collect();
    ("gear", idx, labels)
}

fn engine_family(n: usize, speed: Option<&[f64]>, fuel: Option<&[f64]>) -> Family {
    let idx = (0..n)
        .map(|k| {
            let s = speed.map(|s| s[k]).filter(|x| x.is_finite());
            let f = fuel.map(|f| f[k]).filter(|x| x.is_finite());
            match (s, f) {
                (None, None) => None,
                _ => {
                    let on = s.is_some_and(|s| s > ENGINE_ON_RPM) || f.is_some_and(|f| f > 0.0);
                    Some(if on { 0 } else { 1 })
                }
            }
        })
        .collect();
    ("engine", idx, vec!["on".into(), "off".into()])
}

/// Smoothed acceleration, m/s2, of `speed_kmh` (km/h) at each row: the mean speed over
/// `[t, t + half_window]` minus the mean over `[t - half_window, t]`, divided by the difference
/// of the mean times of the two halves. Non-finite speeds are left out of the means; NaN
/// where a half holds no finite sample or both halves have the same mean time (a one-row log).
pub fn acceleration(time: &[f64], speed_kmh: &[f64], half_window: f64) -> Vec<f64> {
    let n = time.len().min(speed_kmh.len());
    // Prefix sums over finite samples, times relative to the first row.
    let t0 = time.first().copied().unwrap_or(0.0);
    let mut cnt = vec![0usize; n + 1];
    let mut sv = vec![0.0; n + 1];
    let mut st = vec![0.0; n + 1];
    for k in 0..n {
        let ok = speed_kmh[k].is_finite();
        cnt[k + 1] = cnt[k] + usize::from(ok);
        sv[k + 1] = sv[k] + if ok { speed_kmh[k] / 3.6 } else { 0.0 };
        st[k + 1] = st[k] + if ok { time[k] - t0 } else { 0.0 };
    }
    let mean = |a: usize, b: usize| -> Option<(f64, f64)> {
        // rows a..=b
        let c = cnt[b + 1] - cnt[a];
        (c > 0).then(|| {
            (
                (st[b + 1] - st[a]) / c as f64,
                (sv[b + 1] - sv[a]) / c as f64,
            )
        })
    };
    let mut out = vec![f64::NAN; n];
    let (mut lo, mut hi) = (0usize, 0usize);
    for i in 0..n {
        while time[lo] < time[i] - half_window {
            lo += 1;
        }
        if hi < i {
            hi = i;
        }
        while hi + 1 < n && time[hi + 1] <= time[i] + half_window {
            hi += 1;
        }
        if let (Some((tl, vl)), Some((tr, vr))) = (mean(lo, i), mean(i, hi)) {
            if tr - tl > 1e-12 {
                out[i] = (vr - vl) / (tr - tl);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn acceleration_of_a_ramp() {
        let t: Vec<f64> = (0..101).map(|k| k as f64 * 0.1).collect();
        // 1 m/s2 = 3.6 km/h per s.
        let v: Vec<f64> = t.iter().map(|t| 3.6 * t).collect();
        let a = acceleration(&t, &v, 0.5);
        for x in a {
            assert!((x - 1.0).abs() < 1e-9, "{x}");
        }
    }

    #[test]
    fn band_edges_are_half_open() {
        assert_eq!(
            bands(
                &[-1.0, 0.0, 14.9, 15.0, 45.0, f64::NAN],
                &[0.0, 15.0, 30.0, 45.0]
            ),
            vec![Some(0), Some(1), Some(1), Some(2), Some(4), None]
        );
        assert_eq!(
            band_labels(&[0.0, 15.0], "degC"),
            vec!["<0 degC", "0-15 degC", ">15 degC"]
        );
    }
}
