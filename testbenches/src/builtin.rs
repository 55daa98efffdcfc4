//! Files shipped inside p2sim: the reference parameter set (`wsu_p2/*.json`, from
//! `plant-data`) and the shipped topologies (`topologies/*.json`: benches and vehicles).

/// The shipped topologies: (`topologies/<name>.json`, text).
pub const TOPOLOGIES: &[(&str, &str)] = &[
    (
        "topologies/ess_bench.json",
        include_str!("../topologies/ess_bench.json"),
    ),
    (
        "topologies/wsu_p2.json",
        include_str!("../topologies/wsu_p2.json"),
    ),
    (
        "topologies/wsu_p2_stock.json",
        include_str!("../topologies/wsu_p2_stock.json"),
    ),
    (
        "topologies/emachine_bench.json",
        include_str!("../topologies/emachine_bench.json"),
    ),
    (
        "topologies/engine_bench.json",
        include_str!("../topologies/engine_bench.json"),
    ),
    (
        "topologies/drivetrain_bench.json",
        include_str!("../topologies/drivetrain_bench.json"),
    ),
    (
        "topologies/vehicle_bench.json",
        include_str!("../topologies/vehicle_bench.json"),
    ),
    (
        "topologies/bmw_i3_edrive_bench.json",
        include_str!("../topologies/bmw_i3_edrive_bench.json"),
    ),
    (
        "bmw_i3/emachine.json",
        include_str!("../../data/params/bmw_i3/emachine.json"),
    ),
    (
        "bmw_i3/mcu.json",
        include_str!("../../data/params/bmw_i3/mcu.json"),
    ),
    (
        "bmw_i3/accessories.json",
        include_str!("../../data/params/bmw_i3/accessories.json"),
    ),
    (
        "topologies/bmw_i3.json",
        include_str!("../topologies/bmw_i3.json"),
    ),
    (
        "bmw_i3/ess.json",
        include_str!("../../data/params/bmw_i3/ess.json"),
    ),
    (
        "bmw_i3/bms.json",
        include_str!("../../data/params/bmw_i3/bms.json"),
    ),
    (
        "bmw_i3/chassis.json",
        include_str!("../../data/params/bmw_i3/chassis.json"),
    ),
    (
        "bmw_i3/driveline.json",
        include_str!("../../data/params/bmw_i3/driveline.json"),
    ),
    (
        "bmw_i3/vcu.json",
        include_str!("../../data/params/bmw_i3/vcu.json"),
    ),
];

/// The text of a shipped file (`wsu_p2/ess.json`, `topologies/ess_bench.json`).
pub fn file(path: &str) -> Option<&'static str> {
    if let Some(t) = plant_data::reference_file(path) {
        return Some(t);
    }
    TOPOLOGIES.iter().find(|(n, _)| *n == path).map(|(_, t)| *t)
}

/// Every shipped file name.
pub fn names() -> Vec<&'static str> {
    let mut v: Vec<&str> = plant_data::reference_files()
        .iter()
        .map(|(n, _)| *n)
        .collect();
    v.extend(TOPOLOGIES.iter().map(|(n, _)| *n));
    v
}

/// Names of the shipped vehicles (`p2sim run --vehicle NAME`).
pub const VEHICLES: &[&str] = &["wsu_p2", "wsu_p2_stock", "bmw_i3"];
