//! `p2sim identify ess`: cell parameters from HPPC (and OCV) logs.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use plant_data::{GapPolicy, Log, ReadOptions};
use plant_ess::identify::{identify, CellTest, IdentifyOptions, IdentifyReport};
use plant_ess::ModelKind;

use crate::logs::read_log;
use crate::out::{print, print_json, warn};

/// `p2sim identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// What to identify (`ess`).
    pub what: String,
    /// HPPC log(s); several files give several temperatures.
    #[arg(long, required = true)]
    pub hppc: Vec<PathBuf>,
    /// Low-rate OCV test (C/20 discharge and charge).
    #[arg(long)]
    pub ocv: Option<PathBuf>,
    /// Column map for the logs.
    #[arg(long)]
    pub map: Option<String>,
    /// Equivalent-circuit order.
    #[arg(long, default_value = "rc1", value_parser = ["rc1", "rc2"])]
    pub model: String,
    /// The cell's capacity, Ah, when no whole OCV test gives it (default: from the OCV test,
    /// else from the HPPC discharge, an underestimate).
    #[arg(long, value_name = "AH", allow_negative_numbers = true)]
    pub capacity_ah: Option<f64>,
    /// Fit the cell's heat capacity to the HPPC cell temperature with its heat transfer
    /// (default: heat capacity from mass and specific heat, heat transfer fitted).
    #[arg(long)]
    pub fit_heat_capacity: bool,
    /// With HPPC logs at several temperatures, write the charge each gives down to the cut-off
    /// as the capacity available at its temperature (`capacity_temperature_scale`).
    #[arg(long)]
    pub capacity_over_temperature: bool,
    /// Longest relaxation after a pulse that the RC fits read, s (default 600: the 2-RC's
    /// slow branch then settles on the 10-100 s part of a rest).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub relaxation_window_s: Option<f64>,
    /// Add a slow third branch to the 2-RC (`slow_polarization`), fitted with it over each
    /// pulse's whole rest (needs --model rc2).
    #[arg(long)]
    pub slow_polarization: bool,
    /// Keep the polarisation linear in the current (default: where pulses of several
    /// currents show it falling with the current, fit `rate_polarization_per_C`).
    #[arg(long)]
    pub linear_polarization: bool,
    /// Accept log values outside their signal's plausible range (docs/LOG_SCHEMA.md).
    #[arg(long)]
    pub allow_implausible: bool,
    /// Output parameter file (cell level, 1s1p); without it only the summary is printed.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the identification report and the parameters as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// A log as an identification test: current (+ discharge, A), voltage (V), cell temperature
/// (degC, the ambient or 25 degC when not logged), and the `ah_Ah` charge counter when the log
/// passes one through.
pub fn cell_test(log: &Log) -> Result<CellTest> {
    let name = log.source.clone();
    log.require(&["battery_current", "battery_voltage"])?;
    let n = log.len();
    let get = |name: &str| log.values(name).map(|v| v.to_vec());
    let current_a = get("battery_current").unwrap_or_default();
    let voltage_v = get("battery_voltage").unwrap_or_default();
    let ambient_c = get("ambient_temp");
    let temp_c = get("battery_temp")
        .or_else(|| ambient_c.clone())
        .unwrap_or_else(|| vec![25.0; n]);
    let ah = get("ah_Ah").or_else(|| get("ah"));
    Ok(CellTest {
        time_s: log.time.clone(),
        current_a,
        voltage_v,
        temp_c,
        ambient_c,
        ah,
        name,
    })
}

