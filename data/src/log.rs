//! [`Log`]: a measured (or simulated) time series read from a LOG_SCHEMA CSV file, held in
//! canonical units, with zero-order-hold / linear sampling helpers and the O(1) sequential
//! [`Sampler`].

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;
use std::sync::Arc;

use plant_core::units;
use plant_core::Quantity;

use crate::error::LogError;
use crate::maps::{ColumnMap, Derive, RepeatedTime};
use crate::signals::{self, Signal};
use plant_core::text;

/// One column of a [`Log`] (every column except `time`, which is [`Log::time`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Signal name (`vehicle_speed`) or, for a column outside the signal table, the header
    /// without its bracketed unit (`Elevation` for `Elevation [m]`).
    pub name: String,
    /// Unit of [`Column::values`]: the canonical unit of a table signal; for a pass-through
    /// column the bracketed unit of its header (empty when there was none).
    pub unit: String,
    /// Quantity of a table signal, or of a pass-through column whose unit is known.
    pub quantity: Option<Quantity>,
    /// One value per row of the log, in `unit`; gaps filled by zero-order hold (and a leading
    /// gap by the first sampled value).
    pub values: Vec<f64>,
}

impl Column {
    /// The LOG_SCHEMA table entry of this column, `None` for a pass-through column.
    pub fn signal(&self) -> Option<&'static Signal> {
        signals::signal(&self.name)
    }

    /// The values converted to the SI bus unit (table signals only; `None` otherwise).
    pub fn bus_values(&self) -> Option<Vec<f64>> {
        let s = self.signal()?;
        let c = s.bus_conversion();
        Some(self.values.iter().map(|&v| c.to_bus(v)).collect())
    }

    /// Whether the column is sampled by zero-order hold rather than linear interpolation
    /// (indices and flags such as `gear`, `hsc_mode`).
    pub fn is_discrete(&self) -> bool {
        matches!(self.quantity, Some(Quantity::Index | Quantity::Flag))
    }

    fn matches(&self, name: &str) -> bool {
        if self.name == name {
            return true;
        }
        // A pass-through column is also found by its full header, `Elevation [m]`.
        match signals::split_header(name) {
            (n, Some(u)) => n == self.name && u == self.unit,
            _ => false,
        }
    }
}

/// A time series in LOG_SCHEMA form: strictly increasing `time` (s) and columns in canonical
/// units, every column as long as `time`.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Where the log came from (file path as given, or the stream name).
    pub source: String,
    /// Time of each row, s, strictly increasing.
    pub time: Vec<f64>,
    columns: Vec<Column>,
    /// 1-based line number in the source file of each row (empty for a constructed log).
    lines: Vec<u64>,
    /// Rows that start a new part of a log split at its gaps ([`GapPolicy::Split`]), ascending,
    /// never 0; empty for a log in one piece.
    breaks: Vec<usize>,
    /// Per column read from a file: the row of its first sampled value (the rows before hold
    /// it backfilled). Absent for a constructed column: row 0.
    first_rows: Vec<(String, usize)>,
}

/// Largest time step between two rows, as a multiple of the log's median row interval, that
/// [`GapPolicy::Error`] accepts. The Panasonic 18650PF drive-cycle files log a rest at 60 s
/// before a cycle logged at 0.1 s (600 times); a 1 h hole in a 0.1 s log is 36,000 times.
pub const GAP_LIMIT: f64 = 1000.0;

/// What a log reader does with a time gap longer than [`GAP_LIMIT`] times the median row
/// interval (a logger that stopped, a file joined from two drives).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GapPolicy {
    /// An error naming the two rows (the default: a gap bridged by interpolation is silent).
    #[default]
    Error,
    /// The values of the row before the gap hold until the row after it (a row is inserted
    /// just before the later row), as for a signal that did not change while not logged.
    Hold,
    /// The log is kept whole but marked in parts ([`Log::segments`]); a bench runs each part
    /// from its own first row.
    Split,
    /// Rows are taken as they are, a gap interpolated like any interval (identification reads
    /// rows, not steps: an HPPC test logs its hour-long rests sparsely).
    Keep,
}

/// How a log is read: the plausibility check and the gap rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReadOptions {
    /// Accept values outside their signal's plausible range ([`Signal::range`]); values must
    /// still be finite.
    pub allow_implausible: bool,
    /// Gaps longer than [`GAP_LIMIT`] median intervals.
    pub gaps: GapPolicy,
}

impl ReadOptions {
    /// Every check off but finiteness: implausible values accepted, gaps kept. For logs the
    /// program wrote itself and for identification data.
    pub const PERMISSIVE: ReadOptions = ReadOptions {
        allow_implausible: true,
        gaps: GapPolicy::Keep,
    };
}

impl Log {
    /// An empty-columned log over `time` (s). Errors when `time` is empty, not finite or not
    /// strictly increasing (rows are reported 1-based as in a file with a header line).
    pub fn new(source: impl Into<String>, time: Vec<f64>) -> Result<Log, LogError> {
        let source = source.into();
        if time.is_empty() {
            return Err(LogError::Empty {
                file: source,
                message: "no data rows".into(),
            });
        }
        check_time(&source, "time", &time, &[])?;
        Ok(Log {
            source,
            time,
            columns: Vec::new(),
            lines: Vec::new(),
            breaks: Vec::new(),
            first_rows: Vec::new(),
        })
    }

    /// Reads a LOG_SCHEMA CSV file (plain, or gzip-compressed: read transparently), optionally through
    /// a column map, with the default checks ([`ReadOptions::default`]: values inside their
    /// plausible range, no gap longer than [`GAP_LIMIT`] median intervals). Errors name the
    /// file, row and column.
    pub fn read(path: &Path, map: Option<&ColumnMap>) -> Result<Log, LogError> {
        Log::read_with(path, map, &ReadOptions::default())
    }

