//! `soft_ecus.hsc`: the reference rule-based supervisory controller (SPEC 3.13, H1-H10).
//!
//! Each step, from its state (mode, SOC-floor latch, engine on/off, crank phase) and the inputs
//! of the step (pedals of step k, states at t_k, bus voltage of step k-1):
//!
//! 1. (H1) `hv_ok` = BMS `CLOSED` (state 2) and no MCU fault. Mode `off` (id 0) until the first
//!    step with `hv_ok`, where the initial (`cd`; `cs` if SOC <= the CS target) or forced mode
//!    takes effect; if `hv_ok` is lost afterwards: engine-only safe mode (id 3) for the rest of
//!    the run.
//! 2. (H2) Motor limits: `T_max`, `T_min` from the M1 curves at the shaft speed stretched by
//!    `max(1, V_ref / V_dc)` with `V_dc = bus_voltage_prev`, derated with the winding
//!    temperature; `T_mot_max` = `T_max` if its DC power (M2-M4, U1) fits
//!    `max(I_dis - I_acc, 0) V_bus`, else the bisection (30 halvings) on `[0, T_max]`;
//!    `T_gen_min = max(T_min, -(I_chg + I_acc) V_bus / max(w, w_min))`. `T_mot_max = 0` while
//!    the SOC-floor latch holds (set at `SOC <= soc_floor_pct`, released at
//!    `SOC >= soc_floor_release_pct`); both 0 without `hv_ok`, and both 0 in forced
//!    `engine_only` (no assist, no regeneration, no charging).
//! 3. (H3) `T_dem = T_ct + accel/100 (T_sys - T_ct)`, `T_ct = -T_f(N)` (E8 from the engine
//!    file's FMEP coefficients and displacement), `T_sys = wot_torque(N) + T_mot_max`;
//!    `P_dem = max(T_dem, 0) w`.
//! 4. (H4) Modes `cd` -> `cs` at `SOC <= cd.switch_to_cs_soc_pct` (no return); forced modes;
//!    a forced `ev` falls back to `cs` when the SOC-floor latch sets. Logged id 3 while the
//!    latch holds, in safe mode and in forced `engine_only`.
//! 5. (H5) Engine on/off with hysteresis (CD: power, speed and "short" terms; CS: power, SOC
//!    band and "short"; on at the SOC floor, in safe mode and forced `engine_only`; off in
//!    `ev` and `off`). "short" = `T_dem + T_f(N) > T_mot_max`.
//! 6. (H6) Engine torque request: CD `min(T_dem, wot)`; CS and SOC floor
//!    `clamp(T_dem + P_chg / max(w, w_min), T_ct, wot)`; safe mode and `engine_only` `T_dem`;
//!    0 with the engine off.
//! 7. (H8) Regeneration with `b > 0`, `hv_ok`, the clutch locked (if
//!    `regen.requires_tcc_locked`) and a gear engaged:
//!    `T_rg = max(-T_bd / (i_g i_fd), T_gen_min - T_mot_pre)`, `T_bd = b/100 brake_torque_max`.
//! 8. (H7) `T_mot_cmd = clamp(T_dem - T_eng,rep + T_rg, T_gen_min, T_mot_max)`.
//! 9. (H9) Friction brake `max(T_bd + T_rg i_g i_fd, 0)` (wheel total, Nm).
//! 10. (H10) Crank phase: begins in the step where the engine command goes from off to on with
//!     `N < crank.fuel_on_speed_rpm`, ends when `N >= crank.fuel_on_speed_rpm` or the engine is
//!     commanded off; a running engine is not cranked again. While cranking the motor command is
//!     `crank.torque_Nm` (it overrides the H7 clamp, so an engine can be started at the SOC
//!     floor) and the regeneration of H8 is 0 (friction brakes take the brake demand).
//!
//! **Safe mode and cranking (design choice).** In the SPEC the crank torque stands for the
//! 12 V starter when HV is lost. The plant has no starter, and the motor cannot deliver torque
//! without HV, so the HSC does not crank without `hv_ok`: `crank_active` stays 0, the motor
//! command stays 0 and the engine start is instantaneous in the sense of E12 (the ECM fuels as
//! soon as the engine is commanded on and `N >= ecm.fuel_on_min_speed_rpm`). Safe mode normally
//! starts while driving with the shaft turning; an engine at rest in safe mode stays at rest.
//!
//! Gear index 0 (neutral) or outside `1..=gear_ratios.len()` has no ratio: no regeneration.
//!
//! [`Hsc::decide`] is pure: it computes the decisions of this step and the state they lead to
//! from the state and the inputs; [`Hsc::update`] commits the state of the same decision (same
//! function, same converged inputs), [`Hsc::step`] does both. Nothing allocates after
//! [`Hsc::new`]. [`HscComponent`] (module [`component`]) is the registered component
//! `soft_ecus.hsc` around the model.

// Parameter keys keep the unit suffixes of the reference files (`engine_on_power_kW`).
#![allow(non_snake_case)]

use plant_core::codes::{BmsState, HscMode};
use plant_core::params::{check_finite, check_non_negative, check_positive};
use plant_core::units::RPM_PER_RAD_S;
use plant_core::{ParamError, Table1D, Table2D};
use plant_emachine::curves::{CurveParams, TorqueCurves, TorqueLimits};
use plant_emachine::power::{dc_power_from_elec, map_electrical_power};
use plant_engine::friction::{Friction, FrictionParams};
use serde::Deserialize;

pub mod component;
pub use component::ports::{self, input, output};
pub use component::HscComponent;

/// Halvings of the H2 bisection.
const BISECTION_STEPS: usize = 30;

/// `x` limited to `[lo, hi]` without panicking (`hi` wins if `lo > hi`).
#[inline(always)]
fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

/// `hsc.json` (SPEC 3.13), typed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HscFile {
    /// Human text (not used).
    #[serde(default)]
    pub description: Option<String>,
    /// Mode at the first step with HV unless a run forces one: `"cd"` or `"cs"` (H4).
    pub initial_mode: HscMode,
    /// Logged `hsc_mode` ids (H4); optional, and when given they must be the codes of
    /// [`HscMode`] (the one encoding of the bus).
    #[serde(default)]
    pub mode_ids: Option<ModeIds>,
    /// Charge-depleting rules (H4, H5).
    pub cd: CdParams,
    /// Charge-sustaining rules (H5, H6).
    pub cs: CsParams,
    /// At or below this SOC, %: no electric propulsion (H2 latch).
    pub soc_floor_pct: f64,
    /// At or above this SOC, %: the floor latch releases (H2).
    pub soc_floor_release_pct: f64,
    /// Regenerative braking options (H8, H9).
    pub regen: RegenParams,
    /// Speed floor of the generating limit and of `P_chg / w`, rad/s (H2, H6).
    pub bms_torque_limit_min_speed_rad_per_s: f64,
    /// Engine cranking (H10).
    pub crank: CrankParams,
    /// Behaviour when HV is lost; must be `"engine_only"` (H1).
    pub safe_mode_on_hv_fault: String,
}

/// `hsc.mode_ids`: logged ids of the modes (H4).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeIds {
    /// Before HV is first closed.
    pub off: f64,
    /// Charge depleting.
    pub cd: f64,
    /// Charge sustaining.
    pub cs: f64,
    /// Engine only (forced, safe mode or SOC floor).
    pub engine_only: f64,
    /// Electric only (forced).
    pub ev: f64,
}

