//! # plant-report
//!
//! For: the HTML report of a validation run. Depends on: the bench library
//! (`plant-testbenches`), the data crate (atomic writes) and plotters.
//!
//! The HTML validation report of a bench run: one self-contained page (no JavaScript, no
//! external resources) with a metrics table, an overlay / residual / histogram SVG plot and a
//! per-regime table for every compared signal, and the JSON of the same numbers.
//!
//! The diagnosis report of `p2sim diagnose --report` ([`write_diagnosis_report`]): the
//! verdict and the causes first, then overlays of the held-out part of every log, residual
//! scatter plots, the isolability heat map and the regression. Both pages open with a
//! [`Provenance`] header: tool, command line, data files with checksum and size, date.
//!
//! The plots are drawn by `plotters`' SVG backend with text as SVG `<text>` elements (generic
//! `sans-serif` family): no font file or fontconfig is needed to build or to write them.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde_json::Value;

use plant_testbenches::bench::BenchRun;
use plant_testbenches::metrics::Metrics;
use plant_testbenches::regimes::RegimeReport;

mod diagnosis;
mod provenance;

pub use diagnosis::{write_diagnosis_report, DiagnosisLog, MAX_LOGS};
pub use provenance::{format_utc, shell_join, DataFile, Provenance};

/// Points per plotted series at most (min/max bucketing above).
pub const MAX_POINTS: usize = 4000;

const OVERLAY_SIZE: (u32, u32) = (1200, 400);
const RESIDUAL_SIZE: (u32, u32) = (1200, 280);
const HISTOGRAM_SIZE: (u32, u32) = (700, 320);
const MEAS_COLOR: RGBColor = RGBColor(30, 30, 30);
const SIM_COLOR: RGBColor = RGBColor(214, 39, 40);
const RESIDUAL_COLOR: RGBColor = RGBColor(31, 119, 180);

/// The `generator` member of `report.json`: how a later run knows a folder holds a report.
pub const REPORT_GENERATOR: &str = "p2sim report";

/// Whether `name` is a file a report writes (`index.html`, `report.json`, `*.svg`).
pub fn is_report_file(name: &str) -> bool {
    name == "index.html" || name == "report.json" || name.ends_with(".svg")
}

/// Whether `dir` holds an earlier p2sim report: its `report.json` was written by p2sim
/// (`generator`, or the `title` and `plots` of reports written before it had one) and every
/// other file is one a report writes.
pub fn is_report_dir(dir: &Path) -> bool {
    let Ok(text) = plant_data::files::read_json_text(&dir.join("report.json")) else {
        return false;
    };
    let Ok(v) = serde_json::from_str::<Value>(&text) else {
        return false;
    };
    let ours = v.get("generator").and_then(Value::as_str) == Some(REPORT_GENERATOR)
        || (v.get("title").is_some() && v.get("plots").is_some());
    let only_report_files = std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().all(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            is_report_file(&name)
                || name.starts_with(".p2sim-")
                || (is_log_page_dir(&name) && is_report_dir(&e.path()))
        })
    });
    ours && only_report_files
}

/// Whether `name` is the folder of one log's page in a report over several logs
/// ([`write_report_index`]): `log` and a number.
fn is_log_page_dir(name: &str) -> bool {
    name.strip_prefix("log")
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// The folder, inside a report over several logs, of the page of log `k` (from 0).
pub fn log_page_dir(k: usize) -> String {
    format!("log{}", k + 1)
}

/// One log of a report over several logs: its file, the folder of its page (relative to the
/// report, [`log_page_dir`]), and its run.
pub struct LogPage<'a> {
    /// The log's file.
    pub data: &'a str,
    /// The folder of its page, relative to the report's.
    pub dir: String,
    /// The bench run on it.
    pub run: &'a BenchRun,
}