    /// [`Log::read`] with the checks of `opts`.
    pub fn read_with(
        path: &Path,
        map: Option<&ColumnMap>,
        opts: &ReadOptions,
    ) -> Result<Log, LogError> {
        let name = path.display().to_string();
        let file = File::open(path).map_err(|e| LogError::Io {
            file: name.clone(),
            message: e.to_string(),
        })?;
        // Gzip by its magic bytes, whatever the file is called.
        let mut buf = BufReader::new(file);
        let is_gz = std::io::BufRead::fill_buf(&mut buf)
            .map(|b| b.starts_with(&[0x1f, 0x8b]))
            .map_err(|e| LogError::Io {
                file: name.clone(),
                message: e.to_string(),
            })?;
        if is_gz {
            Log::from_reader_with(&name, flate2::read::MultiGzDecoder::new(buf), map, opts)
        } else {
            Log::from_reader_with(&name, buf, map, opts)
        }
    }

    /// Reads a LOG_SCHEMA CSV stream with the default checks (see [`Log::read`]); `name` is
    /// used in error messages and as [`Log::source`].
    pub fn from_reader<R: Read>(
        name: &str,
        reader: R,
        map: Option<&ColumnMap>,
    ) -> Result<Log, LogError> {
        Log::from_reader_with(name, reader, map, &ReadOptions::default())
    }

    /// [`Log::from_reader`] with the checks of `opts`.
    pub fn from_reader_with<R: Read>(
        name: &str,
        reader: R,
        map: Option<&ColumnMap>,
        opts: &ReadOptions,
    ) -> Result<Log, LogError> {
        let raw = RawTable::read(name, reader)?;
        let mut log = match map {
            None => build_plain(name, raw, opts)?,
            Some(m) => build_mapped(name, raw, m, opts)?,
        };
        log.apply_gap_policy(opts.gaps)?;
        Ok(log)
    }

    /// Rows where time jumps by more than [`GAP_LIMIT`] times the median row interval: the
    /// index of the row after each gap, and the median interval (s).
    pub fn gaps(&self) -> (Vec<usize>, f64) {
        let n = self.time.len();
        if n < 3 {
            return (Vec::new(), 0.0);
        }
        let mut d: Vec<f64> = self.time.windows(2).map(|w| w[1] - w[0]).collect();
        let mid = d.len() / 2;
        let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
        let median = *m;
        let limit = GAP_LIMIT * median;
        let rows = (1..n)
            .filter(|&i| self.time[i] - self.time[i - 1] > limit)
            .collect();
        (rows, median)
    }

    /// The largest interval between two rows: its size (s) and the index of the row after it
    /// (`None` for a log of one row).
    pub fn largest_interval(&self) -> Option<(f64, usize)> {
        (1..self.time.len())
            .map(|i| (self.time[i] - self.time[i - 1], i))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    }

    fn apply_gap_policy(&mut self, policy: GapPolicy) -> Result<(), LogError> {
        if policy == GapPolicy::Keep {
            return Ok(());
        }
        let (rows, median) = self.gaps();
        let Some(&first) = rows.first() else {
            return Ok(());
        };
        match policy {
            GapPolicy::Keep => {}
            GapPolicy::Error => {
                return Err(LogError::Gap {
                    file: self.source.clone(),
                    row_before: self.line(first - 1),
                    row: self.line(first),
                    gap_s: self.time[first] - self.time[first - 1],
                    median_s: median,
                    limit: GAP_LIMIT,
                })
            }
            GapPolicy::Split => self.breaks = rows,
            GapPolicy::Hold => {
                // One held row just before each row after a gap (a median interval earlier).
                let n = self.time.len() + rows.len();
                let mut keep = Vec::with_capacity(n);
                let mut g = rows.iter().peekable();
                for i in 0..self.time.len() {
                    if g.peek() == Some(&&i) {
                        g.next();
                        // Where a median interval is below the resolution of the later time
                        // stamp (rounds onto it), the time just below it; none where the two
                        // rows are adjacent floats.
                        let (before, after) = (self.time[i - 1], self.time[i]);
                        let mut held = after - median;
                        if !(held > before && held < after) {
                            held = next_below(after);
                        }
                        if held > before {
                            keep.push((i - 1, held));
                        }
                    }
                    keep.push((i, self.time[i]));
                }
                for (_, f) in &mut self.first_rows {
                    *f = keep.iter().position(|&(i, _)| i == *f).unwrap_or(*f);
                }
                self.time = keep.iter().map(|&(_, t)| t).collect();
                for c in &mut self.columns {
                    c.values = keep.iter().map(|&(i, _)| c.values[i]).collect();
                }
                if !self.lines.is_empty() {
                    self.lines = keep.iter().map(|&(i, _)| self.lines[i]).collect();
                }
            }
        }
        Ok(())
    }

    /// The 1-based line number of row `i` (as in a file with one header line when the log
    /// was constructed).
    fn line(&self, i: usize) -> u64 {
        self.lines.get(i).copied().unwrap_or(i as u64 + 2)
    }

    /// The row ranges of the log's parts: one range over every row unless the log was read
    /// with [`GapPolicy::Split`] and has gaps.
    pub fn segments(&self) -> Vec<std::ops::Range<usize>> {
        let mut out = Vec::with_capacity(self.breaks.len() + 1);
        let mut a = 0;
        for &b in &self.breaks {
            out.push(a..b);
            a = b;
        }
        out.push(a..self.time.len());
        out
    }

