//! Validation of `plant_ess::identify` on the Panasonic 18650PF data (Kollmeyer 2018,
//! doi:10.17632/wykht8y7tg.1, CC BY 4.0): identify on the C/20 + HPPC files (fit data),
//! then simulate the held-out drive cycles (current in, voltage out) and print the voltage
//! error. Run: `cargo run --release -p plant-ess --example identify_eval`.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use std::io::Read;

use plant_core::{Table1D, Table2D};
use plant_ess::identify::{identify, CellTest, IdentifyOptions};
use plant_ess::ModelKind;

const DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../data/measured/battery_panasonic_18650pf/"
);

/// Reads a Panasonic CSV (current negative = discharge) into the canonical sign.
fn read(name: &str) -> CellTest {
    let path = format!("{DIR}{name}");
    let mut text = String::new();
    let f = std::fs::File::open(&path).unwrap();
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
        ambient_c: Some(Vec::new()),
        ah: Some(Vec::new()),
        ..Default::default()
    };
    let mut amb_ok = true;
    for rec in r.records() {
        let rec = rec.unwrap();
        let g = |k: usize| rec[k].parse::<f64>().unwrap_or(f64::NAN);
        c.time_s.push(g(0));
        c.voltage_v.push(g(1));
        c.current_a.push(-g(2));
        c.ah.as_mut().unwrap().push(g(3));
        c.temp_c.push(g(5));
        let a = g(6);
        amb_ok &= a.is_finite();
        c.ambient_c.as_mut().unwrap().push(a);
    }
    if !amb_ok {
        c.ambient_c = None;
    }
    c
}

struct Model {
    ocv: Table1D,
    r0: Table2D,
    r: Vec<Table2D>,
    c: Vec<Table2D>,
    cap: f64,
}

fn model(p: &serde_json::Value, order: ModelKind) -> Model {
    let t2 = |v: &serde_json::Value| serde_json::from_value::<Table2D>(v.clone()).unwrap();
    let (r, c) = match order {
        ModelKind::Rc1 => (vec![t2(&p["r1"])], vec![t2(&p["c1"])]),
        ModelKind::Rc2 => {
            let d = &p["dual_polarization"];
            (
                vec![t2(&d["r1"]), t2(&d["r2"])],
                vec![t2(&d["c1"]), t2(&d["c2"])],
            )
        }
    };
    Model {
        ocv: serde_json::from_value(p["ocv"].clone()).unwrap(),
        r0: t2(&p["r0"]),
        r,
        c,
        cap: p["cell_capacity_Ah"].as_f64().unwrap(),
    }
}

/// Simulates the cycle; returns (RMSE mV, max |error| mV, samples).
fn simulate(m: &Model, log: &CellTest) -> (f64, f64, usize) {
    let n = log.time_s.len();
    let inv = m.ocv.inverse().unwrap();
    let mut soc = if log.current_a[0].abs() < 0.05 {
        inv.eval(log.voltage_v[0])
    } else {
        100.0
    };
    let mut vb = vec![0.0; m.r.len()];
    let (mut se, mut emax, mut cnt) = (0.0, 0.0_f64, 0usize);
    let mut bins = [(0.0, 0usize); 11];
    let verbose = std::env::var("EVAL_BINS").is_ok();
    for k in 0..n {
        let tc = log.temp_c[k];
        if k > 0 {
            let dt = log.time_s[k] - log.time_s[k - 1];
            let im = 0.5 * (log.current_a[k] + log.current_a[k - 1]);
            for j in 0..vb.len() {
                let r = m.r[j].eval(soc, tc);
                let tau = r * m.c[j].eval(soc, tc);
                let a = (-dt / tau).exp();
                vb[j] = vb[j] * a + r * im * (1.0 - a);
            }
            soc -= 100.0 * im * dt / 3600.0 / m.cap;
        }
        let v = m.ocv.eval(soc) - m.r0.eval(soc, tc) * log.current_a[k] - vb.iter().sum::<f64>();
        let e = v - log.voltage_v[k];
        if log.voltage_v[k] > 2.5 {
            se += e * e;
            emax = emax.max(e.abs());
            cnt += 1;
            let b = (soc / 10.0).clamp(0.0, 10.0) as usize;
            bins[b].0 += e;
            bins[b].1 += 1;
        }
    }
    if verbose {
        let b: Vec<String> = bins
            .iter()
            .enumerate()
            .filter(|b| b.1 .1 > 0)
            .map(|(k, b)| format!("{}%:{:.0}", 10 * k, 1e3 * b.0 / b.1 as f64))
            .collect();
        println!("    mean error (mV) by SOC bin: {}", b.join(" "));
    }
    (1e3 * (se / cnt as f64).sqrt(), 1e3 * emax, cnt)
}

