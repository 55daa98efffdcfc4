//! Tests of `emachine.map` against the reference files (SPEC 3.7, 3.8).

#![allow(clippy::unwrap_used)]

use plant_core::{BuildCtx, Inputs, Outputs, StepCtx};
use plant_emachine::ports::{input, output};
use plant_emachine::{EMachine, EMachineParams, RPM_PER_RAD_S, ZERO_CELSIUS_K};
use proptest::prelude::*;
use serde_json::{json, Value};

fn machine_json() -> Value {
    serde_json::from_str(include_str!("../../data/reference/wsu_p2/emachine.json")).unwrap()
}
fn mcu_json() -> Value {
    serde_json::from_str(include_str!("../../data/reference/wsu_p2/mcu.json")).unwrap()
}
fn params() -> Value {
    json!({"machine": machine_json(), "inverter": mcu_json()})
}
fn em() -> EMachine {
    EMachine::from_json(&params()).unwrap()
}
fn rad(rpm: f64) -> f64 {
    rpm / RPM_PER_RAD_S
}
fn c2k(c: f64) -> f64 {
    c + ZERO_CELSIUS_K
}

/// Linear interpolation on the reference curve `name` at `rpm` (independent of Table1D).
fn curve(name: &str, rpm: f64) -> f64 {
    let m = machine_json();
    let xs: Vec<f64> = serde_json::from_value(m[name]["axes"][0]["values"].clone()).unwrap();
    let ys: Vec<f64> = serde_json::from_value(m[name]["values"].clone()).unwrap();
    if rpm <= xs[0] {
        return ys[0];
    }
    for i in 1..xs.len() {
        if rpm <= xs[i] {
            let w = (rpm - xs[i - 1]) / (xs[i] - xs[i - 1]);
            return ys[i - 1] + w * (ys[i] - ys[i - 1]);
        }
    }
    *ys.last().unwrap()
}

fn expect_err(p: &Value, path_contains: &str) -> plant_core::ParamError {
    match EMachine::from_json(p) {
        Ok(_) => panic!("accepted bad parameters (expected an error at {path_contains})"),
        Err(e) => {
            assert!(
                e.path.contains(path_contains),
                "error {e} does not name {path_contains}"
            );
            e
        }
    }
}

#[test]
fn reference_loads_and_winding_starts_at_coolant() {
    let m = em();
    assert!((m.winding_temp() - c2k(65.0)).abs() < 1e-12);
    assert_eq!(m.inverter_efficiency(), 0.97);
    assert_eq!(m.rotor_inertia(), 0.07);
}

#[test]
fn command_above_curve_is_saturated() {
    let m = em();
    for &rpm in &[0.0, 1000.0, 3055.8, 5000.0, 7999.0] {
        let op = m.operate(1.0e4, rad(rpm), 360.0);
        let want = curve("peak_torque_motoring", rpm);
        assert!(
            (op.torque - want).abs() < 1e-9,
            "{rpm} rpm: {} vs {want}",
            op.torque
        );
        assert_eq!(op.torque, op.torque_max);
        let op = m.operate(-1.0e4, rad(rpm), 360.0);
        let want = curve("peak_torque_generating", rpm);
        assert!((op.torque - want).abs() < 1e-9);
        // inside the curves the command passes
        let op = m.operate(50.0, rad(rpm), 360.0);
        assert_eq!(op.torque, 50.0);
    }
    // motoring limit 0 above max speed, generating still available
    let op = m.operate(100.0, rad(8000.5), 360.0);
    assert_eq!(op.torque, 0.0);
    let op = m.operate(-50.0, rad(8100.0), 360.0);
    assert_eq!(op.torque, -50.0);
}

