//! # plant-cycles
//!
//! For: drive cycles, shipped or taken from a log. Depends on: plant-core and plant-data
//! (log reading).
//!
//! Standard drive cycles and cycles from measured logs.
//!
//! A [`Cycle`] is a speed trace (time in s, speed in m/s) with an optional road grade (%).
//! Shipped cycles ([`Cycle::builtin`], [`Cycle::builtin_names`]): `udds`, `hwfet`, `us06`,
//! `wltc_3b` (also `wltc3b`, `wltc`), `wltc_3a` (also `wltc3a`) and `nedc`, embedded from
//! `cycles/data`. Those files come from NREL FASTSim's resources (Apache-2.0; see
//! `cycles/data/FASTSIM_LICENSE_Apache-2.0.txt` and `cycles/data/FASTSIM_NOTICE.txt`, which must
//! stay with them; `nedc.csv` comes from FASTSim's earlier BSD-3-style branch) and hold the
//! public regulatory schedules (US EPA 40 CFR Part 86 App. I, UNECE GTR No. 15, UNECE R83/R101).
//! Origin and checks: `cycles/data/SOURCE.txt`.
//!
//! Any LOG_SCHEMA CSV with `time` and `vehicle_speed` (km/h, or a bracketed unit), and an
//! optional `road_grade`, is a cycle too ([`Cycle::from_csv`], [`Cycle::from_log`]); so is a
//! FASTSim cycle file (`cycSecs`, `cycMps`, `cycGrade`).

use std::path::Path;

use plant_core::text::num;
use plant_data::{ColumnMap, Log, LogError, ReadOptions, Sampler};
use thiserror::Error;

/// An error building, reading or transforming a cycle.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CycleError {
    /// The file could not be read as a log (names file, row and column).
    #[error(transparent)]
    Log(#[from] LogError),
    /// A bad point. `row` is the line number in the file for a cycle read from a file, else the
    /// 1-based point index.
    #[error("{file}: row {row}: {message}")]
    Invalid {
        /// File or cycle name.
        file: String,
        /// Line number in the file (or 1-based point index).
        row: u64,
        /// What is wrong.
        message: String,
    },
    /// A cycle that cannot be used as a whole (too short, lengths differ, bad argument).
    #[error("{file}: {message}")]
    Unusable {
        /// File or cycle name.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A name that is neither a shipped cycle nor an existing file.
    #[error("unknown cycle \"{name}\": not a shipped cycle ({known}) nor an existing file")]
    Unknown {
        /// The name asked for.
        name: String,
        /// The shipped names, comma-separated.
        known: String,
    },
}

/// A drive cycle: speed (and optionally grade) versus time.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    /// Cycle name (`udds`, or the file stem of a cycle read from a file).
    pub name: String,
    /// Time, s, strictly increasing (need not be evenly spaced).
    pub time: Vec<f64>,
    /// Speed, m/s, finite and >= 0.
    pub speed: Vec<f64>,
    /// Road grade, % (positive uphill), one per point; `None` for a flat cycle.
    pub grade: Option<Vec<f64>>,
}

const BUILTIN: &[(&str, &str)] = &[
    ("udds", include_str!("../data/udds.csv")),
    ("hwfet", include_str!("../data/hwfet.csv")),
    ("us06", include_str!("../data/us06.csv")),
    ("wltc_3b", include_str!("../data/wltc_3b.csv")),
    ("wltc_3a", include_str!("../data/wltc_3a.csv")),
    ("nedc", include_str!("../data/nedc.csv")),
];

const NAMES: &[&str] = &["udds", "hwfet", "us06", "wltc_3b", "wltc_3a", "nedc"];

fn canonical_name(name: &str) -> Option<&'static str> {
    let n = name.trim().to_ascii_lowercase().replace('-', "_");
    let n = match n.as_str() {
        "wltc" | "wltc3b" | "wltc_3b" | "wltc_class3b" => "wltc_3b",
        "wltc3a" | "wltc_3a" | "wltc_class3a" => "wltc_3a",
        "ftp72" | "la4" => "udds",
        "hwfet" | "hfet" => "hwfet",
        "nedc" => "nedc",
        "udds" => "udds",
        "us06" => "us06",
        _ => return None,
    };
    NAMES.iter().copied().find(|k| *k == n)
}

fn stem(source: &str) -> String {
    let file = Path::new(source)
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let file = file.strip_suffix(".gz").unwrap_or(&file);
    let file = file.strip_suffix(".csv").unwrap_or(file);
    if file.is_empty() {
        source.to_string()
    } else {
        file.to_string()
    }
}

