//! The diagnosis report of `p2sim diagnose --report`: the verdict and the causes, the held-out
//! overlays of every log, residual scatter plots, the isolability heat map and the regression.
//!
//! Every member of the diagnosis JSON is optional: a missing one shows as `—` or leaves its
//! section out.

use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde_json::{Map, Value};

use plant_testbenches::bench::BenchRun;

use crate::{
    axis_label, decimate_minmax, draw_legend, esc, file_stem, finite_range, num, padded,
    page_start, plot_err, provenance_html, time_chart, time_range, y_desc, Provenance, MAX_POINTS,
    MEAS_COLOR, REPORT_GENERATOR, RESIDUAL_COLOR, SIM_COLOR,
};

/// Logs plotted at most; the page says how many more there were.
pub const MAX_LOGS: usize = 6;

/// What shows in a table cell for a missing value.
const MISSING: &str = "—";
const HELDOUT_SIZE: (u32, u32) = (1200, 380);
const SCATTER_SIZE: (u32, u32) = (900, 420);
const BASELINE_COLOR: RGBColor = RESIDUAL_COLOR;
const HELDOUT_POINT_COLOR: RGBColor = RGBColor(255, 127, 14);
/// The held-out plot shows this share of the held-out span before the split as well.
const MARGIN_SHARE: f64 = 0.25;
/// The outline of heat map cells above the threshold: amber, visible on white and dark red.
const OUTLINE_COLOR: RGBColor = RGBColor(255, 190, 0);
/// Longest row or column label of the heat map, characters.
const MAX_LABEL: usize = 24;

/// One log of a diagnosis, as the report plots it.
#[derive(Debug, Clone)]
pub struct DiagnosisLog<'a> {
    /// The log's path or name as the page shows it.
    pub data: String,
    /// The bench run of the model before any extension.
    pub baseline: &'a BenchRun,
    /// The bench run of the extended model; `None` when no cause was accepted.
    pub extended: Option<&'a BenchRun>,
    /// The first held-out time, s; `None` when the whole log is held out.
    pub split_time_s: Option<f64>,
    /// Whether every row of the log is held out (then the whole log is plotted).
    pub whole_log_held_out: bool,
    /// A regressor to plot the baseline residual of the primary signal against: its name with
    /// unit and its values aligned to `baseline.trace.time`.
    pub regressor: Option<(String, Vec<f64>)>,
}

/// The plots of one log, file names relative to the report directory.
struct LogPlots {
    data: String,
    /// (signal, file) of the held-out overlays.
    overlays: Vec<(String, String)>,
    scatter: Option<String>,
}

/// Writes the diagnosis report into `dir` (created when missing): `index.html`, the SVG plots
/// (a held-out overlay per log and compared signal, `log<k>_<signal>_heldout.svg`; a residual
/// scatter per log with a regressor, `log<k>_residual_scatter.svg`; `isolability.svg`) and
/// `report.json`: the members of `diagnosis` (an object; any other value is stored as
/// `diagnosis`) with `generator`, `title`, `provenance` and `plots`. At most [`MAX_LOGS`]
/// logs are plotted. Returns the path of `index.html`.
pub fn write_diagnosis_report(
    dir: &Path,
    title: &str,
    provenance: &Provenance,
    diagnosis: &Value,
    logs: &[DiagnosisLog<'_>],
) -> io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let mut log_plots = Vec::new();
    for (k, log) in logs.iter().take(MAX_LOGS).enumerate() {
        log_plots.push(write_log_plots(dir, k + 1, log)?);
    }
    let isolability = match isolability_of(diagnosis) {
        Some(iso) => {
            let file = "isolability.svg".to_string();
            plant_data::write_atomic(&dir.join(&file), heat_map_svg(&iso)?.as_bytes())?;
            Some((iso, file))
        }
        None => None,
    };

    let html = render(
        title,
        provenance,
        diagnosis,
        logs.first()
            .map(|l| l.baseline.trace.signals.as_slice())
            .unwrap_or_default(),
        logs.len(),
        &log_plots,
        isolability.as_ref(),
    );
    let index = dir.join("index.html");
    plant_data::write_atomic(&index, html.as_bytes())?;

    let mut json = match diagnosis {
        Value::Object(o) => o.clone(),
        other => {
            let mut o = Map::new();
            o.insert("diagnosis".into(), other.clone());
            o
        }
    };
    json.insert("generator".into(), Value::from(REPORT_GENERATOR));
    json.insert("title".into(), Value::from(title));
    json.insert(
        "provenance".into(),
        serde_json::to_value(provenance).map_err(io::Error::other)?,
    );
    let logs_json: Vec<Value> = log_plots
        .iter()
        .map(|p| {
            let overlays: Map<String, Value> = p
                .overlays
                .iter()
                .map(|(s, f)| (s.clone(), Value::from(f.as_str())))
                .collect();
            let mut o = Map::new();
            o.insert("data".into(), Value::from(p.data.as_str()));
            o.insert("heldout".into(), Value::Object(overlays));
            if let Some(s) = &p.scatter {
                o.insert("residual_scatter".into(), Value::from(s.as_str()));
            }
            Value::Object(o)
        })
        .collect();
    let mut plots = Map::new();
    plots.insert("logs".into(), Value::Array(logs_json));
    if let Some((_, f)) = &isolability {
        plots.insert("isolability".into(), Value::from(f.as_str()));
    }
    json.insert("plots".into(), Value::Object(plots));
    let text = serde_json::to_string_pretty(&Value::Object(json)).map_err(io::Error::other)?;
    plant_data::write_atomic(&dir.join("report.json"), (text + "\n").as_bytes())?;
    Ok(index)
}

