//! # plant-driver
//!
//! For: the drivers that close the speed loop of a vehicle. Depends on: plant-core only.
//!
//! PI speed-tracking driver with cycle feed-forward, registered as `driver.pi`
//! (reference `driver.json`, SPEC 3.12, equations R1-R3).
//!
//! ```text
//! e     = v_ref - v                                      [m/s]
//! u     = kff * a_ref + kp * e + I                       [%]            (R2)
//! I    += ki * e * dt   unless u >= 100 with e > 0, or brake_gain * u <= -100 with e < 0;
//!         |I| <= integrator_limit_pct
//! accel = clamp(u, 0, 100),  brake = clamp(-brake_gain * u, 0, 100)                (R3)
//! standstill (v_ref and v both below stop_speed_kmh): accel 0, brake = stop_brake_pedal_pct,
//!         I = 0, the PI is not evaluated.
//! ```
//!
//! `v_ref` is the cycle speed linearly interpolated at `t_k` and `a_ref` the slope of the cycle
//! segment that starts at or before `t_k` (R1); both are provided by the assembly (or by the
//! caller of the plain API). `u` uses the integrator before this step's update, which follows
//! it.
//!
//! The plain API is [`Driver::pedals`] (pure) and [`Driver::step`] (pedals, then the
//! integrator update); [`component`] holds the ports and the thin [`plant_core::Component`]
//! wrappers, and each model's `KIND` constant names its registered kind.
//!
//! Embedded without the assembly, from the reference parameters: the driver presses the
//! accelerator when the vehicle is slower than the reference, brakes when it is faster, and
//! holds the brake at standstill.
//!
//! ```
//! use plant_driver::{Driver, DriverParams};
//! let text = include_str!("../../data/reference/wsu_p2/driver.json");
//! let p: DriverParams = serde_json::from_str(text).unwrap();
//! let mut d = Driver::new(p).unwrap();
//! let (accel, brake) = d.step(0.01, 20.0, 0.0, 18.0); // dt s, v_ref m/s, a_ref m/s2, v m/s
//! assert!(accel > 0.0 && brake == 0.0);
//! let (accel, brake) = d.pedals(20.0, 0.0, 23.0);
//! assert!(accel == 0.0 && brake > 0.0);
//! let (accel, brake) = d.pedals(0.0, 0.0, 0.0);
//! assert_eq!((accel, brake), (0.0, d.params().stop_brake_pedal_pct));
//! ```

use plant_core::params::{check_finite, check_non_negative, check_positive, check_range};
use plant_core::ParamError;
use serde::{Deserialize, Serialize};

pub mod component;

pub use component::{input, output};

/// Parameters of the PI driver: the reference `driver.json` (SPEC 3.12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Proportional gain kp, % per m/s of speed error (R2).
    pub kp_pct_per_m_per_s: f64,
    /// Integral gain ki, % per m of integrated speed error (R2).
    pub ki_pct_per_m: f64,
    /// Acceleration feed-forward gain kff, % per m/s2 of cycle slope (R2).
    pub kff_pct_per_m_per_s2: f64,
    /// Brake pedal per unit of negative `u` (R3), dimensionless, > 0.
    pub brake_gain: f64,
    /// Bound of the integrator magnitude |I|, % (R2).
    pub integrator_limit_pct: f64,
    /// Standstill hold threshold on both the reference and the vehicle speed, km/h (R3).
    pub stop_speed_kmh: f64,
    /// Brake pedal held at standstill, % (R3).
    pub stop_brake_pedal_pct: f64,
}

impl DriverParams {
    /// Checks every field; the error names the JSON path of the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_non_negative("kp_pct_per_m_per_s", self.kp_pct_per_m_per_s)?;
        check_non_negative("ki_pct_per_m", self.ki_pct_per_m)?;
        check_finite("kff_pct_per_m_per_s2", self.kff_pct_per_m_per_s2)?;
        check_positive("brake_gain", self.brake_gain)?;
        check_non_negative("integrator_limit_pct", self.integrator_limit_pct)?;
        check_non_negative("stop_speed_kmh", self.stop_speed_kmh)?;
        check_range(
            "stop_brake_pedal_pct",
            self.stop_brake_pedal_pct,
            0.0,
            100.0,
        )?;
        Ok(())
    }
}

/// The PI speed-tracking driver (R1-R3): parameters and the integrator state.
#[derive(Debug, Clone, PartialEq)]
pub struct Driver {
    p: DriverParams,
    /// Standstill threshold converted to m/s.
    stop_speed_mps: f64,
    /// Integrator I, % (signed: positive accelerates, negative brakes).
    integrator: f64,
}

