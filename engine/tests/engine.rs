//! Integration tests of `engine.mean_value` against the reference files (SPEC 3.6).

use plant_core::units::RPM_PER_RAD_S;

use plant_engine::{Engine, EngineInputs, EngineParams};
use proptest::prelude::*;

const LEA: &str = include_str!("../../data/reference/wsu_p2/engine_lea.json");
const STOCK: &str = include_str!("../../data/reference/wsu_p2/engine_stock.json");
const T_AMB: f64 = 298.15;
const P_AMB: f64 = 101_325.0;

fn rad(rpm: f64) -> f64 {
    rpm / RPM_PER_RAD_S
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).expect("reference file is JSON")
}

fn engine(s: &str) -> Engine {
    Engine::from_json(&json(s)).expect("reference file loads")
}

/// Runs the dynamic model at a held speed and throttle until the manifold is steady.
fn run_steady(
    e: &mut Engine,
    rpm: f64,
    throttle: f64,
    seconds: f64,
) -> plant_engine::EngineOutputs {
    let dt = 0.01;
    let n = (seconds / dt) as usize;
    for _ in 0..n {
        e.step(
            dt,
            &EngineInputs {
                throttle_pct: throttle,
                fuel_on: true,
                speed_rad_s: rad(rpm),
                ..Default::default()
            },
        );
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
            println!(
                "{name} {rpm} rpm: dynamic {:.2} Nm, table {:.2} Nm, error {:+.3} %",
                o.torque,
                reference,
                100.0 * err
            );
            worst = worst.max(err.abs());
            // the steady helper agrees with the dynamic run
            let st = e.wot_torque_steady(rad(rpm), T_AMB, P_AMB);
            assert!(
                (st - o.torque).abs() < 1e-3 * reference.abs(),
                "{st} vs {}",
                o.torque
            );
        }
        assert!(
            worst < 0.015,
            "{name}: worst WOT error {:.3} %",
            100.0 * worst
        );
    }
}

#[test]
fn manifold_settles_to_speed_density_equilibrium_after_throttle_step() {
    for file in [LEA, STOCK] {
        let mut e = engine(file);
        let w = rad(2000.0);
        run_steady(&mut e, 2000.0, 10.0, 1.0);
        let o = run_steady(&mut e, 2000.0, 35.0, 2.0);
        let p_eq = e.steady_manifold_pressure(w, 35.0, T_AMB, P_AMB);
        assert!(
            (o.manifold_pressure - p_eq).abs() < 1e-6 * p_eq,
            "{} vs {p_eq}",
            o.manifold_pressure
        );
        // at the equilibrium throttle flow equals cylinder flow
        let m_t = e.throttle_flow(p_eq, w, 35.0, T_AMB, P_AMB);
        let (_, t_up) = e.upstream(w, 35.0, T_AMB, P_AMB);
        let m_i = e.cylinder_flow(p_eq, w, t_up);
        assert!((m_t - m_i).abs() < 1e-9 * m_i, "m_t {m_t} m_i {m_i}");
        assert!((o.air_mass_flow - m_i).abs() < 1e-6 * m_i);
    }
}

#[test]
fn backward_euler_step_equals_spec_bisection() {
    let mut worst: f64 = 0.0;
    let mut evals = 0u64;
    let mut steps = 0u64;
    let mut max_evals = 0u32;
    for file in [LEA, STOCK] {
        let mut e = engine(file);
        for &rpm in &[600.0, 750.0, 1500.0, 3000.0, 5000.0, 7000.0] {
            for &thr in &[0.0, 2.0, 8.0, 20.0, 45.0, 70.0, 100.0] {
                for &p_old in &[15_000.0, 40_000.0, 80_000.0, 101_325.0, 180_000.0] {
                    let fast = e.manifold_step(
                        0.01,
                        p_old,
                        &EngineInputs {
                            throttle_pct: thr,
                            fuel_on: false,
                            speed_rad_s: rad(rpm),
                            ..Default::default()
                        },
                    );
                    let slow = e.manifold_step_bisection(
                        0.01,
                        p_old,
                        &EngineInputs {
                            throttle_pct: thr,
                            fuel_on: false,
                            speed_rad_s: rad(rpm),
                            ..Default::default()
                        },
                    );
                    worst = worst.max(((fast - slow) / slow).abs());
                }
            }
        }
        // evaluation count along a dynamic run with throttle steps
        for k in 0..600 {
            let thr = [5.0, 100.0, 20.0, 0.0, 60.0, 12.0][k / 100];
            e.step(
                0.01,
                &EngineInputs {
                    throttle_pct: thr,
                    fuel_on: true,
                    speed_rad_s: rad(2500.0),
                    ..Default::default()
                },
            );
            evals += e.last_solver_evaluations() as u64;
            max_evals = max_evals.max(e.last_solver_evaluations());
            steps += 1;
        }
    }
    let avg = evals as f64 / steps as f64;
    println!("worst relative difference {worst:.2e}, residual evaluations per step: mean {avg:.2}, max {max_evals}");
    assert!(worst < 1e-6, "{worst}");
    assert!(avg < 6.0, "{avg}");
    assert!(max_evals <= 15, "{max_evals}");
}

