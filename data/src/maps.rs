//! Column maps: JSON descriptions of how a logger's own export becomes a LOG_SCHEMA log,
//! so that a file is read without editing it.
//!
//! ```json
//! {"name": "my_logger", "description": "...",
//!  "columns": {"battery_current": {"from": "I_pack", "unit": "A", "scale": -1.0},
//!              "motor_speed": {"from": "Speed [km/h]", "unit": "rpm", "scale": 73.3},
//!              "road_grade": {"derive": "grade_from_elevation", "from": "Elevation [m]",
//!                             "speed": "Speed [km/h]", "window_m": 50}},
//!  "keep_unmapped": true}
//! ```
//!
//! Each key of `columns` is a LOG_SCHEMA signal; the value read is `raw * scale + offset`
//! taken in `unit` (default: the source header's bracketed unit, else the canonical unit) and
//! converted to the signal's canonical unit. A sign flip is `"scale": -1`. One source column may
//! feed several signals. A source column the file lacks is an error naming both, unless the
//! entry has `"optional": true`. With `keep_unmapped` (default true) the columns no entry uses
//! are read by the plain LOG_SCHEMA rules (a mapped signal wins over an unmapped column of
//! the same name). `"repeated_time": "keep_last"` (or `"keep_first"`) drops rows that
//! repeat the previous row's time instead of rejecting the file (time going backwards stays
//! an error). `"clamp": [lo, hi]` bounds a signal to a data set's known range before the
//! plausibility check. The format, field by field: `docs/COLUMN_MAPS.md`.
//!
//! Shipped maps ([`ColumnMap::builtin_names`]): `panasonic_18650pf`, `bmw_i3_tum`,
//! `fastsim_cycle`.

use std::collections::BTreeMap;
use std::path::Path;

use plant_core::text::clip;
use plant_core::units;
use plant_core::Quantity;
use serde::{Deserialize, Serialize};

use crate::error::LogError;
use crate::signals;

/// How a derived signal is computed from its source columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Derive {
    /// Road grade, %, from an elevation column (`from`, `unit` default `m`) and a speed column
    /// (`speed`, `speed_unit` default the bracketed unit, else km/h): distance integrated from
    /// speed, grade = d(elevation)/d(distance) * 100 over a centred window of `window_m` of
    /// distance (default 50 m).
    GradeFromElevation,
}

fn one() -> f64 {
    1.0
}

fn yes() -> bool {
    true
}

/// How one LOG_SCHEMA signal is made from the source file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapEntry {
    /// Source column header (exact, or without its bracketed unit).
    pub from: String,
    /// Unit of `raw * scale + offset`; default: the source header's bracketed unit, else the
    /// signal's canonical unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Multiplier applied to the raw value (default 1; -1 flips a sign).
    #[serde(default = "one")]
    pub scale: f64,
    /// Added after the multiplication (default 0).
    #[serde(default)]
    pub offset: f64,
    /// When true a missing source column leaves the signal absent instead of an error.
    #[serde(default)]
    pub optional: bool,
    /// A derived signal (see [`Derive`]); `from` is then its main input.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub derive: Option<Derive>,
    /// Speed source column of a derived signal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<String>,
    /// Unit of the speed column (default: its bracketed unit, else km/h).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_unit: Option<String>,
    /// Smoothing window of a derived grade, m of distance (default 50).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_m: Option<f64>,
    /// `[lo, hi]` in the signal's canonical unit: values outside are set to the nearer bound
    /// before the plausibility check (a data set's known quirk, such as a pedal logged past
    /// 100 %; say why in `description`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clamp: Option<[f64; 2]>,
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

impl MapEntry {
    /// Applies [`MapEntry::clamp`] to values in the canonical unit (NaN, not sampled, stays).
    pub fn clamp_values(&self, values: &mut [f64]) {
        if let Some([lo, hi]) = self.clamp {
            for v in values.iter_mut().filter(|v| !v.is_nan()) {
                *v = v.clamp(lo, hi);
            }
        }
    }
}

/// What to do with a row whose time equals the previous row's (some real data sets repeat a
/// logged row). LOG_SCHEMA makes it an error; a map may declare the data set's habit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RepeatedTime {
    /// An error naming the row (the LOG_SCHEMA rule).
    #[default]
    Error,
    /// Keep the first row of a run of equal times.
    KeepFirst,
    /// Keep the last row of a run of equal times (the latest measurement).
    KeepLast,
}

/// A column map (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnMap {
    /// Name of the map (used in error messages).
    pub name: String,
    /// Free text: data set, authors, conventions.
    #[serde(default)]
    pub description: String,
    /// Target LOG_SCHEMA signal -> how it is made.
    pub columns: BTreeMap<String, MapEntry>,
    /// Whether the columns no entry uses are kept (default true).
    #[serde(default = "yes")]
    pub keep_unmapped: bool,
    /// Rows repeating the previous row's time: an error (default) or dropped.
    #[serde(default)]
    pub repeated_time: RepeatedTime,
}

const BUILTIN: &[(&str, &str)] = &[
    (
        "panasonic_18650pf",
        include_str!("../maps/panasonic_18650pf.json"),
    ),
    ("bmw_i3_tum", include_str!("../maps/bmw_i3_tum.json")),
    ("fastsim_cycle", include_str!("../maps/fastsim_cycle.json")),
];

