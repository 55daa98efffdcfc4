//! Runs a bench on a measured log and writes its HTML validation report.
//!
//! ```text
//! cargo run --release -p plant-testbenches --example report_demo -- \
//!     BENCH DATA OUT_DIR [--map MAP] [--params FILE]
//! cargo run --release -p plant-testbenches --example report_demo -- ess \
//!     data/measured/battery_panasonic_18650pf/pan18650pf_25C_us06.csv.gz /tmp/report \
//!     --map panasonic_18650pf --params cell.json
//! ```

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use plant_testbenches::bench::{self, BenchOptions};
use plant_testbenches::{cli, regimes, report};

fn main() -> Result<()> {
    let mut pos = Vec::new();
    let (mut map, mut params) = (None, None);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--map" => map = args.next(),
            "--params" => params = args.next(),
            _ => pos.push(a),
        }
    }
    let [bench_name, data, out] = pos.as_slice() else {
        bail!("usage: report_demo BENCH DATA OUT_DIR [--map MAP] [--params FILE]");
    };
    let def = bench::bench(bench_name)?;
    let log = cli::read_log(
        &PathBuf::from(data),
        map.as_deref(),
        &[],
        &Default::default(),
        &mut Vec::new(),
    )?;
    let opts = BenchOptions {
        params: params.clone(),
        decimate: 1,
        ..BenchOptions::default()
    };
    let run = bench::run_bench(def, &log, &opts).with_context(|| format!("{} bench", def.name))?;
    let reg = regimes::split(&log, &run.trace);
    let extra = serde_json::json!({ "params": params, "map": map });
    let title = format!("{} bench: {}", def.name, log.source);
    let index = report::write_report(&PathBuf::from(out), &title, &run, &reg, Some(&extra))?;
    print!("{}", run.table());
    println!("report written to {}", index.display());
    Ok(())
}
