//! The `vehicle`, `vehicle_mixed` and `vehicle_pedals` benches: the `wsu_p2` vehicle
//! (`topologies/vehicle_bench.json`, an overlay of `topologies/wsu_p2.json` that also records
//! the friction brake torque) driven by a measured log. The variants are shipped patches that
//! the benches apply to it, or to a `--topology` of the user (`topologies/patches/
//! vehicle_mixed.json`, `vehicle_pedals.json`), and so is the driver on logged pedals
//! (`vehicle_pedal_feedforward.json`).
//!
//! - The PI driver follows the logged `vehicle_speed` (`speed_ref` linear, `accel_ref` the
//!   slope of the row segment, as `wsu_p2` does with a cycle); `road_grade`, `ambient_temp`
//!   and `ambient_pressure` come from the log when present (0 %, 25 degC, 101.325 kPa else).
//! - With both `accel_pedal` and `brake_pedal` in the log the driver is
//!   `driver.pedal_feedforward` instead: the logged pedals (nearest sample) plus the PI correction
//!   that keeps the vehicle on the logged speed, with no cycle-slope feed-forward. A plain PI
//!   driver on the logged speed lags it by its own tracking error (it leaves the brake hold
//!   only once the logged speed crosses the stop threshold, then presses harder to catch up),
//!   so the HSC sees other pedal peaks than the log's driver made and starts the engine where
//!   the log did not, an SOC error that every candidate fit then absorbs. With the logged
//!   pedals the model that wrote
//!   a log reproduces it up to the sub-sample timing of the pedal steps (an engine start a
//!   tenth of a second apart at a launch near the H5 threshold), and a plant that differs
//!   (more mass, drag, load) still follows the logged speed while the correction supplies the
//!   difference, which the energy signals show.
//! - Initial SOC from the first `battery_soc` (`ess.initial_soc_pct`), initial cell
//!   temperature from the first `battery_temp` (`ess.initial_temp_degC`).
//! - Supervisory mode: with a logged `hsc_mode`, the mode of its first nonzero value is forced
//!   on the HSC (1 CD: nothing forced; 2 `cs`; 3 `engine_only`; 4 `ev`). A mode change within
//!   the log (CD -> CS at the SOC threshold, the SOC-floor id 3, safe mode) is not followed:
//!   the HSC decides it again by itself (and a log starting in the SOC-floor state, id 3,
//!   forces `engine_only`). Without `hsc_mode` the HSC runs its default strategy (CD).
//!   `validate`, `diagnose` and `calibrate` take `--mode cd|cs|engine-only|ev`, which
//!   [`crate::bench::set_mode`] forces after `prepare`, over the logged mode; `bench` has no
//!   `--mode` option.
//! - `vehicle_mixed` (requires `motor_torque_cmd`): the MCU's torque request is the logged
//!   `motor_torque_cmd` (linear) instead of the HSC's command (the `hsc.motor_torque_cmd ->
//!   mcu.torque_request` connection is removed, `patches/vehicle_mixed.json`); the HSC still
//!   decides the engine and the friction brakes. This separates the electric path (MCU
//!   limits, machine, pack) from the supervisory strategy.
//! - `vehicle_pedals` (requires `accel_pedal`, `brake_pedal`): no driver; the logged pedals
//!   feed every input the driver fed (HSC, ECM; the TCM with its delay of one step,
//!   `patches/vehicle_pedals.json`), so the vehicle runs open loop and its speed is
//!   compared. On a log of this model it reproduces the log exactly; it separates the driver's share of the `vehicle` residuals from the
//!   plant's and the HSC's. On a measured log the speed drifts with any error of the road load
//!   or the torques (no feedback), which is what it shows.
//! - The HSC's decisions (engine start on `P_dem` above 45 kW or on a motor torque short of the
//!   demand, H5) follow the pedal, so they are the part of a closed-loop log that a bench
//!   reproduces least exactly: a start one sample earlier or later leaves a spike in
//!   `engine_torque` and `battery_current` that no parameter removes.
//! - A log must start at rest (the chassis has no initial speed).
//!
//! Primary signals: `battery_soc` for `vehicle`, `battery_current` for `vehicle_mixed`,
//! `vehicle_speed` for `vehicle_pedals` (open loop, the speed is the first consequence). The
//! primary of a bench is fixed, and the SOC is the vehicle-level energy signal that is
//! informative in every mode of a PHEV: in CD the pack carries the traction, in CS the engine
//! charges it, and regeneration shows in it in every mode except `engine_only`; `fuel_used`
//! stays at zero in electric driving (a log without an engine start gives it no final error
//! in % at all). `fuel_used` is compared second and is in the [`table2`] report. With the motor
//! torque given, the pack current is the direct result of the electric path, hence the primary
//! of `vehicle_mixed`.
//!
//! `--params FILE` replaces the chassis parameters (`chassis.json`).

