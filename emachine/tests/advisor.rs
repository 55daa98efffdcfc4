//! ADVISOR measured maps as `emachine.map` parameters.

#![allow(clippy::unwrap_used)]

use plant_core::{BuildCtx, Inputs, Outputs, StepCtx};
use plant_emachine::advisor::{efficiency_table, params_from_maps, AdvisorOptions};
use plant_emachine::ports::{input, output};
use plant_emachine::{EMachine, RPM_PER_RAD_S};

const HONDA_EFF: &str = include_str!(
    "../../data/measured/component_maps_advisor/emachine_honda_49kW_pm_efficiency.csv"
);
const HONDA_LIM: &str = include_str!(
    "../../data/measured/component_maps_advisor/emachine_honda_49kW_pm_torque_limits.csv"
);
const PRIUS_EFF: &str = include_str!(
    "../../data/measured/component_maps_advisor/emachine_prius1_jpn_30kW_pm_efficiency.csv"
);
const PRIUS_LIM: &str = include_str!(
    "../../data/measured/component_maps_advisor/emachine_prius1_jpn_30kW_pm_max_torque.csv"
);

/// Grid points (rpm, Nm, eta) straight from the CSV text.
fn grid(csv: &str) -> Vec<(f64, f64, f64)> {
    csv.lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (f[0], f[1], f[2])
        })
        .collect()
}

fn check_map(
    eff: &str,
    lim: &str,
    n_speeds: usize,
    n_torques: usize,
    max_rpm: f64,
    peak_nm: f64,
    gen_at_0: f64,
) {
    let p = params_from_maps(eff, lim, &AdvisorOptions::default()).unwrap();
    assert_eq!(p["inverter"]["inverter_efficiency"], 1.0);
    assert_eq!(p["machine"]["max_speed_rpm"], max_rpm);
    assert_eq!(p["machine"]["peak_torque_Nm"], peak_nm);
    // the object is a valid parameter set of the registered component
    let mut c = plant_emachine::build(&BuildCtx { id: "em", dt: 0.01 }, &p).unwrap();
    let m = EMachine::from_json(&p).unwrap();
    let t = efficiency_table(eff).unwrap();
    assert_eq!((t.x().len(), t.y().len()), (n_speeds, n_torques));

    // P_dc = P_mech / eta(map) (motoring), P_mech * eta (generating) at every grid point inside
    // the torque limits
    let mut checked = 0;
    for (rpm, nm, eta) in grid(eff) {
        let w = rpm / RPM_PER_RAD_S;
        let lim = m.limits(w, 400.0, m.coolant_temp());
        if nm > lim.max || nm < lim.min || rpm > max_rpm {
            continue;
        }
        let op = m.operate(nm, w, 400.0);
        assert_eq!(op.torque, nm);
        let p_mech = nm * w;
        let want = if p_mech > 0.0 {
            p_mech / eta.max(0.01)
        } else {
            p_mech * eta.max(0.01)
        };
        assert!(
            (op.dc_power - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{rpm} rpm {nm} Nm: {} vs {want}",
            op.dc_power
        );
        assert_eq!(op.inverter_loss, 0.0);
        checked += 1;
    }
    assert!(
        checked > n_speeds * n_torques / 3,
        "only {checked} grid points inside the limits"
    );

    // a few points through the component interface: saturation and the generating limit
    let ctx = StepCtx {
        t: 0.0,
        dt: 0.01,
        step: 0,
    };
    let mut u = [0.0; input::COUNT];
    u[input::torque_cmd.index()] = 1.0e4;
    u[input::speed.index()] = 100.0 / RPM_PER_RAD_S;
    u[input::dc_voltage.index()] = 300.0;
    u[input::dc_voltage_limit.index()] = 300.0;
    let mut y = [0.0; output::COUNT];
    c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
    assert_eq!(y[output::torque.index()], peak_nm);
    assert!(y[output::dc_current.index()] > 0.0);
    u[input::torque_cmd.index()] = -1.0e4;
    c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
    assert_eq!(y[output::torque.index()], gen_at_0);
    assert!(y[output::dc_current.index()] < 0.0);
    c.update(&ctx, Inputs::new(&u));
}

#[test]
fn honda_49kw_map_loads_and_runs() {
    check_map(HONDA_EFF, HONDA_LIM, 18, 20, 8500.0, 274.4, -170.0);
}

#[test]
fn prius_30kw_map_loads_and_runs() {
    // one limits column: generating curve mirrored; the map's 0.95 inverter factor kept
    check_map(PRIUS_EFF, PRIUS_LIM, 11, 23, 6000.0, 305.0, -305.0);
    let m = EMachine::from_json(
        &params_from_maps(PRIUS_EFF, PRIUS_LIM, &AdvisorOptions::default()).unwrap(),
    )
    .unwrap();
    // 0-rpm fill row reproduced: at 0 rpm the map gives 0.85975, no power at zero speed
    assert_eq!(m.efficiency(100.0, 0.0), 0.85975);
    assert_eq!(m.operate(100.0, 0.0, 300.0).dc_power, 0.0);
}

#[test]
fn bad_csv_is_rejected_with_its_line() {
    let bad = HONDA_EFF.replacen("0.0,19.600,0.8776", "0.0,19.600,abc", 1);
    let e = params_from_maps(&bad, HONDA_LIM, &AdvisorOptions::default()).unwrap_err();
    assert!(e.path.starts_with("efficiency_csv:"), "{e}");
    // a missing grid point
    let bad: String = HONDA_EFF
        .lines()
        .filter(|l| !l.starts_with("500.0,19.600"))
        .map(|l| format!("{l}\n"))
        .collect();
    let e = params_from_maps(&bad, HONDA_LIM, &AdvisorOptions::default()).unwrap_err();
    assert!(e.message.contains("incomplete grid"), "{e}");
    // efficiency above 1 is caught by the component's validation
    let bad = HONDA_EFF.replacen("0.0,19.600,0.8776", "0.0,19.600,1.8776", 1);
    let e = params_from_maps(&bad, HONDA_LIM, &AdvisorOptions::default()).unwrap_err();
    assert!(e.path.starts_with("machine.efficiency.values"), "{e}");
}
