//! ADVISOR measured engine maps as `engine.mean_value` parameters (map-only mode).

use plant_core::units::RPM_PER_RAD_S;

use plant_engine::advisor::{engine_params_from_maps, parse_fuel_map, AdvisorEngineInfo};
use plant_engine::{Engine, EngineInputs};

const INSIGHT_FUEL: &str = include_str!(
    "../../data/measured/component_maps_advisor/engine_honda_insight_1L0_fuel_map.csv"
);
const INSIGHT_WOT: &str = include_str!(
    "../../data/measured/component_maps_advisor/engine_honda_insight_1L0_max_torque.csv"
);
const SATURN_FUEL: &str =
    include_str!("../../data/measured/component_maps_advisor/engine_saturn_1L9_dohc_fuel_map.csv");
const SATURN_WOT: &str = include_str!(
    "../../data/measured/component_maps_advisor/engine_saturn_1L9_dohc_max_torque.csv"
);

fn rad(rpm: f64) -> f64 {
    rpm / RPM_PER_RAD_S
}

fn cases() -> Vec<(&'static str, &'static str, &'static str, AdvisorEngineInfo)> {
    vec![
        (
            "insight",
            INSIGHT_FUEL,
            INSIGHT_WOT,
            AdvisorEngineInfo::gasoline(
                "Honda Insight 1.0 L (ADVISOR FC_INSIGHT)",
                0.000995,
                3,
                800.0,
            ),
        ),
        (
            "saturn",
            SATURN_FUEL,
            SATURN_WOT,
            AdvisorEngineInfo::gasoline("Saturn 1.9 L DOHC (ADVISOR FC_SI95)", 0.0019, 4, 800.0),
        ),
    ]
}

#[test]
fn advisor_maps_load_and_run() {
    for (name, fuel, wot, info) in cases() {
        let p = engine_params_from_maps(fuel, wot, &info).expect("maps load");
        // the JSON form is a valid parameter set of the same kind
        let v = serde_json::to_value(&p).expect("serializes");
        let kind = plant_core::find_kind("engine.mean_value").expect("registered");
        (kind.build)(&plant_core::BuildCtx { id: name, dt: 0.01 }, &v).expect("builds from JSON");
        let raw = parse_fuel_map(fuel).expect("raw grid");
        let mut e = Engine::from_json(&v).expect("engine");
        assert!(e.is_map_only());
        let mut checked = 0;
        // steady fuel at measured grid points below WOT equals the map value
        for &i in &[1usize, 4, 7, 10] {
            let n = raw.x()[i];
            let t_wot = p.wot_torque.eval(n);
            for &j in &[0usize, 3, 6] {
                let t = raw.y()[j];
                if t > t_wot {
                    continue;
                }
                let w = rad(n);
                let tf = e.friction_torque(w);
                let throttle = 100.0 * (t + tf) / (e.wot_torque(w) + tf);
                for _ in 0..3 {
                    e.step(
                        0.01,
                        &EngineInputs {
                            throttle_pct: throttle,
                            fuel_on: true,
                            speed_rad_s: w,
                            ..Default::default()
                        },
                    );
                }
                let o = e.outputs(true, w);
                assert!(
                    (o.torque - t).abs() < 1e-9,
                    "{name} {n} rpm: torque {} vs {t}",
                    o.torque
                );
                let want = raw.at(i, j) / 1000.0;
                assert!(
                    (o.fuel_rate - want).abs() < 1e-12,
                    "{name} {n} rpm {t} Nm: fuel {} vs map {want}",
                    o.fuel_rate
                );
                assert!((o.fuel_power - want * 42.6e6).abs() < 1e-6);
                assert!((o.co2_rate - 44.01 / 12.011 * 0.866 * want).abs() < 1e-12);
                checked += 1;
            }
        }
        assert!(checked >= 8, "{name}: {checked} points");
        // the fuel map is masked above WOT: grid points above the curve hold the WOT value of
        // their row, and WOT throttle gives WOT torque with that fuel
        let mut masked = 0;
        for (i, &n) in raw.x().iter().enumerate() {
            let t_wot = p.wot_torque.eval(n);
            let above: Vec<usize> = (0..raw.y().len()).filter(|&j| raw.y()[j] > t_wot).collect();
            for w in above.windows(2) {
                assert_eq!(
                    p.fuel_rate.at(i, w[0]),
                    p.fuel_rate.at(i, w[1]),
                    "{name} {n} rpm: masked values equal"
                );
            }
            masked += above.len();
            let w = rad(n);
            for _ in 0..2 {
                e.step(
                    0.01,
                    &EngineInputs {
                        throttle_pct: 100.0,
                        fuel_on: true,
                        speed_rad_s: w,
                        ..Default::default()
                    },
                );
            }
            let o = e.outputs(true, w);
            assert!((o.torque - t_wot).abs() < 1e-9);
            assert!((o.fuel_rate - p.fuel_rate.eval(n, t_wot) / 1000.0).abs() < 1e-12);
        }
        assert!(masked > 0, "{name}: the ADVISOR grids extend above WOT");
        // unfuelled: motoring torque, no fuel
        let o = e.outputs(false, rad(2000.0));
        assert!(o.torque < 0.0 && o.fuel_rate == 0.0);
        // the ECM reads the same parameter set (its ecm block and maps)
        let ecm =
            plant_soft_ecus::ecm::Ecm::from_json(&v).expect("ECM reads the ADVISOR parameter set");
        let d = ecm.decide(&plant_soft_ecus::ecm::EcmInputs {
            engine_on: true,
            torque_request_nm: 40.0,
            accel_pedal_pct: 0.0,
            engine_speed_rad_s: rad(2000.0),
            crank_active: false,
        });
        let w = rad(2000.0);
        let tf = e.friction_torque(w);
        assert!(d.fuel_on);
        assert!(
            (d.throttle_pct - 100.0 * (40.0 + tf) / (e.wot_torque(w) + tf)).abs() < 0.5,
            "{}",
            d.throttle_pct
        );
        println!("{name}: {checked} grid points checked, {masked} grid points masked above WOT");
    }
}

#[test]
fn advisor_bad_csv_is_reported() {
    let info = AdvisorEngineInfo::gasoline("x", 0.001, 3, 800.0);
    let bad = INSIGHT_FUEL.replacen("800.0,15.185,0.1269", "800.0,15.185,abc", 1);
    let e = engine_params_from_maps(&bad, INSIGHT_WOT, &info).expect_err("bad number");
    assert!(e.path.starts_with("fuel_map_csv line"), "{e}");
    let e = engine_params_from_maps(INSIGHT_FUEL, "speed,torque\n1,2\n", &info)
        .expect_err("bad header");
    assert_eq!(e.path, "max_torque_csv");
}
