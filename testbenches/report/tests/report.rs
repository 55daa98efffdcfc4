//! Regime split and HTML report on a synthetic bench run.

use std::path::PathBuf;

use plant_data::{Column, Log};
use plant_report::{write_report, DataFile, Provenance};
use plant_testbenches::bench::{BenchRun, SignalReport, Trace};
use plant_testbenches::metrics::Metrics;
use plant_testbenches::regimes::{split, RegimeReport};

const N: usize = 6000;
const DT: f64 = 0.1;
/// Simulated voltage bias while charging, V.
const CHARGE_BIAS: f64 = 0.05;

fn column(name: &str, unit: &str, values: Vec<f64>) -> Column {
    Column {
        name: name.into(),
        unit: unit.into(),
        quantity: None,
        values,
    }
}

/// A 600 s drive: speed ramps 0 -> 130 km/h and back with holds, current follows the
/// acceleration, SOC falls from 90 to 10 %, temperature rises from -5 to 50 degC, gear from the
/// speed, engine on above 50 km/h.
fn synthetic() -> (Log, BenchRun) {
    let time: Vec<f64> = (0..N).map(|k| k as f64 * DT).collect();
    let speed: Vec<f64> = time
        .iter()
        .map(|&t| match t {
            t if t < 20.0 => 0.0,
            t if t < 150.0 => t - 20.0,
            t if t < 300.0 => 130.0,
            t if t < 430.0 => 130.0 - (t - 300.0),
            _ => 0.0,
        })
        .collect();
    let current: Vec<f64> = time
        .iter()
        .map(|&t| match t {
            t if (20.0..150.0).contains(&t) => 20.0,
            t if (300.0..430.0).contains(&t) => -15.0,
            _ => 0.0,
        })
        .collect();
    let soc: Vec<f64> = time
        .iter()
        .map(|t| 90.0 - 80.0 * t / (N as f64 * DT))
        .collect();
    let temp: Vec<f64> = time
        .iter()
        .map(|t| -5.0 + 55.0 * t / (N as f64 * DT))
        .collect();
    let gear: Vec<f64> = speed.iter().map(|v| (v / 30.0).ceil().min(5.0)).collect();
    let rpm: Vec<f64> = speed
        .iter()
        .map(|&v| if v > 50.0 { 2000.0 } else { 0.0 })
        .collect();

    let mut log = Log::new("synthetic.csv", time.clone()).expect("log");
    for (name, unit, v) in [
        ("vehicle_speed", "km/h", speed),
        ("battery_current", "A", current.clone()),
        ("battery_soc", "%", soc.clone()),
        ("battery_temp", "degC", temp),
        ("gear", "-", gear),
        ("engine_speed", "rpm", rpm),
    ] {
        log.add_column(column(name, unit, v)).expect("column");
    }

    // Measured voltage from current; simulated biased while charging, plus a small ripple.
    let meas_v: Vec<f64> = current
        .iter()
        .zip(&time)
        .map(|(i, t)| 3.7 - 0.01 * i + 0.001 * (t * 0.7).sin())
        .collect();
    let sim_v: Vec<f64> = meas_v
        .iter()
        .zip(&current)
        .map(|(v, &i)| v + if i < -0.05 { CHARGE_BIAS } else { 0.0 })
        .collect();
    // One spike in the simulated SOC, to check it is visible after decimation.
    let mut sim_soc: Vec<f64> = soc.iter().map(|s| s + 0.2).collect();
    sim_soc[4321] += 5.0;

    let trace = Trace {
        time,
        signals: vec!["battery_voltage".into(), "battery_soc".into()],
        units: vec!["V".into(), "%".into()],
        sim: vec![sim_v, sim_soc],
        meas: vec![meas_v, soc],
        accumulated: vec![false, true],
        unlogged: Vec::new(),
    };
    let signals = (0..trace.signals.len())
        .map(|k| SignalReport {
            signal: trace.signals[k].clone(),
            unit: trace.units[k].clone(),
            metrics: Metrics::compute(&trace.sim[k], &trace.meas[k], None, trace.accumulated[k]),
        })
        .collect();
    let run = BenchRun {
        bench: "ess".into(),
        data: "synthetic.csv".into(),
        steps: N as u64,
        duration_s: N as f64 * DT,
        loop_failures: 0,
        signals,
        trace,
        warnings: Vec::new(),
    };
    (log, run)
}

