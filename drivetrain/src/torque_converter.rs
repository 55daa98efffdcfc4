//! `drivetrain.torque_converter`: K-factor torque converter with lock-up clutch and the P2
//! shaft state (SPEC T1-T6; the lock-up decision T7 is the TCM's).
//!
//! ```text
//! SR  = w_t / w_p                                                    (T1)
//! forward (w_t <= w_p): T_p = (N_p / K(SR))^2, T_t = TR(SR) T_p       (T2)
//! overrun (w_t > w_p):  T_t = T_p = -(N_t / K(w_p / w_t))^2           (T3)
//! N_p < cutoff and N_t < cutoff: T_p = T_t = 0 (tested first)         (T4)
//! open:   J_shaft dw_p/dt = T_eng + T_mot - T_p, w_p = max(w_p, 0)    (T5)
//! locked: w_p = w_t, T_t = T_eng + T_mot, J_shaft reflected           (T6)
//! ```
//!
//! Static friction at rest (E9): while `w_p == 0` the engine holds the shaft with up to
//! `engine_friction` (T_f(0)); the shaft starts turning only in a step where
//! `|T_eng + T_mot - T_p|` exceeds it, and then the excess accelerates it.
//!
//! Lock-up transitions follow the `locked` input (the TCM's T7 decision, which holds during
//! the step): on engagement `w_p := w_t` at once; on release `w_p` keeps its last locked
//! value, i.e. `w_t` of the ratio engaged during the previous step at the present speed
//! (`turbine_speed * ratio_prev / ratio_now`, which differs from `turbine_speed` when the
//! release comes with a ratio step); with the clutch open a ratio step leaves `w_p` unchanged.
//!
//! Neutral: a `gear_ratio` input <= 0 (the transmission's `ratio` in neutral) means the turbine
//! runs free: no converter torque (T_p = T_t = 0), the clutch is treated as open whatever
//! `locked` says, and the shaft follows (T5) with its own torques only.

use plant_core::params::{check_non_negative, check_range};
use plant_core::{ParamError, Table1D};
use serde::{Deserialize, Serialize};

use crate::driveline::DrivelineParams;
use crate::RPM_TO_RAD_S;

pub mod component;

/// `lockup` object of `torque_converter.json` (T6, T7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LockupParams {
    /// Lowest gear in which the clutch may lock (T7), -.
    pub min_gear: f64,
    /// Lock when V is above this (T7), km/h.
    pub engage_speed_kmh: f64,
    /// Lock only while the brake pedal is below this (T7), %.
    pub engage_brake_pedal_max_pct: f64,
    /// Open when V is below this (T7), km/h.
    pub release_speed_kmh: f64,
    /// Slip while locked (T6), rpm; only 0 is defined.
    pub locked_slip_rpm: f64,
}

impl LockupParams {
    /// Range checks (paths relative to the converter file).
    pub fn validate(&self) -> Result<(), ParamError> {
        check_range("lockup.min_gear", self.min_gear, 1.0, 8.0)?;
        if self.min_gear.fract() != 0.0 {
            return Err(ParamError::new(
                "lockup.min_gear",
                format!("must be a whole gear number, found {}", self.min_gear),
            ));
        }
        check_non_negative("lockup.engage_speed_kmh", self.engage_speed_kmh)?;
        check_range(
            "lockup.engage_brake_pedal_max_pct",
            self.engage_brake_pedal_max_pct,
            0.0,
            100.0,
        )?;
        check_non_negative("lockup.release_speed_kmh", self.release_speed_kmh)?;
        if self.release_speed_kmh > self.engage_speed_kmh {
            return Err(ParamError::new(
                "lockup.release_speed_kmh",
                format!(
                    "must not exceed engage_speed_kmh ({}), found {}",
                    self.engage_speed_kmh, self.release_speed_kmh
                ),
            ));
        }
        if self.locked_slip_rpm != 0.0 {
            return Err(ParamError::new(
                "lockup.locked_slip_rpm",
                format!(
                    "only 0 (w_p = w_t) is defined, found {}",
                    self.locked_slip_rpm
                ),
            ));
        }
        Ok(())
    }
}

/// `torque_converter.json` (SPEC 3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueConverterParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// TR(SR) (T2), speed ratio -> -.
    pub torque_ratio: Table1D,
    /// K(SR) (T2, T3), speed ratio -> rpm/sqrt(Nm).
    pub capacity_factor: Table1D,
    /// Lock-up logic (T7) and slip (T6).
    pub lockup: LockupParams,
    /// Below this on both sides nothing is transmitted (T4), rpm.
    pub low_speed_cutoff_rpm: f64,
}

