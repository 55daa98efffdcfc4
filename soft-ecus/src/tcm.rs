//! `soft_ecus.tcm`: shift schedule (SPEC S1-S5) and torque-converter lock-up logic (T7).
//!
//! Inputs: vehicle speed `V` (km/h at the boundary), accelerator pedal `p` and brake pedal, and
//! the turbine speed `N_t = V/3.6 / r * i_fd * i_g(g) * 60 / (2 pi)` of the engaged gear `g`.
//!
//! Each decision:
//! - (S1) a shift in progress advances its timer; when it reaches `shift_duration_s` the ratio
//!   steps to the target and the time in gear restarts at 0; no other decision that step.
//!   Otherwise the time in gear advances by `dt`, then (S2)-(S3) decide.
//! - (S2) kickdown (`p > kickdown_accel_pedal_pct`, ignoring the minimum time in gear):
//!   upshift when `N_t >= kickdown_upshift_turbine_speed_rpm[g-1]`, else downshift to the
//!   lowest `g' < g` with `N_t i_g(g') / i_g(g) <= kickdown_downshift_max_turbine_speed_rpm`.
//! - (S3) otherwise, once the time in gear is `>= min_time_in_gear_s`: upshift one gear when
//!   `V > upshift_speed(g, p)`; else when `V < downshift_speed(g, p)` downshift to the highest
//!   `g'` in `2..g-1` with `V >= downshift_speed(g', p)`, or to 1.
//! - (S5) a decision starts the shift timer; with `shift_duration_s = 0` the ratio steps at once.
//! - (T7) after the shift logic, with the engaged gear: open -> locked when
//!   `gear >= min_gear`, `V > engage_speed_kmh` and `brake < engage_brake_pedal_max_pct`;
//!   locked -> open when `V < release_speed_kmh` or `gear < min_gear` (braking does not open).
//!
//! Timers are compared with a tolerance of 1e-9 s. The TCM starts in gear 1, clutch open, no
//! shift, time in gear expired.
//!
//! Timing in the component framework (ARCHITECTURE.md): the SPEC runs the TCM after the Euler
//! update of step k with `V(t_k+1)` and the pedals of step k. Here it is evaluated in step k+1
//! from `vehicle_speed` (the chassis state at t_k+1) and the pedals connected with
//! `"delay": 1`: the outputs of [`TcmComponent`] are this step's decision ([`Tcm::decide`])
//! from the state and the inputs, and its update commits exactly the same decision. At step 0
//! the initial state is output and no decision is taken (timers do not advance).
//!
//! [`Tcm`] is the plain model ([`Tcm::step`] decides and commits); [`TcmComponent`] (module
//! [`component`]) is the registered component `soft_ecus.tcm` around it.

use plant_core::params::{check_non_negative, check_positive, check_range};
use plant_core::units::RPM_PER_RAD_S;
use plant_core::{ParamError, Table2D};
use serde::Deserialize;

pub mod component;
pub use component::ports::{self, input, output};
pub use component::TcmComponent;

/// Number of forward gears.
pub const NUM_GEARS: usize = 8;
/// Timer comparison tolerance, s.
pub const TIME_TOL_S: f64 = 1e-9;

/// `tcm.json` (SPEC 3.5), keys as in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TcmParams {
    /// Human text (not used).
    #[serde(default)]
    pub description: Option<String>,
    /// V threshold for g -> g+1, from_gear 1..7 x accel_pedal % -> km/h (S3, S4).
    pub upshift_speed: Table2D,
    /// V threshold for g -> g-1, from_gear 2..8 x accel_pedal % -> km/h (S3, S4).
    pub downshift_speed: Table2D,
    /// Per pair 1-2..7-8: upshift minus downshift line, km/h (S4).
    pub downshift_hysteresis_kmh: Vec<f64>,
    /// Minimum time in gear for (S3), s.
    pub min_time_in_gear_s: f64,
    /// Delay from decision to ratio step (S1), s.
    pub shift_duration_s: f64,
    /// Kickdown above this accelerator pedal (S2), %.
    pub kickdown_accel_pedal_pct: f64,
    /// Per from-gear 1..7: kickdown upshift turbine speed (S2), rpm.
    pub kickdown_upshift_turbine_speed_rpm: Vec<f64>,
    /// Kickdown selects the lowest gear at or below this turbine speed (S2), rpm.
    pub kickdown_downshift_max_turbine_speed_rpm: f64,
    /// Design check only (S6), rpm.
    pub check_locked_speed_min_rpm: f64,
    /// Design check only (S6), rpm.
    pub check_speed_max_rpm: f64,
}