fn fastsim_map() -> Result<ColumnMap, CycleError> {
    ColumnMap::builtin("fastsim_cycle").ok_or_else(|| CycleError::Unusable {
        file: "fastsim_cycle".into(),
        message: "shipped column map missing".into(),
    })
}

impl Cycle {
    /// A cycle from its points, checked: equal lengths, at least 2 points, time finite and
    /// strictly increasing, speed (m/s) finite and >= 0, grade (%) finite. Errors name the
    /// 1-based point.
    pub fn new(
        name: impl Into<String>,
        time: Vec<f64>,
        speed: Vec<f64>,
        grade: Option<Vec<f64>>,
    ) -> Result<Cycle, CycleError> {
        let c = Cycle {
            name: name.into(),
            time,
            speed,
            grade,
        };
        c.check(&|i| i as u64 + 1, true)?;
        Ok(c)
    }

    /// Checks lengths, finiteness, increasing time, non-negative speed and, when `plausible`,
    /// the LOG_SCHEMA plausible ranges of time, speed and grade (`docs/LOG_SCHEMA.md`).
    fn check(&self, row: &dyn Fn(usize) -> u64, plausible: bool) -> Result<(), CycleError> {
        let file = &self.name;
        let n = self.time.len();
        let grade_len = self.grade.as_ref().map_or(n, Vec::len);
        if self.speed.len() != n || grade_len != n {
            return Err(CycleError::Unusable {
                file: file.clone(),
                message: format!(
                    "{} times, {} speeds, {} grades",
                    n,
                    self.speed.len(),
                    grade_len
                ),
            });
        }
        if n < 2 {
            return Err(CycleError::Unusable {
                file: file.clone(),
                message: format!("{n} point(s): a cycle needs at least 2"),
            });
        }
        let bad = |i: usize, message: String| CycleError::Invalid {
            file: file.clone(),
            row: row(i),
            message,
        };
        let range = |name: &str| {
            plant_data::signal(name)
                .map(|s| s.range)
                .unwrap_or((f64::NEG_INFINITY, f64::INFINITY))
        };
        let (t_range, v_range, g_range) =
            (range("time"), range("vehicle_speed"), range("road_grade"));
        let outside = |x: f64, r: (f64, f64)| plausible && !(x >= r.0 && x <= r.1);
        let implausible = |what: &str, x: f64, unit: &str, r: (f64, f64)| {
            format!(
                "{what} {} {unit} is outside the plausible range {}..{} {unit} \
                 (docs/LOG_SCHEMA.md; --allow-implausible accepts it)",
                num(x),
                num(r.0),
                num(r.1)
            )
        };
        for i in 0..n {
            let t = self.time[i];
            if !t.is_finite() {
                return Err(bad(i, format!("time {} is not finite", num(t))));
            }
            if outside(t, t_range) {
                return Err(bad(i, implausible("time", t, "s", t_range)));
            }
            if i > 0 && t <= self.time[i - 1] {
                return Err(bad(
                    i,
                    format!(
                        "time {} s does not increase (previous {} s)",
                        num(t),
                        num(self.time[i - 1])
                    ),
                ));
            }
            let v = self.speed[i];
            if !v.is_finite() {
                return Err(bad(i, format!("speed {} is not finite", num(v))));
            }
            if v < 0.0 {
                return Err(bad(i, format!("speed {} km/h is negative", num(v * 3.6))));
            }
            if outside(v * 3.6, v_range) {
                return Err(bad(i, implausible("speed", v * 3.6, "km/h", v_range)));
            }
            if let Some(g) = &self.grade {
                if !g[i].is_finite() {
                    return Err(bad(i, format!("grade {} is not finite", num(g[i]))));
                }
                if outside(g[i], g_range) {
                    return Err(bad(i, implausible("grade", g[i], "%", g_range)));
                }
            }
        }
        Ok(())
    }

    /// A shipped cycle: `udds`, `hwfet`, `us06`, `wltc_3b` (also `wltc3b`, `wltc`), `wltc_3a`
    /// (also `wltc3a`), `nedc` (case-insensitive). The shipped files have zero grade: `grade`
    /// is `None`.
    pub fn builtin(name: &str) -> Option<Cycle> {
        let key = canonical_name(name)?;
        let text = BUILTIN.iter().find(|(n, _)| *n == key)?.1;
        let map = fastsim_map().ok()?;
        let log = Log::from_reader(&format!("{key}.csv"), text.as_bytes(), Some(&map)).ok()?;
        let mut c = Cycle::from_log(&log).ok()?;
        c.name = key.to_string();
        if c.grade
            .as_ref()
            .is_some_and(|g| g.iter().all(|&x| x == 0.0))
        {
            c.grade = None;
        }
        Some(c)
    }

