//! 1-D and 2-D lookup tables in the reference parameter format.
//!
//! Interpolation rule (reference README 1.2): linear in 1-D, bilinear in 2-D, inputs clamped
//! to the first or last axis value on each axis, never extrapolated. Axes must be strictly
//! increasing and finite; this is checked when a table is built or deserialized.
//!
//! The tables are hand-written rather than taken from `ninterp`: they sit on the hot path of
//! a closed-loop vehicle that must run at 1 µs per step, and the clamped two-point formula
//! without `Result` wrapping, array views or allocation is what that budget needs.

use serde::{Deserialize, Serialize};

use crate::TableError;

/// One axis as stored in a parameter file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Quantity name (`"soc"`, `"speed"`).
    pub name: String,
    /// Unit of the axis values (`"%"`, `"rpm"`).
    pub unit: String,
    /// Strictly increasing breakpoints.
    pub values: Vec<f64>,
}

/// Values of a table: a flat list (1-D) or one row per first-axis point (2-D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TableValues {
    /// 1-D values.
    Flat(Vec<f64>),
    /// 2-D values, `values[i][j]` at `axes[0][i]`, `axes[1][j]`.
    Nested(Vec<Vec<f64>>),
}

/// A table as stored in a parameter file:
/// `{"axes": [{"name", "unit", "values"}, ...], "unit": "V", "values": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// One axis (1-D) or two (2-D).
    pub axes: Vec<AxisSpec>,
    /// Unit of the values.
    pub unit: String,
    /// The values.
    pub values: TableValues,
    /// Optional human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

fn check_axis(name: &str, v: &[f64]) -> Result<(), TableError> {
    if v.is_empty() {
        return Err(TableError::Empty(name.to_string()));
    }
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(TableError::NonFinite {
                what: format!("axis {name}"),
                index: i,
            });
        }
        if i > 0 && *x <= v[i - 1] {
            return Err(TableError::NonIncreasing {
                axis: name.to_string(),
                index: i,
                previous: v[i - 1],
                value: *x,
            });
        }
    }
    Ok(())
}

fn check_values(v: &[f64]) -> Result<(), TableError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(TableError::NonFinite {
            what: "values".into(),
            index: i,
        }),
        None => Ok(()),
    }
}

/// A strictly increasing axis prepared for O(1) lookup: an evenly spaced axis is indexed
/// directly; any other through a bucket table over its range (four buckets per breakpoint),
/// each bucket holding the last breakpoint at or below its start, then a short forward scan.
#[derive(Debug, Clone, PartialEq, Default)]
struct Locator {
    /// `1 / step` of an evenly spaced axis, else 0.
    inv: f64,
    /// Buckets per unit of the axis (non-uniform axes).
    scale: f64,
    /// First breakpoint index of each bucket (non-uniform axes).
    lut: Vec<u32>,
}

impl Locator {
    fn new(xs: &[f64]) -> Locator {
        let n = xs.len();
        if n < 2 {
            return Locator::default();
        }
        let span = xs[n - 1] - xs[0];
        let h = span / (n - 1) as f64;
        if xs
            .windows(2)
            .all(|w| ((w[1] - w[0]) - h).abs() <= 1e-9 * h.abs())
        {
            return Locator {
                inv: 1.0 / h,
                scale: 0.0,
                lut: Vec::new(),
            };
        }
        let nb = 4 * n;
        let scale = nb as f64 / span;
        let mut lut = Vec::with_capacity(nb);
        let mut i = 0usize;
        for b in 0..nb {
            let start = xs[0] + b as f64 / scale;
            while i + 2 < n && xs[i + 1] <= start {
                i += 1;
            }
            lut.push(i as u32);
        }
        Locator {
            inv: 0.0,
            scale,
            lut,
        }
    }

