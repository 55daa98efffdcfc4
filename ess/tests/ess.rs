//! Physics and contract tests of the battery models against the reference `ess.json`.
#![allow(clippy::unwrap_used)]

use plant_core::{find_kind, BuildCtx, Inputs, Outputs, StepCtx};
use plant_ess::{Accessory, BusState, EssParams, HvBus, Pack};
use proptest::prelude::*;
use serde_json::{json, Value};

const ESS: &str = include_str!("../../data/reference/wsu_p2/ess.json");
const ACC: &str = include_str!("../../data/reference/wsu_p2/accessories.json");
const T25: f64 = 298.15;

fn reference() -> Value {
    serde_json::from_str(ESS).unwrap()
}

fn pack_with(edit: impl FnOnce(&mut Value)) -> Pack {
    let mut v = reference();
    edit(&mut v);
    Pack::from_json(&v).unwrap()
}

fn err_with(edit: impl FnOnce(&mut Value)) -> plant_core::ParamError {
    let mut v = reference();
    edit(&mut v);
    Pack::from_json(&v).unwrap_err()
}

// ---- independent table reading (not plant-core's interpolation) ----

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn lerp1(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let x = x.clamp(xs[0], xs[xs.len() - 1]);
    for k in 0..xs.len() - 1 {
        if x <= xs[k + 1] {
            let w = (x - xs[k]) / (xs[k + 1] - xs[k]);
            return ys[k] * (1.0 - w) + ys[k + 1] * w;
        }
    }
    ys[ys.len() - 1]
}

/// Bilinear lookup of a 2-D table of the reference format, inputs clamped.
fn lookup2(t: &Value, soc: f64, temp_c: f64) -> f64 {
    let xs = floats(&t["axes"][0]["values"]);
    let ys = floats(&t["axes"][1]["values"]);
    let rows: Vec<Vec<f64>> = t["values"].as_array().unwrap().iter().map(floats).collect();
    let col: Vec<f64> = rows.iter().map(|r| lerp1(&ys, r, temp_c)).collect();
    lerp1(&xs, &col, soc)
}

fn ocv_ref(v: &Value, soc: f64) -> f64 {
    lerp1(
        &floats(&v["ocv"]["axes"][0]["values"]),
        &floats(&v["ocv"]["values"]),
        soc,
    )
}

// ---- constant-current discharge against a hand calculation ----

#[test]
fn cc_discharge_frozen_temperature_matches_hand_calculation() {
    // Temperature frozen at 25 degC (huge heat capacity): isolates B1-B4.
    let v = reference();
    let mut pack = pack_with(|v| {
        v["ext"] = json!({"heat_capacity_scale": 1e12});
    });
    let (i, dt) = (30.5, 0.01);
    let tau = lookup2(&v["r1"], 75.0, 25.0) * lookup2(&v["c1"], 75.0, 25.0);
    assert!((tau - 30.0).abs() < 1e-3);
    for k in 1..=60_000u32 {
        pack.step(dt, i, T25);
        let t = f64::from(k) * dt;
        if k % 6000 == 0 {
            let soc = 90.0 - 100.0 * i * t / (3600.0 * 30.5);
            assert!(
                (pack.soc_pct() - soc).abs() < 1e-9,
                "t {t}: soc {} vs {soc}",
                pack.soc_pct()
            );
            let r0 = lookup2(&v["r0"], soc, 25.0);
            let r1 = lookup2(&v["r1"], soc, 25.0);
            let v1 = i * r1 * (1.0 - (-t / tau).exp());
            let expect = 96.0 * (ocv_ref(&v, soc) - i * r0 - v1);
            let got = pack.terminal_voltage(i);
            // R1 varies with SOC between 90 and 80 % (until t = 360 s): the branch lags I R1 by
            // about tau I dR1/dt = 1e-4 V per cell; after 80 % it is constant and the lag decays.
            let tol = if t > 500.0 { 1e-4 } else { 0.02 };
            assert!((got - expect).abs() < tol, "t {t}: V {got} vs {expect}");
        }
    }
    assert!((pack.soc_pct() - (90.0 - 100.0 / 6.0)).abs() < 1e-9);
    assert!((pack.cell_temp_k() - T25).abs() < 1e-9);
}