#[test]
fn field_weakening_at_300_v_reads_curves_at_stretched_speed() {
    let m = em();
    let k = 350.0 / 300.0;
    for &rpm in &[0.0, 1000.0, 2500.0, 3000.0, 4000.0, 6000.0] {
        let lim = m.limits(rad(rpm), 300.0, c2k(65.0));
        let want = curve("peak_torque_motoring", rpm * k);
        assert!(
            (lim.max - want).abs() < 1e-9,
            "{rpm}: {} vs {want}",
            lim.max
        );
        let want = curve("peak_torque_generating", rpm * k);
        assert!((lim.min - want).abs() < 1e-9);
        // at and above 350 V the curves hold
        for v in [350.0, 400.0] {
            let lim = m.limits(rad(rpm), v, c2k(65.0));
            assert!((lim.max - curve("peak_torque_motoring", rpm)).abs() < 1e-9);
        }
    }
    // base speed falls in proportion to the voltage: at 3000 rpm the 300 V curve is below peak
    let lim = m.limits(rad(3000.0), 300.0, c2k(65.0));
    assert!((lim.max - 174.616).abs() < 1e-9, "{}", lim.max);
    // constant-power level falls in proportion to the voltage (P(300 V) = P(350) * 300/350)
    let p300 = m.limits(rad(6000.0), 300.0, c2k(65.0)).max * rad(6000.0);
    let p350 = m.limits(rad(7000.0), 350.0, c2k(65.0)).max * rad(7000.0);
    assert!((p300 - p350 * 6.0 / 7.0).abs() < 1e-6 * p350);
    // no division by zero
    let lim = m.limits(rad(2000.0), 0.0, c2k(65.0));
    assert!(lim.max.is_finite() && lim.min.is_finite());
    assert_eq!(m.limits(0.0, 0.0, c2k(65.0)).max, 200.0);
}

#[test]
fn derating_between_130_and_145_degc() {
    let m = em();
    for &rpm in &[1000.0, 5000.0] {
        let pk = curve("peak_torque_motoring", rpm);
        let ct = curve("continuous_torque_motoring", rpm);
        let at = |c: f64| m.limits(rad(rpm), 360.0, c2k(c));
        assert!((at(100.0).max - pk).abs() < 1e-9);
        assert!((at(130.0).max - pk).abs() < 1e-9);
        assert!((at(137.5).max - 0.5 * (pk + ct)).abs() < 1e-9);
        assert!((at(133.0).max - (0.8 * pk + 0.2 * ct)).abs() < 1e-9);
        assert!((at(145.0).max - ct).abs() < 1e-9);
        assert!((at(160.0).max - ct).abs() < 1e-9);
        let gp = curve("peak_torque_generating", rpm);
        let gc = curve("continuous_torque_generating", rpm);
        assert!((at(137.5).min - 0.5 * (gp + gc)).abs() < 1e-9);
    }
}

#[test]
fn power_follows_map_and_inverter() {
    let m = em();
    // grid point of the map: 3000 rpm, 100 Nm -> 0.9553 (row 6, column 16)
    let w = rad(3000.0);
    let op = m.operate(100.0, w, 360.0);
    let p_mech = 100.0 * w;
    assert!((op.elec_power - p_mech / 0.9553).abs() < 1e-9 * p_mech);
    assert!((op.dc_power - p_mech / 0.9553 / 0.97).abs() < 1e-9 * p_mech);
    let op = m.operate(-100.0, w, 360.0);
    assert!((op.elec_power + p_mech * 0.9553).abs() < 1e-9 * p_mech);
    assert!((op.dc_power + p_mech * 0.9553 * 0.97).abs() < 1e-9 * p_mech);
    assert!(op.machine_loss > 0.0 && op.inverter_loss > 0.0);
    // zero torque or zero speed: no power
    assert_eq!(m.operate(0.0, w, 360.0).dc_power, 0.0);
    assert_eq!(m.operate(150.0, 0.0, 360.0).dc_power, 0.0);
    // U2
    assert!((EMachine::dc_current(35000.0, 350.0) - 100.0).abs() < 1e-12);
    assert_eq!(EMachine::dc_current(35000.0, 0.5), 0.0);
    assert_eq!(EMachine::dc_current(35000.0, 0.0), 0.0);
}

