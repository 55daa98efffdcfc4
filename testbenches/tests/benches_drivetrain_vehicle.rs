//! The `drivetrain`, `vehicle` and `vehicle_mixed` benches on logs of the closed-loop
//! `wsu_p2` vehicle (the first 300 s of UDDS, every 0.01 s step logged): the benches reproduce
//! the log of the same model and detect a changed vehicle mass.

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

use plant_core::codes::HscMode;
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
    vehicle_log_with(name, overrides, RunOptions::default())
}

/// As [`vehicle_log`] with `base` options (mode).
fn vehicle_log_with(name: &str, overrides: Vec<(String, Value)>, base: RunOptions) -> Log {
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
        ..base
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
    let r = bench::run_bench(def, log, &BenchOptions::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    println!(
        "{} bench: {:.1} s\n{}",
        name,
        t.elapsed().as_secs_f64(),
        r.table()
    );
    r
}

fn last(log: &Log, name: &str) -> f64 {
    *log.values(name).and_then(|v| v.last()).expect(name)
}

#[test]
fn vehicle_benches_on_the_vehicle_log() {
    let log = reference_log();
    // The cycle must exercise the pack, regeneration, shifts and engine starts.
    assert!(
        last(log, "distance") > 1.5,
        "distance {}",
        last(log, "distance")
    );
    let soc = log.values("battery_soc").expect("soc");
    assert!(
        soc[0] - soc[soc.len() - 1] > 0.5,
        "SOC change {}",
        soc[0] - soc[soc.len() - 1]
    );
    let gear = log.values("gear").expect("gear");
    assert!(gear.iter().fold(0.0f64, |m, &g| m.max(g)) >= 4.0);
    assert!(last(log, "fuel_used") > 1.0, "the engine must start");

    // Pedal replay: the same model on the same inputs reproduces the log exactly.
    let def = bench::bench("vehicle_pedals").expect("vehicle_pedals");
    assert_eq!(def.primary(), "vehicle_speed");
    let rp = run("vehicle_pedals", log);
    for s in &rp.signals {
        assert!(
            s.metrics.max_abs < 1e-6,
            "vehicle_pedals {}: max error {}",
            s.signal,
            s.metrics.max_abs
        );
    }

    // Closed loop on the logged speed: the driver follows the driven speed (not the cycle) and
    // lags it once more; at the launches it presses harder than the log's driver and the HSC
    // starts the engine where the log did not (H5): fuel_used differs most.
    let def = bench::bench("vehicle").expect("vehicle");
    assert_eq!(def.primary(), "battery_soc");
    let r = run("vehicle", log);
    assert_eq!(r.loop_failures, 0);
    let m = |n: &str| signal(&r, n).metrics;
    assert!(
        m("vehicle_speed").rmse < 0.5,
        "speed rmse {}",
        m("vehicle_speed").rmse
    );
    assert!(m("distance").final_error_pct.expect("distance").abs() < 0.5);
    assert!(m("battery_soc").final_error_pct.expect("soc").abs() < 6.0);
    assert!(
        m("battery_soc").rmse < 0.4,
        "soc rmse {}",
        m("battery_soc").rmse
    );
    assert!(
        m("battery_current").rmse < 25.0,
        "current rmse {}",
        m("battery_current").rmse
    );
    assert!(m("gear").mae < 0.05, "gear mae {}", m("gear").mae);
    assert!(
        m("fuel_used").final_error.expect("fuel").abs() < 15.0,
        "fuel final error {} g",
        m("fuel_used").final_error.unwrap_or(f64::NAN)
    );

    let t2 = vehicle::table2(&r);
    println!(
        "table2 vehicle: {}",
        serde_json::to_string_pretty(&t2).expect("json")
    );
    for n in vehicle::TABLE2_SIGNALS {
        assert!(t2["signals"][n]["final_error_pct"].is_number(), "{n}");
    }
    assert!(t2["average_abs_error_pct"].is_number());

    // Mixed: the logged motor torque command into the MCU takes the HSC's motor share out of
    // the electric path (the engine starts remain).
    let mx = bench::bench("vehicle_mixed").expect("vehicle_mixed");
    assert_eq!(mx.primary(), "battery_current");
    let rm = run("vehicle_mixed", log);
    let mm = |n: &str| signal(&rm, n).metrics;
    assert!(
        mm("battery_current").rmse < 10.0,
        "mixed current rmse {}",
        mm("battery_current").rmse
    );
    assert!(mm("battery_soc").final_error_pct.expect("soc").abs() < 2.0);
    assert!(mm("battery_current").rmse < m("battery_current").rmse);
    println!("table2 vehicle_mixed: {}", vehicle::table2(&rm));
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
    topo.input_binding_mut("tc.engine_friction")
        .expect("binding")
        .default = Some(18.4);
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
    assert!(
        vp.bias < 0.0,
        "double braking must slow the vehicle, bias {}",
        vp.bias
    );
}

/// The final SOC error in % of the measured change.
fn soc_pct(r: &BenchRun) -> f64 {
    signal(r, "battery_soc")
        .metrics
        .final_error_pct
        .expect("soc pct")
}

#[test]
fn vehicle_benches_detect_a_heavier_vehicle() {
    let heavy_mass = || vec![("chassis.mass_kg".to_string(), Value::from(2100.0))];
    // Forced EV (the log's hsc_mode 4, forced on the bench's HSC): the SOC carries all the
    // traction energy, no engine start blurs it.
    let ev = |name: &str, overrides| {
        let opts = RunOptions {
            mode: HscMode::Ev,
            ..RunOptions::default()
        };
        vehicle_log_with(name, overrides, opts)
    };
    let ev_ref = ev("udds300_ev.csv", Vec::new());
    let ev_heavy = ev("udds300_ev_heavy.csv", heavy_mass());
    assert_eq!(vehicle::first_mode(&ev_ref), Some(4.0));
    assert_eq!(last(&ev_ref, "fuel_used"), 0.0);
    let base = run("vehicle", &ev_ref);
    let heavy = run("vehicle", &ev_heavy);
    println!("table2 ev: {}", vehicle::table2(&base));
    println!(
        "table2 ev heavy: {}",
        serde_json::to_string_pretty(&vehicle::table2(&heavy)).expect("json")
    );
    assert_eq!(
        signal(&base, "fuel_used").metrics.max_abs,
        0.0,
        "forced ev: no fuel"
    );
    // The bench's 1850 kg vehicle needs less traction energy than the logged 2100 kg one: its
    // SOC ends higher (less depleted), by much more than the driver's residual.
    let (pb, ph) = (soc_pct(&base), soc_pct(&heavy));
    println!("ev SOC final error: same mass {pb:.3} %, logged 2100 kg {ph:.3} % of the change");
    assert!(pb.abs() < 2.0, "ev baseline SOC error {pb} %");
    assert!(
        ph > 5.0 && ph > 4.0 * pb.abs(),
        "heavier log: SOC error {ph} % (baseline {pb} %)"
    );
    // The closed loop follows the speed whatever the mass: no distance error to speak of.
    assert!(
        signal(&heavy, "distance")
            .metrics
            .final_error_pct
            .expect("d")
            .abs()
            < 0.5
    );

    // CD with engine starts: the engine's share moves with the driver's pedal (see
    // vehicle_benches_on_the_vehicle_log), and the SOC/fuel split differs either way; the
    // pedal replay shows the mass in the speed and the distance instead.
    let cd_heavy = vehicle_log("udds300_heavy.csv", heavy_mass());
    let r = run("vehicle", &cd_heavy);
    println!(
        "table2 cd heavy: {}",
        serde_json::to_string_pretty(&vehicle::table2(&r)).expect("json")
    );
    let rp = run("vehicle_pedals", &cd_heavy);
    let v = signal(&rp, "vehicle_speed").metrics;
    let d = signal(&rp, "distance").metrics;
    println!(
        "vehicle_pedals on the 2100 kg log: speed rmse {:.3} km/h bias {:.3}; distance final {:.2} %",
        v.rmse,
        v.bias,
        d.final_error_pct.unwrap_or(f64::NAN)
    );
    assert!(
        v.bias > 0.5,
        "the lighter bench vehicle is faster on the same pedals, bias {}",
        v.bias
    );
    assert!(d.final_error_pct.expect("d") > 2.0);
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
    for name in ["drivetrain", "vehicle", "vehicle_mixed", "vehicle_pedals"] {
        let def = bench::bench(name).expect("bench");
        let e = bench::run_bench(def, &moving, &BenchOptions::default()).expect_err("refused");
        assert!(e.to_string().contains("starts at rest"), "{name}: {e}");
    }
    assert_eq!(vehicle::forced_mode(1.0), None);
    assert_eq!(vehicle::forced_mode(2.0), Some("cs"));
    assert_eq!(vehicle::forced_mode(3.0), Some("engine_only"));
    assert_eq!(vehicle::forced_mode(4.0), Some("ev"));
}

#[test]
fn accumulated_counters_compare_as_increments() {
    // An odometer and a fuel counter that were not reset at the log's start: the same
    // comparison as on the counters from zero.
    let log = reference_log();
    let mut shifted = log.clone();
    shifted.map_columns(|c| match c.name.as_str() {
        "distance" => c.values.iter_mut().for_each(|v| *v += 12_345.0),
        "fuel_used" => c.values.iter_mut().for_each(|v| *v += 5_000.0),
        _ => {}
    });
    let a = run("vehicle_pedals", log);
    let b = run("vehicle_pedals", &shifted);
    for name in ["distance", "fuel_used"] {
        let (x, y) = (signal(&a, name).metrics, signal(&b, name).metrics);
        assert!(
            (x.rmse - y.rmse).abs() < 1e-6 * (1.0 + x.rmse)
                && (x.final_error.unwrap_or(0.0) - y.final_error.unwrap_or(0.0)).abs() < 1e-6,
            "{name}: {x:?} against {y:?}"
        );
    }
}
