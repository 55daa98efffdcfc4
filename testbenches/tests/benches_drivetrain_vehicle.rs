//! The `drivetrain`, `vehicle` and `vehicle_mixed` benches on logs of the closed-loop
//! `wsu_p2` vehicle (the first 300 s of UDDS, every 0.01 s step logged): the benches reproduce
//! the log of the same model and detect a changed vehicle mass.

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

use plant_cycles::Cycle;
use plant_data::Log;
use plant_testbenches::bench::{self, BenchOptions, BenchRun, SignalReport};
use plant_testbenches::benches::{drivetrain, vehicle};
use plant_testbenches::run::{load_vehicle, run_vehicle, RunOptions};
use plant_vehicle_assembly::RecordSpec;
use serde_json::Value;

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("p2sim_{}_{name}", std::process::id()))
}

fn signal<'a>(run: &'a BenchRun, name: &str) -> &'a SignalReport {
    run.signals
        .iter()
        .find(|s| s.signal == name)
        .unwrap_or_else(|| panic!("{name} not compared"))
}

/// The first 300 s of UDDS.
fn udds300() -> Cycle {
    let c = Cycle::builtin("udds").expect("udds");
    let n = c.time.iter().take_while(|&&t| t <= 300.0 + 1e-9).count();
    Cycle::new(
        "udds300",
        c.time[..n].to_vec(),
        c.speed[..n].to_vec(),
        c.grade.as_ref().map(|g| g[..n].to_vec()),
    )
    .expect("udds300")
}

/// A log of `wsu_p2` on `udds300` at every step, with the friction brake torque recorded
/// (`friction_brake_torque [Nm]`, read back as a pass-through column).
fn vehicle_log(name: &str, overrides: Vec<(String, Value)>) -> Log {
    let mut topo = load_vehicle("wsu_p2").expect("wsu_p2");
    topo.record.push(RecordSpec {
        signal: "friction_brake_torque [Nm]".into(),
        from: "hsc.brake_torque".into(),
    });
    let out = tmp(name);
    let opts = RunOptions {
        out: Some(out.clone()),
        decimate: 1,
        overrides,
        ..RunOptions::default()
    };
    let t = Instant::now();
    run_vehicle(&topo, &udds300(), &opts).expect("vehicle run");
    let log = Log::read(&out, None).expect("simulated log");
    let _ = std::fs::remove_file(&out);
    println!(
        "{name}: {} rows in {:.1} s",
        log.len(),
        t.elapsed().as_secs_f64()
    );
    log
}

/// The reference log, generated once for all tests.
fn reference_log() -> &'static Log {
    static LOG: OnceLock<Log> = OnceLock::new();
    LOG.get_or_init(|| vehicle_log("udds300_ref.csv", Vec::new()))
}