/// `hsc.cd`: charge-depleting thresholds.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CdParams {
    /// Engine on above this demand power, kW (H5).
    pub engine_on_power_kW: f64,
    /// Engine may go off below this demand power, kW (H5).
    pub engine_off_power_kW: f64,
    /// Engine on above this vehicle speed, km/h (H5).
    pub engine_on_speed_kmh: f64,
    /// Engine may go off below this vehicle speed, km/h (H5).
    pub engine_off_speed_kmh: f64,
    /// Engine on when the motor cannot meet the demand ("short" terms of H5).
    pub engine_on_when_motor_torque_short: bool,
    /// CD -> CS at or below this SOC, % (H4).
    pub switch_to_cs_soc_pct: f64,
}

/// `hsc.cs`: charge-sustaining thresholds.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsParams {
    /// SOC target, % (H5, H6).
    pub soc_target_pct: f64,
    /// Engine forced on below target - band, % (H5).
    pub soc_band_pct: f64,
    /// Engine on above this demand power, kW (H5).
    pub engine_on_power_kW: f64,
    /// Engine may go off below this demand power, kW (H5).
    pub engine_off_power_kW: f64,
    /// Charge power per % below target, kW/% (H6).
    pub charge_power_per_pct_kW: f64,
    /// Charge power limit, kW (H6).
    pub charge_power_max_kW: f64,
}

/// `hsc.regen`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegenParams {
    /// Regeneration only with the converter clutch locked (H8); false drops the condition.
    pub requires_tcc_locked: bool,
    /// The motor brakes first, friction takes the rest (H8, H9); must be true (SPEC 1.1).
    pub motor_first: bool,
}

/// `hsc.crank`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrankParams {
    /// Motor torque while cranking, Nm (H10).
    pub torque_Nm: f64,
    /// Cranking ends (fuelling starts) at this shaft speed, rpm (H10).
    pub fuel_on_speed_rpm: f64,
}

/// What the HSC knows of `emachine.json` (view).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EmachineView {
    /// The torque curves and their derating (M1).
    #[serde(flatten)]
    pub curves: CurveParams,
    /// Efficiency (rpm, Nm) -> - (M3).
    pub efficiency: Table2D,
    /// Lower limit of the looked-up efficiency (M3).
    pub efficiency_floor: f64,
}

/// What the HSC knows of `mcu.json` (view).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct McuView {
    /// Inverter efficiency (U1).
    pub inverter_efficiency: f64,
}

/// What the HSC knows of the engine file (view).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EngineView {
    /// Displacement V_d, m3 (E8).
    pub displacement_m3: f64,
    /// Heywood friction coefficients (E8).
    pub friction: FrictionParams,
    /// Steady WOT brake torque vs speed, rpm -> Nm (H3, H6).
    pub wot_torque: Table1D,
}

/// What the HSC knows of `driveline.json` (view).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DrivelineView {
    /// Ratios of gears 1..=n.
    pub gear_ratios: Vec<f64>,
    /// Final drive ratio.
    pub final_drive_ratio: f64,
}

/// What the HSC knows of `chassis.json` (view).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ChassisView {
    /// Wheel brake torque (all wheels) at 100 % pedal, Nm (H8).
    pub brake_torque_max_Nm: f64,
}

/// What the HSC knows of `accessories.json` (view).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct AccessoriesView {
    /// Nominal HV accessory current I_acc, A (H2).
    pub hv_current_A: f64,
}

/// Parameters of `soft_ecus.hsc`: `{"hsc", "emachine", "mcu", "engine", "driveline",
/// "chassis", "accessories"}` (one reference file each) and an optional `forced_mode`
/// (`"cd"`, `"cs"`, `"engine_only"`, `"ev"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HscParams {
    /// `hsc.json`.
    pub hsc: HscFile,
    /// `emachine.json` (view).
    pub emachine: EmachineView,
    /// `mcu.json` (view).
    pub mcu: McuView,
    /// The engine file (view).
    pub engine: EngineView,
    /// `driveline.json` (view).
    pub driveline: DrivelineView,
    /// `chassis.json` (view).
    pub chassis: ChassisView,
    /// `accessories.json` (view).
    pub accessories: AccessoriesView,
    /// Forced mode of the run (H4): `cd`, `cs`, `engine_only` or `ev`; none by default.
    #[serde(default)]
    pub forced_mode: Option<HscMode>,
}

/// Which rule set governs a step (derived from the state; not stored).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Regime {
    /// Before HV is first closed (id `off`).
    Off,
    /// HV lost after having been closed: engine-only safe mode.
    Safe,
    /// Forced engine-only.
    EngineOnly,
    /// SOC-floor latch holds (engine-only propulsion, charging allowed).
    Floor,
    /// Charge depleting.
    Cd,
    /// Charge sustaining.
    Cs,
    /// Electric only.
    Ev,
}

/// The HSC state (advanced once per step by [`Hsc::update`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HscState {
    /// HV has been available once: the mode is active.
    pub hv_seen: bool,
    /// Safe mode latched (HV lost after `hv_seen`).
    pub safe: bool,
    /// Strategy mode (meaningful once `hv_seen`): never [`HscMode::Off`].
    pub mode: HscMode,
    /// SOC-floor latch (H2).
    pub floor_latched: bool,
    /// Engine commanded on (H5).
    pub engine_on: bool,
    /// Crank phase in progress (H10).
    pub cranking: bool,
}

/// Inputs of one HSC evaluation (plain API), bus units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HscInputs {
    /// Accelerator pedal, % (step k).
    pub accel_pedal_pct: f64,
    /// Brake pedal, % (step k).
    pub brake_pedal_pct: f64,
    /// Shaft (engine = motor) speed w, rad/s.
    pub shaft_speed_rad_s: f64,
    /// Vehicle speed, m/s.
    pub vehicle_speed_mps: f64,
    /// State of charge, %.
    pub soc_pct: f64,
    /// Winding temperature, K (M1 derating).
    pub motor_temp_k: f64,
    /// BMS state code ([`BmsState`]).
    pub bms_state: f64,
    /// BMS discharge current limit, A, positive.
    pub discharge_limit_a: f64,
    /// BMS charge current limit, A, positive.
    pub charge_limit_a: f64,
    /// Bus voltage of step k-1, V.
    pub bus_voltage_prev_v: f64,
    /// MCU fault flag.
    pub mcu_fault: bool,
    /// Converter clutch locked.
    pub tc_locked: bool,
    /// Engaged gear index (0 neutral, 1..=8).
    pub gear: f64,
    /// Reported engine torque T_eng,rep (E14), Nm.
    pub engine_reported_torque_nm: f64,
}

impl Default for HscInputs {
    /// At rest, HV closed, 50 % SOC, 65 degC winding, 300 / 150 A limits,
    /// 370 V, first gear, clutch open, engine reporting 0 Nm.
    fn default() -> Self {
        HscInputs {
            accel_pedal_pct: 0.0,
            brake_pedal_pct: 0.0,
            shaft_speed_rad_s: 0.0,
            vehicle_speed_mps: 0.0,
            soc_pct: 50.0,
            motor_temp_k: 338.15,
            bms_state: BmsState::Closed.code(),
            discharge_limit_a: 300.0,
            charge_limit_a: 150.0,
            bus_voltage_prev_v: 370.0,
            mcu_fault: false,
            tc_locked: false,
            gear: 1.0,
            engine_reported_torque_nm: 0.0,
        }
    }
}

