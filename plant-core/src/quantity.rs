//! Physical quantities carried by ports, with their SI bus unit.

use serde::{Deserialize, Serialize};

macro_rules! quantities {
    ($( $(#[doc = $doc:literal])* $name:ident => $unit:literal ),* $(,)?) => {
        /// The physical quantity of a port or a log signal. Connecting two ports of different
        /// quantities is an assembly error.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum Quantity {
            $( $(#[doc = $doc])* $name, )*
        }

        impl Quantity {
            /// Every quantity, in declaration order.
            pub const ALL: &'static [Quantity] = &[$(Quantity::$name),*];

            /// The unit values of this quantity have on the signal bus (SI, or `%`, `-`).
            pub fn bus_unit(self) -> &'static str {
                match self { $(Quantity::$name => $unit,)* }
            }

            /// Human name of the quantity (`"Torque"`).
            pub fn name(self) -> &'static str {
                match self { $(Quantity::$name => stringify!($name),)* }
            }
        }

        /// Zero-sized marker types, one per [`Quantity`], for typed port handles
        /// (`In<q::Torque>`).
        #[allow(missing_docs)]
        pub mod q {
            $(
                #[derive(Debug, Clone, Copy)]
                pub struct $name;
                impl super::QuantityType for $name {
                    const Q: super::Quantity = super::Quantity::$name;
                }
            )*
        }
    };
}

/// A marker type naming a [`Quantity`] at compile time.
pub trait QuantityType {
    /// The quantity this marker stands for.
    const Q: Quantity;
}

quantities! {
    /// Pure number (ratio, efficiency, coefficient); bus unit `-`.
    Dimensionless => "-",
    /// Percentage 0..100 (pedal, SOC, throttle); bus unit `%`.
    Percent => "%",
    /// Integer-valued index (gear, mode, state id) carried as f64; bus unit `-`.
    Index => "-",
    /// Boolean flag, 0 or 1; bus unit `-`.
    Flag => "-",
    /// Time, s.
    Time => "s",
    /// Length or distance, m.
    Length => "m",
    /// Linear speed, m/s.
    Velocity => "m/s",
    /// Linear acceleration, m/s2.
    Acceleration => "m/s2",
    /// Angular speed, rad/s.
    AngularVelocity => "rad/s",
    /// Torque, Nm.
    Torque => "Nm",
    /// Force, N.
    Force => "N",
    /// Power, W.
    Power => "W",
    /// Energy, J.
    Energy => "J",
    /// Electric current, A.
    Current => "A",
    /// Electric potential, V.
    Voltage => "V",
    /// Electric resistance, ohm.
    Resistance => "ohm",
    /// Capacitance, F.
    Capacitance => "F",
    /// Electric charge, C.
    Charge => "C",
    /// Temperature, K.
    Temperature => "K",
    /// Pressure, Pa.
    Pressure => "Pa",
    /// Mass flow, kg/s.
    MassFlow => "kg/s",
    /// Mass, kg.
    Mass => "kg",
    /// Moment of inertia, kg m2.
    Inertia => "kg m2",
}

impl std::fmt::Display for Quantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} [{}]", self.name(), self.bus_unit())
    }
}