#[test]
fn cc_discharge_with_temperature_rise_accounted() {
    let v = reference();
    let mut pack = Pack::from_json(&v).unwrap();
    let (i, dt, t_end) = (30.5, 0.01, 600.0);
    let n = (t_end / dt) as usize;
    for _ in 0..n {
        pack.step(dt, i, T25);
    }
    // Heat input at 25 degC, by quadrature of B5 with V1 = I R1 (1 - e^(-t/tau)).
    let tau = 30.0;
    let mut e_q = 0.0;
    let h = 0.5;
    let mut t = 0.0;
    while t < t_end {
        let tm = t + 0.5 * h;
        let soc = 90.0 - 100.0 * i * tm / (3600.0 * 30.5);
        let q = 96.0
            * (i * i * lookup2(&v["r0"], soc, 25.0)
                + i * i * lookup2(&v["r1"], soc, 25.0) * (1.0 - (-tm / tau).exp()));
        e_q += q * h;
        t += h;
    }
    // m cp dT = Q dt - hA (T - Ta) dt, with T - Ta rising about linearly: hA * dT * t / 2.
    let mcp = 110.0 * 1000.0;
    let dtemp = e_q / (mcp + 12.0 * t_end / 2.0);
    let rise = pack.cell_temp_k() - T25;
    assert!(rise > 0.8 && rise < 1.5, "rise {rise}");
    assert!(
        (rise - dtemp).abs() < 0.03 * dtemp,
        "rise {rise} vs hand {dtemp}"
    );
    // The rise lowers R0 and R1: about 0.1 V on 365 V, accounted here through the tables.
    let soc = 90.0 - 100.0 / 6.0;
    let tc = 25.0 + dtemp;
    let expect =
        96.0 * (ocv_ref(&v, soc) - i * lookup2(&v["r0"], soc, tc) - i * lookup2(&v["r1"], soc, tc));
    let at25 = 96.0
        * (ocv_ref(&v, soc) - i * lookup2(&v["r0"], soc, 25.0) - i * lookup2(&v["r1"], soc, 25.0));
    let got = pack.terminal_voltage(i);
    assert!(
        (got - expect).abs() < 0.01,
        "V {got} vs {expect} (at 25 degC {at25})"
    );
    assert!(
        got - at25 > 0.05,
        "temperature effect present: {got} vs {at25}"
    );
}

// ---- RC step response ----

fn step_response(model: &str) {
    let v = reference();
    let mut pack = pack_with(|v| {
        v["model"] = json!(model);
        v["initial_soc_pct"] = json!(70.0);
        v["initial_temp_degC"] = json!(25.0);
        v["ext"] = json!({"heat_capacity_scale": 1e12});
    });
    // SOC stays in 30..80 %, where every table is flat in SOC: R, C constant.
    let branches: Vec<(f64, f64)> = if model == "rc1" {
        vec![(lookup2(&v["r1"], 70.0, 25.0), lookup2(&v["c1"], 70.0, 25.0))]
    } else {
        let dp = &v["dual_polarization"];
        vec![
            (
                lookup2(&dp["r1"], 70.0, 25.0),
                lookup2(&dp["c1"], 70.0, 25.0),
            ),
            (
                lookup2(&dp["r2"], 70.0, 25.0),
                lookup2(&dp["c2"], 70.0, 25.0),
            ),
        ]
    };
    let (i, dt) = (10.0, 0.01);
    let checks = [1.0, 3.0, 10.0, 30.0, 60.0, 120.0];
    let mut k = 0u32;
    for &tc in &checks {
        while f64::from(k) * dt < tc - 1e-9 {
            pack.step(dt, i, T25);
            k += 1;
        }
        let t = f64::from(k) * dt;
        let got = pack.polarisation_voltages();
        for (b, &(r, c)) in branches.iter().enumerate() {
            let exact = i * r * (1.0 - (-t / (r * c)).exp());
            assert!(
                (got[b] - exact).abs() <= 1e-9 * exact,
                "{model} branch {b} t {t}: {} vs {exact}",
                got[b]
            );
        }
        if model == "rc1" {
            assert_eq!(got[1], 0.0);
        }
    }
    // Relaxation after the current stops: V(t) = V0 e^(-t/tau).
    let v0 = pack.polarisation_voltages();
    for _ in 0..3000 {
        pack.step(dt, 0.0, T25);
    }
    for (b, &(r, c)) in branches.iter().enumerate() {
        let exact = v0[b] * (-30.0 / (r * c)).exp();
        assert!((pack.polarisation_voltages()[b] - exact).abs() <= 1e-9 * exact);
    }
}

#[test]
fn rc1_step_response_is_analytic() {
    step_response("rc1");
}

#[test]
fn rc2_step_response_is_analytic() {
    step_response("rc2");
}

// ---- energy balance ----