/// Outputs of one HSC evaluation (plain API), bus units, plus diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HscOutputs {
    /// Engine commanded on (H5).
    pub engine_on: bool,
    /// Crank phase in progress: the ECM does not fuel (H10).
    pub crank_active: bool,
    /// Engine torque request to the ECM, Nm (H6).
    pub engine_torque_request_nm: f64,
    /// Motor torque command, Nm, positive motoring (H7, H10).
    pub motor_torque_cmd_nm: f64,
    /// Friction brake torque, wheel total, Nm, >= 0 (H9).
    pub brake_torque_nm: f64,
    /// Logged mode code (H4, [`HscMode::code`]).
    pub mode_id: f64,
    /// Motoring limit T_mot_max, Nm, >= 0 (H2).
    pub motor_torque_max_nm: f64,
    /// Generating limit T_gen_min, Nm, <= 0 (H2).
    pub motor_torque_min_nm: f64,
    /// Diagnostics: rule set of the step.
    pub regime: Regime,
    /// Diagnostics: driver demand at the shaft T_dem, Nm (H3).
    pub demand_torque_nm: f64,
    /// Diagnostics: demand power P_dem, W (H3).
    pub demand_power_w: f64,
    /// Diagnostics: regenerative torque T_rg, Nm, <= 0 (H8).
    pub regen_torque_nm: f64,
}

/// The reference supervisory controller: validated parameters and the state.
#[derive(Debug, Clone, PartialEq)]
pub struct Hsc {
    p: HscParams,
    initial_mode: HscMode,
    forced: Option<HscMode>,
    friction: Friction,
    curves: TorqueCurves,
    state: HscState,
}

impl Hsc {
    /// The registered kind of [`HscComponent`].
    pub const KIND: &'static str = "soft_ecus.hsc";

    /// An HSC at t = 0: mode off (HV not yet seen), engine off, latches inactive.
    pub fn new(p: HscParams) -> Result<Self, ParamError> {
        let h = &p.hsc;
        let initial_mode = match h.initial_mode {
            m @ (HscMode::Cd | HscMode::Cs) => m,
            other => {
                return Err(ParamError::new(
                    "hsc.initial_mode",
                    format!("must be \"cd\" or \"cs\", found \"{other}\""),
                ))
            }
        };
        if h.safe_mode_on_hv_fault != "engine_only" {
            return Err(ParamError::new(
                "hsc.safe_mode_on_hv_fault",
                format!(
                    "must be \"engine_only\", found {:?}",
                    h.safe_mode_on_hv_fault
                ),
            ));
        }
        if !h.regen.motor_first {
            return Err(ParamError::new(
                "hsc.regen.motor_first",
                "must be true (the only behaviour the SPEC defines)",
            ));
        }
        let forced = match p.forced_mode {
            Some(HscMode::Off) => {
                return Err(ParamError::new(
                    "forced_mode",
                    "must be \"cd\", \"cs\", \"engine_only\" or \"ev\", found \"off\"",
                ))
            }
            m => m,
        };
        if let Some(ids) = &h.mode_ids {
            for (mode, v) in [
                (HscMode::Off, ids.off),
                (HscMode::Cd, ids.cd),
                (HscMode::Cs, ids.cs),
                (HscMode::EngineOnly, ids.engine_only),
                (HscMode::Ev, ids.ev),
            ] {
                if v != mode.code() {
                    return Err(ParamError::new(
                        format!("hsc.mode_ids.{mode}"),
                        format!(
                            "must be {} (the bus code of {mode}), found {v}",
                            mode.code()
                        ),
                    ));
                }
            }
        }
        check_non_negative("hsc.cd.engine_off_power_kW", h.cd.engine_off_power_kW)?;
        check_finite("hsc.cd.engine_on_power_kW", h.cd.engine_on_power_kW)?;
        if h.cd.engine_on_power_kW < h.cd.engine_off_power_kW {
            return Err(ParamError::new(
                "hsc.cd.engine_on_power_kW",
                "must not be below engine_off_power_kW",
            ));
        }
        check_non_negative("hsc.cd.engine_off_speed_kmh", h.cd.engine_off_speed_kmh)?;
        check_finite("hsc.cd.engine_on_speed_kmh", h.cd.engine_on_speed_kmh)?;
        if h.cd.engine_on_speed_kmh < h.cd.engine_off_speed_kmh {
            return Err(ParamError::new(
                "hsc.cd.engine_on_speed_kmh",
                "must not be below engine_off_speed_kmh",
            ));
        }
        check_finite("hsc.cd.switch_to_cs_soc_pct", h.cd.switch_to_cs_soc_pct)?;
        check_finite("hsc.cs.soc_target_pct", h.cs.soc_target_pct)?;
        check_non_negative("hsc.cs.soc_band_pct", h.cs.soc_band_pct)?;
        check_non_negative("hsc.cs.engine_off_power_kW", h.cs.engine_off_power_kW)?;
        check_finite("hsc.cs.engine_on_power_kW", h.cs.engine_on_power_kW)?;
        if h.cs.engine_on_power_kW < h.cs.engine_off_power_kW {
            return Err(ParamError::new(
                "hsc.cs.engine_on_power_kW",
                "must not be below engine_off_power_kW",
            ));
        }
        check_non_negative(
            "hsc.cs.charge_power_per_pct_kW",
            h.cs.charge_power_per_pct_kW,
        )?;
        check_non_negative("hsc.cs.charge_power_max_kW", h.cs.charge_power_max_kW)?;
        check_finite("hsc.soc_floor_pct", h.soc_floor_pct)?;
        check_finite("hsc.soc_floor_release_pct", h.soc_floor_release_pct)?;
        if h.soc_floor_release_pct < h.soc_floor_pct {
            return Err(ParamError::new(
                "hsc.soc_floor_release_pct",
                "must not be below soc_floor_pct",
            ));
        }
        check_positive(
            "hsc.bms_torque_limit_min_speed_rad_per_s",
            h.bms_torque_limit_min_speed_rad_per_s,
        )?;
        check_non_negative("hsc.crank.torque_Nm", h.crank.torque_Nm)?;
        check_positive("hsc.crank.fuel_on_speed_rpm", h.crank.fuel_on_speed_rpm)?;

        let e = &p.emachine;
        let curves = TorqueCurves::new(e.curves.clone()).map_err(|err| err.within("emachine"))?;
        plant_emachine::power::validate_efficiency_map(&e.efficiency, e.efficiency_floor)
            .map_err(|err| err.within("emachine"))?;
        plant_core::params::check_efficiency("mcu.inverter_efficiency", p.mcu.inverter_efficiency)?;
        check_positive("engine.displacement_m3", p.engine.displacement_m3)?;
        plant_engine::friction::validate(&p.engine.friction).map_err(|e| e.within("engine"))?;
        if p.driveline.gear_ratios.is_empty() {
            return Err(ParamError::new(
                "driveline.gear_ratios",
                "must list at least one gear",
            ));
        }
        for (i, &r) in p.driveline.gear_ratios.iter().enumerate() {
            check_positive(&format!("driveline.gear_ratios[{i}]"), r)?;
        }
        check_positive("driveline.final_drive_ratio", p.driveline.final_drive_ratio)?;
        check_non_negative("chassis.brake_torque_max_Nm", p.chassis.brake_torque_max_Nm)?;
        check_non_negative("accessories.hv_current_A", p.accessories.hv_current_A)?;

        let friction = Friction::new(&p.engine.friction, p.engine.displacement_m3);
        Ok(Hsc {
            p,
            initial_mode,
            forced,
            friction,
            curves,
            state: HscState {
                hv_seen: false,
                safe: false,
                mode: initial_mode,
                floor_latched: false,
                engine_on: false,
                cranking: false,
            },
        })
    }

