//! Unit conversion: every accepted unit maps to a [`Quantity`] and an affine map to its bus unit.

use crate::Quantity;

/// An affine conversion `bus = value * factor + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conversion {
    /// Multiplier applied first.
    pub factor: f64,
    /// Offset added after the multiplication (temperatures only).
    pub offset: f64,
}

impl Conversion {
    /// The identity conversion.
    pub const IDENTITY: Conversion = Conversion {
        factor: 1.0,
        offset: 0.0,
    };

    /// Converts a value in the source unit to the bus unit.
    #[inline]
    pub fn to_bus(self, v: f64) -> f64 {
        v * self.factor + self.offset
    }

    /// Converts a bus value back to the source unit.
    #[inline]
    pub fn from_bus(self, v: f64) -> f64 {
        (v - self.offset) / self.factor
    }

    /// Conversion from unit `a` to unit `b` of the same quantity (`b = a * factor + offset`).
    pub fn between(from: Conversion, to: Conversion) -> Conversion {
        // bus = x*fa + oa ; y = (bus - ob)/fb
        Conversion {
            factor: from.factor / to.factor,
            offset: (from.offset - to.offset) / to.factor,
        }
    }
}

/// rpm per rad/s: `N [rpm] = w [rad/s] * RPM_PER_RAD_S` (30 / pi).
pub const RPM_PER_RAD_S: f64 = 30.0 / std::f64::consts::PI;
/// Kelvin at 0 degC: `T [K] = T [degC] + ZERO_CELSIUS_K`.
pub const ZERO_CELSIUS_K: f64 = 273.15;

/// rad/s per rpm, the factor of the `rpm` unit.
const RPM: f64 = std::f64::consts::PI / 30.0;

/// Units the reader accepts, with their quantity and conversion to the bus unit. Spelling
/// variants (`Nm` / `N m`, `m/s2` / `m/s^2`) are listed separately.
pub const UNITS: &[(&str, Quantity, f64, f64)] = &[
    ("-", Quantity::Dimensionless, 1.0, 0.0),
    ("1", Quantity::Dimensionless, 1.0, 0.0),
    ("%", Quantity::Percent, 1.0, 0.0),
    ("s", Quantity::Time, 1.0, 0.0),
    ("ms", Quantity::Time, 1e-3, 0.0),
    ("min", Quantity::Time, 60.0, 0.0),
    ("h", Quantity::Time, 3600.0, 0.0),
    ("m", Quantity::Length, 1.0, 0.0),
    ("km", Quantity::Length, 1000.0, 0.0),
    ("mi", Quantity::Length, 1609.344, 0.0),
    ("ft", Quantity::Length, 0.3048, 0.0),
    ("m/s", Quantity::Velocity, 1.0, 0.0),
    ("km/h", Quantity::Velocity, 1.0 / 3.6, 0.0),
    ("kph", Quantity::Velocity, 1.0 / 3.6, 0.0),
    ("mph", Quantity::Velocity, 0.44704, 0.0),
    ("m/s2", Quantity::Acceleration, 1.0, 0.0),
    ("m/s^2", Quantity::Acceleration, 1.0, 0.0),
    ("g0", Quantity::Acceleration, 9.80665, 0.0),
    ("rad/s", Quantity::AngularVelocity, 1.0, 0.0),
    ("rpm", Quantity::AngularVelocity, RPM, 0.0),
    ("Nm", Quantity::Torque, 1.0, 0.0),
    ("N m", Quantity::Torque, 1.0, 0.0),
    ("N*m", Quantity::Torque, 1.0, 0.0),
    ("lbft", Quantity::Torque, 1.355_817_948, 0.0),
    ("N", Quantity::Force, 1.0, 0.0),
    ("kN", Quantity::Force, 1000.0, 0.0),
    ("lbf", Quantity::Force, 4.448_221_615, 0.0),
    ("W", Quantity::Power, 1.0, 0.0),
    ("kW", Quantity::Power, 1000.0, 0.0),
    ("hp", Quantity::Power, 745.699_872, 0.0),
    ("J", Quantity::Energy, 1.0, 0.0),
    ("kJ", Quantity::Energy, 1000.0, 0.0),
    ("MJ", Quantity::Energy, 1e6, 0.0),
    ("Wh", Quantity::Energy, 3600.0, 0.0),
    ("kWh", Quantity::Energy, 3.6e6, 0.0),
    ("A", Quantity::Current, 1.0, 0.0),
    ("mA", Quantity::Current, 1e-3, 0.0),
    ("V", Quantity::Voltage, 1.0, 0.0),
    ("mV", Quantity::Voltage, 1e-3, 0.0),
    ("kV", Quantity::Voltage, 1000.0, 0.0),
    ("ohm", Quantity::Resistance, 1.0, 0.0),
    ("mohm", Quantity::Resistance, 1e-3, 0.0),
    ("F", Quantity::Capacitance, 1.0, 0.0),
    ("C", Quantity::Charge, 1.0, 0.0),
    ("Ah", Quantity::Charge, 3600.0, 0.0),
    ("mAh", Quantity::Charge, 3.6, 0.0),
    ("K", Quantity::Temperature, 1.0, 0.0),
    ("degC", Quantity::Temperature, 1.0, ZERO_CELSIUS_K),
    ("°C", Quantity::Temperature, 1.0, ZERO_CELSIUS_K),
    (
        "degF",
        Quantity::Temperature,
        5.0 / 9.0,
        ZERO_CELSIUS_K - 32.0 * 5.0 / 9.0,
    ),
    ("Pa", Quantity::Pressure, 1.0, 0.0),
    ("kPa", Quantity::Pressure, 1000.0, 0.0),
    ("hPa", Quantity::Pressure, 100.0, 0.0),
    ("mbar", Quantity::Pressure, 100.0, 0.0),
    ("bar", Quantity::Pressure, 1e5, 0.0),
    ("psi", Quantity::Pressure, 6_894.757_293, 0.0),
    ("kg/s", Quantity::MassFlow, 1.0, 0.0),
    ("g/s", Quantity::MassFlow, 1e-3, 0.0),
    ("mg/s", Quantity::MassFlow, 1e-6, 0.0),
    ("kg/h", Quantity::MassFlow, 1.0 / 3600.0, 0.0),
    ("g/h", Quantity::MassFlow, 1e-3 / 3600.0, 0.0),
    ("kg", Quantity::Mass, 1.0, 0.0),
    ("g", Quantity::Mass, 1e-3, 0.0),
    ("mg", Quantity::Mass, 1e-6, 0.0),
    ("lb", Quantity::Mass, 0.453_592_37, 0.0),
    ("kg m2", Quantity::Inertia, 1.0, 0.0),
    ("kg*m^2", Quantity::Inertia, 1.0, 0.0),
];

