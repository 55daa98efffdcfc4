//! # plant-driver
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
//! integrator update); the component wraps the same type.

use plant_core::params::{check_finite, check_non_negative, check_positive, check_range};
use plant_core::{
    BuildCtx, Component, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx,
};
use serde::{Deserialize, Serialize};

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

mod ports {
    plant_core::ports! {
        inputs {
            /// Cycle reference speed v_ref, m/s (linearly interpolated at t_k, R1).
            speed_ref: Velocity = 0.0;
            /// Cycle reference acceleration a_ref, m/s2 (slope of the segment starting at or before t_k, R1).
            accel_ref: Acceleration = 0.0;
            /// Vehicle speed v at t_k, m/s.
            vehicle_speed: Velocity = 0.0;
        }
        outputs {
            /// Accelerator pedal, % (0..100, R3).
            accel_pedal: Percent = 0.0 => [speed_ref, accel_ref, vehicle_speed];
            /// Brake pedal, % (0..100, R3).
            brake_pedal: Percent = 0.0 => [speed_ref, accel_ref, vehicle_speed];
        }
    }
}
pub use ports::{input, output};

impl Component for Driver {
    fn kind(&self) -> &'static str {
        "driver.pi"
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
        let (a, b) = self.pedals(
            u.get(input::speed_ref),
            u.get(input::accel_ref),
            u.get(input::vehicle_speed),
        );
        y.set(output::accel_pedal, a);
        y.set(output::brake_pedal, b);
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        Driver::update(
            self,
            ctx.dt,
            u.get(input::speed_ref),
            u.get(input::accel_ref),
            u.get(input::vehicle_speed),
        );
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p: DriverParams = plant_core::params::from_value(params)?;
    Ok(Box::new(Driver::new(p)?))
}
plant_core::register_component!(
    "driver.pi",
    "PI speed-tracking driver with cycle acceleration feed-forward (R1-R3)",
    build
);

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

impl PedalFeedforwardDriver {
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

    /// Pedals `(accel_pct, brake_pct)` for the measured speed `v_ref` (m/s), the vehicle
    /// speed `v` (m/s) and the measured pedals (%). Pure.
    #[inline]
    pub fn pedals(&self, v_ref: f64, v: f64, accel_ff: f64, brake_ff: f64) -> (f64, f64) {
        if self.pi.at_standstill(v_ref, v) {
            return (accel_ff.clamp(0.0, 100.0), brake_ff.clamp(0.0, 100.0));
        }
        let ff = self.feedforward(accel_ff, brake_ff);
        self.pi.split(self.pi.control_ff(ff, v_ref, v))
    }

    /// Advances the integrator over `dt` seconds (conditional integration as R2, reset at
    /// standstill).
    #[inline]
    pub fn update(&mut self, dt: f64, v_ref: f64, v: f64, accel_ff: f64, brake_ff: f64) {
        let ff = self.feedforward(accel_ff, brake_ff);
        self.pi.update_ff(dt, ff, v_ref, v);
    }
}

mod ff_ports {
    plant_core::ports! {
        inputs {
            /// Measured speed v_ref, m/s (the log's `vehicle_speed`, linear).
            speed_ref: Velocity = 0.0;
            /// Vehicle speed v at t_k, m/s.
            vehicle_speed: Velocity = 0.0;
            /// Measured accelerator pedal, % (the log's `accel_pedal`, linear).
            accel_ff: Percent = 0.0;
            /// Measured brake pedal, % (the log's `brake_pedal`, linear).
            brake_ff: Percent = 0.0;
        }
        outputs {
            /// Accelerator pedal, % (0..100).
            accel_pedal: Percent = 0.0 => [speed_ref, vehicle_speed, accel_ff, brake_ff];
            /// Brake pedal, % (0..100).
            brake_pedal: Percent = 0.0 => [speed_ref, vehicle_speed, accel_ff, brake_ff];
        }
    }
}

impl Component for PedalFeedforwardDriver {
    fn kind(&self) -> &'static str {
        "driver.pedal_feedforward"
    }
    fn input_ports(&self) -> Vec<InputPort> {
        ff_ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        ff_ports::output_ports()
    }
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        use ff_ports::{input, output};
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let (a, b) = self.pedals(
            u.get(input::speed_ref),
            u.get(input::vehicle_speed),
            u.get(input::accel_ff),
            u.get(input::brake_ff),
        );
        y.set(output::accel_pedal, a);
        y.set(output::brake_pedal, b);
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        use ff_ports::input;
        let u = u.fixed::<{ input::COUNT }>();
        PedalFeedforwardDriver::update(
            self,
            ctx.dt,
            u.get(input::speed_ref),
            u.get(input::vehicle_speed),
            u.get(input::accel_ff),
            u.get(input::brake_ff),
        );
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build_ff(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p: DriverParams = plant_core::params::from_value(params)?;
    Ok(Box::new(PedalFeedforwardDriver::new(p)?))
}
plant_core::register_component!(
    "driver.pedal_feedforward",
    "PI driver following a measured speed on top of the measured pedals (bench driver for logs with pedals)",
    build_ff
);
