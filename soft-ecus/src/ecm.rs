//! `soft_ecus.ecm`: the engine control module (reference SPEC 3.6, E12-E13).
//!
//! - (E12) fuelling: engine on, no crank phase (H10), `N >= fuel_on_min_speed_rpm`, and neither
//!   the rev limiter (cut at `N >= rev_limit_rpm`, resume at `N <= rev_limit_resume_rpm`) nor the
//!   deceleration fuel cut (cut when the torque request `<= dfco.torque_request_max_Nm` and
//!   `N > idle + dfco.min_speed_above_idle_rpm`; resume when the request rises above it or
//!   `N < idle + dfco.resume_speed_above_idle_rpm`) is latched.
//! - (E13) throttle `= max(throttle_for_torque(N, T_req), throttle_idle)` (with `use_pedal`:
//!   `pedal_to_throttle(N, accel_pedal)` instead of the torque map). The idle PI is active while
//!   the engine is fuelled and `accel_pedal < idle_pi.active_accel_pedal_max_pct`, else its output
//!   is 0 and its integrator reset: `e = idle - N`, `u = kp e + I`, `throttle_idle = clamp(u,
//!   min, max)`, `I += ki e dt` (then clamped to the same range) only when `u` is not saturated
//!   in the direction of `e` (conditional integration).
//! - Engine off: throttle 0, no fuel.
//!
//! Timing: [`Ecm::decide`] is pure and computes this step's decision from the latches and
//! integrator of the previous steps and the present inputs; [`Ecm::update`] stores the latches
//! of that decision and integrates the PI. [`EcmComponent`] (module [`component`]) is the
//! registered component `soft_ecus.ecm` around the model.
//!
//! With `use_pedal` the DFCO request is the pedal's torque demand of the same map that
//! `pedal_to_throttle` inverts (H3 without the motor): `T_req = -T_f + p/100 (wot + T_f)`, with
//! `T_f` from the Heywood formula (E8).
//!
//! Parameters: the engine file (read as controller knowledge: `ecm`, `throttle_for_torque`,
//! `wot_torque`, `friction`, `displacement_m3`; other fields of the file are ignored), plus the
//! optional `use_pedal` (bool, default false) and `ext`: `idle_speed_offset_rpm` (added to the
//! idle target of the PI and to the idle reference of the DFCO thresholds) and `idle_gain_scale`
//! (multiplies kp and ki).

#![allow(non_snake_case)] // parameter keys mirror the files (`_Nm`)

use plant_core::params::{check_finite, check_non_negative, check_positive};
use plant_core::units::RPM_PER_RAD_S;
use plant_core::{ParamError, Table1D, Table2D};
use plant_engine::friction::{Friction, FrictionParams};
use serde::Deserialize;

pub mod component;
pub use component::ports::{self, input, output};
pub use component::EcmComponent;

/// Idle speed PI (`ecm.idle_pi`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdlePiParams {
    /// Proportional gain, %/rpm.
    pub kp_pct_per_rpm: f64,
    /// Integral gain, %/(rpm s).
    pub ki_pct_per_rpm_s: f64,
    /// The PI is active below this accelerator pedal, %.
    pub active_accel_pedal_max_pct: f64,
    /// Output and integrator lower limit, %.
    pub output_min_pct: f64,
    /// Output and integrator upper limit, %.
    pub output_max_pct: f64,
}

/// Deceleration fuel cut (`ecm.dfco`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DfcoParams {
    /// Cut when the torque request is at or below this, Nm.
    pub torque_request_max_Nm: f64,
    /// ... and the speed is above idle + this, rpm.
    pub min_speed_above_idle_rpm: f64,
    /// Resume below idle + this, rpm.
    pub resume_speed_above_idle_rpm: f64,
}

/// Bounds of the reference idle test (`ecm.idle_pi_check`; not used by the controller).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdlePiCheck {
    /// Load step, Nm.
    pub load_step_Nm: f64,
    /// Largest speed dip allowed, rpm.
    pub max_dip_rpm: f64,
    /// Largest overshoot allowed, rpm.
    pub max_overshoot_rpm: f64,
    /// Settling band around idle, rpm.
    pub band_rpm: f64,
    /// Time after the step from which the speed stays in the band, s.
    pub settle_time_max_s: f64,
    /// Largest error 6 s after the step, rpm.
    pub steady_error_max_rpm: f64,
}