fn energy_balance(model: &str) {
    let mut pack = pack_with(|v| {
        v["model"] = json!(model);
        v["initial_soc_pct"] = json!(70.0);
    });
    let cells = 96.0;
    let dt = 0.1;
    let profile = [
        (60.0, 600.0),
        (-40.0, 300.0),
        (0.0, 600.0),
        (100.0, 120.0),
        (0.0, 30.0),
    ];
    let (mut chem, mut term, mut joule, mut heat) = (0.0, 0.0, 0.0, 0.0);
    for &(current, dur) in &profile {
        for _ in 0..(dur / dt) as usize {
            // Rectangle rule at the state of t_k, as the model reads it.
            let c = *pack.coeffs();
            let i = current; // Np = 1
            let vb = pack.polarisation_voltages();
            chem += pack.ocv() * current * dt;
            term += pack.terminal_voltage(current) * current * dt;
            let mut p = i * i * c.r0_ohm;
            for (v, r) in vb.iter().zip(c.r_ohm) {
                if r > 0.0 {
                    p += v * v / r;
                }
            }
            joule += cells * p * dt;
            heat += pack.heat(current) * dt;
            pack.step(dt, current, T25);
        }
    }
    let stored = pack.stored_rc_energy_j();
    assert!(stored > 0.0);
    let rhs = term + joule + stored;
    assert!(
        (chem - rhs).abs() < 1e-3 * chem,
        "{model}: chemical {chem} vs terminal+heat+stored {rhs}"
    );
    // B5's Q closes the balance algebraically at every step.
    assert!((chem - term - heat).abs() < 1e-9 * chem);
    // The pack's own ledger: exact within each step.
    let l = *pack.ledger();
    let rhs_l = l.terminal_j + l.joule_j + l.rc_stored_delta_j;
    assert!((l.chemical_j - rhs_l).abs() < 1e-9 * l.chemical_j, "{l:?}");
    assert!((l.chemical_j - chem).abs() < 1e-9 * chem);
    assert!((l.rc_stored_delta_j - stored).abs() < 1e-6 * stored);
    assert!((l.terminal_j - term).abs() < 1e-3 * term);
    assert!((l.heat_b5_j - heat).abs() < 1e-9 * heat);
    // Thermal: m cp (T - T0) = heat in - heat to ambient (forward Euler, exact sum).
    let dtemp = pack.cell_temp_k() - T25;
    let mcp = pack.heat_capacity_j_per_k();
    assert!((mcp * dtemp - (l.heat_b5_j - l.heat_to_ambient_j)).abs() < 1e-6 * l.heat_b5_j);
}

#[test]
fn energy_balance_rc1() {
    energy_balance("rc1");
}

#[test]
fn energy_balance_rc2() {
    energy_balance("rc2");
}

// ---- SOC stays physical ----

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn soc_stays_in_0_100(
        segments in prop::collection::vec((-3000.0f64..3000.0, 1.0f64..20_000.0), 1..8),
        dt in 0.5f64..20.0,
        rc2 in any::<bool>(),
        eff in 0.5f64..=1.0,
        cap_scale in 0.05f64..5.0,
        soc0 in 0.0f64..=100.0,
    ) {
        let mut pack = pack_with(|v| {
            v["model"] = json!(if rc2 { "rc2" } else { "rc1" });
            v["coulombic_efficiency"] = json!(eff);
            v["initial_soc_pct"] = json!(soc0);
            v["ext"] = json!({"capacity_scale": cap_scale});
        });
        for (current, dur) in segments {
            let n = ((dur / dt) as usize).max(1);
            for _ in 0..n {
                pack.step(dt, current, T25);
                let s = pack.soc_pct();
                prop_assert!((0.0..=100.0).contains(&s), "soc {s}");
                prop_assert!(pack.terminal_voltage(current).is_finite());
                prop_assert!(pack.cell_temp_k().is_finite());
            }
        }
    }
}

// ---- parameter errors ----

#[test]
fn reference_file_loads() {
    let p = EssParams::from_json_str(ESS).unwrap();
    assert_eq!(p.cells_series, 96);
    assert!(p.dual_polarization.is_some());
    let pack = Pack::new(p).unwrap();
    assert!((pack.ocv() - 96.0 * 4.06).abs() < 1e-9);
    assert!((pack.ocv_voltage() - pack.ocv()).abs() < 1e-12);
    assert_eq!(pack.insulation_resistance_ohm(), 5e6);
}

#[test]
fn parameter_errors_name_the_path() {
    let e = err_with(|v| v["thermal"]["mass_kg"] = json!(-3.0));
    assert_eq!(e.path, "thermal.mass_kg", "{e}");
    let e = err_with(|v| v["r0"]["axes"][0]["values"][2] = json!(5.0));
    assert!(e.path.starts_with("r0"), "{e}");
    assert!(e.message.contains("not strictly increasing"), "{e}");
    let e = err_with(|v| v["dual_polarization"]["c2"]["axes"][1]["values"][1] = json!(-20.0));
    assert!(e.path.starts_with("dual_polarization.c2"), "{e}");
    let e = err_with(|v| v["foo_kg"] = json!(1.0));
    assert!(e.message.contains("foo_kg"), "{e}");
    let e = err_with(|v| v["thermal"]["bar"] = json!(1.0));
    assert!(e.path.starts_with("thermal"), "{e}");
    assert!(e.message.contains("bar"), "{e}");
    let e = err_with(|v| v["model"] = json!("rc3"));
    assert_eq!(e.path, "model", "{e}");
    let e = err_with(|v| v["initial_temp_equals_ambient"] = json!(false));
    assert_eq!(e.path, "initial_temp_equals_ambient", "{e}");
    let e = err_with(|v| v["coulombic_efficiency"] = json!(1.2));
    assert_eq!(e.path, "coulombic_efficiency", "{e}");
    let e = err_with(|v| v["cells_series"] = json!(0));
    assert_eq!(e.path, "cells_series", "{e}");
    let e = err_with(|v| v["cell_capacity_Ah"] = json!(0.0));
    assert_eq!(e.path, "cell_capacity_Ah", "{e}");
    let e = err_with(|v| v["r1"]["values"][3][2] = json!(-1e-3));
    assert_eq!(e.path, "r1.values", "{e}");
    let e = err_with(|v| v["dual_polarization"]["r2"]["values"][3][2] = json!(0.0));
    assert_eq!(e.path, "dual_polarization.r2.values", "{e}");
    let e = err_with(|v| v["ext"] = json!({"r0_scale": 0.0}));
    assert_eq!(e.path, "ext.r0_scale", "{e}");
    let e = err_with(|v| v["ext"] = json!({"tau_scal": 2.0}));
    assert!(
        e.path.starts_with("ext") && e.message.contains("tau_scal"),
        "{e}"
    );
    let e = err_with(|v| {
        v["model"] = json!("rc2");
        v.as_object_mut().unwrap().remove("dual_polarization");
    });
    assert_eq!(e.path, "dual_polarization", "{e}");
    // initial_temp_degC makes initial_temp_equals_ambient: false meaningful.
    let p = pack_with(|v| {
        v["initial_temp_equals_ambient"] = json!(false);
        v["initial_temp_degC"] = json!(-5.0);
    });
    assert!((p.cell_temp_degc() + 5.0).abs() < 1e-12);
}

