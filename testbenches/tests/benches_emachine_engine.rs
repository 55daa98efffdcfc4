//! The `emachine` and `engine` benches on logs simulated by the reference models: the bench
//! reproduces what the same equations produced in the log.

use std::path::PathBuf;

use plant_core::Quantity;
use plant_cycles::Cycle;
use plant_data::{Column, Log};
use plant_testbenches::bench::{self, BenchOptions, BenchRun};
use plant_testbenches::run::{load_vehicle, run_vehicle, RunOptions};

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("p2sim_{}_{name}", std::process::id()))
}

fn signal<'a>(run: &'a BenchRun, name: &str) -> &'a plant_testbenches::bench::SignalReport {
    run.signals
        .iter()
        .find(|s| s.signal == name)
        .unwrap_or_else(|| panic!("{name} not compared"))
}

/// A short urban cycle: two launches to 50 and 70 km/h with cruise, coast and stop.
fn short_cycle() -> Cycle {
    let pts: &[(f64, f64)] = &[
        (0.0, 0.0),
        (3.0, 0.0),
        (13.0, 50.0),
        (25.0, 50.0),
        (35.0, 20.0),
        (40.0, 0.0),
        (43.0, 0.0),
        (58.0, 70.0),
        (70.0, 70.0),
        (85.0, 0.0),
        (90.0, 0.0),
    ];
    let time = pts.iter().map(|p| p.0).collect();
    let speed = pts.iter().map(|p| p.1 / 3.6).collect();
    Cycle::new("short", time, speed, None).expect("cycle")
}

#[test]
fn emachine_bench_reproduces_the_vehicle_log() {
    let topo = load_vehicle("wsu_p2").expect("wsu_p2");
    let out = tmp("wsu_p2_short.csv");
    let opts = RunOptions {
        out: Some(out.clone()),
        decimate: 1,
        ..RunOptions::default()
    };
    run_vehicle(&topo, &short_cycle(), &opts).expect("vehicle run");
    let log = Log::read(&out, None).expect("simulated log");
    let _ = std::fs::remove_file(&out);
    let cur = log.values("mcu_dc_current").expect("mcu_dc_current");
    let peak = cur.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        peak > 50.0,
        "the cycle must load the machine, peak {peak} A"
    );

    let def = bench::bench("emachine").expect("emachine bench");
    assert_eq!(def.primary(), "mcu_dc_current");
    let run = bench::run_bench(def, &log, &BenchOptions::default()).expect("bench");
    let i = signal(&run, "mcu_dc_current");
    let t = signal(&run, "motor_torque");
    println!(
        "emachine bench on wsu_p2 short cycle: peak {peak:.1} A; mcu_dc_current rmse {:.4} A max {:.4} A bias {:.5} A; motor_torque rmse {:.4} Nm max {:.4} Nm",
        i.metrics.rmse, i.metrics.max_abs, i.metrics.bias, t.metrics.rmse, t.metrics.max_abs
    );
    // Same equations; the only differences are the one-step-later voltage in the limits and the
    // precharge steps (see the bench's documentation).
    assert!(
        i.metrics.max_abs < 1e-3,
        "mcu_dc_current rmse {}",
        i.metrics.rmse
    );
    assert!(
        t.metrics.max_abs < 1e-3,
        "motor_torque rmse {}",
        t.metrics.rmse
    );
}

/// An engine-speed and pedal profile at the bench step (0.01 s).
fn engine_input_log() -> Log {
    let n = 6000;
    let time: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let speed: Vec<f64> = time
        .iter()
        .map(|&t| {
            if t < 10.0 {
                800.0
            } else if t < 30.0 {
                800.0 + 150.0 * (t - 10.0)
            } else if t < 45.0 {
                3800.0
            } else {
                3800.0 - 180.0 * (t - 45.0)
            }
        })
        .collect();
    let pedal: Vec<f64> = time
        .iter()
        .map(|&t| {
            if t < 10.0 {
                0.0
            } else if t < 30.0 {
                40.0
            } else if t < 38.0 {
                80.0
            } else if t < 45.0 {
                15.0
            } else {
                0.0
            }
        })
        .collect();
    let mut log = Log::new("engine_synthetic", time).expect("log");
    for (name, unit, q, v) in [
        ("engine_speed", "rpm", Quantity::AngularVelocity, speed),
        ("accel_pedal", "%", Quantity::Percent, pedal),
    ] {
        log.add_column(Column {
            name: name.into(),
            unit: unit.into(),
            quantity: Some(q),
            values: v,
        })
        .expect("column");
    }
    log
}

