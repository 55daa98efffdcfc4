//! The shipped topologies: each overlay resolves to the variant of its base that it names, and
//! the typed builder produces the topology the JSON describes, which runs bit for bit the same.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use plant_ess::pack::ports as pack;
use plant_vehicle_assembly::builder::TopologyBuilder;
use plant_vehicle_assembly::resolve::join;
use plant_vehicle_assembly::{
    ports_of, Assembly, BuildOptions, FileResolver, Interp, RecordSpec, Series, SignalSource,
    Topology,
};
use serde_json::{json, Value};

/// The repository's folder of a `builtin:` prefix.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Reads files on disk, `builtin:` names from the repository's folders (as p2sim ships them).
struct Disk;

impl FileResolver for Disk {
    fn read(&self, base: &str, reference: &str) -> Result<(String, String), String> {
        let name = join(base, reference);
        let path = match name.strip_prefix("builtin:") {
            Some(rest) => {
                let (dir, file) = rest.split_once('/').ok_or("no folder")?;
                let dir = match dir {
                    "wsu_p2" => "data/reference/wsu_p2",
                    "bmw_i3" => "data/params/bmw_i3",
                    "topologies" => "testbenches/topologies",
                    d => return Err(format!("no shipped folder {d}")),
                };
                root().join(dir).join(file)
            }
            None => PathBuf::from(&name),
        };
        std::fs::read_to_string(&path)
            .map(|t| (t, name.clone()))
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}

fn shipped(name: &str) -> Topology {
    Topology::load(&format!("builtin:topologies/{name}.json"), &Disk)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn component<'a>(t: &'a mut Topology, id: &str) -> &'a mut plant_vehicle_assembly::ComponentSpec {
    t.component_mut(id).unwrap()
}

#[test]
fn wsu_p2_stock_is_wsu_p2_with_the_stock_engine() {
    let mut want = shipped("wsu_p2");
    let stock = shipped("wsu_p2_stock");
    want.name = "wsu_p2_stock".into();
    want.description.clone_from(&stock.description);
    let engine = json!("builtin:wsu_p2/engine_stock.json");
    component(&mut want, "hsc").params["engine"] = engine.clone();
    component(&mut want, "ecm").params = engine.clone();
    component(&mut want, "engine").params = engine;
    assert_eq!(stock, want);
}

fn vehicle_bench_of(mut t: Topology, description: &str) -> Topology {
    t.name = "vehicle_bench".into();
    t.description = description.into();
    t.record.push(RecordSpec {
        signal: "friction_brake_torque [Nm]".into(),
        from: "hsc.brake_torque".into(),
    });
    t
}

#[test]
fn vehicle_bench_is_wsu_p2_recording_the_friction_brakes() {
    let bench = shipped("vehicle_bench");
    assert_eq!(
        bench,
        vehicle_bench_of(shipped("wsu_p2"), &bench.description)
    );
}

#[test]
fn the_vehicle_bench_variants_patch_the_vehicle_bench() {
    let base = shipped("vehicle_bench");
    let patched = |name: &str| {
        let file = format!("builtin:topologies/patches/{name}.json");
        let (text, _) = Disk.read("", &file).unwrap();
        let o = plant_vehicle_assembly::Overlay::from_json(&text, &file).unwrap();
        let mut t = base.clone();
        o.apply(&mut t, &file).unwrap_or_else(|e| panic!("{e}"));
        t
    };
    // vehicle_mixed: the MCU on the logged command.
    let mixed = patched("vehicle_mixed");
    let mut want = base.clone();
    want.connections.retain(|c| c.to != "mcu.torque_request");
    want.inputs.push(plant_vehicle_assembly::InputBinding::new(
        "mcu.torque_request",
        "motor_torque_cmd",
        Interp::Linear,
    ));
    assert_eq!(mixed, want);
    // vehicle_pedals: no driver, the logged pedals into every input it fed.
    let pedals = patched("vehicle_pedals");
    let mut want = base.clone();
    let dt = want.time_step_s;
    let mut bindings = Vec::new();
    for c in &want.connections {
        let signal = match c.from.as_str() {
            "driver.accel_pedal" => "accel_pedal",
            "driver.brake_pedal" => "brake_pedal",
            _ => continue,
        };
        bindings.push(plant_vehicle_assembly::InputBinding {
            delay_s: f64::from(c.delay) * dt,
            ..plant_vehicle_assembly::InputBinding::new(c.to.clone(), signal, Interp::Linear)
        });
    }
    want.connections
        .retain(|c| !c.from.starts_with("driver.") && !c.to.starts_with("driver."));
    want.inputs.retain(|b| !b.to.starts_with("driver."));
    want.components.retain(|c| c.id != "driver");
    want.record.retain(|r| !r.from.starts_with("driver."));
    want.inputs.extend(bindings);
    assert_eq!(pedals, want);
}

