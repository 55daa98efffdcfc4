//! Fuzz-style properties of the cycle readers: mutated cycle files (LOG_SCHEMA, FASTSim, a
//! mapped logger export, random bytes) and random point vectors never panic; every cycle
//! accepted keeps the documented invariants (at least 2 points, time finite and strictly
//! increasing, speed finite and >= 0, grade finite, and with the default checks speed <= 500 km/h
//! and grade within -50..50 %); every rejection names the file (or the cycle) and, for a bad
//! point, its row.
//!
//! `P2SIM_FUZZ_CASES=N` sets the number of cases of every property (`scripts/fuzz.sh`).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::LazyLock;

use plant_cycles::{Cycle, CycleError};
use plant_data::{ColumnMap, GapPolicy, LogError, ReadOptions};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::TestCaseError;

/// Longest error message accepted, bytes.
const MAX_MESSAGE: usize = 1000;

/// `default` cases unless `P2SIM_FUZZ_CASES` says otherwise.
fn config(default: u32) -> ProptestConfig {
    let cases = std::env::var("P2SIM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        cases,
        max_shrink_iters: 4096,
        ..ProptestConfig::default()
    }
}

/// A logger export read as a cycle: speed, and a grade derived from elevation.
const CYCLE_MAP: &str = r#"{
  "name": "cycle_map",
  "columns": {
    "time": {"from": "Time [s]"},
    "vehicle_speed": {"from": "Velocity [km/h]"},
    "road_grade": {"derive": "grade_from_elevation", "from": "Elevation [m]",
                   "speed": "Velocity [km/h]", "window_m": 30, "optional": true}
  },
  "keep_unmapped": false,
  "repeated_time": "keep_last"
}"#;

static MAPS: LazyLock<Vec<ColumnMap>> = LazyLock::new(|| {
    vec![
        ColumnMap::builtin("fastsim_cycle").unwrap(),
        ColumnMap::from_json("cycle_map", CYCLE_MAP).unwrap(),
    ]
});

fn options() -> [ReadOptions; 4] {
    [
        ReadOptions::default(),
        ReadOptions::PERMISSIVE,
        ReadOptions {
            gaps: GapPolicy::Hold,
            ..ReadOptions::default()
        },
        ReadOptions {
            gaps: GapPolicy::Split,
            ..ReadOptions::default()
        },
    ]
}

