//! The `drivetrain` bench (the stock-powertrain bench): torque converter, transmission, final
//! drive, chassis and TCM fed with the measured shaft torques, pedals and grade; the vehicle
//! speed, the gear, the transmission output speed and the distance are compared.
//!
//! Inputs (log signals):
//! - `engine_torque` (required, Nm) into `tc.engine_torque`; `motor_torque` (Nm, 0 when
//!   absent: the stock car) into `tc.motor_torque`.
//! - `accel_pedal`, `brake_pedal` (required, %) into the TCM with a delay of one step (as in
//!   `wsu_p2`: the TCM runs on the pedals of the previous step; `delay_s` 0.01 in the topology,
//!   its step); `brake_pedal` also into
//!   `chassis.brake_pedal`: friction brake torque `brake_torque_max * pedal / 100`, i.e. the
//!   whole brake demand on the friction brakes (right for the stock car; for a hybrid with
//!   regeneration the logged negative motor torque then brakes a second time). A log with the
//!   pass-through column `friction_brake_torque` (Nm, wheel total; the `vehicle` bench's
//!   topology records it, header `friction_brake_torque [Nm]`) feeds `chassis.brake_torque`
//!   with it instead, and the pedal is then used by the TCM only
//!   (`topologies/patches/drivetrain_friction_brake.json`).
//! - `road_grade` (%, 0 when absent), `ambient_temp` / `ambient_pressure` (25 degC,
//!   101.325 kPa when absent).
//!
//! Engine friction at rest: `tc.engine_friction` (the static friction T_f(0) that holds the
//! shaft at rest, E9) is bound to the signal `engine_static_friction` (Nm, not a LOG_SCHEMA
//! signal) with the default 0. A logged `engine_torque` is the reported torque of E14, which is
//! `-T_f(N)` for an unfuelled engine also at `N = 0` (`wsu_p2` logs -18.4 Nm at rest), while
//! the vehicle's shaft torque at rest is 0 with T_f(0) as static friction. With the logged
//! `-T_f(0)` in the drive torque and no static friction the net shaft torque at rest is the
//! vehicle's whenever the shaft breaks away (`T_mot - T_p - T_f(0)`), and the shaft stays at
//! rest otherwise (`w_p = max(w_p, 0)`); feeding T_f(0) as well would count the friction twice.
//! A log whose engine torque reads 0 at rest (an ECU that reports no friction) should carry
//! `engine_static_friction` (the `wsu_p2` LEA: 18.4 Nm). Other differences from the vehicle:
//! the reported torque follows the fuelling of the previous step (E14), so the steps where the
//! fuel is switched differ by one step.
//!
//! Start: `drivetrain.chassis` has no initial-speed parameter, so a log must start at rest
//! (the bench refuses a log whose first `vehicle_speed` is above 0.5 km/h). The TCM starts in
//! gear 1 with the clutch open, as in the vehicle.
//!
//! `--params FILE` replaces the chassis parameters (`chassis.json`).

use plant_data::Log;
use plant_vehicle_assembly::Topology;

use crate::bench::{first, BenchDef, BenchError, Compared};

/// The pass-through log column with the friction brake torque (wheel total, Nm).
pub const FRICTION_BRAKE_TORQUE: &str = "friction_brake_torque";

/// Largest first `vehicle_speed` accepted as "at rest", km/h.
pub const REST_SPEED_KMH: f64 = 0.5;

/// The bench.
pub const DEF: BenchDef = BenchDef {
    name: "drivetrain",
    summary: "torque converter, transmission, final drive, chassis and TCM on measured engine and motor torque, pedals and grade: vehicle speed, gear",
    topology: "topologies/drivetrain_bench.json",
    component: "chassis",
    required: &["engine_torque", "accel_pedal", "brake_pedal"],
    compared: &[
        Compared { signal: "vehicle_speed", port: "chassis.vehicle_speed", accumulated: false },
        Compared { signal: "gear", port: "tcm.gear", accumulated: false },
        Compared { signal: "trans_output_speed", port: "fd.input_speed", accumulated: false },
        Compared { signal: "distance", port: "chassis.distance", accumulated: true },
    ],
    prepare,
    seeds: &[],
};

/// Refuses a log that does not start at rest (the chassis and the shaft start at rest).
pub fn require_start_at_rest(bench: &str, log: &Log) -> Result<(), BenchError> {
    match first(log, "vehicle_speed") {
        Some(v) if v > REST_SPEED_KMH => Err(BenchError::UnsuitableLog {
            file: log.source.clone(),
            message: format!(
                "row {}, column vehicle_speed: the log (or the part of it) starts at {v:.2} km/h, but the {bench} bench starts at rest (drivetrain.chassis has no initial speed); cut the log at a standstill",
                log.line_number(log.first_sampled("vehicle_speed").unwrap_or(0))
            ),
        }),
        _ => Ok(()),
    }
}

fn prepare(topo: &mut Topology, log: &Log) -> Result<(), BenchError> {
    require_start_at_rest(DEF.name, log)?;
    if log.has(FRICTION_BRAKE_TORQUE) {
        crate::builtin::apply_patch(topo, "drivetrain_friction_brake")?;
    }
    Ok(())
}