/// The fields of `driveline.json` the TCM needs (other fields ignored).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DrivelineView {
    /// i_g for gears 1..8, -.
    pub gear_ratios: Vec<f64>,
    /// i_fd, -.
    pub final_drive_ratio: f64,
}

/// The `lockup` fields of `torque_converter.json` (T7).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct LockupView {
    /// Lowest gear in which the clutch may lock, -.
    pub min_gear: f64,
    /// Lock when V above this, km/h.
    pub engage_speed_kmh: f64,
    /// Lock only while the brake pedal is below this, %.
    pub engage_brake_pedal_max_pct: f64,
    /// Open when V below this, km/h.
    pub release_speed_kmh: f64,
}

/// The fields of `torque_converter.json` the TCM needs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct TorqueConverterView {
    /// Lock-up logic (T7).
    pub lockup: LockupView,
}

/// The fields of `chassis.json` the TCM needs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ChassisView {
    /// Rolling radius r, m.
    pub wheel_rolling_radius_m: f64,
}

/// Parameters of `soft_ecus.tcm`: one key per reference file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TcmBuildParams {
    /// `tcm.json`.
    pub tcm: TcmParams,
    /// `driveline.json`.
    pub driveline: DrivelineView,
    /// `torque_converter.json`.
    pub torque_converter: TorqueConverterView,
    /// `chassis.json`.
    pub chassis: ChassisView,
}

/// The controller state: engaged gear, shift in progress, timers, clutch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcmState {
    /// Engaged gear 1..8.
    pub gear: u8,
    /// Target gear of the shift in progress (= gear when none).
    pub target: u8,
    /// A shift is in progress (decided, ratio not yet stepped).
    pub shifting: bool,
    /// Time since the shift decision, s.
    pub shift_timer: f64,
    /// Time since the last ratio step, s.
    pub time_in_gear: f64,
    /// Lock-up clutch locked.
    pub locked: bool,
}

/// The inputs of one TCM decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcmInputs {
    /// Vehicle speed V, m/s.
    pub vehicle_speed_mps: f64,
    /// Accelerator pedal, %.
    pub accel_pedal_pct: f64,
    /// Brake pedal, %.
    pub brake_pedal_pct: f64,
}

/// The TCM: shift schedule and lock-up logic, with its state ([`TcmState`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Tcm {
    up: Table2D,
    down: Table2D,
    min_time_in_gear: f64,
    shift_duration: f64,
    kickdown_pedal: f64,
    kickdown_up_rpm: [f64; NUM_GEARS - 1],
    kickdown_down_rpm: f64,
    ratios: [f64; NUM_GEARS],
    /// rpm of the turbine per m/s of vehicle speed and unit gear ratio.
    rpm_per_mps: f64,
    lock_min_gear: u8,
    lock_engage_kmh: f64,
    lock_brake_max: f64,
    lock_release_kmh: f64,
    state: TcmState,
}

fn check_gear_axis(path: &str, axis: &[f64], first: usize) -> Result<(), ParamError> {
    let ok = axis.len() == NUM_GEARS - 1
        && axis
            .iter()
            .enumerate()
            .all(|(i, &g)| g == (first + i) as f64);
    if ok {
        Ok(())
    } else {
        Err(ParamError::new(
            path,
            format!(
                "from_gear axis must be {}..{} in steps of 1, found {axis:?}",
                first,
                first + NUM_GEARS - 2
            ),
        ))
    }
}