// ---- B7 initial temperature ----

#[test]
fn initial_temperature_follows_ambient_or_override() {
    let mut p = Pack::from_json_str(ESS).unwrap();
    p.step(0.01, 0.0, 263.15);
    assert!(
        (p.cell_temp_k() - 263.15).abs() < 1e-9,
        "adopts the first ambient"
    );
    let mut q = Pack::from_json_str(ESS).unwrap();
    q.reset_with_ambient(273.15);
    assert!((q.cell_temp_k() - 273.15).abs() < 1e-12);
    let mut r = pack_with(|v| v["initial_temp_degC"] = json!(40.0));
    r.step(0.01, 0.0, 263.15);
    assert!(
        r.cell_temp_degc() < 40.0 && r.cell_temp_degc() > 39.99,
        "override kept, then cools"
    );
}

// ---- extensions ----

#[test]
fn ext_r0_scale_scales_the_instantaneous_drop() {
    let a = Pack::from_json_str(ESS).unwrap();
    let b = pack_with(|v| v["ext"] = json!({"r0_scale": 1.5}));
    let drop = |p: &Pack| p.terminal_voltage(0.0) - p.terminal_voltage(100.0);
    assert!((drop(&b) / drop(&a) - 1.5).abs() < 1e-12);
    assert!((drop(&a) - 96.0 * 100.0 * 0.00147).abs() < 1e-9);
}

#[test]
fn ext_capacity_r1_tau_scales() {
    let run = |ext: Value| {
        let mut p = pack_with(|v| v["ext"] = ext);
        p.set_cell_temp_k(T25);
        p.step(1.0, 50.0, T25);
        p
    };
    let a = run(json!({}));
    let cap = run(json!({"capacity_scale": 2.0}));
    assert!(((90.0 - cap.soc_pct()) / (90.0 - a.soc_pct()) - 0.5).abs() < 1e-12);
    let r1 = run(json!({"r1_scale": 2.0}));
    assert!(
        (r1.coeffs().tau_s[0] - a.coeffs().tau_s[0]).abs() < 1e-9,
        "tau kept"
    );
    assert!((r1.polarisation_voltages()[0] / a.polarisation_voltages()[0] - 2.0).abs() < 1e-6);
    let tau = run(json!({"tau_scale": 2.0}));
    assert!((tau.coeffs().tau_s[0] / a.coeffs().tau_s[0] - 2.0).abs() < 1e-12);
    assert!((tau.coeffs().r_ohm[0] - a.coeffs().r_ohm[0]).abs() < 1e-15);
    let both = run(json!({"tau_scale": 3.0, "r1_scale": 2.0}));
    assert!((both.coeffs().tau_s[0] / a.coeffs().tau_s[0] - 3.0).abs() < 1e-12);
    assert!((both.coeffs().r_ohm[0] / a.coeffs().r_ohm[0] - 2.0).abs() < 1e-12);
    // rc2: r1_scale scales both branches, tau_scale both time constants.
    let mut rc2 = pack_with(|v| {
        v["model"] = json!("rc2");
        v["ext"] = json!({"r1_scale": 2.0, "tau_scale": 0.5});
    });
    let base = pack_with(|v| v["model"] = json!("rc2"));
    for b in 0..2 {
        assert!((rc2.coeffs().r_ohm[b] / base.coeffs().r_ohm[b] - 2.0).abs() < 1e-12);
        assert!((rc2.coeffs().tau_s[b] / base.coeffs().tau_s[b] - 0.5).abs() < 1e-12);
    }
    rc2.step(1.0, 10.0, T25);
}

