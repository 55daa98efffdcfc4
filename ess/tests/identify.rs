//! Tests of `plant_ess::identify`: recovery of known parameters from synthetic HPPC logs,
//! plausibility on the measured Panasonic 18650PF HPPC (Kollmeyer 2018,
//! doi:10.17632/wykht8y7tg.1, CC BY 4.0), output format, and errors.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use std::io::Read;

use plant_core::{Table1D, Table2D};
use plant_ess::identify::{identify, CellTest, IdentifyError, IdentifyOptions};
use plant_ess::ModelKind;

// ------------------------------------------------------------------------------------------
// Synthetic HPPC generator

/// Known cell: linear OCV 3.4 V at 0 % .. 4.1 V at 100 %, constant R0 and RC branches.
struct Truth {
    cap: f64,
    r0: f64,
    r: Vec<f64>,
    tau: Vec<f64>,
    /// Rate polarisation `k`, h: the branch resistances times asinh(x) / x, x = k |i| / cap.
    k_per_c: f64,
}

fn ocv(soc: f64) -> f64 {
    3.4 + 0.007 * soc
}

/// HPPC: at SOC 90, 70, 50, 30: rest, pulses of 1, 3, 6 A for 10 s each with 600 s rests,
/// then a 1 A discharge to the next SOC step, 0.1 s sampling in pulses and the first 30 s
/// after them, 1 s otherwise. Current + = discharge.
fn synth(tr: &Truth) -> CellTest {
    let mut c = CellTest {
        ah: Some(Vec::new()),
        ..Default::default()
    };
    let (mut t, mut soc) = (0.0_f64, 100.0_f64);
    let mut vb = vec![0.0; tr.r.len()];
    let mut ah = 0.0;
    let mut i_prev = 0.0;
    let push = |c: &mut CellTest, t: f64, i: f64, soc: f64, vb: &[f64], ah: f64| {
        c.time_s.push(t);
        c.current_a.push(i);
        c.voltage_v
            .push(ocv(soc) - tr.r0 * i - vb.iter().sum::<f64>());
        c.temp_c.push(25.0);
        c.ah.as_mut().unwrap().push(-ah);
    };
    push(&mut c, t, 0.0, soc, &vb, ah);
    let run = |c: &mut CellTest,
               i: f64,
               dur: f64,
               dt_fast: f64,
               fast_for: f64,
               t: &mut f64,
               soc: &mut f64,
               vb: &mut Vec<f64>,
               ah: &mut f64,
               i_prev: &mut f64| {
        let t_end = *t + dur;
        let t0 = *t;
        while *t < t_end - 1e-9 {
            let dt = if *t - t0 < fast_for { dt_fast } else { 1.0 }.min(t_end - *t);
            *t += dt;
            let im = 0.5 * (i + *i_prev);
            let g = plant_ess::cell::rate_factor(tr.k_per_c * im / tr.cap);
            for j in 0..vb.len() {
                let a = (-dt / tr.tau[j]).exp();
                vb[j] = vb[j] * a + g * tr.r[j] * im * (1.0 - a);
            }
            *soc -= 100.0 * im * dt / 3600.0 / tr.cap;
            *ah += im * dt / 3600.0;
            *i_prev = i;
            push(c, *t, i, *soc, vb, *ah);
        }
    };
    run(
        &mut c,
        0.0,
        600.0,
        1.0,
        0.0,
        &mut t,
        &mut soc,
        &mut vb,
        &mut ah,
        &mut i_prev,
    );
    // SOC steps 100, 80, 60, 40 % (pulses at ~100 .. ~40 %).
    for _step in 0..4 {
        for amps in [1.0, 3.0, 6.0] {
            run(
                &mut c,
                amps,
                10.0,
                0.1,
                10.0,
                &mut t,
                &mut soc,
                &mut vb,
                &mut ah,
                &mut i_prev,
            );
            run(
                &mut c,
                0.0,
                600.0,
                0.1,
                30.0,
                &mut t,
                &mut soc,
                &mut vb,
                &mut ah,
                &mut i_prev,
            );
        }
        // 1 A discharge by 20 % of capacity, then rest.
        run(
            &mut c,
            1.0,
            0.2 * tr.cap * 3600.0,
            1.0,
            0.0,
            &mut t,
            &mut soc,
            &mut vb,
            &mut ah,
            &mut i_prev,
        );
        run(
            &mut c,
            0.0,
            1800.0,
            1.0,
            0.0,
            &mut t,
            &mut soc,
            &mut vb,
            &mut ah,
            &mut i_prev,
        );
    }
    c
}