/// Writes the first page of a report over several logs into `dir` (whose `log<k>` folders
/// hold one page per log, written by [`write_report`]): the provenance header, each signal's
/// RMSE pooled over the logs (the root of the row-weighted mean square), and per log its
/// RMSE of each signal with a link to its page. `report.json` holds the same figures.
pub fn write_report_index(
    dir: &Path,
    title: &str,
    pages: &[LogPage<'_>],
    provenance: Option<&Provenance>,
) -> io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let mut signals: Vec<(String, String)> = Vec::new();
    for p in pages {
        for s in &p.run.signals {
            if !signals.iter().any(|(n, _)| *n == s.signal) {
                signals.push((s.signal.clone(), s.unit.clone()));
            }
        }
    }
    let rmse_of = |run: &BenchRun, name: &str| {
        run.signals
            .iter()
            .find(|s| s.signal == name)
            .map(|s| s.metrics.rmse)
    };
    let pooled =
        plant_testbenches::bench::pooled_rmse(&pages.iter().map(|p| p.run).collect::<Vec<_>>());
    let mut h = page_start(title, "");
    if let Some(p) = provenance {
        h.push_str(&provenance_html(p));
    }
    let _ = writeln!(
        h,
        "<p class=\"meta\">{} logs; each has its own page (overlays, residuals, regimes).</p>",
        pages.len()
    );
    h.push_str("<h2>Pooled over the logs</h2>\n<table>\n<tr><th>signal</th><th>unit</th><th>RMSE</th></tr>\n");
    for (name, unit) in &signals {
        let v = pooled.get(name).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td></tr>",
            esc(name),
            esc(unit),
            num(v)
        );
    }
    h.push_str("</table>\n<h2>Per log (RMSE)</h2>\n<table>\n<tr><th>log</th>");
    for (name, unit) in &signals {
        let _ = write!(h, "<th>{} [{}]</th>", esc(name), esc(unit));
    }
    h.push_str("</tr>\n");
    for p in pages {
        let _ = write!(
            h,
            "<tr><td><a href=\"{}/index.html\">{}</a></td>",
            esc(&p.dir),
            esc(p.data)
        );
        for (name, _) in &signals {
            let _ = write!(h, "<td class=\"n\">{}</td>", opt_num(rmse_of(p.run, name)));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n</body>\n</html>\n");
    let index = dir.join("index.html");
    plant_data::write_atomic(&index, h.as_bytes())?;
    let json = serde_json::json!({
        "generator": REPORT_GENERATOR,
        "title": title,
        "pooled_rmse": pooled,
        "logs": pages.iter().map(|p| serde_json::json!({"data": p.data, "page": format!("{}/index.html", p.dir)})).collect::<Vec<_>>(),
        "provenance": provenance.map(serde_json::to_value).transpose().map_err(io::Error::other)?,
    });
    let text = serde_json::to_string_pretty(&json).map_err(io::Error::other)?;
    plant_data::write_atomic(&dir.join("report.json"), (text + "\n").as_bytes())?;
    Ok(index)
}

/// The SVG files of one compared signal, relative to the report directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignalPlots {
    /// The LOG_SCHEMA name of the plotted signal.
    pub signal: String,
    /// Simulated and measured over time.
    pub overlay: String,
    /// Simulated minus measured over time.
    pub residual: String,
    /// Histogram of simulated minus measured.
    pub histogram: String,
}

/// Writes the report of `run` into `dir` (created when missing): `index.html`, three SVG files
/// per compared signal (`<signal>_overlay.svg`, `<signal>_residual.svg`,
/// `<signal>_histogram.svg`) and `report.json` (`run.to_json()` plus `title`, `regimes`,
/// `plots` and, when given, the keys of `extra_json`: an object's keys are merged at the top
/// level, replacing keys of the same name; any other value is stored as `extra`) and, when
/// given, `provenance`, which the page also shows as its header. Returns the path of
/// `index.html`.
pub fn write_report(
    dir: &Path,
    title: &str,
    run: &BenchRun,
    regimes: &[RegimeReport],
    extra_json: Option<&Value>,
    provenance: Option<&Provenance>,
) -> io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let plots = write_plots(dir, run)?;

    let html = render_html(title, run, regimes, &plots, provenance);
    let index = dir.join("index.html");
    plant_data::write_atomic(&index, html.as_bytes())?;

    let mut json = run.to_json();
    if let Some(obj) = json.as_object_mut() {
        obj.insert("generator".into(), Value::from(REPORT_GENERATOR));
        obj.insert("title".into(), Value::from(title));
        obj.insert(
            "regimes".into(),
            serde_json::to_value(regimes).map_err(io::Error::other)?,
        );
        let mut p = serde_json::Map::new();
        for sp in &plots {
            p.insert(
                sp.signal.clone(),
                serde_json::json!({ "overlay": sp.overlay, "residual": sp.residual, "histogram": sp.histogram }),
            );
        }
        obj.insert("plots".into(), Value::Object(p));
        if let Some(prov) = provenance {
            obj.insert(
                "provenance".into(),
                serde_json::to_value(prov).map_err(io::Error::other)?,
            );
        }
        match extra_json {
            Some(Value::Object(extra)) => {
                for (k, v) in extra {
                    obj.insert(k.clone(), v.clone());
                }
            }
            Some(other) => {
                obj.insert("extra".into(), other.clone());
            }
            None => {}
        }
    }
    let text = serde_json::to_string_pretty(&json).map_err(io::Error::other)?;
    plant_data::write_atomic(&dir.join("report.json"), (text + "\n").as_bytes())?;
    Ok(index)
}