/// Replays an HPPC (fit) log through the model: SOC from the log's amp-hour counter (the log
/// has gaps where the inter-pulse discharges were cut), branch voltages reset after each gap,
/// the tables read at the measured cell temperature. Returns the RMSE (mV) in the bands of
/// time since the last current edge 0-1 s, 1-10 s, 10-100 s, 100 s+, and their mean square
/// combination (each decade weighted equally).
fn replay(m: &Model, log: &CellTest) -> ([f64; 4], f64) {
    let n = log.time_s.len();
    let ah = log.ah.as_ref().unwrap();
    let mut vb = vec![0.0; m.r.len()];
    let mut t_edge = f64::NEG_INFINITY;
    let mut acc = [(0.0, 0usize); 4];
    let mut by_amp = [(0.0, 0usize); 5];
    let mut amp = 0usize;
    for k in 0..n {
        let soc = 100.0 + 100.0 * (ah[k] - ah[0]) / m.cap;
        let tc = log.temp_c[k];
        if k > 0 {
            let dt = log.time_s[k] - log.time_s[k - 1];
            if dt > 30.0 {
                vb.iter_mut().for_each(|x| *x = 0.0);
                t_edge = f64::NEG_INFINITY;
            } else {
                let im = 0.5 * (log.current_a[k] + log.current_a[k - 1]);
                for j in 0..vb.len() {
                    let r = m.r[j].eval(soc, tc);
                    let tau = r * m.c[j].eval(soc, tc);
                    let a = (-dt / tau).exp();
                    vb[j] = vb[j] * a + r * im * (1.0 - a);
                }
                if (log.current_a[k] - log.current_a[k - 1]).abs() > 0.5 {
                    t_edge = log.time_s[k - 1];
                }
                if log.current_a[k].abs() > 0.5 {
                    amp = ((log.current_a[k].abs() / 1.45)
                        .log2()
                        .round()
                        .clamp(0.0, 4.0)) as usize;
                }
            }
        }
        let v = m.ocv.eval(soc) - m.r0.eval(soc, tc) * log.current_a[k] - vb.iter().sum::<f64>();
        let e = v - log.voltage_v[k];
        let age = log.time_s[k] - t_edge;
        if age.is_finite() && log.voltage_v[k] > 2.5 {
            let b = if age < 1.0 {
                0
            } else if age < 10.0 {
                1
            } else if age < 100.0 {
                2
            } else {
                3
            };
            acc[b].0 += e * e;
            acc[b].1 += 1;
            if age < 100.0 {
                by_amp[amp].0 += e * e;
                by_amp[amp].1 += 1;
            }
        }
    }
    let bands = acc.map(|(s, c)| 1e3 * (s / c.max(1) as f64).sqrt());
    let all = (bands.iter().map(|b| b * b).sum::<f64>() / 4.0).sqrt();
    if std::env::var("EVAL_AMP").is_ok() {
        let a = by_amp.map(|(s, c)| 1e3 * (s / c.max(1) as f64).sqrt());
        println!("    replay RMSE (< 100 s after an edge) by pulse current ~1.45/2.9/5.8/11.6/17.4 A: {a:.1?} mV");
    }
    (bands, all)
}

