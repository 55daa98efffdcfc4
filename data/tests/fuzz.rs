//! Fuzz-style properties of the log reader and the column maps: random bytes, random edits of
//! valid logs and random edits of valid maps never panic; every log accepted keeps the
//! LOG_SCHEMA invariants (time finite and strictly increasing, columns as long as time, values
//! finite, and with the default checks inside their plausible range); every rejection is a
//! typed error whose message starts with the file (or map) it is about, names the row and
//! column its variant carries, and stays short.
//!
//! `P2SIM_FUZZ_CASES=N` sets the number of cases of every property (`scripts/fuzz.sh` runs
//! many more than the default).
#![allow(clippy::unwrap_used)]

use std::sync::LazyLock;

use plant_data::{ColumnMap, GapPolicy, Log, LogError, ReadOptions};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::TestCaseError;
use serde_json::Value;

/// The name every stream is read under.
const NAME: &str = "fuzz/log.csv";
/// The origin every map text is parsed under.
const MAP_ORIGIN: &str = "fuzz/map.json";
/// Longest error message accepted, bytes.
const MAX_MESSAGE: usize = 1000;

/// The first `n` bytes of `s` (fewer, at a character boundary).
fn head(s: &str, n: usize) -> &str {
    let mut n = n.min(s.len());
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    &s[..n]
}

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

/// A map for the `custom` style of generated log (time in ms, a sign flip, a unit from the
/// header, a clamp, a derived grade, repeated times dropped).
const FUZZ_MAP: &str = r#"{
  "name": "fuzz_map",
  "columns": {
    "time": {"from": "t_ms", "unit": "ms"},
    "battery_current": {"from": "I [A]", "scale": -1.0},
    "battery_voltage": {"from": "U", "unit": "V", "offset": 0.5},
    "vehicle_speed": {"from": "v [mph]"},
    "gear": {"from": "gear", "clamp": [0, 8]},
    "road_grade": {"derive": "grade_from_elevation", "from": "elev [m]", "speed": "v [mph]",
                   "window_m": 20, "optional": true}
  },
  "keep_unmapped": true,
  "repeated_time": "keep_first"
}"#;

/// A map over plain LOG_SCHEMA headers: signals mapped to themselves (the unit from the
/// header's bracket), a grade derived from a pass-through elevation, nothing else kept.
const PLAIN_MAP: &str = r#"{
  "name": "plain_map",
  "columns": {
    "time": {"from": "time"},
    "battery_current": {"from": "battery_current"},
    "vehicle_speed": {"from": "vehicle_speed"},
    "gear": {"from": "gear", "optional": true},
    "road_grade": {"derive": "grade_from_elevation", "from": "Elevation [m]",
                   "speed": "vehicle_speed"}
  },
  "keep_unmapped": false,
  "repeated_time": "keep_last"
}"#;