#[test]
fn loss_scale_scales_machine_loss() {
    let mut p = params();
    p["ext"] = json!({"loss_scale": 2.0});
    let m2 = EMachine::from_json(&p).unwrap();
    let m1 = em();
    for &(t, rpm) in &[(120.0, 2000.0), (-80.0, 4500.0)] {
        let a = m1.operate(t, rad(rpm), 360.0);
        let b = m2.operate(t, rad(rpm), 360.0);
        assert!((b.machine_loss - 2.0 * a.machine_loss).abs() < 1e-9 * a.machine_loss);
        assert_eq!(a.mech_power, b.mech_power);
    }
    p["ext"] = json!({"loss_scale": -1.0});
    expect_err(&p, "ext.loss_scale");
    p["ext"] = json!({"loss_scalez": 1.0});
    assert!(EMachine::from_json(&p).is_err());
}

#[test]
fn efficiency_floor_acts_on_map_with_zeros() {
    let mut p = params();
    p["machine"]["efficiency"] = json!({
        "axes": [{"name": "speed", "unit": "rpm", "values": [0.0, 1000.0, 8000.0]},
                 {"name": "torque", "unit": "Nm", "values": [-200.0, 0.0, 200.0]}],
        "unit": "-",
        "values": [[0.0, 0.0, 0.0], [0.9, 0.0, 0.9], [0.9, 0.0, 0.9]]
    });
    let m = EMachine::from_json(&p).unwrap();
    // reproduced, not repaired: bilinear against the zeros (500 rpm, 100 Nm -> 0.25 * 0.9)
    let w = rad(500.0);
    let e = m.efficiency(100.0, w);
    assert!((e - 0.225).abs() < 1e-12, "{e}");
    let op = m.operate(100.0, w, 360.0);
    assert!((op.elec_power - 100.0 * w / 0.225).abs() < 1e-9 * op.elec_power);
    // near the zeros the floor acts: 50 rpm, 10 Nm -> 0.05 * 0.05 * 0.9 = 0.00225 < 0.01
    let w = rad(50.0);
    assert_eq!(m.efficiency(10.0, w), 0.01);
    let op = m.operate(10.0, w, 360.0);
    assert!((op.elec_power - 10.0 * w / 0.01).abs() < 1e-9 * op.elec_power);
    let op = m.operate(-10.0, w, 360.0);
    assert!((op.elec_power + 10.0 * w * 0.01).abs() < 1e-12);
    // the reference map never reaches the floor
    assert!(em().efficiency_map().min() > 0.3);
}

#[test]
fn thermal_steady_state() {
    let mut m = em();
    // 3000 rpm, 100 Nm (eta 0.9553): loss 1470 W -> 65 + 1470 * 0.038 = 120.9 degC, below the derating
    let (t, w) = (100.0, rad(3000.0));
    let loss = m.operate(t, w, 360.0).machine_loss;
    let dt = 0.01;
    let tau = m.heat_capacity() * m.thermal_resistance();
    let n = (20.0 * tau / dt) as usize;
    for _ in 0..n {
        m.step(dt, t, w, 360.0);
    }
    let want = m.coolant_temp() + loss * m.thermal_resistance();
    assert!(
        (m.winding_temp() - want).abs() < 1e-6,
        "{} vs {want}",
        m.winding_temp()
    );
    assert!(m.winding_temp() < c2k(130.0));
    // one time constant: 1 - 1/e of the rise (forward Euler at dt << tau)
    let mut m = em();
    for _ in 0..(tau / dt).round() as usize {
        m.advance_thermal(dt, 1000.0);
    }
    let rise = 1000.0 * m.thermal_resistance();
    let got = (m.winding_temp() - m.coolant_temp()) / rise;
    assert!((got - (1.0 - (-1.0f64).exp())).abs() < 1e-3, "{got}");
}