/// The shipped patches (applied by the benches by the log) parse and apply to their bench.
#[test]
fn the_shipped_patches_apply() {
    for (patch, bench) in [
        ("vehicle_pedal_feedforward", "vehicle_bench"),
        ("vehicle_mixed", "vehicle_bench"),
        ("vehicle_pedals", "vehicle_bench"),
        ("engine_throttle", "engine_bench"),
        ("engine_no_pedal", "engine_bench"),
        ("drivetrain_friction_brake", "drivetrain_bench"),
    ] {
        let file = format!("builtin:topologies/patches/{patch}.json");
        let (text, _) = Disk.read("", &file).unwrap();
        let o = plant_vehicle_assembly::Overlay::from_json(&text, &file).unwrap();
        let mut t = shipped(bench);
        assert!(
            !o.is_applied(&t) || o.add_inputs.is_empty(),
            "{patch} on {bench}"
        );
        o.apply(&mut t, &file).unwrap_or_else(|e| panic!("{e}"));
        assert!(o.is_applied(&t), "{patch} on {bench}");
        // A bench prepares its topology again (a part of the log, a robust start): applying
        // the patch again is applying it once, with the second patch's values.
        let once = t.clone();
        o.apply_again(&mut t, &file)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(t, once, "{patch} on {bench}");
        let mut later = o.clone();
        for b in &mut later.add_inputs {
            b.delay_s = -0.05;
        }
        later
            .apply_again(&mut t, &file)
            .unwrap_or_else(|e| panic!("{e}"));
        let mut expected = once.clone();
        for b in &mut expected.inputs {
            if later.add_inputs.iter().any(|a| a.to == b.to) {
                b.delay_s = -0.05;
            }
        }
        assert_eq!(t, expected, "{patch} on {bench}");
        // Applied plainly a second time, a patch that removes refuses: it names what is gone.
        if !o.remove_inputs.is_empty() {
            assert!(
                o.apply(&mut t.clone(), &file).is_err(),
                "{patch} on {bench}"
            );
        }
    }
}

/// The ESS bench (`topologies/ess_bench.json`) built in Rust.
fn ess_bench_built() -> Topology {
    let mut b = TopologyBuilder::new("ess_bench");
    b.description(
        "Battery pack fed with measured current (feed-forward bench): voltage, SOC and temperature simulated.",
    )
    .time_step_s(0.01);
    let ess = b.component(
        "ess",
        plant_ess::Pack::KIND,
        ports_of!(plant_ess::pack::ports),
        json!("builtin:wsu_p2/ess.json"),
    );
    b.input(
        ess.inp(pack::input::current),
        "battery_current",
        Interp::Hold,
    );
    b.input(
        ess.inp(pack::input::ambient_temp),
        "ambient_temp",
        Interp::Hold,
    )
    .default = Some(25.0);
    b.record("battery_voltage", ess.out(pack::output::voltage))
        .record("battery_soc", ess.out(pack::output::soc))
        .record("battery_temp", ess.out(pack::output::cell_temp));
    b.build()
}

/// A pack current profile (A, positive discharging) and the ambient in degC.
struct Profile;

impl SignalSource for Profile {
    fn series(
        &self,
        signal: &str,
        _q: plant_core::Quantity,
    ) -> Result<Option<(Series, plant_core::Quantity)>, String> {
        if signal != "battery_current" {
            return Ok(None);
        }
        let time: Vec<f64> = (0..400).map(|k| f64::from(k) * 0.05).collect();
        let current: Vec<f64> = time
            .iter()
            .map(|t| 60.0 * (0.7 * t).sin() + 25.0 * (2.3 * t).cos())
            .collect();
        let s = Series::new(Arc::from(time), Arc::from(current)).ok_or("series")?;
        Ok(Some((s, plant_core::Quantity::Current)))
    }
    fn to_bus(&self, signal: &str, _q: plant_core::Quantity, v: f64) -> Result<f64, String> {
        Ok(if signal == "ambient_temp" {
            v + plant_core::units::ZERO_CELSIUS_K
        } else {
            v
        })
    }
}

/// Every output of `topo` after each of `steps` steps, as bits.
fn trace(topo: &Topology, steps: u64) -> Vec<Vec<u64>> {
    let opts = BuildOptions {
        base: String::new(),
        overrides: Vec::new(),
    };
    let mut asm = Assembly::build(topo, &Disk, &Profile, &opts).unwrap_or_else(|e| panic!("{e}"));
    let slots: Vec<usize> = asm
        .outputs()
        .iter()
        .map(|(p, _)| asm.output_slot(p).unwrap())
        .collect();
    let mut rows = Vec::new();
    asm.run_steps(steps, |a| {
        rows.push(slots.iter().map(|&s| a.value(s).to_bits()).collect());
    })
    .expect("finite");
    rows
}

#[test]
fn the_built_ess_bench_is_the_json_one_and_runs_the_same() {
    let json = shipped("ess_bench");
    let built = ess_bench_built();
    assert_eq!(built, json);
    let a = trace(&json, 1500);
    assert_eq!(a.len(), 1500);
    assert_eq!(a, trace(&built, 1500));
    // The pack did move: the voltage changes along the profile.
    let v: Vec<u64> = a.iter().map(|r| r[0]).collect();
    assert!(v.windows(2).any(|w| w[0] != w[1]));
}

#[test]
fn a_topology_without_base_has_no_files_and_an_overlay_lists_its_chain() {
    let r = plant_vehicle_assembly::overlay::load("builtin:topologies/vehicle_bench.json", &Disk)
        .unwrap();
    assert_eq!(
        r.files,
        [
            "builtin:topologies/vehicle_bench.json",
            "builtin:topologies/wsu_p2.json"
        ]
    );
    let v: Value = serde_json::to_value(&r.topology).unwrap();
    assert_eq!(v["name"], "vehicle_bench");
}
