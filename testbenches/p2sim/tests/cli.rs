//! The `p2sim` binary end to end: every user error prints one line on stderr naming the file,
//! row and column (or the topology path) and exits with code 2, never a panic; and the success
//! paths of `list`, `bench ess --json` and `run --json`.
//!
//! Fixtures are written to a fresh directory under the system temp dir.

mod common;

use std::path::Path;

use common::*;
use serde_json::Value;

const WSU_P2: &str = include_str!("../../topologies/wsu_p2.json");

/// The shipped wsu_p2 topology edited by `edit`, written as `name`.
fn vehicle(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(WSU_P2).expect("wsu_p2.json");
    edit(&mut v);
    write(dir, name, &serde_json::to_string_pretty(&v).expect("json"))
}

fn connections(v: &mut Value) -> &mut Vec<Value> {
    v["connections"].as_array_mut().expect("connections")
}

#[test]
fn log_errors_name_file_row_and_column() {
    let d = temp_dir("log");
    let f = write(
        &d,
        "nonnumeric.csv",
        "time,battery_current,battery_voltage\n0,1,3.6\n1,abc,3.6\n",
    );
    fails(
        &["bench", "ess", "--data", &f],
        &[
            &f,
            "row 3",
            "column battery_current",
            "\"abc\"",
            "not a number",
        ],
    );

    let f = write(
        &d,
        "infinite.csv",
        "time,battery_current,battery_voltage\n0,1,3.6\n1,inf,3.6\n",
    );
    fails(
        &["bench", "ess", "--data", &f],
        &[
            &f,
            "row 3",
            "column battery_current",
            "\"inf\"",
            "not finite",
        ],
    );

    let f = write(
        &d,
        "backwards.csv",
        "time,battery_current,battery_voltage\n0,1,3.6\n2,1,3.6\n1,1,3.6\n",
    );
    fails(
        &["bench", "ess", "--data", &f],
        &[&f, "row 4", "column time", "does not increase"],
    );

    let f = write(&d, "nocurrent.csv", "time,battery_voltage\n0,3.6\n1,3.6\n");
    fails(
        &["bench", "ess", "--data", &f],
        &[&f, "required column battery_current is missing"],
    );

    let f = write(
        &d,
        "furlong.csv",
        "time,battery_current[furlong],battery_voltage\n0,1,3.6\n1,1,3.6\n",
    );
    fails(
        &["bench", "ess", "--data", &f],
        &[
            &f,
            "column battery_current[furlong]",
            "unknown unit \"furlong\"",
            "A",
        ],
    );
}

#[test]
fn topology_errors_name_the_topology_path() {
    let d = temp_dir("topology");
    let cycle = write(&d, "short.csv", &short_cycle());

    let f = vehicle(&d, "bad_kind.json", |v| {
        v["components"][0]["kind"] = Value::from("driver.nope")
    });
    let line = fails(
        &["run", "--vehicle", &f, "--cycle", &cycle],
        &[
            "component \"driver\"",
            "unknown kind \"driver.nope\"",
            "known kinds",
        ],
    );
    for kind in plant_testbenches::EXPECTED_KINDS {
        assert!(line.contains(kind), "the known kinds lack {kind}: {line}");
    }

    let f = vehicle(&d, "bad_port.json", |v| {
        connections(v)[0]["from"] = Value::from("chassis.vehicle_sped")
    });
    fails(
        &["run", "--vehicle", &f, "--cycle", &cycle],
        &[
            "connections[0].from",
            "chassis has no output \"vehicle_sped\"",
            "outputs: ",
            "vehicle_speed",
            "wheel_speed",
            "distance",
        ],
    );

    let f = vehicle(&d, "bad_quantity.json", |v| {
        connections(v)[0]["from"] = Value::from("ess.soc")
    });
    fails(
        &["run", "--vehicle", &f, "--cycle", &cycle],
        &[
            "connections[0]",
            "ess.soc",
            "Percent",
            "driver.vehicle_speed",
            "Velocity",
        ],
    );

    let f = vehicle(&d, "driven_twice.json", |v| {
        connections(v)
            .push(serde_json::json!({"from": "chassis.vehicle_speed", "to": "hsc.vehicle_speed"}));
    });
    let n = serde_json::from_str::<Value>(WSU_P2).expect("json")["connections"]
        .as_array()
        .expect("array")
        .len();
    fails(
        &["run", "--vehicle", &f, "--cycle", &cycle],
        &[
            &format!("connections[{n}]"),
            "input hsc.vehicle_speed is driven twice",
            "chassis.vehicle_speed",
        ],
    );

    let f = vehicle(&d, "undriven.json", |v| {
        connections(v).retain(|c| c["to"] != "hsc.gear")
    });
    fails(
        &["run", "--vehicle", &f, "--cycle", &cycle],
        &["not driven", "hsc.gear"],
    );

    let f = vehicle(&d, "missing_params.json", |v| {
        v["components"][0]["params"] = Value::from("no_such_driver.json")
    });
    fails(
        &["run", "--vehicle", &f, "--cycle", &cycle],
        &["component \"driver\"", "no_such_driver.json"],
    );
}