/// A fresh file path in this process's temporary folder.
fn temp_path(ext: &str) -> PathBuf {
    static DIR: LazyLock<PathBuf> = LazyLock::new(|| {
        let d = std::env::temp_dir().join(format!("p2sim_cycles_fuzz_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    });
    static N: AtomicUsize = AtomicUsize::new(0);
    DIR.join(format!("c{}.{ext}", N.fetch_add(1, Ordering::Relaxed)))
}

// ---------------------------------------------------------------------------------------------
// Checks

/// The documented invariants of a cycle; `plausible`: the default checks were on.
fn check_cycle(c: &Cycle, plausible: bool, what: &str) -> Result<(), TestCaseError> {
    let n = c.time.len();
    prop_assert!(n >= 2, "{}: {} points", what, n);
    prop_assert_eq!(c.speed.len(), n, "{}", what);
    if let Some(g) = &c.grade {
        prop_assert_eq!(g.len(), n, "{}", what);
    }
    for i in 0..n {
        let t = c.time[i];
        prop_assert!(t.is_finite(), "{}: time[{}] = {}", what, i, t);
        if i > 0 {
            prop_assert!(
                t > c.time[i - 1],
                "{}: time[{}] = {:e} <= {:e}",
                what,
                i,
                t,
                c.time[i - 1]
            );
        }
        let v = c.speed[i];
        prop_assert!(v.is_finite() && v >= 0.0, "{}: speed[{}] = {}", what, i, v);
        if plausible {
            prop_assert!(
                v * 3.6 <= 500.0,
                "{}: speed[{}] = {} km/h",
                what,
                i,
                v * 3.6
            );
            prop_assert!(t.abs() <= 1e10, "{}: time[{}] = {}", what, i, t);
        }
        if let Some(g) = &c.grade {
            prop_assert!(g[i].is_finite(), "{}: grade[{}] = {}", what, i, g[i]);
            if plausible {
                prop_assert!(
                    (-50.0..=50.0).contains(&g[i]),
                    "{}: grade[{}] = {}",
                    what,
                    i,
                    g[i]
                );
            }
        }
    }
    // What a cycle offers stays finite and consistent.
    prop_assert!(c.duration().is_finite() && c.duration() > 0.0, "{}", what);
    prop_assert!(c.max_speed().is_finite(), "{}", what);
    for k in 0..=4 {
        let t = c.time[0] + c.duration() * (k as f64 - 0.5) / 3.0;
        prop_assert!(c.speed_at(t).is_finite(), "{}: speed_at({})", what, t);
        prop_assert!(c.grade_at(t).is_finite(), "{}: grade_at({})", what, t);
    }
    let log = c.to_log();
    prop_assert!(log.is_ok(), "{}: to_log: {:?}", what, log.err());
    let back = Cycle::from_log_with(&log.unwrap(), &ReadOptions::PERMISSIVE);
    prop_assert!(
        back.is_ok(),
        "{}: from_log of to_log: {:?}",
        what,
        back.err()
    );
    Ok(())
}

/// An error about `file`: its message starts with the file, names the row of a bad point and
/// stays short.
fn check_error(e: &CycleError, file: &str, rows: u64, what: &str) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(
        msg.len() < MAX_MESSAGE,
        "{}: message of {} bytes: {}",
        what,
        msg.len(),
        msg.chars().take(300).collect::<String>()
    );
    let named = match e {
        CycleError::Log(LogError::InvalidMap { .. }) => msg.starts_with("column map"),
        CycleError::Log(l) => l.file() == file && msg.starts_with(file),
        CycleError::Invalid { file: f, .. } | CycleError::Unusable { file: f, .. } => {
            f == file && msg.starts_with(file)
        }
        CycleError::Unknown { .. } => false,
    };
    prop_assert!(named, "{}: the error does not name {}: {}", what, file, msg);
    let row = match e {
        CycleError::Invalid { row, .. } => Some(*row),
        CycleError::Log(l) => l.row(),
        _ => None,
    };
    if let Some(r) = row {
        prop_assert!(
            r >= 1 && r <= rows,
            "{}: row {} of {}: {}",
            what,
            r,
            rows,
            msg
        );
        if let CycleError::Invalid { .. } = e {
            prop_assert!(
                msg.contains(&format!("row {r}")),
                "{}: row not named: {}",
                what,
                msg
            );
        }
    }
    Ok(())
}

/// Writes `bytes` to a fresh file and reads it every way; the file is removed afterwards.
fn read_file_everywhere(bytes: &[u8], ext: &str) -> Result<(), TestCaseError> {
    let path = temp_path(ext);
    std::fs::write(&path, bytes).unwrap();
    let r = read_all(&path, bytes);
    let _ = std::fs::remove_file(&path);
    r
}

fn read_all(path: &Path, bytes: &[u8]) -> Result<(), TestCaseError> {
    let file = path.display().to_string();
    let rows = bytes.iter().filter(|&&b| b == b'\n' || b == b'\r').count() as u64 + 2;
    let maps: Vec<Option<&ColumnMap>> =
        std::iter::once(None).chain(MAPS.iter().map(Some)).collect();
    for map in maps {
        for opts in options() {
            let what = format!(
                "{}, map {}, {:?}",
                file,
                map.map_or("(none)", |m| m.name.as_str()),
                opts
            );
            match Cycle::from_csv_with(path, map, &opts) {
                Ok(c) => {
                    let stem = path.file_stem().unwrap().to_string_lossy();
                    let stem = stem.strip_suffix(".csv").unwrap_or(&stem);
                    prop_assert_eq!(&c.name, stem, "{}", what);
                    check_cycle(&c, !opts.allow_implausible, &what)?;
                }
                Err(e) => check_error(&e, &file, rows, &what)?,
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Valid cycle files and their edits

#[derive(Debug, Clone)]
struct Table {
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
    crlf: bool,
}

impl Table {
    fn to_bytes(&self) -> Vec<u8> {
        let nl = if self.crlf { "\r\n" } else { "\n" };
        let mut s = self.headers.join(",");
        s.push_str(nl);
        for r in &self.rows {
            s.push_str(&r.join(","));
            s.push_str(nl);
        }
        s.into_bytes()
    }
}

/// (headers, speed scale from m/s to the file's unit, grade scale from % to the file's).
const STYLES: &[(&[&str], f64, f64)] = &[
    (&["time", "vehicle_speed", "road_grade"], 3.6, 1.0),
    (&["time", "vehicle_speed[mph]"], 1.0 / 0.44704, 1.0),
    (
        &["time", "vehicle_speed[m/s]", "road_grade[%]", "gear"],
        1.0,
        1.0,
    ),
    (&["cycSecs", "cycMps", "cycGrade", "cycRoadType"], 1.0, 0.01),
    (&["Time [s]", "Velocity [km/h]", "Elevation [m]"], 3.6, 1.0),
];
const DT: &[f64] = &[1.0, 0.1, 0.5, 10.0, 1e-3];
const T0: &[f64] = &[0.0, 5.0, -20.0, 1e6];

fn fmt(v: f64) -> String {
    format!("{v}")
}

fn table() -> impl Strategy<Value = Table> {
    (
        0..STYLES.len(),
        0..DT.len(),
        0..T0.len(),
        prop::collection::vec((0.0f64..40.0, -8.0f64..8.0), 2..40),
    )
        .prop_map(|(style, dt, t0, pts)| {
            let (headers, vs, gs) = STYLES[style];
            let (dt, t0) = (DT[dt], T0[t0]);
            let rows = pts
                .iter()
                .enumerate()
                .map(|(i, &(v, g))| {
                    let v = (v * 100.0).round() / 100.0;
                    let mut r = vec![fmt(t0 + i as f64 * dt), fmt(v * vs)];
                    match headers.len() {
                        2 => {}
                        3 if headers[2].starts_with("Elevation") => r.push("120".into()),
                        3 => r.push(fmt((g * 10.0).round() / 10.0 * gs)),
                        _ => {
                            r.push(fmt((g * 10.0).round() / 10.0 * gs));
                            r.push("0".into());
                        }
                    }
                    r
                })
                .collect();
            Table {
                headers: headers.iter().map(|h| h.to_string()).collect(),
                rows,
                crlf: false,
            }
        })
}

/// Text put into a cell or a header.
fn junk() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("abc".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("-1e30".to_string()),
        Just("1e30".to_string()),
        Just("-5".to_string()),
        Just("501".to_string()),
        Just("1e999".to_string()),
        Just(String::new()),
        Just("NaN".to_string()),
        Just("x".repeat(5000)),
        Just("\"".to_string()),
        any::<f64>().prop_map(|v| v.to_string()),
        (-1e3f64..1e3).prop_map(|v| v.to_string()),
        "[ -~]{0,12}",
    ]
}

#[derive(Debug, Clone)]
enum Edit {
    DeleteRow(Index),
    DuplicateRow(Index),
    SwapRows(Index, Index),
    DropCell(Index, Index),
    AddCell(Index, String),
    ReplaceCell(Index, Index, String),
    Header(Index, String),
    UnknownUnit(Index),
    RemoveColumn(Index),
    DuplicateColumn(Index),
    TimeJump(Index, f64),
    ReverseTimes(Index, Index),
    KeepRows(usize),
    Crlf,
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<Index>().prop_map(Edit::DeleteRow),
        any::<Index>().prop_map(Edit::DuplicateRow),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::SwapRows(a, b)),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::DropCell(a, b)),
        (any::<Index>(), junk()).prop_map(|(a, s)| Edit::AddCell(a, s)),
        (any::<Index>(), any::<Index>(), junk()).prop_map(|(a, b, s)| Edit::ReplaceCell(a, b, s)),
        (any::<Index>(), any::<Index>(), junk()).prop_map(|(a, b, s)| Edit::ReplaceCell(a, b, s)),
        (any::<Index>(), junk()).prop_map(|(a, s)| Edit::Header(a, s)),
        any::<Index>().prop_map(Edit::UnknownUnit),
        any::<Index>().prop_map(Edit::RemoveColumn),
        any::<Index>().prop_map(Edit::DuplicateColumn),
        (
            any::<Index>(),
            prop_oneof![
                Just(1e4),
                Just(1e6),
                Just(1e10),
                Just(-1e9),
                Just(1e308),
                1.0f64..1e5
            ]
        )
            .prop_map(|(a, j)| Edit::TimeJump(a, j)),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::ReverseTimes(a, b)),
        (0usize..3).prop_map(Edit::KeepRows),
        Just(Edit::Crlf),
    ]
}

fn apply(t: &mut Table, e: &Edit) {
    let nrows = t.rows.len();
    let ncols = t.headers.len();
    match e {
        Edit::DeleteRow(i) if nrows > 0 => {
            t.rows.remove(i.index(nrows));
        }
        Edit::DuplicateRow(i) if nrows > 0 => {
            let k = i.index(nrows);
            let r = t.rows[k].clone();
            t.rows.insert(k, r);
        }
        Edit::SwapRows(a, b) if nrows > 0 => t.rows.swap(a.index(nrows), b.index(nrows)),
        Edit::DropCell(i, j) if nrows > 0 => {
            let r = &mut t.rows[i.index(nrows)];
            if !r.is_empty() {
                let k = j.index(r.len());
                r.remove(k);
            }
        }
        Edit::AddCell(i, s) if nrows > 0 => t.rows[i.index(nrows)].push(s.clone()),
        Edit::ReplaceCell(i, j, s) if nrows > 0 => {
            let r = &mut t.rows[i.index(nrows)];
            if !r.is_empty() {
                let k = j.index(r.len());
                r[k] = s.clone();
            }
        }
        Edit::Header(j, s) if ncols > 0 => t.headers[j.index(ncols)] = s.clone(),
        Edit::UnknownUnit(j) if ncols > 0 => {
            let k = j.index(ncols);
            let name = plant_data::signals::split_header(&t.headers[k])
                .0
                .to_string();
            t.headers[k] = format!("{name}[furlong]");
        }
        Edit::RemoveColumn(j) if ncols > 0 => {
            let k = j.index(ncols);
            t.headers.remove(k);
            for r in &mut t.rows {
                if k < r.len() {
                    r.remove(k);
                }
            }
        }
        Edit::DuplicateColumn(j) if ncols > 0 => {
            let k = j.index(ncols);
            t.headers.push(t.headers[k].clone());
            for r in &mut t.rows {
                let v = r.get(k).cloned().unwrap_or_default();
                r.push(v);
            }
        }
        Edit::TimeJump(i, dt) if nrows > 0 => {
            for r in t.rows.iter_mut().skip(i.index(nrows)) {
                if let Some(v) = r.first().and_then(|c| c.trim().parse::<f64>().ok()) {
                    r[0] = fmt(v + dt);
                }
            }
        }
        Edit::ReverseTimes(a, b) if nrows > 0 => {
            let (a, b) = (a.index(nrows), b.index(nrows));
            if !t.rows[a].is_empty() && !t.rows[b].is_empty() {
                let ta = t.rows[a][0].clone();
                t.rows[a][0] = std::mem::replace(&mut t.rows[b][0], ta);
            }
        }
        Edit::KeepRows(n) => t.rows.truncate(*n),
        Edit::Crlf => t.crlf = true,
        _ => {}
    }
}

// ---------------------------------------------------------------------------------------------
// Point vectors

/// A value for a point: ordinary, or one a cycle must refuse (NaN, inf, negative, huge).
fn value(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => lo..hi,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(-1.0),
        1 => Just(-1e-300),
        1 => Just(1e308),
        1 => Just(-1e308),
        1 => Just(1e10),
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => any::<f64>(),
    ]
}

/// Points: time from increments (mostly positive), speed (m/s), grade (%), each sometimes
/// replaced by a special value; lengths sometimes differ.
fn points() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Option<Vec<f64>>)> {
    (
        value(-100.0, 100.0),
        prop::collection::vec(value(0.0, 5.0), 0..30),
        prop::collection::vec(value(0.0, 60.0), 0..30),
        prop::option::of(prop::collection::vec(value(-20.0, 20.0), 0..30)),
        0usize..4,
    )
        .prop_map(|(t0, steps, mut speed, mut grade, fix)| {
            let mut time = Vec::with_capacity(steps.len());
            let mut t = t0;
            for d in steps {
                time.push(t);
                t += d;
            }
            // Most cases with equal lengths, so that the point checks are reached.
            if fix > 0 {
                let n = time.len();
                speed.resize(n, 1.0);
                if let Some(g) = grade.as_mut() {
                    g.resize(n, 0.0);
                }
            }
            (time, speed, grade)
        })
}