#[test]
fn component_ports_and_outputs() {
    let c = plant_emachine::build(&BuildCtx { id: "em", dt: 0.01 }, &params()).unwrap();
    let ins = c.input_ports();
    let outs = c.output_ports();
    let names: Vec<&str> = outs.iter().map(|o| o.name.as_ref()).collect();
    assert_eq!(
        names,
        [
            "torque",
            "dc_power",
            "dc_current",
            "motor_temp",
            "machine_loss",
            "inverter_loss",
            "torque_max",
            "torque_min"
        ]
    );
    let innames: Vec<&str> = ins.iter().map(|o| o.name.as_ref()).collect();
    assert_eq!(
        innames,
        ["torque_cmd", "speed", "dc_voltage", "dc_voltage_limit"]
    );
    let ft = |name: &str| {
        outs.iter()
            .find(|o| o.name == name)
            .unwrap()
            .feedthrough
            .clone()
    };
    assert_eq!(ft("dc_current"), vec![0, 1, 2, 3]);
    assert_eq!(ft("torque"), vec![0, 1, 3]);
    assert!(ft("motor_temp").is_empty());
    assert_eq!(ft("torque_max"), vec![1, 3]);

    let mut c = c;
    let ctx = StepCtx {
        t: 0.0,
        dt: 0.01,
        step: 0,
    };
    let mut u = [0.0; input::COUNT];
    u[input::torque_cmd.index()] = 500.0;
    u[input::speed.index()] = rad(2000.0);
    u[input::dc_voltage.index()] = 340.0;
    u[input::dc_voltage_limit.index()] = 360.0;
    let mut y = [0.0; output::COUNT];
    c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
    assert_eq!(y[output::torque.index()], 200.0);
    let p_dc = y[output::dc_power.index()];
    assert!((y[output::dc_current.index()] - p_dc / 340.0).abs() < 1e-12);
    assert_eq!(y[output::motor_temp.index()], c2k(65.0));
    // dc_current follows dc_voltage only (the pack loop)
    u[input::dc_voltage.index()] = 300.0;
    let mut y2 = [0.0; output::COUNT];
    c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y2));
    assert_eq!(y2[output::dc_power.index()], p_dc);
    assert!((y2[output::dc_current.index()] - p_dc / 300.0).abs() < 1e-12);
    u[input::dc_voltage.index()] = 0.0;
    c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y2));
    assert_eq!(y2[output::dc_current.index()], 0.0);
    c.update(&ctx, Inputs::new(&u));
    c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y2));
    let loss = y[output::machine_loss.index()];
    let want = c2k(65.0) + 0.01 * loss / 6000.0;
    assert!((y2[output::motor_temp.index()] - want).abs() < 1e-12);
}