    /// The column `name` (a signal name, a pass-through column's name, or its full header such
    /// as `Elevation [m]`). `time` is not a column: use [`Log::time`].
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .or_else(|| self.columns.iter().find(|c| c.matches(name)))
    }

    /// The values of column `name` (see [`Log::column`]).
    pub fn values(&self, name: &str) -> Option<&[f64]> {
        self.column(name).map(|c| c.values.as_slice())
    }

    /// Every column except `time`, in file order (mapped signals first for a mapped read).
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// Whether the log has the column `name` (`time` always counts as present).
    pub fn has(&self, name: &str) -> bool {
        name == "time" || self.column(name).is_some()
    }

    /// Ok when every name in `names` is present; otherwise [`LogError::MissingColumn`] naming the
    /// file and the first missing column.
    pub fn require(&self, names: &[&str]) -> Result<(), LogError> {
        match names.iter().find(|n| !self.has(n)) {
            None => Ok(()),
            Some(n) => Err(LogError::MissingColumn {
                file: self.source.clone(),
                column: (*n).to_string(),
            }),
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether the log has no rows (never true for a log that was read or built with
    /// [`Log::new`]).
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

    /// 1-based line number in the source file of row `index` (`None` for a constructed log).
    pub fn line_of(&self, index: usize) -> Option<u64> {
        self.lines.get(index).copied()
    }

    /// Value of `name` at time `t` with the signal's natural interpolation: zero-order hold for
    /// indices and flags (`gear`, `hsc_mode`, `tc_lockup`), linear otherwise. Clamped to the
    /// first / last value outside the log. `None` for an absent column.
    pub fn value_at(&self, name: &str, t: f64) -> Option<f64> {
        let c = self.column(name)?;
        Some(if c.is_discrete() {
            hold(&self.time, &c.values, t)
        } else {
            linear(&self.time, &c.values, t)
        })
    }

    /// Zero-order-hold value of `name` at `t`: the value of the last row with time <= `t` (the
    /// first value before the log starts).
    pub fn hold_at(&self, name: &str, t: f64) -> Option<f64> {
        self.column(name).map(|c| hold(&self.time, &c.values, t))
    }

    /// Linearly interpolated value of `name` at `t`, clamped outside the log.
    pub fn linear_at(&self, name: &str, t: f64) -> Option<f64> {
        self.column(name).map(|c| linear(&self.time, &c.values, t))
    }

    /// A [`Sampler`] over column `name` for O(1) sequential sampling (owns a copy of the data).
    pub fn sampler(&self, name: &str) -> Option<Sampler> {
        self.column(name)
            .map(|c| Sampler::new(self.time.clone(), c.values.clone()))
    }

    /// Splits at `time[0] + f * duration()` (`f` clamped to 0..1): the first log holds the rows
    /// before that time, the second the rows from it on (no row in both; each part keeps at
    /// least one row when the log has two or more). Times are kept, not shifted: see
    /// [`Log::rebase_time`].
    pub fn split_at_fraction(&self, f: f64) -> (Log, Log) {
        let n = self.len();
        let f = if f.is_nan() { 0.5 } else { f.clamp(0.0, 1.0) };
        let t_split = self.time.first().copied().unwrap_or(0.0) + f * self.duration();
        let mut k = self.time.partition_point(|&t| t < t_split);
        if n >= 2 {
            k = k.clamp(1, n - 1);
        }
        (self.slice(0, k), self.slice(k, n))
    }

    /// Rows `a..b` as a new log.
    pub fn slice(&self, a: usize, b: usize) -> Log {
        let b = b.min(self.len());
        let a = a.min(b);
        Log {
            source: self.source.clone(),
            time: self.time[a..b].to_vec(),
            columns: self
                .columns
                .iter()
                .map(|c| Column {
                    values: c.values[a..b].to_vec(),
                    ..c.clone()
                })
                .collect(),
            lines: if self.lines.is_empty() {
                Vec::new()
            } else {
                self.lines[a..b].to_vec()
            },
            breaks: self
                .breaks
                .iter()
                .filter(|&&r| r > a && r < b)
                .map(|&r| r - a)
                .collect(),
            first_rows: self
                .first_rows
                .iter()
                .map(|(n, r)| {
                    (
                        n.clone(),
                        r.saturating_sub(a).min((b - a).saturating_sub(1)),
                    )
                })
                .collect(),
        }
    }

    /// The row where column `name` was first sampled in the file (its earlier rows hold that
    /// value, backfilled): where a value that seeds an initial state comes from. 0 for a
    /// constructed column; `None` for an absent one.
    pub fn first_sampled(&self, name: &str) -> Option<usize> {
        let c = self.column(name)?;
        Some(
            self.first_rows
                .iter()
                .find(|(n, _)| *n == c.name)
                .map_or(0, |(_, r)| *r),
        )
    }

    /// The 1-based line number in the file of row `index` (as in a file with one header line
    /// for a constructed log).
    pub fn line_number(&self, index: usize) -> u64 {
        self.line(index)
    }

    /// Shifts time so that the first row is at t = 0.
    pub fn rebase_time(&mut self) {
        if let Some(&t0) = self.time.first() {
            self.time.iter_mut().for_each(|t| *t -= t0);
        }
    }

    /// The log with column `name` set to the constant `value` (in the signal's canonical unit,
    /// e.g. `with_constant("ambient_temp", 0.0)` for 0 degC), for an input the log lacks. An
    /// existing column of that name is replaced. A name outside the signal table becomes a
    /// pass-through column of unit `-`. `time` cannot be set (the log is returned unchanged).
    pub fn with_constant(mut self, name: &str, value: f64) -> Log {
        if name == "time" {
            return self;
        }
        let (unit, quantity) = match signals::signal(name) {
            Some(s) => (s.unit.to_string(), Some(s.quantity)),
            None => ("-".to_string(), None),
        };
        let col = Column {
            name: name.to_string(),
            unit,
            quantity,
            values: vec![value; self.len()],
        };
        self.put(col);
        self
    }

    /// Adds `column` (replacing one of the same name). Errors when its length differs from
    /// the log's.
    pub fn add_column(&mut self, column: Column) -> Result<(), LogError> {
        if column.values.len() != self.len() {
            return Err(LogError::Malformed {
                file: self.source.clone(),
                row: 0,
                message: format!(
                    "column {} has {} values for {} rows",
                    column.name,
                    column.values.len(),
                    self.len()
                ),
            });
        }
        self.put(column);
        Ok(())
    }

    fn put(&mut self, col: Column) {
        self.first_rows.retain(|(n, _)| *n != col.name);
        match self.columns.iter_mut().find(|c| c.name == col.name) {
            Some(c) => *c = col,
            None => self.columns.push(col),
        }
    }

    /// Applies `f` to every column in place (the rows, their line numbers and parts stay).
    pub fn map_columns(&mut self, mut f: impl FnMut(&mut Column)) {
        let n = self.time.len();
        for c in &mut self.columns {
            f(c);
            c.values
                .resize(n, c.values.last().copied().unwrap_or(f64::NAN));
        }
    }

    /// Keeps only the columns named in `names` (`time` is always kept).
    pub fn retain(&mut self, names: &[&str]) {
        self.columns.retain(|c| names.iter().any(|n| c.matches(n)));
    }

    /// Removes column `name`, returning it.
    pub fn remove(&mut self, name: &str) -> Option<Column> {
        let i = self.columns.iter().position(|c| c.matches(name))?;
        Some(self.columns.remove(i))
    }
}

/// The largest f64 below the finite `x`.
fn next_below(x: f64) -> f64 {
    if x == 0.0 {
        return -f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b - 1 } else { b + 1 })
}

/// Index j of the segment [t_j, t_j+1] holding `t` (clamped to 0..=n-2; 0 for n < 2).
fn segment(time: &[f64], t: f64) -> usize {
    let n = time.len();
    if n < 2 {
        return 0;
    }
    time.partition_point(|&x| x <= t)
        .saturating_sub(1)
        .min(n - 2)
}

fn hold(time: &[f64], values: &[f64], t: f64) -> f64 {
    let n = time.len();
    if n == 0 {
        return f64::NAN;
    }
    if t >= time[n - 1] {
        return values[n - 1];
    }
    values[segment(time, t)]
}

fn lerp_segment(time: &[f64], values: &[f64], j: usize, t: f64) -> f64 {
    let n = time.len();
    if n == 0 {
        return f64::NAN;
    }
    if n == 1 || t <= time[0] {
        return values[0];
    }
    if t >= time[n - 1] {
        return values[n - 1];
    }
    let (t0, t1) = (time[j], time[j + 1]);
    let w = (t - t0) / (t1 - t0);
    values[j] + w * (values[j + 1] - values[j])
}

fn linear(time: &[f64], values: &[f64], t: f64) -> f64 {
    lerp_segment(time, values, segment(time, t), t)
}

/// A cursor over one signal (`time`, `values`) for sampling at times that mostly increase
/// step by step: each call moves the cursor forward from the last position, O(1) per step
/// (a backward or long forward jump falls back to a binary search). Owns its data (shared,
/// cheap to clone), so a component can keep it.
#[derive(Debug, Clone)]
pub struct Sampler {
    time: Arc<[f64]>,
    values: Arc<[f64]>,
    j: usize,
}

impl Sampler {
    /// A sampler over `values` at `time` (strictly increasing).
    ///
    /// # Panics
    /// When the two lengths differ or are zero.
    pub fn new(time: impl Into<Arc<[f64]>>, values: impl Into<Arc<[f64]>>) -> Sampler {
        let (time, values) = (time.into(), values.into());
        assert!(
            !time.is_empty() && time.len() == values.len(),
            "Sampler: time and values must have the same non-zero length"
        );
        Sampler { time, values, j: 0 }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Always false (a sampler has at least one point).
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// The sample times.
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// The sample values.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Moves the cursor to the segment holding `t` and returns its index.
    #[inline]
    fn seek(&mut self, t: f64) -> usize {
        let n = self.time.len();
        if n < 2 {
            return 0;
        }
        let tm = &self.time;
        let mut j = self.j;
        if t < tm[j] {
            if j > 0 && t >= tm[j - 1] {
                j -= 1;
            } else {
                j = segment(tm, t);
            }
        } else {
            let mut steps = 0;
            while j + 2 < n && tm[j + 1] <= t {
                j += 1;
                steps += 1;
                if steps == 8 {
                    j = segment(tm, t);
                    break;
                }
            }
        }
        self.j = j;
        j
    }

    /// Zero-order hold at `t`: the value of the last point with time <= `t` (the first value
    /// before the first point, the last after the last).
    #[inline]
    pub fn hold(&mut self, t: f64) -> f64 {
        let j = self.seek(t);
        let n = self.time.len();
        if t >= self.time[n - 1] {
            self.values[n - 1]
        } else {
            self.values[j]
        }
    }

    /// Linear interpolation at `t`, clamped to the first / last value outside the data.
    #[inline]
    pub fn linear(&mut self, t: f64) -> f64 {
        let j = self.seek(t);
        lerp_segment(&self.time, &self.values, j, t)
    }

    /// Slope (value per second) of the segment [t_j, t_j+1] holding `t`; before the first point
    /// the first segment, after the last point the last segment; 0 for a single point.
    #[inline]
    pub fn slope(&mut self, t: f64) -> f64 {
        if self.time.len() < 2 {
            return 0.0;
        }
        let j = self.seek(t);
        (self.values[j + 1] - self.values[j]) / (self.time[j + 1] - self.time[j])
    }
}

// ---------------------------------------------------------------------------------------------
// Reading

/// Longest line a log may have, bytes: a stream with no line break (`/dev/zero`, a binary
/// file) is refused after this much instead of being read into memory without end.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// A reader that fails once [`MAX_LINE_BYTES`] bytes pass without a line break.
struct LineLimit<R> {
    inner: R,
    since_newline: usize,
}

impl<R: Read> Read for LineLimit<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.since_newline = match buf[..n].iter().rposition(|&b| b == b'\n') {
            Some(i) => n - i - 1,
            None => self.since_newline + n,
        };
        if self.since_newline > MAX_LINE_BYTES {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!(
                    "a line longer than {MAX_LINE_BYTES} bytes: not a CSV log (a binary file, or a stream without line breaks)"
                ),
            ));
        }
        Ok(n)
    }
}