/// The time span the held-out plot of `log` shows.
fn window(log: &DiagnosisLog<'_>) -> (f64, f64) {
    let (t0, t1) = time_range(&log.baseline.trace.time);
    match log.split_time_s {
        Some(s) if !log.whole_log_held_out && s.is_finite() && s > t0 && s < t1 => {
            ((s - MARGIN_SHARE * (t1 - s)).max(t0), t1)
        }
        _ => (t0, t1),
    }
}

/// The rows of `time`/`values` inside `[a, b]`.
fn windowed(time: &[f64], values: &[f64], (a, b): (f64, f64)) -> (Vec<f64>, Vec<f64>) {
    time.iter()
        .zip(values)
        .filter(|(t, _)| (a..=b).contains(*t))
        .map(|(t, v)| (*t, *v))
        .unzip()
}

fn write_log_plots(dir: &Path, k: usize, log: &DiagnosisLog<'_>) -> io::Result<LogPlots> {
    let tr = &log.baseline.trace;
    let win = window(log);
    let split = if log.whole_log_held_out {
        None
    } else {
        log.split_time_s.filter(|s| s.is_finite())
    };
    let mut used = std::collections::HashSet::new();
    let mut overlays = Vec::new();
    for (j, signal) in tr.signals.iter().enumerate() {
        let (Some(sim), Some(meas)) = (tr.sim.get(j), tr.meas.get(j)) else {
            continue;
        };
        let mut stem = file_stem(signal);
        if !used.insert(stem.clone()) {
            stem = format!("{stem}_{j}");
            used.insert(stem.clone());
        }
        let unit = tr.units.get(j).map(String::as_str).unwrap_or("");
        let extended = log.extended.and_then(|e| {
            let i = e.trace.signals.iter().position(|s| s == signal)?;
            Some(windowed(&e.trace.time, e.trace.sim.get(i)?, win))
        });
        let file = format!("log{k}_{stem}_heldout.svg");
        let svg = heldout_svg(
            signal,
            unit,
            windowed(&tr.time, meas, win),
            windowed(&tr.time, sim, win),
            extended,
            win,
            split,
        )?;
        plant_data::write_atomic(&dir.join(&file), svg.as_bytes())?;
        overlays.push((signal.clone(), file));
    }
    let mut scatter = None;
    if let (Some((name, x)), Some(sim), Some(meas)) =
        (&log.regressor, tr.sim.first(), tr.meas.first())
    {
        let signal = tr.signals.first().map(String::as_str).unwrap_or("signal");
        let unit = tr.units.first().map(String::as_str).unwrap_or("");
        let residual: Vec<f64> = sim.iter().zip(meas).map(|(s, m)| s - m).collect();
        let held: Vec<bool> = tr
            .time
            .iter()
            .map(|&t| log.whole_log_held_out || split.is_some_and(|s| t >= s))
            .collect();
        let file = format!("log{k}_residual_scatter.svg");
        let svg = scatter_svg(signal, unit, name, x, &residual, &held)?;
        plant_data::write_atomic(&dir.join(&file), svg.as_bytes())?;
        scatter = Some(file);
    }
    Ok(LogPlots {
        data: log.data.clone(),
        overlays,
        scatter,
    })
}

type Series = (Vec<f64>, Vec<f64>);