/// The `ecm` block of the engine file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EcmBlock {
    /// Throttle for an accelerator pedal (N rpm, pedal %), % (E13, `use_pedal`).
    pub pedal_to_throttle: Table2D,
    /// Idle speed target, rpm.
    pub idle_speed_rpm: f64,
    /// Fuel cut at or above, rpm.
    pub rev_limit_rpm: f64,
    /// Fuel resumes at or below, rpm.
    pub rev_limit_resume_rpm: f64,
    /// No fuel below, rpm.
    pub fuel_on_min_speed_rpm: f64,
    /// Idle speed PI (E13).
    pub idle_pi: IdlePiParams,
    /// Deceleration fuel cut.
    pub dfco: DfcoParams,
    /// Reference idle-test bounds (information for tests).
    #[serde(default)]
    pub idle_pi_check: Option<IdlePiCheck>,
    /// Human text (not used).
    #[serde(default)]
    pub description: Option<String>,
}

/// ECM extensions (`ext`, neutral by default).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EcmExt {
    /// Added to the idle speed target, rpm (default 0).
    #[serde(default)]
    pub idle_speed_offset_rpm: f64,
    /// Multiplies kp and ki, - (default 1).
    #[serde(default = "one")]
    pub idle_gain_scale: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for EcmExt {
    fn default() -> Self {
        EcmExt {
            idle_speed_offset_rpm: 0.0,
            idle_gain_scale: 1.0,
        }
    }
}

/// What the ECM reads: the engine file as controller knowledge (unknown fields of the file are
/// ignored) plus its own `use_pedal` and `ext`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EcmParams {
    /// The `ecm` block of the engine file (E12, E13).
    pub ecm: EcmBlock,
    /// Open-loop throttle for a torque request (N rpm, T Nm), %.
    pub throttle_for_torque: Table2D,
    /// WOT torque over N rpm, Nm (pedal demand with `use_pedal`).
    pub wot_torque: Table1D,
    /// Heywood friction (E8).
    pub friction: FrictionParams,
    /// Displacement, m3 (E8).
    pub displacement_m3: f64,
    /// Use `pedal_to_throttle(N, accel_pedal)` instead of `throttle_for_torque(N, T_req)`.
    #[serde(default)]
    pub use_pedal: bool,
    /// Model extensions (`ext`), neutral by default.
    #[serde(default)]
    pub ext: EcmExt,
}

impl EcmParams {
    /// Range checks, errors naming the JSON path.
    pub fn validate(&self) -> Result<(), ParamError> {
        let e = &self.ecm;
        check_positive("ecm.idle_speed_rpm", e.idle_speed_rpm)?;
        check_positive("ecm.rev_limit_rpm", e.rev_limit_rpm)?;
        check_positive("ecm.rev_limit_resume_rpm", e.rev_limit_resume_rpm)?;
        if e.rev_limit_resume_rpm > e.rev_limit_rpm {
            return Err(ParamError::new(
                "ecm.rev_limit_resume_rpm",
                format!(
                    "must not exceed rev_limit_rpm ({}), found {}",
                    e.rev_limit_rpm, e.rev_limit_resume_rpm
                ),
            ));
        }
        check_non_negative("ecm.fuel_on_min_speed_rpm", e.fuel_on_min_speed_rpm)?;
        check_non_negative("ecm.idle_pi.kp_pct_per_rpm", e.idle_pi.kp_pct_per_rpm)?;
        check_non_negative("ecm.idle_pi.ki_pct_per_rpm_s", e.idle_pi.ki_pct_per_rpm_s)?;
        check_finite(
            "ecm.idle_pi.active_accel_pedal_max_pct",
            e.idle_pi.active_accel_pedal_max_pct,
        )?;
        check_finite("ecm.idle_pi.output_min_pct", e.idle_pi.output_min_pct)?;
        check_finite("ecm.idle_pi.output_max_pct", e.idle_pi.output_max_pct)?;
        if e.idle_pi.output_max_pct < e.idle_pi.output_min_pct {
            return Err(ParamError::new(
                "ecm.idle_pi.output_max_pct",
                "must not be below output_min_pct",
            ));
        }
        check_finite(
            "ecm.dfco.torque_request_max_Nm",
            e.dfco.torque_request_max_Nm,
        )?;
        check_finite(
            "ecm.dfco.min_speed_above_idle_rpm",
            e.dfco.min_speed_above_idle_rpm,
        )?;
        check_finite(
            "ecm.dfco.resume_speed_above_idle_rpm",
            e.dfco.resume_speed_above_idle_rpm,
        )?;
        check_positive("displacement_m3", self.displacement_m3)?;
        plant_engine::friction::validate(&self.friction)?;
        check_finite("ext.idle_speed_offset_rpm", self.ext.idle_speed_offset_rpm)?;
        check_non_negative("ext.idle_gain_scale", self.ext.idle_gain_scale)?;
        Ok(())
    }
}