    /// Names of the shipped cycles (canonical spellings).
    pub fn builtin_names() -> &'static [&'static str] {
        NAMES
    }

    /// Reads a cycle from a CSV (or `.csv.gz`) file: a LOG_SCHEMA log with `time` and
    /// `vehicle_speed` (km/h unless bracketed, e.g. `vehicle_speed[m/s]`) and an optional
    /// `road_grade`, or a FASTSim cycle file (`cycSecs`, `cycMps`, `cycGrade`). Errors name the
    /// file and row.
    pub fn from_csv(path: &Path) -> Result<Cycle, CycleError> {
        Cycle::from_csv_with(path, None, &ReadOptions::default())
    }

    /// Reads a cycle from a file through a column map (see [`plant_data::maps`]).
    pub fn from_csv_with_map(path: &Path, map: &ColumnMap) -> Result<Cycle, CycleError> {
        Cycle::from_csv_with(path, Some(map), &ReadOptions::default())
    }

    /// Reads a cycle from a file, through `map` when given (else as [`Cycle::from_csv`]:
    /// LOG_SCHEMA or FASTSim), with the reader's checks `opts` (plausible ranges, gaps). A
    /// measured log is a cycle: its `vehicle_speed` and `road_grade`.
    pub fn from_csv_with(
        path: &Path,
        map: Option<&ColumnMap>,
        opts: &ReadOptions,
    ) -> Result<Cycle, CycleError> {
        if let Some(m) = map {
            return Cycle::from_log_with(&Log::read_with(path, Some(m), opts)?, opts);
        }
        match Log::read_with(path, None, opts) {
            Ok(log) => Cycle::from_log_with(&log, opts),
            Err(LogError::MissingColumn { column, .. }) if column == "time" => {
                let log = Log::read_with(path, Some(&fastsim_map()?), opts)?;
                Cycle::from_log_with(&log, opts)
            }
            Err(e) => Err(e.into()),
        }
    }

    /// The cycle of a log: `vehicle_speed` (required) and `road_grade` when present. The name
    /// is the file stem of [`Log::source`]. Errors name the row of the log's file.
    pub fn from_log(log: &Log) -> Result<Cycle, CycleError> {
        Cycle::from_log_with(log, &ReadOptions::default())
    }

    /// [`Cycle::from_log`], with the plausible ranges checked unless `opts` allows otherwise.
    pub fn from_log_with(log: &Log, opts: &ReadOptions) -> Result<Cycle, CycleError> {
        log.require(&["vehicle_speed"])?;
        let kmh = log.values("vehicle_speed").unwrap_or(&[]);
        let speed: Vec<f64> = kmh.iter().map(|v| v / 3.6).collect();
        let grade = log.values("road_grade").map(<[f64]>::to_vec);
        let c = Cycle {
            name: stem(&log.source),
            time: log.time.clone(),
            speed,
            grade,
        };
        c.check(
            &|i| log.line_of(i).unwrap_or(i as u64 + 1),
            !opts.allow_implausible,
        )
        .map_err(|e| match e {
            CycleError::Invalid { row, message, .. } => CycleError::Invalid {
                file: log.source.clone(),
                row,
                message,
            },
            CycleError::Unusable { message, .. } => CycleError::Unusable {
                file: log.source.clone(),
                message,
            },
            e => e,
        })?;
        Ok(c)
    }

    /// A shipped cycle by name, or else a cycle file at the path `name_or_path`.
    pub fn load(name_or_path: &str) -> Result<Cycle, CycleError> {
        Cycle::load_with(name_or_path, None, &ReadOptions::default())
    }

    /// A shipped cycle by name, or else a cycle file read through `map` (when given) with the
    /// reader's checks `opts`.
    pub fn load_with(
        name_or_path: &str,
        map: Option<&ColumnMap>,
        opts: &ReadOptions,
    ) -> Result<Cycle, CycleError> {
        if map.is_none() {
            if let Some(c) = Cycle::builtin(name_or_path) {
                return Ok(c);
            }
        }
        let path = Path::new(name_or_path);
        // Any existing file that is not a folder (a FIFO, a process substitution too).
        if path.exists() && !path.is_dir() {
            return Cycle::from_csv_with(path, map, opts);
        }
        Err(CycleError::Unknown {
            name: name_or_path.to_string(),
            known: NAMES.join(", "),
        })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether the cycle has no points (never true for a checked cycle).
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Last time minus first time, s.
    pub fn duration(&self) -> f64 {
        match (self.time.first(), self.time.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Distance of the speed trace (trapezoidal integration), km.
    pub fn distance_km(&self) -> f64 {
        let mut d = 0.0;
        for i in 1..self.time.len() {
            d += 0.5 * (self.speed[i] + self.speed[i - 1]) * (self.time[i] - self.time[i - 1]);
        }
        d / 1000.0
    }

    /// Highest speed, m/s.
    pub fn max_speed(&self) -> f64 {
        self.speed.iter().copied().fold(0.0, f64::max)
    }

    /// Speed at `t` (m/s), linear interpolation, clamped outside the cycle (binary search;
    /// use [`Cycle::speed_sampler`] for stepping).
    pub fn speed_at(&self, t: f64) -> f64 {
        interp(&self.time, &self.speed, t)
    }

    /// Grade at `t` (%), linear interpolation, clamped; 0 for a flat cycle.
    pub fn grade_at(&self, t: f64) -> f64 {
        self.grade
            .as_ref()
            .map_or(0.0, |g| interp(&self.time, g, t))
    }

    /// A [`Sampler`] over the speed (m/s) for O(1) sequential sampling (`linear`, and `slope`
    /// for the reference acceleration).
    pub fn speed_sampler(&self) -> Sampler {
        Sampler::new(self.time.clone(), self.speed.clone())
    }

    /// A [`Sampler`] over the grade (%), `None` for a flat cycle.
    pub fn grade_sampler(&self) -> Option<Sampler> {
        self.grade
            .as_ref()
            .map(|g| Sampler::new(self.time.clone(), g.clone()))
    }

    /// The cycle resampled on a uniform grid `time[0] + k * dt` up to the last time (linear
    /// interpolation of speed and grade). Errors when `dt` is not positive and finite.
    pub fn resample(&self, dt: f64) -> Result<Cycle, CycleError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(CycleError::Unusable {
                file: self.name.clone(),
                message: format!("resample step {dt} s must be positive"),
            });
        }
        let t0 = self.time.first().copied().unwrap_or(0.0);
        let steps = (self.duration() / dt * (1.0 + 1e-12) + 1e-9).floor() as usize;
        let time: Vec<f64> = (0..=steps).map(|k| t0 + k as f64 * dt).collect();
        let mut sv = self.speed_sampler();
        let speed = time.iter().map(|&t| sv.linear(t).max(0.0)).collect();
        let grade = self
            .grade_sampler()
            .map(|mut s| time.iter().map(|&t| s.linear(t)).collect());
        Cycle::new(self.name.clone(), time, speed, grade)
    }

    /// The period of the cycle played back to back, s: its duration plus one first-step
    /// interval (`time[1] - time[0]`); 0 for a cycle of fewer than two points.
    pub fn period(&self) -> f64 {
        if self.time.len() < 2 {
            return 0.0;
        }
        self.duration() + (self.time[1] - self.time[0])
    }

    /// The cycle played `n` times back to back (`n` <= 1: unchanged). Each repetition starts
    /// one [`period`](Cycle::period) after the previous one.
    pub fn repeat(&self, n: usize) -> Cycle {
        if n <= 1 || self.time.len() < 2 {
            return self.clone();
        }
        let period = self.period();
        let mut c = Cycle {
            name: format!("{}x{n}", self.name),
            time: Vec::with_capacity(self.len() * n),
            speed: Vec::with_capacity(self.len() * n),
            grade: self.grade.as_ref().map(|g| Vec::with_capacity(g.len() * n)),
        };
        for k in 0..n {
            let off = k as f64 * period;
            c.time.extend(self.time.iter().map(|t| t + off));
            c.speed.extend_from_slice(&self.speed);
            if let (Some(dst), Some(src)) = (c.grade.as_mut(), self.grade.as_ref()) {
                dst.extend_from_slice(src);
            }
        }
        c
    }

    /// The cycle as a LOG_SCHEMA log (`vehicle_speed` in km/h, `road_grade` when present).
    /// Errors only for a cycle whose public fields were made inconsistent.
    pub fn to_log(&self) -> Result<Log, LogError> {
        let mut log = Log::new(self.name.clone(), self.time.clone())?;
        let col = |name: &str, values: Vec<f64>| {
            let s = plant_data::signal(name);
            plant_data::Column {
                name: name.to_string(),
                unit: s.map_or("-", |s| s.unit).to_string(),
                quantity: s.map(|s| s.quantity),
                values,
            }
        };
        log.add_column(col(
            "vehicle_speed",
            self.speed.iter().map(|v| v * 3.6).collect(),
        ))?;
        if let Some(g) = &self.grade {
            log.add_column(col("road_grade", g.clone()))?;
        }
        Ok(log)
    }
}

