//! Bus codes: the states and modes that travel on the bus as `Index` values, each an enum
//! with its one encoding.
//!
//! Every enum has `code() -> f64` (the value on the bus), `from_code(f64) -> Option<Self>`
//! (`None` unless the value lies within 0.5 of a code, so NaN and half-way values are
//! unknown), and `as_str()` / [`FromStr`] with the names that parameter files, logs and
//! reports use (serde uses the same names).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// The integer a bus value stands for, if it lies within 0.5 of it. Truncation and two
/// neighbours instead of `f64::round`, which is a library call on the baseline x86-64 target
/// (no SSE4.1), and this runs several times per step (the bus junction inside the pack's
/// algebraic loop).
#[inline]
fn nearest_code(v: f64) -> Option<i64> {
    // Beyond 2^52 the neighbours of an f64 are integers apart: no code lies there, and the
    // cast would saturate.
    if v.is_nan() || v.abs() >= 4.5e15 {
        return None;
    }
    let t = v as i64;
    [t, t.wrapping_add(1), t.wrapping_sub(1)]
        .into_iter()
        .find(|&k| (v - k as f64).abs() < 0.5)
}

/// An unknown name, with the names accepted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} \"{found}\"; expected one of: {}", expected.join(", "))]
pub struct UnknownName {
    /// What was parsed (`BMS state`, `HSC mode`).
    pub what: &'static str,
    /// The name found.
    pub found: String,
    /// The names accepted.
    pub expected: &'static [&'static str],
}