    /// The parameters.
    pub fn params(&self) -> &HscParams {
        &self.p
    }

    /// The present state.
    pub fn state(&self) -> &HscState {
        &self.state
    }

    /// Replaces the state: commits one that [`decide`](Self::decide) gave (or sets one for a
    /// bench).
    #[inline]
    pub fn set_state(&mut self, s: HscState) {
        self.state = s;
    }

    /// The forced mode of the run, if any.
    pub fn forced_mode(&self) -> Option<HscMode> {
        self.forced
    }

    /// Engine friction torque T_f(N) >= 0 at `n_rpm` (E8: the engine's
    /// [`plant_engine::friction`], also below 600 rpm).
    #[inline]
    pub fn friction_torque(&self, n_rpm: f64) -> f64 {
        self.friction.torque(n_rpm)
    }

    /// Steady WOT brake torque at `n_rpm`, Nm (engine file, clamped table).
    #[inline]
    pub fn wot_torque(&self, n_rpm: f64) -> f64 {
        self.p.engine.wot_torque.eval(n_rpm)
    }

    /// M1 torque curves of the machine (`max >= 0`, `min <= 0`), Nm, at shaft speed `w`
    /// (rad/s), DC voltage `v_dc` (V) and winding temperature `motor_temp_k` (K): the
    /// e-machine's [`TorqueCurves::limits`].
    #[inline]
    pub fn m1_limits(&self, w: f64, v_dc: f64, motor_temp_k: f64) -> TorqueLimits {
        self.curves.limits(w, v_dc, motor_temp_k)
    }

    /// DC power of the inverter for torque `t` (Nm) at shaft speed `w` (rad/s), W, positive
    /// drawn from the bus (M2-M4, U1: the e-machine's [`plant_emachine::power`] without the
    /// plant's loss extension).
    #[inline]
    pub fn dc_power(&self, t: f64, w: f64) -> f64 {
        let e = &self.p.emachine;
        dc_power_from_elec(
            map_electrical_power(&e.efficiency, e.efficiency_floor, t, w),
            self.p.mcu.inverter_efficiency,
        )
    }

