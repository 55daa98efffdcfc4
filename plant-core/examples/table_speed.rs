//! Measures the cost of one table lookup (release build):
//! `cargo run --release -p plant-core --example table_speed`.

use plant_core::{Table1D, Table2D};
use std::time::Instant;

fn main() {
    let x: Vec<f64> = (0..17).map(|i| 600.0 + 400.0 * i as f64).collect();
    let y: Vec<f64> = (0..20).map(|j| -80.0 + 17.9 * j as f64).collect();
    let z: Vec<Vec<f64>> = x
        .iter()
        .map(|a| y.iter().map(|b| a * 0.001 + b * 0.01).collect())
        .collect();
    let t2 = Table2D::new(x.clone(), y, z).expect("table");
    let xn: Vec<f64> = vec![
        0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 95.0, 100.0,
    ];
    let t1 = Table1D::new(xn.clone(), xn.iter().map(|v| v * 2.0).collect()).expect("table");
    let n = 20_000_000u64;
    let start = Instant::now();
    let mut acc = 0.0;
    for k in 0..n {
        let a = 600.0 + (k % 6400) as f64;
        let b = -80.0 + (k % 340) as f64;
        acc += t2.eval(a, b);
    }
    let d2 = start.elapsed().as_secs_f64() / n as f64 * 1e9;
    let start = Instant::now();
    for k in 0..n {
        acc += t1.eval((k % 100) as f64 + 0.5);
    }
    let d1 = start.elapsed().as_secs_f64() / n as f64 * 1e9;
    println!("2-D uniform x / non-uniform y: {d2:.2} ns per lookup; 1-D non-uniform: {d1:.2} ns (checksum {acc:.1})");
}