fn within(x: f64, truth: f64, rel: f64) -> bool {
    (x - truth).abs() <= rel * truth.abs()
}

#[test]
fn synthetic_rc1_recovered() {
    let tr = Truth {
        cap: 2.0,
        r0: 0.020,
        r: vec![0.015],
        tau: vec![20.0],
        k_per_c: 0.0,
    };
    let log = synth(&tr);
    let opts = IdentifyOptions {
        capacity_ah: Some(tr.cap),
        ..Default::default()
    };
    let id = identify(&[log], None, &opts).unwrap();
    let t = &id.report.temperatures[0];
    assert!(t.points.len() >= 4, "{} SOC points", t.points.len());
    for p in &t.points {
        assert!(
            within(p.r0_ohm, tr.r0, 0.02),
            "R0 {} at {} %",
            p.r0_ohm,
            p.soc_pct
        );
        assert!(
            within(p.r1_ohm, tr.r[0], 0.10),
            "R1 {} at {} %",
            p.r1_ohm,
            p.soc_pct
        );
        assert!(
            within(p.tau1_s, tr.tau[0], 0.10),
            "tau1 {} at {} %",
            p.tau1_s,
            p.soc_pct
        );
        assert!(p.rmse_rc1_mv < 1.0, "rmse {}", p.rmse_rc1_mv);
    }
    assert_eq!(
        t.rate_polarization_per_c, 0.0,
        "linear branches: no rate term"
    );
    assert!(id.params.get("rate_polarization_per_C").is_none());
}

/// A slow third branch: the option needs the 2-RC; with it, the 3-RC fit over each pulse's
/// rest writes `slow_polarization`. A 10 s pulse charges a branch of minutes by about `Q / C`
/// and barely toward `R i`: what the pulses determine is that response, while the branch's
/// resistance and time constant come out only within a factor of two (at single SOC points
/// more), which is why a slow branch from such a test over-predicts a long discharge.
#[test]
fn synthetic_slow_branch_recovered() {
    let tr = Truth {
        cap: 2.0,
        r0: 0.020,
        r: vec![0.010, 0.015, 0.012],
        tau: vec![2.0, 40.0, 300.0],
        k_per_c: 0.0,
    };
    let log = synth(&tr);
    let opts = IdentifyOptions {
        capacity_ah: Some(tr.cap),
        slow_polarization: true,
        ..Default::default()
    };
    assert!(matches!(
        identify(std::slice::from_ref(&log), None, &opts),
        Err(IdentifyError::Option(_))
    ));
    let opts = IdentifyOptions {
        order: ModelKind::Rc2,
        ..opts
    };
    let id = identify(&[log], None, &opts).unwrap();
    let pts = &id.report.temperatures[0].points;
    for p in pts {
        assert!(within(p.dp_r1_ohm, tr.r[0], 0.1), "R1 {}", p.dp_r1_ohm);
        assert!(within(p.dp_r2_ohm, tr.r[1], 0.15), "R2 {}", p.dp_r2_ohm);
    }
    // What a 10 s pulse sees of the slow branch: R (1 - e^(-10 / tau)), over the SOC points.
    let mut seen: Vec<f64> = pts
        .iter()
        .map(|p| p.slow_r_ohm * -(-10.0 / p.slow_tau_s).exp_m1())
        .collect();
    seen.sort_by(f64::total_cmp);
    let median = seen[seen.len() / 2];
    let truth = tr.r[2] * -(-10.0 / tr.tau[2]).exp_m1();
    assert!(
        within(median, truth, 0.15),
        "slow branch in a pulse {median} vs {truth} ohm"
    );
    let mut taus: Vec<f64> = pts.iter().map(|p| p.slow_tau_s).collect();
    taus.sort_by(f64::total_cmp);
    let tau = taus[taus.len() / 2];
    assert!(
        (0.5 * tr.tau[2]..2.0 * tr.tau[2]).contains(&tau),
        "slow tau {tau}"
    );
    let ess = plant_ess::EssParams::from_json(&id.params).expect("a valid ess file");
    assert!(ess.slow_polarization.is_some());
}