macro_rules! bus_code_enum {
    (
        $(#[$meta:meta])*
        $name:ident, $what:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $code:literal, $text:literal $(| $alias:literal)* ; )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum $name {
            $( $(#[$vmeta])* #[serde(rename = $text $(, alias = $alias)*)] $variant = $code, )+
        }

        impl $name {
            /// Every value, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// Every name, in code order.
            pub const NAMES: &'static [&'static str] = &[$($text),+];

            /// The value on the bus.
            #[inline]
            pub const fn code(self) -> f64 {
                self as u8 as f64
            }

            /// The value a bus code stands for (`None` unless within 0.5 of a code).
            #[inline]
            pub fn from_code(v: f64) -> Option<Self> {
                match nearest_code(v)? {
                    $( $code => Some($name::$variant), )+
                    _ => None,
                }
            }

            /// The name in parameter files, logs and reports.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )+
                }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $name {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, UnknownName> {
                match s {
                    $( $text $(| $alias)* => Ok($name::$variant), )+
                    _ => Err(UnknownName { what: $what, found: s.to_string(), expected: $name::NAMES }),
                }
            }
        }
    };
}

bus_code_enum! {
    /// BMS state (SPEC Q2), the `state` output of `soft_ecus.bms`.
    BmsState, "BMS state" {
        /// Contactors open, no current.
        Off = 0, "OFF";
        /// Precharge contactor closed, DC link charging through the resistor (Q1).
        Precharge = 1, "PRECHARGE";
        /// Main contactors closed: the bus is at the pack voltage.
        Closed = 2, "CLOSED";
        /// Latched fault; the contactors open after the opening delay.
        Fault = 3, "FAULT";
    }
}

bus_code_enum! {
    /// BMS fault (SPEC Q1, Q4), the `fault_code` output of `soft_ecus.bms`: the first cause
    /// found, `None` without a fault.
    BmsFault, "BMS fault" {
        /// No fault.
        None = 0, "none";
        /// Precharge not complete within the timeout (Q1).
        PrechargeTimeout = 1, "precharge_timeout";
        /// Discharge current above (1 + margin) x the discharge limit for too long (Q4).
        OverCurrentDischarge = 2, "over_current_discharge";
        /// Charge current above (1 + margin) x the charge limit for too long (Q4).
        OverCurrentCharge = 3, "over_current_charge";
        /// Cell voltage above the over-voltage level for too long (Q4).
        CellOverVoltage = 4, "cell_over_voltage";
        /// Cell voltage below the under-voltage level for too long (Q4).
        CellUnderVoltage = 5, "cell_under_voltage";
        /// Cell temperature above the over-temperature level (Q4).
        OverTemperature = 6, "over_temperature";
        /// Insulation resistance below its threshold (Q4).
        Insulation = 7, "insulation";
        /// MCU fault (U3, Q4).
        McuFault = 8, "mcu_fault";
        /// HV shutdown request (MCU or HSC), handled as a latched fault (Q2, Q4).
        ShutdownRequest = 9, "shutdown_request";
    }
}

bus_code_enum! {
    /// HSC mode (SPEC H4): the logged `hsc_mode` (the `mode` output of `soft_ecus.hsc`), and
    /// with [`HscMode::FORCEABLE`] the strategies a run may start in or force.
    ///
    /// `engine_only` also parses as `engine-only` (the command line's spelling,
    /// [`HscMode::cli_name`]).
    HscMode, "HSC mode" {
        /// Before HV is first available.
        Off = 0, "off";
        /// Charge depleting.
        Cd = 1, "cd";
        /// Charge sustaining.
        Cs = 2, "cs";
        /// Engine only: forced, safe mode after an HV loss, or the SOC-floor latch.
        EngineOnly = 3, "engine_only" | "engine-only";
        /// Electric only.
        Ev = 4, "ev";
    }
}

impl HscMode {
    /// The strategies a run may force (every mode but `off`), in code order.
    pub const FORCEABLE: &'static [HscMode] =
        &[HscMode::Cd, HscMode::Cs, HscMode::EngineOnly, HscMode::Ev];
    /// The command-line names of [`HscMode::FORCEABLE`].
    pub const CLI_NAMES: &'static [&'static str] = &["cd", "cs", "engine-only", "ev"];

    /// The command-line name (`engine-only` with a hyphen; the others as [`HscMode::as_str`]).
    pub const fn cli_name(self) -> &'static str {
        match self {
            HscMode::EngineOnly => "engine-only",
            m => m.as_str(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for &s in BmsState::ALL {
            assert_eq!(BmsState::from_code(s.code()), Some(s));
            assert_eq!(s.as_str().parse::<BmsState>(), Ok(s));
        }
        for &m in HscMode::ALL {
            assert_eq!(HscMode::from_code(m.code()), Some(m));
            assert_eq!(m.as_str().parse::<HscMode>(), Ok(m));
            assert_eq!(m.cli_name().parse::<HscMode>(), Ok(m));
        }
        for &f in BmsFault::ALL {
            assert_eq!(BmsFault::from_code(f.code()), Some(f));
        }
        assert_eq!(BmsState::Closed.code(), 2.0);
        for (v, k) in [
            (1.6, Some(2)),
            (2.4, Some(2)),
            (-0.4, Some(0)),
            (-0.6, Some(-1)),
        ] {
            assert_eq!(nearest_code(v), k, "{v}");
        }
        for v in [
            1.5,
            2.5,
            -0.5,
            f64::NAN,
            f64::INFINITY,
            1e300,
            9.223_372_036_854_776e18,
        ] {
            assert_eq!(nearest_code(v), None, "{v}");
        }
        assert_eq!(HscMode::EngineOnly.code(), 3.0);
        assert_eq!(BmsFault::ShutdownRequest.code(), 9.0);
    }

    #[test]
    fn from_code_is_the_half_open_window() {
        assert_eq!(BmsState::from_code(2.4), Some(BmsState::Closed));
        assert_eq!(BmsState::from_code(1.6), Some(BmsState::Closed));
        assert_eq!(BmsState::from_code(1.5), None);
        assert_eq!(BmsState::from_code(2.5), None);
        assert_eq!(BmsState::from_code(f64::NAN), None);
        assert_eq!(BmsState::from_code(4.0), None);
        assert_eq!(HscMode::from_code(-1.0), None);
    }

    #[test]
    fn names_and_serde() {
        assert_eq!(
            serde_json::from_str::<HscMode>("\"engine-only\"").unwrap(),
            HscMode::EngineOnly
        );
        assert_eq!(
            serde_json::to_string(&HscMode::EngineOnly).unwrap(),
            "\"engine_only\""
        );
        assert_eq!(
            serde_json::from_str::<BmsState>("\"CLOSED\"").unwrap(),
            BmsState::Closed
        );
        let e = "turbo".parse::<HscMode>().unwrap_err();
        assert!(e.to_string().contains("engine_only"), "{e}");
    }
}
