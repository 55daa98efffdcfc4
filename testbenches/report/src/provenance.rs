//! Where a report comes from: the tool and its version, the command line, the date and the
//! checksums of the data files it read.

use std::fmt::Write as _;
use std::io::{self, Read};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The origin of a report, shown as its header and stored as `provenance` in `report.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// The program and its version, e.g. `p2sim 0.1.0 (git 1dc58d2abcde)`.
    pub tool: String,
    /// The command line that wrote the report, shell-quoted where needed.
    pub command_line: String,
    /// When the report was written, ISO 8601 UTC (`YYYY-MM-DDTHH:MM:SSZ`).
    pub date_utc: String,
    /// The data files the report is computed from.
    pub data: Vec<DataFile>,
}

/// One input file of a report, with its SHA-256 checksum and size.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataFile {
    /// The path as given on the command line.
    pub path: String,
    /// SHA-256 of the file's bytes, 64 lowercase hex digits.
    pub sha256: String,
    /// Size of the file, bytes.
    pub bytes: u64,
}

impl DataFile {
    /// The checksum and size of the file at `path` (its bytes as stored: a gzip-compressed log
    /// is hashed compressed).
    pub fn of(path: &Path) -> io::Result<DataFile> {
        let mut file = std::fs::File::open(path)?;
        let mut hasher = Sha256::new();
        let mut buf = vec![0u8; 64 * 1024];
        let mut bytes = 0u64;
        loop {
            let n = match file.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            hasher.update(&buf[..n]);
            bytes += n as u64;
        }
        Ok(DataFile {
            path: path.display().to_string(),
            sha256: hex(&hasher.finalize()),
            bytes,
        })
    }
}

impl Provenance {
    /// The provenance of a report written now by `tool` from `command_line` and `data`.
    pub fn now(
        tool: impl Into<String>,
        command_line: impl Into<String>,
        data: Vec<DataFile>,
    ) -> Provenance {
        Provenance {
            tool: tool.into(),
            command_line: command_line.into(),
            date_utc: format_utc(SystemTime::now()),
            data,
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(2 * bytes.len());
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// `t` as ISO 8601 UTC with whole seconds, `YYYY-MM-DDTHH:MM:SSZ` (times before 1970 too).
pub fn format_utc(t: SystemTime) -> String {
    let secs: i64 = match t.duration_since(UNIX_EPOCH) {
        Ok(d) => i64::try_from(d.as_secs()).unwrap_or(i64::MAX),
        // Before the epoch: round down to the whole second.
        Err(e) => {
            let d = e.duration();
            let s = i64::try_from(d.as_secs()).unwrap_or(i64::MAX);
            -s - i64::from(d.subsec_nanos() > 0)
        }
    };
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The proleptic Gregorian date (year, month 1..=12, day 1..=31) `days` after 1970-01-01
/// (H. Hinnant's `civil_from_days`: eras of 400 years, years starting on 1 March).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097); // day of era, 0..=146096
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365; // 0..=399
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100); // day of year from 1 March, 0..=365
    let mp = (5 * doy + 2) / 153; // month from March, 0..=11
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// `args` joined by spaces, each quoted for a POSIX shell when it holds anything but
/// `[A-Za-z0-9_@%+=:,./-]` (single quotes, a `'` inside written `'\''`; an empty one `''`).
pub fn shell_join<S: AsRef<str>>(args: impl IntoIterator<Item = S>) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_@%+=:,./-".contains(c);
    let mut out = String::new();
    for (k, a) in args.into_iter().enumerate() {
        let a = a.as_ref();
        if k > 0 {
            out.push(' ');
        }
        if !a.is_empty() && a.chars().all(plain) {
            out.push_str(a);
        } else {
            out.push('\'');
            out.push_str(&a.replace('\'', "'\\''"));
            out.push('\'');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(31), (1970, 2, 1));
        assert_eq!(civil_from_days(59), (1970, 3, 1));
        // 2000-02-29 (a leap day of a year divisible by 400) and the day after.
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(11_017), (2000, 3, 1));
        // 1900 is not a leap year: 1900-02-28 is followed by 1900-03-01.
        assert_eq!(civil_from_days(-25_509), (1900, 2, 28));
        assert_eq!(civil_from_days(-25_508), (1900, 3, 1));
        assert_eq!(civil_from_days(19_782), (2024, 2, 29));
        assert_eq!(civil_from_days(20_818), (2026, 12, 31));
        assert_eq!(civil_from_days(-719_468), (0, 3, 1));
    }

    #[test]
    fn utc_timestamps() {
        let at = |s: u64| UNIX_EPOCH + Duration::from_secs(s);
        assert_eq!(format_utc(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        // `date -u -d @1234567890`: Fri Feb 13 23:31:30 UTC 2009.
        assert_eq!(format_utc(at(1_234_567_890)), "2009-02-13T23:31:30Z");
        // 2038-01-19T03:14:07Z, the largest signed 32-bit time.
        assert_eq!(format_utc(at(2_147_483_647)), "2038-01-19T03:14:07Z");
        assert_eq!(format_utc(at(951_782_400)), "2000-02-29T00:00:00Z");
        assert_eq!(
            format_utc(at(1_709_251_199) + Duration::from_millis(999)),
            "2024-02-29T23:59:59Z"
        );
        assert_eq!(
            format_utc(UNIX_EPOCH - Duration::from_millis(500)),
            "1969-12-31T23:59:59Z"
        );
        assert_eq!(
            format_utc(UNIX_EPOCH - Duration::from_secs(86_400)),
            "1969-12-31T00:00:00Z"
        );
        let now = format_utc(SystemTime::now());
        assert_eq!(now.len(), 20, "{now}");
        assert!(now.ends_with('Z') && now.as_bytes()[10] == b'T', "{now}");
    }

    #[test]
    fn shell_quoting() {
        assert_eq!(
            shell_join(["p2sim", "validate", "--data", "logs/a-1.csv"]),
            "p2sim validate --data logs/a-1.csv"
        );
        assert_eq!(
            shell_join(["--data", "my log.csv", "it's", "", "a$b"]),
            "--data 'my log.csv' 'it'\\''s' '' 'a$b'"
        );
    }

    #[test]
    fn checksum_of_a_file() {
        let dir = std::env::temp_dir().join(format!("p2sim-prov-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let p = dir.join("abc.txt");
        std::fs::write(&p, b"abc").expect("write");
        let f = DataFile::of(&p).expect("hash");
        // FIPS 180-2, appendix B.1.
        assert_eq!(
            f.sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(f.bytes, 3);
        assert_eq!(f.path, p.display().to_string());
        std::fs::write(&p, b"").expect("write");
        assert_eq!(
            DataFile::of(&p).expect("hash").sha256,
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert!(DataFile::of(&dir.join("missing")).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
