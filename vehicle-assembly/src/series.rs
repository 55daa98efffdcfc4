//! Time series feeding external inputs, sampled with a cursor (no search in the step loop).

use std::sync::Arc;

use crate::topology::Interp;

/// A sampled signal in SI bus units: strictly increasing times, one value each.
#[derive(Debug, Clone)]
pub struct Series {
    time: Arc<[f64]>,
    values: Arc<[f64]>,
}

impl Series {
    /// A series from times (s, strictly increasing) and values (bus units). Returns `None` when
    /// the lengths differ or there is no sample.
    pub fn new(time: Arc<[f64]>, values: Arc<[f64]>) -> Option<Self> {
        if time.is_empty() || time.len() != values.len() {
            return None;
        }
        Some(Series { time, values })
    }

    /// A constant.
    pub fn constant(value: f64) -> Self {
        Series {
            time: Arc::from(vec![0.0]),
            values: Arc::from(vec![value]),
        }
    }

    /// Sample times.
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// Sample values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

/// A series with a cursor for sequential sampling at increasing times.
#[derive(Debug, Clone)]
pub struct Sampler {
    series: Series,
    cursor: usize,
}

impl Sampler {
    /// A sampler at the start of `series`.
    pub fn new(series: Series) -> Self {
        Sampler { series, cursor: 0 }
    }

    /// Moves the cursor so that `time[cursor] <= t < time[cursor + 1]` (or to an end). Moves
    /// back when `t` decreases, so any order of calls is correct; forward calls are O(1).
    #[inline]
    fn seek(&mut self, t: f64) {
        let ts = &self.series.time;
        while self.cursor > 0 && ts[self.cursor] > t {
            self.cursor -= 1;
        }
        while self.cursor + 1 < ts.len() && ts[self.cursor + 1] <= t {
            self.cursor += 1;
        }
    }

    /// The value at `t` by `interp`. Before the first sample: the first value (slope of the
    /// first segment); after the last: the last value (slope of the last segment).
    #[inline]
    pub fn sample(&mut self, t: f64, interp: Interp) -> f64 {
        self.seek(t);
        let ts = &self.series.time;
        let vs = &self.series.values;
        let n = ts.len();
        let i = self.cursor;
        match interp {
            Interp::Hold => {
                if t < ts[0] {
                    vs[0]
                } else {
                    vs[i]
                }
            }
            Interp::Linear => {
                if n == 1 || t <= ts[0] {
                    vs[0]
                } else if i + 1 >= n {
                    vs[n - 1]
                } else {
                    let w = (t - ts[i]) / (ts[i + 1] - ts[i]);
                    vs[i] + w * (vs[i + 1] - vs[i])
                }
            }
            Interp::Slope => {
                if n < 2 {
                    0.0
                } else {
                    let j = i.min(n - 2);
                    (vs[j + 1] - vs[j]) / (ts[j + 1] - ts[j])
                }
            }
        }
    }
}

impl Sampler {
    /// The slope of the linear interpolant over the centred window `[t - w/2, t + w/2]`
    /// (clamped to the series), per second. Both ends are found from the cursor (O(1) for
    /// calls moving forward in time).
    pub fn window_slope(&mut self, t: f64, w: f64) -> f64 {
        let n = self.series.time.len();
        if n < 2 || w.is_nan() || w <= 0.0 {
            return 0.0;
        }
        let ts = &self.series.time;
        let a = (t - 0.5 * w).max(ts[0]);
        let b = (t + 0.5 * w).min(ts[n - 1]);
        if b <= a {
            return 0.0;
        }
        self.seek(a);
        let ia = self.cursor;
        let mut ib = ia;
        while ib + 1 < n && self.series.time[ib + 1] <= b {
            ib += 1;
        }
        (self.linear_in(ib, b) - self.linear_in(ia, a)) / (b - a)
    }

    /// The linear interpolant at `t` in segment `i` (`time[i] <= t`), clamped at the ends.
    fn linear_in(&self, i: usize, t: f64) -> f64 {
        let ts = &self.series.time;
        let vs = &self.series.values;
        let n = ts.len();
        if t <= ts[0] {
            return vs[0];
        }
        if i + 1 >= n || t >= ts[n - 1] {
            return vs[n - 1];
        }
        let w = (t - ts[i]) / (ts[i + 1] - ts[i]);
        vs[i] + w * (vs[i + 1] - vs[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_linear_slope() {
        let s = Series::new(
            Arc::from(vec![0.0, 1.0, 3.0]),
            Arc::from(vec![0.0, 2.0, 2.0]),
        )
        .unwrap();
        let mut a = Sampler::new(s);
        assert_eq!(a.sample(0.5, Interp::Hold), 0.0);
        assert_eq!(a.sample(0.5, Interp::Linear), 1.0);
        assert_eq!(a.sample(0.5, Interp::Slope), 2.0);
        assert_eq!(a.sample(1.0, Interp::Slope), 0.0);
        assert_eq!(a.sample(5.0, Interp::Linear), 2.0);
        assert_eq!(a.sample(5.0, Interp::Slope), 0.0);
        assert_eq!(a.sample(0.25, Interp::Linear), 0.5);
        assert_eq!(a.sample(-1.0, Interp::Hold), 0.0);
        assert!((a.window_slope(1.0, 1.0) - 1.0).abs() < 1e-12);
        assert!((a.window_slope(0.25, 0.5) - 2.0).abs() < 1e-12);
    }

    /// The interpolant by binary search, for reference.
    fn linear_ref(ts: &[f64], vs: &[f64], t: f64) -> f64 {
        let n = ts.len();
        if t <= ts[0] {
            return vs[0];
        }
        if t >= ts[n - 1] {
            return vs[n - 1];
        }
        let i = ts.partition_point(|&x| x <= t) - 1;
        vs[i] + (t - ts[i]) / (ts[i + 1] - ts[i]) * (vs[i + 1] - vs[i])
    }

    proptest::proptest! {
        #[test]
        fn window_slope_from_the_cursor_matches_a_search(
            steps in proptest::collection::vec((0.01f64..2.0, -5.0f64..5.0), 2..40),
            queries in proptest::collection::vec((-3.0f64..60.0, 0.0f64..4.0), 1..60),
        ) {
            let mut t = 0.0;
            let (ts, vs): (Vec<f64>, Vec<f64>) = steps
                .iter()
                .map(|&(dt, v)| {
                    t += dt;
                    (t, v)
                })
                .unzip();
            let mut a = Sampler::new(Series::new(Arc::from(ts.clone()), Arc::from(vs.clone())).unwrap());
            for (q, w) in queries {
                let lo = (q - 0.5 * w).max(ts[0]);
                let hi = (q + 0.5 * w).min(ts[ts.len() - 1]);
                let expect = if w <= 0.0 || hi <= lo {
                    0.0
                } else {
                    (linear_ref(&ts, &vs, hi) - linear_ref(&ts, &vs, lo)) / (hi - lo)
                };
                let got = a.window_slope(q, w);
                proptest::prop_assert!((got - expect).abs() <= 1e-9 * expect.abs().max(1.0), "{got} vs {expect}");
            }
        }
    }
}