impl Tcm {
    /// The registered kind of [`TcmComponent`].
    pub const KIND: &'static str = "soft_ecus.tcm";

    /// A TCM from its parameters, in its initial state (gear 1, open, time in gear expired).
    pub fn new(p: &TcmBuildParams) -> Result<Self, ParamError> {
        let t = &p.tcm;
        check_gear_axis("tcm.upshift_speed.axes[0].values", t.upshift_speed.x(), 1)?;
        check_gear_axis(
            "tcm.downshift_speed.axes[0].values",
            t.downshift_speed.x(),
            2,
        )?;
        if t.downshift_hysteresis_kmh.len() != NUM_GEARS - 1 {
            return Err(ParamError::new(
                "tcm.downshift_hysteresis_kmh",
                format!(
                    "needs {} values (pairs 1-2..7-8), found {}",
                    NUM_GEARS - 1,
                    t.downshift_hysteresis_kmh.len()
                ),
            ));
        }
        for (i, &h) in t.downshift_hysteresis_kmh.iter().enumerate() {
            check_non_negative(&format!("tcm.downshift_hysteresis_kmh[{i}]"), h)?;
        }
        // (S4): downshift line = upshift line of the same pair minus the hysteresis, checked at
        // the pedal points when both tables share the pedal axis.
        if t.upshift_speed.y() == t.downshift_speed.y() {
            for pair in 0..NUM_GEARS - 1 {
                for (j, _) in t.upshift_speed.y().iter().enumerate() {
                    let want = t.upshift_speed.at(pair, j) - t.downshift_hysteresis_kmh[pair];
                    let got = t.downshift_speed.at(pair, j);
                    if (want - got).abs() > 1e-6 {
                        return Err(ParamError::new(
                            format!("tcm.downshift_speed.values[{pair}][{j}]"),
                            format!("must equal upshift_speed minus downshift_hysteresis_kmh ({want}) (S4), found {got}"),
                        ));
                    }
                }
            }
        }
        check_non_negative("tcm.min_time_in_gear_s", t.min_time_in_gear_s)?;
        check_non_negative("tcm.shift_duration_s", t.shift_duration_s)?;
        check_range(
            "tcm.kickdown_accel_pedal_pct",
            t.kickdown_accel_pedal_pct,
            0.0,
            100.0,
        )?;
        if t.kickdown_upshift_turbine_speed_rpm.len() != NUM_GEARS - 1 {
            return Err(ParamError::new(
                "tcm.kickdown_upshift_turbine_speed_rpm",
                format!(
                    "needs {} values (from gears 1..7), found {}",
                    NUM_GEARS - 1,
                    t.kickdown_upshift_turbine_speed_rpm.len()
                ),
            ));
        }
        let mut kickdown_up_rpm = [0.0; NUM_GEARS - 1];
        for (i, &n) in t.kickdown_upshift_turbine_speed_rpm.iter().enumerate() {
            kickdown_up_rpm[i] =
                check_positive(&format!("tcm.kickdown_upshift_turbine_speed_rpm[{i}]"), n)?;
        }
        check_positive(
            "tcm.kickdown_downshift_max_turbine_speed_rpm",
            t.kickdown_downshift_max_turbine_speed_rpm,
        )?;
        check_non_negative(
            "tcm.check_locked_speed_min_rpm",
            t.check_locked_speed_min_rpm,
        )?;
        check_non_negative("tcm.check_speed_max_rpm", t.check_speed_max_rpm)?;

        let d = &p.driveline;
        if d.gear_ratios.len() != NUM_GEARS {
            return Err(ParamError::new(
                "driveline.gear_ratios",
                format!(
                    "needs {NUM_GEARS} ratios (gears 1..{NUM_GEARS}), found {}",
                    d.gear_ratios.len()
                ),
            ));
        }
        let mut ratios = [0.0; NUM_GEARS];
        for (i, &r) in d.gear_ratios.iter().enumerate() {
            ratios[i] = check_positive(&format!("driveline.gear_ratios[{i}]"), r)?;
        }
        let i_fd = check_positive("driveline.final_drive_ratio", d.final_drive_ratio)?;
        let r = check_positive(
            "chassis.wheel_rolling_radius_m",
            p.chassis.wheel_rolling_radius_m,
        )?;

        let l = &p.torque_converter.lockup;
        check_range(
            "torque_converter.lockup.min_gear",
            l.min_gear,
            1.0,
            NUM_GEARS as f64,
        )?;
        if l.min_gear.fract() != 0.0 {
            return Err(ParamError::new(
                "torque_converter.lockup.min_gear",
                format!("must be a whole gear number, found {}", l.min_gear),
            ));
        }
        check_non_negative(
            "torque_converter.lockup.engage_speed_kmh",
            l.engage_speed_kmh,
        )?;
        check_range(
            "torque_converter.lockup.engage_brake_pedal_max_pct",
            l.engage_brake_pedal_max_pct,
            0.0,
            100.0,
        )?;
        check_non_negative(
            "torque_converter.lockup.release_speed_kmh",
            l.release_speed_kmh,
        )?;

        Ok(Tcm {
            up: t.upshift_speed.clone(),
            down: t.downshift_speed.clone(),
            min_time_in_gear: t.min_time_in_gear_s,
            shift_duration: t.shift_duration_s,
            kickdown_pedal: t.kickdown_accel_pedal_pct,
            kickdown_up_rpm,
            kickdown_down_rpm: t.kickdown_downshift_max_turbine_speed_rpm,
            ratios,
            rpm_per_mps: i_fd / r * RPM_PER_RAD_S,
            lock_min_gear: l.min_gear as u8,
            lock_engage_kmh: l.engage_speed_kmh,
            lock_brake_max: l.engage_brake_pedal_max_pct,
            lock_release_kmh: l.release_speed_kmh,
            state: Self::initial_state(t.min_time_in_gear_s),
        })
    }