#[test]
fn bad_parameter_files_name_the_field() {
    // efficiency above 1 in the map
    let mut p = params();
    p["machine"]["efficiency"]["values"][3][4] = json!(1.2);
    let e = expect_err(&p, "machine.efficiency.values[3][4]");
    assert!(e.message.contains("1.2"), "{e}");
    // inverter efficiency above 1, floor 0
    let mut p = params();
    p["inverter"]["inverter_efficiency"] = json!(1.01);
    expect_err(&p, "inverter.inverter_efficiency");
    let mut p = params();
    p["machine"]["efficiency_floor"] = json!(0.0);
    expect_err(&p, "machine.efficiency_floor");
    // non-increasing axis
    let mut p = params();
    p["machine"]["peak_torque_motoring"]["axes"][0]["values"][5] = json!(900.0);
    let e = expect_err(&p, "machine.peak_torque_motoring");
    assert!(e.message.contains("not strictly increasing"), "{e}");
    let mut p = params();
    p["machine"]["efficiency"]["axes"][1]["values"][2] = json!(-190.0);
    expect_err(&p, "machine.efficiency");
    // missing map field
    let mut p = params();
    p["machine"].as_object_mut().unwrap().remove("efficiency");
    let e = expect_err(&p, "machine.efficiency");
    assert!(e.message.contains("missing field"), "{e}");
    let mut p = params();
    p["machine"]["thermal"]
        .as_object_mut()
        .unwrap()
        .remove("derate_end_degC");
    expect_err(&p, "machine.thermal.derate_end_degC");
    // negative heat capacity, zero resistance, derate end below start
    let mut p = params();
    p["machine"]["thermal"]["heat_capacity_J_per_K"] = json!(-6000.0);
    expect_err(&p, "machine.thermal.heat_capacity_J_per_K");
    let mut p = params();
    p["machine"]["thermal"]["thermal_resistance_K_per_W"] = json!(0.0);
    expect_err(&p, "machine.thermal.thermal_resistance_K_per_W");
    let mut p = params();
    p["machine"]["thermal"]["derate_end_degC"] = json!(130.0);
    expect_err(&p, "machine.thermal.derate_end_degC");
    // unknown field, unknown saturation string, wrong axis unit, wrong curve sign
    let mut p = params();
    p["machine"]["max_speed_krpm"] = json!(8.0);
    let e = expect_err(&p, "machine");
    assert!(e.message.contains("max_speed_krpm"), "{e}");
    let mut p = params();
    p["inverter"]["torque_command_saturation"] = json!("emachine.continuous_torque_motoring");
    expect_err(&p, "inverter.torque_command_saturation");
    let mut p = params();
    p["machine"]["peak_torque_motoring"]["axes"][0]["unit"] = json!("rad/s");
    expect_err(&p, "machine.peak_torque_motoring.axes[0].unit");
    let mut p = params();
    p["machine"]["peak_torque_generating"]["values"][2] = json!(10.0);
    expect_err(&p, "machine.peak_torque_generating.values[2]");
    // the reference files pass and deserialize into the typed structs
    let typed: EMachineParams = EMachineParams::from_json(&params()).unwrap();
    assert!(typed.machine.loss_model.is_some());
    assert_eq!(typed.ext.loss_scale, 1.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// Energy balance: sum P_dc dt == sum (P_mech + machine_loss + inverter_loss) dt, with
    /// non-negative losses, over a random torque / speed / voltage profile (the thermal state
    /// moves, so derating may act).
    #[test]
    fn energy_balance(profile in prop::collection::vec((-400.0f64..400.0, -100.0f64..9000.0, 0.0f64..420.0), 10..200),
                      loss_scale in 0.0f64..3.0) {
        let mut p = params();
        p["ext"] = json!({"loss_scale": loss_scale});
        let mut m = EMachine::from_json(&p).unwrap();
        m.set_winding_temp(c2k(125.0));
        let dt = 0.5;
        let (mut e_dc, mut e_mech, mut e_mloss, mut e_iloss, mut e_abs) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(t, rpm, v) in &profile {
            let op = m.step(dt, t, rad(rpm), v);
            prop_assert!(op.machine_loss >= 0.0 && op.inverter_loss >= 0.0);
            prop_assert!(op.torque <= op.torque_max && op.torque >= op.torque_min);
            prop_assert!((op.mech_power - op.torque * rad(rpm)).abs() <= 1e-12 * op.mech_power.abs());
            e_dc += op.dc_power * dt;
            e_mech += op.mech_power * dt;
            e_mloss += op.machine_loss * dt;
            e_iloss += op.inverter_loss * dt;
            e_abs += op.dc_power.abs() * dt;
        }
        let bal = e_mech + e_mloss + e_iloss;
        prop_assert!((e_dc - bal).abs() <= 1e-9 * e_abs.max(1.0), "{} vs {}", e_dc, bal);
    }
}