#[test]
fn torque_friction_and_reported_torque() {
    let mut e = engine(LEA);
    // at rest: no torque (the shaft applies the static friction), friction from E8 at 0 rpm
    let o = e.outputs(true, 0.0);
    assert_eq!(o.torque, 0.0);
    let tf0 = 0.97e5 * 0.002384 / (4.0 * std::f64::consts::PI);
    assert!(
        (o.friction_torque - tf0).abs() < 1e-9,
        "{}",
        o.friction_torque
    );
    assert!(
        (o.reported_torque + tf0).abs() < 1e-9,
        "rest reports -T_f(0)"
    );
    assert_eq!(o.fuel_rate, 0.0);
    // unfuelled turning: -T_f(N), friction matches the stored table at the grid points
    let o = e.outputs(false, rad(3000.0));
    assert!(
        (o.torque + e.params().friction_torque.eval(3000.0)).abs() < 0.01,
        "{}",
        o.torque
    );
    assert_eq!((o.fuel_rate, o.co2_rate), (0.0, 0.0));
    // E14 follows the fuelling of the previous step
    let o = run_steady(&mut e, 3000.0, 30.0, 1.0);
    assert!(o.torque > 50.0);
    assert_eq!(o.reported_torque, o.torque);
    e.step(
        0.01,
        &EngineInputs {
            throttle_pct: 30.0,
            fuel_on: false,
            speed_rad_s: rad(3000.0),
            ..Default::default()
        },
    );
    let o = e.outputs(true, rad(3000.0));
    assert!((o.reported_torque + o.friction_torque).abs() < 1e-12);
    // fuel from the map at (N, T_b), power and CO2
    let o = run_steady(&mut e, 3000.0, 30.0, 1.0);
    let f = e.params().fuel_rate.eval(3000.0, o.torque) / 1000.0;
    assert!((o.fuel_rate - f).abs() < 1e-12);
    assert!((o.fuel_power - f * 29.2e6).abs() < 1e-6);
    assert!(o.co2_rate > 0.0 && o.nox_rate > 0.0 && o.co_rate > 0.0 && o.hc_rate > 0.0);
    // fuel used integrates the rate
    let before = e.fuel_used();
    e.step(
        0.01,
        &EngineInputs {
            throttle_pct: 30.0,
            fuel_on: true,
            speed_rad_s: rad(3000.0),
            ..Default::default()
        },
    );
    assert!((e.fuel_used() - before - 0.01 * o.fuel_rate).abs() < 1e-15);
}

#[test]
fn manifold_starts_at_ambient() {
    let mut e = engine(LEA);
    assert_eq!(e.manifold_pressure(), P_AMB);
    // engine stopped, lazily initialised from the ambient input of the first update
    e.update(
        0.01,
        &EngineInputs {
            throttle_pct: 0.0,
            fuel_on: false,
            speed_rad_s: 0.0,
            ambient_pressure_pa: 90_000.0,
            ..Default::default()
        },
    );
    assert!(
        (e.manifold_pressure() - 90_000.0).abs() < 1e-3,
        "{}",
        e.manifold_pressure()
    );
}

#[test]
fn ext_fuel_scale_and_manifold_volume_scale() {
    let mut v = json(LEA);
    let mut base = Engine::from_json(&v).expect("base");
    v["ext"] = serde_json::json!({"fuel_scale": 1.1, "manifold_volume_scale": 2.0});
    let mut ext = Engine::from_json(&v).expect("ext");
    let a = run_steady(&mut base, 2000.0, 20.0, 4.0);
    let b = run_steady(&mut ext, 2000.0, 20.0, 4.0);
    assert!((b.fuel_rate / a.fuel_rate - 1.1).abs() < 1e-9);
    assert!((b.co2_rate / a.co2_rate - 1.1).abs() < 1e-9);
    assert!((b.fuel_power / a.fuel_power - 1.1).abs() < 1e-9);
    // a larger manifold fills more slowly after a throttle step
    let mut base = Engine::from_json(&json(LEA)).expect("base");
    let mut ext = Engine::from_json(&v).expect("ext");
    for e in [&mut base, &mut ext] {
        run_steady(e, 2000.0, 5.0, 1.0);
        for _ in 0..3 {
            e.step(
                0.01,
                &EngineInputs {
                    throttle_pct: 40.0,
                    fuel_on: true,
                    speed_rad_s: rad(2000.0),
                    ..Default::default()
                },
            );
        }
    }
    assert!(ext.manifold_pressure() < base.manifold_pressure());
    v["ext"] = serde_json::json!({"fuel_scal": 1.1});
    let err = Engine::from_json(&v).expect_err("unknown ext key");
    assert!(err.to_string().contains("fuel_scal"), "{err}");
}