#[test]
fn parameter_file_errors_name_the_file_and_the_field() {
    let d = temp_dir("params");
    let log = write(&d, "cell.csv", &cell_log(41));
    // The SOC axis of the OCV table goes 0, 5, 10, 4, ...
    let mut v: Value = serde_json::from_str(ESS).expect("ess.json");
    v["ocv"]["axes"][0]["values"][3] = Value::from(4.0);
    let f = write(&d, "bad_ess.json", &v.to_string());
    fails(
        &["bench", "ess", "--data", &log, "--params", &f],
        &["bad_ess.json", "ocv", "soc", "not strictly increasing"],
    );

    // The same with the SOC in the log (no OCV inversion before the build).
    let log_soc = write(
        &d,
        "cell_soc.csv",
        "time,battery_current,battery_voltage,battery_soc\n0,1,3.9,90\n1,1,3.9,90\n",
    );
    fails(
        &["bench", "ess", "--data", &log_soc, "--params", &f],
        &["bad_ess.json", "ocv", "soc", "not strictly increasing"],
    );

    // A vehicle whose pack file has a bad temperature axis.
    let mut v: Value = serde_json::from_str(ESS).expect("ess.json");
    v["r0"]["axes"][1]["values"][2] = Value::from(-20.0);
    let bad = write(&d, "bad_r0.json", &v.to_string());
    let cycle = write(&d, "short.csv", &short_cycle());
    let topo = vehicle(&d, "bad_pack.json", |t| {
        for c in t["components"].as_array_mut().expect("components") {
            if c["id"] == "ess" {
                c["params"] = Value::from(bad.clone());
            }
        }
    });
    fails(
        &["run", "--vehicle", &topo, "--cycle", &cycle],
        &[
            "component \"ess\"",
            "bad_r0.json",
            "r0",
            "cell_temp",
            "not strictly increasing",
        ],
    );

    let missing = d.join("nonexistent.json").to_string_lossy().into_owned();
    fails(
        &["bench", "ess", "--data", &log, "--params", &missing],
        &["nonexistent.json"],
    );
}

#[test]
fn cycle_errors_name_file_and_row() {
    let d = temp_dir("cycle");
    let f = write(
        &d,
        "negative.csv",
        "time,vehicle_speed\n0,0\n1,5\n2,-3\n3,0\n",
    );
    fails(&["run", "--cycle", &f], &[&f, "row 4", "negative"]);
    let f = write(
        &d,
        "backwards.csv",
        "time,vehicle_speed\n0,0\n2,5\n1,3\n3,0\n",
    );
    fails(
        &["run", "--cycle", &f],
        &[&f, "row 4", "column time", "does not increase"],
    );
    fails(
        &["run", "--cycle", "no_such_cycle"],
        &["unknown cycle \"no_such_cycle\"", "udds", "hwfet"],
    );
    fails(
        &["run", "--vehicle", "no_such_vehicle"],
        &["unknown vehicle \"no_such_vehicle\"", "wsu_p2"],
    );
}

#[test]
fn option_errors_name_the_option() {
    let d = temp_dir("options");
    let log = write(&d, "cell.csv", &cell_log(41));
    let cycle = write(&d, "short.csv", &short_cycle());
    fails(
        &["run", "--cycle", &cycle, "--set", "chassis.mass_kgg=1"],
        &[
            "--set chassis.mass_kgg",
            "no parameter \"mass_kgg\"",
            "mass_kg",
        ],
    );
    fails(
        &["run", "--cycle", &cycle, "--set", "chassy.mass_kg=1"],
        &["--set chassy.mass_kg", "no component \"chassy\"", "chassis"],
    );
    fails(
        &["bench", "ess", "--data", &log, "--set", "ess.capacity=1"],
        &["--set ess.capacity", "cell_capacity_Ah"],
    );
    fails(
        &["bench", "nope", "--data", &log],
        &["unknown bench \"nope\"", "ess"],
    );
    fails(
        &["bench", "ess", "--data", &log, "--map", "no_such_map"],
        &["column map no_such_map", "panasonic_18650pf"],
    );
    fails(
        &["run", "--cycle", &cycle, "--mode", "turbo"],
        &["--mode", "unknown mode \"turbo\"", "engine-only"],
    );
}

