//! `diagnose` on synthetic logs with a hidden effect (testbenches/synth/src/lib.rs): for every
//! catalogue id on a bench where it is observable, the reference model runs with the
//! extension at a random strength from a range a user would care about, the log gets
//! realistic noise and quantisation at 10 Hz, and the diagnosis must rank the hidden id first,
//! recover the hidden parameter within 15 % and report a positive held-out gain. With only
//! noise the verdict must be "no significant discrepancy"; two hidden effects on the vehicle
//! bench must both be found.

use std::time::Instant;

use plant_data::Log;
use plant_diagnosis::{diagnose, DiagnoseOptions, Diagnosis};
use plant_synth as synth;
use plant_synth::{Excitation, Hidden, Rng};
use plant_testbenches::bench::{self, BenchDef};

fn prepared(def: &BenchDef, log: &Log) -> plant_vehicle_assembly::Topology {
    let mut topo = def.topology(None).expect("bench topology");
    (def.prepare)(&mut topo, log).expect("prepare");
    topo
}

/// A problem over `logs` (their own prepared topologies, 60 % training rows) with the second
/// log, if any, held out whole.
fn problem_second_held_out<'a>(def: &'a BenchDef, logs: &'a [Log]) -> plant_diagnosis::Problem<'a> {
    let inputs: Vec<plant_diagnosis::LogInput> = logs
        .iter()
        .enumerate()
        .map(|(k, l)| plant_diagnosis::LogInput {
            log: l,
            topo: prepared(def, l),
            held_out: k == 1,
        })
        .collect();
    plant_diagnosis::Problem::new(def, inputs, 0.6, plant_vehicle_assembly::MAX_STEPS)
        .expect("problem")
}