#[test]
fn ext_ocv_offset_is_linear_in_soc() {
    let v = reference();
    for (soc, off) in [(0.0, -0.02), (50.0, 0.015), (100.0, 0.05)] {
        let mut p = pack_with(|v| {
            v["ext"] = json!({"ocv_offset_low_V": -0.02, "ocv_offset_high_V": 0.05});
            v["initial_soc_pct"] = json!(soc);
        });
        p.set_cell_temp_k(T25);
        assert!(
            (p.cell_ocv() - ocv_ref(&v, soc) - off).abs() < 1e-12,
            "soc {soc}"
        );
    }
}

/// The OCV's temperature offset table adds its bilinear value at the cell's SOC and
/// temperature, and holds its edge values beyond its temperatures.
#[test]
fn ocv_temperature_offset_adds_at_the_cell_temperature() {
    let v = reference();
    let soc = 50.0;
    let mut p = pack_with(|v| {
        v["ocv_temperature_offset"] = json!({
            "axes": [
                {"name": "soc", "unit": "%", "values": [0.0, 100.0]},
                {"name": "cell_temp", "unit": "degC", "values": [0.0, 25.0]}
            ],
            "unit": "V",
            "values": [[-0.04, 0.0], [-0.02, 0.0]]
        });
        v["initial_soc_pct"] = json!(soc);
    });
    // At 50 % SOC the 0 degC offset is -0.03 V; linear in temperature to 0 at 25 degC.
    for (t_c, off) in [
        (25.0, 0.0),
        (12.5, -0.015),
        (0.0, -0.03),
        (-10.0, -0.03),
        (40.0, 0.0),
    ] {
        p.set_cell_temp_k(273.15 + t_c);
        let d = p.cell_ocv() - ocv_ref(&v, soc) - off;
        assert!(d.abs() < 1e-12, "{t_c} degC: off by {d}");
    }
}

#[test]
fn capacity_over_temperature_reads_the_available_soc() {
    let v = reference();
    let soc = 60.0;
    let mut p = pack_with(|v| {
        v["capacity_temperature_scale"] = json!({
            "axes": [{"name": "cell_temp", "unit": "degC", "values": [0.0, 25.0]}],
            "unit": "-",
            "values": [0.8, 1.0]
        });
        v["initial_soc_pct"] = json!(soc);
    });
    let params = p.params().clone();
    // At 0 degC 80 % of the charge is available: 40 % of the full charge is out, which is
    // half of the available 80 %; beyond the table the factor is held.
    for (t_c, f) in [
        (25.0, 1.0),
        (12.5, 0.9),
        (0.0, 0.8),
        (-20.0, 0.8),
        (40.0, 1.0),
    ] {
        p.set_cell_temp_k(273.15 + t_c);
        let avail = 100.0 - (100.0 - soc) / f;
        let d = p.cell_ocv() - ocv_ref(&v, avail);
        assert!(d.abs() < 1e-12, "{t_c} degC: off by {d}");
        // The SOC counted stays the charge SOC; a rest voltage gives it back.
        assert_eq!(p.soc_pct(), soc);
        let back = params.rest_soc_pct(p.cell_ocv(), Some(t_c)).unwrap();
        assert!((back - soc).abs() < 1e-6, "{t_c} degC: rest SOC {back}");
    }
    // Fully charged is full at every temperature.
    let mut full = pack_with(|v| {
        v["capacity_temperature_scale"] = json!({
            "axes": [{"name": "cell_temp", "unit": "degC", "values": [0.0, 25.0]}],
            "unit": "-",
            "values": [0.8, 1.0]
        });
        v["initial_soc_pct"] = json!(100.0);
    });
    full.set_cell_temp_k(273.15);
    assert!((full.cell_ocv() - ocv_ref(&v, 100.0)).abs() < 1e-12);
    // A factor that is not positive is refused with its path.
    let mut bad = v.clone();
    bad["capacity_temperature_scale"] = json!({
        "axes": [{"name": "cell_temp", "unit": "degC", "values": [0.0, 25.0]}],
        "unit": "-",
        "values": [0.0, 1.0]
    });
    let e = plant_ess::EssParams::from_json(&bad).unwrap_err();
    assert_eq!(e.path, "capacity_temperature_scale.values");
}

