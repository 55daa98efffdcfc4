//! Open-circuit voltage curve: from a slow (C/20) discharge/charge test, from HPPC rest
//! voltages, or the C/20 shape anchored on the HPPC rest voltages.

/// Linear interpolation on a sorted (increasing `x`) point list, clamped at the ends.
pub(crate) fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len();
    if n == 0 {
        return f64::NAN;
    }
    if n == 1 || x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    let i = xs.partition_point(|&v| v <= x) - 1;
    let w = (x - xs[i]) / (xs[i + 1] - xs[i]);
    ys[i] + w * (ys[i + 1] - ys[i])
}

/// Linear interpolation with linear extension beyond the ends (slope of the end segment).
pub(crate) fn interp_extend(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len();
    if n < 2 {
        return interp(xs, ys, x);
    }
    if x < xs[0] {
        let s = (ys[1] - ys[0]) / (xs[1] - xs[0]);
        return ys[0] + s * (x - xs[0]);
    }
    if x > xs[n - 1] {
        let s = (ys[n - 1] - ys[n - 2]) / (xs[n - 1] - xs[n - 2]);
        return ys[n - 1] + s * (x - xs[n - 1]);
    }
    interp(xs, ys, x)
}

/// Sorts points by x and merges equal-x (within `tol`) points by averaging.
pub(crate) fn sort_merge(mut pts: Vec<(f64, f64)>, tol: f64) -> (Vec<f64>, Vec<f64>) {
    pts.retain(|p| p.0.is_finite() && p.1.is_finite());
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    let mut cnt: Vec<f64> = Vec::new();
    for (x, y) in pts {
        match xs.last() {
            Some(&lx) if x - lx <= tol => {
                let k = xs.len() - 1;
                let c = cnt[k];
                xs[k] = (lx * c + x) / (c + 1.0);
                ys[k] = (ys[k] * c + y) / (c + 1.0);
                cnt[k] = c + 1.0;
            }
            _ => {
                xs.push(x);
                ys.push(y);
                cnt.push(1.0);
            }
        }
    }
    (xs, ys)
}

/// Makes `v` strictly increasing (each value at least `min_step` above the previous one).
pub(crate) fn make_increasing(v: &mut [f64], min_step: f64) {
    for k in 1..v.len() {
        if v[k] < v[k - 1] + min_step {
            v[k] = v[k - 1] + min_step;
        }
    }
}

/// OCV from the two branches of a slow test, on `grid` (SOC %).
///
/// `dis` and `chg` are (SOC %, V) points of the discharge and charge branches. Where both
/// exist the OCV is their mean (which cancels the resistive drop and the hysteresis to first
/// order); where only one exists it is that branch shifted by half the branch difference at
/// the nearest SOC where both exist, so the curve is continuous.
pub(crate) fn branch_average(dis: &[(f64, f64)], chg: &[(f64, f64)], grid: &[f64]) -> Vec<f64> {
    let (dx, dy) = sort_merge(dis.to_vec(), 0.05);
    let (cx, cy) = sort_merge(chg.to_vec(), 0.05);
    let has = |xs: &[f64], s: f64| xs.len() >= 2 && s >= xs[0] && s <= xs[xs.len() - 1];
    if cx.len() < 2 {
        return grid.iter().map(|&s| interp_extend(&dx, &dy, s)).collect();
    }
    if dx.len() < 2 {
        return grid.iter().map(|&s| interp_extend(&cx, &cy, s)).collect();
    }
    let lo = dx[0].max(cx[0]);
    let hi = dx[dx.len() - 1].min(cx[cx.len() - 1]);
    let half = |s: f64| 0.5 * (interp(&cx, &cy, s) - interp(&dx, &dy, s));
    grid.iter()
        .map(|&s| {
            let (d, c) = (has(&dx, s), has(&cx, s));
            if d && c {
                0.5 * (interp(&dx, &dy, s) + interp(&cx, &cy, s))
            } else if d {
                let b = if s > hi { hi } else { lo };
                interp(&dx, &dy, s) + half(b)
            } else if c {
                let b = if s > hi { hi } else { lo };
                interp(&cx, &cy, s) - half(b)
            } else if s > hi {
                interp_extend(&dx, &dy, s) + half(hi)
            } else {
                interp_extend(&cx, &cy, s) - half(lo)
            }
        })
        .collect()
}