/// Measured, baseline and (when given) extended over the window, with the train part shaded
/// and a dashed line at the split.
fn heldout_svg(
    signal: &str,
    unit: &str,
    meas: Series,
    baseline: Series,
    extended: Option<Series>,
    (x0, x1): (f64, f64),
    split: Option<f64>,
) -> io::Result<String> {
    let all = meas
        .1
        .iter()
        .chain(&baseline.1)
        .chain(extended.iter().flat_map(|e| e.1.iter()));
    let (y0, y1) = padded(finite_range(all));
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, HELDOUT_SIZE).into_drawing_area();
        let caption = match split {
            Some(_) => format!("{signal}: held-out part"),
            None => format!("{signal}: whole log (held out)"),
        };
        let mut chart = time_chart(&root, caption, (x0, x1), (y0, y1), y_desc(signal, unit))?;
        let split = split.filter(|s| *s > x0 && *s < x1);
        if let Some(s) = split {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, y0), (s, y1)],
                    RGBColor(0, 0, 0).mix(0.05).filled(),
                )))
                .map_err(plot_err)?;
        }
        let mut lines = vec![
            ("measured", meas, MEAS_COLOR, 2),
            ("baseline", baseline, BASELINE_COLOR, 1),
        ];
        if let Some(e) = extended {
            lines.push(("extended", e, SIM_COLOR, 1));
        }
        for (name, (t, v), color, width) in lines {
            let style = color.stroke_width(width);
            chart
                .draw_series(LineSeries::new(Vec::<(f64, f64)>::new(), style))
                .map_err(plot_err)?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            for seg in decimate_minmax(&t, &v, MAX_POINTS) {
                chart
                    .draw_series(LineSeries::new(seg, style))
                    .map_err(plot_err)?;
            }
        }
        if let Some(s) = split {
            let grey = RGBColor(90, 90, 90);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(s, y0), (s, y1)],
                    6,
                    4,
                    grey.stroke_width(1),
                ))
                .map_err(plot_err)?;
            let style = ("sans-serif", 16)
                .into_font()
                .color(&grey)
                .pos(Pos::new(HPos::Center, VPos::Top));
            chart
                .draw_series(std::iter::once(Text::new(
                    "train | held out",
                    (s, y1),
                    style,
                )))
                .map_err(plot_err)?;
        }
        draw_legend(&mut chart)?;
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// The baseline residual of `signal` against the regressor `x`, train and held-out rows in
/// two colours; at most [`MAX_POINTS`] points, every n-th row.
fn scatter_svg(
    signal: &str,
    unit: &str,
    regressor: &str,
    x: &[f64],
    residual: &[f64],
    held: &[bool],
) -> io::Result<String> {
    let rows: Vec<usize> = (0..x.len().min(residual.len()))
        .filter(|&k| x[k].is_finite() && residual[k].is_finite())
        .collect();
    let stride = rows.len().div_ceil(MAX_POINTS).max(1);
    let pts: Vec<(f64, f64, bool)> = rows
        .iter()
        .step_by(stride)
        .map(|&k| (x[k], residual[k], held.get(k).copied().unwrap_or(false)))
        .collect();
    let (x0, x1) = padded(finite_range(pts.iter().map(|p| &p.0)));
    let (mut y0, mut y1) = padded(finite_range(pts.iter().map(|p| &p.1)));
    y0 = y0.min(0.0);
    y1 = y1.max(0.0);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, SCATTER_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{signal}: baseline residual against {regressor}"),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_label_formatter(&|v| axis_label(*v, x1 - x0))
            .y_label_formatter(&|v| axis_label(*v, y1 - y0))
            .x_desc(regressor)
            .y_desc(y_desc(&format!("{signal} residual (sim - meas)"), unit))
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                vec![(x0, 0.0), (x1, 0.0)],
                RGBColor(120, 120, 120).stroke_width(1),
            ))
            .map_err(plot_err)?;
        for (name, is_held, color) in [
            ("train rows", false, BASELINE_COLOR),
            ("held-out rows", true, HELDOUT_POINT_COLOR),
        ] {
            let style = color.mix(0.6).filled();
            let series: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.2 == is_held)
                .map(|p| (p.0, p.1))
                .collect();
            if series.is_empty() {
                continue;
            }
            chart
                .draw_series(series.into_iter().map(|p| Circle::new(p, 2, style)))
                .map_err(plot_err)?
                .label(name)
                .legend(move |(x, y)| Circle::new((x + 12, y), 3, style));
        }
        draw_legend(&mut chart)?;
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// `diagnosis["isolability"]`, read tolerantly.
struct Isolability {
    ids: Vec<String>,
    /// `correlation[i][j]`; `None` where missing or not a finite number.
    correlation: Vec<Vec<Option<f64>>>,
    threshold: Option<f64>,
    groups: Vec<Vec<String>>,
}