/// Pulses of 1, 3 and 6 A (0.5-3 C) through a branch whose resistance falls with the current
/// as asinh(x) / x: identify finds `k` and writes the small-current resistance in the table.
#[test]
fn synthetic_rate_polarization_recovered() {
    let tr = Truth {
        cap: 2.0,
        r0: 0.020,
        r: vec![0.030],
        tau: vec![20.0],
        k_per_c: 1.0,
    };
    let log = synth(&tr);
    let opts = IdentifyOptions {
        capacity_ah: Some(tr.cap),
        ..Default::default()
    };
    let id = identify(std::slice::from_ref(&log), None, &opts).unwrap();
    let t = &id.report.temperatures[0];
    assert!(
        within(t.rate_polarization_per_c, tr.k_per_c, 0.15),
        "k {} h",
        t.rate_polarization_per_c
    );
    let k: Table1D = serde_json::from_value(id.params["rate_polarization_per_C"].clone()).unwrap();
    assert_eq!(k.eval(25.0), t.rate_polarization_per_c);
    for p in &t.points {
        assert!(
            within(p.r1_ohm, tr.r[0], 0.10),
            "small-current R1 {} at {} %",
            p.r1_ohm,
            p.soc_pct
        );
    }
    // Without the option the table carries the pulses' median resistance, well below.
    let lin = identify(
        &[log],
        None,
        &IdentifyOptions {
            rate_polarization: false,
            ..opts
        },
    )
    .unwrap();
    assert!(lin.params.get("rate_polarization_per_C").is_none());
    let r_lin = lin.report.temperatures[0].points[1].r1_ohm;
    assert!(r_lin < 0.9 * tr.r[0], "linear R1 {r_lin}");
    plant_ess::EssParams::from_json(&id.params).expect("a valid ess file");
}

#[test]
fn synthetic_rc2_recovered() {
    let tr = Truth {
        cap: 2.0,
        r0: 0.020,
        r: vec![0.010, 0.015],
        tau: vec![2.0, 60.0],
        k_per_c: 0.0,
    };
    let log = synth(&tr);
    let opts = IdentifyOptions {
        capacity_ah: Some(tr.cap),
        order: ModelKind::Rc2,
        ..Default::default()
    };
    let id = identify(&[log], None, &opts).unwrap();
    assert_eq!(id.params["model"], "rc2");
    for p in &id.report.temperatures[0].points {
        assert!(
            within(p.r0_ohm, tr.r0, 0.02),
            "R0 {} at {} %",
            p.r0_ohm,
            p.soc_pct
        );
        assert!(
            within(p.dp_r1_ohm, tr.r[0], 0.10),
            "R1 {} at {} %",
            p.dp_r1_ohm,
            p.soc_pct
        );
        assert!(
            within(p.dp_tau1_s, tr.tau[0], 0.10),
            "tau1 {} at {} %",
            p.dp_tau1_s,
            p.soc_pct
        );
        assert!(
            within(p.dp_r2_ohm, tr.r[1], 0.10),
            "R2 {} at {} %",
            p.dp_r2_ohm,
            p.soc_pct
        );
        assert!(
            within(p.dp_tau2_s, tr.tau[1], 0.10),
            "tau2 {} at {} %",
            p.dp_tau2_s,
            p.soc_pct
        );
    }
    // The tables carry the values (constant truth -> every cell of the table).
    let r2: Table2D = serde_json::from_value(id.params["dual_polarization"]["r2"].clone()).unwrap();
    assert!(within(r2.eval(50.0, 25.0), tr.r[1], 0.10));
}