fn run(def: &BenchDef, log: &Log, only: &[&str]) -> Diagnosis {
    let t = Instant::now();
    let opts = DiagnoseOptions {
        only: only.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    let d =
        diagnose(def, prepared(def, log), log, &opts).unwrap_or_else(|e| panic!("diagnose: {e}"));
    println!(
        "diagnosis in {:.1} s ({} evaluations)\n{}",
        t.elapsed().as_secs_f64(),
        d.evaluations,
        d.table()
    );
    d
}

/// A quantity computed from an extension's parameters (by key) on a log.
type Derive = fn(&dyn Fn(&str) -> f64, &Log) -> f64;

/// How the hidden parameter is compared with the fitted one.
enum Compare {
    /// The parameter itself.
    Param(&'static str),
    /// A function of the fitted parameters against the same function of the hidden ones.
    Derived(&'static str, Derive),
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
        Compare::Param(k) => (
            k.to_string(),
            hid.values
                .iter()
                .find(|(p, _)| p == k)
                .expect("hidden key")
                .1,
            c0.params.get(*k).copied().unwrap_or(f64::NAN),
        ),
        Compare::Derived(name, f) => {
            let hv = |k: &str| {
                hid.values
                    .iter()
                    .find(|(p, _)| p == k)
                    .map(|(_, v)| *v)
                    .unwrap_or_else(|| neutral(&hid.id, k))
            };
            let fv = |k: &str| c0.params.get(k).copied().unwrap_or(f64::NAN);
            (name.to_string(), f(&hv, log), f(&fv, log))
        }
    };
    let err = 100.0 * (fitted - hidden_value) / hidden_value;
    let rank = d
        .causes
        .iter()
        .position(|c| c.id == hid.id)
        .map(|r| r + 1)
        .unwrap_or(0);
    let interval = match (&case.compare, c0.interval.get(what.as_str())) {
        (Compare::Param(_), Some([a, b])) => format!(
            "interval {a:.5}..{b:.5} ({:?}) {}",
            c0.interval_method.get(what.as_str()),
            if (*a..=*b).contains(&hidden_value) {
                "holds it"
            } else {
                "MISSES it"
            }
        ),
        _ => "no interval".to_string(),
    };
    println!(
        "RESULT | {} | {} | {what} | hidden {hidden_value:.5} | fitted {fitted:.5} | error {err:+.1} % | {interval} | gain {:.1} % (all {:.1} %) | rank {rank} | {}",
        case.bench, hid.id, c0.gain_percent, c0.combined_gain_percent, d.verdict
    );
    assert_eq!(c0.id, hid.id, "the hidden extension must rank first");
    assert!(
        err.abs() <= 15.0,
        "{}: {what} fitted {fitted} vs hidden {hidden_value} ({err:+.1} %)",
        hid.id
    );
    assert!(c0.gain_percent > 0.0, "positive held-out gain");
    assert!(c0.significant, "significant");
}

fn neutral(id: &str, key: &str) -> f64 {
    plant_core::find_extension(id)
        .and_then(|e| e.params.iter().find(|p| p.key == key))
        .map(|p| p.neutral)
        .expect("param")
}

fn feed_forward(case: &Case, kind: Excitation, seconds: f64, seed: u64) {
    let def = bench::bench(case.bench).expect("bench");
    let t = Instant::now();
    let ex = synth::excitation(kind, seconds, seed).expect("excitation");
    let log = synth::bench_log(def, &ex, std::slice::from_ref(&case.hidden), seed)
        .expect("synthetic log");
    println!(
        "{} log of {} rows in {:.1} s",
        case.bench,
        log.len(),
        t.elapsed().as_secs_f64()
    );
    check(case, &log, &[]);
}

fn strength(seed: u64, lo: f64, hi: f64) -> f64 {
    Rng::new(seed.wrapping_mul(7919)).range(lo, hi)
}

fn ess_case(id: &str, key: &'static str, lo: f64, hi: f64, seed: u64) {
    let v = strength(seed, lo, hi);
    let case = Case {
        bench: "ess",
        hidden: Hidden::new(id, key, v),
        compare: Compare::Param(key),
    };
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

#[test]
fn ess_polarization() {
    ess_case("ess.polarization", "r1_scale", 1.5, 3.0, 3);
}

#[test]
fn ess_rate_polarization() {
    ess_case(
        "ess.rate_polarization",
        "rate_polarization_per_C",
        0.5,
        1.5,
        7,
    );
}

/// A constant OCV offset per cell (both ends of the linear offset equal, 20-60 mV, either
/// sign); compared as the fitted offset at the log's mean SOC (the two ends trade off over the
/// SOC span of one log; their value inside it is what the data determine).
#[test]
fn ess_ocv_offset() {
    let seed = 4;
    let mut rng = Rng::new(seed * 31);
    let v = rng.range(0.02, 0.06) * if rng.chance(0.5) { 1.0 } else { -1.0 };
    let hidden = Hidden {
        id: "ess.ocv_offset".into(),
        at: None,
        values: vec![
            ("ocv_offset_low_V".into(), v),
            ("ocv_offset_high_V".into(), v),
        ],
    };
    let at_mean_soc: Derive = |p, log| {
        let soc = log.values("battery_soc").expect("soc");
        let m = soc.iter().sum::<f64>() / soc.len() as f64;
        p("ocv_offset_low_V") + (p("ocv_offset_high_V") - p("ocv_offset_low_V")) * m / 100.0
    };
    let case = Case {
        bench: "ess",
        hidden,
        compare: Compare::Derived("offset at the mean SOC, V", at_mean_soc),
    };
    feed_forward(&case, Excitation::Ess, 2400.0, seed);
}

#[test]
fn ess_thermal() {
    ess_case("ess.thermal", "heat_capacity_scale", 0.5, 0.8, 5);
}

/// A transport delay is observable only on a log sampled faster than the delay: at 10 Hz
/// every delay in (0, 0.1] s shifts the held input by the same one row. These cases log the
/// 10 Hz excitation at 100 Hz (10 ms CAN messages); the fit resolves the delay to the
/// simulation step (10 ms, the centre of the plateau it cannot split).
fn delay_case(bench: &'static str, kind: Excitation, signal: &str, seconds: f64, seed: u64) {
    let v = strength(seed, 0.03, 0.15);
    let case = Case {
        bench,
        hidden: Hidden::new("signal.delay", "delay_s", v).at(signal),
        compare: Compare::Param("delay_s"),
    };
    let def = bench::bench(bench).expect("bench");
    let ex = synth::excitation(kind, seconds, seed).expect("excitation");
    let ex = synth::resample_hold(&ex, 100.0).expect("resample");
    let log = synth::bench_log(def, &ex, std::slice::from_ref(&case.hidden), seed)
        .expect("synthetic log");
    check(&case, &log, &[]);
}

#[test]
fn ess_current_delay() {
    delay_case("ess", Excitation::Ess, "battery_current", 600.0, 6);
}

fn emachine_case(hidden: Hidden, key: &'static str, seed: u64) {
    let case = Case {
        bench: "emachine",
        hidden,
        compare: Compare::Param(key),
    };
    feed_forward(&case, Excitation::Emachine, 600.0, seed);
}

#[test]
fn emachine_torque_slew() {
    let seed = 7;
    emachine_case(
        Hidden::new(
            "emachine.torque_slew",
            "torque_slew_Nm_per_s",
            strength(seed, 800.0, 3000.0),
        ),
        "torque_slew_Nm_per_s",
        seed,
    );
}

#[test]
fn emachine_loss_scale() {
    let seed = 8;
    emachine_case(
        Hidden::new(
            "emachine.loss_scale",
            "loss_scale",
            strength(seed, 1.2, 1.8),
        ),
        "loss_scale",
        seed,
    );
}

#[test]
fn emachine_command_delay() {
    delay_case(
        "emachine",
        Excitation::Emachine,
        "motor_torque_cmd",
        300.0,
        9,
    );
}

fn engine_case(hidden: Hidden, key: &'static str, kind: Excitation, seed: u64) {
    let case = Case {
        bench: "engine",
        hidden,
        compare: Compare::Param(key),
    };
    feed_forward(&case, kind, 900.0, seed);
}

#[test]
fn engine_fuel_scale() {
    let seed = 10;
    engine_case(
        Hidden::new("engine.fuel_scale", "fuel_scale", strength(seed, 1.05, 1.2)),
        "fuel_scale",
        Excitation::Engine,
        seed,
    );
}

#[test]
fn engine_manifold_lag() {
    let seed = 11;
    engine_case(
        Hidden::new(
            "engine.manifold_lag",
            "manifold_volume_scale",
            strength(seed, 2.0, 5.0),
        ),
        "manifold_volume_scale",
        Excitation::Engine,
        seed,
    );
}

#[test]
fn engine_idle_control() {
    let seed = 12;
    let mut rng = Rng::new(seed * 31);
    let v = rng.range(50.0, 150.0) * if rng.chance(0.5) { 1.0 } else { -1.0 };
    engine_case(
        Hidden::new("engine.idle_control", "idle_speed_offset_rpm", v),
        "idle_speed_offset_rpm",
        Excitation::EngineIdle,
        seed,
    );
}

/// A synthetic log of the closed-loop `vehicle` bench topology (wsu_p2) on the first
/// `seconds` of `cycle` with `hidden` applied.
fn vehicle_log(hidden: &[Hidden], cycle: &str, seconds: f64, seed: u64) -> Log {
    let def = bench::bench("vehicle").expect("bench");
    let topo = def.topology(None).expect("topology");
    let t = Instant::now();
    let log = synth::vehicle_log(
        &topo,
        &synth::cycle_head(cycle, seconds).expect("cycle"),
        hidden,
        seed,
    )
    .expect("vehicle log");
    println!(
        "vehicle log of {} rows in {:.1} s",
        log.len(),
        t.elapsed().as_secs_f64()
    );
    log
}

fn vehicle_case(hidden: Hidden, compare: Compare, seed: u64, only: &[&str]) {
    let log = vehicle_log(std::slice::from_ref(&hidden), "udds", 500.0, seed);
    check(
        &Case {
            bench: "vehicle",
            hidden,
            compare,
        },
        &log,
        only,
    );
}

#[test]
fn vehicle_accessory_load() {
    let seed = 21;
    vehicle_case(
        Hidden::new(
            "accessory.load",
            "extra_power_W",
            strength(seed, 200.0, 800.0),
        ),
        Compare::Param("extra_power_W"),
        seed,
        &[],
    );
}

/// Hidden: `road_load_a_N` (80-250 N, B = C = 0). Over one cycle the three coefficients trade
/// off; the nested variants of the fit (each coefficient alone) name the constant force.
#[test]
fn vehicle_road_load() {
    let seed = 22;
    vehicle_case(
        Hidden::new(
            "chassis.road_load",
            "road_load_a_N",
            strength(seed, 80.0, 250.0),
        ),
        Compare::Param("road_load_a_N"),
        seed,
        &[],
    );
}

#[test]
fn vehicle_mass() {
    let seed = 23;
    vehicle_case(
        Hidden::new(
            "chassis.mass",
            "extra_mass_kg",
            strength(seed, 150.0, 500.0),
        ),
        Compare::Param("extra_mass_kg"),
        seed,
        &[],
    );
}

#[test]
fn vehicle_spin_loss() {
    let seed = 24;
    vehicle_case(
        Hidden::new(
            "driveline.spin_loss",
            "spin_loss_a_Nm",
            strength(seed, 5.0, 20.0),
        ),
        Compare::Param("spin_loss_a_Nm"),
        seed,
        &[],
    );
}

/// Two hidden effects at once: both must be found (the first two causes, both significant).
#[test]
fn vehicle_two_effects() {
    let seed = 25;
    let hidden = [
        Hidden::new(
            "accessory.load",
            "extra_power_W",
            strength(seed, 300.0, 800.0),
        ),
        Hidden::new(
            "chassis.road_load",
            "road_load_a_N",
            strength(seed + 1, 120.0, 250.0),
        ),
    ];
    let log = vehicle_log(&hidden, "udds", 500.0, seed);
    let d = run(bench::bench("vehicle").expect("bench"), &log, &[]);
    let ids: Vec<&str> = d.causes.iter().take(2).map(|c| c.id.as_str()).collect();
    println!(
        "RESULT | vehicle | two effects | first two causes {ids:?} | significant {:?} | {}",
        d.causes
            .iter()
            .take(2)
            .map(|c| c.significant)
            .collect::<Vec<_>>(),
        d.verdict
    );
    for h in &hidden {
        assert!(
            ids.contains(&h.id.as_str()),
            "{} not among the first two causes {ids:?}",
            h.id
        );
    }
    assert!(
        d.causes[0].significant && d.causes[1].significant,
        "both significant"
    );
}

/// Only noise: the verdict must be "no significant discrepancy" in at least 19 of 20 seeds.
#[test]
fn ess_noise_only() {
    let def = bench::bench("ess").expect("bench");
    let mut ok = 0;
    for seed in 100..120 {
        let ex = synth::excitation(Excitation::Ess, 1200.0, seed).expect("excitation");
        let log = synth::bench_log(def, &ex, &[], seed).expect("log");
        let opts = DiagnoseOptions::default();
        let d = diagnose(def, prepared(def, &log), &log, &opts).expect("diagnose");
        let c = &d.causes[0];
        println!(
            "NOISE | seed {seed} | {} | best {} gain {:.1} % (all {:.1} %)",
            d.verdict, c.id, c.gain_percent, c.combined_gain_percent
        );
        ok += usize::from(d.verdict == "no significant discrepancy");
    }
    println!("RESULT | noise only | {ok} / 20 no significant discrepancy");
    assert!(ok >= 19, "{ok} / 20");
}

/// Only noise on the closed-loop vehicle bench: a log of the model itself, with the discrete
/// engine-start and shift timing the bench cannot reproduce exactly, is not "explained".
/// Three seeds here (each diagnosis is a minute of CPU); the verdict must hold in all.
#[test]
fn vehicle_noise_only() {
    let def = bench::bench("vehicle").expect("bench");
    let mut ok = 0;
    for seed in [130, 131, 132] {
        let log = vehicle_log(&[], "udds", 500.0, seed);
        let opts = DiagnoseOptions::default();
        let d = diagnose(def, prepared(def, &log), &log, &opts).expect("diagnose");
        let c = &d.causes[0];
        println!(
            "NOISE | vehicle seed {seed} | {} | best {} gain {:.1} % (all {:.1} %)",
            d.verdict, c.id, c.gain_percent, c.combined_gain_percent
        );
        ok += usize::from(d.verdict == "no significant discrepancy");
    }
    println!("RESULT | vehicle noise only | {ok} / 3 no significant discrepancy");
    assert_eq!(ok, 3, "{ok} / 3");
}

/// The weighted residual vector's squared norm is the normalised error the ranking uses (1 for
/// the baseline), on every part and with several logs.
#[test]
fn residual_vector_is_the_normalised_error() {
    use plant_diagnosis::problem::Part;
    let def = bench::bench("ess").expect("bench");
    let hidden = [Hidden::new("ess.resistance", "r0_scale", 1.3)];
    let logs: Vec<Log> = (0..2)
        .map(|seed| {
            let ex = synth::excitation(Excitation::Ess, 300.0, 40 + seed).expect("excitation");
            synth::bench_log(def, &ex, &hidden, 40 + seed).expect("log")
        })
        .collect();
    let p = problem_second_held_out(def, &logs);
    let tops = p.base_topologies();
    let runs = p.run(&tops).expect("runs");
    let scored = p.score(&runs);
    for part in [Part::Train, Part::Held] {
        let r = p.residuals(&runs, part);
        assert!(
            (r.norm_squared() - 1.0).abs() < 1e-9,
            "baseline {part:?}: {}",
            r.norm_squared()
        );
        assert!((p.cost(&scored, part) - 1.0).abs() < 1e-12);
    }
    // Another model: the norm still equals the cost.
    let cand = plant_diagnosis::candidates(&tops[0], &[])
        .into_iter()
        .find(|c| c.id == "ess.resistance")
        .expect("candidate");
    let t2: Vec<_> = tops
        .iter()
        .map(|t| plant_diagnosis::apply(t, &cand, &[1.2]).expect("apply"))
        .collect();
    let runs = p.run(&t2).expect("runs");
    let scored = p.score(&runs);
    for part in [Part::Train, Part::Held] {
        let (norm, cost) = (
            p.residuals(&runs, part).norm_squared(),
            p.cost(&scored, part),
        );
        assert!(
            (norm - cost).abs() < 1e-9 * cost,
            "{part:?}: {norm} vs {cost}"
        );
        assert!(cost < 1.0, "closer to the hidden R0: {cost}");
    }
}

/// A run for the training rows alone (each log simulated to a little past its split, a
/// held-out log not at all) gives exactly the training residuals and error of a full run, on
/// a component bench and on the closed-loop vehicle bench with its pedal look-ahead, at the
/// baseline and at another model.
#[test]
fn training_run_equals_full_run() {
    use plant_diagnosis::problem::Part;
    let ess = bench::bench("ess").expect("bench");
    let ex = synth::excitation(Excitation::Ess, 600.0, 3).expect("excitation");
    let ess_logs = vec![
        synth::bench_log(ess, &ex, &[], 3).expect("log"),
        synth::bench_log(ess, &ex, &[], 4).expect("log"),
    ];
    let veh_logs = vec![vehicle_log(&[], "udds", 300.0, 5)];
    for (def, logs, id, value) in [
        (ess, &ess_logs, "ess.resistance", 1.2),
        (
            bench::bench("vehicle").expect("bench"),
            &veh_logs,
            "accessory.load",
            800.0,
        ),
    ] {
        let p = problem_second_held_out(def, logs);
        let tops = p.base_topologies();
        let cand = plant_diagnosis::candidates(&tops[0], &[])
            .into_iter()
            .find(|c| c.id == id)
            .expect("candidate");
        let other: Vec<_> = tops
            .iter()
            .map(|t| plant_diagnosis::apply(t, &cand, &[value]).expect("apply"))
            .collect();
        for t in [&tops, &other] {
            let runs = p.run(t).expect("runs");
            let full = p.residuals(&runs, Part::Train);
            let cost = p.cost(&p.score(&runs), Part::Train);
            let (r, c) = p.train_only(t).expect("training run");
            assert_eq!(r.len(), full.len(), "{}", def.name);
            assert_eq!(
                (&r - &full).abs().max(),
                0.0,
                "{}: residuals differ",
                def.name
            );
            assert_eq!(c, cost, "{}: training error differs", def.name);
        }
    }
}

/// Two candidates a log cannot tell apart, and a signal the model computes that the log lacks:
/// on a log without `battery_soc`, a lower capacity and an OCV offset at low SOC change the
/// voltage alike, but only the capacity changes the SOC, so the diagnosis names a log of
/// `battery_soc` as what would separate them. Where neither candidate changes a missing
/// signal (a higher R0 or R1 on a constant-current discharge leaves the SOC as it is), that
/// signal is not named.
#[test]
fn isolability_names_a_signal_the_log_lacks() {
    let def = bench::bench("ess").expect("bench");
    let group_of = |d: &Diagnosis, a: &str, b: &str| {
        d.isolability
            .groups
            .iter()
            .position(|g| g.iter().any(|k| k == a) && g.iter().any(|k| k == b))
    };
    let ex = synth::excitation(Excitation::EssConstantCurrent, 1200.0, 8).expect("excitation");
    let mut log = synth::bench_log(
        def,
        &ex,
        &[Hidden::new("ess.capacity", "capacity_scale", 0.95)],
        8,
    )
    .expect("log");
    log.remove("battery_soc").expect("soc column");
    let d = run(def, &log, &["ess.capacity", "ess.ocv_offset"]);
    println!(
        "RESULT | isolability | capacity, no SOC logged | groups {:?} | separated by {:?} | {}",
        d.isolability.groups, d.isolability.separated_by, d.verdict_text
    );
    let g =
        group_of(&d, "ess.capacity", "ess.ocv_offset").expect("capacity and OCV offset grouped");
    assert_eq!(
        d.isolability.separated_by[g],
        vec!["battery_soc".to_string()]
    );
    assert!(
        d.verdict_text.contains("records battery_soc"),
        "{}",
        d.verdict_text
    );

    let mut log = synth::bench_log(
        def,
        &ex,
        &[Hidden::new("ess.resistance", "r0_scale", 1.35)],
        8,
    )
    .expect("log");
    log.remove("battery_soc").expect("soc column");
    let d = run(def, &log, &["ess.resistance", "ess.polarization"]);
    println!(
        "RESULT | isolability | R0, no SOC logged | groups {:?} | separated by {:?}",
        d.isolability.groups, d.isolability.separated_by
    );
    let g = group_of(&d, "ess.resistance", "ess.polarization").expect("R0 and R1 grouped");
    assert!(
        !d.isolability.separated_by[g].contains(&"battery_soc".to_string()),
        "{:?}",
        d.isolability.separated_by
    );
}

/// A higher ohmic resistance in a constant-current discharge changes the voltage as a higher
/// polarisation resistance does: the two are reported indistinguishable. On a drive-cycle log
/// with the same hidden R0 they are not, and `ess.resistance` is named first.
#[test]
fn ess_resistance_isolability() {
    let def = bench::bench("ess").expect("bench");
    let hidden = [Hidden::new("ess.resistance", "r0_scale", 1.35)];
    let pair = |d: &Diagnosis| {
        d.isolability.groups.iter().any(|g| {
            g.iter().any(|k| k == "ess.resistance") && g.iter().any(|k| k == "ess.polarization")
        })
    };
    let cc = synth::excitation(Excitation::EssConstantCurrent, 1200.0, 7).expect("excitation");
    let log = synth::bench_log(def, &cc, &hidden, 7).expect("log");
    let d = run(def, &log, &[]);
    let k = |a: &str, b: &str| {
        let i = d.isolability.ids.iter().position(|x| x == a).expect("id");
        let j = d.isolability.ids.iter().position(|x| x == b).expect("id");
        d.isolability.correlation[i][j]
    };
    println!(
        "RESULT | isolability | constant current | correlation resistance/polarization {:.4} | groups {:?} | {}",
        k("ess.resistance", "ess.polarization"),
        d.isolability.groups,
        d.verdict_text
    );
    assert!(
        pair(&d),
        "constant current: indistinguishable, groups {:?}",
        d.isolability.groups
    );
    let first = &d.causes[0];
    assert!(
        first
            .indistinguishable_from
            .iter()
            .any(|k| k.starts_with("ess.")),
        "the first cause names its look-alike: {:?}",
        first.indistinguishable_from
    );
    assert!(
        d.verdict_text.contains("explain this log equally"),
        "{}",
        d.verdict_text
    );

    let ex = synth::excitation(Excitation::Ess, 1200.0, 7).expect("excitation");
    let log = synth::bench_log(def, &ex, &hidden, 7).expect("log");
    let d = run(def, &log, &[]);
    let i = d
        .isolability
        .ids
        .iter()
        .position(|x| x == "ess.resistance")
        .expect("id");
    let j = d
        .isolability
        .ids
        .iter()
        .position(|x| x == "ess.polarization")
        .expect("id");
    println!(
        "RESULT | isolability | drive cycle | correlation resistance/polarization {:.4} | groups {:?}",
        d.isolability.correlation[i][j], d.isolability.groups
    );
    assert!(
        !pair(&d),
        "drive cycle: separable, groups {:?}",
        d.isolability.groups
    );
    assert_eq!(d.causes[0].id, "ess.resistance");
    assert!(d.causes[0].indistinguishable_from.is_empty());
    // The fitted R0 carries an interval that holds the hidden value.
    let [lo, hi] = d.causes[0].interval["r0_scale"];
    assert!(
        lo <= 1.35 * 1.02 && hi >= 1.35 * 0.98,
        "interval {lo}..{hi}"
    );
}

/// Several logs at once: one R0 fitted on two logs, a third held out whole; each log's gain
/// is reported and positive, the held-out one included.
#[test]
fn ess_several_logs_and_a_held_out_log() {
    use plant_diagnosis::{diagnose_logs, LogInput};
    let def = bench::bench("ess").expect("bench");
    let hidden = [Hidden::new("ess.resistance", "r0_scale", 1.5)];
    let logs: Vec<Log> = [50u64, 51, 52]
        .iter()
        .map(|&seed| {
            let ex = synth::excitation(Excitation::Ess, 600.0, seed).expect("excitation");
            synth::bench_log(def, &ex, &hidden, seed).expect("log")
        })
        .collect();
    let inputs: Vec<LogInput> = logs
        .iter()
        .enumerate()
        .map(|(k, l)| LogInput {
            log: l,
            topo: prepared(def, l),
            held_out: k == 2,
        })
        .collect();
    let d = diagnose_logs(def, inputs, &DiagnoseOptions::default()).expect("diagnose");
    println!("{}", d.table());
    let c = &d.causes[0];
    assert_eq!(c.id, "ess.resistance");
    assert!(c.significant);
    assert!((c.params["r0_scale"] - 1.5).abs() < 0.05, "{:?}", c.params);
    assert_eq!(c.per_log.len(), 3);
    assert!(c.per_log[2].held_out);
    for l in &c.per_log {
        assert!(l.gain_percent > 30.0, "{}: {:.1} %", l.data, l.gain_percent);
    }
    assert_eq!(d.logs[2].train_rows, 0);
    assert!(d.timing.contains_key("screening_s") && d.timing.contains_key("total_s"));
}
