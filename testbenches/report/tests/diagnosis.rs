//! The diagnosis report on synthetic bench runs and a diagnosis JSON with every member, one
//! with none, and the page as headless Chromium renders it.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use plant_report::{write_diagnosis_report, DataFile, DiagnosisLog, Provenance, MAX_LOGS};
use plant_testbenches::bench::{BenchRun, SignalReport, Trace};
use plant_testbenches::metrics::Metrics;
use serde_json::{json, Value};

const N: usize = 3000;
const DT: f64 = 0.1;
const SPLIT_S: f64 = 180.0;

/// A 300 s ess run: measured voltage from a current profile, simulated with a resistance too
/// low by `error` ohm, and SOC; a NaN gap in the measured voltage.
fn run(name: &str, error: f64) -> BenchRun {
    let time: Vec<f64> = (0..N).map(|k| k as f64 * DT).collect();
    let current: Vec<f64> = time.iter().map(|t| 40.0 * (t * 0.05).sin()).collect();
    let mut meas_v: Vec<f64> = current.iter().map(|i| 360.0 - 0.08 * i).collect();
    let sim_v: Vec<f64> = current
        .iter()
        .zip(&meas_v)
        .map(|(i, v)| v + error * i + 0.05)
        .collect();
    meas_v[1000..1010].fill(f64::NAN);
    let soc: Vec<f64> = time.iter().map(|t| 80.0 - t / 30.0).collect();
    let sim_soc: Vec<f64> = soc.iter().map(|s| s + 0.1 + error).collect();
    let trace = Trace {
        time,
        signals: vec!["battery_voltage".into(), "battery_soc".into()],
        units: vec!["V".into(), "%".into()],
        sim: vec![sim_v, sim_soc],
        meas: vec![meas_v, soc],
        accumulated: vec![false, true],
        unlogged: Vec::new(),
    };
    let signals = (0..2)
        .map(|k| SignalReport {
            signal: trace.signals[k].clone(),
            unit: trace.units[k].clone(),
            metrics: Metrics::compute(&trace.sim[k], &trace.meas[k], None, trace.accumulated[k]),
        })
        .collect();
    BenchRun {
        bench: "ess".into(),
        data: name.into(),
        steps: N as u64,
        duration_s: N as f64 * DT,
        loop_failures: 0,
        signals,
        trace,
        warnings: Vec::new(),
    }
}