fn regime<'a>(r: &'a [RegimeReport], family: &str, regime: &str) -> &'a RegimeReport {
    r.iter()
        .find(|x| x.family == family && x.regime == regime)
        .unwrap_or_else(|| {
            panic!(
                "no regime {family}/{regime}; have {:?}",
                r.iter()
                    .map(|x| format!("{}/{}", x.family, x.regime))
                    .collect::<Vec<_>>()
            )
        })
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("p2sim-report-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn regimes_partition_the_rows_and_locate_a_bias() {
    let (log, run) = synthetic();
    let r = split(&log, &run.trace);

    // Families defined on every row cover every row exactly once.
    for family in [
        "speed",
        "phase",
        "soc",
        "battery_temp",
        "gear",
        "engine",
        "current",
    ] {
        let rows: usize = r
            .iter()
            .filter(|x| x.family == family)
            .map(|x| x.samples)
            .sum();
        assert_eq!(rows, N, "family {family}");
        let share: f64 = r
            .iter()
            .filter(|x| x.family == family)
            .map(|x| x.share_pct)
            .sum();
        assert!((share - 100.0).abs() < 1e-9, "family {family}: {share} %");
    }
    // Every band of the synthetic drive is present.
    for (f, g) in [
        ("speed", "standstill"),
        ("speed", "0-30 km/h"),
        ("speed", ">120 km/h"),
        ("phase", "accelerating"),
        ("phase", "cruising"),
        ("phase", "braking"),
        ("phase", "standstill"),
        ("soc", "<20 %"),
        ("soc", ">80 %"),
        ("battery_temp", "<0 degC"),
        ("battery_temp", ">45 degC"),
        ("gear", "neutral"),
        ("gear", "gear 5"),
        ("engine", "on"),
        ("engine", "off"),
    ] {
        regime(&r, f, g);
    }

    // The voltage bias sits in the charging rows, nowhere else.
    let charge = regime(&r, "current", "charge")
        .metrics("battery_voltage")
        .expect("voltage");
    assert!((charge.bias - CHARGE_BIAS).abs() < 1e-9, "{charge:?}");
    assert_eq!(charge.n, regime(&r, "current", "charge").samples);
    for g in ["discharge", "rest"] {
        let m = regime(&r, "current", g)
            .metrics("battery_voltage")
            .expect("voltage");
        assert!(m.bias.abs() < 1e-12, "{g}: {m:?}");
    }
    // Charging is braking here: the braking phase carries the bias too (the phase edges are
    // smoothed over +-0.5 s, so nearly all of it).
    let braking = regime(&r, "phase", "braking")
        .metrics("battery_voltage")
        .expect("voltage");
    assert!(
        (braking.bias - CHARGE_BIAS).abs() < 0.01 * CHARGE_BIAS,
        "{braking:?}"
    );
    let accel = regime(&r, "phase", "accelerating")
        .metrics("battery_voltage")
        .expect("voltage");
    assert!(accel.bias.abs() < 1e-3 * CHARGE_BIAS, "{accel:?}");

    // JSON: signals as an object keyed by signal.
    let j = serde_json::to_value(&r).expect("json");
    assert!(j[0]["signals"]["battery_voltage"]["rmse"].is_number());
}