    /// `(i, w)` such that the value is `(1 - w) f[i] + w f[i + 1]`, clamped (`w` in [0, 1]);
    /// `(0, 0)` on a one-point axis. NaN gives a NaN weight.
    #[inline(always)]
    fn locate(&self, xs: &[f64], x: f64) -> (usize, f64) {
        let n = xs.len();
        if n < 2 || x <= xs[0] {
            return (0, 0.0);
        }
        if x >= xs[n - 1] {
            return (n - 2, 1.0);
        }
        if self.inv > 0.0 {
            let f = (x - xs[0]) * self.inv;
            let i = (f as usize).min(n - 2);
            return (i, (f - i as f64).clamp(0.0, 1.0));
        }
        if x.is_nan() {
            return (0, f64::NAN);
        }
        let b = (((x - xs[0]) * self.scale) as usize).min(self.lut.len() - 1);
        let mut i = self.lut[b] as usize;
        while i + 2 < n && xs[i + 1] <= x {
            i += 1;
        }
        (i, ((x - xs[i]) / (xs[i + 1] - xs[i])).clamp(0.0, 1.0))
    }
}

/// A 1-D table y(x), linear, clamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TableSpec", into = "TableSpec")]
pub struct Table1D {
    axis_name: String,
    axis_unit: String,
    unit: String,
    x: Vec<f64>,
    y: Vec<f64>,
    loc: Locator,
}

impl Table1D {
    /// A table from breakpoints and values, checked.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, TableError> {
        Self::with_names("x", "-", "-", x, y)
    }

    /// A table with axis name and units, checked.
    pub fn with_names(
        axis_name: &str,
        axis_unit: &str,
        unit: &str,
        x: Vec<f64>,
        y: Vec<f64>,
    ) -> Result<Self, TableError> {
        check_axis(axis_name, &x)?;
        check_values(&y)?;
        if x.len() != y.len() {
            return Err(TableError::Shape(format!(
                "axis {axis_name} has {} points but there are {} values",
                x.len(),
                y.len()
            )));
        }
        let loc = Locator::new(&x);
        Ok(Table1D {
            axis_name: axis_name.into(),
            axis_unit: axis_unit.into(),
            unit: unit.into(),
            x,
            y,
            loc,
        })
    }

    /// A constant (one-point) table.
    pub fn constant(v: f64) -> Self {
        Table1D {
            axis_name: "x".into(),
            axis_unit: "-".into(),
            unit: "-".into(),
            x: vec![0.0],
            y: vec![v],
            loc: Locator::default(),
        }
    }

    /// y(x): linear between breakpoints, clamped outside; NaN for NaN input.
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        if x.is_nan() {
            return f64::NAN;
        }
        let (i, w) = self.loc.locate(&self.x, x);
        if self.y.len() < 2 {
            return self.y[0];
        }
        self.y[i] + w * (self.y[i + 1] - self.y[i])
    }

    /// Breakpoints of the axis, strictly increasing.
    pub fn x(&self) -> &[f64] {
        &self.x
    }
    /// Values at the breakpoints.
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    /// Axis name.
    pub fn axis_name(&self) -> &str {
        &self.axis_name
    }
    /// Axis unit.
    pub fn axis_unit(&self) -> &str {
        &self.axis_unit
    }
    /// Unit of the values.
    pub fn unit(&self) -> &str {
        &self.unit
    }
    /// Smallest value.
    pub fn min(&self) -> f64 {
        self.y.iter().copied().fold(f64::INFINITY, f64::min)
    }
    /// Largest value.
    pub fn max(&self) -> f64 {
        self.y.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
    /// The same table with every value mapped through `f` (checked for finiteness).
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Result<Self, TableError> {
        let y: Vec<f64> = self.y.iter().map(|&v| f(v)).collect();
        check_values(&y)?;
        Ok(Table1D { y, ..self.clone() })
    }
    /// The inverse x(y) of a strictly increasing table (OCV -> SOC, say).
    pub fn inverse(&self) -> Result<Self, TableError> {
        Table1D::with_names(
            &self.unit.clone(),
            &self.unit,
            &self.axis_unit,
            self.y.clone(),
            self.x.clone(),
        )
    }
}

