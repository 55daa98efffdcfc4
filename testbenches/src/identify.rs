//! `p2sim identify ess`: cell parameters from HPPC (and OCV) logs.

use anyhow::{bail, Context, Result};
use plant_data::Log;
use plant_ess::identify::{identify, CellTest, IdentifyOptions, RcOrder};

use crate::cli::{read_log, IdentifyArgs};

/// A log as an identification test: current (+ discharge, A), voltage (V), cell temperature
/// (degC, the ambient or 25 degC when not logged), and the `ah_Ah` charge counter when the log
/// passes one through.
pub fn cell_test(log: &Log) -> Result<CellTest> {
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
    })
}

/// Runs the command.
pub fn identify_cmd(a: IdentifyArgs) -> Result<()> {
    if a.what != "ess" {
        bail!("identify {}: only `ess` can be identified", a.what);
    }
    let map = a.map.as_deref();
    let mut hppc = Vec::new();
    for p in &a.hppc {
        let log = read_log(p, map, &[])?;
        hppc.push(cell_test(&log).with_context(|| p.display().to_string())?);
    }
    let ocv = match &a.ocv {
        Some(p) => {
            Some(cell_test(&read_log(p, map, &[])?).with_context(|| p.display().to_string())?)
        }
        None => None,
    };
    let opts = IdentifyOptions {
        order: if a.model == "rc2" {
            RcOrder::Rc2
        } else {
            RcOrder::Rc1
        },
        ..Default::default()
    };
    let id = identify(&hppc, ocv.as_ref(), &opts)?;
    let text = serde_json::to_string_pretty(&id.params)?;
    std::fs::write(&a.out, text + "\n").with_context(|| a.out.display().to_string())?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&id.report)?);
    } else {
        println!("identified {} ({}) -> {}", a.what, a.model, a.out.display());
        println!("{}", serde_json::to_string_pretty(&id.report)?);
    }
    Ok(())
}