fn isolability_of(d: &Value) -> Option<Isolability> {
    let iso = d.get("isolability")?;
    let ids: Vec<String> = iso
        .get("ids")?
        .as_array()?
        .iter()
        .map(|v| {
            v.as_str()
                .map(String::from)
                .unwrap_or_else(|| v.to_string())
        })
        .collect();
    if ids.is_empty() {
        return None;
    }
    let rows = iso.get("correlation").and_then(Value::as_array);
    let correlation = (0..ids.len())
        .map(|i| {
            (0..ids.len())
                .map(|j| {
                    rows.and_then(|r| r.get(i))
                        .and_then(|r| r.get(j))
                        .and_then(Value::as_f64)
                        .filter(|v| v.is_finite())
                })
                .collect()
        })
        .collect();
    let groups = iso
        .get("groups")
        .and_then(Value::as_array)
        .map(|gs| {
            gs.iter()
                .filter_map(Value::as_array)
                .map(|g| g.iter().map(plain).collect())
                .collect()
        })
        .unwrap_or_default();
    Some(Isolability {
        ids,
        correlation,
        threshold: iso
            .get("threshold")
            .and_then(Value::as_f64)
            .filter(|v| v.is_finite()),
        groups,
    })
}

fn num_tick(v: f64) -> String {
    if v == v.round() {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// `s` cut to `max` characters (at least 3) by an ellipsis in the middle: ids often differ
/// at either end (the component, the parameter).
fn abbreviate(s: &str, max: usize) -> String {
    let chars: Vec<char> = s.chars().collect();
    let max = max.max(3);
    if chars.len() <= max {
        return s.to_string();
    }
    let head = (max - 1).div_ceil(2);
    let tail = max - 1 - head;
    let mut o: String = chars[..head].iter().collect();
    o.push('…');
    o.extend(&chars[chars.len() - tail..]);
    o
}

/// The heat map colour of `v` in 0..1: white to dark red.
fn heat(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * v).round() as u8;
    RGBColor(lerp(255.0, 140.0), lerp(255.0, 0.0), lerp(255.0, 0.0))
}

/// The isolability matrix as a heat map: one filled square per cell (grey where the value is
/// missing), the value printed in each cell up to 12 ids, off-diagonal cells above the
/// threshold outlined, ids as row labels and rotated column labels, and a colour scale.
fn heat_map_svg(iso: &Isolability) -> io::Result<String> {
    let n = iso.ids.len();
    let cell: i32 = if n <= 8 {
        56
    } else if n <= 12 {
        44
    } else {
        34
    };
    let labels: Vec<String> = iso.ids.iter().map(|s| abbreviate(s, MAX_LABEL)).collect();
    let chars = labels.iter().map(|s| s.chars().count()).max().unwrap_or(1) as i32;
    // About 7.5 px per character at the 16 px label font (12.9 px in the SVG).
    let label_px = (15 * chars) / 2 + 16;
    let (left, top) = (label_px + 12, label_px + 44);
    let grid = cell * n as i32;
    let bar_x = left + grid + 28;
    // Room for the scale's labels, "0.95 threshold" the longest.
    let width = (bar_x + 18 + 130).max(460);
    let height = top + grid + 24;
    let mut buf = String::new();
    {
        let root =
            SVGBackend::with_string(&mut buf, (width as u32, height as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let dark = RGBColor(40, 40, 40);
        let font = |size: i32, color: RGBColor, pos: Pos| {
            ("sans-serif", size).into_font().color(&color).pos(pos)
        };
        root.draw(&Text::new(
            "isolability: |cosine| between the causes' effects",
            (12, 8),
            font(20, dark, Pos::new(HPos::Left, VPos::Top)),
        ))
        .map_err(plot_err)?;
        for (i, row) in iso.correlation.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let (x, y) = (left + cell * j as i32, top + cell * i as i32);
                let fill = v.map(heat).unwrap_or(RGBColor(205, 205, 205));
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell, y + cell)],
                    fill.filled(),
                ))
                .map_err(plot_err)?;
                if n <= 12 {
                    let (text, color) = match v {
                        Some(v) => (format!("{v:.2}"), if *v > 0.55 { WHITE } else { dark }),
                        None => (MISSING.to_string(), dark),
                    };
                    root.draw(&Text::new(
                        text,
                        (x + cell / 2, y + cell / 2),
                        font(15, color, Pos::new(HPos::Center, VPos::Center)),
                    ))
                    .map_err(plot_err)?;
                }
            }
        }
        // Cell borders, then the outlines above the threshold on top of them.
        let line = RGBColor(255, 255, 255).stroke_width(1);
        for k in 0..=n as i32 {
            let p = cell * k;
            root.draw(&PathElement::new(
                vec![(left + p, top), (left + p, top + grid)],
                line,
            ))
            .map_err(plot_err)?;
            root.draw(&PathElement::new(
                vec![(left, top + p), (left + grid, top + p)],
                line,
            ))
            .map_err(plot_err)?;
        }
        if let Some(th) = iso.threshold {
            for (i, row) in iso.correlation.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    if i != j && v.is_some_and(|v| v > th) {
                        let (x, y) = (left + cell * j as i32, top + cell * i as i32);
                        root.draw(&Rectangle::new(
                            [(x + 2, y + 2), (x + cell - 2, y + cell - 2)],
                            OUTLINE_COLOR.stroke_width(3),
                        ))
                        .map_err(plot_err)?;
                    }
                }
            }
        }
        for (k, l) in labels.iter().enumerate() {
            let c = cell * k as i32 + cell / 2;
            root.draw(&Text::new(
                l.clone(),
                (left - 8, top + c),
                font(16, dark, Pos::new(HPos::Right, VPos::Center)),
            ))
            .map_err(plot_err)?;
            root.draw(&Text::new(
                l.clone(),
                (left + c, top - 8),
                font(16, dark, Pos::new(HPos::Left, VPos::Center))
                    .transform(FontTransform::Rotate270),
            ))
            .map_err(plot_err)?;
        }
        // Colour scale: horizontal strokes from 1 (top) to 0 (bottom).
        for p in (0..grid).step_by(2) {
            let v = 1.0 - f64::from(p) / f64::from(grid.max(1));
            root.draw(&PathElement::new(
                vec![(bar_x, top + p + 1), (bar_x + 18, top + p + 1)],
                heat(v).stroke_width(2),
            ))
            .map_err(plot_err)?;
        }
        // Ticks at 0, 0.5 and 1 and the threshold; a tick closer than 14 px to the threshold
        // is left out so that the labels do not overlap.
        let th = iso.threshold.filter(|t| (0.0..=1.0).contains(t));
        let mut marks: Vec<(f64, String)> = [1.0, 0.5, 0.0]
            .into_iter()
            .filter(|v| *v != 0.5 || grid >= 120)
            .filter(|v| th.is_none_or(|t| (v - t).abs() * f64::from(grid) >= 14.0))
            .map(|v| (v, num_tick(v)))
            .collect();
        if let Some(t) = th {
            marks.push((t, format!("{t:.2} threshold")));
        }
        for (v, text) in marks {
            let y = top + ((1.0 - v) * f64::from(grid)).round() as i32;
            root.draw(&PathElement::new(
                vec![(bar_x - 4, y), (bar_x + 22, y)],
                dark.stroke_width(1),
            ))
            .map_err(plot_err)?;
            root.draw(&Text::new(
                text,
                (bar_x + 24, y),
                font(13, dark, Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

// ---- HTML ----

/// A JSON value as plain text: a string as is, a number with four significant digits, a
/// boolean as yes/no, anything else as its JSON; `—` for null or missing.
fn plain(v: &Value) -> String {
    match v {
        Value::Null => MISSING.into(),
        Value::String(s) => s.clone(),
        Value::Bool(b) => if *b { "yes" } else { "no" }.into(),
        Value::Number(n) => n.as_f64().map(num).unwrap_or_else(|| n.to_string()),
        other => other.to_string(),
    }
}

/// `v` as escaped HTML text (`—` when missing).
fn cell(v: Option<&Value>) -> String {
    v.map(|v| esc(&plain(v))).unwrap_or_else(|| MISSING.into())
}

fn number(v: Option<&Value>) -> String {
    match v.and_then(Value::as_f64) {
        Some(x) => num(x),
        None => cell(v),
    }
}

/// A list member as plain strings (a single string as a list of one).
fn strings(v: Option<&Value>) -> Vec<String> {
    match v {
        Some(Value::Array(a)) => a.iter().map(plain).collect(),
        Some(Value::String(s)) => vec![s.clone()],
        _ => Vec::new(),
    }
}

/// `text` with the unit appended, unless the unit is empty or `-`.
fn with_unit(text: &str, unit: &str) -> String {
    if unit.is_empty() || unit == "-" {
        text.to_string()
    } else {
        format!("{text} {unit}")
    }
}

fn unit_of<'a>(units: Option<&'a Value>, key: &str) -> &'a str {
    units
        .and_then(|u| u.get(key))
        .and_then(Value::as_str)
        .unwrap_or("")
}

/// `signal: before → after unit` per signal of `before` and `after` (either may lack one),
/// the signals of `order` first, in its order.
fn before_after(
    before: Option<&Value>,
    after: Option<&Value>,
    units: Option<&Value>,
    order: &[String],
) -> String {
    let mut keys: Vec<&String> = Vec::new();
    for m in [before, after].into_iter().flatten() {
        if let Some(o) = m.as_object() {
            for k in o.keys() {
                if !keys.contains(&k) {
                    keys.push(k);
                }
            }
        }
    }
    keys.sort_by_key(|k| order.iter().position(|o| o == *k).unwrap_or(order.len()));
    if keys.is_empty() {
        return MISSING.into();
    }
    keys.iter()
        .map(|k| {
            let b = number(before.and_then(|m| m.get(k.as_str())));
            let a = number(after.and_then(|m| m.get(k.as_str())));
            format!(
                "{}: {b} → {}",
                esc(k),
                esc(&with_unit(&a, unit_of(units, k)))
            )
        })
        .collect::<Vec<_>>()
        .join("<br>")
}

/// The fitted parameters of a cause: `key = value unit [lo, hi]`, at-bound ones marked.
fn params_cell(c: &Value, at_bound: &[String]) -> String {
    let Some(params) = c.get("params").and_then(Value::as_object) else {
        return MISSING.into();
    };
    if params.is_empty() {
        return MISSING.into();
    }
    let units = c.get("units");
    let mut out = Vec::new();
    for (k, v) in params {
        let unit = unit_of(units, k);
        let mut s = format!("{} = {}", esc(k), esc(&with_unit(&number(Some(v)), unit)));
        if let Some(iv) = c
            .get("interval")
            .and_then(|i| i.get(k))
            .and_then(Value::as_array)
        {
            let lo = number(iv.first());
            let hi = number(iv.get(1));
            let _ = write!(s, " <span class=\"ci\">[{lo}, {hi}]</span>");
        }
        if at_bound.iter().any(|b| b == k) {
            s = format!("<span class=\"bound\">{s} (at bound)</span>");
        }
        out.push(s);
    }
    out.join("<br>")
}

fn list_cell(items: &[String], class: &str) -> String {
    if items.is_empty() {
        MISSING.into()
    } else {
        items
            .iter()
            .map(|s| format!("<span class=\"{class}\">{}</span>", esc(s)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The id of a cause: `key`, else `id`.
fn cause_key(c: &Value) -> String {
    c.get("key")
        .or_else(|| c.get("id"))
        .map(plain)
        .unwrap_or_else(|| MISSING.into())
}

/// The text of a cause: `cause`, else `text`.
fn cause_text(c: &Value) -> Option<&Value> {
    c.get("cause").or_else(|| c.get("text"))
}

fn render_causes(h: &mut String, d: &Value, order: &[String]) {
    let causes = d.get("causes").and_then(Value::as_array);
    let signal_units = d.get("signal_units");
    h.push_str("<h3 id=\"causes\">Causes</h3>\n");
    let Some(causes) = causes.filter(|c| !c.is_empty()) else {
        h.push_str("<p>No cause is listed.</p>\n");
        return;
    };
    h.push_str("<table class=\"causes\">\n<tr><th>rank</th><th>id</th><th>cause</th><th>fitted parameters [95 % interval]</th><th>held-out RMSE before → after</th><th>gain, %</th><th>significant</th><th>at bound</th><th>indistinguishable from</th></tr>\n");
    for (i, c) in causes.iter().enumerate() {
        let at_bound = strings(c.get("at_bound"));
        let indist = strings(c.get("indistinguishable_from"));
        let rank = c
            .get("rank")
            .map(plain)
            .unwrap_or_else(|| (i + 1).to_string());
        let significant = match c.get("significant").and_then(Value::as_bool) {
            Some(true) => "<span class=\"yes\">yes</span>".to_string(),
            Some(false) => "no".to_string(),
            None => MISSING.to_string(),
        };
        let rule = c
            .get("rule")
            .map(|r| format!("<br><span class=\"rule\">{}</span>", esc(&plain(r))))
            .unwrap_or_default();
        let _ = writeln!(
            h,
            "<tr{}><td class=\"n\">{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td class=\"n\">{}</td><td>{significant}{rule}</td><td>{}</td><td>{}</td></tr>",
            if at_bound.is_empty() { "" } else { " class=\"atbound\"" },
            esc(&rank),
            esc(&cause_key(c)),
            cell(cause_text(c)),
            params_cell(c, &at_bound),
            before_after(
                c.get("heldout_before"),
                c.get("heldout_after"),
                signal_units,
                order
            ),
            number(c.get("gain_percent")),
            list_cell(&at_bound, "bound"),
            list_cell(&indist, "indist"),
        );
    }
    h.push_str("</table>\n");

    let with_logs: Vec<&Value> = causes
        .iter()
        .filter(|c| c.get("per_log").and_then(Value::as_array).is_some())
        .collect();
    if !with_logs.is_empty() {
        h.push_str("<h3 id=\"per-log\">Gain per log</h3>\n");
        for c in with_logs {
            let _ = writeln!(
                h,
                "<h4><code>{}</code></h4>\n<table class=\"perlog\">\n<tr><th>log</th><th>held-out RMSE before → after</th><th>gain, %</th></tr>",
                esc(&cause_key(c))
            );
            for l in c
                .get("per_log")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
            {
                let _ = writeln!(
                    h,
                    "<tr><td><code>{}</code></td><td>{}</td><td class=\"n\">{}</td></tr>",
                    cell(l.get("data")),
                    before_after(
                        l.get("heldout_before"),
                        l.get("heldout_after"),
                        signal_units,
                        order
                    ),
                    number(l.get("gain_percent"))
                );
            }
            h.push_str("</table>\n");
        }
    }

    if let Some(screen) = d.get("screening").and_then(Value::as_array) {
        h.push_str("<h3 id=\"screening\">Screening</h3>\n<table class=\"screening\">\n<tr><th>candidate</th><th>predicted gain, %</th><th>kept</th><th>reason</th></tr>\n");
        for s in screen {
            let _ = writeln!(
                h,
                "<tr><td><code>{}</code></td><td class=\"n\">{}</td><td>{}</td><td>{}</td></tr>",
                cell(s.get("key").or_else(|| s.get("id"))),
                number(s.get("predicted_gain_percent")),
                cell(s.get("kept")),
                cell(s.get("reason"))
            );
        }
        h.push_str("</table>\n");
    }
}

const DIAGNOSIS_STYLE: &str = "\
p.verdict{font-size:1.15em;margin:0.4em 0}p.verdict strong{background:#fde0dd;padding:2px 8px;border-radius:3px}\
p.verdict-text{max-width:60em;line-height:1.45}\
table.causes td{vertical-align:top}tr.atbound td{background:#fff4e0}span.bound{background:#ffd591;padding:0 3px}\
span.ci{color:#555}span.rule{color:#555;font-size:0.9em}span.yes{color:#1a7f37;font-weight:bold}\
span.indist{background:#e8e0f8;padding:0 3px}h4{margin:0.8em 0 0.2em;font-size:1em}\
ul.groups li,ul.warnings li{margin:0.2em 0}";

fn render(
    title: &str,
    provenance: &Provenance,
    d: &Value,
    order: &[String],
    n_logs: usize,
    plots: &[LogPlots],
    isolability: Option<&(Isolability, String)>,
) -> String {
    let mut h = page_start(title, DIAGNOSIS_STYLE);
    h.push_str(&provenance_html(provenance));

    h.push_str("<h2 id=\"diagnosis\">Diagnosis</h2>\n");
    let _ = writeln!(
        h,
        "<p class=\"verdict\">Verdict: <strong>{}</strong></p>",
        cell(d.get("verdict"))
    );
    if let Some(t) = d.get("verdict_text") {
        let _ = writeln!(h, "<p class=\"verdict-text\">{}</p>", cell(Some(t)));
    }
    render_causes(&mut h, d, order);

    if !plots.is_empty() {
        h.push_str("<h2 id=\"heldout\">Held-out fit per log</h2>\n<p>Measured (dark), baseline model (blue) and extended model (red) over the held-out rows and a margin of training rows before them (shaded); the dashed line marks the first held-out row.</p>\n");
        for p in plots {
            let _ = writeln!(h, "<h3><code>{}</code></h3>", esc(&p.data));
            if p.overlays.is_empty() {
                h.push_str("<p>No compared signal.</p>\n");
            }
            for (signal, file) in &p.overlays {
                let _ = writeln!(
                    h,
                    "<img src=\"{}\" alt=\"{}: measured, baseline and extended over the held-out part\">",
                    esc(file),
                    esc(signal)
                );
            }
        }
        if n_logs > plots.len() {
            let more = n_logs - plots.len();
            let _ = writeln!(
                h,
                "<p class=\"meta\">{more} more log{} not plotted (the first {} are).</p>",
                if more == 1 { " is" } else { "s are" },
                plots.len()
            );
        }
    }

    let scatters: Vec<(&str, &str)> = plots
        .iter()
        .filter_map(|p| p.scatter.as_deref().map(|s| (p.data.as_str(), s)))
        .collect();
    if !scatters.is_empty() {
        h.push_str("<h2 id=\"residuals\">Baseline residual against the regressor</h2>\n");
        for (data, file) in scatters {
            let _ = writeln!(
                h,
                "<h3><code>{}</code></h3>\n<img src=\"{}\" alt=\"baseline residual against the regressor\">",
                esc(data),
                esc(file)
            );
        }
    }

    if let Some((iso, file)) = isolability {
        h.push_str("<h2 id=\"isolability\">Isolability</h2>\n");
        let _ = writeln!(
            h,
            "<p>How alike the effects of two causes are on this data (absolute cosine, 0 to 1). Off-diagonal cells above the threshold ({}) are outlined.</p>\n<img src=\"{}\" alt=\"isolability matrix\">",
            iso.threshold.map(num).unwrap_or_else(|| MISSING.into()),
            esc(file)
        );
        let groups: Vec<&Vec<String>> = iso.groups.iter().filter(|g| g.len() > 1).collect();
        if groups.is_empty() {
            h.push_str("<p>Every cause can be told apart from the others on this log.</p>\n");
        } else {
            h.push_str("<ul class=\"groups\">\n");
            for g in groups {
                let names: Vec<String> = g
                    .iter()
                    .map(|s| format!("<code>{}</code>", esc(s)))
                    .collect();
                let _ = writeln!(
                    h,
                    "<li>cannot be told apart on this log: {}</li>",
                    names.join(", ")
                );
            }
            h.push_str("</ul>\n");
        }
    }

    if let Some(terms) = d.get("regression").and_then(Value::as_array) {
        h.push_str("<h2 id=\"regression\">Regression of the residual</h2>\n<table>\n<tr><th>term</th><th>unit</th><th>coefficient</th><th>t</th><th>significant</th></tr>\n");
        for t in terms {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
                cell(t.get("name")),
                cell(t.get("unit")),
                number(t.get("coefficient")),
                number(t.get("t")),
                cell(t.get("significant"))
            );
        }
        h.push_str("</table>\n");
    }

    if let Some(timing) = d.get("timing").and_then(Value::as_object) {
        h.push_str(
            "<h2 id=\"timing\">Timing</h2>\n<table>\n<tr><th>stage</th><th>seconds</th></tr>\n",
        );
        for (stage, s) in timing {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td class=\"n\">{}</td></tr>",
                esc(stage),
                number(Some(s))
            );
        }
        h.push_str("</table>\n");
    }

    let warnings = strings(d.get("warnings"));
    if !warnings.is_empty() {
        h.push_str("<h2 id=\"warnings\">Warnings</h2>\n<ul class=\"warnings\">\n");
        for w in warnings {
            let _ = writeln!(h, "<li>{}</li>", esc(&w));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_colours_and_labels() {
        assert_eq!(heat(0.0), RGBColor(255, 255, 255));
        assert_eq!(heat(1.0), RGBColor(140, 0, 0));
        assert_eq!(heat(7.0), heat(1.0));
        assert_eq!(abbreviate("short", 24), "short");
        assert_eq!(abbreviate("abcdefghij", 5), "ab…ij");
        assert_eq!(abbreviate("abcdefghij", 6), "abc…ij");
        assert_eq!(abbreviate("abcdefghij", 10), "abcdefghij");
    }

    #[test]
    fn tolerant_cells() {
        assert_eq!(cell(None), "—");
        assert_eq!(cell(Some(&Value::Null)), "—");
        assert_eq!(cell(Some(&Value::from("a<b"))), "a&lt;b");
        assert_eq!(number(Some(&Value::from(1.23456))), "1.235");
        assert_eq!(before_after(None, None, None, &[]), "—");
        let b = serde_json::json!({"v": 0.02});
        let a = serde_json::json!({"v": 0.01, "w": 3.0});
        let u = serde_json::json!({"v": "V"});
        assert_eq!(
            before_after(Some(&b), Some(&a), Some(&u), &[]),
            "v: 0.02000 → 0.01000 V<br>w: — → 3.000"
        );
        assert_eq!(
            before_after(Some(&b), Some(&a), Some(&u), &["w".into()]),
            "w: — → 3.000<br>v: 0.02000 → 0.01000 V"
        );
    }
}