impl TorqueConverterParams {
    /// Range checks: TR >= 0, K > 0, cutoff >= 0, lock-up fields.
    pub fn validate(&self) -> Result<(), ParamError> {
        if let Some(i) = self.torque_ratio.y().iter().position(|&v| v < 0.0) {
            return Err(ParamError::new(
                format!("torque_ratio.values[{i}]"),
                "a torque ratio must not be negative",
            ));
        }
        if let Some(i) = self.capacity_factor.y().iter().position(|&v| v <= 0.0) {
            return Err(ParamError::new(
                format!("capacity_factor.values[{i}]"),
                "a capacity factor must be positive",
            ));
        }
        check_non_negative("low_speed_cutoff_rpm", self.low_speed_cutoff_rpm)?;
        self.lockup.validate()
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BuildParams {
    torque_converter: serde_json::Value,
    driveline: serde_json::Value,
}

pub use component::{input, output};

/// The K-factor converter, the lock-up clutch and the shaft speed state.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueConverter {
    torque_ratio: Table1D,
    capacity_factor: Table1D,
    cutoff_rpm: f64,
    shaft_inertia: f64,
    /// Shaft speed state w_p, rad/s (meaningful while open).
    w_p: f64,
    /// Clutch state of the previous step.
    was_locked: bool,
    /// Ratio engaged during the previous step.
    ratio_prev: f64,
}

/// Converter torques at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConverterTorques {
    /// Pump torque T_p taken from the shaft, Nm (negative in overrun).
    pub pump: f64,
    /// Turbine torque T_t delivered to the transmission, Nm.
    pub turbine: f64,
}

/// Inputs of one converter step (the component's input ports).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ConverterInputs {
    /// Shaft drive torque `T_eng + T_mot`, Nm.
    pub drive_torque: f64,
    /// Static friction limit T_f(0) >= 0 holding the shaft at rest (E9), Nm.
    pub static_friction: f64,
    /// Turbine speed w_t, rad/s.
    pub turbine_speed: f64,
    /// Ratio i_g engaged in this step (<= 0: neutral), -.
    pub ratio: f64,
    /// Lock-up clutch commanded locked (T7).
    pub locked: bool,
}

/// What one converter step delivers (the values of `t_k`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConverterStep {
    /// Shaft speed w_p, rad/s.
    pub shaft_speed: f64,
    /// Turbine torque T_t into the transmission, Nm.
    pub turbine_torque: f64,
    /// Pump torque T_p taken from the shaft, Nm.
    pub pump_torque: f64,
}

impl TorqueConverter {
    /// The registered component kind of the converter.
    pub const KIND: &'static str = "drivetrain.torque_converter";

    /// A converter from its file and the shaft inertia of `driveline.json`; starts at rest,
    /// open (SPEC 2).
    pub fn new(
        tc: &TorqueConverterParams,
        driveline: &DrivelineParams,
    ) -> Result<Self, ParamError> {
        tc.validate().map_err(|e| e.within("torque_converter"))?;
        driveline.validate().map_err(|e| e.within("driveline"))?;
        Ok(TorqueConverter {
            torque_ratio: tc.torque_ratio.clone(),
            capacity_factor: tc.capacity_factor.clone(),
            cutoff_rpm: tc.low_speed_cutoff_rpm,
            shaft_inertia: driveline.shaft_inertia_kg_m2,
            w_p: 0.0,
            was_locked: false,
            ratio_prev: 1.0,
        })
    }

    /// Builds from `{"torque_converter": ..., "driveline": ...}`; errors carry the key.
    pub fn from_json(v: &serde_json::Value) -> Result<Self, ParamError> {
        let b: BuildParams = plant_core::params::from_value(v)?;
        let tc: TorqueConverterParams = plant_core::params::from_value(&b.torque_converter)
            .map_err(|e| e.within("torque_converter"))?;
        let dl = DrivelineParams::from_json(&b.driveline).map_err(|e| e.within("driveline"))?;
        Self::new(&tc, &dl)
    }

    /// J_shaft, kg m2.
    pub fn shaft_inertia(&self) -> f64 {
        self.shaft_inertia
    }

    /// The shaft speed state w_p, rad/s.
    pub fn shaft_speed_state(&self) -> f64 {
        self.w_p
    }