/// The cells of a file as numbers (NaN = not sampled), before units and maps.
struct RawTable {
    headers: Vec<String>,
    cols: Vec<Vec<f64>>,
    lines: Vec<u64>,
}

fn parse_cell(bytes: &[u8]) -> Result<f64, ()> {
    let s = std::str::from_utf8(bytes).map_err(|_| ())?.trim();
    if s.is_empty() || s == "NaN" || s == "nan" {
        return Ok(f64::NAN);
    }
    s.parse::<f64>().map_err(|_| ())
}

impl RawTable {
    fn read<R: Read>(name: &str, reader: R) -> Result<RawTable, LogError> {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(LineLimit {
                inner: reader,
                since_newline: 0,
            });
        let io_err = |e: csv::Error, line: u64| -> LogError {
            match e.kind() {
                csv::ErrorKind::Io(io) => LogError::Io {
                    file: name.to_string(),
                    message: io.to_string(),
                },
                _ => LogError::Malformed {
                    file: name.to_string(),
                    row: line,
                    message: e.to_string(),
                },
            }
        };
        let mut rec = csv::ByteRecord::new();
        let has_header = rdr.read_byte_record(&mut rec).map_err(|e| io_err(e, 1))?;
        if !has_header {
            return Err(LogError::Empty {
                file: name.to_string(),
                message: "no header row".into(),
            });
        }
        let headers: Vec<String> = rec
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let h = String::from_utf8_lossy(h);
                let h = if i == 0 {
                    h.trim_start_matches('\u{feff}')
                } else {
                    &h
                };
                h.trim().to_string()
            })
            .collect();
        let ncol = headers.len();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); ncol];
        let mut lines = Vec::new();
        loop {
            let line = rdr.position().line() + 1;
            match rdr.read_byte_record(&mut rec) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => return Err(io_err(e, line)),
            }
            let line = rec.position().map_or(line, |p| p.line());
            if rec.len() == 1
                && rec
                    .get(0)
                    .is_some_and(|c| c.iter().all(u8::is_ascii_whitespace))
            {
                continue; // blank line
            }
            if rec.len() != ncol {
                return Err(LogError::Malformed {
                    file: name.to_string(),
                    row: line,
                    message: format!(
                        "{} cells for {} columns (every row has one cell per column; a signal \
                         not sampled in a row has an empty cell)",
                        rec.len(),
                        ncol
                    ),
                });
            }
            let text = |cell: &[u8]| plant_core::text::clip(String::from_utf8_lossy(cell).trim());
            for (i, col) in cols.iter_mut().enumerate() {
                let cell = rec.get(i).unwrap_or(b"");
                match parse_cell(cell) {
                    Ok(v) if v.is_infinite() => {
                        return Err(LogError::NonFinite {
                            file: name.to_string(),
                            row: line,
                            column: plant_core::text::clip(&headers[i]),
                            value: text(cell),
                        })
                    }
                    Ok(v) => col.push(v),
                    Err(()) => {
                        return Err(LogError::NonNumeric {
                            file: name.to_string(),
                            row: line,
                            column: plant_core::text::clip(&headers[i]),
                            value: text(cell),
                        })
                    }
                }
            }
            lines.push(line);
        }
        if lines.is_empty() {
            return Err(LogError::Empty {
                file: name.to_string(),
                message: "no data rows".into(),
            });
        }
        Ok(RawTable {
            headers,
            cols,
            lines,
        })
    }

    /// Index of the column whose header is `name`, or whose header without its bracketed unit is.
    fn find(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name).or_else(|| {
            self.headers
                .iter()
                .position(|h| signals::split_header(h).0 == name)
        })
    }
}

