//! A log whose ambient cannot be the battery's: a warning that names the row and the cure.

use plant_core::Quantity;
use plant_data::{Column, Log};
use plant_testbenches::bench::ambient_contradiction;

fn log(cell: impl Fn(f64) -> f64, ambient: Option<f64>) -> Log {
    let time: Vec<f64> = (0..400).map(|k| 10.0 * k as f64).collect();
    let mut log = Log::new("chamber.csv", time.clone()).expect("log");
    let mut add = |name: &str, values: Vec<f64>| {
        log.add_column(Column {
            name: name.into(),
            unit: "degC".into(),
            quantity: Some(Quantity::Temperature),
            values,
        })
        .expect("column");
    };
    add("battery_temp", time.iter().map(|&t| cell(t)).collect());
    if let Some(a) = ambient {
        add("ambient_temp", vec![a; time.len()]);
    }
    log
}

/// A cell cooling from 17 degC toward -10 degC while the ambient column reads 0 degC.
#[test]
fn a_cell_cooling_below_its_logged_ambient_is_reported() {
    let cooling = |t: f64| -10.0 + 27.0 * (-t / 600.0).exp();
    let w = ambient_contradiction(&log(cooling, Some(0.0))).expect("a warning");
    assert!(w.contains("chamber.csv"), "{w}");
    assert!(w.contains("row "), "{w}");
    assert!(w.contains("--const ambient_temp="), "{w}");
    // The same cell with an ambient it can have (it cools toward -10 degC): nothing.
    assert_eq!(ambient_contradiction(&log(cooling, Some(-10.0))), None);
    // No ambient column: nothing to doubt.
    assert_eq!(ambient_contradiction(&log(cooling, None)), None);
}

/// A cell below its ambient but warming toward it (a chamber warming faster than the cell,
/// as in a rising-temperature test) is not doubted.
#[test]
fn a_cell_warming_toward_its_ambient_is_not_reported() {
    let warming = |t: f64| 20.0 - 40.0 * (-t / 900.0).exp();
    assert_eq!(ambient_contradiction(&log(warming, Some(20.0))), None);
}