    /// Builds from `{"tcm", "driveline", "torque_converter", "chassis"}`; errors name the path.
    pub fn from_json(v: &serde_json::Value) -> Result<Self, ParamError> {
        Self::new(&plant_core::params::from_value(v)?)
    }

    /// The initial state: gear 1, no shift, clutch open, time in gear expired.
    pub fn initial_state(min_time_in_gear: f64) -> TcmState {
        TcmState {
            gear: 1,
            target: 1,
            shifting: false,
            shift_timer: 0.0,
            time_in_gear: min_time_in_gear,
            locked: false,
        }
    }

    /// The present state.
    pub fn state(&self) -> TcmState {
        self.state
    }

    /// Replaces the state (benches).
    pub fn set_state(&mut self, s: TcmState) {
        self.state = s;
    }

    /// i_g of gear 1..8, -.
    #[inline]
    pub fn ratio(&self, gear: u8) -> f64 {
        self.ratios[(gear.clamp(1, NUM_GEARS as u8) - 1) as usize]
    }

    /// Turbine speed in gear `gear` at vehicle speed `v_mps` m/s, rpm.
    #[inline]
    pub fn turbine_speed_rpm(&self, v_mps: f64, gear: u8) -> f64 {
        v_mps * self.rpm_per_mps * self.ratio(gear)
    }

    /// Upshift line g -> g+1 at pedal `p` % (g in 1..7), km/h.
    #[inline]
    pub fn upshift_speed(&self, gear: u8, pedal: f64) -> f64 {
        self.up.eval(gear as f64, pedal)
    }

    /// Downshift line g -> g-1 at pedal `p` % (g in 2..8), km/h.
    #[inline]
    pub fn downshift_speed(&self, gear: u8, pedal: f64) -> f64 {
        self.down.eval(gear as f64, pedal)
    }