/// The ECM's decision for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcmDecision {
    /// Throttle command, % (0..100).
    pub throttle_pct: f64,
    /// Fuelled this step.
    pub fuel_on: bool,
    /// Rev-limiter latch after this step's decision.
    pub rev_cut: bool,
    /// DFCO latch after this step's decision.
    pub dfco_cut: bool,
    /// Idle PI output, % (0 when inactive).
    pub throttle_idle_pct: f64,
    /// Idle PI active this step.
    pub pi_active: bool,
    /// Idle speed error e = idle - N, rpm.
    pub error_rpm: f64,
    /// PI output before clamping, %.
    pub u_pct: f64,
}

/// The ECM inputs of one step (bus units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcmInputs {
    /// HSC engine command.
    pub engine_on: bool,
    /// Engine torque request, Nm.
    pub torque_request_nm: f64,
    /// Accelerator pedal, %.
    pub accel_pedal_pct: f64,
    /// Engine speed, rad/s.
    pub engine_speed_rad_s: f64,
    /// Crank phase in progress (H10).
    pub crank_active: bool,
}

/// The engine control module as a plain Rust type.
#[derive(Debug, Clone)]
pub struct Ecm {
    p: EcmParams,
    idle_rpm: f64,
    kp: f64,
    ki: f64,
    friction: Friction,
    // state
    rev_cut: bool,
    dfco_cut: bool,
    integrator: f64,
}

impl Ecm {
    /// Builds and validates the controller.
    pub fn new(p: EcmParams) -> Result<Self, ParamError> {
        p.validate()?;
        let s = p.ext.idle_gain_scale;
        Ok(Ecm {
            idle_rpm: p.ecm.idle_speed_rpm + p.ext.idle_speed_offset_rpm,
            kp: p.ecm.idle_pi.kp_pct_per_rpm * s,
            ki: p.ecm.idle_pi.ki_pct_per_rpm_s * s,
            friction: Friction::new(&p.friction, p.displacement_m3),
            p,
            rev_cut: false,
            dfco_cut: false,
            integrator: 0.0,
        })
    }

    /// Builds from JSON (the engine file + `use_pedal` + `ext`).
    pub fn from_json(v: &serde_json::Value) -> Result<Self, ParamError> {
        Ecm::new(plant_core::params::from_value(v)?)
    }

    /// The parameters.
    pub fn params(&self) -> &EcmParams {
        &self.p
    }
    /// Idle speed target (with the offset), rpm.
    pub fn idle_speed_rpm(&self) -> f64 {
        self.idle_rpm
    }
    /// Idle PI integrator, %.
    pub fn integrator(&self) -> f64 {
        self.integrator
    }
    /// Sets the idle PI integrator, %.
    pub fn set_integrator(&mut self, i_pct: f64) {
        self.integrator = i_pct;
    }
    /// Rev-limiter latch.
    pub fn rev_cut(&self) -> bool {
        self.rev_cut
    }
    /// DFCO latch.
    pub fn dfco_cut(&self) -> bool {
        self.dfco_cut
    }

    /// Friction torque T_f(N) >= 0 of the Heywood formula (E8, the engine's
    /// [`plant_engine::friction`]), Nm, N in rpm.
    pub fn friction_torque(&self, n_rpm: f64) -> f64 {
        self.friction.torque(n_rpm)
    }