#[test]
fn report_files() {
    let (log, run) = synthetic();
    let r = split(&log, &run.trace);
    let dir = temp_dir("files");
    let extra = serde_json::json!({ "params": "cell.json", "note": 1 });
    std::fs::create_dir_all(&dir).expect("dir");
    let data = dir.join("synthetic.csv");
    std::fs::write(&data, b"time,battery_voltage\n0,3.7\n").expect("data");
    let prov = Provenance::now(
        "p2sim 0.1.0 (git test)",
        "p2sim validate ess --data 'a <b>.csv'",
        vec![DataFile::of(&data).expect("hash")],
    );
    std::fs::remove_file(&data).expect("rm");
    let index = write_report(
        &dir,
        "Synthetic <ess> report",
        &run,
        &r,
        Some(&extra),
        Some(&prov),
    )
    .expect("report");
    assert_eq!(index, dir.join("index.html"));
    let html = std::fs::read_to_string(&index).expect("html");
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<html lang=\"en\">"));
    assert!(html.contains("<meta charset=\"utf-8\">"));
    assert!(
        html.contains("Synthetic &lt;ess&gt; report"),
        "title escaped"
    );
    assert!(!html.contains("<script"));
    assert!(html.contains("Regimes"));
    assert!(html.contains("discharge"));
    // The provenance header comes before the summary.
    let header = html.find("id=\"provenance\"").expect("provenance header");
    assert!(header < html.find("<h2>Summary</h2>").expect("summary"));
    assert!(html.contains("p2sim validate ess --data &#39;a &lt;b&gt;.csv&#39;"));
    assert!(html.contains(&prov.data[0].sha256));
    assert!(html.contains(&prov.date_utc));

    let mut svgs = 0;
    for sig in ["battery_voltage", "battery_soc"] {
        for kind in ["overlay", "residual", "histogram"] {
            let name = format!("{sig}_{kind}.svg");
            assert!(
                html.contains(&format!("<img src=\"{name}\"")),
                "{name} not referenced"
            );
            let svg = std::fs::read_to_string(dir.join(&name)).expect("svg");
            let start = svg.trim_start().trim_start_matches(|c| c != '<');
            assert!(
                start.starts_with("<svg") || start.starts_with("<?xml"),
                "{name}: {}",
                &svg[..svg.len().min(80)]
            );
            assert!(
                svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
                "{name}"
            );
            assert!(svg.contains("<text"), "{name}: text drawn as SVG text");
            assert_eq!(
                svg.matches('<').count(),
                svg.matches('>').count(),
                "{name}: balanced tags"
            );
            svgs += 1;
        }
    }
    // Exactly the referenced SVG files.
    let on_disk = std::fs::read_dir(&dir)
        .expect("dir")
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "svg"))
        })
        .count();
    assert_eq!(on_disk, svgs);
    assert_eq!(html.matches("<img src=").count(), svgs);

    // 6000 rows are decimated: no polyline carries more than MAX_POINTS points.
    let overlay = std::fs::read_to_string(dir.join("battery_soc_overlay.svg")).expect("svg");
    for poly in overlay.split("<polyline").skip(1) {
        let pts = poly
            .split("points=\"")
            .nth(1)
            .and_then(|p| p.split('"').next())
            .unwrap_or("");
        assert!(pts.split_whitespace().count() <= plant_report::MAX_POINTS);
    }

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("json"))
            .expect("parse");
    assert_eq!(json["bench"], "ess");
    assert_eq!(json["provenance"]["tool"], "p2sim 0.1.0 (git test)");
    assert_eq!(json["provenance"]["data"][0]["bytes"], 27);
    assert_eq!(json["title"], "Synthetic <ess> report");
    assert_eq!(json["params"], "cell.json");
    assert_eq!(json["regimes"].as_array().map(Vec::len), Some(r.len()));
    assert!(json["signals"]["battery_soc"]["final_error"].is_number());
    assert_eq!(
        json["plots"]["battery_voltage"]["overlay"],
        "battery_voltage_overlay.svg"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_without_regime_columns() {
    let (_, run) = synthetic();
    let log = Log::new("bare", run.trace.time.clone()).expect("log");
    let r = split(&log, &run.trace);
    assert!(r.is_empty());
    let dir = temp_dir("bare");
    let index = write_report(&dir, "bare", &run, &r, None, None).expect("report");
    let html = std::fs::read_to_string(index).expect("html");
    assert!(html.contains("none of the columns"));
    let _ = std::fs::remove_dir_all(&dir);
}