/// The cell temperature of a synthetic log: the lumped model `m cp dT/dt = i (OCV - v) -
/// hA (T - 25 degC)` stepped exactly over the log's samples, the SOC from its amp-hour counter.
fn with_thermal(mut c: CellTest, cap: f64, mcp: f64, ha: f64) -> CellTest {
    let mut t = 25.0;
    c.temp_c[0] = t;
    for k in 1..c.time_s.len() {
        let dt = c.time_s[k] - c.time_s[k - 1];
        let soc = 100.0 + 100.0 * c.ah.as_ref().unwrap()[k] / cap;
        let q = c.current_a[k] * (ocv(soc) - c.voltage_v[k]);
        let tinf = 25.0 + q / ha;
        t = tinf + (t - tinf) * (-dt * ha / mcp).exp();
        c.temp_c[k] = t;
    }
    c.ambient_c = Some(vec![25.0; c.time_s.len()]);
    c
}

/// The heat capacity and the heat transfer of the lumped thermal model are both recovered
/// from the cell temperature of an HPPC log (heat from the pulses, cooling in the rests), and
/// the parameter file carries the heat capacity at its mass.
#[test]
fn synthetic_thermal_recovered() {
    let tr = Truth {
        cap: 2.0,
        r0: 0.060,
        r: vec![0.040],
        tau: vec![20.0],
        k_per_c: 0.0,
    };
    let (mcp, ha) = (15.0, 0.03);
    let log = with_thermal(synth(&tr), tr.cap, mcp, ha);
    let rise = log.temp_c.iter().fold(f64::MIN, |m, t| m.max(*t)) - 25.0;
    assert!(rise > 1.0, "the pulses heat the cell: {rise} K");
    let mut opts = IdentifyOptions {
        capacity_ah: Some(tr.cap),
        ..Default::default()
    };
    opts.thermal.fit_mcp = true;
    let id = identify(&[log], None, &opts).unwrap();
    let r = &id.report;
    assert!(
        within(r.heat_capacity_j_per_k, mcp, 0.05),
        "m cp {}",
        r.heat_capacity_j_per_k
    );
    assert!(within(r.ha_w_per_k, ha, 0.05), "hA {}", r.ha_w_per_k);
    let th = &id.params["thermal"];
    let written =
        th["mass_kg"].as_f64().unwrap() * th["specific_heat_J_per_kg_K"].as_f64().unwrap();
    assert!(within(written, mcp, 0.06), "written m cp {written}");
    // Without fit_mcp the heat capacity stays the default's.
    let mut fixed = opts.clone();
    fixed.thermal.fit_mcp = false;
    let log = with_thermal(synth(&tr), tr.cap, mcp, ha);
    let id = identify(&[log], None, &fixed).unwrap();
    let d = fixed.thermal.mass_kg * fixed.thermal.specific_heat_j_per_kg_k;
    assert!((id.report.heat_capacity_j_per_k - d).abs() < 1e-9);
}

/// HPPC logs at two temperatures whose relaxed voltages differ by a known amount: the
/// parameter file carries the OCV's offset over (SOC, temperature), 0 at the reference (the
/// log nearest 25 degC) and the known shift at the other, and it parses as an `ess` file.
#[test]
fn synthetic_ocv_over_temperature() {
    let tr = Truth {
        cap: 2.0,
        r0: 0.020,
        r: vec![0.015],
        tau: vec![20.0],
        k_per_c: 0.0,
    };
    let shift = -0.025;
    let warm = synth(&tr);
    let mut cold = synth(&tr);
    cold.voltage_v.iter_mut().for_each(|v| *v += shift);
    cold.temp_c.iter_mut().for_each(|t| *t = 5.0);
    let opts = IdentifyOptions {
        capacity_ah: Some(tr.cap),
        ..Default::default()
    };
    let id = identify(std::slice::from_ref(&warm), None, &opts).unwrap();
    assert!(
        id.params.get("ocv_temperature_offset").is_none(),
        "one temperature: no offset"
    );
    let id = identify(&[warm, cold], None, &opts).unwrap();
    let off: Table2D = serde_json::from_value(id.params["ocv_temperature_offset"].clone()).unwrap();
    for soc in [45.0, 60.0, 80.0] {
        assert!(off.eval(soc, 25.0).abs() < 1e-6, "0 at the reference");
        let d = off.eval(soc, 5.0);
        assert!((d - shift).abs() < 0.002, "offset {d} V at {soc} %");
        // Halfway between the two temperatures: half the shift.
        assert!((off.eval(soc, 15.0) - 0.5 * shift).abs() < 0.002);
    }
    plant_ess::EssParams::from_json(&id.params).expect("a valid ess file");
}