/// With `rate_polarization_per_C` a step at the cell current `i` drives each branch toward
/// `R asinh(x) / x i`, `x = k i / Q`, at the table's time constant; the energy ledger still
/// closes, and the extension adds to the table's `k`.
#[test]
fn rate_polarization_scales_the_branch_resistance_at_the_step_current() {
    let with_k = |k_table: Option<f64>, k_ext: f64| {
        pack_with(|v| {
            if let Some(k) = k_table {
                v["rate_polarization_per_C"] = json!({
                    "axes": [{"name": "cell_temp", "unit": "degC", "values": [25.0]}],
                    "unit": "h",
                    "values": [k]
                });
            }
            v["ext"] = json!({ "rate_polarization_per_C": k_ext });
            v["initial_temp_degC"] = json!(25.0);
            v["model"] = json!("rc2");
        })
    };
    let current = 120.0;
    let lin = with_k(None, 0.0);
    let np = lin.cells_parallel();
    let q = lin.params().cell_capacity_ah;
    let x = 0.8 * (current / np) / q;
    let g = x.asinh() / x;
    for mut p in [
        with_k(Some(0.8), 0.0),
        with_k(Some(0.5), 0.3),
        with_k(None, 0.8),
    ] {
        let mut base = lin.clone();
        let c0 = *p.coeffs();
        // One step from rest: V = g R i (1 - e^(-dt / tau)) with tau of the table.
        p.step(1.0, current, T25);
        base.step(1.0, current, T25);
        for b in 0..p.model().branches() {
            let want = g * c0.r_ohm[b] * (current / np) * (-(-1.0 / c0.tau_s[b]).exp_m1());
            let got = p.polarisation_voltages()[b];
            assert!(
                (got - want).abs() < 1e-12 * want.abs().max(1.0),
                "branch {b}: {got} vs {want}"
            );
            let lin_v = base.polarisation_voltages()[b];
            assert!(
                (got / lin_v - g).abs() < 1e-9,
                "branch {b}: ratio {}",
                got / lin_v
            );
        }
        // The ledger: chemical = terminal + joule + stored, exactly per step.
        for _ in 0..200 {
            p.step(1.0, current, T25);
        }
        let l = *p.ledger();
        let gap = l.chemical_j - l.terminal_j - l.joule_j - l.rc_stored_delta_j;
        assert!(gap.abs() < 1e-9 * l.chemical_j.abs(), "ledger gap {gap} J");
    }
    // A negative k is refused with its path.
    let mut bad = reference();
    bad["ext"] = json!({ "rate_polarization_per_C": -0.1 });
    let e = plant_ess::EssParams::from_json(&bad).unwrap_err();
    assert_eq!(e.path, "ext.rate_polarization_per_C");
}

/// `slow_polarization` adds a third branch to the 2-RC: it answers a current step with its
/// own exact exponential, counts in the terminal voltage and the ledger, and leaves the
/// model's order as it is.
#[test]
fn slow_branch_adds_a_third_rc() {
    let (r_slow, c_slow) = (0.004, 150_000.0);
    // A heat capacity so large that the cell stays at 25 degC: the tables do not move.
    let mut p = pack_with(|v| {
        v["model"] = json!("rc2");
        v["initial_temp_degC"] = json!(25.0);
        v["thermal"]["mass_kg"] = json!(1e12);
        let t = |x: f64| {
            json!({
                "axes": [
                    {"name": "soc", "unit": "%", "values": [0.0, 100.0]},
                    {"name": "cell_temp", "unit": "degC", "values": [25.0]}
                ],
                "unit": "ohm",
                "values": [[x], [x]]
            })
        };
        v["slow_polarization"] = json!({"r": t(r_slow), "c": t(c_slow)});
    });
    let mut base = pack_with(|v| {
        v["model"] = json!("rc2");
        v["initial_temp_degC"] = json!(25.0);
        v["thermal"]["mass_kg"] = json!(1e12);
    });
    assert_eq!(p.model(), plant_ess::ModelKind::Rc2);
    let current = 100.0;
    let i = current / p.cells_parallel();
    let v_base0 = base.terminal_voltage(current);
    assert_eq!(
        p.terminal_voltage(current),
        v_base0,
        "at rest the branch adds nothing"
    );
    for _ in 0..60 {
        p.step(1.0, current, T25);
        base.step(1.0, current, T25);
    }
    let tau = r_slow * c_slow;
    let want = r_slow * i * -(-60.0 / tau).exp_m1();
    let got = p.polarisation_voltages()[2];
    assert!((got - want).abs() < 1e-9 * want, "{got} vs {want}");
    // The first two branches and the SOC are those of the 2-RC alone.
    for b in 0..2 {
        assert!((p.polarisation_voltages()[b] - base.polarisation_voltages()[b]).abs() < 1e-12);
    }
    let dv = base.terminal_voltage(current) - p.terminal_voltage(current);
    assert!(
        (dv - p.cells_series() * got).abs() < 1e-9,
        "terminal drop {dv}"
    );
    let l = *p.ledger();
    let gap = l.chemical_j - l.terminal_j - l.joule_j - l.rc_stored_delta_j;
    assert!(gap.abs() < 1e-9 * l.chemical_j.abs(), "ledger gap {gap} J");
    // Setting the state clears the slow branch.
    p.set_state(50.0, [0.01, 0.02]);
    assert_eq!(p.polarisation_voltages(), [0.01, 0.02, 0.0]);
}

#[test]
fn ext_thermal_scales() {
    let run = |ext: Value, current: f64| {
        let mut p = pack_with(|v| {
            v["ext"] = ext;
            v["initial_temp_degC"] = json!(35.0);
        });
        let t0 = p.cell_temp_k();
        p.step(1.0, current, T25);
        p.cell_temp_k() - t0
    };
    // Cooling at rest: -hA (T - Ta) / (m cp) = -12 * 10 / 110000 K per s.
    let cool = run(json!({}), 0.0);
    assert!((cool + 120.0 / 110_000.0).abs() < 1e-12);
    assert!((run(json!({"heat_transfer_scale": 2.0}), 0.0) / cool - 2.0).abs() < 1e-9);
    assert!((run(json!({"heat_capacity_scale": 2.0}), 0.0) / cool - 0.5).abs() < 1e-9);
    let heat = run(json!({}), 200.0);
    assert!((run(json!({"heat_capacity_scale": 4.0}), 200.0) / heat - 0.25).abs() < 1e-9);
}