    /// Target gear of (S2)-(S3) from gear `g` (not shifting), or `None`.
    #[inline]
    pub fn select(&self, g: u8, time_in_gear: f64, v_mps: f64, pedal: f64) -> Option<u8> {
        let top = NUM_GEARS as u8;
        if pedal > self.kickdown_pedal {
            // (S2)
            let n_t = self.turbine_speed_rpm(v_mps, g);
            if g < top && n_t >= self.kickdown_up_rpm[(g - 1) as usize] {
                return Some(g + 1);
            }
            let i_g = self.ratio(g);
            return (1..g).find(|&gp| n_t * self.ratio(gp) / i_g <= self.kickdown_down_rpm);
        }
        // (S3)
        if time_in_gear < self.min_time_in_gear - TIME_TOL_S {
            return None;
        }
        let v_kmh = v_mps * 3.6;
        // One located point for both lines of gear g (they share the axes).
        let at = self.up.cell(g as f64, pedal);
        if g < top && v_kmh > at.eval(&self.up) {
            return Some(g + 1);
        }
        if g > 1 && v_kmh < at.eval(&self.down) {
            let target = (2..g)
                .rev()
                .find(|&gp| v_kmh >= self.downshift_speed(gp, pedal))
                .unwrap_or(1);
            return Some(target);
        }
        None
    }

    /// One decision (S1-S5, then T7) from state `s` with the inputs `u` over a step of `dt` s:
    /// the new state. Pure.
    pub fn decide(&self, s: &TcmState, u: &TcmInputs, dt: f64) -> TcmState {
        let TcmInputs {
            vehicle_speed_mps: v_mps,
            accel_pedal_pct: accel_pedal,
            brake_pedal_pct: brake_pedal,
        } = *u;
        let mut n = *s;
        n.gear = n.gear.clamp(1, NUM_GEARS as u8);
        n.target = n.target.clamp(1, NUM_GEARS as u8);
        let v_mps = if v_mps.is_finite() {
            v_mps.max(0.0)
        } else {
            0.0
        };
        let pedal = if accel_pedal.is_nan() {
            0.0
        } else {
            accel_pedal
        };
        if n.shifting {
            // (S1)
            n.shift_timer += dt;
            if n.shift_timer >= self.shift_duration - TIME_TOL_S {
                n.gear = n.target;
                n.shifting = false;
                n.shift_timer = 0.0;
                n.time_in_gear = 0.0;
            }
        } else {
            n.time_in_gear += dt;
            if let Some(target) = self.select(n.gear, n.time_in_gear, v_mps, pedal) {
                // (S5)
                n.target = target;
                n.shift_timer = 0.0;
                if self.shift_duration <= TIME_TOL_S {
                    n.gear = target;
                    n.time_in_gear = 0.0;
                } else {
                    n.shifting = true;
                }
            }
        }
        // (T7) with the engaged gear.
        let v_kmh = v_mps * 3.6;
        if n.locked {
            if v_kmh < self.lock_release_kmh || n.gear < self.lock_min_gear {
                n.locked = false;
            }
        } else if n.gear >= self.lock_min_gear
            && v_kmh > self.lock_engage_kmh
            && brake_pedal < self.lock_brake_max
        {
            n.locked = true;
        }
        n
    }