    /// This step's decision from the state and `u` (pure).
    pub fn decide(&self, u: &EcmInputs) -> EcmDecision {
        let e = &self.p.ecm;
        let n = u.engine_speed_rad_s * RPM_PER_RAD_S;
        // rev limiter latch
        let rev_cut = if self.rev_cut {
            n > e.rev_limit_resume_rpm
        } else {
            n >= e.rev_limit_rpm
        };
        // torque request for DFCO
        let t_req = if self.p.use_pedal {
            let tf = self.friction_torque(n);
            -tf + u.accel_pedal_pct / 100.0 * (self.p.wot_torque.eval(n) + tf)
        } else {
            u.torque_request_nm
        };
        let d = &e.dfco;
        let dfco_cut = if self.dfco_cut {
            !(t_req > d.torque_request_max_Nm || n < self.idle_rpm + d.resume_speed_above_idle_rpm)
        } else {
            t_req <= d.torque_request_max_Nm && n > self.idle_rpm + d.min_speed_above_idle_rpm
        };
        let fuel_on =
            u.engine_on && !u.crank_active && n >= e.fuel_on_min_speed_rpm && !rev_cut && !dfco_cut;
        let pi = &e.idle_pi;
        let pi_active = fuel_on && u.accel_pedal_pct < pi.active_accel_pedal_max_pct;
        let error_rpm = self.idle_rpm - n;
        let (u_pct, throttle_idle_pct) = if pi_active {
            let u_pct = self.kp * error_rpm + self.integrator;
            (u_pct, u_pct.clamp(pi.output_min_pct, pi.output_max_pct))
        } else {
            (0.0, 0.0)
        };
        let throttle_pct = if !u.engine_on {
            0.0
        } else {
            let base = if self.p.use_pedal {
                e.pedal_to_throttle.eval(n, u.accel_pedal_pct)
            } else {
                self.p.throttle_for_torque.eval(n, u.torque_request_nm)
            };
            base.max(throttle_idle_pct)
        };
        EcmDecision {
            throttle_pct,
            fuel_on,
            rev_cut,
            dfco_cut,
            throttle_idle_pct,
            pi_active,
            error_rpm,
            u_pct,
        }
    }

    /// Stores the latches of this step's decision and integrates the idle PI over `dt` s.
    pub fn update(&mut self, dt: f64, u: &EcmInputs) {
        let d = self.decide(u);
        self.rev_cut = d.rev_cut;
        self.dfco_cut = d.dfco_cut;
        let pi = &self.p.ecm.idle_pi;
        if d.pi_active {
            let saturated = (d.u_pct >= pi.output_max_pct && d.error_rpm > 0.0)
                || (d.u_pct <= pi.output_min_pct && d.error_rpm < 0.0);
            if !saturated {
                self.integrator = (self.integrator + self.ki * d.error_rpm * dt)
                    .clamp(pi.output_min_pct, pi.output_max_pct);
            }
        } else {
            self.integrator = 0.0;
        }
    }