/// Writes the three SVG plots of every compared signal of `run` into `dir`.
pub fn write_plots(dir: &Path, run: &BenchRun) -> io::Result<Vec<SignalPlots>> {
    let tr = &run.trace;
    let mut used = HashSet::new();
    let mut out = Vec::with_capacity(tr.signals.len());
    for (k, signal) in tr.signals.iter().enumerate() {
        let mut stem = file_stem(signal);
        if !used.insert(stem.clone()) {
            stem = format!("{stem}_{k}");
            used.insert(stem.clone());
        }
        let unit = tr.units.get(k).map(String::as_str).unwrap_or("");
        let sim = &tr.sim[k];
        let meas = &tr.meas[k];
        let residual: Vec<f64> = sim.iter().zip(meas).map(|(s, m)| s - m).collect();
        let plots = SignalPlots {
            signal: signal.clone(),
            overlay: format!("{stem}_overlay.svg"),
            residual: format!("{stem}_residual.svg"),
            histogram: format!("{stem}_histogram.svg"),
        };
        plant_data::write_atomic(
            &dir.join(&plots.overlay),
            overlay_svg(signal, unit, &tr.time, sim, meas)?.as_bytes(),
        )?;
        plant_data::write_atomic(
            &dir.join(&plots.residual),
            residual_svg(signal, unit, &tr.time, &residual)?.as_bytes(),
        )?;
        plant_data::write_atomic(
            &dir.join(&plots.histogram),
            histogram_svg(signal, unit, &residual)?.as_bytes(),
        )?;
        out.push(plots);
    }
    Ok(out)
}

/// `x`/`y` decimated to at most `max_points` points (at least 2) by min/max bucketing: rows
/// are split into `max_points / 2` equal buckets and each keeps its smallest and largest `y`
/// in row order, so that spikes stay visible. Rows where `x` or `y` is not finite are left
/// out; a bucket (or, without decimation, a row) with no finite point ends a segment, so that
/// gaps are not bridged by a line. Every returned segment is non-empty.
pub fn decimate_minmax(x: &[f64], y: &[f64], max_points: usize) -> Vec<Vec<(f64, f64)>> {
    let n = x.len().min(y.len());
    let ok = |k: usize| x[k].is_finite() && y[k].is_finite();
    let finite = (0..n).filter(|&k| ok(k)).count();
    let mut segs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut flush = |cur: &mut Vec<(f64, f64)>| {
        if !cur.is_empty() {
            segs.push(std::mem::take(cur));
        }
    };
    if finite <= max_points.max(2) {
        for k in 0..n {
            if ok(k) {
                cur.push((x[k], y[k]));
            } else {
                flush(&mut cur);
            }
        }
    } else {
        let buckets = (max_points / 2).max(1);
        for b in 0..buckets {
            let (a, e) = (b * n / buckets, (b + 1) * n / buckets);
            let (mut lo, mut hi): (Option<usize>, Option<usize>) = (None, None);
            for k in (a..e).filter(|&k| ok(k)) {
                if lo.is_none_or(|i| y[k] < y[i]) {
                    lo = Some(k);
                }
                if hi.is_none_or(|i| y[k] > y[i]) {
                    hi = Some(k);
                }
            }
            match (lo, hi) {
                (Some(i), Some(j)) => {
                    let (p, q) = if i <= j { (i, j) } else { (j, i) };
                    cur.push((x[p], y[p]));
                    if q != p {
                        cur.push((x[q], y[q]));
                    }
                }
                _ => flush(&mut cur),
            }
        }
    }
    flush(&mut cur);
    segs
}

