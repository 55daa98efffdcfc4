//! [`LogWriter`]: a streaming LOG_SCHEMA CSV writer. Rows are written as they come (nothing
//! accumulates in memory), so a simulated run and a measured run can be compared column by
//! column with [`crate::Log::read`].

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::signals;
use plant_core::units::Conversion;

/// Streaming CSV writer: header `time,<names...>` with plain names, values in canonical units
/// formatted with `{}` (shortest text that round-trips the f64). A NaN is written as an empty
/// cell (not sampled: the reader holds the previous value).
pub struct LogWriter<W: Write> {
    out: W,
    names: Vec<String>,
    to_canonical: Vec<Conversion>,
    rows: u64,
    line: String,
}

impl LogWriter<Box<dyn Write>> {
    /// Creates the file at `path` (gzip-compressed when it ends in `.gz`) and writes the header.
    pub fn create(path: &Path, names: &[&str]) -> io::Result<LogWriter<Box<dyn Write>>> {
        let file = BufWriter::new(File::create(path)?);
        let out: Box<dyn Write> = if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gz"))
        {
            Box::new(flate2::write::GzEncoder::new(
                file,
                flate2::Compression::default(),
            ))
        } else {
            Box::new(file)
        };
        LogWriter::new(out, names)
    }
}

impl<W: Write> LogWriter<W> {
    /// A writer over `out` for the columns `names` (without `time`, which is always first);
    /// writes the header line. Names are written as given (use plain LOG_SCHEMA names).
    pub fn new(mut out: W, names: &[&str]) -> io::Result<LogWriter<W>> {
        if let Some(bad) = names
            .iter()
            .find(|n| n.contains([',', '"', '\n', '\r']) || **n == "time")
        {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("bad column name {bad:?}"),
            ));
        }
        let mut header = String::from("time");
        for n in names {
            header.push(',');
            header.push_str(n);
        }
        header.push('\n');
        out.write_all(header.as_bytes())?;
        let to_canonical = names
            .iter()
            .map(|n| match signals::signal(n) {
                // bus -> canonical: canonical = (bus - offset) / factor
                Some(s) => {
                    let c = s.bus_conversion();
                    Conversion {
                        factor: 1.0 / c.factor,
                        offset: -c.offset / c.factor,
                    }
                }
                None => Conversion::IDENTITY,
            })
            .collect();
        Ok(LogWriter {
            out,
            names: names.iter().map(|s| s.to_string()).collect(),
            to_canonical,
            rows: 0,
            line: String::new(),
        })
    }

    /// The column names (without `time`).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Writes one row: `time` (s) and one value per column in canonical units (NaN = not
    /// sampled). Errors on a wrong number of values or an infinite value.
    pub fn write_row(&mut self, time: f64, values: &[f64]) -> io::Result<()> {
        self.write_impl(time, values, false)
    }

    /// Writes one row given in SI bus units (m/s, K, Pa, rad/s, ...): table signals are
    /// converted to their canonical unit, other columns written unchanged.
    pub fn write_bus_row(&mut self, time: f64, bus_values: &[f64]) -> io::Result<()> {
        self.write_impl(time, bus_values, true)
    }

    fn write_impl(&mut self, time: f64, values: &[f64], bus: bool) -> io::Result<()> {
        use std::fmt::Write as _;
        if values.len() != self.names.len() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} values for {} columns", values.len(), self.names.len()),
            ));
        }
        if !time.is_finite() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("time {time} is not finite"),
            ));
        }
        self.line.clear();
        let _ = write!(self.line, "{time}");
        for (i, &v) in values.iter().enumerate() {
            self.line.push(',');
            if v.is_nan() {
                continue;
            }
            let v = if bus {
                self.to_canonical[i].to_bus(v)
            } else {
                v
            };
            if v.is_infinite() {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("column {}: {v} is not finite", self.names[i]),
                ));
            }
            let _ = write!(self.line, "{v}");
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes and returns the underlying writer (for a `.gz` file created by
    /// [`LogWriter::create`], dropping it finishes the gzip stream).
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