impl TryFrom<TableSpec> for Table1D {
    type Error = TableError;
    fn try_from(s: TableSpec) -> Result<Self, TableError> {
        if s.axes.len() != 1 {
            return Err(TableError::Dimension {
                expected: 1,
                found: s.axes.len(),
            });
        }
        let ax = s.axes.into_iter().next().ok_or(TableError::Dimension {
            expected: 1,
            found: 0,
        })?;
        let y = match s.values {
            TableValues::Flat(v) => v,
            TableValues::Nested(_) => {
                return Err(TableError::Shape(
                    "a 1-D table needs a flat list of values".into(),
                ))
            }
        };
        Table1D::with_names(&ax.name, &ax.unit, &s.unit, ax.values, y)
    }
}

impl From<Table1D> for TableSpec {
    fn from(t: Table1D) -> Self {
        TableSpec {
            axes: vec![AxisSpec {
                name: t.axis_name,
                unit: t.axis_unit,
                values: t.x,
            }],
            unit: t.unit,
            values: TableValues::Flat(t.y),
            description: None,
        }
    }
}

/// A 2-D table z(x, y), bilinear, clamped on each axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TableSpec", into = "TableSpec")]
pub struct Table2D {
    names: [String; 2],
    units: [String; 2],
    unit: String,
    x: Vec<f64>,
    y: Vec<f64>,
    /// Row-major: z[i * ny + j] at (x[i], y[j]).
    z: Vec<f64>,
    loc: [Locator; 2],
    /// Fingerprint of the two axes (see [`Table2D::cell`]).
    axes_key: u64,
}

/// A point located on the axes of a 2-D table: the four grid points around it and the
/// bilinear weights. Tables on the same axes (a pack's R0, R1 and C1 over SOC and
/// temperature, say) evaluate at one located point without searching their axes again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCell {
    z00: usize,
    z01: usize,
    z10: usize,
    z11: usize,
    wx: f64,
    wy: f64,
    x: f64,
    y: f64,
    axes_key: u64,
    /// Number of grid values of the table located on.
    len: usize,
}

impl GridCell {
    /// The value of `t` at the located point (bilinear, clamped; NaN for NaN input).
    #[inline]
    pub fn eval(&self, t: &Table2D) -> f64 {
        // The grid size too, so that even a hash collision cannot index off the table.
        if t.axes_key != self.axes_key || t.z.len() != self.len {
            return t.eval(self.x, self.y);
        }
        self.interpolate(&t.z)
    }

    /// The bilinear rule on the grid values `z` of the table located on.
    #[inline(always)]
    fn interpolate(&self, z: &[f64]) -> f64 {
        let a = z[self.z00] + self.wy * (z[self.z01] - z[self.z00]);
        let b = z[self.z10] + self.wy * (z[self.z11] - z[self.z10]);
        a + self.wx * (b - a)
    }
}

fn axes_key(x: &[f64], y: &[f64]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    x.len().hash(&mut h);
    for v in x.iter().chain(y) {
        v.to_bits().hash(&mut h);
    }
    h.finish()
}

impl Table2D {
    /// A table from two axes and row-major values (`z[i][j]` at `x[i]`, `y[j]`), checked.
    pub fn new(x: Vec<f64>, y: Vec<f64>, z: Vec<Vec<f64>>) -> Result<Self, TableError> {
        Self::with_names(["x", "y"], ["-", "-"], "-", x, y, z)
    }