fn plot_err<E: std::fmt::Display>(e: E) -> io::Error {
    io::Error::other(format!("plot: {e}"))
}

/// Finite min and max of the values.
fn finite_range<'a>(values: impl IntoIterator<Item = &'a f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, &v| match acc {
            None => Some((v, v)),
            Some((a, b)) => Some((a.min(v), b.max(v))),
        })
}

/// A plot range around `[lo, hi]`: 5 % padding; a degenerate range widened.
fn padded(range: Option<(f64, f64)>) -> (f64, f64) {
    match range {
        None => (-1.0, 1.0),
        Some((lo, hi)) => {
            let span = hi - lo;
            if span <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) || span <= f64::MIN_POSITIVE {
                let d = (lo.abs() * 0.05).max(1e-6);
                (lo - d, hi + d)
            } else {
                (lo - 0.05 * span, hi + 0.05 * span)
            }
        }
    }
}

fn time_range(time: &[f64]) -> (f64, f64) {
    match finite_range(time) {
        Some((a, b)) if b > a => (a, b),
        other => padded(other),
    }
}

/// An axis tick label with as many decimals as ticks about `span / 10` apart need.
fn axis_label(v: f64, span: f64) -> String {
    let step = span.abs() / 10.0;
    let d = if step.is_finite() && step > 0.0 {
        (-step.log10().floor()).clamp(0.0, 9.0) as usize
    } else {
        3
    };
    let s = format!("{v:.d$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".into()
    } else {
        s
    }
}

/// The series legend of every plot: upper right, on a translucent white box.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> io::Result<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(plot_err)
}

/// A white chart over time `x` and values `y` with the caption, labelled axes and a light
/// mesh: the frame of the overlay and residual plots.
fn time_chart<'a, DB: DrawingBackend + 'a>(
    root: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: String,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    y_label: String,
) -> io::Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    root.fill(&WHITE).map_err(plot_err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| axis_label(*v, x1 - x0))
        .y_label_formatter(&|v| axis_label(*v, y1 - y0))
        .x_desc("time, s")
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

fn y_desc(signal: &str, unit: &str) -> String {
    if unit.is_empty() || unit == "-" {
        signal.to_string()
    } else {
        format!("{signal}, {unit}")
    }
}

fn overlay_svg(
    signal: &str,
    unit: &str,
    time: &[f64],
    sim: &[f64],
    meas: &[f64],
) -> io::Result<String> {
    let (x0, x1) = time_range(time);
    let (y0, y1) = padded(finite_range(sim.iter().chain(meas)));
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, OVERLAY_SIZE).into_drawing_area();
        let mut chart = time_chart(
            &root,
            format!("{signal}: simulated vs measured"),
            (x0, x1),
            (y0, y1),
            y_desc(signal, unit),
        )?;
        for (name, values, color, width) in [
            ("measured", meas, MEAS_COLOR, 2),
            ("simulated", sim, SIM_COLOR, 1),
        ] {
            let style = color.stroke_width(width);
            chart
                .draw_series(LineSeries::new(Vec::<(f64, f64)>::new(), style))
                .map_err(plot_err)?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            for seg in decimate_minmax(time, values, MAX_POINTS) {
                chart
                    .draw_series(LineSeries::new(seg, style))
                    .map_err(plot_err)?;
            }
        }
        draw_legend(&mut chart)?;
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