    /// Takes one decision over a step of `dt` s and commits it; returns the new state.
    pub fn step(&mut self, u: &TcmInputs, dt: f64) -> TcmState {
        self.state = self.decide(&self.state, u, dt);
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use serde_json::Value;

    const DT: f64 = 0.01;

    pub(crate) fn params() -> Value {
        let f = |s: &str| -> Value { serde_json::from_str(s).expect("json") };
        serde_json::json!({
            "tcm": f(include_str!("../../data/reference/wsu_p2/tcm.json")),
            "driveline": f(include_str!("../../data/reference/wsu_p2/driveline.json")),
            "torque_converter": f(include_str!("../../data/reference/wsu_p2/torque_converter.json")),
            "chassis": f(include_str!("../../data/reference/wsu_p2/chassis.json")),
        })
    }

    fn tcm() -> Tcm {
        Tcm::from_json(&params()).expect("tcm")
    }

    fn kmh(v: f64) -> f64 {
        v / 3.6
    }

    fn inp(v_mps: f64, accel_pct: f64, brake_pct: f64) -> TcmInputs {
        TcmInputs {
            vehicle_speed_mps: v_mps,
            accel_pedal_pct: accel_pct,
            brake_pedal_pct: brake_pct,
        }
    }

    /// In gear `g`, no shift, time in gear expired, clutch as given.
    fn in_gear(t: &mut Tcm, g: u8, locked: bool) {
        t.set_state(TcmState {
            gear: g,
            target: g,
            shifting: false,
            shift_timer: 0.0,
            time_in_gear: 1.0,
            locked,
        });
    }

    #[test]
    fn upshift_sequence_on_a_slow_ramp_hits_the_table_speeds() {
        let mut t = tcm();
        // Upshift lines at 20 % pedal: 2/3 of the way from the 10 % to the 25 % column.
        let up10 = [12.0, 22.0, 34.0, 47.0, 58.0, 66.0, 80.0];
        let up25 = [15.0, 27.0, 41.0, 54.0, 66.0, 78.0, 92.0];
        let ramp = 0.5 / 100.0; // km/h per step (0.5 km/h/s)
        let mut v = 0.0;
        let mut decisions = Vec::new();
        let mut ratio_steps = Vec::new();
        let mut prev = t.state();
        for k in 0..40_000u32 {
            v += ramp;
            let s = t.step(&inp(kmh(v), 20.0, 0.0), DT);
            if s.shifting && !prev.shifting {
                decisions.push((k, prev.gear, s.target, v));
            }
            if s.gear != prev.gear {
                ratio_steps.push((k, s.gear));
            }
            prev = s;
            if s.gear == 8 {
                break;
            }
        }
        assert_eq!(decisions.len(), 7, "{decisions:?}");
        for (i, &(k, from, to, v)) in decisions.iter().enumerate() {
            let line = up10[i] + (up25[i] - up10[i]) * (20.0 - 10.0) / 15.0;
            assert_eq!((from, to), (i as u8 + 1, i as u8 + 2));
            assert!(
                v > line && v <= line + ramp + 1e-9,
                "{from}->{to} at {v} km/h, line {line}"
            );
            // The ratio steps 40 steps (0.4 s) after the decision.
            assert_eq!(ratio_steps[i], (k + 40, to));
        }
        assert!(
            (decisions[0].3 - 14.0).abs() < 0.01,
            "1->2 at 20 % pedal is 14 km/h"
        );
    }

    #[test]
    fn downshift_hysteresis_and_skipping() {
        let mut t = tcm();
        in_gear(&mut t, 3, false);
        // Falling slowly from 38 km/h (below the 3->4 line, 38.67) at 20 % pedal: no downshift
        // at the 2->3 upshift line (25.33 km/h) but at the downshift line 15 + 2/3 * 5 = 18.33.
        let mut v = 38.0;
        let decision = loop {
            v -= 0.005;
            let s = t.step(&inp(kmh(v), 20.0, 0.0), DT);
            if s.shifting {
                break (v, s.target);
            }
            assert!(v > 18.0, "no downshift");
        };
        let line = 15.0 + 5.0 * 10.0 / 15.0;
        assert_eq!(decision.1, 2);
        assert!(
            decision.0 < line && decision.0 >= line - 0.005 - 1e-9,
            "{decision:?}"
        );
        // A sudden drop in 6th at 0 % pedal: 20 km/h < 44, highest g' in 2..5 with
        // V >= downshift(g') is 3 (13 <= 20 < 24).
        let mut t = tcm();
        in_gear(&mut t, 6, false);
        let s = t.step(&inp(kmh(20.0), 0.0, 0.0), DT);
        assert_eq!((s.shifting, s.target), (true, 3));
        // Below every line: gear 1.
        let mut t = tcm();
        in_gear(&mut t, 5, false);
        assert_eq!(t.step(&inp(kmh(2.0), 0.0, 0.0), DT).target, 1);
    }

    #[test]
    fn min_time_in_gear_and_shift_duration() {
        let mut t = tcm();
        // Far above every upshift line at 20 % pedal: shifts as fast as S1/S3 allow.
        let mut events = Vec::new();
        let mut prev = t.state();
        for k in 0..1000u32 {
            let s = t.step(&inp(kmh(150.0), 20.0, 0.0), DT);
            if s.shifting && !prev.shifting {
                events.push(("decision", k));
            }
            if s.gear != prev.gear {
                events.push(("ratio", k));
            }
            prev = s;
        }
        // Counter starts expired: the first decision in the first step.
        assert_eq!(events[0], ("decision", 0));
        for w in events.windows(2) {
            match (w[0].0, w[1].0) {
                ("decision", "ratio") => assert_eq!(w[1].1 - w[0].1, 40, "shift duration 0.4 s"),
                ("ratio", "decision") => assert_eq!(w[1].1 - w[0].1, 100, "min time in gear 1 s"),
                other => panic!("unexpected order {other:?}"),
            }
        }
        assert_eq!(t.state().gear, 8);
        // Zero shift duration: the ratio steps in the decision step.
        let mut p = params();
        p["tcm"]["shift_duration_s"] = serde_json::json!(0.0);
        let mut t = Tcm::from_json(&p).expect("tcm");
        let s = t.step(&inp(kmh(150.0), 20.0, 0.0), DT);
        assert_eq!((s.gear, s.shifting, s.time_in_gear), (2, false, 0.0));
    }

    #[test]
    fn kickdown_selects_the_lowest_gear_under_3800_rpm() {
        let t0 = tcm();
        let n_t = |v_kmh: f64, i_g: f64| v_kmh / 3.6 / 0.34 * 3.27 * i_g * RPM_PER_RAD_S;
        let ratios = [4.62, 3.04, 2.07, 1.66, 1.26, 1.0, 0.85, 0.66];
        for v in [30.0, 45.0, 60.0, 80.0, 100.0, 120.0] {
            let mut t = t0.clone();
            in_gear(&mut t, 8, true);
            t.set_state(TcmState {
                time_in_gear: 0.0,
                ..t.state()
            }); // kickdown ignores it
            let expected = (1..8u8).find(|&g| n_t(v, ratios[g as usize - 1]) <= 3800.0);
            let s = t.step(&inp(kmh(v), 95.0, 0.0), DT);
            match expected {
                Some(g) => assert_eq!((s.shifting, s.target), (true, g), "{v} km/h"),
                None => assert!(!s.shifting, "{v} km/h"),
            }
            assert!((t.turbine_speed_rpm(kmh(v), 8) - n_t(v, 0.66)).abs() < 1e-9);
        }
        // 60 km/h: 7071 / 4653 / 3168 rpm in 1st / 2nd / 3rd -> 3rd.
        let mut t = t0.clone();
        in_gear(&mut t, 8, false);
        assert_eq!(t.step(&inp(kmh(60.0), 95.0, 0.0), DT).target, 3);
        // Kickdown upshift from 2nd at N_t >= 4800 rpm, with the time in gear not expired.
        let v_up = 4800.0 / n_t(1.0, 3.04);
        let mut t = t0.clone();
        t.set_state(TcmState {
            time_in_gear: 0.0,
            ..Tcm::initial_state(1.0)
        });
        t.set_state(TcmState {
            gear: 2,
            target: 2,
            ..t.state()
        });
        assert!(!t.step(&inp(kmh(v_up - 0.01), 95.0, 0.0), DT).shifting);
        let s = t.step(&inp(kmh(v_up + 0.01), 95.0, 0.0), DT);
        assert_eq!((s.shifting, s.target), (true, 3));
        // Above the kickdown pedal (S3) is skipped even when (S2) finds no shift: in 2nd at
        // 50 km/h the 95 % upshift line (46.6 km/h) is passed, but N_t = 3877 rpm < 4800 and
        // 1st would turn 5892 rpm > 3800.
        let mut t = t0.clone();
        in_gear(&mut t, 2, false);
        assert!(!t.step(&inp(kmh(50.0), 95.0, 0.0), DT).shifting);
        assert!(t.step(&inp(kmh(50.0), 85.0, 0.0), DT).shifting);
    }

    #[test]
    fn lockup_logic() {
        let t0 = tcm();
        let lock = |g: u8, locked: bool, v: f64, brake: f64| {
            let mut t = t0.clone();
            in_gear(&mut t, g, locked);
            t.set_state(TcmState {
                time_in_gear: 0.0,
                ..t.state()
            }); // no shift decisions
            t.step(&inp(kmh(v), 20.0, brake), DT).locked
        };
        assert!(lock(3, false, 30.5, 0.0));
        assert!(!lock(3, false, 29.99, 0.0), "only above 30 km/h");
        assert!(!lock(2, false, 50.0, 0.0), "not below min_gear");
        assert!(!lock(3, false, 35.0, 5.0), "brake >= 5 %");
        assert!(lock(3, false, 35.0, 4.9));
        assert!(
            lock(4, true, 35.0, 80.0),
            "braking does not open a locked clutch"
        );
        assert!(
            lock(4, true, 25.0, 0.0),
            "hysteresis: still locked at 25 km/h"
        );
        assert!(!lock(4, true, 24.9, 0.0), "release below 25 km/h");
        assert!(!lock(2, true, 60.0, 0.0), "gear below min_gear opens");
        // A ratio step to 2nd opens the clutch in the same decision.
        let mut t = t0.clone();
        t.set_state(TcmState {
            gear: 3,
            target: 2,
            shifting: true,
            shift_timer: 0.39,
            time_in_gear: 0.0,
            locked: true,
        });
        let s = t.step(&inp(kmh(40.0), 20.0, 0.0), DT);
        assert_eq!((s.gear, s.locked), (2, false));
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let err = |p: &Value| Tcm::from_json(p).expect_err("rejected");
        let mut p = params();
        p["tcm"]["downshift_hysteresis_kmh"] = serde_json::json!([6.0, 7.0]);
        assert_eq!(err(&p).path, "tcm.downshift_hysteresis_kmh");
        let mut p = params();
        p["tcm"]["upshift_speed"]["axes"][1]["values"][2] = serde_json::json!(5.0);
        let e = err(&p);
        assert!(
            e.path.starts_with("tcm.upshift_speed") && e.message.contains("strictly increasing"),
            "{e}"
        );
        let mut p = params();
        p["tcm"]["downshift_speed"]["values"][1][1] = serde_json::json!(16.0);
        assert_eq!(err(&p).path, "tcm.downshift_speed.values[1][1]");
        let mut p = params();
        p["driveline"]["gear_ratios"] = serde_json::json!([4.62, 3.04, 2.07]);
        assert_eq!(err(&p).path, "driveline.gear_ratios");
        let mut p = params();
        p["chassis"]["wheel_rolling_radius_m"] = serde_json::json!(-0.3);
        assert_eq!(err(&p).path, "chassis.wheel_rolling_radius_m");
        let mut p = params();
        p["tcm"]["shift_mode"] = serde_json::json!("sport");
        assert!(err(&p).message.contains("shift_mode"));
        let mut p = params();
        p["tcm"]["upshift_speed"]["axes"][0]["values"] =
            serde_json::json!([0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        assert_eq!(err(&p).path, "tcm.upshift_speed.axes[0].values");
    }

    proptest! {
        #[test]
        fn decisions_never_leave_gears_1_to_8(
            steps in proptest::collection::vec((0.0f64..260.0, 0.0f64..100.0, 0.0f64..100.0, 1u32..200), 1..40),
        ) {
            let mut t = tcm();
            for (v, p, b, n) in steps {
                for _ in 0..n {
                    let s = t.step(&inp(kmh(v), p, b), DT);
                    prop_assert!((1..=8).contains(&s.gear));
                    prop_assert!((1..=8).contains(&s.target));
                    prop_assert!(!s.locked || s.gear >= 3);
                }
            }
        }
    }
}