impl ColumnMap {
    /// Parses and checks a map from JSON text; `origin` (a file path or a name) is used in
    /// error messages.
    pub fn from_json(origin: &str, text: &str) -> Result<ColumnMap, LogError> {
        let map: ColumnMap = serde_json::from_str(text).map_err(|e| LogError::InvalidMap {
            map: origin.to_string(),
            message: plant_core::text::clip_marked(&e.to_string()),
        })?;
        map.validate()?;
        Ok(map)
    }

    /// Checks that every target is a LOG_SCHEMA signal and every unit measures its quantity.
    pub fn validate(&self) -> Result<(), LogError> {
        // Names and units are the map author's text: clipped, so that a message stays short.
        let name = clip(&self.name);
        let bad = |message: String| LogError::InvalidMap {
            map: name.clone(),
            message,
        };
        for (target, e) in &self.columns {
            let sig = signals::signal(target).ok_or_else(|| LogError::UnknownSignal {
                file: format!("column map {name}"),
                name: clip(target),
            })?;
            if !e.scale.is_finite() || !e.offset.is_finite() {
                return Err(bad(format!("{target}: scale and offset must be finite")));
            }
            if let Some([lo, hi]) = e.clamp {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(bad(format!(
                        "{target}: clamp must be [lo, hi] with finite lo <= hi, found [{}, {}]",
                        plant_core::text::num(lo),
                        plant_core::text::num(hi)
                    )));
                }
            }
            let unit_err = |u: &str, q: Quantity| LogError::UnknownUnit {
                file: format!("column map {name}"),
                column: target.clone(),
                unit: clip(u),
                expected: format!(
                    " for {} (accepted: {})",
                    q.name(),
                    units::units_of(q).join(", ")
                ),
            };
            match e.derive {
                None => {
                    if let Some(u) = &e.unit {
                        if sig.conversion_from(u).is_none() {
                            return Err(unit_err(u, sig.quantity));
                        }
                    }
                }
                Some(Derive::GradeFromElevation) => {
                    if sig.quantity != Quantity::Percent {
                        return Err(bad(format!(
                            "{target}: grade_from_elevation makes a percentage, not {}",
                            sig.quantity
                        )));
                    }
                    if let Some(u) = &e.unit {
                        if units::conversion(Quantity::Length, u).is_none() {
                            return Err(unit_err(u, Quantity::Length));
                        }
                    }
                    if let Some(u) = &e.speed_unit {
                        if units::conversion(Quantity::Velocity, u).is_none() {
                            return Err(unit_err(u, Quantity::Velocity));
                        }
                    }
                    if let Some(w) = e.window_m {
                        if !(w.is_finite() && w > 0.0) {
                            return Err(bad(format!(
                                "{target}: window_m must be positive, found {}",
                                plant_core::text::num(w)
                            )));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// A shipped map by name (`panasonic_18650pf`, `bmw_i3_tum`, `fastsim_cycle`).
    pub fn builtin(name: &str) -> Option<ColumnMap> {
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .and_then(|(n, text)| ColumnMap::from_json(n, text).ok())
    }

    /// Names of the shipped maps.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    /// The JSON text of a shipped map.
    pub fn builtin_json(name: &str) -> Option<&'static str> {
        BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    /// A shipped map by name, or else a map file at the path `name_or_path`.
    pub fn load(name_or_path: &str) -> Result<ColumnMap, LogError> {
        if let Some(m) = ColumnMap::builtin(name_or_path) {
            return Ok(m);
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(LogError::InvalidMap {
                map: name_or_path.to_string(),
                message: format!(
                    "neither a shipped map ({}) nor an existing file",
                    ColumnMap::builtin_names().join(", ")
                ),
            });
        }
        let text = crate::files::read_json_text(path).map_err(|e| LogError::Io {
            file: name_or_path.to_string(),
            message: e.to_string(),
        })?;
        ColumnMap::from_json(name_or_path, &text)
    }

    /// The map as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn builtins_parse() {
        for n in ColumnMap::builtin_names() {
            let text = ColumnMap::builtin_json(n).unwrap();
            let m = ColumnMap::from_json(n, text).unwrap();
            assert_eq!(m.name, n);
            assert_eq!(ColumnMap::load(n).unwrap(), m);
        }
    }

    #[test]
    fn bad_maps() {
        let e = ColumnMap::from_json("x", r#"{"name":"x","columns":{"speed":{"from":"v"}}}"#)
            .unwrap_err();
        assert!(
            matches!(e, LogError::UnknownSignal { ref name, .. } if name == "speed"),
            "{e}"
        );
        let e = ColumnMap::from_json(
            "x",
            r#"{"name":"x","columns":{"vehicle_speed":{"from":"v","unit":"rpm"}}}"#,
        )
        .unwrap_err();
        assert!(
            matches!(e, LogError::UnknownUnit { ref unit, .. } if unit == "rpm"),
            "{e}"
        );
        let e = ColumnMap::from_json(
            "x",
            r#"{"name":"x","columns":{"road_grade":{"from":"e","derive":"nope"}}}"#,
        )
        .unwrap_err();
        assert!(matches!(e, LogError::InvalidMap { .. }), "{e}");
        assert!(ColumnMap::load("no_such_map").is_err());
    }
}
