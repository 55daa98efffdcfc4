//! The LOG_SCHEMA signal table: every signal a log may carry, its canonical (log) unit and its
//! quantity, with conversions between the canonical unit and the SI signal-bus unit.

use plant_core::units::{self, Conversion};
use plant_core::Quantity;

/// One signal of the LOG_SCHEMA table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signal {
    /// Column name in a log (`vehicle_speed`).
    pub name: &'static str,
    /// Canonical unit: the unit a [`crate::Log`] holds the values in (`km/h`).
    pub unit: &'static str,
    /// Physical quantity, which fixes the accepted units and the SI bus unit.
    pub quantity: Quantity,
    /// Plausible range in the canonical unit, inclusive: what a road vehicle or a cell test can
    /// log. A value outside is a reading error or a wrong column map (`docs/LOG_SCHEMA.md`).
    pub range: (f64, f64),
    /// One-line description, including the sign convention where there is one.
    pub doc: &'static str,
}

impl Signal {
    /// Conversion from the canonical unit to the SI bus unit (`bus = canonical * factor + offset`).
    pub fn bus_conversion(&self) -> Conversion {
        canonical_conversion(self.quantity, self.unit)
    }

    /// A value in the canonical unit converted to the SI bus unit (km/h -> m/s, degC -> K, ...).
    #[inline]
    pub fn to_bus(&self, canonical: f64) -> f64 {
        self.bus_conversion().to_bus(canonical)
    }

    /// A bus (SI) value converted to the canonical unit (m/s -> km/h, K -> degC, ...).
    #[inline]
    pub fn from_bus(&self, bus: f64) -> f64 {
        self.bus_conversion().from_bus(bus)
    }

    /// The SI bus unit of this signal (`m/s` for `vehicle_speed`).
    pub fn bus_unit(&self) -> &'static str {
        self.quantity.bus_unit()
    }

    /// Whether `canonical` (in the canonical unit) lies inside [`Signal::range`].
    pub fn plausible(&self, canonical: f64) -> bool {
        canonical >= self.range.0 && canonical <= self.range.1
    }

    /// Conversion from values in `unit` to this signal's canonical unit, or `None` when `unit`
    /// does not measure this signal's quantity.
    pub fn conversion_from(&self, unit: &str) -> Option<Conversion> {
        let from = units::conversion(self.quantity, unit)?;
        Some(Conversion::between(from, self.bus_conversion()))
    }
}

fn canonical_conversion(quantity: Quantity, unit: &str) -> Conversion {
    // Every canonical unit of the table is a unit of its quantity (checked by a unit test).
    units::conversion(quantity, unit).unwrap_or(Conversion::IDENTITY)
}

macro_rules! table {
    ($( $name:literal, $unit:literal, $q:ident, $lo:literal, $hi:literal, $doc:literal; )*) => {
        static SIGNALS: &[Signal] = &[
            $( Signal { name: $name, unit: $unit, quantity: Quantity::$q, range: ($lo, $hi), doc: $doc }, )*
        ];
    };
}

