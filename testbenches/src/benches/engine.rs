//! The `engine` bench: the ECM (pedal map, fuelling decisions, idle PI) and the mean-value
//! engine on the measured engine speed.
//!
//! - With a logged `throttle` the engine is fed the measured throttle (the prepare step applies
//!   `topologies/patches/engine_throttle.json`: no `ecm.throttle -> engine.throttle`
//!   connection, `engine.throttle` bound to the log);
//!   the ECM still decides the fuelling (rev limiter, minimum speed, deceleration fuel cut on
//!   the pedal demand). A log with a throttle and no `accel_pedal` gets the pedal at 100 %:
//!   fuelled except at the rev limiter and below the minimum speed (no DFCO information;
//!   `topologies/patches/engine_no_pedal.json`).
//! - Without it the throttle is the ECM's `pedal_to_throttle(N, accel_pedal)` plus the idle PI
//!   (`use_pedal`); the log must then have `accel_pedal`.
//! - `engine_on` defaults to 1 (a log may carry it, 0/1); ambient 25 degC / 101.325 kPa unless
//!   logged.
//!
//! `engine_torque` is compared with `engine.reported_torque` (E14: the ECU's torque estimate of
//! the previous step's fuelling, what a measured log's engine torque is, and what the
//! `wsu_p2` recorder writes), not with the shaft torque `engine.torque`. The primary signal is
//! `fuel_rate`: the measured quantity that the consumption follows; torque in a log is an
//! estimate. `fuel_used` is accumulated (final error reported).

use plant_data::Log;
use plant_vehicle_assembly::Topology;

use crate::bench::{BenchDef, BenchError, Compared};

/// The bench.
pub const DEF: BenchDef = BenchDef {
    name: "engine",
    summary: "ECM and mean-value engine on measured speed and pedal or throttle: fuel, air, manifold pressure, torque",
    topology: "topologies/engine_bench.json",
    component: "engine",
    required: &["engine_speed"],
    compared: &[
        Compared { signal: "fuel_rate", port: "engine.fuel_rate", accumulated: false },
        Compared { signal: "manifold_pressure", port: "engine.manifold_pressure", accumulated: false },
        Compared { signal: "air_mass_flow", port: "engine.air_mass_flow", accumulated: false },
        Compared { signal: "engine_torque", port: "engine.reported_torque", accumulated: false },
        Compared { signal: "fuel_used", port: "engine.fuel_used", accumulated: true },
    ],
    prepare,
    seeds: &[],
};

fn prepare(topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    if log.has("throttle") {
        crate::builtin::apply_patch(topo, "engine_throttle")?;
        if !log.has("accel_pedal") {
            crate::builtin::apply_patch(topo, "engine_no_pedal")?;
        }
    } else if !log.has("accel_pedal") {
        return Err(BenchError::UnsuitableLog {
            file: log.source.clone(),
            message: "the engine bench needs throttle or accel_pedal".into(),
        });
    }
    Ok(())
}