    /// H2 limits `(T_mot_max, T_gen_min)` in Nm from the machine and the BMS current limits
    /// alone (no SOC floor, HV assumed available): shaft speed `w` (rad/s), bus voltage of the
    /// previous step `v_bus` (V), winding temperature (K), discharge and charge limits (A).
    pub fn electric_limits(
        &self,
        w: f64,
        v_bus: f64,
        motor_temp_k: f64,
        i_dis: f64,
        i_chg: f64,
    ) -> (f64, f64) {
        let w = w.max(0.0);
        let TorqueLimits {
            max: t_max,
            min: t_min,
        } = self.m1_limits(w, v_bus, motor_temp_k);
        let i_acc = self.p.accessories.hv_current_A;
        let budget = (i_dis - i_acc).max(0.0) * v_bus;
        let t_mot_max = if self.dc_power(t_max, w) <= budget {
            t_max
        } else {
            let (mut lo, mut hi) = (0.0, t_max);
            for _ in 0..BISECTION_STEPS {
                let mid = 0.5 * (lo + hi);
                if self.dc_power(mid, w) <= budget {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        let w_min = self.p.hsc.bms_torque_limit_min_speed_rad_per_s;
        let t_gen_min = t_min.max(-(i_chg + i_acc) * v_bus / w.max(w_min));
        (t_mot_max, t_gen_min)
    }

    /// Overall ratio `i_g * i_fd` of `gear`, 0 in neutral or for an unknown gear.
    #[inline]
    pub fn overall_ratio(&self, gear: f64) -> f64 {
        let g = gear.round();
        let d = &self.p.driveline;
        if g >= 1.0 && g <= d.gear_ratios.len() as f64 {
            d.gear_ratios[g as usize - 1] * d.final_drive_ratio
        } else {
            0.0
        }
    }

    /// The logged mode of a regime (H4).
    pub fn logged_mode(r: Regime) -> HscMode {
        match r {
            Regime::Off => HscMode::Off,
            Regime::Safe | Regime::EngineOnly | Regime::Floor => HscMode::EngineOnly,
            Regime::Cd => HscMode::Cd,
            Regime::Cs => HscMode::Cs,
            Regime::Ev => HscMode::Ev,
        }
    }

    /// This step's decisions and the state they lead to. Pure; [`outputs`](Hsc::outputs)
    /// returns the first, [`update`](Hsc::update) commits the second.
    pub fn decide(&self, u: &HscInputs) -> (HscOutputs, HscState) {
        let h = &self.p.hsc;
        let prev = self.state;
        let mut s = prev;
        let soc = u.soc_pct;
        let w = u.shaft_speed_rad_s.max(0.0);
        let n_rpm = w * RPM_PER_RAD_S;

        // H1: HV availability, mode start, safe mode.
        let hv_ok = BmsState::from_code(u.bms_state) == Some(BmsState::Closed) && !u.mcu_fault;
        if hv_ok && !s.hv_seen {
            s.hv_seen = true;
            s.mode = match self.forced {
                Some(m) => m,
                None if self.initial_mode == HscMode::Cd && soc <= h.cs.soc_target_pct => {
                    HscMode::Cs
                }
                None => self.initial_mode,
            };
        }
        if s.hv_seen && !hv_ok {
            s.safe = true;
        }
        // H2: SOC-floor latch.
        if soc <= h.soc_floor_pct {
            s.floor_latched = true;
        } else if soc >= h.soc_floor_release_pct {
            s.floor_latched = false;
        }
        // H4: CD -> CS; forced EV falls back to CS at the floor.
        if s.hv_seen && !s.safe {
            if s.mode == HscMode::Cd && soc <= h.cd.switch_to_cs_soc_pct {
                s.mode = HscMode::Cs;
            }
            if s.mode == HscMode::Ev && s.floor_latched {
                s.mode = HscMode::Cs;
            }
        }
        let regime = if !s.hv_seen {
            Regime::Off
        } else if s.safe {
            Regime::Safe
        } else if s.mode == HscMode::EngineOnly {
            Regime::EngineOnly
        } else if s.floor_latched {
            Regime::Floor
        } else {
            match s.mode {
                HscMode::Cd => Regime::Cd,
                HscMode::Cs => Regime::Cs,
                HscMode::Ev => Regime::Ev,
                HscMode::EngineOnly => Regime::EngineOnly,
                HscMode::Off => Regime::Off,
            }
        };

        // H2: motor limits.
        let (t_mot_max, t_gen_min) = match regime {
            Regime::Off | Regime::Safe | Regime::EngineOnly => (0.0, 0.0),
            _ => {
                let (tmax, tmin) = self.electric_limits(
                    w,
                    u.bus_voltage_prev_v,
                    u.motor_temp_k,
                    u.discharge_limit_a,
                    u.charge_limit_a,
                );
                if regime == Regime::Floor {
                    (0.0, tmin)
                } else {
                    (tmax, tmin)
                }
            }
        };

        // H3: driver demand.
        let t_f = self.friction_torque(n_rpm);
        let t_ct = -t_f;
        let wot = self.wot_torque(n_rpm);
        let t_sys = wot + t_mot_max;
        let t_dem = t_ct + u.accel_pedal_pct / 100.0 * (t_sys - t_ct);
        let p_dem = t_dem.max(0.0) * w;
        let short = t_dem + t_f > t_mot_max;

        // H5: engine on/off.
        let v_kmh = u.vehicle_speed_mps * 3.6;
        let engine_on = match regime {
            Regime::Off | Regime::Ev => false,
            Regime::Safe | Regime::EngineOnly | Regime::Floor => true,
            Regime::Cd => {
                let c = &h.cd;
                let sh = c.engine_on_when_motor_torque_short && short;
                if p_dem > c.engine_on_power_kW * 1e3 || v_kmh > c.engine_on_speed_kmh || sh {
                    true
                } else if p_dem < c.engine_off_power_kW * 1e3
                    && v_kmh < c.engine_off_speed_kmh
                    && !sh
                {
                    false
                } else {
                    prev.engine_on
                }
            }
            Regime::Cs => {
                let c = &h.cs;
                if p_dem > c.engine_on_power_kW * 1e3
                    || soc < c.soc_target_pct - c.soc_band_pct
                    || short
                {
                    true
                } else if p_dem < c.engine_off_power_kW * 1e3 && soc >= c.soc_target_pct && !short {
                    false
                } else {
                    prev.engine_on
                }
            }
        };

        // H10: crank phase (only with HV: see the module documentation).
        let cranking = engine_on
            && hv_ok
            && n_rpm < h.crank.fuel_on_speed_rpm
            && (!prev.engine_on || prev.cranking);

        // H6: engine torque request.
        let w_min = h.bms_torque_limit_min_speed_rad_per_s;
        let t_req = if !engine_on {
            0.0
        } else {
            match regime {
                Regime::Cd => t_dem.min(wot),
                Regime::Cs | Regime::Floor => {
                    let c = &h.cs;
                    let p_chg = clamp(
                        c.charge_power_per_pct_kW * (c.soc_target_pct - soc),
                        0.0,
                        c.charge_power_max_kW,
                    ) * 1e3;
                    clamp(t_dem + p_chg / w.max(w_min), t_ct, wot)
                }
                Regime::Safe | Regime::EngineOnly => t_dem,
                Regime::Off | Regime::Ev => 0.0,
            }
        };

        // H8: regeneration.
        let t_bd = u.brake_pedal_pct.max(0.0) / 100.0 * self.p.chassis.brake_torque_max_Nm;
        let ratio = self.overall_ratio(u.gear);
        let t_raw = t_dem - u.engine_reported_torque_nm;
        let t_mot_pre = clamp(t_raw, t_gen_min, t_mot_max);
        let clutch_ok = u.tc_locked || !h.regen.requires_tcc_locked;
        let t_rg = if u.brake_pedal_pct > 0.0 && hv_ok && clutch_ok && ratio > 0.0 && !cranking {
            (-t_bd / ratio).max(t_gen_min - t_mot_pre)
        } else {
            0.0
        };

        // H7 / H10: motor command.
        let t_mot_cmd = if cranking {
            h.crank.torque_Nm
        } else {
            clamp(t_raw + t_rg, t_gen_min, t_mot_max)
        };

        // H9: friction brakes.
        let t_brake = (t_bd + t_rg * ratio).max(0.0);

        s.engine_on = engine_on;
        s.cranking = cranking;
        let y = HscOutputs {
            engine_on,
            crank_active: cranking,
            engine_torque_request_nm: t_req,
            motor_torque_cmd_nm: t_mot_cmd,
            brake_torque_nm: t_brake,
            mode_id: Hsc::logged_mode(regime).code(),
            motor_torque_max_nm: t_mot_max,
            motor_torque_min_nm: t_gen_min,
            regime,
            demand_torque_nm: t_dem,
            demand_power_w: p_dem,
            regen_torque_nm: t_rg,
        };
        (y, s)
    }

    /// This step's outputs from the state and the inputs. Pure.
    pub fn outputs(&self, u: &HscInputs) -> HscOutputs {
        self.decide(u).0
    }

    /// Commits the state of this step's decision (the one [`outputs`](Hsc::outputs) gave for
    /// the same inputs).
    pub fn update(&mut self, u: &HscInputs) {
        self.state = self.decide(u).1;
    }

    /// One step: the outputs, with the state committed.
    pub fn step(&mut self, u: &HscInputs) -> HscOutputs {
        let (y, s) = self.decide(u);
        self.state = s;
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HSC_JSON: &str = include_str!("../../data/reference/wsu_p2/hsc.json");
    const EM_JSON: &str = include_str!("../../data/reference/wsu_p2/emachine.json");
    const MCU_JSON: &str = include_str!("../../data/reference/wsu_p2/mcu.json");
    const ENGINE_JSON: &str = include_str!("../../data/reference/wsu_p2/engine_lea.json");
    const DRIVELINE_JSON: &str = include_str!("../../data/reference/wsu_p2/driveline.json");
    const CHASSIS_JSON: &str = include_str!("../../data/reference/wsu_p2/chassis.json");
    const ACC_JSON: &str = include_str!("../../data/reference/wsu_p2/accessories.json");
    const RPM: f64 = 1.0 / RPM_PER_RAD_S;

    pub(crate) fn params_value(forced: Option<&str>) -> serde_json::Value {
        let f =
            |s: &str| serde_json::from_str::<serde_json::Value>(s).expect("reference file parses");
        let mut v = serde_json::json!({
            "hsc": f(HSC_JSON), "emachine": f(EM_JSON), "mcu": f(MCU_JSON), "engine": f(ENGINE_JSON),
            "driveline": f(DRIVELINE_JSON), "chassis": f(CHASSIS_JSON), "accessories": f(ACC_JSON)
        });
        if let Some(m) = forced {
            v["forced_mode"] = serde_json::json!(m);
        }
        v
    }

    pub(crate) fn hsc(forced: Option<&str>) -> Hsc {
        let p: HscParams = plant_core::params::from_value(&params_value(forced)).expect("schema");
        Hsc::new(p).expect("valid")
    }

    /// Inputs at shaft speed `n_rpm`, clutch locked in `gear`, engine reporting `-T_f`.
    pub(crate) fn at(h: &Hsc, n_rpm: f64, gear: f64) -> HscInputs {
        let w = n_rpm * RPM;
        let ratio = h.overall_ratio(gear);
        HscInputs {
            shaft_speed_rad_s: w,
            vehicle_speed_mps: if ratio > 0.0 { w / ratio * 0.34 } else { 0.0 },
            tc_locked: true,
            gear,
            engine_reported_torque_nm: -h.friction_torque(n_rpm),
            ..HscInputs::default()
        }
    }

    /// Accelerator pedal that gives demand power `p_w` at the inputs' speed.
    fn pedal_for_power(h: &Hsc, u: &HscInputs, p_w: f64) -> f64 {
        let y = h.outputs(u);
        let n = u.shaft_speed_rad_s / RPM;
        let t_ct = -h.friction_torque(n);
        let t_sys = h.wot_torque(n) + y.motor_torque_max_nm;
        100.0 * (p_w / u.shaft_speed_rad_s - t_ct) / (t_sys - t_ct)
    }

    #[test]
    fn friction_formula_e8() {
        let h = hsc(None);
        // 3000 rpm: FMEP 0.97 + 0.45 + 0.45 = 1.87 bar; T_f = 1.87e5 * 2.384e-3 / (4 pi).
        let expect = 1.87e5 * 0.002384 / (4.0 * std::f64::consts::PI);
        assert!((h.friction_torque(3000.0) - expect).abs() < 1e-9);
        // Formula also at 0 rpm (18.4 Nm for the LEA).
        assert!(
            (h.friction_torque(0.0) - 18.40).abs() < 0.01,
            "{}",
            h.friction_torque(0.0)
        );
    }

    #[test]
    fn mode_off_before_closed_then_cd_then_safe() {
        let mut h = hsc(None);
        let mut u = at(&h, 0.0, 1.0);
        u.bms_state = BmsState::Precharge.code();
        u.brake_pedal_pct = 30.0;
        u.accel_pedal_pct = 0.0;
        u.soc_pct = 90.0;
        for _ in 0..5 {
            let y = h.step(&u);
            assert_eq!(y.mode_id, 0.0);
            assert!(!y.engine_on);
            assert_eq!(
                (
                    y.motor_torque_max_nm,
                    y.motor_torque_min_nm,
                    y.motor_torque_cmd_nm
                ),
                (0.0, 0.0, 0.0)
            );
            assert!((y.brake_torque_nm - 0.3 * 6000.0).abs() < 1e-9);
        }
        u.bms_state = BmsState::Closed.code();
        let y = h.step(&u);
        assert_eq!(y.mode_id, 1.0, "CD from the first step with HV");
        assert!(!y.engine_on);
        assert!(y.motor_torque_max_nm > 199.0);
        // HV lost: safe mode for the rest of the run, even when it comes back.
        u.bms_state = BmsState::Fault.code();
        u.shaft_speed_rad_s = 1500.0 * RPM;
        u.accel_pedal_pct = 20.0;
        u.brake_pedal_pct = 0.0;
        let y = h.step(&u);
        assert_eq!(y.mode_id, 3.0);
        assert!(
            y.engine_on && !y.crank_active,
            "no crank without HV (documented choice)"
        );
        assert_eq!(
            (
                y.motor_torque_max_nm,
                y.motor_torque_min_nm,
                y.motor_torque_cmd_nm
            ),
            (0.0, 0.0, 0.0)
        );
        assert!((y.engine_torque_request_nm - y.demand_torque_nm).abs() < 1e-12);
        let wot = h.wot_torque(1500.0);
        let t_ct = -h.friction_torque(1500.0);
        assert!(
            (y.demand_torque_nm - (t_ct + 0.2 * (wot - t_ct))).abs() < 1e-9,
            "T_sys = wot in safe mode"
        );
        u.bms_state = BmsState::Closed.code();
        assert_eq!(h.step(&u).mode_id, 3.0);
        // An MCU fault alone also means no HV.
        let mut h = hsc(None);
        let mut u = HscInputs::default();
        h.step(&u);
        u.mcu_fault = true;
        assert_eq!(h.step(&u).mode_id, 3.0);
    }

    #[test]
    fn forced_modes_log_zero_before_hv() {
        for (m, id) in [("cs", 2.0), ("engine_only", 3.0), ("ev", 4.0), ("cd", 1.0)] {
            let mut h = hsc(Some(m));
            let u = HscInputs {
                bms_state: BmsState::Precharge.code(),
                ..HscInputs::default()
            };
            assert_eq!(h.step(&u).mode_id, 0.0);
            let u = HscInputs::default();
            assert_eq!(h.step(&u).mode_id, id, "{m}");
        }
    }

    #[test]
    fn h2_limit_binds_at_low_discharge_limit() {
        let h = hsc(None);
        let w = 3000.0 * RPM;
        let (t_free, _) = h.electric_limits(w, 350.0, 338.15, 300.0, 150.0);
        assert!(
            (t_free - 200.0).abs() < 1e-9,
            "not binding at 300 A: {t_free}"
        );
        // 50 A: budget (50 - 3) A * 350 V = 16.45 kW, far below the ~69 kW peak draw.
        let (t, _) = h.electric_limits(w, 350.0, 338.15, 50.0, 150.0);
        let budget = 47.0 * 350.0;
        let p = h.dc_power(t, w);
        println!("H2 at 3000 rpm, 50 A: T_mot_max {t:.3} Nm, P_dc {p:.1} W, budget {budget} W");
        assert!(t > 0.0 && t < 60.0, "{t}");
        assert!(p <= budget, "{p} > {budget}");
        assert!(p > budget * (1.0 - 1e-6), "bisection converged: {p}");
        // The DC current at the limit stays within the BMS limit.
        assert!(p / 350.0 + 3.0 <= 50.0 + 1e-9);
        // A lossless bound would overshoot: T w at the limit is below the budget by the losses.
        assert!(t * w < budget * 0.97);
        // At N = 0 the full curve always fits.
        let (t0, _) = h.electric_limits(0.0, 350.0, 338.15, 10.0, 150.0);
        assert_eq!(t0, 200.0);
        // The limit reaches the component outputs.
        let mut u = at(&h, 3000.0, 4.0);
        u.discharge_limit_a = 50.0;
        u.bus_voltage_prev_v = 350.0;
        assert!((h.outputs(&u).motor_torque_max_nm - t).abs() < 1e-12);
    }

    #[test]
    fn m1_voltage_and_temperature() {
        let h = hsc(None);
        // At 300 V the curve is read at 4000 * 350 / 300 rpm.
        let TorqueLimits { max: t, min: tmin } = h.m1_limits(4000.0 * RPM, 300.0, 338.15);
        let e = &h.params().emachine.curves;
        assert!((t - e.peak_torque_motoring.eval(4000.0 * 350.0 / 300.0)).abs() < 1e-9);
        assert!((tmin - e.peak_torque_generating.eval(4000.0 * 350.0 / 300.0)).abs() < 1e-9);
        // Halfway through the derating band.
        let t = h
            .m1_limits(
                1000.0 * RPM,
                370.0,
                plant_core::units::ZERO_CELSIUS_K + 137.5,
            )
            .max;
        let expect = 0.5 * e.peak_torque_motoring.eval(1000.0)
            + 0.5 * e.continuous_torque_motoring.eval(1000.0);
        assert!((t - expect).abs() < 1e-9);
        assert_eq!(h.m1_limits(8100.0 * RPM, 370.0, 338.15).max, 0.0);
        // Generating limit with the BMS term: -(150 + 3) A * 370 V / max(w, 10 rad/s).
        let (_, g) = h.electric_limits(5.0, 370.0, 338.15, 300.0, 150.0);
        assert_eq!(g, -200.0);
        let (_, g) = h.electric_limits(4000.0 * RPM, 370.0, 338.15, 300.0, 20.0);
        assert!((g - (-(23.0 * 370.0) / (4000.0 * RPM))).abs() < 1e-9, "{g}");
    }

    #[test]
    fn regen_split_sums_to_brake_demand() {
        let mut h = hsc(None);
        h.step(&HscInputs::default());
        let ratio = h.overall_ratio(4.0);
        assert!((ratio - 1.66 * 3.27).abs() < 1e-12);
        for b in [5.0, 10.0, 30.0, 60.0, 100.0] {
            let mut u = at(&h, 2000.0, 4.0);
            u.brake_pedal_pct = b;
            let y = h.outputs(&u);
            let t_bd = b / 100.0 * 6000.0;
            // Engine off, accel 0: T_dem = -T_f = T_eng,rep, so the pre-brake command is 0.
            assert!(
                y.motor_torque_cmd_nm <= 0.0
                    && y.motor_torque_cmd_nm >= y.motor_torque_min_nm - 1e-12
            );
            assert!((y.motor_torque_cmd_nm - y.regen_torque_nm).abs() < 1e-9);
            let total = y.brake_torque_nm - y.motor_torque_cmd_nm * ratio;
            assert!(
                (total - t_bd).abs() < 1e-9,
                "b {b}: friction {} motor {}",
                y.brake_torque_nm,
                y.motor_torque_cmd_nm
            );
            if b <= 10.0 {
                assert!(y.brake_torque_nm.abs() < 1e-9, "motor first");
            } else {
                assert!(
                    (y.motor_torque_cmd_nm - y.motor_torque_min_nm).abs() < 1e-9,
                    "generator limit binds"
                );
            }
        }
        // Clutch open: friction brakes only.
        let mut u = at(&h, 2000.0, 4.0);
        u.brake_pedal_pct = 10.0;
        u.tc_locked = false;
        let y = h.outputs(&u);
        assert_eq!(y.regen_torque_nm, 0.0);
        assert!((y.brake_torque_nm - 600.0).abs() < 1e-9);
        // Neutral: no ratio, no regeneration.
        let mut u = at(&h, 2000.0, 4.0);
        u.brake_pedal_pct = 10.0;
        u.gear = 0.0;
        assert!((h.outputs(&u).brake_torque_nm - 600.0).abs() < 1e-9);
    }

    #[test]
    fn cd_engine_on_above_45_kw_off_below_30_kw() {
        let mut h = hsc(None);
        h.step(&HscInputs {
            soc_pct: 80.0,
            ..HscInputs::default()
        });
        let mut u = at(&h, 3000.0, 5.0);
        u.soc_pct = 80.0;
        u.vehicle_speed_mps = 60.0 / 3.6;
        let mut run = |h: &mut Hsc, p_kw: f64| {
            u.accel_pedal_pct = pedal_for_power(h, &u, p_kw * 1e3);
            let y = h.step(&u);
            assert_eq!(y.mode_id, 1.0);
            assert!((y.demand_power_w - p_kw * 1e3).abs() < 1e-6);
            assert!(
                y.demand_torque_nm + h.friction_torque(3000.0) <= y.motor_torque_max_nm,
                "not short"
            );
            y
        };
        assert!(!run(&mut h, 44.0).engine_on);
        let y = run(&mut h, 46.0);
        assert!(
            y.engine_on && !y.crank_active,
            "on above 45 kW, no crank at 3000 rpm"
        );
        assert!(
            (y.engine_torque_request_nm - y.demand_torque_nm).abs() < 1e-9,
            "CD: min(T_dem, wot)"
        );
        assert!(run(&mut h, 31.0).engine_on, "hysteresis holds");
        assert!(!run(&mut h, 29.0).engine_on, "off below 30 kW");
        assert_eq!(run(&mut h, 29.0).engine_torque_request_nm, 0.0);
        // Speed rule: on above 110 km/h, off below 105 km/h.
        let mut u = at(&h, 3000.0, 8.0);
        u.soc_pct = 80.0;
        u.accel_pedal_pct = pedal_for_power(&h, &u, 10e3);
        u.vehicle_speed_mps = 111.0 / 3.6;
        assert!(h.step(&u).engine_on);
        u.vehicle_speed_mps = 106.0 / 3.6;
        assert!(h.step(&u).engine_on);
        u.vehicle_speed_mps = 104.0 / 3.6;
        assert!(!h.step(&u).engine_on);
        // "Short": 60 % pedal at 1000 rpm asks more than the motor alone, below 45 kW.
        let mut u = at(&h, 1000.0, 2.0);
        u.soc_pct = 80.0;
        u.accel_pedal_pct = 60.0;
        let y = h.step(&u);
        assert!(
            y.demand_power_w < 45e3 && y.engine_on,
            "short turns the engine on"
        );
    }

    #[test]
    fn cs_charges_below_target() {
        let mut h = hsc(Some("cs"));
        let n = 2000.0;
        let w = n * RPM;
        let mut u = at(&h, n, 4.0);
        u.soc_pct = 22.0;
        u.accel_pedal_pct = 10.0;
        let y = h.step(&u);
        assert_eq!(y.mode_id, 2.0);
        assert!(y.engine_on, "SOC below target - band");
        // P_chg = clamp(6 kW/% * 3 %, 0, 15 kW) = 15 kW.
        let expect = y.demand_torque_nm + 15e3 / w;
        assert!((y.engine_torque_request_nm - expect).abs() < 1e-9);
        // With the engine delivering its request, the motor generates the charging torque.
        u.engine_reported_torque_nm = y.engine_torque_request_nm;
        let y = h.step(&u);
        assert!(
            (y.motor_torque_cmd_nm + 15e3 / w).abs() < 1e-9,
            "{}",
            y.motor_torque_cmd_nm
        );
        // 24 % (inside the band, engine was on): charge 6 kW, engine stays on at low demand.
        u.soc_pct = 24.0;
        u.accel_pedal_pct = 0.0;
        let y = h.step(&u);
        assert!(y.engine_on);
        let expect = (y.demand_torque_nm + 6e3 / w).max(-h.friction_torque(n));
        assert!((y.engine_torque_request_nm - expect).abs() < 1e-9);
        // At target with low demand: off.
        u.soc_pct = 25.0;
        let y = h.step(&u);
        assert!(!y.engine_on);
        // Charging power with the engine cranked from rest uses w floored at 10 rad/s.
        let mut h = hsc(Some("cs"));
        let mut u = at(&h, 0.0, 1.0);
        u.soc_pct = 20.0;
        let y = h.step(&u);
        assert!(y.engine_on && y.crank_active);
        let wot0 = h.wot_torque(0.0);
        assert!(
            (y.engine_torque_request_nm - (y.demand_torque_nm + 15e3 / 10.0).min(wot0)).abs()
                < 1e-9
        );
    }

    #[test]
    fn soc_floor_latch() {
        let mut h = hsc(None);
        let mut u = at(&h, 1500.0, 3.0);
        u.soc_pct = 14.9;
        u.accel_pedal_pct = 30.0;
        let y = h.step(&u);
        assert_eq!(y.mode_id, 3.0, "floor latched");
        assert_eq!(h.state().mode, HscMode::Cs, "SOC <= CS target at start");
        assert!(y.engine_on);
        assert_eq!(y.motor_torque_max_nm, 0.0);
        assert!(y.motor_torque_min_nm < 0.0, "charging still allowed");
        let wot = h.wot_torque(1500.0);
        let t_ct = -h.friction_torque(1500.0);
        assert!((y.demand_torque_nm - (t_ct + 0.3 * (wot - t_ct))).abs() < 1e-9);
        for soc in [15.5, 16.0, 16.99] {
            u.soc_pct = soc;
            let y = h.step(&u);
            assert_eq!(y.mode_id, 3.0, "still latched at {soc}");
            assert_eq!(y.motor_torque_max_nm, 0.0);
        }
        u.soc_pct = 17.0;
        let y = h.step(&u);
        assert_eq!(y.mode_id, 2.0, "released at 17 %");
        assert!(y.motor_torque_max_nm > 0.0);
        u.soc_pct = 16.0;
        assert_eq!(h.step(&u).mode_id, 2.0, "not re-latched above the floor");
        u.soc_pct = 15.0;
        assert_eq!(h.step(&u).mode_id, 3.0, "latched at the floor");
    }

    #[test]
    fn forced_ev_never_turns_the_engine_on() {
        let mut h = hsc(Some("ev"));
        for k in 0..200 {
            let n = 500.0 + 30.0 * k as f64;
            let mut u = at(&h, n, 6.0);
            u.vehicle_speed_mps = (20.0 + k as f64) / 3.6;
            u.accel_pedal_pct = (k % 11) as f64 * 10.0;
            u.soc_pct = 60.0 - 0.2 * k as f64; // down to 20.2 %: below the CS band
            let y = h.step(&u);
            assert_eq!(y.mode_id, 4.0);
            assert!(!y.engine_on && !y.crank_active);
            assert_eq!(y.engine_torque_request_nm, 0.0);
            assert!(y.motor_torque_cmd_nm <= y.motor_torque_max_nm + 1e-12);
        }
        // The floor has priority: fall back to CS.
        let mut u = at(&h, 1500.0, 3.0);
        u.soc_pct = 15.0;
        let y = h.step(&u);
        assert_eq!(y.mode_id, 3.0);
        assert!(y.engine_on);
        u.soc_pct = 17.5;
        let y = h.step(&u);
        assert_eq!(y.mode_id, 2.0, "a forced ev that fell back logs 2");
        assert!(y.engine_on, "CS below the band");
    }

    #[test]
    fn forced_engine_only() {
        let mut h = hsc(Some("engine_only"));
        let mut u = at(&h, 2000.0, 4.0);
        u.accel_pedal_pct = 40.0;
        u.brake_pedal_pct = 0.0;
        let y = h.step(&u);
        assert_eq!(y.mode_id, 3.0);
        assert!(y.engine_on);
        assert_eq!(y.motor_torque_cmd_nm, 0.0);
        assert!((y.engine_torque_request_nm - y.demand_torque_nm).abs() < 1e-12);
        u.accel_pedal_pct = 0.0;
        u.brake_pedal_pct = 20.0;
        let y = h.step(&u);
        assert_eq!(y.motor_torque_cmd_nm, 0.0, "no regeneration");
        assert!((y.brake_torque_nm - 1200.0).abs() < 1e-9);
    }

    #[test]
    fn crank_phase_ends_at_650_rpm() {
        let mut h = hsc(Some("cs"));
        let mut u = at(&h, 0.0, 1.0);
        u.tc_locked = false;
        u.soc_pct = 20.0; // engine on in CS
        for n in [0.0, 100.0, 300.0, 500.0, 640.0, 649.9] {
            u.shaft_speed_rad_s = n * RPM;
            u.engine_reported_torque_nm = -h.friction_torque(n);
            let y = h.step(&u);
            assert!(y.engine_on && y.crank_active, "cranking at {n} rpm");
            assert_eq!(y.motor_torque_cmd_nm, 80.0);
        }
        u.shaft_speed_rad_s = 650.0 * RPM;
        let y = h.step(&u);
        assert!(y.engine_on && !y.crank_active, "fuelling from 650 rpm");
        assert!(y.motor_torque_cmd_nm != 80.0);
        // A running engine that sags below 650 rpm is not cranked again.
        u.shaft_speed_rad_s = 600.0 * RPM;
        assert!(!h.step(&u).crank_active);
        // Commanded off during a crank ends it; on again above 650 rpm: no crank.
        let mut h = hsc(Some("cs"));
        let mut u = at(&h, 200.0, 1.0);
        u.soc_pct = 20.0;
        assert!(h.step(&u).crank_active);
        u.soc_pct = 30.0;
        let y = h.step(&u);
        assert!(!y.engine_on && !y.crank_active);
        u.soc_pct = 20.0;
        u.shaft_speed_rad_s = 800.0 * RPM;
        let y = h.step(&u);
        assert!(y.engine_on && !y.crank_active);
    }

    #[test]
    fn outputs_pure_and_update_commits_the_decision() {
        let mut h = hsc(None);
        let mut u = at(&h, 3000.0, 5.0);
        u.accel_pedal_pct = 90.0;
        let before = *h.state();
        let y1 = h.outputs(&u);
        let y2 = h.outputs(&u);
        assert_eq!(y1, y2);
        assert_eq!(*h.state(), before);
        let (_, s) = h.decide(&u);
        h.update(&u);
        assert_eq!(*h.state(), s);
        assert!(s.engine_on && s.hv_seen);
    }

    #[test]
    fn rejects_bad_parameters() {
        let p = |v: &serde_json::Value| plant_core::params::from_value::<HscParams>(v);
        let e = p(&params_value(Some("sport"))).expect_err("unknown forced mode");
        assert_eq!(e.path, "forced_mode");
        let e = Hsc::new(p(&params_value(Some("off"))).expect("schema"))
            .expect_err("off is not a strategy");
        assert_eq!(e.path, "forced_mode");
        let mut v = params_value(None);
        v["hsc"]["safe_mode_on_hv_fault"] = serde_json::json!("limp_home");
        assert_eq!(
            Hsc::new(p(&v).expect("schema"))
                .expect_err("safe mode")
                .path,
            "hsc.safe_mode_on_hv_fault"
        );
        let mut v = params_value(None);
        v["hsc"]["regen"]["motor_first"] = serde_json::json!(false);
        assert_eq!(
            Hsc::new(p(&v).expect("schema"))
                .expect_err("motor_first")
                .path,
            "hsc.regen.motor_first"
        );
        let mut v = params_value(None);
        v["hsc"]["initial_mode"] = serde_json::json!("eco");
        assert_eq!(p(&v).expect_err("initial mode").path, "hsc.initial_mode");
        v["hsc"]["initial_mode"] = serde_json::json!("ev");
        assert_eq!(
            Hsc::new(p(&v).expect("schema"))
                .expect_err("initial mode")
                .path,
            "hsc.initial_mode"
        );
        let mut v = params_value(None);
        v["hsc"]["mode_ids"]["cs"] = serde_json::json!(5.0);
        assert_eq!(
            Hsc::new(p(&v).expect("schema")).expect_err("mode ids").path,
            "hsc.mode_ids.cs"
        );
        let mut v = params_value(None);
        v["hsc"]["cd"]["engine_on_power_kw"] = serde_json::json!(45.0);
        let e = p(&v).expect_err("unknown field");
        assert!(e.path.starts_with("hsc.cd"), "{e}");
        let mut v = params_value(None);
        v["extra"] = serde_json::json!(1);
        assert!(p(&v).is_err());
        // View structs ignore unknown fields of the other files.
        let mut v = params_value(None);
        v["chassis"]["new_field"] = serde_json::json!(1);
        assert!(p(&v).is_ok());
    }
}