fn expect_error(edit: impl Fn(&mut serde_json::Value)) -> plant_core::ParamError {
    let mut v = json(LEA);
    edit(&mut v);
    Engine::from_json(&v).expect_err("bad parameters must be rejected")
}

#[test]
fn bad_parameter_files_name_the_field() {
    let e = expect_error(|v| v["displacement_m3"] = serde_json::json!(-0.002));
    assert_eq!(e.path, "displacement_m3");
    assert!(
        e.to_string().contains("displacement_m3: must be positive"),
        "{e}"
    );
    let e =
        expect_error(|v| v["intake"]["throttle_discharge_coefficient"] = serde_json::json!(1.2));
    assert_eq!(e.path, "intake.throttle_discharge_coefficient");
    let e = expect_error(|v| v["indicated_efficiency"]["values"][3][4] = serde_json::json!(1.3));
    assert_eq!(e.path, "indicated_efficiency");
    let e = expect_error(|v| {
        v["volumetric_efficiency"]["axes"][0]["values"][2] = serde_json::json!(500.0)
    });
    assert_eq!(e.path, "volumetric_efficiency");
    assert!(e.to_string().contains("not strictly increasing"), "{e}");
    let e = expect_error(|v| {
        v.as_object_mut().expect("object").remove("fuel_rate");
    });
    assert!(e.to_string().contains("fuel_rate"), "{e}");
    let e = expect_error(|v| {
        v.as_object_mut().expect("object").remove("brake_torque");
    });
    assert_eq!(e.path, "brake_torque");
    let e = expect_error(|v| v["fuel"]["lower_heating_value_J_per_kg"] = serde_json::json!(0.0));
    assert_eq!(e.path, "fuel.lower_heating_value_J_per_kg");
    let e = expect_error(|v| v["intake"]["manifold_volume_m3"] = serde_json::json!(-1.0));
    assert_eq!(e.path, "intake.manifold_volume_m3");
    let e = expect_error(|v| v["surprise_field"] = serde_json::json!(1.0));
    assert!(e.to_string().contains("surprise_field"), "{e}");
    // the stock file is valid and its boost block is checked
    let mut v = json(STOCK);
    v["boost"]["charge_air_temp_rise_K_per_unit_pr"] = serde_json::json!(-3.0);
    let e = EngineParams::from_value(&v).expect_err("negative rise");
    assert_eq!(e.path, "boost.charge_air_temp_rise_K_per_unit_pr");
}

#[test]
fn registered_component_has_the_contract_ports() {
    let kind = plant_core::find_kind("engine.mean_value").expect("registered");
    let ctx = plant_core::BuildCtx {
        id: "engine",
        dt: 0.01,
    };
    let c = (kind.build)(&ctx, &json(STOCK)).expect("builds");
    let ins: Vec<String> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
    assert_eq!(
        ins,
        [
            "throttle",
            "fuel_on",
            "speed",
            "ambient_temp",
            "ambient_pressure"
        ]
    );
    let outs: Vec<String> = c
        .output_ports()
        .iter()
        .map(|p| p.name.to_string())
        .collect();
    assert_eq!(
        outs,
        [
            "torque",
            "reported_torque",
            "friction_torque",
            "manifold_pressure",
            "air_mass_flow",
            "fuel_rate",
            "fuel_used",
            "fuel_power",
            "co2_rate",
            "co_rate",
            "hc_rate",
            "nox_rate"
        ]
    );
    let ft = |name: &str| {
        c.output_ports()
            .iter()
            .find(|p| p.name == name)
            .expect("port")
            .feedthrough
            .clone()
    };
    assert_eq!(ft("torque"), vec![1, 2]);
    assert_eq!(ft("reported_torque"), vec![2]);
    assert!(ft("manifold_pressure").is_empty());
    assert!(ft("fuel_used").is_empty());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    #[test]
    fn manifold_pressure_bounded_and_air_flow_non_negative(
        stock in any::<bool>(),
        seq in prop::collection::vec((0.0f64..100.0, 0.0f64..7500.0, 0usize..30), 1..8),
    ) {
        let mut e = engine(if stock { STOCK } else { LEA });
        for (thr, rpm, n) in seq {
            let w = rad(rpm);
            for _ in 0..n {
                let (p_up, _) = e.upstream(w, thr, T_AMB, P_AMB);
                let o = e.step(0.01, &EngineInputs { throttle_pct: thr, fuel_on: true, speed_rad_s: w, ..Default::default() });
                prop_assert!(o.air_mass_flow >= 0.0);
                let p = e.manifold_pressure();
                let bound = 1.5 * p_up.max(o.manifold_pressure);
                prop_assert!(p > 0.0 && p <= bound, "p {} bound {}", p, bound);
                prop_assert!(p <= 1.5 * p_up.max(P_AMB * 2.7) );
                prop_assert!(o.torque.is_finite() && o.fuel_rate >= 0.0);
            }
        }
    }
}