fn residual_svg(signal: &str, unit: &str, time: &[f64], residual: &[f64]) -> io::Result<String> {
    let (x0, x1) = time_range(time);
    let (mut y0, mut y1) = padded(finite_range(residual));
    // Keep the zero line in view.
    y0 = y0.min(0.0);
    y1 = y1.max(0.0);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, RESIDUAL_SIZE).into_drawing_area();
        let mut chart = time_chart(
            &root,
            format!("{signal}: residual (simulated - measured)"),
            (x0, x1),
            (y0, y1),
            y_desc("error", unit),
        )?;
        chart
            .draw_series(LineSeries::new(
                vec![(x0, 0.0), (x1, 0.0)],
                RGBColor(120, 120, 120).stroke_width(1),
            ))
            .map_err(plot_err)?;
        let style = RESIDUAL_COLOR.stroke_width(1);
        for seg in decimate_minmax(time, residual, MAX_POINTS) {
            chart
                .draw_series(LineSeries::new(seg, style))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// The `q`-quantile (0..1) of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos.fract());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

fn histogram_svg(signal: &str, unit: &str, residual: &[f64]) -> io::Result<String> {
    let mut e: Vec<f64> = residual.iter().copied().filter(|v| v.is_finite()).collect();
    e.sort_by(f64::total_cmp);
    // Bins over the 0.1..99.9 % quantiles; the tails go into the edge bins.
    let (lo, hi, clipped) = if e.is_empty() {
        (-1.0, 1.0, false)
    } else {
        let (a, b) = (quantile(&e, 0.001), quantile(&e, 0.999));
        let clipped = e[0] < a || e[e.len() - 1] > b;
        let (a, b) = if b - a > 1e-12 * a.abs().max(b.abs()).max(1e-300) {
            (a, b)
        } else {
            padded(Some((a, b)))
        };
        (a, b, clipped)
    };
    let bins = ((e.len() as f64).sqrt().ceil() as usize).clamp(5, 60);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &v in &e {
        let b = ((v - lo) / width).floor();
        let b = if b.is_finite() {
            (b.max(0.0) as usize).min(bins - 1)
        } else {
            0
        };
        counts[b] += 1;
    }
    let cmax = counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let mean = if e.is_empty() {
        f64::NAN
    } else {
        e.iter().sum::<f64>() / e.len() as f64
    };
    let caption = if clipped {
        format!("{signal}: error histogram (edge bins hold the 0.1 % tails)")
    } else {
        format!("{signal}: error histogram")
    };
    let (x0, x1) = (
        lo.min(0.0) - 0.02 * (hi - lo),
        hi.max(0.0) + 0.02 * (hi - lo),
    );
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, HISTOGRAM_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..cmax * 1.08)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_label_formatter(&|v| axis_label(*v, x1 - x0))
            .y_label_formatter(&|v| axis_label(*v, cmax * 1.08))
            .x_desc(if unit.is_empty() || unit == "-" {
                "simulated - measured".to_string()
            } else {
                format!("simulated - measured, {unit}")
            })
            .y_desc("samples")
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, &c)| c > 0)
                    .map(|(b, &c)| {
                        let a = lo + b as f64 * width;
                        Rectangle::new(
                            [(a, 0.0), (a + width, c as f64)],
                            RESIDUAL_COLOR.mix(0.75).filled(),
                        )
                    }),
            )
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                vec![(0.0, 0.0), (0.0, cmax * 1.08)],
                RGBColor(120, 120, 120).stroke_width(1),
            ))
            .map_err(plot_err)?;
        if mean.is_finite() {
            let style = SIM_COLOR.stroke_width(2);
            chart
                .draw_series(LineSeries::new(
                    vec![(mean, 0.0), (mean, cmax * 1.08)],
                    style,
                ))
                .map_err(plot_err)?
                .label("bias (mean error)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            draw_legend(&mut chart)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// `signal` with every character outside `[A-Za-z0-9_-]` replaced by `_`.
fn file_stem(signal: &str) -> String {
    let s: String = signal
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "signal".into()
    } else {
        s
    }
}

/// HTML-escaped text.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A number with about four significant digits (`-` when not finite).
fn num(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.3e}");
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    format!("{v:.decimals$}")
}

fn opt_num(v: Option<f64>) -> String {
    v.map(num).unwrap_or_else(|| "-".into())
}

const STYLE: &str = "body{font-family:sans-serif;margin:24px auto;max-width:1240px;padding:0 12px;color:#222}\
h1{font-size:1.6em;margin-bottom:0.2em}h2{margin-top:1.6em;border-bottom:1px solid #ccc;padding-bottom:0.2em}\
h3{font-size:1.05em;margin-top:1.2em}\
table{border-collapse:collapse;margin:0.6em 0;font-size:0.92em}\
th,td{border:1px solid #ccc;padding:3px 8px}th{background:#f2f2f2;text-align:left}\
td.n{text-align:right;font-variant-numeric:tabular-nums}\
td.bar{width:140px}td.bar span{display:block;height:10px;background:#d62728;opacity:0.7}\
tr.fam td{border-top:2px solid #999}\
img{max-width:100%;height:auto;display:block;margin:0.6em 0;border:1px solid #eee}\
p.meta{color:#555;margin-top:0}nav a{margin-right:1em}\
header.prov{background:#f7f7f7;border:1px solid #ddd;padding:4px 10px;margin:0.4em 0 1em}\
header.prov table{margin:0.3em 0;font-size:0.88em}header.prov th,header.prov td{border:none;background:none;padding:1px 8px 1px 0;vertical-align:top}header.prov th{white-space:nowrap}\
header.prov code{word-break:break-all}span.sum{color:#555}";