#[test]
fn synthetic_soc_without_counter_and_ocv_from_rests() {
    // No amp-hour counter, no gaps: SOC from the integrated current; OCV from the rests.
    let tr = Truth {
        cap: 2.0,
        r0: 0.020,
        r: vec![0.015],
        tau: vec![20.0],
        k_per_c: 0.0,
    };
    let mut log = synth(&tr);
    log.ah = None;
    let opts = IdentifyOptions {
        capacity_ah: Some(tr.cap),
        ..Default::default()
    };
    let id = identify(&[log], None, &opts).unwrap();
    let o: Table1D = serde_json::from_value(id.params["ocv"].clone()).unwrap();
    for s in [30.0, 50.0, 70.0, 90.0] {
        assert!(
            (o.eval(s) - ocv(s)).abs() < 0.005,
            "OCV {} vs {} at {s} %",
            o.eval(s),
            ocv(s)
        );
    }
    assert_eq!(id.report.ocv_method, "hppc_rest");
}

// ------------------------------------------------------------------------------------------
// Measured data

const DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../data/measured/battery_panasonic_18650pf/"
);

/// Reads a Panasonic CSV; its current is negative = discharge, negated here.
fn read(name: &str) -> CellTest {
    let f = std::fs::File::open(format!("{DIR}{name}")).unwrap();
    let mut text = String::new();
    if name.ends_with(".gz") {
        flate2::read::GzDecoder::new(f)
            .read_to_string(&mut text)
            .unwrap();
    } else {
        std::io::BufReader::new(f)
            .read_to_string(&mut text)
            .unwrap();
    }
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let mut c = CellTest {
        ah: Some(Vec::new()),
        ..Default::default()
    };
    for rec in r.records() {
        let rec = rec.unwrap();
        let g = |k: usize| rec[k].parse::<f64>().unwrap();
        c.time_s.push(g(0));
        c.voltage_v.push(g(1));
        c.current_a.push(-g(2));
        c.ah.as_mut().unwrap().push(g(3));
        c.temp_c.push(g(5));
    }
    c
}

fn check_axis(v: &serde_json::Value) {
    for a in v["axes"].as_array().unwrap() {
        let xs: Vec<f64> = a["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(
            xs.windows(2).all(|w| w[1] > w[0]),
            "axis {} not increasing",
            a["name"]
        );
    }
}