    /// A table with axis names and units, checked.
    pub fn with_names(
        names: [&str; 2],
        units: [&str; 2],
        unit: &str,
        x: Vec<f64>,
        y: Vec<f64>,
        z: Vec<Vec<f64>>,
    ) -> Result<Self, TableError> {
        check_axis(names[0], &x)?;
        check_axis(names[1], &y)?;
        if z.len() != x.len() {
            return Err(TableError::Shape(format!(
                "axis {} has {} points but there are {} rows",
                names[0],
                x.len(),
                z.len()
            )));
        }
        for (i, row) in z.iter().enumerate() {
            if row.len() != y.len() {
                return Err(TableError::Shape(format!(
                    "row {i} has {} values but axis {} has {} points",
                    row.len(),
                    names[1],
                    y.len()
                )));
            }
        }
        let flat: Vec<f64> = z.into_iter().flatten().collect();
        check_values(&flat)?;
        let loc = [Locator::new(&x), Locator::new(&y)];
        Ok(Table2D {
            loc,
            axes_key: axes_key(&x, &y),
            names: [names[0].into(), names[1].into()],
            units: [units[0].into(), units[1].into()],
            unit: unit.into(),
            x,
            y,
            z: flat,
        })
    }

    /// A constant table.
    pub fn constant(v: f64) -> Self {
        Table2D {
            names: ["x".into(), "y".into()],
            units: ["-".into(), "-".into()],
            unit: "-".into(),
            x: vec![0.0],
            y: vec![0.0],
            z: vec![v],
            loc: [Locator::default(), Locator::default()],
            axes_key: axes_key(&[0.0], &[0.0]),
        }
    }

    /// Locates `(x, y)` on the axes: `t.cell(x, y).eval(u)` equals `u.eval(x, y)` for every
    /// table `u`; on tables with the same axes as `t` it skips the axis search. (A table
    /// on other axes falls back to [`eval`](Self::eval).)
    #[inline]
    pub fn cell(&self, x: f64, y: f64) -> GridCell {
        let ny = self.y.len();
        let (i, mut wx) = self.loc[0].locate(&self.x, x);
        let (j, mut wy) = self.loc[1].locate(&self.y, y);
        if x.is_nan() || y.is_nan() {
            wx = f64::NAN;
            wy = f64::NAN;
        }
        let i1 = if self.x.len() > 1 { i + 1 } else { i };
        let j1 = if ny > 1 { j + 1 } else { j };
        GridCell {
            z00: i * ny + j,
            z01: i * ny + j1,
            z10: i1 * ny + j,
            z11: i1 * ny + j1,
            wx,
            wy,
            x,
            y,
            axes_key: self.axes_key,
            len: self.z.len(),
        }
    }

    /// True when `other` has the same axes (so one [`GridCell`] serves both).
    pub fn same_axes(&self, other: &Table2D) -> bool {
        self.x == other.x && self.y == other.y
    }

    /// z(x, y): bilinear inside the cell holding the point, each input clamped to its axis;
    /// NaN for NaN input.
    #[inline]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        // The rule of `cell` + `GridCell::eval`, written out: the lookup on the hot path of
        // every step does not build a `GridCell`.
        if x.is_nan() || y.is_nan() {
            return f64::NAN;
        }
        let ny = self.y.len();
        let (i, wx) = self.loc[0].locate(&self.x, x);
        let (j, wy) = self.loc[1].locate(&self.y, y);
        let i1 = if self.x.len() > 1 { i + 1 } else { i };
        let j1 = if ny > 1 { j + 1 } else { j };
        let z = &self.z;
        let z00 = z[i * ny + j];
        let z01 = z[i * ny + j1];
        let z10 = z[i1 * ny + j];
        let z11 = z[i1 * ny + j1];
        let a = z00 + wy * (z01 - z00);
        let b = z10 + wy * (z11 - z10);
        a + wx * (b - a)
    }

    /// First axis.
    pub fn x(&self) -> &[f64] {
        &self.x
    }
    /// Second axis.
    pub fn y(&self) -> &[f64] {
        &self.y
    }
    /// Value at grid point (i, j).
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.z[i * self.y.len() + j]
    }
    /// All values, row-major.
    pub fn values(&self) -> &[f64] {
        &self.z
    }
    /// Values as rows.
    pub fn rows(&self) -> Vec<Vec<f64>> {
        self.z.chunks(self.y.len()).map(|r| r.to_vec()).collect()
    }
    /// Axis names.
    pub fn axis_names(&self) -> [&str; 2] {
        [&self.names[0], &self.names[1]]
    }
    /// Axis units.
    pub fn axis_units(&self) -> [&str; 2] {
        [&self.units[0], &self.units[1]]
    }
    /// Unit of the values.
    pub fn unit(&self) -> &str {
        &self.unit
    }
    /// Smallest value.
    pub fn min(&self) -> f64 {
        self.z.iter().copied().fold(f64::INFINITY, f64::min)
    }
    /// Largest value.
    pub fn max(&self) -> f64 {
        self.z.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
    /// The same table with every value mapped through `f` (checked for finiteness).
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Result<Self, TableError> {
        let z: Vec<f64> = self.z.iter().map(|&v| f(v)).collect();
        check_values(&z)?;
        Ok(Table2D { z, ..self.clone() })
    }
    /// The same table with the value at (i, j) mapped through `f(x_i, y_j, z_ij)`.
    pub fn map_points(&self, f: impl Fn(f64, f64, f64) -> f64) -> Result<Self, TableError> {
        let ny = self.y.len();
        let z: Vec<f64> = self
            .z
            .iter()
            .enumerate()
            .map(|(k, &v)| f(self.x[k / ny], self.y[k % ny], v))
            .collect();
        check_values(&z)?;
        Ok(Table2D { z, ..self.clone() })
    }
}

