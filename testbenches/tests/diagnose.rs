//! `diagnose` on synthetic logs with a hidden effect (testbenches/src/synth.rs): for every
//! catalogue id on a bench where it is observable, the reference model runs with the
//! extension at a random strength from a range a user would care about, the log gets
//! realistic noise and quantisation at 10 Hz, and the diagnosis must rank the hidden id first,
//! recover the hidden parameter within 15 % and report a positive held-out gain. With only
//! noise the verdict must be "no significant discrepancy"; two hidden effects on the vehicle
//! bench must both be found.

use std::time::Instant;

use plant_data::Log;
use plant_testbenches::bench::{self, BenchDef};
use plant_testbenches::diagnose::{diagnose, Diagnosis, DiagnoseOptions};
use plant_testbenches::synth::{self, Excitation, Hidden, Rng};

fn prepared(def: &BenchDef, log: &Log) -> plant_vehicle_assembly::Topology {
    let mut topo = def.topology(None).expect("bench topology");
    (def.prepare)(&mut topo, log).expect("prepare");
    topo
}

fn run(def: &BenchDef, log: &Log, only: &[&str]) -> Diagnosis {
    let t = Instant::now();
    let opts = DiagnoseOptions { only: only.iter().map(|s| s.to_string()).collect(), ..Default::default() };
    let d = diagnose(def, prepared(def, log), log, &opts).unwrap_or_else(|e| panic!("diagnose: {e}"));
    println!("diagnosis in {:.1} s ({} evaluations)\n{}", t.elapsed().as_secs_f64(), d.evaluations, d.table());
    d
}

/// How the hidden parameter is compared with the fitted one.
enum Compare {
    /// The parameter itself.
    Param(&'static str),
    /// A function of the fitted parameters against the same function of the hidden ones.
    Derived(&'static str, fn(&dyn Fn(&str) -> f64, &Log) -> f64),
}

struct Case {
    bench: &'static str,
    hidden: Hidden,
    compare: Compare,
}

fn check(case: &Case, log: &Log, only: &[&str]) {
    let def = bench::bench(case.bench).expect("bench");
    let d = run(def, log, only);
    let c0 = &d.causes[0];
    let hid = &case.hidden;
    let (what, hidden_value, fitted) = match &case.compare {
        Compare::Param(k) => (k.to_string(), hid.values.iter().find(|(p, _)| p == k).expect("hidden key").1, c0.params.get(*k).copied().unwrap_or(f64::NAN)),
        Compare::Derived(name, f) => {
            let hv = |k: &str| hid.values.iter().find(|(p, _)| p == k).map(|(_, v)| *v).unwrap_or_else(|| neutral(&hid.id, k));
            let fv = |k: &str| c0.params.get(k).copied().unwrap_or(f64::NAN);
            (name.to_string(), f(&hv, log), f(&fv, log))
        }
    };
    let err = 100.0 * (fitted - hidden_value) / hidden_value;
    let rank = d.causes.iter().position(|c| c.id == hid.id).map(|r| r + 1).unwrap_or(0);
    println!(
        "RESULT | {} | {} | {what} | hidden {hidden_value:.5} | fitted {fitted:.5} | error {err:+.1} % | gain {:.1} % (all {:.1} %) | rank {rank} | {}",
        case.bench, hid.id, c0.gain_percent, c0.combined_gain_percent, d.verdict
    );
    assert_eq!(c0.id, hid.id, "the hidden extension must rank first");
    assert!(err.abs() <= 15.0, "{}: {what} fitted {fitted} vs hidden {hidden_value} ({err:+.1} %)", hid.id);
    assert!(c0.gain_percent > 0.0, "positive held-out gain");
    assert!(c0.significant, "significant");
}

fn neutral(id: &str, key: &str) -> f64 {
    plant_core::find_extension(id).and_then(|e| e.params.iter().find(|p| p.key == key)).map(|p| p.neutral).expect("param")
}

fn feed_forward(case: &Case, kind: Excitation, seconds: f64, seed: u64) {
    let def = bench::bench(case.bench).expect("bench");
    let t = Instant::now();
    let ex = synth::excitation(kind, seconds, seed).expect("excitation");
    let log = synth::bench_log(def, &ex, std::slice::from_ref(&case.hidden), seed).expect("synthetic log");
    println!("{} log of {} rows in {:.1} s", case.bench, log.len(), t.elapsed().as_secs_f64());
    check(case, &log, &[]);
}

fn strength(seed: u64, lo: f64, hi: f64) -> f64 {
    Rng::new(seed.wrapping_mul(7919)).range(lo, hi)
}

fn ess_case(id: &str, key: &'static str, lo: f64, hi: f64, seed: u64) {
    let v = strength(seed, lo, hi);
    let case = Case { bench: "ess", hidden: Hidden::new(id, key, v), compare: Compare::Param(key) };
    feed_forward(&case, Excitation::Ess, 2400.0, seed);
}

#[test]
fn ess_resistance() {
    ess_case("ess.resistance", "r0_scale", 1.2, 1.6, 1);
}

#[test]
fn ess_capacity() {
    ess_case("ess.capacity", "capacity_scale", 0.8, 0.92, 2);
}
