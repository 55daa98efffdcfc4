//! Parameter loading and validation helpers.
//!
//! Parameter schemas are serde structs with `deny_unknown_fields` and unit-suffixed keys;
//! [`from_value`] reports the JSON path of the field that failed, and the `check_*` helpers
//! validate ranges in `build()` with the same path convention.

use serde::de::DeserializeOwned;

use crate::ParamError;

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
