//! The `ess` bench: the battery pack fed with measured current.

use plant_data::Log;
use plant_vehicle_assembly::{AssemblyError, Topology};
use serde_json::Value;

use crate::bench::{first, inline_params, BenchDef, BenchError, Compared, PACK_SEEDS};

/// The bench.
pub const DEF: BenchDef = BenchDef {
    name: "ess",
    summary: "battery pack on measured current: voltage, SOC and temperature",
    topology: "topologies/ess_bench.json",
    component: "ess",
    required: &["battery_current"],
    compared: &[
        Compared {
            signal: "battery_voltage",
            port: "ess.voltage",
            accumulated: false,
        },
        Compared {
            signal: "battery_soc",
            port: "ess.soc",
            accumulated: true,
        },
        Compared {
            signal: "battery_temp",
            port: "ess.cell_temp",
            accumulated: false,
        },
    ],
    prepare,
    seeds: PACK_SEEDS,
};

/// An error in the parameters of the pack (of kind `kind`), reported like the assembly's (the
/// bench names the file).
fn param_error(kind: &str, path: String, message: String) -> BenchError {
    BenchError::Assembly(AssemblyError::Param {
        id: DEF.component.into(),
        kind: kind.into(),
        file: None,
        path,
        message,
    })
}

/// Initial SOC from the log's first `battery_soc`, else from the first `battery_voltage`
/// through the OCV curve (a log that starts at rest); initial cell temperature from the first
/// `battery_temp`; without `ambient_temp` the ambient is the first `battery_temp` (else
/// 25 degC).
fn prepare(topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    let kind = topo
        .component(DEF.component)
        .map(|c| c.kind.clone())
        .unwrap_or_default();
    let params = inline_params(topo, DEF.component)?;
    let soc0 = match first(log, "battery_soc") {
        Some(s) => Some(s),
        None => match first(log, "battery_voltage") {
            Some(v) => {
                let ess: plant_ess::EssParams = plant_core::params::from_value(params)
                    .map_err(|e| param_error(&kind, e.path, e.message))?;
                let ns = f64::from(ess.cells_series.max(1));
                Some(
                    ess.rest_soc_pct(v / ns, first(log, "battery_temp"))
                        .map_err(|e| param_error(&kind, e.path, e.message))?,
                )
            }
            None => None,
        },
    };
    if let (Some(s), Some(obj)) = (soc0, params.as_object_mut()) {
        obj.insert("initial_soc_pct".into(), Value::from(s));
    }
    if let (Some(t), Some(obj)) = (first(log, "battery_temp"), params.as_object_mut()) {
        obj.insert("initial_temp_degC".into(), Value::from(t));
    }
    if !log.has("ambient_temp") {
        if let Some(t) = first(log, "battery_temp") {
            if let Some(b) = topo.input_binding_mut("ess.ambient_temp") {
                b.default = Some(t);
            }
        }
    }
    Ok(())
}