/// Linear interpolation of `values` over `time` at `t`, clamped outside (binary search).
/// The lowest and highest speed of the piecewise-linear cycle `(time, speed)` over
/// `[t - half, t + half]` (clamped to the cycle's ends): its value at both window ends and at
/// every cycle point inside. The band of the drive-trace tolerance (40 CFR 86.115: within
/// +-1 s of the trace).
pub fn speed_band(time: &[f64], speed: &[f64], t: f64, half: f64) -> (f64, f64) {
    if time.is_empty() {
        return (0.0, 0.0);
    }
    let (a, b) = (t - half, t + half);
    let (va, vb) = (interp(time, speed, a), interp(time, speed, b));
    let (mut lo, mut hi) = (va.min(vb), va.max(vb));
    let i0 = time.partition_point(|&s| s <= a);
    for (&tk, &vk) in time[i0..].iter().zip(&speed[i0..]) {
        if tk >= b {
            break;
        }
        lo = lo.min(vk);
        hi = hi.max(vk);
    }
    (lo, hi)
}

fn interp(time: &[f64], values: &[f64], t: f64) -> f64 {
    let n = time.len().min(values.len());
    if n == 0 {
        return f64::NAN;
    }
    if t <= time[0] || n == 1 {
        return values[0];
    }
    if t >= time[n - 1] {
        return values[n - 1];
    }
    let k = time[..n].partition_point(|&x| x <= t);
    let (t0, t1) = (time[k - 1], time[k]);
    values[k - 1] + (t - t0) / (t1 - t0) * (values[k] - values[k - 1])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    #[test]
    fn speed_band_of_a_launch() {
        // 0 until 10 s, then 1 m/s2 to 20 m/s at 30 s.
        let t = [0.0, 10.0, 30.0, 40.0];
        let v = [0.0, 0.0, 20.0, 20.0];
        assert_eq!(speed_band(&t, &v, 5.0, 1.0), (0.0, 0.0));
        let (lo, hi) = speed_band(&t, &v, 10.5, 1.0);
        assert!(lo == 0.0 && (hi - 1.5).abs() < 1e-12);
        let (lo, hi) = speed_band(&t, &v, 20.0, 1.0);
        assert!((lo - 9.0).abs() < 1e-12 && (hi - 11.0).abs() < 1e-12);
        // A peak inside the window counts; the ends clamp.
        let (lo, hi) = speed_band(&t, &v, 29.5, 1.0);
        assert!((lo - 18.5).abs() < 1e-12 && hi == 20.0);
        assert_eq!(speed_band(&t, &v, 45.0, 1.0), (20.0, 20.0));
        assert_eq!(speed_band(&t, &v, -3.0, 1.0), (0.0, 0.0));
    }

    use super::*;

    #[test]
    fn builtin_distances() {
        for (name, km, dur) in [
            ("udds", 11.99, 1369.0),
            ("hwfet", 16.51, 765.0),
            ("us06", 12.89, 600.0),
            ("wltc_3b", 23.27, 1800.0),
            ("nedc", 11.02, 1179.0),
        ] {
            let c = Cycle::builtin(name).unwrap();
            assert!(
                (c.distance_km() - km).abs() < 0.05,
                "{name}: {} km",
                c.distance_km()
            );
            assert_eq!(c.duration(), dur, "{name}");
            assert_eq!(c.name, name);
            assert!(c.grade.is_none());
        }
        // Class 3a (for vehicles with v_max < 120 km/h) differs from 3b in the medium and high
        // phases; both share the 131.3 km/h extra-high phase.
        let a = Cycle::builtin("wltc_3a").unwrap();
        assert!(
            (a.distance_km() - 23.19).abs() < 0.05,
            "{}",
            a.distance_km()
        );
        assert!((a.max_speed() * 3.6 - 131.3).abs() < 0.01);
    }

    #[test]
    fn aliases() {
        let b = Cycle::builtin("wltc_3b").unwrap();
        assert_eq!(Cycle::builtin("wltc").unwrap().speed, b.speed);
        assert_eq!(Cycle::builtin("WLTC3B").unwrap().speed, b.speed);
        assert_eq!(Cycle::builtin("wltc3a").unwrap().name, "wltc_3a");
        assert!(Cycle::builtin("nope").is_none());
        for n in Cycle::builtin_names() {
            assert!(Cycle::load(n).is_ok(), "{n}");
        }
        assert!(matches!(
            Cycle::load("nope"),
            Err(CycleError::Unknown { .. })
        ));
    }
}