/// Fills NaN gaps by zero-order hold and a leading gap with the first value. Returns the
/// index of the first sampled value, `None` when the column was never sampled.
fn fill(values: &mut [f64]) -> Option<usize> {
    let first = values.iter().position(|v| !v.is_nan())?;
    let v0 = values[first];
    values[..first].iter_mut().for_each(|v| *v = v0);
    let mut last = v0;
    for v in &mut values[first..] {
        if v.is_nan() {
            *v = last;
        } else {
            last = *v;
        }
    }
    Some(first)
}

fn check_time(file: &str, column: &str, time: &[f64], lines: &[u64]) -> Result<(), LogError> {
    let line = |i: usize| lines.get(i).copied().unwrap_or(i as u64 + 2);
    for (i, &t) in time.iter().enumerate() {
        if t.is_nan() {
            return Err(LogError::MissingTime {
                file: file.into(),
                row: line(i),
                column: text::clip(column),
            });
        }
        if !t.is_finite() {
            return Err(LogError::NonFinite {
                file: file.into(),
                row: line(i),
                column: text::clip(column),
                value: t.to_string(),
            });
        }
        if i > 0 && t <= time[i - 1] {
            return Err(LogError::TimeNotIncreasing {
                file: file.into(),
                row: line(i),
                column: text::clip(column),
                previous: time[i - 1],
                value: t,
            });
        }
    }
    Ok(())
}