#[test]
fn engine_bench_reproduces_the_engine_model() {
    let def = bench::bench("engine").expect("engine bench");
    assert_eq!(def.primary(), "fuel_rate");
    let input = engine_input_log();
    // The reference: the bench topology itself on the pedal, recorded every step.
    let out = tmp("engine_ref.csv");
    let mut reference = input.clone();
    // A fuel_rate column is needed for the bench to compare something on the input log.
    reference
        .add_column(Column {
            name: "fuel_rate".into(),
            unit: "g/s".into(),
            quantity: Some(Quantity::MassFlow),
            values: vec![0.0; input.len()],
        })
        .expect("column");
    bench::run_bench(
        def,
        &reference,
        &BenchOptions {
            out: Some(out.clone()),
            decimate: 1,
            ..BenchOptions::default()
        },
    )
    .expect("reference run");
    let mut log = Log::read(&out, None).expect("engine log");
    let _ = std::fs::remove_file(&out);
    assert_eq!(log.len(), input.len());
    for c in input.columns() {
        log.add_column(c.clone()).expect("column");
    }
    let fuel = log.values("fuel_rate").expect("fuel_rate");
    assert!(
        fuel.iter().any(|&f| f > 1.0),
        "the profile must load the engine"
    );
    assert!(fuel.contains(&0.0), "the profile must cut fuel (DFCO)");

    // 1. Pedal path (no throttle column): the same equations, the same numbers.
    let mut pedal_log = log.clone();
    pedal_log.remove("throttle");
    let run = bench::run_bench(def, &pedal_log, &BenchOptions::default()).expect("bench (pedal)");
    for s in &run.signals {
        println!(
            "engine bench, pedal path: {} rmse {:.3e} max {:.3e} {}",
            s.signal, s.metrics.rmse, s.metrics.max_abs, s.unit
        );
        assert!(
            s.metrics.max_abs < 1e-6,
            "{}: max error {}",
            s.signal,
            s.metrics.max_abs
        );
    }
    assert_eq!(run.signals.len(), 5);

    // 2. Throttle path: the logged throttle (linear between the 0.01 s rows = the steps) feeds
    //    the engine directly.
    let run = bench::run_bench(def, &log, &BenchOptions::default()).expect("bench (throttle)");
    for s in &run.signals {
        println!(
            "engine bench, throttle path: {} rmse {:.3e} max {:.3e} {}",
            s.signal, s.metrics.rmse, s.metrics.max_abs, s.unit
        );
        assert!(
            s.metrics.max_abs < 1e-6,
            "{}: max error {}",
            s.signal,
            s.metrics.max_abs
        );
    }

    // 3. Throttle without a pedal: fuelled throughout (no DFCO), so the fuel differs only in
    //    the cut phases.
    let mut no_pedal = log.clone();
    no_pedal.remove("accel_pedal");
    let run = bench::run_bench(def, &no_pedal, &BenchOptions::default())
        .expect("bench (throttle, no pedal)");
    let f = signal(&run, "fuel_rate");
    println!(
        "engine bench, throttle without pedal: fuel_rate rmse {:.4} g/s",
        f.metrics.rmse
    );
    assert!(f.metrics.rmse.is_finite());

    // Neither throttle nor pedal: a clear error.
    let mut none = log.clone();
    none.remove("throttle");
    none.remove("accel_pedal");
    assert!(bench::run_bench(def, &none, &BenchOptions::default()).is_err());
}