use plant_core::codes::HscMode;
use plant_data::Log;
use plant_vehicle_assembly::Topology;
use serde_json::{json, Value};

use crate::bench::{first, inline_params, BenchDef, BenchError, BenchRun, Compared, PACK_SEEDS};
use crate::benches::drivetrain::require_start_at_rest;

/// The closed-loop vehicle on the logged speed, driven by the HSC.
pub const DEF: BenchDef = BenchDef {
    name: "vehicle",
    summary: "closed-loop wsu_p2 (driver, HSC, plant) following the logged speed: SOC, fuel, distance, pack current",
    topology: "topologies/vehicle_bench.json",
    component: "chassis",
    required: &["vehicle_speed"],
    compared: &[
        Compared { signal: "battery_soc", port: "ess.soc", accumulated: true },
        Compared { signal: "fuel_used", port: "engine.fuel_used", accumulated: true },
        Compared { signal: "distance", port: "chassis.distance", accumulated: true },
        Compared { signal: "engine_torque", port: "engine.reported_torque", accumulated: false },
        Compared { signal: "gear", port: "tcm.gear", accumulated: false },
        Compared { signal: "battery_current", port: "bus.pack_current", accumulated: false },
        Compared { signal: "battery_voltage", port: "ess.voltage", accumulated: false },
        Compared { signal: "vehicle_speed", port: "chassis.vehicle_speed", accumulated: false },
    ],
    prepare,
    seeds: PACK_SEEDS,
};

/// The closed-loop vehicle with the MCU fed the logged motor torque command.
pub const MIXED: BenchDef = BenchDef {
    name: "vehicle_mixed",
    summary: "closed-loop wsu_p2 with the logged motor torque command into the MCU: pack current, SOC, fuel, distance",
    topology: "topologies/vehicle_bench.json",
    component: "chassis",
    required: &["vehicle_speed", "motor_torque_cmd"],
    compared: &[
        Compared { signal: "battery_current", port: "bus.pack_current", accumulated: false },
        Compared { signal: "battery_soc", port: "ess.soc", accumulated: true },
        Compared { signal: "fuel_used", port: "engine.fuel_used", accumulated: true },
        Compared { signal: "distance", port: "chassis.distance", accumulated: true },
        Compared { signal: "engine_torque", port: "engine.reported_torque", accumulated: false },
        Compared { signal: "gear", port: "tcm.gear", accumulated: false },
        Compared { signal: "battery_voltage", port: "ess.voltage", accumulated: false },
        Compared { signal: "vehicle_speed", port: "chassis.vehicle_speed", accumulated: false },
    ],
    prepare: prepare_mixed,
    seeds: PACK_SEEDS,
};

/// The closed-loop vehicle without its driver: the logged pedals into the HSC, ECM and TCM.
pub const PEDALS: BenchDef = BenchDef {
    name: "vehicle_pedals",
    summary: "wsu_p2 driven open loop by the logged pedals (no driver): speed, distance, SOC, fuel, pack current",
    topology: "topologies/vehicle_bench.json",
    component: "chassis",
    required: &["accel_pedal", "brake_pedal"],
    compared: &[
        Compared { signal: "vehicle_speed", port: "chassis.vehicle_speed", accumulated: false },
        Compared { signal: "distance", port: "chassis.distance", accumulated: true },
        Compared { signal: "battery_soc", port: "ess.soc", accumulated: true },
        Compared { signal: "fuel_used", port: "engine.fuel_used", accumulated: true },
        Compared { signal: "engine_torque", port: "engine.reported_torque", accumulated: false },
        Compared { signal: "gear", port: "tcm.gear", accumulated: false },
        Compared { signal: "battery_current", port: "bus.pack_current", accumulated: false },
        Compared { signal: "battery_voltage", port: "ess.voltage", accumulated: false },
    ],
    prepare: prepare_pedals,
    seeds: PACK_SEEDS,
};

/// The forced HSC mode (`forced_mode` parameter) for a logged `hsc_mode` id (`None`: CD, the
/// default strategy, or an unknown id).
pub fn forced_mode(id: f64) -> Option<&'static str> {
    HscMode::from_code(id).and_then(crate::run::forced_mode)
}

/// The first nonzero logged `hsc_mode`.
pub fn first_mode(log: &Log) -> Option<f64> {
    log.values("hsc_mode")?
        .iter()
        .copied()
        .find(|v| v.is_finite() && v.round() != 0.0)
}

fn prepare(topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    prepare_common(DEF.name, topo, log)?;
    pedal_feedforward(topo, log)
}

fn prepare_mixed(topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    prepare_common(MIXED.name, topo, log)?;
    crate::builtin::apply_patch(topo, "vehicle_mixed")?;
    pedal_feedforward(topo, log)
}