impl Driver {
    /// The registered component kind of the PI driver.
    pub const KIND: &'static str = "driver.pi";

    /// A driver with validated parameters and the integrator at 0.
    pub fn new(p: DriverParams) -> Result<Self, ParamError> {
        p.validate()?;
        let stop_speed_mps = p.stop_speed_kmh / 3.6;
        Ok(Driver {
            p,
            stop_speed_mps,
            integrator: 0.0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DriverParams {
        &self.p
    }

    /// Integrator state I, %.
    pub fn integrator(&self) -> f64 {
        self.integrator
    }

    /// Sets the integrator state I, % (clamped to the integrator limit), e.g. to start a
    /// bench from a trimmed state.
    pub fn set_integrator(&mut self, i_pct: f64) {
        let l = self.p.integrator_limit_pct;
        self.integrator = i_pct.clamp(-l, l);
    }

    /// Resets the integrator to 0.
    pub fn reset(&mut self) {
        self.integrator = 0.0;
    }

    /// True when both the reference speed `v_ref` and the vehicle speed `v` (m/s) are below
    /// `stop_speed_kmh` (R3 standstill hold).
    #[inline]
    pub fn at_standstill(&self, v_ref: f64, v: f64) -> bool {
        v_ref < self.stop_speed_mps && v < self.stop_speed_mps
    }

    /// Controller output `u`, % (R2), with the present integrator; meaningless at standstill.
    #[inline]
    pub fn control(&self, v_ref: f64, a_ref: f64, v: f64) -> f64 {
        self.control_ff(self.p.kff_pct_per_m_per_s2 * a_ref, v_ref, v)
    }

    /// `u` of R2 with the feed-forward term `ff` (%) in place of `kff * a_ref`.
    #[inline]
    fn control_ff(&self, ff: f64, v_ref: f64, v: f64) -> f64 {
        ff + self.p.kp_pct_per_m_per_s * (v_ref - v) + self.integrator
    }

    /// The pedals `(accel_pct, brake_pct)` of controller output `u` (R3).
    #[inline]
    fn split(&self, u: f64) -> (f64, f64) {
        (
            u.clamp(0.0, 100.0),
            (-self.p.brake_gain * u).clamp(0.0, 100.0),
        )
    }

    /// Pedals `(accel_pct, brake_pct)`, both in 0..100, for reference speed `v_ref` (m/s),
    /// reference acceleration `a_ref` (m/s2, cycle slope) and vehicle speed `v` (m/s). Pure.
    #[inline]
    pub fn pedals(&self, v_ref: f64, a_ref: f64, v: f64) -> (f64, f64) {
        if self.at_standstill(v_ref, v) {
            return (0.0, self.p.stop_brake_pedal_pct);
        }
        self.split(self.control(v_ref, a_ref, v))
    }

    /// Advances the integrator over a step of `dt` seconds with the inputs of the step
    /// (conditional integration, |I| bounded; reset to 0 at standstill).
    #[inline]
    pub fn update(&mut self, dt: f64, v_ref: f64, a_ref: f64, v: f64) {
        self.update_ff(dt, self.p.kff_pct_per_m_per_s2 * a_ref, v_ref, v);
    }

    /// [`update`](Driver::update) with the feed-forward term `ff` (%) in place of
    /// `kff * a_ref`.
    #[inline]
    fn update_ff(&mut self, dt: f64, ff: f64, v_ref: f64, v: f64) {
        if self.at_standstill(v_ref, v) {
            self.reset();
            return;
        }
        let u = self.control_ff(ff, v_ref, v);
        self.integrate(dt, v_ref - v, u);
    }

    /// The conditional integration of R2 for speed error `e` (m/s) and controller output `u`
    /// (%): no integration while `u` saturates a pedal in the direction of `e`; |I| bounded.
    #[inline]
    fn integrate(&mut self, dt: f64, e: f64, u: f64) {
        let saturated = (u >= 100.0 && e > 0.0) || (self.p.brake_gain * u <= -100.0 && e < 0.0);
        if !saturated {
            let l = self.p.integrator_limit_pct;
            self.integrator = (self.integrator + self.p.ki_pct_per_m * e * dt).clamp(-l, l);
        }
    }

    /// One step: the pedals `(accel_pct, brake_pct)` of [`pedals`](Driver::pedals) from the
    /// integrator before the step, then the integrator update over `dt` seconds.
    #[inline]
    pub fn step(&mut self, dt: f64, v_ref: f64, a_ref: f64, v: f64) -> (f64, f64) {
        let out = self.pedals(v_ref, a_ref, v);
        self.update(dt, v_ref, a_ref, v);
        out
    }
}

/// The PI driver of [`Driver`] tracking a measured speed on top of the measured pedals,
/// registered as `driver.pedal_feedforward`: the bench driver for a log that has both the
/// speed and the pedals its driver pressed.
///
/// ```text
/// u_ff  = accel_ff                     if accel_ff > 0
///       = -brake_ff / brake_gain       else                 (R3 inverted)
/// u     = u_ff + kp * e + I            (no kff * a_ref: the logged pedals carry it)
/// I    += ki * e * dt   with the saturation and bound rules of R2
/// accel = clamp(u, 0, 100),  brake = clamp(-brake_gain * u, 0, 100)
/// standstill (v_ref and v below stop_speed_kmh): the logged pedals unchanged, I = 0.
/// ```
///
/// Why: a PI driver that follows a logged speed lags it by its own tracking error (it
/// leaves the brake hold only once the logged speed has crossed the stop threshold, then
/// presses harder to catch up), so the supervisory controller downstream sees other pedal
/// peaks than the log's driver produced and decides other engine starts. With the logged
/// pedals as feed-forward the model that wrote the log reproduces it (the correction stays
/// near zero), and a plant that differs from the log (more mass, more drag) still follows
/// the logged speed: the correction supplies the difference, and the energy signals show it.
#[derive(Debug, Clone, PartialEq)]
pub struct PedalFeedforwardDriver {
    pi: Driver,
}

/// Inputs of one [`PedalFeedforwardDriver`] evaluation (the component's input ports).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PedalInputs {
    /// Measured speed v_ref, m/s.
    pub speed_ref: f64,
    /// Vehicle speed v at t_k, m/s.
    pub vehicle_speed: f64,
    /// Measured accelerator pedal, %.
    pub accel_ff: f64,
    /// Measured brake pedal, %.
    pub brake_ff: f64,
}

impl PedalFeedforwardDriver {
    /// The registered component kind of the pedal feed-forward driver.
    pub const KIND: &'static str = "driver.pedal_feedforward";

    /// A driver with validated parameters (`kff_pct_per_m_per_s2` is not used) and I = 0.
    pub fn new(p: DriverParams) -> Result<Self, ParamError> {
        Ok(PedalFeedforwardDriver {
            pi: Driver::new(p)?,
        })
    }

    /// Integrator state I, %.
    pub fn integrator(&self) -> f64 {
        self.pi.integrator
    }

    /// The signed pedal command `u_ff` (%) equivalent to the pedals `(accel, brake)` (R3
    /// inverted; the accelerator wins when both are pressed).
    #[inline]
    pub fn feedforward(&self, accel_pct: f64, brake_pct: f64) -> f64 {
        if accel_pct > 0.0 {
            accel_pct
        } else {
            -brake_pct.max(0.0) / self.pi.p.brake_gain
        }
    }

    /// Pedals `(accel_pct, brake_pct)` for the measured speed, the vehicle speed and the
    /// measured pedals of `u`. Pure.
    #[inline]
    pub fn pedals(&self, u: &PedalInputs) -> (f64, f64) {
        let (v_ref, v) = (u.speed_ref, u.vehicle_speed);
        if self.pi.at_standstill(v_ref, v) {
            return (u.accel_ff.clamp(0.0, 100.0), u.brake_ff.clamp(0.0, 100.0));
        }
        let ff = self.feedforward(u.accel_ff, u.brake_ff);
        self.pi.split(self.pi.control_ff(ff, v_ref, v))
    }

    /// Advances the integrator over `dt` seconds with the inputs `u` of the step
    /// (conditional integration as R2, reset at standstill).
    #[inline]
    pub fn update(&mut self, dt: f64, u: &PedalInputs) {
        let ff = self.feedforward(u.accel_ff, u.brake_ff);
        self.pi.update_ff(dt, ff, u.speed_ref, u.vehicle_speed);
    }

    /// One step: the pedals of [`pedals`](PedalFeedforwardDriver::pedals) from the
    /// integrator before the step, then the integrator update over `dt` seconds.
    #[inline]
    pub fn step(&mut self, dt: f64, u: &PedalInputs) -> (f64, f64) {
        let out = self.pedals(u);
        self.update(dt, u);
        out
    }
}
