//! [`LogWriter`]: a streaming LOG_SCHEMA CSV writer. Rows are written as they come (nothing
//! accumulates in memory), so a simulated run and a measured run can be compared column by
//! column with [`crate::Log::read`].

use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::files::AtomicFile;
use crate::signals;
use plant_core::text::num;
use plant_core::units::Conversion;

/// How many digits a value keeps in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    /// The shortest text that reads back as the same f64 (up to 17 digits).
    Full,
    /// This many significant digits (time keeps microseconds, whatever its size).
    Significant(u8),
}

/// The precision of the files the command line writes: 9 significant digits (1 uV on a
/// 400 V pack, 1e-7 % of SOC; a simulated log read back into a bench reproduces the run to
/// about 1e-8 relative), time to the microsecond.
pub const OUTPUT_PRECISION: Precision = Precision::Significant(9);

/// Streaming CSV writer: header `time[s],<name>[<unit>],...` (a LOG_SCHEMA signal with its
/// canonical unit, another column with the unit it was given), values in canonical units. A
/// NaN is written as an empty cell (not sampled: the reader holds the previous value).
pub struct LogWriter<W: Write> {
    out: W,
    names: Vec<String>,
    to_canonical: Vec<Conversion>,
    precision: Precision,
    rows: u64,
    line: String,
}

/// The file behind [`LogWriter::create`]: plain or gzip-compressed, written atomically.
pub enum FileSink {
    /// A plain CSV file.
    Plain(BufWriter<AtomicFile>),
    /// A `.gz` file.
    Gz(flate2::write::GzEncoder<BufWriter<AtomicFile>>),
}

impl Write for FileSink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self {
            FileSink::Plain(w) => w.write(buf),
            FileSink::Gz(w) => w.write(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match self {
            FileSink::Plain(w) => w.flush(),
            FileSink::Gz(w) => w.flush(),
        }
    }
}

impl FileSink {
    /// Finishes the stream and renames the file into place.
    pub fn close(self) -> io::Result<()> {
        let buf = match self {
            FileSink::Plain(w) => w,
            FileSink::Gz(w) => w.finish()?,
        };
        buf.into_inner().map_err(|e| e.into_error())?.commit()
    }
}

impl LogWriter<FileSink> {
    /// Starts the file at `path` (gzip-compressed when it ends in `.gz`) and writes the
    /// header; the file appears, whole, at [`LogWriter::close`]. `columns` are (name, unit):
    /// the unit of a LOG_SCHEMA signal is always its canonical one.
    pub fn create(path: &Path, columns: &[(&str, &str)]) -> io::Result<LogWriter<FileSink>> {
        let file = BufWriter::new(AtomicFile::create(path)?);
        let out = if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gz"))
        {
            FileSink::Gz(flate2::write::GzEncoder::new(
                file,
                flate2::Compression::default(),
            ))
        } else {
            FileSink::Plain(file)
        };
        let mut w = LogWriter::with_units(out, columns)?;
        w.precision = OUTPUT_PRECISION;
        Ok(w)
    }

    /// Flushes, finishes and renames the file into place.
    pub fn close(self) -> io::Result<()> {
        let mut out = self.out;
        out.flush()?;
        out.close()
    }
}

impl<W: Write> LogWriter<W> {
    /// A writer over `out` for the columns `names` (without `time`, which is always first);
    /// writes the header line. A LOG_SCHEMA signal's header carries its canonical unit
    /// (`vehicle_speed[km/h]`); another name is written as given. Values keep full precision.
    pub fn new(out: W, names: &[&str]) -> io::Result<LogWriter<W>> {
        let cols: Vec<(&str, &str)> = names.iter().map(|n| (*n, "")).collect();
        LogWriter::with_units(out, &cols)
    }

    /// A writer over `out` for the columns (name, unit): a LOG_SCHEMA signal gets its
    /// canonical unit whatever `unit` says, another column `name[unit]` (plain `name` for an
    /// empty unit). Values keep full precision ([`LogWriter::precision`] to change it).
    pub fn with_units(mut out: W, columns: &[(&str, &str)]) -> io::Result<LogWriter<W>> {
        let bad_text = |s: &str| s.contains([',', '"', '\n', '\r', '[', ']']);
        if let Some((bad, _)) = columns
            .iter()
            .find(|(n, u)| bad_text(n) || bad_text(u) || n.is_empty() || *n == "time")
        {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("bad column name {bad:?}"),
            ));
        }
        let mut header = String::from("time[s]");
        for (n, u) in columns {
            header.push(',');
            header.push_str(n);
            let unit = signals::signal(n).map_or(*u, |s| s.unit);
            if !unit.is_empty() {
                header.push('[');
                header.push_str(unit);
                header.push(']');
            }
        }
        header.push('\n');
        out.write_all(header.as_bytes())?;
        let to_canonical = columns
            .iter()
            .map(|(n, _)| match signals::signal(n) {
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
            names: columns.iter().map(|(n, _)| n.to_string()).collect(),
            to_canonical,
            precision: Precision::Full,
            rows: 0,
            line: String::new(),
        })
    }

    /// The writer with values written at `precision`.
    pub fn precision(mut self, precision: Precision) -> LogWriter<W> {
        self.precision = precision;
        self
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
                format!("time {} is not finite", num(time)),
            ));
        }
        self.line.clear();
        match self.precision {
            Precision::Full => {
                let _ = write!(self.line, "{time}");
            }
            Precision::Significant(_) => {
                let t = if time.abs() < 9e9 {
                    (time * 1e6).round() / 1e6
                } else {
                    time
                };
                self.line.push_str(&num(t));
            }
        }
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
                    format!("column {}: {} is not finite", self.names[i], num(v)),
                ));
            }
            match self.precision {
                Precision::Full => {
                    let _ = write!(self.line, "{v}");
                }
                Precision::Significant(d) => {
                    let digits = d.clamp(1, 17) as usize - 1;
                    let rounded: f64 = format!("{v:.digits$e}").parse().unwrap_or(v);
                    self.line.push_str(&num(rounded));
                }
            }
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes and returns the underlying writer (for a file made by [`LogWriter::create`],
    /// call [`LogWriter::close`] instead, which puts the file in place).
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn headers_carry_units_and_values_a_sensible_precision() {
        let mut buf = Vec::new();
        {
            let mut w = LogWriter::with_units(
                &mut buf,
                &[("vehicle_speed", "m/s"), ("brake_torque", "Nm"), ("n", "")],
            )
            .unwrap()
            .precision(OUTPUT_PRECISION);
            w.write_row(123456.789, &[57.528119040658, 1.0 / 3.0, 1e-300])
                .unwrap();
            w.finish().unwrap();
        }
        let text = String::from_utf8(buf).unwrap();
        assert_eq!(
            text,
            "time[s],vehicle_speed[km/h],brake_torque[Nm],n\n123456.789,57.528119,0.333333333,1e-300\n"
        );
        assert!(LogWriter::new(Vec::new(), &["a[b]"]).is_err());
    }
}