static MAPS: LazyLock<Vec<ColumnMap>> = LazyLock::new(|| {
    vec![
        ColumnMap::builtin("panasonic_18650pf").unwrap(),
        ColumnMap::builtin("bmw_i3_tum").unwrap(),
        ColumnMap::from_json("fuzz_map", FUZZ_MAP).unwrap(),
        ColumnMap::from_json("plain_map", PLAIN_MAP).unwrap(),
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

// ---------------------------------------------------------------------------------------------
// Checks

/// Upper bound of a row number in `bytes` (every line terminator counted, plus the last line).
fn line_bound(bytes: &[u8]) -> u64 {
    bytes.iter().filter(|&&b| b == b'\n' || b == b'\r').count() as u64 + 2
}

/// The invariants of a log that was read.
fn check_log(log: &Log, opts: &ReadOptions, what: &str) -> Result<(), TestCaseError> {
    prop_assert_eq!(&log.source, NAME, "{}", what);
    prop_assert!(!log.time.is_empty(), "{}: a log without rows", what);
    for (i, &t) in log.time.iter().enumerate() {
        prop_assert!(t.is_finite(), "{}: time[{}] = {}", what, i, t);
        if i > 0 {
            prop_assert!(
                t > log.time[i - 1],
                "{}: time[{}] = {:e} does not increase (previous {:e})",
                what,
                i,
                t,
                log.time[i - 1]
            );
        }
    }
    let time_sig = plant_data::signal("time").unwrap();
    if !opts.allow_implausible {
        for &t in &log.time {
            prop_assert!(time_sig.plausible(t), "{}: time {} implausible", what, t);
        }
    }
    for c in log.columns() {
        prop_assert_eq!(
            c.values.len(),
            log.time.len(),
            "{}: column {} has {} values for {} rows",
            what,
            &c.name,
            c.values.len(),
            log.time.len()
        );
        for (i, &v) in c.values.iter().enumerate() {
            prop_assert!(
                v.is_finite(),
                "{}: column {} row {} holds {}",
                what,
                &c.name,
                i,
                v
            );
        }
        if let Some(s) = c.signal() {
            prop_assert_eq!(c.unit.as_str(), s.unit, "{}: unit of {}", what, s.name);
            if !opts.allow_implausible {
                for (i, &v) in c.values.iter().enumerate() {
                    prop_assert!(
                        s.plausible(v),
                        "{}: {} = {} at row {} outside {:?}",
                        what,
                        s.name,
                        v,
                        i,
                        s.range
                    );
                }
            }
        }
        prop_assert!(
            log.column(&c.name).is_some(),
            "{}: {} not found",
            what,
            &c.name
        );
        // The row a column was first sampled at (where an initial state is read) is a row.
        let first = log.first_sampled(&c.name);
        prop_assert!(
            first.is_some_and(|r| r < log.len()),
            "{}: column {} first sampled at row {:?} of {}",
            what,
            &c.name,
            first,
            log.len()
        );
        // Sampling stays finite, inside and outside the log (values of opposite signs near
        // f64::MAX excepted: the interpolation `a + w * (b - a)` overflows between them).
        let (t0, t1) = (log.time[0], log.time[log.len() - 1]);
        let mut sampler = log.sampler(&c.name).unwrap();
        let bounded = c.values.iter().all(|v| v.abs() <= 1e300);
        for t in [t0 - 1.0, t0, 0.5 * (t0 + t1), t1, t1 + 1.0] {
            let (h, l) = (sampler.hold(t), sampler.linear(t));
            if !bounded {
                continue;
            }
            prop_assert!(
                h.is_finite() && l.is_finite(),
                "{}: {} at {}: {} {}",
                what,
                &c.name,
                t,
                h,
                l
            );
            prop_assert!(
                log.value_at(&c.name, t).is_some_and(f64::is_finite),
                "{}",
                what
            );
        }
    }
    let (a, b) = log.split_at_fraction(0.6);
    prop_assert_eq!(a.len() + b.len(), log.len(), "{}", what);
    // The parts cover every row, in order, none empty.
    let segs = log.segments();
    prop_assert_eq!(segs.first().map(|s| s.start), Some(0), "{}", what);
    prop_assert_eq!(segs.last().map(|s| s.end), Some(log.len()), "{}", what);
    for w in segs.windows(2) {
        prop_assert_eq!(w[0].end, w[1].start, "{}", what);
    }
    for s in &segs {
        prop_assert!(s.start < s.end, "{}: empty part {:?}", what, s);
    }
    if opts.gaps == GapPolicy::Error {
        prop_assert!(log.gaps().0.is_empty(), "{}: a gap passed", what);
    }
    Ok(())
}

/// The properties of an error reading `bytes` as the stream [`NAME`].
fn check_log_error(e: &LogError, bytes: &[u8], what: &str) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(!msg.is_empty(), "{}: empty message", what);
    prop_assert!(
        msg.len() < MAX_MESSAGE,
        "{}: message of {} bytes: {}...",
        what,
        msg.len(),
        head(&msg, 300)
    );
    if let LogError::InvalidMap { .. } = e {
        prop_assert!(msg.starts_with("column map"), "{}: {}", what, msg);
    } else {
        prop_assert_eq!(
            e.file(),
            NAME,
            "{}: error about another file: {}",
            what,
            &msg
        );
        prop_assert!(msg.starts_with(NAME), "{}: {}", what, msg);
    }
    if let Some(r) = e.row() {
        prop_assert!(
            r >= 1 && r <= line_bound(bytes),
            "{}: row {} of a {}-line input: {}",
            what,
            r,
            line_bound(bytes),
            msg
        );
        let named = match e {
            LogError::Gap {
                row_before, row, ..
            } => msg.contains(&format!("rows {row_before}-{row}")),
            _ => msg.contains(&format!("row {r}")),
        };
        prop_assert!(named, "{}: row {} not named: {}", what, r, msg);
    }
    if let Some(c) = e.column() {
        prop_assert!(
            msg.contains(c),
            "{}: column {:?} not named: {}",
            what,
            c,
            msg
        );
    }
    Ok(())
}

/// Reads `bytes` through every map (and none) with every option set, checking each outcome.
fn read_everywhere(bytes: &[u8]) -> Result<(), TestCaseError> {
    let maps: Vec<Option<&ColumnMap>> =
        std::iter::once(None).chain(MAPS.iter().map(Some)).collect();
    for map in maps {
        read_with(bytes, map)?;
    }
    Ok(())
}

fn read_with(bytes: &[u8], map: Option<&ColumnMap>) -> Result<(), TestCaseError> {
    for opts in options() {
        let what = format!(
            "map {}, {:?}",
            map.map_or("(none)", |m| m.name.as_str()),
            opts
        );
        match Log::from_reader_with(NAME, bytes, map, &opts) {
            Ok(log) => check_log(&log, &opts, &what)?,
            Err(e) => check_log_error(&e, bytes, &what)?,
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Valid logs and their edits

/// A log as text cells: a header row and data rows.
#[derive(Debug, Clone)]
struct Table {
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
    crlf: bool,
    bom: bool,
    blank_after: Option<usize>,
}

impl Table {
    fn to_bytes(&self) -> Vec<u8> {
        let nl = if self.crlf { "\r\n" } else { "\n" };
        let mut s = String::new();
        if self.bom {
            s.push('\u{feff}');
        }
        s.push_str(&self.headers.join(","));
        s.push_str(nl);
        for (i, r) in self.rows.iter().enumerate() {
            s.push_str(&r.join(","));
            s.push_str(nl);
            if self.blank_after == Some(i) {
                s.push_str(nl);
            }
        }
        s.into_bytes()
    }
}

/// How a generated column varies.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Any value of the range, two decimals.
    Real,
    /// Whole numbers of the range.
    Int,
    /// One value of the range for the whole log (an elevation: a derived grade stays 0).
    Constant,
}
use Kind::{Constant, Int, Real};

/// One column of a generated log: header, value range, how it varies.
type ColumnDef = (&'static str, f64, f64, Kind);

const PLAIN: &[ColumnDef] = &[
    ("battery_current", -200.0, 200.0, Real),
    ("battery_voltage", 250.0, 420.0, Real),
    ("vehicle_speed[mph]", 0.0, 90.0, Real),
    ("gear", 0.0, 8.0, Int),
    ("Elevation [m]", 100.0, 300.0, Constant),
];
const PANASONIC: &[ColumnDef] = &[
    ("voltage_V", 2.5, 4.2, Real),
    ("current_A", -20.0, 20.0, Real),
    ("battery_temp_C", 10.0, 40.0, Real),
    ("chamber_temp_C", 24.0, 26.0, Real),
];
const BMW: &[ColumnDef] = &[
    ("Velocity [km/h]", 0.0, 140.0, Real),
    ("Motor Torque [Nm]", -150.0, 250.0, Real),
    ("Battery Voltage [V]", 320.0, 400.0, Real),
    ("Battery Current [A]", -300.0, 150.0, Real),
    ("Battery Temperature [°C]", 10.0, 30.0, Real),
    ("SoC [%]", 20.0, 90.0, Real),
    ("Throttle [%]", 0.0, 120.0, Real),
    ("Elevation [m]", 400.0, 600.0, Constant),
];
const CUSTOM: &[ColumnDef] = &[
    ("I [A]", -100.0, 100.0, Real),
    ("U", 300.0, 400.0, Real),
    ("v [mph]", 0.0, 70.0, Real),
    ("gear", -2.0, 10.0, Int),
    ("elev [m]", 0.0, 50.0, Constant),
    ("aux [kW]", 0.0, 3.0, Real),
];
/// (time header, time scale to the header's unit, columns).
const STYLES: &[(&str, f64, &[ColumnDef])] = &[
    ("time", 1.0, PLAIN),
    ("time_s", 1.0, PANASONIC),
    ("Time [s]", 1.0, BMW),
    ("t_ms", 1000.0, CUSTOM),
];
const T0: &[f64] = &[0.0, -3.5, 17.25, 1e6, 1e9, 4.2e9];
const DT: &[f64] = &[0.01, 0.1, 1.0, 60.0, 1e-3, 1e-6, 2.5e-7];
const ROWS_MAX: usize = 40;

fn fmt(v: f64) -> String {
    format!("{v}")
}

fn table() -> impl Strategy<Value = Table> {
    (
        0..STYLES.len(),
        2..ROWS_MAX,
        0..T0.len(),
        0..DT.len(),
        prop::collection::vec(0.0f64..1.0, ROWS_MAX * 8),
        prop::collection::vec(any::<bool>(), ROWS_MAX * 8),
    )
        .prop_map(|(style, n, t0, dt, u, blank)| {
            let (theader, tscale, cols) = STYLES[style];
            // A step of at least a few units in the last place of the start time.
            let (t0, dt) = (T0[t0], DT[dt].max(8.0 * T0[t0].abs() * f64::EPSILON));
            let mut headers = vec![theader.to_string()];
            headers.extend(cols.iter().map(|c| c.0.to_string()));
            let rows = (0..n)
                .map(|i| {
                    let mut r = vec![fmt((t0 + i as f64 * dt) * tscale)];
                    for (j, &(_, lo, hi, kind)) in cols.iter().enumerate() {
                        let k = if kind == Constant {
                            j
                        } else {
                            i * cols.len() + j
                        };
                        // Now and then a cell not sampled (never on the first row).
                        if i > 0 && blank[i * cols.len() + j] && u[(k * 7) % u.len()] < 0.1 {
                            r.push(String::new());
                            continue;
                        }
                        let v = lo + u[k] * (hi - lo);
                        r.push(if kind == Int {
                            fmt(v.round())
                        } else {
                            fmt((v * 100.0).round() / 100.0)
                        });
                    }
                    r
                })
                .collect();
            Table {
                headers,
                rows,
                crlf: false,
                bom: false,
                blank_after: None,
            }
        })
}

/// Text put into a cell (or a header).
fn junk() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("abc".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("Infinity".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("-1e30".to_string()),
        Just("1e30".to_string()),
        Just("1e999".to_string()),
        Just("1e-320".to_string()),
        Just(String::new()),
        Just("NaN".to_string()),
        Just("nan".to_string()),
        Just("-0".to_string()),
        Just("+5".to_string()),
        Just(" 7 ".to_string()),
        Just("0x10".to_string()),
        Just("1_000".to_string()),
        Just("\"1,5\"".to_string()),
        Just("\"".to_string()),
        Just("x".repeat(5000)),
        Just("9".repeat(5000)),
        Just("é".repeat(3000)),
        any::<f64>().prop_map(|v| v.to_string()),
        (-1e12f64..1e12).prop_map(|v| v.to_string()),
        "[ -~]{0,16}",
        "\\PC{0,8}",
    ]
}

/// A huge or absurd time step inserted at a row.
fn jump() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(1e4),
        Just(1e6),
        Just(1e9),
        Just(4e9),
        Just(9.9e9),
        Just(1e12),
        Just(-1e9),
        Just(1e308),
        (1.0f64..1e7),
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
    UnknownUnit(Index),
    HeaderText(Index, String),
    UnitText(Index, String),
    DuplicateColumn(Index),
    SameSignalTwice(Index),
    RemoveColumn(Index),
    RemoveTime,
    Bom,
    Crlf,
    BlankLine(Index),
    TimeJump(Index, f64),
    ReverseTimes(Index, Index),
    RepeatTime(Index),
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
        any::<Index>().prop_map(Edit::UnknownUnit),
        (any::<Index>(), junk()).prop_map(|(a, s)| Edit::HeaderText(a, s)),
        (any::<Index>(), junk()).prop_map(|(a, s)| Edit::UnitText(a, s)),
        any::<Index>().prop_map(Edit::DuplicateColumn),
        any::<Index>().prop_map(Edit::SameSignalTwice),
        any::<Index>().prop_map(Edit::RemoveColumn),
        Just(Edit::RemoveTime),
        Just(Edit::Bom),
        Just(Edit::Crlf),
        any::<Index>().prop_map(Edit::BlankLine),
        (any::<Index>(), jump()).prop_map(|(a, j)| Edit::TimeJump(a, j)),
        (any::<Index>(), jump()).prop_map(|(a, j)| Edit::TimeJump(a, j)),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::ReverseTimes(a, b)),
        any::<Index>().prop_map(Edit::RepeatTime),
    ]
}

/// The name part of a header (`vehicle_speed` of `vehicle_speed[mph]`).
fn base_name(h: &str) -> &str {
    plant_data::signals::split_header(h).0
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
        Edit::UnknownUnit(j) if ncols > 0 => {
            let k = j.index(ncols);
            t.headers[k] = format!("{}[furlong]", base_name(&t.headers[k]));
        }
        Edit::HeaderText(j, s) if ncols > 0 => t.headers[j.index(ncols)] = s.clone(),
        Edit::UnitText(j, s) if ncols > 0 => {
            let k = j.index(ncols);
            t.headers[k] = format!("{}[{s}]", base_name(&t.headers[k]));
        }
        Edit::DuplicateColumn(j) if ncols > 0 => {
            let k = j.index(ncols);
            t.headers.push(t.headers[k].clone());
            for r in &mut t.rows {
                let v = r.get(k).cloned().unwrap_or_default();
                r.push(v);
            }
        }
        Edit::SameSignalTwice(j) if ncols > 0 => {
            // The same signal under another spelling of its unit.
            let k = j.index(ncols);
            let name = base_name(&t.headers[k]).to_string();
            let unit = match name.as_str() {
                "vehicle_speed" => "km/h",
                "battery_current" => "mA",
                "battery_voltage" => "kV",
                "time" => "ms",
                _ => "-",
            };
            t.headers.push(format!("{name}[{unit}]"));
            for r in &mut t.rows {
                let v = r.get(k).cloned().unwrap_or_default();
                r.push(v);
            }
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
        Edit::RemoveTime if ncols > 0 => {
            t.headers.remove(0);
            for r in &mut t.rows {
                if !r.is_empty() {
                    r.remove(0);
                }
            }
        }
        Edit::Bom => t.bom = true,
        Edit::Crlf => t.crlf = true,
        Edit::BlankLine(i) if nrows > 0 => t.blank_after = Some(i.index(nrows)),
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
        Edit::RepeatTime(i) if nrows > 1 => {
            let k = i.index(nrows - 1) + 1;
            if !t.rows[k].is_empty() && !t.rows[k - 1].is_empty() {
                t.rows[k][0] = t.rows[k - 1][0].clone();
            }
        }
        _ => {}
    }
}

/// Bytes from a table: clean, or cut short / with one byte changed.
#[derive(Debug, Clone)]
enum ByteEdit {
    None,
    Truncate(Index),
    Flip(Index, u8),
}

fn byte_edit() -> impl Strategy<Value = ByteEdit> {
    prop_oneof![
        6 => Just(ByteEdit::None),
        1 => any::<Index>().prop_map(ByteEdit::Truncate),
        1 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| ByteEdit::Flip(i, b)),
    ]
}

fn apply_bytes(mut b: Vec<u8>, e: &ByteEdit) -> Vec<u8> {
    if b.is_empty() {
        return b;
    }
    match e {
        ByteEdit::None => {}
        ByteEdit::Truncate(i) => b.truncate(i.index(b.len())),
        ByteEdit::Flip(i, v) => {
            let k = i.index(b.len());
            b[k] = *v;
        }
    }
    b
}

/// Bytes that look like CSV: headers, numbers, separators, quotes.
fn csv_soup() -> impl Strategy<Value = Vec<u8>> {
    let token = prop_oneof![
        Just("time".to_string()),
        Just("time_s".to_string()),
        Just("Time [s]".to_string()),
        Just("t_ms".to_string()),
        Just("vehicle_speed[mph]".to_string()),
        Just("battery_current".to_string()),
        Just("current_A".to_string()),
        Just("voltage_V".to_string()),
        Just("Velocity [km/h]".to_string()),
        Just("Elevation [m]".to_string()),
        Just("gear".to_string()),
        Just("[".to_string()),
        Just("]".to_string()),
        Just(",".to_string()),
        Just(",".to_string()),
        Just("\n".to_string()),
        Just("\n".to_string()),
        Just("\r\n".to_string()),
        Just("\"".to_string()),
        Just(" ".to_string()),
        Just("\u{feff}".to_string()),
        (0u32..100).prop_map(|v| v.to_string()),
        (-1e4f64..1e4).prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| v.to_string()),
        Just("inf".to_string()),
        Just("NaN".to_string()),
    ];
    prop::collection::vec(token, 0..200).prop_map(|t| t.concat().into_bytes())
}