#[test]
fn list_names_every_kind() {
    let out = p2sim(&["list"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    for kind in plant_testbenches::EXPECTED_KINDS {
        assert!(
            out.stdout
                .lines()
                .any(|l| l.split_whitespace().next() == Some(kind)),
            "p2sim list lacks {kind}:\n{}",
            out.stdout
        );
    }
    for section in [
        "component kinds:",
        "benches:",
        "parameter sets:",
        "data maps:",
    ] {
        assert!(out.stdout.contains(section), "p2sim list lacks {section}");
    }
    assert!(out.stdout.contains("wsu_p2"));
}

#[test]
fn every_expected_kind_is_registered() {
    let kinds: Vec<&str> = plant_core::kinds().iter().map(|k| k.kind).collect();
    for kind in plant_testbenches::EXPECTED_KINDS {
        assert!(
            kinds.contains(kind),
            "{kind} is not registered; registered: {}",
            kinds.join(", ")
        );
    }
}

fn number(v: &Value, path: &str) -> f64 {
    v.pointer(path)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("{path} is not a number in {v}"))
}

#[test]
fn bench_ess_json() {
    let d = temp_dir("bench");
    let log = write(&d, "cell.csv", &cell_log(201));
    let params = write(&d, "cell_ess.json", &cell_params());
    let out = p2sim(&[
        "bench", "ess", "--data", &log, "--params", &params, "--json",
    ]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let v: Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("not one JSON object ({e}):\n{}", out.stdout));
    assert!(v.is_object());
    for m in ["rmse", "mae", "max_abs", "bias"] {
        let x = number(&v, &format!("/signals/battery_voltage/{m}"));
        assert!(x.is_finite() && x.abs() < 0.5, "battery_voltage {m} = {x}");
    }
    let rmse = number(&v, "/signals/battery_voltage/rmse");
    let max_abs = number(&v, "/signals/battery_voltage/max_abs");
    assert!(rmse <= max_abs + 1e-12);
    assert_eq!(number(&v, "/steps"), 10_001.0);
    assert_eq!(v["bench"], "ess");
}

#[test]
fn run_json() {
    let d = temp_dir("run");
    let cycle = write(&d, "short.csv", &short_cycle());
    let out = p2sim(&["run", "--cycle", &cycle, "--json"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let v: Value = serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("not one JSON object ({e}):\n{}", out.stdout));
    for key in [
        "distance_km",
        "duration_s",
        "fuel_g",
        "fuel_l_per_100km",
        "fuel_energy_wh_per_km",
        "electric_energy_wh_per_km",
        "soc_start_pct",
        "soc_end_pct",
        "speed_rmse_kmh",
        "steps",
    ] {
        let x = number(&v, &format!("/{key}"));
        assert!(x.is_finite(), "{key} = {x}");
    }
    // 0 -> 30 km/h in 10 s, 10 s at 30 km/h, back to 0 in 10 s: 166.7 m.
    let km = number(&v, "/distance_km");
    assert!((km - 0.1667).abs() < 0.01, "distance {km} km");
    assert_eq!(number(&v, "/steps"), 3001.0);
    assert!((number(&v, "/duration_s") - 30.01).abs() < 1e-9);
    assert!(number(&v, "/speed_rmse_kmh") < 1.5);
    assert!(number(&v, "/soc_end_pct") < number(&v, "/soc_start_pct"));
    assert!(number(&v, "/electric_energy_wh_per_km") > 0.0);
}

/// The crate graph of docs/ARCHITECTURE.md: only the binary has clap, indicatif and anyhow;
/// a component crate depends on no assembly, and on no other component crate except the soft
/// ECUs on the engine and e-machine models; plant-ess has nalgebra and levenberg-marquardt
/// only behind its `identify` feature.
#[test]
fn the_crates_keep_the_architecture() {
    fn dependencies(manifest: &str) -> Vec<(String, String)> {
        let text = std::fs::read_to_string(repo().join(manifest)).expect("manifest");
        let mut deps = Vec::new();
        let mut in_deps = false;
        for line in text.lines() {
            let line = line.trim();
            if line.starts_with('[') {
                in_deps = line == "[dependencies]";
                continue;
            }
            if in_deps && !line.is_empty() && !line.starts_with('#') {
                let name = line.split(['.', ' ', '=']).next().unwrap_or("").to_string();
                deps.push((name, line.to_string()));
            }
        }
        deps
    }
    let libraries = [
        "plant-core/Cargo.toml",
        "engine/Cargo.toml",
        "emachine/Cargo.toml",
        "ess/Cargo.toml",
        "drivetrain/Cargo.toml",
        "soft-ecus/Cargo.toml",
        "driver/Cargo.toml",
        "vehicle-assembly/Cargo.toml",
        "cycles/Cargo.toml",
        "data/Cargo.toml",
        "testbenches/Cargo.toml",
        "testbenches/diagnosis/Cargo.toml",
        "testbenches/report/Cargo.toml",
        "testbenches/synth/Cargo.toml",
    ];
    for m in libraries {
        for (name, _) in dependencies(m) {
            assert!(
                ![
                    "clap",
                    "clap_complete",
                    "clap_mangen",
                    "indicatif",
                    "anyhow"
                ]
                .contains(&name.as_str()),
                "{m} depends on {name}"
            );
        }
    }
    let components = [
        ("engine/Cargo.toml", &[][..]),
        ("emachine/Cargo.toml", &[][..]),
        ("ess/Cargo.toml", &[][..]),
        ("drivetrain/Cargo.toml", &[][..]),
        ("driver/Cargo.toml", &[][..]),
        (
            "soft-ecus/Cargo.toml",
            &["plant-engine", "plant-emachine"][..],
        ),
    ];
    for (m, allowed) in components {
        for (name, _) in dependencies(m) {
            if name.starts_with("plant-") && name != "plant-core" {
                assert!(allowed.contains(&name.as_str()), "{m} depends on {name}");
            }
        }
    }
    for (name, line) in dependencies("ess/Cargo.toml") {
        if name == "nalgebra" || name == "levenberg-marquardt" {
            assert!(line.contains("optional = true"), "ess: {line}");
        }
    }
}

#[test]
fn mode_is_refused_on_a_bench_without_an_hsc() {
    let d = temp_dir("mode");
    let log = write(&d, "cell.csv", &cell_log(41));
    let params = write(&d, "cell_ess.json", &cell_params());
    let model = ["ess", "--data", &log, "--params", &params];
    for cmd in ["validate", "diagnose"] {
        let mut args = vec![cmd];
        args.extend(model);
        args.extend(["--mode", "ev"]);
        fails(
            &args,
            &[
                "--mode ev",
                "the ess bench",
                "benches that take a mode: vehicle, vehicle_mixed, vehicle_pedals",
            ],
        );
    }
    let mut args = vec!["validate"];
    args.extend(model);
    args.extend(["--mode", "sport"]);
    fails(
        &args,
        &[
            "--mode",
            "unknown mode \"sport\"",
            "cd, cs, engine-only, ev",
        ],
    );
}

#[test]
fn progress_prints_a_line_per_stage() {
    let d = temp_dir("progress");
    let log = write(&d, "cell.csv", &cell_log(41));
    let params = write(&d, "cell_ess.json", &cell_params());
    let out = succeeds(&[
        "validate",
        "ess",
        "--data",
        &log,
        "--params",
        &params,
        "--progress",
        "--json",
    ]);
    let lines: Vec<&str> = out.stderr.lines().collect();
    assert_eq!(lines.len(), 3, "{}", out.stderr);
    assert_eq!(lines[0], "validate: simulating (1 simulation)...");
    assert!(
        lines[1].starts_with("validate: simulating done, 1 simulation in "),
        "{}",
        lines[1]
    );
    assert!(
        lines[2].starts_with("validate: done, 1 simulation in "),
        "{}",
        lines[2]
    );
    // Without --progress (and stderr not a terminal) nothing is printed.
    let out = succeeds(&[
        "validate", "ess", "--data", &log, "--params", &params, "--json",
    ]);
    assert_eq!(out.stderr, "");
}
