//! Integration tests of `engine.mean_value` against the reference files (SPEC 3.6).

use std::f64::consts::PI;

use plant_engine::{Engine, EngineParams};
use proptest::prelude::*;

const LEA: &str = include_str!("../../data/reference/wsu_p2/engine_lea.json");
const STOCK: &str = include_str!("../../data/reference/wsu_p2/engine_stock.json");
const T_AMB: f64 = 298.15;
const P_AMB: f64 = 101_325.0;

fn rad(rpm: f64) -> f64 {
    rpm * PI / 30.0
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).expect("reference file is JSON")
}

fn engine(s: &str) -> Engine {
    Engine::from_json(&json(s)).expect("reference file loads")
}

/// Runs the dynamic model at a held speed and throttle until the manifold is steady.
fn run_steady(e: &mut Engine, rpm: f64, throttle: f64, seconds: f64) -> plant_engine::EngineOutputs {
    let dt = 0.01;
    let n = (seconds / dt) as usize;
    for _ in 0..n {
        e.step(dt, throttle, true, rad(rpm), T_AMB, P_AMB);
    }
    e.outputs(true, rad(rpm))
}

#[test]
fn both_reference_files_load() {
    let lea = engine(LEA);
    let stock = engine(STOCK);
    assert!(lea.params().boost.is_none());
    assert!(stock.params().boost.is_some());
}

#[test]
fn wot_torque_matches_reference_table() {
    for (name, file) in [("lea", LEA), ("stock", STOCK)] {
        let mut worst: f64 = 0.0;
        for rpm in [1000.0, 2000.0, 3000.0, 4500.0, 5500.0, 6500.0] {
            let mut e = engine(file);
            let o = run_steady(&mut e, rpm, 100.0, 1.0);
            let reference = e.params().wot_torque.eval(rpm);
            let err = (o.torque - reference) / reference;
            println!("{name} {rpm} rpm: dynamic {:.2} Nm, table {:.2} Nm, error {:+.3} %", o.torque, reference, 100.0 * err);
            worst = worst.max(err.abs());
            // the steady helper agrees with the dynamic run
            let st = e.wot_torque_steady(rad(rpm), T_AMB, P_AMB);
            assert!((st - o.torque).abs() < 1e-3 * reference.abs(), "{st} vs {}", o.torque);
        }
        assert!(worst < 0.015, "{name}: worst WOT error {:.3} %", 100.0 * worst);
    }
}