#[test]
fn panasonic_25c_plausible_and_valid_format() {
    let hppc = read("pan18650pf_25C_hppc.csv.gz");
    let c20 = read("pan18650pf_25C_c20_ocv.csv");
    let id = identify(&[hppc], Some(&c20), &IdentifyOptions::default()).unwrap();
    let rep = &id.report;
    assert!(
        (2.8..3.1).contains(&rep.capacity_ah),
        "capacity {}",
        rep.capacity_ah
    );
    let t = &rep.temperatures[0];
    assert!(t.soc_source.contains("counter"), "{}", t.soc_source);
    assert!((20.0..30.0).contains(&t.temp_c));
    // The point nearest 50 % SOC.
    let p = t
        .points
        .iter()
        .min_by(|a, b| {
            (a.soc_pct - 50.0)
                .abs()
                .total_cmp(&(b.soc_pct - 50.0).abs())
        })
        .unwrap();
    assert!(
        (0.015..0.040).contains(&p.r0_ohm),
        "R0 at 50 %: {}",
        p.r0_ohm
    );
    assert!(
        (1.0..100.0).contains(&p.tau1_s),
        "tau1 at 50 %: {}",
        p.tau1_s
    );
    assert!(p.n_pulses >= 4);
    // Format: every table deserializes and has increasing axes.
    let prm = &id.params;
    assert_eq!(prm["cells_series"], 1);
    assert_eq!(prm["cells_parallel"], 1);
    assert_eq!(prm["model"], "rc1");
    let o: Table1D = serde_json::from_value(prm["ocv"].clone()).unwrap();
    check_axis(&prm["ocv"]);
    assert!(o.y().windows(2).all(|w| w[1] > w[0]), "OCV not increasing");
    assert!((3.0..3.6).contains(&o.eval(10.0)) && (4.1..4.25).contains(&o.eval(100.0)));
    for key in ["r0", "r1", "c1"] {
        let tb: Table2D = serde_json::from_value(prm[key].clone()).unwrap();
        check_axis(&prm[key]);
        assert!(tb.values().iter().all(|v| *v > 0.0), "{key}");
        assert_eq!(tb.axis_names(), ["soc", "cell_temp"]);
    }
    // The rc1 file carries the 1-RC's fitted R0, so no 2-RC tables (they belong with the
    // edge R0); the rc2 file has them.
    assert!(prm.get("dual_polarization").is_none());
    let hppc = read("pan18650pf_25C_hppc.csv.gz");
    let opts2 = IdentifyOptions {
        order: ModelKind::Rc2,
        ..Default::default()
    };
    let prm2 = identify(&[hppc], Some(&c20), &opts2).unwrap().params;
    assert_eq!(prm2["model"], "rc2");
    for key in ["r1", "c1", "r2", "c2"] {
        let tb: Table2D = serde_json::from_value(prm2["dual_polarization"][key].clone()).unwrap();
        check_axis(&prm2["dual_polarization"][key]);
        assert!(
            tb.values().iter().all(|v| *v > 0.0),
            "dual_polarization.{key}"
        );
    }
    for key in [
        "mass_kg",
        "specific_heat_J_per_kg_K",
        "heat_transfer_to_ambient_W_per_K",
    ] {
        assert!(prm["thermal"][key].as_f64().unwrap() > 0.0, "thermal.{key}");
    }
    // Same top-level keys as the reference ess.json (plus "model").
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../data/reference/wsu_p2/ess.json"
        ))
        .unwrap(),
    )
    .unwrap();
    for k in reference.as_object().unwrap().keys() {
        assert!(prm2.get(k).is_some(), "rc2: missing key {k}");
        assert!(
            prm.get(k).is_some() || k == "dual_polarization",
            "rc1: missing key {k}"
        );
    }
}

#[test]
fn panasonic_25c_rc1_fits_pulse_and_relaxation() {
    // The 1-RC (R0, R1, tau1 fitted on each 10 s pulse and its 600 s relaxation) must follow
    // the slow polarisation as well as the pulse: the per-pulse RMSE stays a few mV above
    // 20 % SOC, R0 exceeds the edge value (it takes the sub-second charge-transfer part) and
    // tau1 lies in the 10-100 s range.
    let hppc = read("pan18650pf_25C_hppc.csv.gz");
    let c20 = read("pan18650pf_25C_c20_ocv.csv");
    let id = identify(&[hppc], Some(&c20), &IdentifyOptions::default()).unwrap();
    let t = &id.report.temperatures[0];
    let pts: Vec<_> = t.points.iter().filter(|p| p.soc_pct >= 20.0).collect();
    assert!(pts.len() >= 10, "{} points above 20 %", pts.len());
    let mut rmse: Vec<f64> = pts.iter().map(|p| p.rmse_rc1_mv).collect();
    rmse.sort_by(|a, b| a.total_cmp(b));
    let med = rmse[rmse.len() / 2];
    assert!(med < 6.0, "median 1-RC pulse RMSE {med} mV");
    assert!(rmse[rmse.len() - 1] < 8.0, "largest 1-RC RMSE {rmse:?}");
    for p in &pts {
        assert!(
            p.rc1_r0_ohm > p.r0_ohm,
            "R0 {} vs edge {}",
            p.rc1_r0_ohm,
            p.r0_ohm
        );
        assert!(
            (10.0..100.0).contains(&p.tau1_s),
            "tau1 {} at {} %",
            p.tau1_s,
            p.soc_pct
        );
    }
    let r0: Table2D = serde_json::from_value(id.params["r0"].clone()).unwrap();
    assert!(
        r0.eval(50.0, 25.0) > 0.025,
        "rc1 file R0 {}",
        r0.eval(50.0, 25.0)
    );
}

