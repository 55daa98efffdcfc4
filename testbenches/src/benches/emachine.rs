//! The `emachine` bench: motor controller (saturation, protections) and e-machine fed with the
//! measured torque command, shaft speed and battery voltage; DC current and shaft torque
//! compared.
//!
//! Timing against the closed-loop vehicle (`wsu_p2`): the vehicle feeds the MCU's `dc_voltage`
//! and the machine's `dc_voltage_limit` with the bus voltage of the previous step (delay 1) and
//! the machine's `dc_voltage` with this step's; the bench feeds all three with the logged
//! `battery_voltage` (zero-order hold), so the torque limits (field weakening, MCU
//! under-voltage cut) see a voltage one step later than in the vehicle. During precharge the
//! vehicle's bus voltage is the precharge voltage, the bench's the pack voltage. The winding
//! temperature starts at the coolant temperature (`emachine.map` has no initial-temperature
//! parameter), as in the vehicle.
//!
//! `--params FILE` replaces the machine's `{machine, inverter}` object; the MCU keeps the
//! reference curves (a different machine needs its own MCU file too, as in
//! `topologies/bmw_i3_edrive_bench.json`).

use plant_data::Log;
use plant_vehicle_assembly::Topology;

use crate::bench::{BenchDef, BenchError, Compared};

/// The bench.
pub const DEF: BenchDef = BenchDef {
    name: "emachine",
    summary: "motor controller and e-machine on measured torque command, speed and voltage: DC current and torque",
    topology: "topologies/emachine_bench.json",
    component: "em",
    required: &["motor_torque_cmd", "motor_speed", "battery_voltage"],
    compared: &[
        Compared { signal: "mcu_dc_current", port: "em.dc_current", accumulated: false },
        Compared { signal: "motor_torque", port: "em.torque", accumulated: false },
    ],
    prepare,
    seeds: &[],
};

/// Nothing to prepare: the machine has no state but its winding temperature, which starts at
/// the coolant temperature.
fn prepare(_topo: &mut Topology, _log: &Log) -> Result<(), BenchError> {
    Ok(())
}

/// The BMW i3 e-drive bench: the i3 MCU and e-machine (`data/params/bmw_i3`) on the measured
/// shaft torque (taken as the command: the i3 logs carry no command), speed and voltage, plus
/// a 12 V load (`ess.accessory`) and an auxiliary current `aux_current` (A, heating and air
/// conditioning; a pass-through column the caller adds, 0 when absent) on the HV bus; the pack
/// current is compared.
pub const EDRIVE: BenchDef = BenchDef {
    name: "edrive",
    summary: "BMW i3 e-drive (MCU, e-machine, 12 V load, auxiliaries) on measured torque, speed and voltage: pack current",
    topology: "topologies/bmw_i3_edrive_bench.json",
    component: "em",
    required: &["motor_torque", "motor_speed", "battery_voltage"],
    compared: &[
        Compared { signal: "battery_current", port: "bus.pack_current", accumulated: false },
        Compared { signal: "motor_torque", port: "em.torque", accumulated: false },
    ],
    prepare,
    seeds: &[],
};