    /// Sets the shaft speed state (benches, initial conditions), rad/s (clamped at 0).
    pub fn set_shaft_speed(&mut self, w_p: f64) {
        self.w_p = w_p.max(0.0);
    }

    /// Open-converter torques (T1-T4) at pump speed `w_p` and turbine speed `w_t`, rad/s.
    #[inline]
    pub fn torques(&self, w_p: f64, w_t: f64) -> ConverterTorques {
        let n_p = w_p / RPM_TO_RAD_S;
        let n_t = w_t / RPM_TO_RAD_S;
        if n_p < self.cutoff_rpm && n_t < self.cutoff_rpm {
            return ConverterTorques {
                pump: 0.0,
                turbine: 0.0,
            };
        }
        if w_t <= w_p {
            if w_p <= 0.0 {
                return ConverterTorques {
                    pump: 0.0,
                    turbine: 0.0,
                };
            }
            let sr = w_t / w_p;
            let x = n_p / self.capacity_factor.eval(sr);
            let t_p = x * x;
            ConverterTorques {
                pump: t_p,
                turbine: self.torque_ratio.eval(sr) * t_p,
            }
        } else {
            let x = n_t / self.capacity_factor.eval(w_p / w_t);
            ConverterTorques {
                pump: -x * x,
                turbine: -x * x,
            }
        }
    }

    /// Open-clutch torques at ratio `ratio`: (T1-T4), or zero in neutral (`ratio <= 0`).
    #[inline]
    pub fn open_torques(&self, w_p: f64, w_t: f64, ratio: f64) -> ConverterTorques {
        if ratio <= 0.0 {
            ConverterTorques {
                pump: 0.0,
                turbine: 0.0,
            }
        } else {
            self.torques(w_p, w_t)
        }
    }

    /// Shaft speed of this step, rad/s: `w_t` when locked; on release the last locked value
    /// `w_t * ratio_prev / ratio_now`; otherwise the state.
    #[inline]
    pub fn shaft_speed(&self, locked: bool, turbine_speed: f64, ratio_now: f64) -> f64 {
        let neutral = ratio_now <= 0.0;
        if locked && !neutral {
            turbine_speed
        } else if self.was_locked && !neutral {
            if ratio_now > 0.0 && self.ratio_prev > 0.0 {
                (turbine_speed * self.ratio_prev / ratio_now).max(0.0)
            } else {
                turbine_speed.max(0.0)
            }
        } else {
            self.w_p
        }
    }

    /// Open-clutch net shaft torque `T_eng + T_mot - T_p` after static friction at rest, Nm.
    #[inline]
    pub fn net_shaft_torque(w_p: f64, drive: f64, pump: f64, static_friction: f64) -> f64 {
        let net = drive - pump;
        if w_p > 0.0 {
            net
        } else {
            let f = static_friction.max(0.0);
            if net.abs() <= f {
                0.0
            } else {
                net - f.copysign(net)
            }
        }
    }

    /// One step (plain API): returns this step's shaft speed and torques, and advances the
    /// state by `dt` s.
    pub fn step(&mut self, dt: f64, u: &ConverterInputs) -> ConverterStep {
        let w_p = self.shaft_speed(u.locked, u.turbine_speed, u.ratio);
        let t = self.open_torques(w_p, u.turbine_speed, u.ratio);
        let (t_t, t_p) = if u.locked && u.ratio > 0.0 {
            (u.drive_torque, u.drive_torque)
        } else {
            (t.turbine, t.pump)
        };
        self.advance(dt, u);
        ConverterStep {
            shaft_speed: w_p,
            turbine_torque: t_t,
            pump_torque: t_p,
        }
    }

    /// Advances the shaft state and the clutch memory by `dt` s with the inputs of the step:
    /// `w_p = w_t` while locked (T6), else forward Euler of (T5) with static friction at rest.
    pub fn advance(&mut self, dt: f64, u: &ConverterInputs) {
        let (turbine_speed, ratio, locked) = (u.turbine_speed, u.ratio, u.locked);
        let w_p = self.shaft_speed(locked, turbine_speed, ratio);
        let neutral = ratio <= 0.0;
        if locked && !neutral {
            self.w_p = w_p;
        } else {
            let t_p = self.open_torques(w_p, turbine_speed, ratio).pump;
            let net = Self::net_shaft_torque(w_p, u.drive_torque, t_p, u.static_friction);
            self.w_p = (w_p + dt * net / self.shaft_inertia).max(0.0);
        }
        self.was_locked = locked && !neutral;
        self.ratio_prev = ratio;
    }
}
