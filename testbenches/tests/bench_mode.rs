//! `bench::set_mode`: the supervisory mode forced on a bench's HSC after its `prepare`
//! (`--mode` of validate, diagnose and calibrate), over the log's `hsc_mode`.

use std::path::PathBuf;

use plant_core::codes::HscMode;
use plant_cycles::Cycle;
use plant_data::Log;
use plant_testbenches::bench::{self, BenchError, BenchOptions};
use plant_testbenches::benches::{ess, vehicle};
use plant_testbenches::run::{load_vehicle, run_vehicle, RunOptions};
use plant_vehicle_assembly::Topology;
use serde_json::Value;

/// The HSC's `forced_mode` parameter of `topo`.
fn forced(topo: &mut Topology) -> Option<String> {
    bench::inline_params(topo, "hsc")
        .expect("hsc params")
        .get("forced_mode")
        .and_then(Value::as_str)
        .map(str::to_string)
}

/// A standing log of three rows with `hsc_mode` = `mode`.
fn standing_log(mode: f64) -> Log {
    Log::new("standing.csv", vec![0.0, 1.0, 2.0])
        .expect("log")
        .with_constant("vehicle_speed", 0.0)
        .with_constant("hsc_mode", mode)
}

#[test]
fn set_mode_replaces_the_logged_mode_on_the_hsc() {
    let def = &vehicle::DEF;
    let mut topo = def.topology(None).expect("vehicle topology");
    // The log's hsc_mode 4 (ev) is forced by `prepare`.
    (def.prepare)(&mut topo, &standing_log(4.0)).expect("prepare");
    assert_eq!(forced(&mut topo).as_deref(), Some("ev"));
    bench::set_mode(def, &mut topo, HscMode::Cs).expect("cs");
    assert_eq!(forced(&mut topo).as_deref(), Some("cs"));
    bench::set_mode(def, &mut topo, HscMode::EngineOnly).expect("engine-only");
    assert_eq!(forced(&mut topo).as_deref(), Some("engine_only"));
    // CD is the default strategy: nothing forced.
    bench::set_mode(def, &mut topo, HscMode::Cd).expect("cd");
    assert_eq!(forced(&mut topo), None);
    // The log's CD (1) forces nothing; ev on top of it does.
    let mut topo = def.topology(None).expect("vehicle topology");
    (def.prepare)(&mut topo, &standing_log(1.0)).expect("prepare");
    assert_eq!(forced(&mut topo), None);
    bench::set_mode(def, &mut topo, HscMode::Ev).expect("ev");
    assert_eq!(forced(&mut topo).as_deref(), Some("ev"));
}

#[test]
fn set_mode_refuses_a_bench_without_an_hsc() {
    // The command line's help of --mode names these benches.
    assert_eq!(
        bench::mode_benches(),
        ["vehicle", "vehicle_mixed", "vehicle_pedals"]
    );
    let def = &ess::DEF;
    let mut topo = def.topology(None).expect("ess topology");
    let e = bench::set_mode(def, &mut topo, HscMode::Ev).expect_err("ess has no HSC");
    assert!(matches!(e, BenchError::NoMode { .. }), "{e:?}");
    let msg = e.to_string();
    for part in [
        "--mode ev",
        "the ess bench",
        "soft_ecus.hsc",
        "benches that take a mode: vehicle, vehicle_mixed, vehicle_pedals",
    ] {
        assert!(msg.contains(part), "{part:?} in {msg}");
    }
    // `off` is no strategy to force.
    let mut topo = vehicle::DEF.topology(None).expect("vehicle topology");
    let e = bench::set_mode(&vehicle::DEF, &mut topo, HscMode::Off).expect_err("off");
    assert!(e.to_string().contains("--mode off"), "{e}");
}

/// The first `secs` of UDDS.
fn udds(secs: f64) -> Cycle {
    let c = Cycle::builtin("udds").expect("udds");
    let n = c.time.iter().take_while(|&&t| t <= secs + 1e-9).count();
    Cycle::new(
        "udds_cut",
        c.time[..n].to_vec(),
        c.speed[..n].to_vec(),
        c.grade.as_ref().map(|g| g[..n].to_vec()),
    )
    .expect("udds cut")
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("p2sim_{}_{name}", std::process::id()))
}

#[test]
fn the_vehicle_bench_in_ev_mode_never_starts_the_engine() {
    // A CD log of wsu_p2 on the first 300 s of UDDS: the engine starts on the hill.
    let topo = load_vehicle("wsu_p2").expect("wsu_p2");
    let out = tmp("mode_udds300_cd.csv");
    let opts = RunOptions {
        out: Some(out.clone()),
        decimate: 10,
        ..RunOptions::default()
    };
    run_vehicle(&topo, &udds(300.0), &opts).expect("vehicle run");
    let log = Log::read(&out, None).expect("simulated log");
    let _ = std::fs::remove_file(&out);
    assert_eq!(vehicle::first_mode(&log), Some(1.0), "a CD log");
    let logged_fuel = *log
        .values("fuel_used")
        .and_then(|v| v.last())
        .expect("fuel");
    assert!(logged_fuel > 0.0, "the CD log burns fuel: {logged_fuel}");

    let def = &vehicle::DEF;
    let mut topo = def.topology(None).expect("vehicle topology");
    (def.prepare)(&mut topo, &log).expect("prepare");
    bench::set_mode(def, &mut topo, HscMode::Ev).expect("ev");
    let run = bench::simulate(def, &topo, &log, &BenchOptions::default()).expect("bench run");
    let k = |name: &str| {
        run.trace
            .signals
            .iter()
            .position(|s| s == name)
            .unwrap_or_else(|| panic!("{name} compared"))
    };
    let sim = |name: &str| &run.trace.sim[k(name)];
    let meas = |name: &str| &run.trace.meas[k(name)];
    assert!(
        sim("fuel_used").iter().all(|&f| f == 0.0),
        "ev: no fuel, max {}",
        sim("fuel_used").iter().fold(0.0f64, |a, &b| a.max(b))
    );
    // An engine that is off reports no driving (positive) torque; one that runs does.
    let max = |v: &[f64]| v.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
    assert!(
        max(meas("engine_torque")) > 0.0,
        "the CD log's engine drives"
    );
    assert!(
        max(sim("engine_torque")) <= 0.0,
        "ev: the engine never drives, max {} Nm",
        max(sim("engine_torque"))
    );
}