#[test]
fn coulombic_efficiency_applies_while_charging_only() {
    let run = |current: f64| {
        let mut p = pack_with(|v| {
            v["coulombic_efficiency"] = json!(0.9);
            v["initial_soc_pct"] = json!(50.0);
        });
        p.step(36.0, current, T25);
        p.soc_pct() - 50.0
    };
    assert!((run(30.5) + 1.0).abs() < 1e-12);
    assert!((run(-30.5) - 0.9).abs() < 1e-12);
}

#[test]
fn pack_scaling_series_parallel() {
    let a = pack_with(|v| v["cells_parallel"] = json!(1));
    let b = pack_with(|v| {
        v["cells_parallel"] = json!(3);
        v["cells_series"] = json!(48);
    });
    assert!((b.terminal_voltage(90.0) - 0.5 * a.terminal_voltage(30.0)).abs() < 1e-9);
    assert!((b.heat(90.0) - 1.5 * a.heat(30.0)).abs() < 1e-9);
    assert!((b.pack_r0() - 48.0 * a.r0() / 3.0).abs() < 1e-12);
}

// ---- components ----

fn ctx() -> BuildCtx<'static> {
    BuildCtx {
        id: "ess",
        dt: 0.01,
    }
}

#[test]
fn thevenin_component_contract() {
    let kind = find_kind(Pack::KIND).expect("registered");
    let mut v = reference();
    v["model"] = json!("rc2");
    let mut c = (kind.build)(&ctx(), &v).unwrap();
    let ins: Vec<_> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
    assert_eq!(ins, ["current", "ambient_temp"]);
    assert!(c.input_ports()[1].optional && c.input_ports()[1].start == 298.15);
    let outs = c.output_ports();
    let names: Vec<_> = outs.iter().map(|p| p.name.to_string()).collect();
    assert_eq!(
        names,
        [
            "voltage",
            "soc",
            "cell_temp",
            "ocv_voltage",
            "ocv",
            "heat",
            "insulation_resistance"
        ]
    );
    for p in &outs {
        let expect: &[usize] = if p.name == "voltage" || p.name == "heat" {
            &[0]
        } else {
            &[]
        };
        assert_eq!(p.feedthrough, expect, "{}", p.name);
    }
    let mut plain = Pack::from_json(&v).unwrap();
    let s = StepCtx {
        t: 0.0,
        dt: 0.01,
        step: 0,
    };
    let u = [120.0, 290.0];
    for _ in 0..500 {
        c.update(&s, Inputs::new(&u));
        plain.step(0.01, 120.0, 290.0);
    }
    let mut y = [0.0; 7];
    c.outputs(&s, Inputs::new(&u), Outputs(&mut y));
    assert_eq!(y[0], plain.terminal_voltage(120.0));
    assert_eq!(y[1], plain.soc_pct());
    assert_eq!(y[2], plain.cell_temp_k());
    let [v1, v2, _] = plain.polarisation_voltages();
    assert!((y[3] - 96.0 * (plain.cell_ocv() - v1 - v2)).abs() < 1e-9);
    assert!(v2 > 0.0);
    assert_eq!(y[4], plain.ocv());
    assert_eq!(y[5], plain.heat(120.0));
    assert_eq!(y[6], 5e6);
    let mut bad = reference();
    bad["model"] = json!("rc9");
    assert_eq!((kind.build)(&ctx(), &bad).err().unwrap().path, "model");
}