/// Looks a unit up: its quantity and conversion to the bus unit.
pub fn lookup(unit: &str) -> Option<(Quantity, Conversion)> {
    let u = unit.trim();
    UNITS
        .iter()
        .find(|(name, ..)| *name == u)
        .map(|&(_, q, factor, offset)| (q, Conversion { factor, offset }))
}

/// The conversion from `unit` to the bus unit of `quantity`, if `unit` measures that quantity.
///
/// The pure-number quantities (`Dimensionless`, `Index`, `Flag`) accept `-` and `1`; a
/// `Percent` also accepts `-` as a fraction (0.5 = 50 %).
pub fn conversion(quantity: Quantity, unit: &str) -> Option<Conversion> {
    let u = unit.trim();
    match quantity {
        Quantity::Index | Quantity::Flag | Quantity::Dimensionless
            if u == "-" || u == "1" || u.is_empty() =>
        {
            Some(Conversion::IDENTITY)
        }
        Quantity::Percent if u == "-" || u == "1" => Some(Conversion {
            factor: 100.0,
            offset: 0.0,
        }),
        _ => match lookup(u) {
            Some((q, c)) if q == quantity => Some(c),
            _ => None,
        },
    }
}

/// Every unit spelling [`conversion`] accepts for `quantity`, for error messages (the pure
/// numbers' `-` and `1`, a percentage's `-` and `1` as a fraction, included).
pub fn units_of(quantity: Quantity) -> Vec<&'static str> {
    let mut v: Vec<&'static str> = UNITS
        .iter()
        .filter(|(_, q, ..)| *q == quantity)
        .map(|(n, ..)| *n)
        .collect();
    if matches!(
        quantity,
        Quantity::Percent | Quantity::Index | Quantity::Flag | Quantity::Dimensionless
    ) {
        for u in ["-", "1"] {
            if !v.contains(&u) {
                v.push(u);
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_unit_is_accepted() {
        for q in [
            Quantity::Percent,
            Quantity::Index,
            Quantity::Flag,
            Quantity::Dimensionless,
            Quantity::Velocity,
            Quantity::Temperature,
        ] {
            let listed = units_of(q);
            assert!(!listed.is_empty(), "{q:?}");
            for u in listed {
                assert!(conversion(q, u).is_some(), "{q:?} lists {u}");
            }
        }
    }

    #[test]
    fn temperature_round_trip() {
        let c = conversion(Quantity::Temperature, "degC").unwrap();
        assert!((c.to_bus(25.0) - 298.15).abs() < 1e-12);
        let f = conversion(Quantity::Temperature, "degF").unwrap();
        assert!((f.to_bus(212.0) - 373.15).abs() < 1e-9);
        let between = Conversion::between(f, c);
        assert!((between.to_bus(32.0)).abs() < 1e-9);
    }

    #[test]
    fn speed_units() {
        let kmh = conversion(Quantity::Velocity, "km/h").unwrap();
        assert!((kmh.to_bus(36.0) - 10.0).abs() < 1e-12);
        let rpm = conversion(Quantity::AngularVelocity, "rpm").unwrap();
        assert!((rpm.to_bus(60.0) - 2.0 * std::f64::consts::PI).abs() < 1e-12);
        assert!(conversion(Quantity::Velocity, "rpm").is_none());
    }
}