fn fixture() -> Value {
    json!({
        "verdict": "model_error",
        "verdict_text": "The model's internal resistance is too low: fitting it removes most of the held-out voltage error. <Temperature> & SOC effects cannot be told apart on this log.",
        "signal_units": {"battery_voltage": "V", "battery_soc": "%"},
        "causes": [
            {
                "key": "ess.r0_scale",
                "cause": "internal resistance too low",
                "params": {"r0_scale": 1.42, "r0_temp_coeff": 0.018},
                "units": {"r0_scale": "-", "r0_temp_coeff": "1/K"},
                "interval": {"r0_scale": [1.38, 1.46], "r0_temp_coeff": [0.011, 0.025]},
                "heldout_before": {"battery_voltage": 1.92, "battery_soc": 0.31},
                "heldout_after": {"battery_voltage": 0.41, "battery_soc": 0.30},
                "gain_percent": 78.6,
                "significant": true,
                "rule": "The held-out gain exceeds 5 % on both logs and the interval excludes the neutral value.",
                "at_bound": [],
                "indistinguishable_from": [],
                "per_log": [
                    {"data": "logs/drive_a.csv", "heldout_before": {"battery_voltage": 1.8}, "heldout_after": {"battery_voltage": 0.4}, "gain_percent": 77.8},
                    {"data": "logs/drive_b.csv", "heldout_before": {"battery_voltage": 2.0}, "heldout_after": {"battery_voltage": 0.42}, "gain_percent": 79.0}
                ]
            },
            {
                "key": "ess.ocv_offset",
                "cause": "open-circuit voltage offset",
                "params": {"ocv_offset": 0.5},
                "units": {"ocv_offset": "V"},
                "interval": {"ocv_offset": [0.31, 0.5]},
                "heldout_before": {"battery_voltage": 0.41},
                "heldout_after": {"battery_voltage": 0.39},
                "gain_percent": 4.9,
                "significant": false,
                "rule": "A gain under 5 % is within what a free offset fits to noise.",
                "at_bound": ["ocv_offset"],
                "indistinguishable_from": ["ess.soc_offset"]
            }
        ],
        "screening": [
            {"key": "ess.r0_scale", "predicted_gain_percent": 75.0, "kept": true, "reason": "largest predicted gain"},
            {"key": "ess.ocv_offset", "predicted_gain_percent": 6.0, "kept": true, "reason": "above the 5 % screen"},
            {"key": "ess.soc_offset", "predicted_gain_percent": 5.5, "kept": false, "reason": "indistinguishable from ess.ocv_offset"}
        ],
        "isolability": {
            "ids": ["ess.r0_scale", "ess.ocv_offset", "ess.soc_offset"],
            "correlation": [[1.0, 0.21, 0.18], [0.21, 1.0, 0.97], [0.18, 0.97, 1.0]],
            "threshold": 0.95,
            "groups": [["ess.r0_scale"], ["ess.ocv_offset", "ess.soc_offset"]]
        },
        "regression": [
            {"name": "intercept", "unit": "V", "coefficient": 0.05, "t": 3.1, "significant": true},
            {"name": "battery_current", "unit": "V/A", "coefficient": -0.021, "t": -41.0, "significant": true},
            {"name": "battery_temp", "unit": "V/K", "coefficient": 0.0003, "t": 0.7, "significant": false}
        ],
        "timing": {"baseline": 0.8, "screening": 2.4, "fit": 11.2},
        "warnings": ["battery_temp is constant on drive_b.csv: the <temperature> term is not identifiable there"]
    })
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("p2sim-diag-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("dir");
    d
}

fn provenance(dir: &Path) -> Provenance {
    let data = dir.join("drive_a.csv");
    std::fs::write(&data, b"time,battery_voltage\n0,360\n").expect("data");
    let file = DataFile::of(&data).expect("hash");
    std::fs::remove_file(&data).expect("rm");
    Provenance::now(
        "p2sim 0.1.0 (git test)",
        "p2sim diagnose ess --data 'drive <a>.csv' --report out",
        vec![file],
    )
}

/// Writes the full fixture's report into `dir`: log 1 with an extended run, a split and a
/// regressor, log 2 held out whole with nothing accepted.
fn write_full(dir: &Path) -> (PathBuf, Provenance) {
    let base_a = run("logs/drive_a.csv", -0.03);
    let ext_a = run("logs/drive_a.csv", -0.002);
    let base_b = run("logs/drive_b.csv", -0.025);
    let regressor: Vec<f64> = base_a
        .trace
        .time
        .iter()
        .map(|t| 40.0 * (t * 0.05).sin())
        .collect();
    let logs = [
        DiagnosisLog {
            data: "logs/drive_a.csv".into(),
            baseline: &base_a,
            extended: Some(&ext_a),
            split_time_s: Some(SPLIT_S),
            whole_log_held_out: false,
            regressor: Some(("battery_current, A".into(), regressor)),
        },
        DiagnosisLog {
            data: "logs/drive_b.csv".into(),
            baseline: &base_b,
            extended: None,
            split_time_s: None,
            whole_log_held_out: true,
            regressor: None,
        },
    ];
    let prov = provenance(dir);
    let index = write_diagnosis_report(
        dir,
        "ess diagnosis <drive_a> & <drive_b>",
        &prov,
        &fixture(),
        &logs,
    )
    .expect("report");
    (index, prov)
}

/// The `src` of every `<img>` of the page.
fn images(html: &str) -> Vec<String> {
    html.split("<img src=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next().map(String::from))
        .collect()
}

fn assert_svg(dir: &Path, name: &str) -> String {
    let svg = std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let start = svg.trim_start();
    assert!(
        start.starts_with("<svg") || start.starts_with("<?xml"),
        "{name}: {}",
        &svg[..svg.len().min(80)]
    );
    assert!(svg.trim_end().ends_with("</svg>"), "{name}");
    assert_eq!(
        svg.matches('<').count(),
        svg.matches('>').count(),
        "{name}: balanced tags"
    );
    assert!(svg.contains("<text"), "{name}: text drawn as SVG text");
    assert!(!svg.contains("NaN") && !svg.contains("inf"), "{name}");
    svg
}

#[test]
fn full_diagnosis_page() {
    let dir = temp_dir("full");
    let (index, prov) = write_full(&dir);
    assert_eq!(index, dir.join("index.html"));
    let html = std::fs::read_to_string(&index).expect("html");
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(!html.contains("<script"));
    assert!(html.contains("ess diagnosis &lt;drive_a&gt; &amp; &lt;drive_b&gt;"));

    // Sections in order.
    let at = |needle: &str| {
        html.find(needle)
            .unwrap_or_else(|| panic!("{needle} not on the page"))
    };
    let order = [
        "id=\"provenance\"",
        "<h2 id=\"diagnosis\">Diagnosis</h2>",
        "<h3 id=\"causes\">",
        "<h3 id=\"per-log\">",
        "<h3 id=\"screening\">",
        "<h2 id=\"heldout\">",
        "<h2 id=\"residuals\">",
        "<h2 id=\"isolability\">",
        "<h2 id=\"regression\">",
        "<h2 id=\"timing\">",
        "<h2 id=\"warnings\">",
    ];
    for w in order.windows(2) {
        assert!(at(w[0]) < at(w[1]), "{} before {}", w[0], w[1]);
    }

    // Provenance header.
    assert!(html.contains("p2sim 0.1.0 (git test)"));
    assert!(html.contains("--data &#39;drive &lt;a&gt;.csv&#39;"));
    assert!(html.contains(&prov.data[0].sha256));
    assert!(html.contains("27 bytes"));
    assert!(html.contains(&prov.date_utc));

    // Verdict, escaped.
    assert!(html.contains("<strong>model_error</strong>"));
    assert!(html.contains("&lt;Temperature&gt; &amp; SOC effects"));
    assert!(html.contains("&lt;temperature&gt; term"));

    // Causes table: two rows, the second at bound and indistinguishable from a third.
    let causes = &html[at("<table class=\"causes\">")..];
    let causes = &causes[..causes.find("</table>").expect("end")];
    let rows: Vec<&str> = causes.split("<tr").skip(2).collect();
    assert_eq!(rows.len(), 2, "{causes}");
    assert!(rows[0].contains("<code>ess.r0_scale</code>"));
    assert!(rows[0].contains("internal resistance too low"));
    assert!(rows[0].contains("r0_temp_coeff = 0.01800 1/K"));
    assert!(rows[0].contains("[1.380, 1.460]"));
    assert!(rows[0].contains("battery_voltage: 1.920 → 0.4100 V<br>battery_soc: 0.3100 → 0.3000 %"));
    assert!(rows[0].contains("78.60"));
    assert!(rows[0].contains(">yes<"));
    assert!(rows[0].contains("interval excludes the neutral value"));
    assert!(!rows[0].contains("at bound"));
    assert!(rows[1].starts_with(" class=\"atbound\""));
    assert!(rows[1].contains("<code>ess.ocv_offset</code>"));
    assert!(rows[1].contains("ocv_offset = 0.5000 V"));
    assert!(rows[1].contains("(at bound)"));
    assert!(rows[1].contains("<span class=\"indist\">ess.soc_offset</span>"));
    assert!(rows[1].contains("<td>no<br>"));

    // Per-log gains of the first cause only; screening of three candidates.
    let per_log = &html[at("<h3 id=\"per-log\">")..at("<h3 id=\"screening\">")];
    assert_eq!(per_log.matches("<table").count(), 1);
    assert!(per_log.contains("logs/drive_a.csv") && per_log.contains("logs/drive_b.csv"));
    assert!(per_log.contains("79.00"));
    let screening = &html[at("<h3 id=\"screening\">")..at("<h2 id=\"heldout\">")];
    assert_eq!(screening.matches("<tr>").count(), 4);
    assert!(screening.contains("indistinguishable from ess.ocv_offset"));

    // Isolability groups; regression with the intercept.
    assert!(html.contains(
        "cannot be told apart on this log: <code>ess.ocv_offset</code>, <code>ess.soc_offset</code>"
    ));
    let regression = &html[at("<h2 id=\"regression\">")..at("<h2 id=\"timing\">")];
    assert!(regression.contains("<td>intercept</td>"));
    assert!(regression.contains("V/A"));
    assert!(html.contains("<td>fit</td><td class=\"n\">11.20</td>"));

    // Plots: two signals for each of the two logs, one scatter, the heat map; all on disk.
    let imgs = images(&html);
    assert_eq!(
        imgs,
        [
            "log1_battery_voltage_heldout.svg",
            "log1_battery_soc_heldout.svg",
            "log2_battery_voltage_heldout.svg",
            "log2_battery_soc_heldout.svg",
            "log1_residual_scatter.svg",
            "isolability.svg",
        ]
    );
    for name in &imgs {
        assert_svg(&dir, name);
    }
    let svgs = std::fs::read_dir(&dir)
        .expect("dir")
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "svg"))
        .count();
    assert_eq!(svgs, imgs.len(), "exactly the referenced SVG files");

    // The held-out overlay of log 1: split label, three series; log 2 (whole log, nothing
    // accepted) has no split and no extended series.
    let o1 = assert_svg(&dir, "log1_battery_voltage_heldout.svg");
    assert!(o1.contains("train | held out"));
    assert!(o1.contains(">extended") || o1.contains("extended\n"));
    let o2 = assert_svg(&dir, "log2_battery_voltage_heldout.svg");
    assert!(!o2.contains("train | held out"));
    assert!(!o2.contains("extended"));
    assert!(o2.contains("whole log"));
    // The window of log 1 starts a margin before the split: no tick label below 150 s.
    let ticks: Vec<f64> = o1
        .split("dy=\"0.76em\"")
        .skip(1)
        .filter_map(|s| s.split('>').nth(1))
        .filter_map(|s| s.split('<').next())
        .filter_map(|s| s.trim().parse::<f64>().ok())
        .filter(|v| *v > 100.0)
        .collect();
    assert!(!ticks.is_empty(), "time ticks found");
    assert!(ticks.iter().all(|t| *t >= 140.0), "{ticks:?}");
    // Decimated: no polyline carries more than MAX_POINTS points.
    for poly in o1.split("<polyline").skip(1) {
        let pts = poly
            .split("points=\"")
            .nth(1)
            .and_then(|p| p.split('"').next())
            .unwrap_or("");
        assert!(pts.split_whitespace().count() <= plant_report::MAX_POINTS);
    }
    let scatter = assert_svg(&dir, "log1_residual_scatter.svg");
    assert!(scatter.contains("battery_current, A"));
    assert!(scatter.contains("battery_voltage residual (sim - meas), V"));
    assert!(scatter.matches("<circle").count() > 100);

    // Heat map: the background and one filled square per cell (n = 3), labels, values, one
    // outlined pair (two cells).
    let heat = assert_svg(&dir, "isolability.svg");
    assert_eq!(heat.matches("stroke=\"none\"").count(), 1 + 3 * 3, "{heat}");
    assert_eq!(heat.matches("\n0.97\n").count(), 2, "values printed");
    assert_eq!(
        heat.matches("fill=\"none\" stroke=\"#FFBE00\"").count(),
        2,
        "outlined cells"
    );
    assert!(heat.contains("rotate(270"), "column labels rotated");
    assert_eq!(heat.matches("\ness.soc_offset\n").count(), 2);

    // report.json: the diagnosis with generator, title, provenance and plots.
    let j: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("json"))
            .expect("parse");
    assert_eq!(j["generator"], plant_report::REPORT_GENERATOR);
    assert_eq!(j["title"], "ess diagnosis <drive_a> & <drive_b>");
    assert_eq!(j["verdict"], "model_error");
    assert_eq!(j["causes"][1]["at_bound"][0], "ocv_offset");
    assert_eq!(
        j["provenance"]["data"][0]["sha256"],
        prov.data[0].sha256.as_str()
    );
    assert_eq!(j["plots"]["isolability"], "isolability.svg");
    assert_eq!(
        j["plots"]["logs"][0]["heldout"]["battery_soc"],
        "log1_battery_soc_heldout.svg"
    );
    assert_eq!(
        j["plots"]["logs"][0]["residual_scatter"],
        "log1_residual_scatter.svg"
    );
    assert!(plant_report::is_report_dir(&dir));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn empty_diagnosis_still_writes_a_page() {
    let dir = temp_dir("empty");
    let prov = provenance(&dir);
    let index = write_diagnosis_report(&dir, "empty", &prov, &json!({}), &[]).expect("report");
    let html = std::fs::read_to_string(index).expect("html");
    assert!(html.contains("<h2 id=\"diagnosis\">Diagnosis</h2>"));
    assert!(html.contains("Verdict: <strong>—</strong>"));
    assert!(html.contains("No cause is listed."));
    for absent in [
        "heldout",
        "residuals",
        "isolability",
        "regression",
        "timing",
    ] {
        assert!(!html.contains(&format!("id=\"{absent}\"")), "{absent}");
    }
    assert!(images(&html).is_empty());
    let j: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("json"))
            .expect("parse");
    assert_eq!(j["generator"], plant_report::REPORT_GENERATOR);
    assert!(plant_report::is_report_dir(&dir));

    // Members of the wrong type and partial objects are shown as missing, not a panic.
    let odd = json!({
        "verdict": 3,
        "causes": [{"params": {"a": "x"}, "interval": {"a": [1]}, "heldout_before": 2, "per_log": [{}]}, 7],
        "screening": [{}],
        "isolability": {"ids": ["a", "b"], "correlation": [[1.0]], "threshold": "high"},
        "regression": [{}],
        "timing": {"fit": null},
        "warnings": "one warning",
        "signal_units": []
    });
    let run = run("x.csv", 0.0);
    let logs = [DiagnosisLog {
        data: "x.csv".into(),
        baseline: &run,
        extended: Some(&run),
        split_time_s: Some(f64::NAN),
        whole_log_held_out: false,
        regressor: Some(("r".into(), vec![f64::NAN; 5])),
    }];
    write_diagnosis_report(&dir, "odd", &prov, &odd, &logs).expect("report");
    let html = std::fs::read_to_string(dir.join("index.html")).expect("html");
    assert!(html.contains("<li>one warning</li>"));
    let heat = assert_svg(&dir, "isolability.svg");
    assert_eq!(heat.matches("stroke=\"none\"").count(), 1 + 2 * 2);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn logs_beyond_the_cap_are_counted() {
    let dir = temp_dir("many");
    let prov = provenance(&dir);
    let base = run("a.csv", -0.03);
    let logs: Vec<DiagnosisLog<'_>> = (0..MAX_LOGS + 2)
        .map(|k| DiagnosisLog {
            data: format!("log{k}.csv"),
            baseline: &base,
            extended: None,
            split_time_s: Some(SPLIT_S),
            whole_log_held_out: false,
            regressor: None,
        })
        .collect();
    write_diagnosis_report(&dir, "many", &prov, &fixture(), &logs).expect("report");
    let html = std::fs::read_to_string(dir.join("index.html")).expect("html");
    assert!(html.contains("2 more logs are not plotted (the first 6 are)."));
    assert!(html.contains("log5.csv") && !html.contains("log6.csv"));
    assert_eq!(
        images(&html)
            .iter()
            .filter(|s| s.ends_with("_heldout.svg"))
            .count(),
        2 * MAX_LOGS
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The browser: `$CHROMIUM`, else `/usr/bin/chromium`, else `chromium`, `chromium-browser`
/// or `google-chrome` on PATH.
fn browser() -> Option<PathBuf> {
    if let Some(b) = std::env::var_os("CHROMIUM").filter(|b| !b.is_empty()) {
        return Some(PathBuf::from(b));
    }
    let fixed = PathBuf::from("/usr/bin/chromium");
    if fixed.is_file() {
        return Some(fixed);
    }
    let path = std::env::var_os("PATH")?;
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for d in std::env::split_paths(&path) {
            let p = d.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// Runs the headless browser on `page` with `extra` flags and a fresh profile; its stdout.
/// Fails after 120 s.
fn headless(browser: &Path, page: &Path, extra: &[String]) -> String {
    let profile = page
        .parent()
        .expect("dir")
        .with_file_name(format!("p2sim-chromium-profile-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&profile);
    std::fs::create_dir_all(&profile).expect("profile");
    let out_file = profile.join("stdout.txt");
    let err_file = profile.join("stderr.txt");
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(format!("file://{}", page.display()))
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_file).expect("stdout file"))
        .stderr(std::fs::File::create(&err_file).expect("stderr file"))
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", browser.display()));
    let start = Instant::now();
    loop {
        match child.try_wait().expect("wait") {
            Some(_) => break,
            None if start.elapsed() > Duration::from_secs(120) => {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "{} did not finish within 120 s; stderr: {}",
                    browser.display(),
                    std::fs::read_to_string(&err_file).unwrap_or_default()
                );
            }
            None => std::thread::sleep(Duration::from_millis(100)),
        }
    }
    let out = std::fs::read_to_string(&out_file).unwrap_or_default();
    if out.is_empty() && extra.iter().any(|a| a == "--dump-dom") {
        eprintln!(
            "browser stderr: {}",
            std::fs::read_to_string(&err_file).unwrap_or_default()
        );
    }
    let _ = std::fs::remove_dir_all(&profile);
    out
}

#[test]
fn page_renders_in_headless_chromium() {
    let Some(browser) = browser() else {
        if std::env::var("P2SIM_REQUIRE_BROWSER").is_ok_and(|v| v == "1") {
            panic!("no chromium found and P2SIM_REQUIRE_BROWSER=1");
        }
        println!("SKIPPED: no chromium");
        return;
    };
    let dir = temp_dir("chromium");
    let (index, _) = write_full(&dir);
    let index = index.canonicalize().expect("absolute path");

    let dom = headless(&browser, &index, &["--dump-dom".into()]);
    assert!(
        dom.contains("<h2 id=\"diagnosis\">Diagnosis</h2>"),
        "no Diagnosis heading in the DOM: {}",
        &dom[..dom.len().min(500)]
    );
    let causes = dom.find("<table class=\"causes\">").expect("causes table");
    let causes = &dom[causes..];
    let causes = &causes[..causes.find("</table>").expect("end of table")];
    assert!(causes.contains("ess.r0_scale") && causes.contains("ess.ocv_offset"));
    for img in [
        "log1_battery_voltage_heldout.svg",
        "log1_residual_scatter.svg",
        "isolability.svg",
    ] {
        assert!(dom.contains(&format!("src=\"{img}\"")), "{img} in the DOM");
    }

    let shot = dir.join("shot.png");
    headless(
        &browser,
        &index,
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=1280,2400".into(),
        ],
    );
    let bytes = std::fs::metadata(&shot).map(|m| m.len()).unwrap_or(0);
    assert!(bytes > 10_000, "screenshot {} bytes", bytes);
    let png = std::fs::read(&shot).expect("png");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    if std::env::var_os("P2SIM_KEEP_SCREENSHOT").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    } else {
        println!("screenshot: {}", shot.display());
    }
}

#[test]
fn heat_map_of_fifteen_causes() {
    let dir = temp_dir("fifteen");
    let prov = provenance(&dir);
    let n = 15;
    let ids: Vec<String> = (0..n)
        .map(|k| format!("component_{k}.a_rather_long_parameter_name"))
        .collect();
    let correlation: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| 1.0 / (1.0 + (i as f64 - j as f64).abs()))
                .collect()
        })
        .collect();
    let d = json!({
        "isolability": {"ids": ids, "correlation": correlation, "threshold": 0.45, "groups": [ids[..3].to_vec()]}
    });
    write_diagnosis_report(&dir, "fifteen", &prov, &d, &[]).expect("report");
    let heat = assert_svg(&dir, "isolability.svg");
    assert_eq!(heat.matches("stroke=\"none\"").count(), 1 + n * n);
    // No values printed above 12 ids; the pairs next to the diagonal (0.5) are outlined.
    assert!(!heat.contains("\n0.50\n"));
    assert_eq!(
        heat.matches("fill=\"none\" stroke=\"#FFBE00\"").count(),
        2 * (n - 1)
    );
    // Labels abbreviated to 24 characters.
    assert!(heat.contains("\ncomponent_3.…ameter_name\n"), "{heat}");
    if std::env::var_os("P2SIM_KEEP_SCREENSHOT").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
}