fn metrics_header(html: &mut String, first: &str) {
    let _ = writeln!(
        html,
        "<tr><th>{first}</th><th>unit</th><th>RMSE</th><th>MAE</th><th>max |error|</th><th>bias</th><th>samples</th><th>final error</th><th>final error, %</th></tr>"
    );
}

fn metrics_row(html: &mut String, first: &str, unit: &str, m: &Metrics) {
    let _ = writeln!(
        html,
        "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
        esc(first),
        esc(unit),
        num(m.rmse),
        num(m.mae),
        num(m.max_abs),
        num(m.bias),
        m.n,
        opt_num(m.final_error),
        opt_num(m.final_error_pct)
    );
}

fn anchor(signal: &str) -> String {
    format!("sig-{}", file_stem(signal))
}

/// The start of a page: doctype, head with the style sheet (and `extra_style` rules), and the
/// title as its heading.
fn page_start(title: &str, extra_style: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}{extra_style}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        esc(title),
        esc(title)
    )
}

/// The provenance header of a page: tool, command line, data files with checksum and size,
/// date.
fn provenance_html(p: &Provenance) -> String {
    let mut h = String::from("<header class=\"prov\" id=\"provenance\">\n<table>\n");
    let _ = writeln!(h, "<tr><th>tool</th><td>{}</td></tr>", esc(&p.tool));
    let _ = writeln!(
        h,
        "<tr><th>command line</th><td><code>{}</code></td></tr>",
        esc(&p.command_line)
    );
    if p.data.is_empty() {
        h.push_str("<tr><th>data</th><td>—</td></tr>\n");
    }
    for (k, f) in p.data.iter().enumerate() {
        let _ = writeln!(
            h,
            "<tr><th>{}</th><td><code>{}</code><br><span class=\"sum\">SHA-256 <code>{}</code>, {}</span></td></tr>",
            if k == 0 { "data" } else { "" },
            esc(&f.path),
            esc(&f.sha256),
            bytes_text(f.bytes)
        );
    }
    let _ = writeln!(
        h,
        "<tr><th>date (UTC)</th><td>{}</td></tr>\n</table>\n</header>",
        esc(&p.date_utc)
    );
    h
}

/// A size in bytes with a binary-prefixed approximation above 1 KiB.
fn bytes_text(n: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if n < 1024 {
        return format!("{n} bytes");
    }
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{n} bytes ({v:.1} {})", UNITS[u - 1])
}