// ---------------------------------------------------------------------------------------------
// Map edits

/// A step of a JSON path.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Key(String),
    At(usize),
}

/// Every path in `v` (the root included).
fn paths(v: &Value) -> Vec<Vec<Step>> {
    fn walk(v: &Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
        out.push(here.clone());
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    here.push(Step::Key(k.clone()));
                    walk(x, here, out);
                    here.pop();
                }
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    here.push(Step::At(i));
                    walk(x, here, out);
                    here.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, &mut Vec::new(), &mut out);
    out
}

fn at_mut<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut cur = v;
    for s in path {
        cur = match (s, cur) {
            (Step::Key(k), Value::Object(m)) => m.get_mut(k)?,
            (Step::At(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// A JSON value of any shape, small.
fn junk_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<f64>().prop_map(Value::from),
        Just(Value::from(1e308)),
        Just(Value::from(-1e308)),
        Just(Value::from(0.0)),
        Just(Value::from(-1.0)),
        junk().prop_map(Value::from),
        Just(Value::from("grade_from_elevation")),
        Just(Value::from("keep_last")),
    ];
    leaf.prop_recursive(3, 12, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::from),
            prop::collection::btree_map("[a-z_]{1,8}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

#[derive(Debug, Clone)]
enum MapEdit {
    DropKey(Index),
    Replace(Index, Value),
    Scale(Index, f64),
    Offset(Index, f64),
    Derive(Index, String),
    Clamp(Index, Value),
    Unit(Index, String),
    WindowM(Index, f64),
    HugeString(Index),
    RenameKey(Index, String),
    AddEntry(String, Value),
    Top(&'static str, Value),
    Cut(Index),
}

fn map_edit() -> impl Strategy<Value = MapEdit> {
    let huge = prop_oneof![
        Just(1e308),
        Just(-1e308),
        Just(0.0),
        Just(-1.0),
        Just(1e-308),
        Just(1e300),
        any::<f64>(),
    ];
    let target = prop_oneof![
        Just("speed".to_string()),
        Just("time".to_string()),
        Just("road_grade".to_string()),
        Just("vehicle_speed".to_string()),
        Just("gear".to_string()),
        Just(String::new()),
        Just("z".repeat(5000)),
        "[a-z_]{1,12}",
    ];
    prop_oneof![
        any::<Index>().prop_map(MapEdit::DropKey),
        any::<Index>().prop_map(MapEdit::DropKey),
        (any::<Index>(), junk_json()).prop_map(|(i, v)| MapEdit::Replace(i, v)),
        (any::<Index>(), junk_json()).prop_map(|(i, v)| MapEdit::Replace(i, v)),
        (any::<Index>(), huge.clone()).prop_map(|(i, v)| MapEdit::Scale(i, v)),
        (any::<Index>(), huge.clone()).prop_map(|(i, v)| MapEdit::Offset(i, v)),
        (
            any::<Index>(),
            prop_oneof![
                Just("nope".to_string()),
                Just("grade_from_elevation".to_string()),
                junk()
            ]
        )
            .prop_map(|(i, s)| MapEdit::Derive(i, s)),
        (
            any::<Index>(),
            prop_oneof![
                Just(serde_json::json!([5, 1])),
                Just(serde_json::json!([1e308, -1e308])),
                Just(serde_json::json!([-1e308, 1e308])),
                Just(serde_json::json!([0])),
                Just(serde_json::json!([0, 1, 2])),
                Just(serde_json::json!("x")),
                (any::<f64>(), any::<f64>()).prop_map(|(a, b)| serde_json::json!([a, b])),
            ]
        )
            .prop_map(|(i, v)| MapEdit::Clamp(i, v)),
        (
            any::<Index>(),
            prop_oneof![
                Just("furlong".to_string()),
                Just("rpm".to_string()),
                Just("km/h".to_string()),
                Just("degF".to_string()),
                Just("ms".to_string()),
                Just("h".to_string()),
                Just(String::new()),
                junk(),
            ]
        )
            .prop_map(|(i, s)| MapEdit::Unit(i, s)),
        (any::<Index>(), huge).prop_map(|(i, v)| MapEdit::WindowM(i, v)),
        any::<Index>().prop_map(MapEdit::HugeString),
        (any::<Index>(), target.clone()).prop_map(|(i, s)| MapEdit::RenameKey(i, s)),
        (target, junk_json()).prop_map(|(t, v)| MapEdit::AddEntry(t, v)),
        (
            prop_oneof![
                Just("name"),
                Just("keep_unmapped"),
                Just("repeated_time"),
                Just("columns"),
                Just("extra")
            ],
            prop_oneof![
                junk_json(),
                Just(Value::from("keep_first")),
                Just(Value::from("bogus")),
                Just(Value::from("n".repeat(5000))),
            ]
        )
            .prop_map(|(k, v)| MapEdit::Top(k, v)),
        any::<Index>().prop_map(MapEdit::Cut),
    ]
}

/// Names of the entries of `columns`.
fn entries(v: &Value) -> Vec<String> {
    v.get("columns")
        .and_then(Value::as_object)
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default()
}

fn set_field(v: &mut Value, i: &Index, field: &str, x: Value) {
    let names = entries(v);
    if names.is_empty() {
        return;
    }
    let k = &names[i.index(names.len())];
    if let Some(Value::Object(e)) = v.get_mut("columns").and_then(|c| c.get_mut(k)) {
        e.insert(field.to_string(), x);
    }
}

/// Applies one edit; a `Cut` returns the text cut short.
fn apply_map(v: &mut Value, e: &MapEdit) -> Option<Index> {
    match e {
        MapEdit::DropKey(i) => {
            let p: Vec<_> = paths(v)
                .into_iter()
                .filter(|p| matches!(p.last(), Some(Step::Key(_))))
                .collect();
            if !p.is_empty() {
                let p = &p[i.index(p.len())];
                let (last, parent) = p.split_last().unwrap();
                if let (Step::Key(k), Some(Value::Object(m))) = (last, at_mut(v, parent)) {
                    m.remove(k);
                }
            }
        }
        MapEdit::Replace(i, x) => {
            let p = paths(v);
            let p = &p[i.index(p.len())];
            if let Some(slot) = at_mut(v, p) {
                *slot = x.clone();
            }
        }
        MapEdit::Scale(i, x) => set_field(v, i, "scale", Value::from(*x)),
        MapEdit::Offset(i, x) => set_field(v, i, "offset", Value::from(*x)),
        MapEdit::Derive(i, s) => set_field(v, i, "derive", Value::from(s.clone())),
        MapEdit::Clamp(i, x) => set_field(v, i, "clamp", x.clone()),
        MapEdit::Unit(i, s) => set_field(v, i, "unit", Value::from(s.clone())),
        MapEdit::WindowM(i, x) => set_field(v, i, "window_m", Value::from(*x)),
        MapEdit::HugeString(i) => {
            let p: Vec<_> = paths(v)
                .into_iter()
                .filter(|p| matches!(at_mut(&mut v.clone(), p), Some(Value::String(_))))
                .collect();
            if !p.is_empty() {
                let p = &p[i.index(p.len())];
                if let Some(slot) = at_mut(v, p) {
                    *slot = Value::from("h".repeat(5000));
                }
            }
        }
        MapEdit::RenameKey(i, name) => {
            let names = entries(v);
            if !names.is_empty() {
                let k = &names[i.index(names.len())];
                if let Some(Value::Object(m)) = v.get_mut("columns") {
                    if let Some(x) = m.remove(k) {
                        m.insert(name.clone(), x);
                    }
                }
            }
        }
        MapEdit::AddEntry(t, x) => {
            if let Some(Value::Object(m)) = v.get_mut("columns") {
                m.insert(t.clone(), x.clone());
            }
        }
        MapEdit::Top(k, x) => {
            if let Value::Object(m) = v {
                m.insert((*k).to_string(), x.clone());
            }
        }
        MapEdit::Cut(i) => return Some(*i),
    }
    None
}

const MAP_TEXTS: &[&str] = &[FUZZ_MAP, PLAIN_MAP];

fn base_map_text(k: usize) -> String {
    let builtins = ColumnMap::builtin_names();
    if k < builtins.len() {
        ColumnMap::builtin_json(builtins[k]).unwrap().to_string()
    } else {
        MAP_TEXTS[(k - builtins.len()) % MAP_TEXTS.len()].to_string()
    }
}

/// Checks a map error: it starts with "column map", names the map (its origin or its name) and
/// stays short.
fn check_map_error(e: &LogError, json_name: Option<&str>, what: &str) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(
        msg.len() < MAX_MESSAGE,
        "{}: message of {} bytes: {}...",
        what,
        msg.len(),
        head(&msg, 300)
    );
    prop_assert!(msg.starts_with("column map "), "{}: {}", what, msg);
    let file = e.file();
    // The map's own name is the author's text, clipped in messages.
    let name = json_name.map(plant_core::text::clip);
    let ok =
        file == MAP_ORIGIN || name.is_some_and(|n| file == n || file == format!("column map {n}"));
    prop_assert!(ok, "{}: error names {:?}, not the map: {}", what, file, msg);
    prop_assert!(
        matches!(
            e,
            LogError::InvalidMap { .. }
                | LogError::UnknownSignal { .. }
                | LogError::UnknownUnit { .. }
        ),
        "{}: unexpected variant {:?}",
        what,
        e
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Properties

proptest! {
    #![proptest_config(config(256))]

    /// Arbitrary bytes: never a panic; a log that passes keeps the invariants; an error names
    /// the stream.
    #[test]
    fn random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
        read_everywhere(&bytes)?;
    }

    /// Bytes that look like CSV (headers, numbers, separators) get past the CSV layer.
    #[test]
    fn csv_like_bytes(bytes in csv_soup()) {
        read_everywhere(&bytes)?;
    }

    /// A valid log reads back with the invariants (the generator is checked too).
    #[test]
    fn valid_logs_read(t in table()) {
        let bytes = t.to_bytes();
        read_everywhere(&bytes)?;
        // Each style reads through its own map (or none for plain LOG_SCHEMA) by default.
        let style = STYLES.iter().position(|s| s.0 == t.headers[0]).unwrap();
        let map = match style {
            0 => None,
            1 => Some(&MAPS[0]),
            2 => Some(&MAPS[1]),
            _ => Some(&MAPS[2]),
        };
        let r = Log::from_reader_with(NAME, bytes.as_slice(), map, &ReadOptions::default());
        prop_assert!(r.is_ok(), "a valid log refused: {:?}", r.err());
        let log = r.unwrap();
        prop_assert_eq!(log.len(), t.rows.len());
    }

    /// Random edits of a valid log: no panic, invariants or located errors.
    #[test]
    fn edited_logs(
        t in table(),
        edits in prop::collection::vec(edit(), 1..5),
        bytes_edit in byte_edit(),
    ) {
        let mut t = t;
        for e in &edits {
            apply(&mut t, e);
        }
        let bytes = apply_bytes(t.to_bytes(), &bytes_edit);
        read_everywhere(&bytes)?;
    }

    /// Random edits of valid map JSON: a map that parses passes its own checks and reads logs
    /// without panic; a refused map is a located, short error.
    #[test]
    fn edited_maps(
        k in 0usize..5,
        edits in prop::collection::vec(map_edit(), 1..4),
        t in table(),
    ) {
        let mut v: Value = serde_json::from_str(&base_map_text(k)).unwrap();
        let mut cut = None;
        for e in &edits {
            cut = cut.or(apply_map(&mut v, e));
        }
        let mut text = serde_json::to_string(&v).unwrap();
        if let Some(i) = cut {
            let at = head(&text, i.index(text.len())).len();
            text.truncate(at);
        }
        let json_name = v.get("name").and_then(Value::as_str).map(str::to_string);
        let what = format!("map {}", head(&text, 400));
        match ColumnMap::from_json(MAP_ORIGIN, &text) {
            Ok(m) => {
                prop_assert!(m.validate().is_ok(), "{}", what);
                for (target, e) in &m.columns {
                    prop_assert!(plant_data::signal(target).is_some(), "{}: target {}", what, target);
                    prop_assert!(e.scale.is_finite() && e.offset.is_finite(), "{}", what);
                    if let Some([lo, hi]) = e.clamp {
                        prop_assert!(lo.is_finite() && hi.is_finite() && lo <= hi, "{}", what);
                    }
                }
                let bytes = t.to_bytes();
                read_with(&bytes, Some(&m))?;
            }
            Err(e) => check_map_error(&e, json_name.as_deref(), &what)?,
        }
    }

    /// Random text as a map: no panic, a located error.
    #[test]
    fn random_map_text(text in "\\PC{0,400}") {
        if let Err(e) = ColumnMap::from_json(MAP_ORIGIN, &text) {
            check_map_error(&e, None, "random text")?;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The failures the properties found, as plain tests.

/// A unit from a source header that a mapped read cannot use is the file's error, not the map's.
#[test]
fn header_unit_of_a_mapped_column_names_the_file() {
    let text = "time[abc],battery_current,vehicle_speed[mph],Elevation [m]\n0,1,0,100\n1,1,0,100\n";
    let e = Log::from_reader(NAME, text.as_bytes(), Some(&MAPS[3])).unwrap_err();
    assert!(
        matches!(&e, LogError::UnknownUnit { file, column, .. } if file == NAME && column == "time[abc]"),
        "{e}"
    );
    let text = "time,battery_current,vehicle_speed[furlong],Elevation [m]\n0,1,0,100\n1,1,0,100\n";
    let e = Log::from_reader(NAME, text.as_bytes(), Some(&MAPS[3])).unwrap_err();
    assert!(e.to_string().starts_with(NAME), "{e}");
}

/// A huge unit, name or string in a map gives a short message.
#[test]
fn map_errors_stay_short() {
    let long = "h".repeat(5000);
    for text in [
        format!(r#"{{"name":"m","columns":{{"vehicle_speed":{{"from":"v","unit":"{long}"}}}}}}"#),
        format!(r#"{{"name":"{long}","columns":{{"speed":{{"from":"v"}}}}}}"#),
        format!(r#"{{"name":"m","columns":{{"vehicle_speed":{{"from":"v","scale":"{long}"}}}}}}"#),
        format!(r#"{{"name":"m","columns":{{"vehicle_speed":{{"from":"v","{long}":1}}}}}}"#),
        format!(r#"{{"name":"m","columns":{{"road_grade":{{"from":"v","derive":"{long}"}}}}}}"#),
    ] {
        let e = ColumnMap::from_json(MAP_ORIGIN, &text).unwrap_err();
        assert!(e.to_string().len() < 400, "{e}");
        assert!(e.to_string().starts_with("column map "), "{e}");
    }
}

/// A derived grade that overflows (a distance past f64) is an error, not NaN in the log.
#[test]
fn overflowing_grade_is_refused() {
    let text = "time,battery_current,vehicle_speed[mph],Elevation [m]\n0,1,0,100\n0.01,1,0,100\n1e308,1,55.65,100\n";
    let e = Log::from_reader_with(
        NAME,
        text.as_bytes(),
        Some(&MAPS[3]),
        &ReadOptions::PERMISSIVE,
    )
    .unwrap_err();
    assert!(
        matches!(&e, LogError::NonFinite { row: 4, column, .. } if column.contains("road_grade")),
        "{e}"
    );
    // Elevations of opposite extreme signs: the interpolation makes 0 * inf.
    let text =
        "time,vehicle_speed,Elevation [m]\n0,10,1e308\n1,10,-1e308\n2,10,1e308\n3,10,-1e308\n";
    let map = ColumnMap::from_json(
        "g",
        r#"{"name":"g","columns":{"road_grade":{"derive":"grade_from_elevation","from":"Elevation [m]","speed":"vehicle_speed","window_m":1}}}"#,
    )
    .unwrap();
    match Log::from_reader(NAME, text.as_bytes(), Some(&map)) {
        Ok(log) => assert!(log
            .values("road_grade")
            .unwrap()
            .iter()
            .all(|v| v.is_finite())),
        Err(e) => assert!(e.to_string().starts_with(NAME), "{e}"),
    }
}

/// A column first sampled on a repeated last row that `keep_first` drops: its first-sampled
/// row is a row of the log.
#[test]
fn first_sample_on_a_dropped_last_row() {
    let map = ColumnMap::from_json(
        "m",
        r#"{"name":"m","columns":{"time":{"from":"t"},"gear":{"from":"g"}},"repeated_time":"keep_first"}"#,
    )
    .unwrap();
    let log = Log::from_reader(NAME, "t,g,x\n0,,1\n1,,2\n1,3,\n".as_bytes(), Some(&map)).unwrap();
    assert_eq!(log.len(), 2);
    assert_eq!(log.first_sampled("gear"), Some(1));
    assert_eq!(log.values("gear"), Some(&[3.0, 3.0][..]));
}

/// Holding across a gap in a log whose median interval is below the resolution of the time after
/// the gap keeps time strictly increasing.
#[test]
fn held_gap_row_below_the_time_resolution() {
    let t = [0.0, 2.5e-7, 5e-7, 7.5e-7, 9.9e9, 9.9e9 + 4e-6];
    let mut text = String::from("time,gear\n");
    for x in t {
        text.push_str(&format!("{x},1\n"));
    }
    let opts = ReadOptions {
        gaps: GapPolicy::Hold,
        ..ReadOptions::default()
    };
    let log = Log::from_reader_with(NAME, text.as_bytes(), None, &opts).unwrap();
    assert!(log.time.windows(2).all(|w| w[1] > w[0]), "{:?}", log.time);
    assert_eq!(log.values("gear").unwrap().len(), log.len());
}
