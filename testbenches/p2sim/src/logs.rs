//! Reading a command's log: the column map, the reader's checks and the `--const` values.

use std::path::Path;

use anyhow::{anyhow, bail, Result};
use plant_core::text::num;
use plant_data::{ColumnMap, Log, ReadOptions};

use crate::out::warn;

/// Reads a log with an optional map, the reader's checks and `--const` values (each a
/// LOG_SCHEMA signal, in its canonical unit, inside its plausible range unless allowed). What
/// the user should know (a constant replacing a logged column) is printed on stderr and
/// pushed onto `warnings`.
pub fn read_log(
    path: &Path,
    map: Option<&str>,
    consts: &[String],
    opts: &ReadOptions,
    warnings: &mut Vec<String>,
) -> Result<Log> {
    let map = match map {
        Some(m) => Some(ColumnMap::load(m)?),
        None => None,
    };
    let mut log = Log::read_with(path, map.as_ref(), opts)?;
    for c_full in consts {
        // The option as the messages show it (a name can be any length).
        let c = &plant_core::text::clip(c_full);
        let (name, value) = c_full
            .split_once('=')
            .ok_or_else(|| anyhow!("--const {c}: expected NAME=VALUE"))?;
        let name = name.trim();
        let shown = plant_core::text::clip(name);
        if name == "time" {
            bail!("--const {c}: time is the log's own column, it cannot be a constant");
        }
        let Some(sig) = plant_data::signal(name) else {
            let known: Vec<&str> = plant_data::signals()
                .iter()
                .map(|s| s.name)
                .filter(|n| *n != "time")
                .collect();
            bail!(
                "--const {c}: \"{shown}\" is not a LOG_SCHEMA signal; signals: {}",
                known.join(", ")
            );
        };
        let v: f64 = value.trim().parse().map_err(|_| {
            anyhow!(
                "--const {c}: \"{}\" is not a number",
                plant_core::text::clip(value.trim())
            )
        })?;
        if !v.is_finite() {
            bail!("--const {c}: the value must be finite");
        }
        if !opts.allow_implausible && !sig.plausible(v) {
            bail!(
                "--const {c}: {} {} is outside the plausible range {}..{} {} of {name} (docs/LOG_SCHEMA.md; --allow-implausible accepts it)",
                num(v),
                sig.unit,
                num(sig.range.0),
                num(sig.range.1),
                sig.unit
            );
        }
        if log.has(name) {
            let w = format!("--const {c}: replaces the log's own column {name}");
            warn(&w);
            warnings.push(w);
        }
        log = log.with_constant(name, v);
    }
    Ok(log)
}