    /// One step: the decision (returned), then the update.
    pub fn step(&mut self, dt: f64, u: &EcmInputs) -> EcmDecision {
        let d = self.decide(u);
        self.update(dt, u);
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LEA: &str = include_str!("../../data/reference/wsu_p2/engine_lea.json");
    const STOCK: &str = include_str!("../../data/reference/wsu_p2/engine_stock.json");

    fn ecm(s: &str) -> Ecm {
        Ecm::from_json(&serde_json::from_str(s).expect("json")).expect("ecm loads")
    }

    fn rad(rpm: f64) -> f64 {
        rpm / RPM_PER_RAD_S
    }

    fn inp(rpm: f64, t_req: f64) -> EcmInputs {
        EcmInputs {
            engine_on: true,
            torque_request_nm: t_req,
            accel_pedal_pct: 0.0,
            engine_speed_rad_s: rad(rpm),
            crank_active: false,
        }
    }

    #[test]
    fn loads_both_engine_files_and_registers() {
        let _ = ecm(LEA);
        let s = ecm(STOCK);
        assert_eq!(s.idle_speed_rpm(), 700.0);
        assert!(plant_core::find_kind(EcmComponent::KIND).is_some());
    }

    #[test]
    fn fuel_cut_on_closed_throttle_above_idle_plus_250() {
        let mut e = ecm(LEA);
        // idle + 240: fuelled with a zero request
        assert!(e.step(0.01, &inp(990.0, 0.0)).fuel_on);
        // idle + 260: cut
        let d = e.step(0.01, &inp(1010.0, 0.0));
        assert!(!d.fuel_on && d.dfco_cut);
        // stays cut down to idle + 150 (hysteresis)
        assert!(!e.step(0.01, &inp(905.0, 0.0)).fuel_on);
        // resumes below idle + 150
        assert!(e.step(0.01, &inp(895.0, 0.0)).fuel_on);
        // a positive request resumes at once
        assert!(!e.step(0.01, &inp(2000.0, 0.0)).fuel_on);
        let d = e.step(0.01, &inp(2000.0, 10.0));
        assert!(d.fuel_on && d.throttle_pct > 0.0);
    }

    #[test]
    fn rev_limiter_latches() {
        let mut e = ecm(LEA);
        assert!(e.step(0.01, &inp(6790.0, 100.0)).fuel_on);
        assert!(!e.step(0.01, &inp(6800.01, 100.0)).fuel_on);
        assert!(!e.step(0.01, &inp(6750.0, 100.0)).fuel_on);
        assert!(!e.step(0.01, &inp(6701.0, 100.0)).fuel_on);
        assert!(e.step(0.01, &inp(6699.99, 100.0)).fuel_on);
    }

    #[test]
    fn engine_off_crank_and_min_speed() {
        let e = ecm(LEA);
        let mut u = inp(800.0, 50.0);
        u.engine_on = false;
        let d = e.decide(&u);
        assert_eq!((d.throttle_pct, d.fuel_on), (0.0, false));
        let mut u = inp(300.0, 50.0);
        assert!(!e.decide(&u).fuel_on);
        u = inp(600.0, 50.0);
        u.crank_active = true;
        assert!(!e.decide(&u).fuel_on);
        u.crank_active = false;
        assert!(e.decide(&u).fuel_on);
    }

    #[test]
    fn outputs_pure_state_in_update() {
        let mut e = ecm(LEA);
        let u = inp(700.0, 0.0);
        let a = e.decide(&u);
        let b = e.decide(&u);
        assert_eq!(a, b);
        assert_eq!(e.integrator(), 0.0);
        e.update(0.01, &u);
        assert!((e.integrator() - 0.05 * 50.0 * 0.01).abs() < 1e-12);
        // idle PI: throttle = max(open loop at 0 Nm, kp e + I)
        let d = e.decide(&u);
        assert!((d.throttle_idle_pct - (0.12 * 50.0 + 0.025)).abs() < 1e-9);
        assert!(d.throttle_pct >= d.throttle_idle_pct);
        // pedal above the active limit: PI off and integrator reset
        let mut up = u;
        up.accel_pedal_pct = 5.0;
        e.update(0.01, &up);
        assert_eq!(e.integrator(), 0.0);
    }

    #[test]
    fn conditional_integration_anti_windup() {
        let mut e = ecm(LEA);
        e.set_integrator(29.0);
        // far below idle: u = kp e + I saturated high with e > 0 -> no integration
        e.update(0.01, &inp(450.0, 0.0));
        assert_eq!(e.integrator(), 29.0);
        // above idle: e < 0, u saturated high but integrating reduces it -> integrates
        e.update(0.01, &inp(760.0, 0.0));
        assert!(e.integrator() < 29.0);
        // lower clamp
        e.set_integrator(0.0);
        e.update(0.01, &inp(900.0, 0.0));
        assert_eq!(e.integrator(), 0.0);
    }

    #[test]
    fn pedal_mode_and_ext() {
        let mut v: serde_json::Value = serde_json::from_str(LEA).expect("json");
        v["use_pedal"] = serde_json::json!(true);
        v["ext"] = serde_json::json!({"idle_speed_offset_rpm": 50.0, "idle_gain_scale": 2.0});
        let e = Ecm::from_json(&v).expect("loads");
        assert_eq!(e.idle_speed_rpm(), 800.0);
        let mut u = inp(3000.0, 0.0);
        u.accel_pedal_pct = 50.0;
        let d = e.decide(&u);
        let want = e.params().ecm.pedal_to_throttle.eval(3000.0, 50.0);
        assert!(d.fuel_on, "pedal demand > 0 must not trigger DFCO");
        assert!((d.throttle_pct - want).abs() < 1e-12);
        u.accel_pedal_pct = 0.0;
        assert!(!e.decide(&u).fuel_on, "closed pedal at 3000 rpm cuts fuel");
        v["ext"] = serde_json::json!({"idle_gain": 2.0});
        let err = Ecm::from_json(&v).expect_err("unknown ext field");
        assert!(err.to_string().contains("idle_gain"), "{err}");
    }

    #[test]
    fn bad_ecm_block_names_the_field() {
        let mut v: serde_json::Value = serde_json::from_str(LEA).expect("json");
        v["ecm"]["idle_speed_rpm"] = serde_json::json!(-5.0);
        let err = Ecm::from_json(&v).expect_err("negative idle");
        assert_eq!(err.path, "ecm.idle_speed_rpm");
        let mut v: serde_json::Value = serde_json::from_str(LEA).expect("json");
        v["ecm"].as_object_mut().expect("object").remove("dfco");
        let err = Ecm::from_json(&v).expect_err("missing dfco");
        assert!(err.to_string().contains("dfco"), "{err}");
    }
}
