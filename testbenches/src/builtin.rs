//! Files shipped inside p2sim: the reference parameter set (`wsu_p2/*.json`, from
//! `plant-data`), the shipped topologies (`topologies/*.json`: benches and vehicles, some of
//! them overlays of another, `docs/TOPOLOGY.md`) and the patches the benches apply by the log
//! (`topologies/patches/*.json`).

use plant_vehicle_assembly::{AssemblyError, Overlay, Topology};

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
        "topologies/patches/vehicle_mixed.json",
        include_str!("../topologies/patches/vehicle_mixed.json"),
    ),
    (
        "topologies/patches/vehicle_pedals.json",
        include_str!("../topologies/patches/vehicle_pedals.json"),
    ),
    (
        "topologies/patches/vehicle_pedal_feedforward.json",
        include_str!("../topologies/patches/vehicle_pedal_feedforward.json"),
    ),
    (
        "topologies/patches/engine_throttle.json",
        include_str!("../topologies/patches/engine_throttle.json"),
    ),
    (
        "topologies/patches/engine_no_pedal.json",
        include_str!("../topologies/patches/engine_no_pedal.json"),
    ),
    (
        "topologies/patches/drivetrain_friction_brake.json",
        include_str!("../topologies/patches/drivetrain_friction_brake.json"),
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

/// The shipped patch `topologies/patches/<name>.json` (an [`Overlay`] without `$base`, applied
/// by a bench to its topology).
pub fn patch(name: &str) -> Result<Overlay, AssemblyError> {
    let path = format!("topologies/patches/{name}.json");
    let text = file(&path)
        .ok_or_else(|| AssemblyError::Invalid(format!("shipped patch {path} is missing")))?;
    Overlay::from_json(text, &path).map_err(|message| AssemblyError::Topology {
        file: path.clone(),
        message,
    })
}

/// Applies the shipped patch `name` ([`patch`]) to `topo`, once: a bench prepares a topology
/// again for a part of its log or a robust start ([`Overlay::apply_again`]).
pub fn apply_patch(topo: &mut Topology, name: &str) -> Result<(), AssemblyError> {
    let path = format!("topologies/patches/{name}.json");
    patch(name)?
        .apply_again(topo, &path)
        .map_err(|message| AssemblyError::Topology {
            file: path,
            message,
        })
}
