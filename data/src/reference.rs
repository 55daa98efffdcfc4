//! The reference vehicle parameter sets, embedded at compile time from `data/reference`.

macro_rules! files {
    ($($f:literal),* $(,)?) => {
        &[$((concat!("wsu_p2/", $f), include_str!(concat!("../reference/wsu_p2/", $f)))),*]
    };
}

static FILES: &[(&str, &str)] = files![
    "accessories.json",
    "bms.json",
    "chassis.json",
    "driveline.json",
    "driver.json",
    "emachine.json",
    "engine_lea.json",
    "engine_stock.json",
    "ess.json",
    "hsc.json",
    "mcu.json",
    "tcm.json",
    "torque_converter.json",
    "vehicle.json",
];

/// The text of an embedded reference file, by path relative to `data/reference`
/// (`"wsu_p2/ess.json"`); `None` for an unknown path.
pub fn reference_file(path: &str) -> Option<&'static str> {
    let path = path.trim_start_matches("./");
    FILES.iter().find(|(p, _)| *p == path).map(|(_, t)| *t)
}

/// Every embedded reference file as (path, text), e.g. `("wsu_p2/ess.json", "{...}")`.
pub fn reference_files() -> &'static [(&'static str, &'static str)] {
    FILES
}

/// Names of the embedded parameter sets (`["wsu_p2"]`).
pub fn parameter_sets() -> Vec<&'static str> {
    let mut sets: Vec<&'static str> = FILES
        .iter()
        .filter_map(|(p, _)| p.split('/').next())
        .collect();
    sets.dedup();
    sets
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn files_are_json() {
        assert_eq!(parameter_sets(), vec!["wsu_p2"]);
        for (p, t) in reference_files() {
            serde_json::from_str::<serde_json::Value>(t).unwrap_or_else(|e| panic!("{p}: {e}"));
        }
        assert!(reference_file("wsu_p2/ess.json").is_some());
        assert!(reference_file("wsu_p2/nope.json").is_none());
    }
}
