//! Helpers of the command-line tests: fixtures in fresh temporary folders, the `p2sim`
//! binary run with its output captured, and the one-line error check.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde_json::Value;

/// The reference pack parameters.
pub const ESS: &str = include_str!("../../../../data/reference/wsu_p2/ess.json");

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("workspace root")
        .to_path_buf()
}

/// A fresh directory for one test's fixtures.
pub fn temp_dir(test: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "p2sim-cli-{}-{}-{}",
        std::process::id(),
        test,
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

pub fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write fixture");
    path.to_string_lossy().into_owned()
}

/// What a run printed.
pub struct Output {
    /// Exit code.
    pub code: Option<i32>,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

/// Runs `p2sim args` in `dir`.
pub fn p2sim_in(dir: &Path, args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_p2sim"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("p2sim runs");
    Output {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs `args`, expects exit code 0 and no panic; returns the output.
pub fn succeeds(args: &[&str]) -> Output {
    let out = p2sim(args);
    assert_eq!(
        out.code,
        Some(0),
        "p2sim {}\nstdout: {}\nstderr: {}",
        args.join(" "),
        out.stdout,
        out.stderr
    );
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
    out
}

/// The JSON object a `--json` run printed, checked for the fields every one carries and for
/// the absence of `null`.
pub fn json_of(out: &Output) -> Value {
    let v: Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", out.stdout));
    assert!(v["schema_version"].is_u64(), "no schema_version: {v}");
    assert!(v["warnings"].is_array(), "no warnings: {v}");
    assert!(!out.stdout.contains("null"), "a null in {}", out.stdout);
    v
}

/// Runs `p2sim args` in `testbenches/`, the folder the relative paths of the tests start from.
pub fn p2sim(args: &[&str]) -> Output {
    p2sim_in(&repo().join("testbenches"), args)
}

/// Runs `args`, expects exit code 2 and one stderr line containing every `needle`; returns the
/// line.
pub fn fails(args: &[&str], needles: &[&str]) -> String {
    let out = p2sim(args);
    let shown = format!(
        "p2sim {}\nexit {:?}\nstdout: {}\nstderr: {}",
        args.join(" "),
        out.code,
        out.stdout,
        out.stderr
    );
    assert_eq!(out.code, Some(2), "{shown}");
    assert!(!out.stderr.contains("panicked"), "{shown}");
    let lines: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "expected one stderr line\n{shown}");
    let line = lines[0];
    assert!(line.starts_with("error: "), "{shown}");
    for n in needles {
        assert!(line.contains(n), "stderr lacks {n:?}\n{shown}");
    }
    line.to_string()
}

/// A pack-level log the `ess` bench can run: current pulses, voltage near the pack OCV.
pub fn cell_log(rows: usize) -> String {
    let mut s = String::from("time,battery_current,battery_voltage\n");
    for i in 0..rows {
        let t = i as f64 * 0.5;
        let current = if (i / 20) % 2 == 0 { 10.0 } else { -5.0 };
        s.push_str(&format!("{t},{current},{}\n", 3.9 - 0.002 * current));
    }
    s
}

/// `ess.json` at cell level (one cell in series), so a cell log compares directly.
pub fn cell_params() -> String {
    let mut v: Value = serde_json::from_str(ESS).expect("ess.json");
    v["cells_series"] = Value::from(1);
    v.to_string()
}

/// A short cycle: 0 -> 30 km/h -> 0 in 30 s.
pub fn short_cycle() -> String {
    let mut s = String::from("time,vehicle_speed\n");
    for t in 0..=30 {
        let v = if t <= 10 {
            3.0 * t as f64
        } else if t <= 20 {
            30.0
        } else {
            3.0 * (30 - t) as f64
        };
        s.push_str(&format!("{t},{v}\n"));
    }
    s
}