/// With both `accel_pedal` and `brake_pedal` in the log, the driver becomes
/// `driver.pedal_feedforward` (`topologies/patches/vehicle_pedal_feedforward.json`): the logged
/// pedals plus the PI correction that keeps the vehicle on the logged speed (no cycle-slope
/// feed-forward; the pedals carry it). Without them the plain PI driver stays.
fn pedal_feedforward(topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    if !(log.has("accel_pedal") && log.has("brake_pedal")) {
        return Ok(());
    }
    let name = "vehicle_pedal_feedforward";
    let mut patch = crate::builtin::patch(name)?;
    // The nearest sample (a hold shifted half a row interval earlier): a pedal step falls
    // anywhere between two rows, and both pedals step at the same instant (brake released,
    // accelerator pressed). Linear interpolation would ramp the brake off and the
    // accelerator on across the whole interval before the step, so the vehicle would leave
    // the brake hold early at every launch; the nearest sample is unbiased.
    let half = 0.5 * median_interval(&log.time);
    for b in &mut patch.add_inputs {
        b.delay_s = -half;
    }
    let file = format!("topologies/patches/{name}.json");
    patch
        .apply_again(topo, &file)
        .map_err(|message| plant_vehicle_assembly::AssemblyError::Topology { file, message })?;
    Ok(())
}

/// The median interval between the rows of `time`, s (0 for fewer than two rows).
fn median_interval(time: &[f64]) -> f64 {
    let mut d: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return 0.0;
    }
    let k = d.len() / 2;
    d.select_nth_unstable_by(k, f64::total_cmp);
    d[k]
}

fn prepare_pedals(topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    prepare_common(PEDALS.name, topo, log)?;
    let name = "vehicle_pedals";
    let mut patch = crate::builtin::patch(name)?;
    // The patch's delays of one step are one step of this topology.
    for b in patch.add_inputs.iter_mut().filter(|b| b.delay_s > 0.0) {
        b.delay_s = topo.time_step_s;
    }
    let file = format!("topologies/patches/{name}.json");
    patch
        .apply_again(topo, &file)
        .map_err(|message| plant_vehicle_assembly::AssemblyError::Topology { file, message })?;
    Ok(())
}

fn prepare_common(bench: &str, topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    require_start_at_rest(bench, log)?;
    let soc = first(log, "battery_soc");
    let temp = first(log, "battery_temp");
    if soc.is_some() || temp.is_some() {
        if let Some(obj) = inline_params(topo, "ess")?.as_object_mut() {
            if let Some(s) = soc {
                obj.insert("initial_soc_pct".into(), Value::from(s));
            }
            if let Some(t) = temp {
                obj.insert("initial_temp_degC".into(), Value::from(t));
            }
        }
    }
    if let Some(mode) = first_mode(log).and_then(forced_mode) {
        if let Some(obj) = inline_params(topo, "hsc")?.as_object_mut() {
            obj.insert("forced_mode".into(), Value::from(mode));
        }
    }
    Ok(())
}

/// The accumulated signals of the Table 2-style report.
pub const TABLE2_SIGNALS: &[&str] = &["fuel_used", "battery_soc", "distance"];

/// The "Table 2-style" report of a `vehicle` / `vehicle_mixed` run: for `fuel_used`,
/// `battery_soc` and `distance`, the measured and simulated change over the log, the final
/// error (simulated minus measured, in the signal's unit) and the final error in % of the
/// measured change; `average_abs_error_pct` is the mean of the absolute percentages over the
/// signals that have one (a signal without a measured change, such as the fuel of an
/// all-electric log, has no percentage and is left out of the average).
pub fn table2(run: &BenchRun) -> Value {
    let mut rows = serde_json::Map::new();
    let mut sum = 0.0;
    let mut n = 0usize;
    for &name in TABLE2_SIGNALS {
        let Some(k) = run.trace.signals.iter().position(|s| s == name) else {
            rows.insert(name.into(), Value::Null);
            continue;
        };
        let meas = &run.trace.meas[k];
        let sim = &run.trace.sim[k];
        let change = |v: &[f64]| match (v.first(), v.last()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        let metrics = run
            .signals
            .iter()
            .find(|s| s.signal == name)
            .map(|s| s.metrics);
        let pct = metrics.and_then(|m| m.final_error_pct);
        if let Some(p) = pct.filter(|p| p.is_finite()) {
            sum += p.abs();
            n += 1;
        }
        rows.insert(
            name.into(),
            json!({
                "unit": run.trace.units[k],
                "measured_change": change(meas),
                "simulated_change": change(sim),
                "final_error": metrics.and_then(|m| m.final_error),
                "final_error_pct": pct,
            }),
        );
    }
    json!({
        "bench": run.bench,
        "data": run.data,
        "duration_s": run.duration_s,
        "signals": rows,
        "average_abs_error_pct": if n > 0 { Value::from(sum / n as f64) } else { Value::Null },
    })
}