fn unknown_unit(file: &str, column: &str, unit: &str, quantity: Option<Quantity>) -> LogError {
    let expected = match quantity {
        Some(q) => {
            let acc = units::units_of(q);
            format!(" for {} (accepted: {})", q.name(), acc.join(", "))
        }
        None => String::new(),
    };
    LogError::UnknownUnit {
        file: file.into(),
        column: text::clip(column),
        unit: text::clip(unit),
        expected,
    }
}

/// Checks one column's values, in the canonical unit of `sig`, before the not-sampled cells are
/// filled: each finite (a map's scale can overflow) and, unless `opts` allows it, inside the
/// signal's plausible range. `column` is the name the error shows.
fn check_values(
    file: &str,
    column: &str,
    sig: &'static Signal,
    values: &[f64],
    lines: &[u64],
    opts: &ReadOptions,
) -> Result<(), LogError> {
    let row = |i: usize| lines.get(i).copied().unwrap_or(i as u64 + 2);
    for (i, &v) in values.iter().enumerate() {
        if v.is_nan() {
            continue;
        }
        if v.is_infinite() {
            return Err(LogError::NonFinite {
                file: file.into(),
                row: row(i),
                column: plant_core::text::clip(column),
                value: format!(
                    "{} {} after the conversion to {}",
                    text::num(v),
                    sig.unit,
                    sig.name
                ),
            });
        }
        if !opts.allow_implausible && !sig.plausible(v) {
            return Err(LogError::Implausible {
                file: file.into(),
                row: row(i),
                column: plant_core::text::clip(column),
                signal: sig.name,
                value: v,
                unit: sig.unit,
                range: sig.range,
            });
        }
    }
    Ok(())
}

/// Converts a raw column by the header's rules: a table signal to its canonical unit (checked
/// by [`check_values`]), a pass-through column unchanged. `None` when never sampled.
fn plain_column(
    file: &str,
    header: &str,
    mut values: Vec<f64>,
    lines: &[u64],
    opts: &ReadOptions,
) -> Result<Option<(Column, usize)>, LogError> {
    let (name, unit) = signals::split_header(header);
    match signals::signal(name) {
        Some(s) => {
            let conv = match unit {
                None => plant_core::units::Conversion::IDENTITY,
                Some(u) => s
                    .conversion_from(u)
                    .ok_or_else(|| unknown_unit(file, header, u, Some(s.quantity)))?,
            };
            if conv != plant_core::units::Conversion::IDENTITY {
                values.iter_mut().for_each(|v| *v = conv.to_bus(*v));
            }
            check_values(file, header, s, &values, lines, opts)?;
            let Some(first) = fill(&mut values) else {
                return Ok(None);
            };
            Ok(Some((
                Column {
                    name: s.name.to_string(),
                    unit: s.unit.to_string(),
                    quantity: Some(s.quantity),
                    values,
                },
                first,
            )))
        }
        None => {
            let Some(first) = fill(&mut values) else {
                return Ok(None);
            };
            let unit = unit.unwrap_or("");
            let quantity = units::lookup(unit).map(|(q, _)| q);
            Ok(Some((
                Column {
                    name: name.to_string(),
                    unit: unit.to_string(),
                    quantity,
                    values,
                },
                first,
            )))
        }
    }
}

/// Checks the time column's range (an absurd time stamp is a reading error, not a log that
/// lasts longer than f64 steps can count).
fn check_time_range(
    file: &str,
    column: &str,
    time: &[f64],
    lines: &[u64],
    opts: &ReadOptions,
) -> Result<(), LogError> {
    match signals::signal("time") {
        Some(sig) => check_values(file, column, sig, time, lines, opts),
        None => Ok(()),
    }
}

fn build_plain(file: &str, raw: RawTable, opts: &ReadOptions) -> Result<Log, LogError> {
    let RawTable {
        headers,
        cols,
        lines,
    } = raw;
    let mut time: Option<(String, Vec<f64>)> = None;
    let mut columns: Vec<Column> = Vec::new();
    let mut first_rows: Vec<(String, usize)> = Vec::new();
    for (header, values) in headers.into_iter().zip(cols) {
        let (name, unit) = signals::split_header(&header);
        if name == "time" {
            if time.is_some() {
                return Err(LogError::DuplicateColumn {
                    file: file.into(),
                    column: "time".into(),
                });
            }
            let conv = match unit {
                None => units::Conversion::IDENTITY,
                Some(u) => units::conversion(Quantity::Time, u)
                    .ok_or_else(|| unknown_unit(file, &header, u, Some(Quantity::Time)))?,
            };
            let t: Vec<f64> = values.iter().map(|&v| conv.to_bus(v)).collect();
            time = Some((header, t));
            continue;
        }
        if let Some((col, first)) = plain_column(file, &header, values, &lines, opts)? {
            if columns.iter().any(|c| c.name == col.name) {
                return Err(LogError::DuplicateColumn {
                    file: file.into(),
                    column: text::clip(&col.name),
                });
            }
            first_rows.push((col.name.clone(), first));
            columns.push(col);
        }
    }
    let Some((theader, time)) = time else {
        return Err(LogError::MissingColumn {
            file: file.into(),
            column: "time".into(),
        });
    };
    check_time(file, &theader, &time, &lines)?;
    check_time_range(file, &theader, &time, &lines, opts)?;
    Ok(Log {
        source: file.to_string(),
        time,
        columns,
        lines,
        breaks: Vec::new(),
        first_rows,
    })
}

