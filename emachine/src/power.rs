//! The power chain of (M2-M4) and (U1-U2) as pure functions: efficiency map, terminal power,
//! inverter DC power and DC current, for the machine model and for the controllers that
//! predict the machine's draw (the HSC's battery-current limit).

use plant_core::params::check_efficiency;
use plant_core::units::RPM_PER_RAD_S;
use plant_core::{ParamError, Table2D};

/// Below this bus voltage, V, the DC current is reported as 0 (U2 would divide by ~0).
pub const MIN_BUS_VOLTAGE_FOR_CURRENT_V: f64 = 1.0;

/// (M3) efficiency used at shaft speed `speed` (rad/s) and torque `torque` (Nm):
/// `max(map(|N|, T sign(w)), floor)` (the map's torque axis is signed for forward rotation,
/// negative = generating; reverse rotation mirrors it).
#[inline]
pub fn efficiency(map: &Table2D, floor: f64, torque: f64, speed: f64) -> f64 {
    let n = speed * RPM_PER_RAD_S;
    let t = if n < 0.0 { -torque } else { torque };
    map.eval(n.abs(), t).max(floor)
}

/// (M2-M4) electrical power at the machine terminals, W, positive drawn, for torque `torque`
/// (Nm, positive motoring) at speed `speed` (rad/s): `P_mech / eta` motoring, `P_mech eta`
/// generating, 0 at `P_mech = 0` (or NaN).
#[inline]
pub fn map_electrical_power(map: &Table2D, floor: f64, torque: f64, speed: f64) -> f64 {
    let p_mech = torque * speed;
    if p_mech > 0.0 {
        p_mech / efficiency(map, floor, torque, speed)
    } else if p_mech < 0.0 {
        p_mech * efficiency(map, floor, torque, speed)
    } else {
        0.0
    }
}

/// (U1) DC power of the inverter, W, positive drawn from the bus, for terminal power
/// `elec_power` (W) and inverter efficiency `eta_inv`.
#[inline]
pub fn dc_power_from_elec(elec_power: f64, eta_inv: f64) -> f64 {
    if elec_power > 0.0 {
        elec_power / eta_inv
    } else if elec_power < 0.0 {
        elec_power * eta_inv
    } else {
        0.0
    }
}

/// (U2) DC current, A, positive drawn from the bus: `P_dc / V_bus`, 0 when `V_bus <`
/// [`MIN_BUS_VOLTAGE_FOR_CURRENT_V`] (or NaN).
#[inline]
pub fn dc_current(dc_power: f64, bus_voltage: f64) -> f64 {
    if bus_voltage >= MIN_BUS_VOLTAGE_FOR_CURRENT_V {
        dc_power / bus_voltage
    } else {
        0.0
    }
}

/// Checks the (M3) efficiency map (axes speed (rpm) x torque (Nm), values in [0, 1]) and its
/// floor (in (0, 1]); paths relative to the e-machine file.
pub fn validate_efficiency_map(map: &Table2D, floor: f64) -> Result<(), ParamError> {
    let e = map;
    if e.axis_units() != ["rpm", "Nm"] {
        return Err(ParamError::new(
            "efficiency.axes",
            format!(
                "units must be [\"rpm\", \"Nm\"] (speed, torque), found {:?}",
                e.axis_units()
            ),
        ));
    }
    if e.unit() != "-" {
        return Err(ParamError::new(
            "efficiency.unit",
            format!("must be \"-\", found \"{}\"", e.unit()),
        ));
    }
    let ny = e.y().len();
    for (k, &v) in e.values().iter().enumerate() {
        if !(0.0..=1.0).contains(&v) {
            return Err(ParamError::new(
                format!("efficiency.values[{}][{}]", k / ny, k % ny),
                format!(
                    "an efficiency must lie in [0, 1] (0 only as a map's fill value), found {v}"
                ),
            ));
        }
    }
    check_efficiency("efficiency_floor", floor)?;
    Ok(())
}