impl TryFrom<TableSpec> for Table2D {
    type Error = TableError;
    fn try_from(s: TableSpec) -> Result<Self, TableError> {
        if s.axes.len() != 2 {
            return Err(TableError::Dimension {
                expected: 2,
                found: s.axes.len(),
            });
        }
        let mut axes = s.axes.into_iter();
        let (Some(a), Some(b)) = (axes.next(), axes.next()) else {
            return Err(TableError::Dimension {
                expected: 2,
                found: 0,
            });
        };
        let z = match s.values {
            TableValues::Nested(v) => v,
            TableValues::Flat(_) => {
                return Err(TableError::Shape(
                    "a 2-D table needs one list of values per first-axis point".into(),
                ))
            }
        };
        Table2D::with_names(
            [&a.name, &b.name],
            [&a.unit, &b.unit],
            &s.unit,
            a.values,
            b.values,
            z,
        )
    }
}

impl From<Table2D> for TableSpec {
    fn from(t: Table2D) -> Self {
        let rows = t.rows();
        let [n0, n1] = t.names;
        let [u0, u1] = t.units;
        TableSpec {
            axes: vec![
                AxisSpec {
                    name: n0,
                    unit: u0,
                    values: t.x,
                },
                AxisSpec {
                    name: n1,
                    unit: u1,
                    values: t.y,
                },
            ],
            unit: t.unit,
            values: TableValues::Nested(rows),
            description: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn one_d_linear_and_clamped() {
        let t = Table1D::new(vec![0.0, 1.0, 3.0], vec![0.0, 10.0, 30.0]).unwrap();
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(0.5), 5.0);
        assert_eq!(t.eval(2.0), 20.0);
        assert_eq!(t.eval(9.0), 30.0);
        assert!(t.eval(f64::NAN).is_nan());
    }

    #[test]
    fn rejects_non_increasing_axis() {
        let e = Table1D::new(vec![0.0, 2.0, 2.0], vec![1.0, 2.0, 3.0]).unwrap_err();
        assert!(
            matches!(e, TableError::NonIncreasing { index: 2, .. }),
            "{e}"
        );
        let e = Table2D::new(vec![0.0, 1.0], vec![1.0, 0.5], vec![vec![0.0; 2]; 2]).unwrap_err();
        assert!(
            matches!(e, TableError::NonIncreasing { index: 1, .. }),
            "{e}"
        );
    }

    #[test]
    fn reference_format_round_trip() {
        let json = r#"{"axes": [{"name": "soc", "unit": "%", "values": [0, 50, 100]},
                                {"name": "cell_temp", "unit": "degC", "values": [0, 25]}],
                       "unit": "ohm", "values": [[3, 2], [2, 1], [1, 0.5]]}"#;
        let t: Table2D = serde_json::from_str(json).unwrap();
        assert_eq!(t.eval(25.0, 12.5), 2.0);
        assert_eq!(t.axis_names(), ["soc", "cell_temp"]);
        let back: Table2D = serde_json::from_value(serde_json::to_value(&t).unwrap()).unwrap();
        assert_eq!(back, t);
        let bad = r#"{"axes": [{"name": "soc", "unit": "%", "values": [0, 50, 40]}], "unit": "V", "values": [1, 2, 3]}"#;
        let e = serde_json::from_str::<Table1D>(bad).unwrap_err();
        assert!(e.to_string().contains("not strictly increasing"), "{e}");
    }

    fn axis() -> impl Strategy<Value = Vec<f64>> {
        prop::collection::vec(0.01f64..10.0, 1..8).prop_map(|steps| {
            let mut x = -5.0;
            steps
                .iter()
                .map(|s| {
                    x += s;
                    x
                })
                .collect()
        })
    }

    proptest! {
        #[test]
        fn one_d_stays_within_data(x in axis(), seed in prop::collection::vec(-100.0f64..100.0, 8), q in -50.0f64..50.0) {
            let y: Vec<f64> = seed.iter().take(x.len()).copied().chain(std::iter::repeat(0.0)).take(x.len()).collect();
            let t = Table1D::new(x, y).unwrap();
            let v = t.eval(q);
            prop_assert!(v >= t.min() - 1e-9 && v <= t.max() + 1e-9);
        }

        #[test]
        fn two_d_stays_within_data(x in axis(), y in axis(), seed in prop::collection::vec(-100.0f64..100.0, 64),
                                   qx in -50.0f64..50.0, qy in -50.0f64..50.0) {
            let z: Vec<Vec<f64>> = (0..x.len()).map(|i| (0..y.len()).map(|j| seed[(i * 8 + j) % 64]).collect()).collect();
            let t = Table2D::new(x.clone(), y.clone(), z).unwrap();
            let v = t.eval(qx, qy);
            prop_assert!(v >= t.min() - 1e-9 && v <= t.max() + 1e-9);
            // exact at grid points
            for (i, &xi) in x.iter().enumerate() {
                for (j, &yj) in y.iter().enumerate() {
                    prop_assert!((t.eval(xi, yj) - t.at(i, j)).abs() < 1e-9);
                }
            }
        }

        #[test]
        fn a_located_cell_evaluates_like_eval(x in axis(), y in axis(), y2 in axis(),
                                              seed in prop::collection::vec(-100.0f64..100.0, 64),
                                              qx in -50.0f64..50.0, qy in -50.0f64..50.0) {
            let grid = |xs: &[f64], ys: &[f64], k: usize| -> Table2D {
                let z = (0..xs.len())
                    .map(|i| (0..ys.len()).map(|j| seed[(i * 8 + j + k) % 64]).collect())
                    .collect();
                Table2D::new(xs.to_vec(), ys.to_vec(), z).unwrap()
            };
            let (t, u, other) = (grid(&x, &y, 0), grid(&x, &y, 7), grid(&x, &y2, 3));
            prop_assert!(t.same_axes(&u));
            let c = t.cell(qx, qy);
            // same axes: the shortcut; other axes: the fallback. Both exactly eval.
            prop_assert_eq!(c.eval(&t).to_bits(), t.eval(qx, qy).to_bits());
            prop_assert_eq!(c.eval(&u).to_bits(), u.eval(qx, qy).to_bits());
            prop_assert_eq!(c.eval(&other).to_bits(), other.eval(qx, qy).to_bits());
            prop_assert!(t.cell(f64::NAN, qy).eval(&u).is_nan());
            prop_assert!(t.cell(qx, f64::NAN).eval(&other).is_nan());
        }
    }
}