table! {
    "time", "s", Time, -1e10, 1e10, "Time from the start of the log, s; strictly increasing, need not be evenly spaced.";
    "vehicle_speed", "km/h", Velocity, 0.0, 500.0, "Vehicle speed, km/h.";
    "distance", "km", Length, 0.0, 2e6, "Distance travelled, km.";
    "accel_pedal", "%", Percent, 0.0, 100.0, "Accelerator pedal position, 0..100 %.";
    "accel_pedal_2", "%", Percent, 0.0, 100.0, "Second (redundant) accelerator pedal sensor, 0..100 %.";
    "brake_pedal", "%", Percent, 0.0, 100.0, "Brake pedal position, 0..100 %.";
    "shift_lever", "-", Index, 0.0, 3.0, "Shift lever position index.";
    "road_grade", "%", Percent, -50.0, 50.0, "Road grade, % (rise/run * 100, positive uphill).";
    "ambient_temp", "degC", Temperature, -60.0, 70.0, "Ambient air temperature, degC.";
    "ambient_pressure", "kPa", Pressure, 40.0, 120.0, "Ambient air pressure, kPa.";
    "gear", "-", Index, -1.0, 12.0, "Engaged transmission gear (0 = neutral).";
    "tc_lockup", "-", Flag, 0.0, 1.0, "Torque-converter lock-up clutch engaged, 0/1.";
    "trans_output_speed", "rpm", AngularVelocity, -3000.0, 15000.0, "Transmission output shaft speed, rpm.";
    "engine_speed", "rpm", AngularVelocity, 0.0, 12000.0, "Engine crankshaft speed, rpm.";
    "engine_torque", "Nm", Torque, -1000.0, 3000.0, "Engine brake torque, Nm.";
    "throttle", "%", Percent, 0.0, 100.0, "Throttle plate opening, 0..100 %.";
    "manifold_pressure", "kPa", Pressure, 0.0, 400.0, "Intake manifold absolute pressure, kPa.";
    "air_mass_flow", "g/s", MassFlow, 0.0, 2000.0, "Engine intake air mass flow, g/s.";
    "fuel_rate", "g/s", MassFlow, 0.0, 200.0, "Fuel mass flow, g/s.";
    "fuel_used", "g", Mass, 0.0, 1e7, "Cumulative fuel used, g.";
    "motor_speed", "rpm", AngularVelocity, -30000.0, 30000.0, "Electric machine shaft speed, rpm.";
    "motor_torque_cmd", "Nm", Torque, -5000.0, 5000.0, "Electric machine torque command, Nm (positive motoring).";
    "motor_torque", "Nm", Torque, -5000.0, 5000.0, "Electric machine shaft torque, Nm (positive motoring).";
    "motor_temp", "degC", Temperature, -60.0, 250.0, "Electric machine temperature, degC.";
    "mcu_dc_current", "A", Current, -2000.0, 2000.0, "Motor controller DC-link current, A (positive drawn from the bus).";
    "battery_current", "A", Current, -2000.0, 2000.0, "Battery pack current, A (positive discharging).";
    "battery_voltage", "V", Voltage, 0.0, 1500.0, "Battery pack terminal voltage, V.";
    "battery_soc", "%", Percent, 0.0, 100.0, "Battery state of charge, 0..100 %.";
    "battery_temp", "degC", Temperature, -60.0, 150.0, "Battery (cell) temperature, degC.";
    "dcdc_current", "A", Current, -2000.0, 2000.0, "DC/DC converter HV-side current, A (positive drawn from the bus).";
    "hsc_mode", "-", Index, 0.0, 4.0, "Hybrid supervisory controller mode: 0 off, 1 CD, 2 CS, 3 engine only, 4 EV.";
}

/// Every signal of the LOG_SCHEMA table, in table order (`time` first).
pub fn signals() -> &'static [Signal] {
    SIGNALS
}

/// The table entry of the signal `name`, or `None` when `name` is not a LOG_SCHEMA signal.
pub fn signal(name: &str) -> Option<&'static Signal> {
    SIGNALS.iter().find(|s| s.name == name)
}

/// A value of signal `name` in its canonical unit converted to the SI bus unit; `None` for a
/// name outside the table.
pub fn to_bus(name: &str, canonical: f64) -> Option<f64> {
    signal(name).map(|s| s.to_bus(canonical))
}

/// A bus (SI) value of signal `name` converted to its canonical unit; `None` for a name outside
/// the table.
pub fn from_bus(name: &str, bus: f64) -> Option<f64> {
    signal(name).map(|s| s.from_bus(bus))
}

/// Splits a column header into its name and optional bracketed unit:
/// `vehicle_speed[mph]` -> (`vehicle_speed`, `Some("mph")`), `Time [s]` -> (`Time`, `Some("s")`),
/// `gear` -> (`gear`, `None`). Blanks around both parts are dropped.
pub fn split_header(header: &str) -> (&str, Option<&str>) {
    let h = header.trim();
    if let Some(body) = h.strip_suffix(']') {
        if let Some(i) = body.rfind('[') {
            return (body[..i].trim(), Some(body[i + 1..].trim()));
        }
    }
    (h, None)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn canonical_units_are_units_of_their_quantity() {
        for s in signals() {
            assert!(
                units::conversion(s.quantity, s.unit).is_some(),
                "{}: {}",
                s.name,
                s.unit
            );
        }
        let mut names: Vec<_> = signals().iter().map(|s| s.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), signals().len());
    }

    #[test]
    fn bus_conversions() {
        let v = signal("vehicle_speed").unwrap();
        assert!((v.to_bus(36.0) - 10.0).abs() < 1e-12);
        assert!((v.from_bus(10.0) - 36.0).abs() < 1e-12);
        assert!((to_bus("ambient_temp", 25.0).unwrap() - 298.15).abs() < 1e-12);
        assert!((from_bus("ambient_pressure", 101_325.0).unwrap() - 101.325).abs() < 1e-12);
        let rpm = signal("motor_speed").unwrap();
        assert!((rpm.to_bus(30.0) - std::f64::consts::PI).abs() < 1e-12);
        assert!(
            (rpm.conversion_from("rad/s")
                .unwrap()
                .to_bus(std::f64::consts::PI)
                - 30.0)
                .abs()
                < 1e-9
        );
        assert!(signal("nope").is_none());
        assert_eq!(signal("hsc_mode").unwrap().bus_unit(), "-");
    }
}
