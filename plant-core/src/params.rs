//! Parameter loading and validation helpers.
//!
//! Parameter schemas are serde structs with `deny_unknown_fields` and unit-suffixed keys;
//! [`from_value`] reports the JSON path of the field that failed, and the `check_*` helpers
//! validate ranges in `build()` with the same path convention.

use serde::de::DeserializeOwned;

use crate::{ParamError, Table1D};

/// Deserializes `value` into `T`, naming the JSON path of the first field that fails.
pub fn from_value<T: DeserializeOwned>(value: &serde_json::Value) -> Result<T, ParamError> {
    let mut track = serde_path_to_error::Track::new();
    let de = serde_path_to_error::Deserializer::new(value, &mut track);
    match T::deserialize(de) {
        Ok(v) => Ok(v),
        Err(e) => {
            let path = track.path().to_string();
            let path = if path == "." { String::new() } else { path };
            Err(ParamError::new(path, e.to_string()))
        }
    }
}

/// [`from_value`], with the name of a missing field appended to the path (serde reports a
/// missing field at its parent).
pub fn from_value_named<T: DeserializeOwned>(value: &serde_json::Value) -> Result<T, ParamError> {
    from_value(value).map_err(|e| {
        let missing = e
            .message
            .strip_prefix("missing field `")
            .and_then(|rest| rest.split('`').next())
            .map(str::to_string);
        match missing {
            Some(field) => ParamError::new(field, e.message.clone()).within(&e.path),
            None => e,
        }
    })
}

/// Checks a machine torque curve over speed: axis in rpm, values in Nm, none negative when
/// `motoring` (none positive otherwise). The error names `path` and the offending entry.
pub fn check_torque_curve(path: &str, t: &Table1D, motoring: bool) -> Result<(), ParamError> {
    if t.axis_unit() != "rpm" {
        return Err(ParamError::new(
            format!("{path}.axes[0].unit"),
            format!("must be \"rpm\", found \"{}\"", t.axis_unit()),
        ));
    }
    if t.unit() != "Nm" {
        return Err(ParamError::new(
            format!("{path}.unit"),
            format!("must be \"Nm\", found \"{}\"", t.unit()),
        ));
    }
    for (i, &v) in t.y().iter().enumerate() {
        if (motoring && v < 0.0) || (!motoring && v > 0.0) {
            let want = if motoring {
                "not be negative (motoring)"
            } else {
                "not be positive (generating)"
            };
            return Err(ParamError::new(
                format!("{path}.values[{i}]"),
                format!("must {want}, found {v}"),
            ));
        }
    }
    Ok(())
}

/// Checks that `v` is finite.
pub fn check_finite(path: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ParamError::new(
            path,
            format!("must be a finite number, found {v}"),
        ))
    }
}

/// Checks `v > 0`.
pub fn check_positive(path: &str, v: f64) -> Result<f64, ParamError> {
    check_finite(path, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(ParamError::new(
            path,
            format!("must be positive, found {v}"),
        ))
    }
}

/// Checks `v >= 0`.
pub fn check_non_negative(path: &str, v: f64) -> Result<f64, ParamError> {
    check_finite(path, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(ParamError::new(
            path,
            format!("must not be negative, found {v}"),
        ))
    }
}

/// Checks `lo <= v <= hi`.
pub fn check_range(path: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ParamError> {
    check_finite(path, v)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(ParamError::new(
            path,
            format!("must lie in [{lo}, {hi}], found {v}"),
        ))
    }
}

/// Checks an efficiency: `0 < v <= 1`.
pub fn check_efficiency(path: &str, v: f64) -> Result<f64, ParamError> {
    check_finite(path, v)?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(ParamError::new(
            path,
            format!("an efficiency must lie in (0, 1], found {v}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        mass_kg: f64,
    }
    #[derive(Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        thermal: Inner,
    }

    #[test]
    fn error_names_the_path() {
        let v = serde_json::json!({"thermal": {"mass_kg": "heavy"}});
        let e = from_value::<Outer>(&v).unwrap_err();
        assert_eq!(e.path, "thermal.mass_kg");
        let v = serde_json::json!({"thermal": {"mass_kg": 1.0, "extra": 2}});
        let e = from_value::<Outer>(&v).unwrap_err();
        assert!(e.message.contains("extra"), "{e}");
    }
}
