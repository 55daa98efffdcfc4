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
use plant_core::{Component, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx, Table1D};
use serde::Deserialize;

use crate::driveline::DrivelineParams;
use crate::RPM_TO_RAD_S;

/// `lockup` object of `torque_converter.json` (T6, T7).
#[derive(Debug, Clone, PartialEq, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueConverterParams {
    /// Human text (not used).
    #[serde(default)]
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

mod ports {
    plant_core::ports! {
        inputs {
            /// Engine torque T_eng on the shaft (E7/E9), Nm, positive driving (0 at rest).
            engine_torque: Torque = 0.0;
            /// Motor torque T_mot on the shaft (M1), Nm, positive motoring.
            motor_torque: Torque = 0.0;
            /// Static friction limit T_f(0) >= 0 holding the shaft at rest (E9), Nm.
            engine_friction: Torque = 0.0;
            /// Turbine (transmission input) speed w_t, rad/s.
            turbine_speed: AngularVelocity = 0.0;
            /// Ratio i_g engaged in this step (from the transmission; 0 = neutral), -.
            gear_ratio: Dimensionless = 1.0;
            /// Lock-up clutch locked (TCM, T7), flag (ignored in neutral).
            locked: Flag = 0.0;
        }
        outputs {
            /// Shaft (pump = engine = motor) speed w_p, rad/s (= w_t when locked).
            shaft_speed: AngularVelocity = 0.0 => [turbine_speed, locked, gear_ratio];
            /// Torque into the transmission T_t (T2/T3 open, T_eng + T_mot locked), Nm.
            turbine_torque: Torque = 0.0 => [engine_torque, motor_torque, engine_friction, turbine_speed, gear_ratio, locked];
            /// J_shaft when locked (at the turbine), 0 when open or in neutral, kg m2.
            reflected_inertia: Inertia = 0.0 => [locked, gear_ratio];
            /// Torque taken from the shaft T_p (T2/T3 open; T_eng + T_mot locked), Nm.
            pump_torque: Torque = 0.0 => [engine_torque, motor_torque, turbine_speed, gear_ratio, locked];
            /// Converter loss T_p w_p - T_t w_t when open, 0 locked, W (>= 0).
            loss_power: Power = 0.0 => [engine_torque, motor_torque, turbine_speed, gear_ratio, locked];
        }
    }
}
pub use ports::{input, output};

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

impl TorqueConverter {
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

    /// One step (plain API): returns this step's `(shaft_speed, turbine_torque, pump_torque)`
    /// and advances the state by `dt` s. `drive` = T_eng + T_mot, Nm.
    pub fn step(
        &mut self,
        dt: f64,
        drive: f64,
        static_friction: f64,
        turbine_speed: f64,
        ratio: f64,
        locked: bool,
    ) -> (f64, f64, f64) {
        let w_p = self.shaft_speed(locked, turbine_speed, ratio);
        let t = self.open_torques(w_p, turbine_speed, ratio);
        let (t_t, t_p) = if locked && ratio > 0.0 {
            (drive, drive)
        } else {
            (t.turbine, t.pump)
        };
        self.advance(dt, drive, static_friction, turbine_speed, ratio, locked);
        (w_p, t_t, t_p)
    }

    fn advance(
        &mut self,
        dt: f64,
        drive: f64,
        static_friction: f64,
        turbine_speed: f64,
        ratio: f64,
        locked: bool,
    ) {
        let w_p = self.shaft_speed(locked, turbine_speed, ratio);
        let neutral = ratio <= 0.0;
        if locked && !neutral {
            self.w_p = w_p;
        } else {
            let t_p = self.open_torques(w_p, turbine_speed, ratio).pump;
            let net = Self::net_shaft_torque(w_p, drive, t_p, static_friction);
            self.w_p = (w_p + dt * net / self.shaft_inertia).max(0.0);
        }
        self.was_locked = locked && !neutral;
        self.ratio_prev = ratio;
    }
}

impl Component for TorqueConverter {
    fn kind(&self) -> &'static str {
        "drivetrain.torque_converter"
    }
    fn input_ports(&self) -> Vec<InputPort> {
        ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        ports::output_ports()
    }
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let ratio = u.get(input::gear_ratio);
        let locked = u.flag(input::locked) && ratio > 0.0;
        let w_t = u.get(input::turbine_speed);
        let w_p = self.shaft_speed(locked, w_t, ratio);
        let drive = u.get(input::engine_torque) + u.get(input::motor_torque);
        y.set(output::shaft_speed, w_p);
        if locked {
            y.set(output::turbine_torque, drive);
            y.set(output::pump_torque, drive);
            y.set(output::reflected_inertia, self.shaft_inertia);
            y.set(output::loss_power, 0.0);
        } else {
            let t = self.open_torques(w_p, w_t, ratio);
            y.set(output::turbine_torque, t.turbine);
            y.set(output::pump_torque, t.pump);
            y.set(output::reflected_inertia, 0.0);
            y.set(output::loss_power, t.pump * w_p - t.turbine * w_t);
        }
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.advance(
            ctx.dt,
            u.get(input::engine_torque) + u.get(input::motor_torque),
            u.get(input::engine_friction),
            u.get(input::turbine_speed),
            u.get(input::gear_ratio),
            u.flag(input::locked),
        );
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(TorqueConverter::from_json(params)?))
}
plant_core::register_component!(
    "drivetrain.torque_converter",
    "K-factor torque converter with lock-up clutch and the engine/motor shaft state (T1-T6)",
    build
);