fn build_mapped(
    file: &str,
    raw: RawTable,
    map: &ColumnMap,
    opts: &ReadOptions,
) -> Result<Log, LogError> {
    let mut used = vec![false; raw.headers.len()];
    let mut time: Option<(String, Vec<f64>)> = None;
    let mut columns: Vec<Column> = Vec::new();
    let mut first_rows: Vec<(String, usize)> = Vec::new();
    let mut nan_grade: Option<LogError> = None;
    let missing = |target: &str, source: &str| LogError::MissingSource {
        file: file.into(),
        map: text::clip(&map.name),
        target: text::clip(target),
        source_column: text::clip(source),
    };
    // Signals in table order, so that the result does not depend on the JSON key order.
    let mut targets: Vec<(&String, &crate::maps::MapEntry)> = map.columns.iter().collect();
    targets.sort_by_key(|(t, _)| {
        signals::signals()
            .iter()
            .position(|s| s.name == t.as_str())
            .unwrap_or(usize::MAX)
    });
    for (target, entry) in targets {
        let sig = signals::signal(target).ok_or_else(|| LogError::UnknownSignal {
            file: map.name.clone(),
            name: target.clone(),
        })?;
        let Some(src) = raw.find(&entry.from) else {
            if entry.optional {
                continue;
            }
            return Err(missing(target, &entry.from));
        };
        used[src] = true;
        let header = &raw.headers[src];
        let label = format!("{header} (as {target})");
        let mut values = raw.cols[src].clone();
        let unit = entry.unit.as_deref().or(signals::split_header(header).1);
        if let Some(Derive::GradeFromElevation) = entry.derive {
            let speed_name = entry.speed.as_deref().unwrap_or("vehicle_speed");
            let Some(si) = raw.find(speed_name) else {
                if entry.optional {
                    continue;
                }
                return Err(missing(target, speed_name));
            };
            used[si] = true;
            // A unit the map gives was checked with the map; one from a header is the file's.
            let elev_conv =
                units::conversion(Quantity::Length, unit.unwrap_or("m")).ok_or_else(|| {
                    let (f, c) = match entry.unit {
                        Some(_) => (map.name.as_str(), target.as_str()),
                        None => (file, header.as_str()),
                    };
                    unknown_unit(f, c, unit.unwrap_or("m"), Some(Quantity::Length))
                })?;
            let sheader = &raw.headers[si];
            let sunit = entry
                .speed_unit
                .as_deref()
                .or(signals::split_header(sheader).1)
                .unwrap_or("km/h");
            let speed_conv = units::conversion(Quantity::Velocity, sunit).ok_or_else(|| {
                let (f, c) = match entry.speed_unit {
                    Some(_) => (map.name.as_str(), speed_name),
                    None => (file, sheader.as_str()),
                };
                unknown_unit(f, c, sunit, Some(Quantity::Velocity))
            })?;
            let mut speed = raw.cols[si].clone();
            let (Some(first), Some(_)) = (fill(&mut values), fill(&mut speed)) else {
                continue;
            };
            first_rows.push((sig.name.into(), first));
            let elev: Vec<f64> = values
                .iter()
                .map(|&v| elev_conv.to_bus(v * entry.scale + entry.offset))
                .collect();
            let speed: Vec<f64> = speed.iter().map(|&v| speed_conv.to_bus(v)).collect();
            // The time column may come later in table order: use the raw time of the map or file.
            let tsrc = map
                .columns
                .get("time")
                .and_then(|e| raw.find(&e.from))
                .or_else(|| raw.find("time"));
            let Some(tsrc) = tsrc else {
                return Err(LogError::MissingColumn {
                    file: file.into(),
                    column: "time".into(),
                });
            };
            let traw = &raw.cols[tsrc];
            let tconv = map
                .columns
                .get("time")
                .map(|e| {
                    (
                        e.scale,
                        e.offset,
                        e.unit
                            .as_deref()
                            .or(signals::split_header(&raw.headers[tsrc]).1),
                    )
                })
                .unwrap_or((1.0, 0.0, signals::split_header(&raw.headers[tsrc]).1));
            let tc = units::conversion(Quantity::Time, tconv.2.unwrap_or("s"))
                .unwrap_or(units::Conversion::IDENTITY);
            let t: Vec<f64> = traw
                .iter()
                .map(|&v| tc.to_bus(v * tconv.0 + tconv.1))
                .collect();
            let mut grade = grade_from_elevation(&t, &speed, &elev, entry.window_m.unwrap_or(50.0));
            entry.clamp_values(&mut grade);
            check_values(file, &label, sig, &grade, &raw.lines, opts)?;
            // Every input was sampled (filled): a NaN grade is an overflow (a distance or an
            // elevation step past f64), not a cell left empty. Reported after the time checks,
            // which explain a NaN that comes from a bad time.
            if let (None, Some(i)) = (&nan_grade, grade.iter().position(|g| g.is_nan())) {
                nan_grade = Some(LogError::NonFinite {
                    file: file.into(),
                    row: raw.lines.get(i).copied().unwrap_or(i as u64 + 2),
                    column: plant_core::text::clip(&label),
                    value: format!("NaN {} after the conversion to {}", sig.unit, sig.name),
                });
            }
            columns.push(Column {
                name: sig.name.into(),
                unit: sig.unit.into(),
                quantity: Some(sig.quantity),
                values: grade,
            });
            continue;
        }
        let conv = match unit {
            Some(u) => sig.conversion_from(u).ok_or_else(|| match entry.unit {
                Some(_) => unknown_unit(&map.name, target, u, Some(sig.quantity)),
                // The unit of the source header: the file's error.
                None => unknown_unit(file, header, u, Some(sig.quantity)),
            })?,
            None => units::Conversion::IDENTITY,
        };
        values
            .iter_mut()
            .for_each(|v| *v = conv.to_bus(*v * entry.scale + entry.offset));
        if sig.name == "time" {
            time = Some((header.clone(), values));
            continue;
        }
        entry.clamp_values(&mut values);
        check_values(file, &label, sig, &values, &raw.lines, opts)?;
        let Some(first) = fill(&mut values) else {
            continue;
        };
        first_rows.push((sig.name.into(), first));
        columns.push(Column {
            name: sig.name.into(),
            unit: sig.unit.into(),
            quantity: Some(sig.quantity),
            values,
        });
    }
    if map.keep_unmapped {
        for (i, header) in raw.headers.iter().enumerate() {
            if used[i] {
                continue;
            }
            let (name, unit) = signals::split_header(header);
            if name == "time" {
                if time.is_none() {
                    let conv = match unit {
                        None => units::Conversion::IDENTITY,
                        Some(u) => units::conversion(Quantity::Time, u)
                            .ok_or_else(|| unknown_unit(file, header, u, Some(Quantity::Time)))?,
                    };
                    time = Some((
                        header.clone(),
                        raw.cols[i].iter().map(|&v| conv.to_bus(v)).collect(),
                    ));
                }
                continue;
            }
            // A mapped signal wins over an unmapped column of the same name.
            if columns.iter().any(|c| c.name == name) {
                continue;
            }
            if let Some((col, first)) =
                plain_column(file, header, raw.cols[i].clone(), &raw.lines, opts)?
            {
                if columns.iter().any(|c| c.name == col.name) {
                    continue;
                }
                first_rows.push((col.name.clone(), first));
                columns.push(col);
            }
        }
    }
    let Some((theader, mut time)) = time else {
        return Err(LogError::MissingColumn {
            file: file.into(),
            column: "time".into(),
        });
    };
    let mut lines = raw.lines;
    if map.repeated_time != RepeatedTime::Error {
        let n = time.len();
        let keep: Vec<bool> = (0..n)
            .map(|i| match map.repeated_time {
                RepeatedTime::KeepLast => i + 1 >= n || time[i + 1] != time[i],
                _ => i == 0 || time[i - 1] != time[i],
            })
            .collect();
        if keep.iter().any(|k| !k) {
            // A first sample on a dropped row moves to the next kept row (the last one when
            // no kept row follows: a sample on a dropped last row of `keep_first`).
            let kept = keep.iter().filter(|k| **k).count();
            for (_, f) in &mut first_rows {
                let kept_before = keep[..*f].iter().filter(|k| **k).count();
                *f = kept_before.min(kept.saturating_sub(1));
            }
            let filt = |v: &mut Vec<f64>| {
                let mut it = keep.iter();
                v.retain(|_| *it.next().unwrap_or(&true));
            };
            filt(&mut time);
            columns.iter_mut().for_each(|c| filt(&mut c.values));
            let mut it = keep.iter();
            lines.retain(|_| *it.next().unwrap_or(&true));
        }
    }
    check_time(file, &theader, &time, &lines)?;
    check_time_range(file, &theader, &time, &lines, opts)?;
    if let Some(e) = nan_grade {
        return Err(e);
    }
    Ok(Log {
        source: file.to_string(),
        time,
        columns,
        lines,
        breaks: Vec::new(),
        first_rows,
    })
}