fn main() {
    let t0 = std::time::Instant::now();
    let c20 = read("pan18650pf_25C_c20_ocv.csv");
    let sets: Vec<(&str, Vec<&str>)> = vec![
        (
            "25C",
            vec![
                "pan18650pf_25C_us06.csv.gz",
                "pan18650pf_25C_hwfet.csv.gz",
                "pan18650pf_25C_la92.csv.gz",
            ],
        ),
        ("0C", vec!["pan18650pf_0C_us06.csv.gz"]),
    ];
    let sets: Vec<(&str, Vec<&str>)> = match std::env::var("EVAL_SETS") {
        Ok(v) if v == "multi" => vec![(
            "n10C+0C+10C+25C",
            vec![
                "pan18650pf_25C_us06.csv.gz",
                "pan18650pf_0C_us06.csv.gz",
                "pan18650pf_10C_us06.csv.gz",
            ],
        )],
        Ok(v) if v == "fit" => vec![("25C", vec![]), ("0C", vec![])],
        _ => sets,
    };
    let args: Vec<String> = std::env::args().collect();
    let mut opts = IdentifyOptions::default();
    if let Some(w) = args.get(1) {
        opts.relaxation_window_s = w.parse().unwrap();
    }
    if let Some(m) = args.get(2) {
        opts.ocv_method = serde_json::from_value(serde_json::Value::String(m.clone())).unwrap();
    }
    if let Some(w) = args.get(4) {
        opts.rc1_method = serde_json::from_value(serde_json::Value::String(w.clone())).unwrap();
    }
    if let Some(w) = args.get(3) {
        opts.weighting = serde_json::from_value(serde_json::Value::String(w.clone())).unwrap();
    }
    for (temp, cycles) in sets {
        let hppc_logs: Vec<CellTest> = temp
            .split('+')
            .map(|t| read(&format!("pan18650pf_{t}_hppc.csv.gz")))
            .collect();
        let id = identify(&hppc_logs, Some(&c20), &opts).unwrap();
        let params_of = |order: ModelKind| {
            let o = IdentifyOptions {
                order,
                ..opts.clone()
            };
            identify(&hppc_logs, Some(&c20), &o).unwrap().params
        };
        let prm = [params_of(ModelKind::Rc1), params_of(ModelKind::Rc2)];
        let rep = &id.report;
        println!(
            "== {temp}: capacity {:.4} Ah ({}), OCV {}, hA {:.4} W/K ({})",
            rep.capacity_ah, rep.capacity_source, rep.ocv_method, rep.ha_w_per_k, rep.ha_source
        );
        for w in &rep.warnings {
            println!("  warning: {w}");
        }
        for t in &rep.temperatures {
            println!(
                "  T {:.1} degC, SOC: {}, end SOC {:.1} %, start SOC via OCV {:.1} %",
                t.temp_c, t.soc_source, t.final_soc_pct, t.start_soc_from_ocv_pct
            );
            println!(
                "   soc%   n  R0mOhm rc1R0 R1mOhm tau1s  rmse1mV | R1f  tau1f  R2   tau2  rmse2mV"
            );
            for p in &t.points {
                println!(
                    "  {:5.1} {:2} {:6.2} {:6.2} {:6.2} {:6.1} {:6.2} | {:5.2} {:5.2} {:5.2} {:6.1} {:5.2}",
                    p.soc_pct, p.n_pulses, 1e3 * p.r0_ohm, 1e3 * p.rc1_r0_ohm, 1e3 * p.r1_ohm, p.tau1_s, p.rmse_rc1_mv, 1e3 * p.dp_r1_ohm, p.dp_tau1_s, 1e3 * p.dp_r2_ohm, p.dp_tau2_s, p.rmse_rc2_mv
                );
            }
        }
        for order in [ModelKind::Rc1, ModelKind::Rc2] {
            let m = model(&prm[order as usize], order);
            for (k, h) in hppc_logs.iter().enumerate() {
                let (b, all) = replay(&m, h);
                println!(
                    "  HPPC replay log {k} {}: RMSE by time since edge 0-1 s {:.1}, 1-10 s {:.1}, 10-100 s {:.1}, >100 s {:.1}; log-time mean {all:.1} mV",
                    order.key(), b[0], b[1], b[2], b[3]
                );
            }
        }
        for c in cycles {
            let log = read(c);
            for order in [ModelKind::Rc1, ModelKind::Rc2] {
                let m = model(&prm[order as usize], order);
                let (rmse, emax, n) = simulate(&m, &log);
                println!(
                    "  {c} {}: RMSE {rmse:.1} mV, max {emax:.1} mV ({n} samples above 2.5 V)",
                    order.key()
                );
            }
        }
    }
    println!("elapsed {:.1} s", t0.elapsed().as_secs_f64());
}