fn render_html(
    title: &str,
    run: &BenchRun,
    regimes: &[RegimeReport],
    plots: &[SignalPlots],
    provenance: Option<&Provenance>,
) -> String {
    let mut h = page_start(title, "");
    if let Some(p) = provenance {
        h.push_str(&provenance_html(p));
    }
    let _ = writeln!(
        h,
        "<p class=\"meta\">{} bench on <code>{}</code>: {} steps, {} s simulated, {} rows compared{}</p>",
        esc(&run.bench),
        esc(&run.data),
        run.steps,
        num(run.duration_s),
        run.trace.time.len(),
        if run.loop_failures > 0 { format!(", <strong>{} algebraic-loop solves did not converge</strong>", run.loop_failures) } else { String::new() }
    );

    // Summary.
    h.push_str("<h2>Summary</h2>\n<table>\n");
    metrics_header(&mut h, "signal");
    for s in &run.signals {
        metrics_row(&mut h, &s.signal, &s.unit, &s.metrics);
    }
    h.push_str("</table>\n<nav>");
    for p in plots {
        let _ = write!(
            h,
            "<a href=\"#{}\">{}</a>",
            anchor(&p.signal),
            esc(&p.signal)
        );
    }
    if !regimes.is_empty() {
        h.push_str("<a href=\"#regimes\">regimes</a>");
    }
    h.push_str("</nav>\n");

    // One section per signal.
    for p in plots {
        let report = run.signals.iter().find(|s| s.signal == p.signal);
        let unit = report.map(|r| r.unit.as_str()).unwrap_or("");
        let _ = writeln!(
            h,
            "<h2 id=\"{}\">{}{}</h2>",
            anchor(&p.signal),
            esc(&p.signal),
            if unit.is_empty() {
                String::new()
            } else {
                format!(" ({})", esc(unit))
            }
        );
        if let Some(r) = report {
            h.push_str("<table>\n");
            metrics_header(&mut h, "signal");
            metrics_row(&mut h, &r.signal, &r.unit, &r.metrics);
            h.push_str("</table>\n");
        }
        for (file, alt) in [
            (&p.overlay, "simulated and measured over time"),
            (&p.residual, "residual over time"),
            (&p.histogram, "error histogram"),
        ] {
            let _ = writeln!(
                h,
                "<img src=\"{}\" alt=\"{}: {alt}\">",
                esc(file),
                esc(&p.signal)
            );
        }
    }

    // Regimes.
    h.push_str("<h2 id=\"regimes\">Regimes</h2>\n");
    if regimes.is_empty() {
        h.push_str("<p>The log has none of the columns that define operating regimes (or no regime holds enough rows).</p>\n");
    } else {
        h.push_str("<p>Rows split by operating regime, each defined from the measured log; regimes with fewer than ");
        let _ = writeln!(h, "{} rows are left out. The bar shows the RMSE relative to the worst regime of the signal.</p>", plant_testbenches::regimes::MIN_SAMPLES);
        for sig in &run.trace.signals {
            let unit = run
                .signals
                .iter()
                .find(|s| &s.signal == sig)
                .map(|s| s.unit.as_str())
                .unwrap_or("");
            let worst = regimes
                .iter()
                .filter_map(|r| r.metrics(sig))
                .map(|m| m.rmse)
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            let _ = writeln!(
                h,
                "<h3>{}{}</h3>",
                esc(sig),
                if unit.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", esc(unit))
                }
            );
            h.push_str("<table>\n<tr><th>family</th><th>regime</th><th>rows</th><th>share, %</th><th>RMSE</th><th></th><th>MAE</th><th>max |error|</th><th>bias</th><th>samples</th></tr>\n");
            let mut last_family = "";
            for r in regimes {
                let Some(m) = r.metrics(sig) else { continue };
                let new_family = r.family != last_family;
                last_family = &r.family;
                let bar = if worst > 0.0 && m.rmse.is_finite() {
                    100.0 * m.rmse / worst
                } else {
                    0.0
                };
                let _ = writeln!(
                    h,
                    "<tr{}><td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{:.1}</td><td class=\"n\">{}</td><td class=\"bar\"><span style=\"width:{bar:.0}%\"></span></td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
                    if new_family { " class=\"fam\"" } else { "" },
                    if new_family { esc(&r.family) } else { String::new() },
                    esc(&r.regime),
                    r.samples,
                    r.share_pct,
                    num(m.rmse),
                    num(m.mae),
                    num(m.max_abs),
                    num(m.bias),
                    m.n
                );
            }
            h.push_str("</table>\n");
        }
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_spikes_and_bounds_points() {
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let mut y = vec![0.0; n];
        y[54_321] = 10.0;
        y[77_777] = -5.0;
        y[20_000..30_000].fill(f64::NAN);
        let segs = decimate_minmax(&x, &y, MAX_POINTS);
        let pts: Vec<(f64, f64)> = segs.iter().flatten().copied().collect();
        assert!(pts.len() <= MAX_POINTS);
        assert!(pts.contains(&(54_321.0, 10.0)));
        assert!(pts.contains(&(77_777.0, -5.0)));
        assert_eq!(segs.len(), 2, "the NaN gap splits the series");
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0));
        // Short series kept as is.
        assert_eq!(
            decimate_minmax(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 3.0], MAX_POINTS),
            vec![vec![(0.0, 1.0)], vec![(2.0, 3.0)]]
        );
    }

    #[test]
    fn numbers_and_escaping() {
        assert_eq!(num(1.23456), "1.235");
        assert_eq!(num(1234.4), "1234");
        assert_eq!(num(0.0001234), "1.234e-4");
        assert_eq!(num(f64::NAN), "-");
        assert_eq!(axis_label(4500.0, 4800.0), "4500");
        assert_eq!(axis_label(-0.0001, 0.7), "0");
        assert_eq!(axis_label(-0.1, 0.7), "-0.10");
        assert_eq!(esc("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