/// The human summary of an identification: capacity, OCV, and per temperature the pulses,
/// the fitted parameters' range over SOC and the fit RMSE.
pub fn summary(report: &IdentifyReport, order: ModelKind) -> String {
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v
            .filter(|x| x.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        if lo.is_finite() {
            format!("{lo:.4}..{hi:.4}")
        } else {
            "-".into()
        }
    };
    let mut s = format!(
        "capacity       {:.4} Ah ({})\nOCV            {} ({} relaxed rest points)\nthermal hA     {:.4} W/K, m cp {:.2} J/K ({})\n",
        report.capacity_ah,
        report.capacity_source,
        report.ocv_method,
        report.rest_points.len(),
        report.ha_w_per_k,
        report.heat_capacity_j_per_k,
        report.ha_source
    );
    for t in &report.temperatures {
        let fitted: usize = t.points.iter().map(|p| p.n_fitted).sum();
        s.push_str(&format!(
            "HPPC log {} at {:.1} degC: {} pulses ({} with an RC fit), {} SOC points {}..{} %, SOC by {}\n",
            t.log_index + 1,
            t.temp_c,
            t.pulses.len(),
            fitted,
            t.points.len(),
            t.points.first().map_or("-".into(), |p| format!("{:.1}", p.soc_pct)),
            t.points.last().map_or("-".into(), |p| format!("{:.1}", p.soc_pct)),
            t.soc_source
        ));
        if t.rate_polarization_per_c > 0.0 {
            s.push_str(&format!(
                "  rate polarisation k {:.4} h: the branch resistances at 1 C are x{:.3} of the small-current ones\n",
                t.rate_polarization_per_c,
                plant_ess::cell::rate_factor(t.rate_polarization_per_c)
            ));
        }
        if t.available_capacity_factor != 1.0 {
            s.push_str(&format!(
                "  available capacity x{:.4} of the anchor's\n",
                t.available_capacity_factor
            ));
        }
        s.push_str(&format!(
            "  R0 {} ohm",
            range(&mut t.points.iter().map(|p| p.r0_ohm))
        ));
        match order {
            ModelKind::Rc1 => s.push_str(&format!(
                ", R1 {} ohm, tau1 {} s; fit RMSE per pulse set {} mV\n",
                range(&mut t.points.iter().map(|p| p.r1_ohm)),
                range(&mut t.points.iter().map(|p| p.tau1_s)),
                range(&mut t.points.iter().map(|p| p.rmse_rc1_mv)),
            )),
            ModelKind::Rc2 => s.push_str(&format!(
                ", R1 {} ohm, tau1 {} s, R2 {} ohm, tau2 {} s; fit RMSE per pulse set {} mV\n",
                range(&mut t.points.iter().map(|p| p.dp_r1_ohm)),
                range(&mut t.points.iter().map(|p| p.dp_tau1_s)),
                range(&mut t.points.iter().map(|p| p.dp_r2_ohm)),
                range(&mut t.points.iter().map(|p| p.dp_tau2_s)),
                range(&mut t.points.iter().map(|p| p.rmse_rc2_mv)),
            )),
        }
    }
    s
}

/// Runs the command.
pub fn identify_cmd(a: IdentifyArgs) -> Result<()> {
    if a.what != "ess" {
        bail!("identify {}: only `ess` can be identified", a.what);
    }
    // Outputs never onto the tests.
    if let Some(out) = &a.out {
        let mut inputs: Vec<(&str, &std::path::Path)> =
            a.hppc.iter().map(|p| ("--hppc", p.as_path())).collect();
        if let Some(o) = &a.ocv {
            inputs.push(("--ocv", o.as_path()));
        }
        let map_file = a
            .map
            .as_deref()
            .filter(|m| plant_data::ColumnMap::builtin(m).is_none())
            .map(std::path::PathBuf::from);
        if let Some(m) = &map_file {
            inputs.push(("--map", m.as_path()));
        }
        plant_data::check_outputs(&inputs, &[("--out", out.as_path())])
            .map_err(|e| anyhow::anyhow!(e))?;
    }
    let map = a.map.as_deref();
    // Identification reads rows, not steps: an HPPC test's sparsely logged rests are no gap.
    let opts = ReadOptions {
        allow_implausible: a.allow_implausible,
        gaps: GapPolicy::Keep,
    };
    let mut hppc = Vec::new();
    for p in &a.hppc {
        let log = read_log(p, map, &[], &opts, &mut Vec::new())?;
        hppc.push(cell_test(&log)?);
    }
    let ocv = match &a.ocv {
        Some(p) => Some(cell_test(&read_log(p, map, &[], &opts, &mut Vec::new())?)?),
        None => None,
    };
    let order = if a.model == "rc2" {
        ModelKind::Rc2
    } else {
        ModelKind::Rc1
    };
    if let Some(c) = a.capacity_ah {
        if !(c.is_finite() && c > 0.0) {
            bail!(
                "--capacity-ah {}: must be a positive number of Ah",
                plant_core::text::num(c)
            );
        }
    }
    let mut iopts = IdentifyOptions {
        order,
        capacity_ah: a.capacity_ah,
        capacity_over_temperature: a.capacity_over_temperature,
        rate_polarization: !a.linear_polarization,
        slow_polarization: a.slow_polarization,
        ..Default::default()
    };
    iopts.thermal.fit_mcp = a.fit_heat_capacity;
    if let Some(w) = a.relaxation_window_s {
        iopts.relaxation_window_s = w;
    }
    let id = identify(&hppc, ocv.as_ref(), &iopts)?;
    if let Some(out) = &a.out {
        let text = serde_json::to_string_pretty(&id.params)?;
        plant_data::write_atomic(out, (text + "\n").as_bytes())
            .with_context(|| out.display().to_string())?;
    }
    for w in &id.report.warnings {
        warn(w);
    }
    if a.json {
        let mut v = serde_json::json!({
            "what": a.what,
            "model": a.model,
            "report": serde_json::to_value(&id.report)?,
            "params": id.params,
        });
        if let Some(out) = &a.out {
            v["written"] = serde_json::Value::from(out.display().to_string());
        }
        return print_json(v, &id.report.warnings);
    }
    let mut s = format!("identified {} ({})\n", a.what, a.model);
    s.push_str(&summary(&id.report, order));
    match &a.out {
        Some(out) => s.push_str(&format!("parameters written to {}\n", out.display())),
        None => s.push_str("parameters not written (--out FILE writes them)\n"),
    }
    print(&s)
}