// ------------------------------------------------------------------------------------------
// Errors

#[test]
fn errors_are_reported() {
    assert_eq!(
        identify(&[], None, &IdentifyOptions::default()).unwrap_err(),
        IdentifyError::NoHppc
    );
    let tr = Truth {
        cap: 2.0,
        r0: 0.02,
        r: vec![0.015],
        tau: vec![20.0],
        k_per_c: 0.0,
    };
    let good = synth(&tr);
    let mut back = good.clone();
    back.time_s[100] = back.time_s[98];
    assert!(matches!(
        identify(&[back], None, &IdentifyOptions::default()),
        Err(IdentifyError::NonIncreasingTime { index: 100, .. })
    ));
    let mut short = good.clone();
    short.voltage_v.pop();
    assert!(matches!(
        identify(&[short], None, &IdentifyOptions::default()),
        Err(IdentifyError::Length { .. })
    ));
    // Constant current: no rest at all.
    let n = 2000;
    let busy = CellTest {
        time_s: (0..n).map(|k| k as f64).collect(),
        current_a: vec![1.0; n],
        voltage_v: vec![3.7; n],
        temp_c: vec![25.0; n],
        ..Default::default()
    };
    let e = identify(
        &[busy],
        None,
        &IdentifyOptions {
            capacity_ah: Some(2.0),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, IdentifyError::NoRest { .. }), "{e}");
    // A single pulse: not enough.
    let mut one = good.clone();
    let cut = one.time_s.iter().position(|t| *t > 1250.0).unwrap();
    for v in [
        &mut one.time_s,
        &mut one.current_a,
        &mut one.voltage_v,
        &mut one.temp_c,
    ] {
        v.truncate(cut);
    }
    one.ah.as_mut().unwrap().truncate(cut);
    let e = identify(
        &[one],
        None,
        &IdentifyOptions {
            capacity_ah: Some(2.0),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, IdentifyError::NotEnoughPulses { found: 1, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("usable pulses"));
}

/// A C/20 discharge (from full) of the `Truth` cell, sampled every 60 s, cut at `to_soc` %.
fn slow_discharge(tr: &Truth, to_soc: f64) -> CellTest {
    let mut c = CellTest::default();
    let i = tr.cap / 20.0;
    let (mut t, mut soc) = (0.0_f64, 100.0_f64);
    while soc > to_soc {
        c.time_s.push(t);
        c.current_a.push(if t == 0.0 { 0.0 } else { i });
        c.voltage_v.push(
            ocv(soc)
                - if t == 0.0 {
                    0.0
                } else {
                    (tr.r0 + tr.r.iter().sum::<f64>()) * i
                },
        );
        c.temp_c.push(25.0);
        t += 60.0;
        soc -= 100.0 * i * 60.0 / 3600.0 / tr.cap;
    }
    c
}

#[test]
fn truncated_ocv_test_is_refused() {
    let tr = Truth {
        cap: 2.0,
        r0: 0.020,
        r: vec![0.015],
        tau: vec![20.0],
        k_per_c: 0.0,
    };
    let hppc = synth(&tr);
    // The HPPC discharges to about 20 % SOC: an OCV test cut at 75 % discharges far less.
    let e = identify(
        std::slice::from_ref(&hppc),
        Some(&slow_discharge(&tr, 75.0)),
        &IdentifyOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, IdentifyError::OcvTruncated { .. }), "{e}");
    assert!(
        e.to_string().contains("does not reach the empty cell"),
        "{e}"
    );
    // The whole discharge is accepted and gives the capacity.
    let id = identify(
        &[hppc],
        Some(&slow_discharge(&tr, 0.5)),
        &IdentifyOptions::default(),
    )
    .unwrap();
    assert!(
        within(id.report.capacity_ah, tr.cap, 0.02),
        "{}",
        id.report.capacity_ah
    );
}