fn run(name: &str, log: &Log) -> BenchRun {
    let def = bench::bench(name).unwrap_or_else(|e| panic!("{e}"));
    let t = Instant::now();
    let r = bench::run_bench(def, log, &BenchOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    println!("{} bench: {:.1} s\n{}", name, t.elapsed().as_secs_f64(), r.table());
    r
}

fn last(log: &Log, name: &str) -> f64 {
    *log.values(name).and_then(|v| v.last()).expect(name)
}

#[test]
fn vehicle_bench_reproduces_the_vehicle_log() {
    let log = reference_log();
    // The cycle must exercise the pack, regeneration and shifts.
    assert!(last(log, "distance") > 1.5, "distance {}", last(log, "distance"));
    let soc = log.values("battery_soc").expect("soc");
    assert!(soc[0] - soc[soc.len() - 1] > 0.5, "SOC change {}", soc[0] - soc[soc.len() - 1]);
    let gear = log.values("gear").expect("gear");
    assert!(gear.iter().fold(0.0f64, |m, &g| m.max(g)) >= 4.0);

    let def = bench::bench("vehicle").expect("vehicle");
    assert_eq!(def.primary(), "battery_soc");
    let r = run("vehicle", log);
    assert_eq!(r.loop_failures, 0);
    let m = |n: &str| signal(&r, n).metrics;
    // The driver follows the logged (driven) speed instead of the cycle: it lags it once more
    // by its tracking error, which is all that differs.
    assert!(m("vehicle_speed").rmse < 0.3, "speed rmse {}", m("vehicle_speed").rmse);
    assert!(m("distance").final_error_pct.expect("distance").abs() < 1.0);
    assert!(m("battery_soc").final_error_pct.expect("soc").abs() < 3.0);
    assert!(m("battery_soc").rmse < 0.05, "soc rmse {}", m("battery_soc").rmse);
    assert!(m("fuel_used").max_abs < 1.0, "fuel max err {} g", m("fuel_used").max_abs);
    assert!(m("battery_current").rmse < 10.0, "current rmse {}", m("battery_current").rmse);
    assert!(m("gear").mae < 0.05, "gear mae {}", m("gear").mae);

    let t2 = vehicle::table2(&r);
    println!("table2: {}", serde_json::to_string_pretty(&t2).expect("json"));
    assert!(t2["signals"]["battery_soc"]["final_error_pct"].is_number());
    assert!(t2["average_abs_error_pct"].as_f64().expect("average") < 3.0);

    // Mixed: the logged motor torque command into the MCU removes the HSC's share of the
    // difference in the electric path.
    let mx = bench::bench("vehicle_mixed").expect("vehicle_mixed");
    assert_eq!(mx.primary(), "battery_current");
    let rm = run("vehicle_mixed", log);
    let mm = |n: &str| signal(&rm, n).metrics;
    assert!(mm("battery_current").rmse < 10.0, "mixed current rmse {}", mm("battery_current").rmse);
    assert!(mm("battery_soc").final_error_pct.expect("soc").abs() < 3.0);
    println!("table2 mixed: {}", vehicle::table2(&rm));
}

#[test]
fn drivetrain_bench_reproduces_the_vehicle_speed() {
    let log = reference_log();
    assert!(log.has(drivetrain::FRICTION_BRAKE_TORQUE));
    let def = bench::bench("drivetrain").expect("drivetrain");
    assert_eq!(def.primary(), "vehicle_speed");

    // With the logged friction brake torque: the same plant on the same torques.
    let r = run("drivetrain", log);
    let v = signal(&r, "vehicle_speed").metrics;
    let g = signal(&r, "gear").metrics;
    let d = signal(&r, "distance").metrics;
    println!(
        "drivetrain (logged friction brake): speed rmse {:.4} km/h max {:.4}; gear mae {:.4}; distance final {:.5} km ({:.3} %)",
        v.rmse,
        v.max_abs,
        g.mae,
        d.final_error.unwrap_or(f64::NAN),
        d.final_error_pct.unwrap_or(f64::NAN)
    );
    assert!(v.rmse < 0.5, "speed rmse {} km/h", v.rmse);
    assert!(g.mae < 0.05, "gear mae {}", g.mae);
    assert!(d.final_error_pct.expect("distance").abs() < 1.0);

    // Static friction T_f(0) fed as well (the documented alternative for logs whose engine
    // torque reads 0 at rest): it counts the friction twice with this log's -T_f(0).
    let mut topo = def.topology(None).expect("topology");
    (def.prepare)(&mut topo, log).expect("prepare");
    topo.input_binding_mut("tc.engine_friction").expect("binding").default = Some(18.4);
    let rf = bench::simulate(def, &topo, log, &BenchOptions::default()).expect("simulate");
    println!(
        "drivetrain with engine_static_friction 18.4 Nm: speed rmse {:.4} km/h max {:.4}",
        signal(&rf, "vehicle_speed").metrics.rmse,
        signal(&rf, "vehicle_speed").metrics.max_abs
    );

    // Without it, the whole brake demand goes to the friction brakes and the logged
    // regenerative motor torque brakes a second time: the speed falls below the log.
    let mut plain = log.clone();
    plain.remove(drivetrain::FRICTION_BRAKE_TORQUE);
    let rp = run("drivetrain", &plain);
    let vp = signal(&rp, "vehicle_speed").metrics;
    println!(
        "drivetrain (brake pedal only): speed rmse {:.4} km/h max {:.4} bias {:.4}",
        vp.rmse, vp.max_abs, vp.bias
    );
    assert!(vp.bias < 0.0, "double braking must slow the vehicle, bias {}", vp.bias);
}

#[test]
fn vehicle_bench_detects_a_heavier_vehicle() {
    let heavy = vehicle_log(
        "udds300_heavy.csv",
        vec![("chassis.mass_kg".into(), Value::from(2100.0))],
    );
    let r = run("vehicle", &heavy);
    let soc = signal(&r, "battery_soc").metrics;
    let t2 = vehicle::table2(&r);
    println!("table2 heavy: {}", serde_json::to_string_pretty(&t2).expect("json"));
    // The bench's 1850 kg vehicle needs less traction energy than the logged 2100 kg one: its
    // SOC ends higher (less depleted).
    let pct = soc.final_error_pct.expect("soc pct");
    assert!(pct > 5.0, "SOC final error {pct} % of the change");
    assert!(soc.final_error.expect("soc") > 0.0);
    let avg = t2["average_abs_error_pct"].as_f64().expect("average");
    assert!(avg > 3.0, "average error {avg} %");
}

#[test]
fn benches_refuse_a_log_that_does_not_start_at_rest() {
    let log = reference_log();
    let k = log
        .values("vehicle_speed")
        .expect("speed")
        .iter()
        .position(|&v| v > 20.0)
        .expect("moving");
    let mut moving = log.slice(k, k + 200);
    moving.rebase_time();
    for name in ["drivetrain", "vehicle", "vehicle_mixed"] {
        let def = bench::bench(name).expect("bench");
        let e = bench::run_bench(def, &moving, &BenchOptions::default()).err().expect("refused");
        assert!(e.to_string().contains("starts at rest"), "{name}: {e}");
    }
    assert_eq!(vehicle::forced_mode(1.0), None);
    assert_eq!(vehicle::forced_mode(2.0), Some("cs"));
    assert_eq!(vehicle::forced_mode(3.0), Some("engine_only"));
    assert_eq!(vehicle::forced_mode(4.0), Some("ev"));
}

#[test]
#[ignore]
fn dump_traces() {
    let log = reference_log();
    for name in ["vehicle", "vehicle_mixed"] {
        let r = run(name, log);
        let mut s = String::from("t");
        for n in &r.trace.signals {
            s.push_str(&format!(",{n}_sim,{n}_meas"));
        }
        s.push('\n');
        for k in 0..r.trace.time.len() {
            s.push_str(&format!("{}", r.trace.time[k]));
            for j in 0..r.trace.signals.len() {
                s.push_str(&format!(",{},{}", r.trace.sim[j][k], r.trace.meas[j][k]));
            }
            s.push('\n');
        }
        std::fs::write(format!("/tmp/dv/{name}.csv"), s).expect("write");
        println!("{}", serde_json::to_string_pretty(&vehicle::table2(&r)).expect("json"));
    }
}

#[test]
#[ignore]
fn experiment_driver() {
    let log = reference_log();
    let def = bench::bench("vehicle").expect("vehicle");
    for (stop, kp, ki) in [(0.5, 40.0, 8.0), (0.05, 40.0, 8.0), (0.01, 40.0, 8.0), (0.05, 80.0, 8.0), (0.05, 80.0, 30.0), (0.05, 150.0, 30.0)] {
        let opts = BenchOptions {
            overrides: vec![
                ("driver.stop_speed_kmh".into(), Value::from(stop)),
                ("driver.kp_pct_per_m_per_s".into(), Value::from(kp)),
                ("driver.ki_pct_per_m".into(), Value::from(ki)),
            ],
            ..BenchOptions::default()
        };
        let r = bench::run_bench(def, log, &opts).expect("run");
        let m = |n: &str| signal(&r, n).metrics;
        println!(
            "stop {stop} kp {kp} ki {ki}: speed rmse {:.3} max {:.3}; soc fe% {:.2}; fuel fe {:.2} g; current rmse {:.2}; gear mae {:.4}",
            m("vehicle_speed").rmse,
            m("vehicle_speed").max_abs,
            m("battery_soc").final_error_pct.unwrap_or(f64::NAN),
            m("fuel_used").final_error.unwrap_or(f64::NAN),
            m("battery_current").rmse,
            m("gear").mae
        );
    }
}

#[test]
#[ignore]
fn experiment_replay() {
    use plant_vehicle_assembly::{InputBinding, Interp};
    let log = reference_log();
    let def = bench::bench("vehicle").expect("vehicle");
    let mut topo = def.topology(None).expect("topology");
    (def.prepare)(&mut topo, log).expect("prepare");
    topo.connections.retain(|c| !c.from.starts_with("driver."));
    for (to, sig, d) in [
        ("hsc.accel_pedal", "accel_pedal", 0.0),
        ("hsc.brake_pedal", "brake_pedal", 0.0),
        ("ecm.accel_pedal", "accel_pedal", 0.0),
        ("tcm.accel_pedal", "accel_pedal", 0.01),
        ("tcm.brake_pedal", "brake_pedal", 0.01),
    ] {
        topo.inputs.push(InputBinding { to: to.into(), signal: sig.into(), interp: Interp::Linear, default: None, delay_s: d });
    }
    let r = bench::simulate(def, &topo, log, &BenchOptions::default()).expect("sim");
    println!("{}", r.table());
}