#[test]
fn hv_bus_routes_by_contactor_state() {
    let kind = find_kind(HvBus::KIND).expect("registered");
    let c = (kind.build)(&ctx(), &json!({})).unwrap();
    assert!((kind.build)(&ctx(), &json!({"foo": 1})).is_err());
    let names: Vec<_> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
    assert_eq!(
        names,
        [
            "bms_state",
            "contactors_closed",
            "precharge_current",
            "precharge_voltage",
            "pack_voltage",
            "mcu_current",
            "mcu_power",
            "accessory_current",
            "extra_current"
        ]
    );
    assert!(c.input_ports()[8].optional);
    let outs = c.output_ports();
    assert_eq!(outs[0].name, "pack_current");
    assert_eq!(outs[0].feedthrough, vec![0, 1, 2, 3, 4, 5, 6, 7, 8]);
    assert_eq!(outs[2].name, "mcu_dc_current");
    assert_eq!(outs[1].name, "bus_voltage");
    let mut ft = outs[1].feedthrough.clone();
    ft.sort_unstable();
    assert_eq!(ft, vec![0, 1, 3, 4]);
    let s = StepCtx {
        t: 0.0,
        dt: 0.01,
        step: 0,
    };
    let eval = |state: f64, closed: f64| {
        let u = [state, closed, 1.5, 200.0, 380.0, 100.0, 0.0, 3.0, 2.0];
        let mut y = [0.0; 3];
        c.outputs(&s, Inputs::new(&u), Outputs(&mut y));
        [y[0], y[1]]
    };
    // A DC power instead of a current: I = P / V_bus (U2).
    let u = [2.0, 1.0, 0.0, 0.0, 380.0, 0.0, 38000.0, 3.0, 0.0];
    let mut y = [0.0; 3];
    c.outputs(&s, Inputs::new(&u), Outputs(&mut y));
    assert!(
        (y[2] - 100.0).abs() < 1e-12 && (y[0] - 103.0).abs() < 1e-12,
        "{y:?}"
    );
    assert_eq!(eval(2.0, 1.0), [105.0, 380.0]);
    assert_eq!(
        eval(3.0, 1.0),
        [105.0, 380.0],
        "opening delay: still closed"
    );
    assert_eq!(eval(2.0, 0.0), [105.0, 380.0]);
    assert_eq!(eval(1.0, 0.0), [1.5, 200.0]);
    assert_eq!(eval(0.0, 0.0), [0.0, 0.0]);
    assert_eq!(eval(3.0, 0.0), [0.0, 0.0]);
    assert_eq!(HvBus::state(1.0, false), BusState::Precharge);
}

#[test]
fn accessory_current() {
    let kind = find_kind(Accessory::KIND).expect("registered");
    let mut v: Value = serde_json::from_str(ACC).unwrap();
    let c = (kind.build)(&ctx(), &v).unwrap();
    // A constant current depends on the enable flag only, not on the bus voltage.
    assert_eq!(c.output_ports()[0].feedthrough, vec![0]);
    let s = StepCtx {
        t: 0.0,
        dt: 0.01,
        step: 0,
    };
    let eval = |c: &dyn plant_core::Component, en: f64, vb: f64| {
        let mut y = [0.0];
        c.outputs(&s, Inputs::new(&[en, vb]), Outputs(&mut y));
        y[0]
    };
    assert_eq!(eval(c.as_ref(), 1.0, 350.0), 3.0);
    assert_eq!(eval(c.as_ref(), 0.0, 350.0), 0.0);
    v["ext"] = json!({"extra_power_W": 700.0});
    let c2 = (kind.build)(&ctx(), &v).unwrap();
    assert_eq!(c2.output_ports()[0].feedthrough, vec![0, 1]);
    assert!((eval(c2.as_ref(), 1.0, 350.0) - 5.0).abs() < 1e-12);
    assert_eq!(eval(c2.as_ref(), 1.0, 0.5), 3.0, "no power term below 1 V");
    assert_eq!(eval(c2.as_ref(), 0.0, 350.0), 0.0);
    let mut bad = v.clone();
    bad["hv_current_A"] = json!(-1.0);
    assert_eq!(
        (kind.build)(&ctx(), &bad).err().unwrap().path,
        "hv_current_A"
    );
    let mut bad = v.clone();
    bad["dcdc_efficiency"] = json!(1.5);
    assert_eq!(
        (kind.build)(&ctx(), &bad).err().unwrap().path,
        "dcdc_efficiency"
    );
    let mut bad = v;
    bad["ext"] = json!({"extra_power": 1.0});
    assert!((kind.build)(&ctx(), &bad).is_err());
    let a = Accessory::from_json(&serde_json::from_str(ACC).unwrap()).unwrap();
    assert_eq!(a.current(true, 0.0), 3.0);
}

#[test]
fn b8_current_for_power() {
    let mut pack = Pack::from_json_str(ESS).unwrap();
    pack.step(10.0, 80.0, T25); // some polarisation
    let acc = 3.0;
    for p in [0.0, 50e3, -30e3, 120e3] {
        let s = pack.current_for_power(p, acc);
        assert!(!s.limited);
        let v = pack.terminal_voltage(s.current_a);
        assert!((s.voltage_v - v).abs() < 1e-9);
        assert!(
            (v * (s.current_a - acc) - p).abs() < 1e-6 * (1.0 + p.abs()),
            "P {p}"
        );
        // The smaller root: the other one is beyond the vertex.
        assert!(s.current_a < pack.ocv_voltage() / (2.0 * pack.pack_r0()));
    }
    let s = pack.current_for_power(1e8, acc);
    assert!(s.limited);
    let pmax = |i: f64| pack.terminal_voltage(i) * (i - acc);
    assert!(
        pmax(s.current_a) >= pmax(s.current_a * 0.99)
            && pmax(s.current_a) >= pmax(s.current_a * 1.01)
    );
}

#[test]
fn kinds_keep_their_topology_names() {
    // Topology files name these kinds: the constants are part of the file format.
    assert_eq!(Pack::KIND, "ess.thevenin");
    assert_eq!(HvBus::KIND, "ess.hv_bus");
    assert_eq!(Accessory::KIND, "ess.accessory");
}