/// Road grade, %, from elevation (m) and speed (m/s) over time (s): distance integrated from
/// speed (trapezoid), grade = elevation difference over a centred window of `window_m` of
/// distance (shortened at the ends) divided by the distance covered, 0 where the window covers
/// no distance.
pub fn grade_from_elevation(
    time: &[f64],
    speed: &[f64],
    elevation: &[f64],
    window_m: f64,
) -> Vec<f64> {
    let n = time.len().min(speed.len()).min(elevation.len());
    let mut dist = Vec::with_capacity(n);
    let mut d = 0.0;
    for i in 0..n {
        if i > 0 {
            d += 0.5 * (speed[i].max(0.0) + speed[i - 1].max(0.0)) * (time[i] - time[i - 1]);
        }
        dist.push(d);
    }
    let total = d;
    let half = 0.5 * window_m.max(0.0);
    // Elevation at a distance: the mean elevation of the samples at that distance is not
    // needed; interpolate along the (non-decreasing) distance, taking the later sample at ties.
    let elev_at = |x: f64| -> f64 {
        let k = dist.partition_point(|&v| v < x);
        if k == 0 {
            return elevation[0];
        }
        if k >= n {
            return elevation[n - 1];
        }
        let (d0, d1) = (dist[k - 1], dist[k]);
        if d1 <= d0 {
            return elevation[k];
        }
        elevation[k - 1] + (x - d0) / (d1 - d0) * (elevation[k] - elevation[k - 1])
    };
    (0..n)
        .map(|i| {
            let a = (dist[i] - half).max(0.0);
            let b = (dist[i] + half).min(total);
            if b - a <= 1e-9 {
                0.0
            } else {
                (elev_at(b) - elev_at(a)) / (b - a) * 100.0
            }
        })
        .collect()
}