// ---------------------------------------------------------------------------------------------
// Properties

proptest! {
    #![proptest_config(config(256))]

    /// `Cycle::new` on random points: a cycle keeps the invariants, an error names the cycle
    /// and, for a bad point, its 1-based index.
    #[test]
    fn new_on_random_points(
        (time, speed, grade) in points(),
        name in prop_oneof![Just("c".to_string()), "[a-z0-9_]{1,20}"],
    ) {
        let n = time.len() as u64;
        match Cycle::new(name.clone(), time, speed, grade) {
            Ok(c) => {
                prop_assert_eq!(&c.name, &name);
                check_cycle(&c, true, "new")?;
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.starts_with(&format!("{name}: ")), "{}", msg);
                prop_assert!(msg.len() < MAX_MESSAGE, "{}", msg);
                match &e {
                    CycleError::Invalid { row, file, .. } => {
                        prop_assert_eq!(file, &name);
                        prop_assert!(*row >= 1 && *row <= n, "row {} of {}: {}", row, n, msg);
                        prop_assert!(msg.contains(&format!("row {row}")), "{}", msg);
                    }
                    CycleError::Unusable { file, .. } => prop_assert_eq!(file, &name),
                    other => prop_assert!(false, "unexpected error {:?}", other),
                }
            }
        }
    }

    /// A valid cycle file reads (the generator is checked too).
    #[test]
    fn valid_cycle_files(t in table()) {
        let bytes = t.to_bytes();
        let path = temp_path("csv");
        std::fs::write(&path, &bytes).unwrap();
        let map = if t.headers[0] == "Time [s]" { Some(&MAPS[1]) } else { None };
        let r = Cycle::from_csv_with(&path, map, &ReadOptions::default());
        let _ = std::fs::remove_file(&path);
        prop_assert!(r.is_ok(), "a valid cycle refused: {:?}", r.err());
        prop_assert_eq!(r.unwrap().len(), t.rows.len());
        read_file_everywhere(&bytes, "csv")?;
    }

    /// Mutated cycle files: no panic, the invariants or an error naming the file and row.
    #[test]
    fn edited_cycle_files(
        t in table(),
        edits in prop::collection::vec(edit(), 1..5),
    ) {
        let mut t = t;
        for e in &edits {
            apply(&mut t, e);
        }
        read_file_everywhere(&t.to_bytes(), "csv")?;
    }

    /// Random bytes as a cycle file, plain and as a `.csv.gz` (the decoder on junk).
    #[test]
    fn random_cycle_files(
        bytes in prop::collection::vec(any::<u8>(), 0..1500),
        gz in any::<bool>(),
    ) {
        read_file_everywhere(&bytes, if gz { "csv.gz" } else { "csv" })?;
    }
}
