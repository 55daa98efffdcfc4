//! `soft_ecus.bms`: battery management system (SPEC 3.10, Q1-Q5).
//!
//! - (Q1) Precharge from t = 0: `C dV_bus/dt = (V_pack - V_bus) / R_pre` with `V_pack` the
//!   `ocv_voltage` input (`Ns (OCV - V1)`, zero-current pack voltage) and `C` the MCU's DC-link
//!   capacitance. The RC state is advanced exactly for `V_pack` held over the step
//!   (`V_bus <- V_pack + (V_bus - V_pack) exp(-dt / (R C))`), which gives the SPEC's
//!   `ln(20) R C` = 0.6 s: the state is `CLOSED` from the step after the update that brings
//!   `V_bus` to `precharge_complete_fraction * V_pack` or above. No completion within
//!   `precharge_timeout_s`: `FAULT`.
//! - (Q2) States `OFF` 0, `PRECHARGE` 1, `CLOSED` 2, `FAULT` 3. A fault or a shutdown request
//!   changes the state at once (so the MCU, enabled only while `CLOSED`, is disabled at once);
//!   the main contactors open `contactor_open_time_s` later (`contactors_closed` stays 1 during
//!   that delay). `FAULT` is latched for the rest of the run.
//! - (Q3) Discharge and charge current limits from the tables at (SOC, cell temperature),
//!   positive pack amperes. Published always; meaningful while `CLOSED`.
//! - (Q4) Faults: over-current against `(1 + margin)` times the limit for more than
//!   `overcurrent_time_s` (`CLOSED` only, where the limits apply), cell over/under voltage
//!   (`pack_voltage_prev / cells_series`) for more than `cell_voltage_fault_time_s`, cell
//!   over-temperature, insulation (`insulation_resistance < insulation_fault_ohm_per_V *
//!   V_pack`), MCU fault, HV shutdown request. Monitored in `PRECHARGE` and `CLOSED`.
//! - (Q5) Resistance estimate `R = -(V_k - V_(k-1)) / (I_k - I_(k-1))` on current steps larger
//!   than `resistance_estimate_min_current_step_A` between consecutive samples of the delayed
//!   pack current and voltage; initial `Ns / Np * R0(50 %, 25 degC)` (0.1344 ohm).
//!
//! Timing: the state, contactor flag and fault code are state-only outputs. A fault seen in
//! the update of step k (from the pack current and voltage of step k-1, the SOC and temperature
//! at t_k) therefore shows in the outputs of step k+1; the persistence timers count the steps in
//! which the condition held.
//!
//! [`Bms`] is the plain model ([`Bms::outputs`] pure, [`Bms::update`] advances the state,
//! [`Bms::step`] does both); [`BmsComponent`] (module [`component`]) is the registered
//! component `soft_ecus.bms` around it.

// Parameter keys keep the unit suffixes of the reference files (`cell_over_voltage_V`).
#![allow(non_snake_case)]

use plant_core::params::{check_non_negative, check_positive, check_range};
use plant_core::units::ZERO_CELSIUS_K;
use plant_core::{ParamError, Table1D, Table2D};
use serde::Deserialize;

pub mod component;
pub use component::ports::{self, input, output};
pub use component::BmsComponent;

/// Tolerance of the timer comparisons, s (steps of 0.01 s summed in floating point).
const TIME_EPS: f64 = 1e-9;

/// `bms.json` (SPEC 3.10), typed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BmsFile {
    /// Human text (not used).
    #[serde(default)]
    pub description: Option<String>,
    /// State names, must be `["OFF", "PRECHARGE", "CLOSED", "FAULT"]` (Q2).
    pub states: Vec<String>,
    /// Precharge resistor R_pre, ohm (Q1).
    pub precharge_resistance_ohm: f64,
    /// V_bus / V_pack that ends the precharge, in (0, 1] (Q1).
    pub precharge_complete_fraction: f64,
    /// Precharge fault time, s (Q1).
    pub precharge_timeout_s: f64,
    /// Delay from a fault or shutdown request to open main contactors, s (Q2).
    pub contactor_open_time_s: f64,
    /// Discharge current limit (SOC %, cell temperature degC) -> A, positive (Q3).
    pub discharge_current_limit: Table2D,
    /// Charge current limit (SOC %, cell temperature degC) -> A, positive (Q3).
    pub charge_current_limit: Table2D,
    /// How the limit tables were built (not used).
    pub current_limit_design: CurrentLimitDesign,
    /// Over-current fault margin above the limit, fraction (Q4).
    pub overcurrent_margin: f64,
    /// Over-current persistence, s (Q4).
    pub overcurrent_time_s: f64,
    /// Cell over-voltage fault level, V (Q4).
    pub cell_over_voltage_V: f64,
    /// Cell under-voltage fault level, V (Q4).
    pub cell_under_voltage_V: f64,
    /// Persistence of the cell voltage faults, s (Q4).
    pub cell_voltage_fault_time_s: f64,
    /// Cell over-temperature fault level, degC (Q4).
    pub cell_over_temperature_degC: f64,
    /// Insulation fault threshold per volt of pack voltage, ohm/V (Q4).
    pub insulation_fault_ohm_per_V: f64,
    /// Current step between consecutive samples that triggers a resistance estimate, A (Q5).
    pub resistance_estimate_min_current_step_A: f64,
}

/// `bms.current_limit_design` (documentation of how the tables were built; not used).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentLimitDesign {
    /// Human text (not used).
    #[serde(default)]
    pub description: Option<String>,
    /// Design cell voltage at the discharge limit, V (not used).
    pub cell_voltage_min_V: f64,
    /// Design cell voltage at the charge limit, V (not used).
    pub cell_voltage_max_V: f64,
    /// Temperature cap of the discharge limit, degC -> A (not used).
    pub discharge_cap_A: Table1D,
    /// Temperature cap of the charge limit, degC -> A (not used).
    pub charge_cap_A: Table1D,
}

/// What the BMS knows of `ess.json` (view: other fields are ignored).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EssView {
    /// Cells in series Ns.
    pub cells_series: f64,
    /// Cells in parallel Np.
    pub cells_parallel: f64,
    /// Healthy insulation resistance, ohm (information; the live value is an input).
    pub insulation_resistance_ohm: f64,
    /// Cell series resistance R0 (SOC %, cell temperature degC) -> ohm, for the initial
    /// resistance estimate (Q5).
    pub r0: Table2D,
}

/// What the BMS knows of `mcu.json` (view).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct McuView {
    /// DC-link capacitance C charged during the precharge, F (Q1).
    pub dc_link_capacitance_F: f64,
}

/// Parameters of `soft_ecus.bms`: `{"bms": bms.json, "ess": ess.json, "mcu": mcu.json}`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BmsParams {
    /// `bms.json`.
    pub bms: BmsFile,
    /// `ess.json` (view).
    pub ess: EssView,
    /// `mcu.json` (view).
    pub mcu: McuView,
}

/// BMS state (Q2) and fault code (the first cause found), with their bus codes.
pub use plant_core::codes::{BmsFault, BmsState};

/// Inputs of one BMS evaluation (plain API), in bus units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BmsInputs {
    /// State of charge at t_k, %.
    pub soc_pct: f64,
    /// Cell temperature at t_k, K.
    pub cell_temp_k: f64,
    /// Zero-current pack voltage `Ns (OCV - V1 - V2)` at t_k, V (V_pack of Q1, Q4).
    pub ocv_voltage_v: f64,
    /// Pack current of step k-1, A, positive discharging.
    pub pack_current_prev_a: f64,
    /// Pack terminal voltage of step k-1, V.
    pub pack_voltage_prev_v: f64,
    /// Insulation resistance, ohm.
    pub insulation_resistance_ohm: f64,
    /// MCU fault flag (U3).
    pub mcu_fault: bool,
    /// HV shutdown request.
    pub shutdown_request: bool,
}

impl Default for BmsInputs {
    /// A healthy pack at 50 % SOC and 25 degC, 370 V, no current.
    fn default() -> Self {
        BmsInputs {
            soc_pct: 50.0,
            cell_temp_k: 298.15,
            ocv_voltage_v: 370.0,
            pack_current_prev_a: 0.0,
            pack_voltage_prev_v: 370.0,
            insulation_resistance_ohm: 5e6,
            mcu_fault: false,
            shutdown_request: false,
        }
    }
}

/// Outputs of one BMS evaluation (plain API), in bus units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BmsOutputs {
    /// State (Q2).
    pub state: BmsState,
    /// Main contactors closed, including the opening delay after a fault or request.
    pub contactors_closed: bool,
    /// Precharge current `(V_pack - V_bus) / R_pre` while `PRECHARGE`, else 0, A.
    pub precharge_current_a: f64,
    /// Precharge (DC-link) voltage state V_bus, V (held after the precharge).
    pub precharge_voltage_v: f64,
    /// Discharge current limit, A, positive (Q3).
    pub discharge_limit_a: f64,
    /// Charge current limit, A, positive (Q3).
    pub charge_limit_a: f64,
    /// Pack resistance estimate, ohm (Q5).
    pub resistance_estimate_ohm: f64,
    /// Fault code ([`BmsFault`]).
    pub fault: BmsFault,
}

/// The soft BMS: validated parameters and the state of Q1-Q5.
#[derive(Debug, Clone, PartialEq)]
pub struct Bms {
    p: BmsFile,
    cells_series: f64,
    /// Precharge time constant R_pre C, s.
    tau_pre: f64,
    state: BmsState,
    fault: BmsFault,
    /// Precharge (DC-link) voltage V_bus, V.
    v_bus: f64,
    /// Time spent in PRECHARGE, s.
    precharge_time: f64,
    /// Remaining delay until the main contactors open, s (> 0: still closed).
    open_remaining: f64,
    /// Persistence timers, s.
    t_oc_dis: f64,
    t_oc_chg: f64,
    t_ov: f64,
    t_uv: f64,
    /// Resistance estimate, ohm.
    r_est: f64,
    /// Previous (current A, voltage V) sample for Q5, and how many samples were seen.
    last_i: f64,
    last_v: f64,
    samples: u8,
}

impl Bms {
    /// The registered kind of [`BmsComponent`].
    pub const KIND: &'static str = "soft_ecus.bms";

    /// A BMS at t = 0: `PRECHARGE` with V_bus = 0 (Q1), no fault, R_est at its initial value.
    pub fn new(params: BmsParams) -> Result<Self, ParamError> {
        let BmsParams { bms: p, ess, mcu } = params;
        if p.states.len() != BmsState::NAMES.len()
            || p.states.iter().zip(BmsState::NAMES).any(|(a, b)| a != b)
        {
            return Err(ParamError::new(
                "bms.states",
                format!(
                    "must be [\"OFF\", \"PRECHARGE\", \"CLOSED\", \"FAULT\"], found {:?}",
                    p.states
                ),
            ));
        }
        let r_pre = check_positive("bms.precharge_resistance_ohm", p.precharge_resistance_ohm)?;
        check_range(
            "bms.precharge_complete_fraction",
            p.precharge_complete_fraction,
            0.0,
            1.0,
        )?;
        if p.precharge_complete_fraction <= 0.0 {
            return Err(ParamError::new(
                "bms.precharge_complete_fraction",
                "must be positive",
            ));
        }
        check_positive("bms.precharge_timeout_s", p.precharge_timeout_s)?;
        check_non_negative("bms.contactor_open_time_s", p.contactor_open_time_s)?;
        check_non_negative("bms.overcurrent_margin", p.overcurrent_margin)?;
        check_non_negative("bms.overcurrent_time_s", p.overcurrent_time_s)?;
        check_positive("bms.cell_over_voltage_V", p.cell_over_voltage_V)?;
        check_non_negative("bms.cell_under_voltage_V", p.cell_under_voltage_V)?;
        if p.cell_under_voltage_V >= p.cell_over_voltage_V {
            return Err(ParamError::new(
                "bms.cell_under_voltage_V",
                format!(
                    "must be below cell_over_voltage_V ({}), found {}",
                    p.cell_over_voltage_V, p.cell_under_voltage_V
                ),
            ));
        }
        check_non_negative("bms.cell_voltage_fault_time_s", p.cell_voltage_fault_time_s)?;
        plant_core::params::check_finite(
            "bms.cell_over_temperature_degC",
            p.cell_over_temperature_degC,
        )?;
        check_non_negative(
            "bms.insulation_fault_ohm_per_V",
            p.insulation_fault_ohm_per_V,
        )?;
        check_non_negative(
            "bms.resistance_estimate_min_current_step_A",
            p.resistance_estimate_min_current_step_A,
        )?;
        if p.discharge_current_limit.min() < 0.0 {
            return Err(ParamError::new(
                "bms.discharge_current_limit.values",
                "limits must not be negative",
            ));
        }
        if p.charge_current_limit.min() < 0.0 {
            return Err(ParamError::new(
                "bms.charge_current_limit.values",
                "limits must not be negative",
            ));
        }
        let ns = check_positive("ess.cells_series", ess.cells_series)?;
        let np = check_positive("ess.cells_parallel", ess.cells_parallel)?;
        check_non_negative(
            "ess.insulation_resistance_ohm",
            ess.insulation_resistance_ohm,
        )?;
        let c = check_positive("mcu.dc_link_capacitance_F", mcu.dc_link_capacitance_F)?;
        let r_est = ns / np * ess.r0.eval(50.0, 25.0);
        Ok(Bms {
            p,
            cells_series: ns,
            tau_pre: r_pre * c,
            state: BmsState::Precharge,
            fault: BmsFault::None,
            v_bus: 0.0,
            precharge_time: 0.0,
            open_remaining: 0.0,
            t_oc_dis: 0.0,
            t_oc_chg: 0.0,
            t_ov: 0.0,
            t_uv: 0.0,
            r_est,
            last_i: 0.0,
            last_v: 0.0,
            samples: 0,
        })
    }

    /// The `bms.json` parameters.
    pub fn params(&self) -> &BmsFile {
        &self.p
    }

    /// Present state.
    pub fn state(&self) -> BmsState {
        self.state
    }

    /// Present fault (None unless `FAULT`).
    pub fn fault(&self) -> BmsFault {
        self.fault
    }

    /// Precharge (DC-link) voltage state, V.
    pub fn precharge_voltage(&self) -> f64 {
        self.v_bus
    }

    /// Resistance estimate, ohm (Q5).
    pub fn resistance_estimate(&self) -> f64 {
        self.r_est
    }

    /// Main contactors closed (includes the opening delay).
    pub fn contactors_closed(&self) -> bool {
        self.state == BmsState::Closed || self.open_remaining > TIME_EPS
    }

    /// Discharge current limit at `soc_pct` (%) and `cell_temp_k` (K), A (Q3).
    #[inline]
    pub fn discharge_limit(&self, soc_pct: f64, cell_temp_k: f64) -> f64 {
        self.p
            .discharge_current_limit
            .eval(soc_pct, cell_temp_k - ZERO_CELSIUS_K)
    }

    /// Charge current limit at `soc_pct` (%) and `cell_temp_k` (K), A (Q3).
    #[inline]
    pub fn charge_limit(&self, soc_pct: f64, cell_temp_k: f64) -> f64 {
        self.p
            .charge_current_limit
            .eval(soc_pct, cell_temp_k - ZERO_CELSIUS_K)
    }

    /// Outputs for the present state and inputs. Pure.
    pub fn outputs(&self, u: &BmsInputs) -> BmsOutputs {
        let precharge_current_a = if self.state == BmsState::Precharge {
            (u.ocv_voltage_v - self.v_bus) / self.p.precharge_resistance_ohm
        } else {
            0.0
        };
        // Both limit maps at one located point (they usually share the axes).
        let limits = &self.p.discharge_current_limit;
        let at = limits.cell(u.soc_pct, u.cell_temp_k - ZERO_CELSIUS_K);
        BmsOutputs {
            state: self.state,
            contactors_closed: self.contactors_closed(),
            precharge_current_a,
            precharge_voltage_v: self.v_bus,
            discharge_limit_a: at.eval(limits),
            charge_limit_a: at.eval(&self.p.charge_current_limit),
            resistance_estimate_ohm: self.r_est,
            fault: self.fault,
        }
    }

    /// Advances timer `t` by `dt` while `cond` holds (reset otherwise); true once it has held
    /// for more than `limit` seconds.
    #[inline]
    fn persist(t: &mut f64, cond: bool, dt: f64, limit: f64) -> bool {
        if cond {
            *t += dt;
            *t > limit + TIME_EPS
        } else {
            *t = 0.0;
            false
        }
    }

    /// The Q4 fault found with these inputs (advancing the persistence timers), if any.
    fn check_faults(&mut self, dt: f64, u: &BmsInputs, limits: Option<(f64, f64)>) -> BmsFault {
        let p = &self.p;
        let i = u.pack_current_prev_a;
        let closed = self.state == BmsState::Closed;
        let k = 1.0 + p.overcurrent_margin;
        let (dis_lim, chg_lim) = limits.unwrap_or_else(|| {
            (
                self.discharge_limit(u.soc_pct, u.cell_temp_k),
                self.charge_limit(u.soc_pct, u.cell_temp_k),
            )
        });
        let oc_time = p.overcurrent_time_s;
        let v_time = p.cell_voltage_fault_time_s;
        let v_cell = u.pack_voltage_prev_v / self.cells_series;
        let (ov_lvl, uv_lvl) = (p.cell_over_voltage_V, p.cell_under_voltage_V);
        let oc_dis = Self::persist(
            &mut self.t_oc_dis,
            closed && i > 0.0 && i > k * dis_lim,
            dt,
            oc_time,
        );
        let oc_chg = Self::persist(
            &mut self.t_oc_chg,
            closed && i < 0.0 && -i > k * chg_lim,
            dt,
            oc_time,
        );
        let ov = Self::persist(&mut self.t_ov, v_cell > ov_lvl, dt, v_time);
        let uv = Self::persist(&mut self.t_uv, v_cell < uv_lvl, dt, v_time);
        let p = &self.p;
        if oc_dis {
            BmsFault::OverCurrentDischarge
        } else if oc_chg {
            BmsFault::OverCurrentCharge
        } else if ov {
            BmsFault::CellOverVoltage
        } else if uv {
            BmsFault::CellUnderVoltage
        } else if u.cell_temp_k - ZERO_CELSIUS_K > p.cell_over_temperature_degC {
            BmsFault::OverTemperature
        } else if u.insulation_resistance_ohm < p.insulation_fault_ohm_per_V * u.ocv_voltage_v {
            BmsFault::Insulation
        } else if u.mcu_fault {
            BmsFault::McuFault
        } else if u.shutdown_request {
            BmsFault::ShutdownRequest
        } else {
            BmsFault::None
        }
    }

    /// Advances the state over a step of `dt` seconds with the inputs of the step.
    pub fn update(&mut self, dt: f64, u: &BmsInputs) {
        self.update_with_limits(dt, u, None);
    }

    /// [`update`](Bms::update) with the step's published limits `(discharge, charge)` (A)
    /// already known, so that the tables are not read again.
    pub fn update_with_limits(&mut self, dt: f64, u: &BmsInputs, limits: Option<(f64, f64)>) {
        // Q5: resistance estimate from consecutive samples of the delayed current and voltage.
        // The sample of step 0 is the start value of the delayed connections, not a measurement.
        let (i, v) = (u.pack_current_prev_a, u.pack_voltage_prev_v);
        if self.samples >= 2 {
            let di = i - self.last_i;
            if di.abs() > self.p.resistance_estimate_min_current_step_A {
                self.r_est = -(v - self.last_v) / di;
            }
        }
        self.last_i = i;
        self.last_v = v;
        self.samples = self.samples.saturating_add(1);

        match self.state {
            BmsState::Precharge | BmsState::Closed => {
                let fault = self.check_faults(dt, u, limits);
                if fault != BmsFault::None {
                    if self.state == BmsState::Closed {
                        self.open_remaining = self.p.contactor_open_time_s;
                    }
                    self.state = BmsState::Fault;
                    self.fault = fault;
                    return;
                }
                if self.state == BmsState::Precharge {
                    // Q1: exact RC step with V_pack held over the step.
                    let v_pack = u.ocv_voltage_v;
                    self.v_bus = v_pack + (self.v_bus - v_pack) * (-dt / self.tau_pre).exp();
                    self.precharge_time += dt;
                    if self.v_bus >= self.p.precharge_complete_fraction * v_pack {
                        self.state = BmsState::Closed;
                    } else if self.precharge_time >= self.p.precharge_timeout_s - TIME_EPS {
                        self.state = BmsState::Fault;
                        self.fault = BmsFault::PrechargeTimeout;
                    }
                }
            }
            BmsState::Off | BmsState::Fault => {
                self.open_remaining = (self.open_remaining - dt).max(0.0);
            }
        }
    }

    /// One step: the outputs for the present state, then the update over `dt` seconds.
    pub fn step(&mut self, dt: f64, u: &BmsInputs) -> BmsOutputs {
        let y = self.outputs(u);
        self.update_with_limits(dt, u, Some((y.discharge_limit_a, y.charge_limit_a)));
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BMS_JSON: &str = include_str!("../../data/reference/wsu_p2/bms.json");
    const ESS_JSON: &str = include_str!("../../data/reference/wsu_p2/ess.json");
    const MCU_JSON: &str = include_str!("../../data/reference/wsu_p2/mcu.json");
    const DT: f64 = 0.01;

    fn params_value() -> serde_json::Value {
        let f =
            |s: &str| serde_json::from_str::<serde_json::Value>(s).expect("reference file parses");
        serde_json::json!({"bms": f(BMS_JSON), "ess": f(ESS_JSON), "mcu": f(MCU_JSON)})
    }

    fn reference_bms() -> Bms {
        let p: BmsParams = plant_core::params::from_value(&params_value()).expect("schema");
        Bms::new(p).expect("valid")
    }

    /// A BMS taken through the precharge, CLOSED.
    fn closed_bms(u: &BmsInputs) -> Bms {
        let mut b = reference_bms();
        for _ in 0..100 {
            b.step(DT, u);
        }
        assert_eq!(b.state(), BmsState::Closed);
        b
    }

    #[test]
    fn precharge_takes_ln20_rc_then_closed() {
        let mut b = reference_bms();
        let u = BmsInputs::default();
        let mut closed_at = None;
        for k in 0..200 {
            let y = b.step(DT, &u);
            if k == 0 {
                assert_eq!(y.state, BmsState::Precharge);
                assert!((y.precharge_current_a - 370.0 / 200.0).abs() < 1e-12);
                assert!(!y.contactors_closed);
            }
            if y.state == BmsState::Closed {
                closed_at = Some(k);
                assert!(y.contactors_closed);
                assert_eq!(y.precharge_current_a, 0.0);
                assert!(y.precharge_voltage_v >= 0.95 * 370.0);
                break;
            }
            assert_eq!(y.state, BmsState::Precharge);
        }
        // ln(20) * 200 ohm * 1 mF = 0.599 s: the update of step 59 crosses 95 %, CLOSED at step 60.
        assert_eq!(closed_at, Some(60), "CLOSED at step {closed_at:?}");
        assert_eq!(b.fault(), BmsFault::None);
    }

    #[test]
    fn precharge_timeout_faults() {
        // A 2 kohm resistor: tau = 2 s, the precharge would need 6 s > the 3 s timeout.
        let mut v = params_value();
        v["bms"]["precharge_resistance_ohm"] = serde_json::json!(2000.0);
        let mut b = Bms::new(plant_core::params::from_value(&v).expect("schema")).expect("valid");
        let u = BmsInputs::default();
        let mut k_fault = None;
        for k in 0..400 {
            b.step(DT, &u);
            if b.state() == BmsState::Fault {
                k_fault = Some(k);
                break;
            }
        }
        // 300 updates (steps 0..=299) = 3 s.
        assert_eq!(k_fault, Some(299));
        assert_eq!(b.fault(), BmsFault::PrechargeTimeout);
        assert!(!b.contactors_closed());
        assert_eq!(b.outputs(&u).precharge_current_a, 0.0);
    }

    #[test]
    fn limits_at_mid_soc() {
        let b = reference_bms();
        let y = b.outputs(&BmsInputs::default());
        assert!(
            (y.discharge_limit_a - 300.0).abs() < 1.0,
            "{}",
            y.discharge_limit_a
        );
        assert!(
            (y.charge_limit_a - 150.0).abs() < 1.0,
            "{}",
            y.charge_limit_a
        );
        assert!((b.charge_limit(90.0, 298.15) - 39.0).abs() < 0.5);
        assert_eq!(b.charge_limit(97.0, 298.15), 0.0);
        assert!(
            (y.resistance_estimate_ohm - 0.1344).abs() < 1e-9,
            "{}",
            y.resistance_estimate_ohm
        );
    }

    #[test]
    fn over_current_after_one_second_then_contactors_open_after_delay() {
        let mut u = BmsInputs::default();
        let mut b = closed_bms(&u);
        // 340 A > 1.1 * 300 A.
        u.pack_current_prev_a = 340.0;
        let mut k_fault = None;
        for k in 0..200 {
            b.step(DT, &u);
            if b.state() != BmsState::Closed {
                k_fault = Some(k);
                break;
            }
        }
        // Held in updates 0..=100: 101 steps = 1.01 s > 1 s.
        assert_eq!(k_fault, Some(100));
        assert_eq!(b.state(), BmsState::Fault);
        assert_eq!(b.fault(), BmsFault::OverCurrentDischarge);
        // MCU disabled at once (state != CLOSED), contactors still closed for 0.1 s.
        u.pack_current_prev_a = 0.0;
        let mut closed_steps = 0;
        for _ in 0..50 {
            let y = b.step(DT, &u);
            assert_eq!(y.state, BmsState::Fault);
            assert_eq!(y.fault.code(), 2.0);
            if y.contactors_closed {
                closed_steps += 1;
            }
        }
        assert_eq!(closed_steps, 10);

        // 320 A is within the 10 % margin: no fault.
        let mut u = BmsInputs::default();
        let mut b = closed_bms(&u);
        u.pack_current_prev_a = 320.0;
        for _ in 0..500 {
            b.step(DT, &u);
        }
        assert_eq!(b.state(), BmsState::Closed);
        // An interruption resets the persistence.
        u.pack_current_prev_a = -170.0; // > 1.1 * 150 A charging
        for k in 0..300 {
            if k % 90 == 89 {
                u.pack_current_prev_a = 0.0;
            } else {
                u.pack_current_prev_a = -170.0;
            }
            b.step(DT, &u);
        }
        assert_eq!(b.state(), BmsState::Closed);
        u.pack_current_prev_a = -170.0;
        for _ in 0..101 {
            b.step(DT, &u);
        }
        assert_eq!(b.fault(), BmsFault::OverCurrentCharge);
    }

    #[test]
    fn insulation_fault() {
        let mut u = BmsInputs::default();
        let mut b = closed_bms(&u);
        // 500 ohm/V * 370 V = 185 kohm.
        u.insulation_resistance_ohm = 190e3;
        b.step(DT, &u);
        assert_eq!(b.state(), BmsState::Closed);
        u.insulation_resistance_ohm = 180e3;
        b.step(DT, &u);
        assert_eq!(b.state(), BmsState::Fault);
        assert_eq!(b.fault(), BmsFault::Insulation);
        // Latched even when the insulation recovers.
        u.insulation_resistance_ohm = 5e6;
        for _ in 0..100 {
            b.step(DT, &u);
        }
        assert_eq!(b.state(), BmsState::Fault);
        assert!(!b.contactors_closed());
    }

    #[test]
    fn under_voltage_needs_persistence() {
        let mut u = BmsInputs::default();
        let mut b = closed_bms(&u);
        // 96 * 2.79 V = 267.8 V < 96 * 2.8 V.
        u.pack_voltage_prev_v = 96.0 * 2.79;
        for _ in 0..10 {
            b.step(DT, &u);
        }
        assert_eq!(b.state(), BmsState::Closed, "0.10 s is not more than 0.1 s");
        u.pack_voltage_prev_v = 370.0;
        b.step(DT, &u);
        u.pack_voltage_prev_v = 96.0 * 2.79;
        for _ in 0..10 {
            b.step(DT, &u);
        }
        assert_eq!(b.state(), BmsState::Closed, "persistence restarted");
        b.step(DT, &u);
        assert_eq!(b.state(), BmsState::Fault);
        assert_eq!(b.fault(), BmsFault::CellUnderVoltage);
    }

    #[test]
    fn other_faults() {
        let base = BmsInputs::default();
        let cases: [(BmsInputs, BmsFault); 4] = [
            (
                BmsInputs {
                    cell_temp_k: ZERO_CELSIUS_K + 61.0,
                    ..base
                },
                BmsFault::OverTemperature,
            ),
            (
                BmsInputs {
                    mcu_fault: true,
                    ..base
                },
                BmsFault::McuFault,
            ),
            (
                BmsInputs {
                    shutdown_request: true,
                    ..base
                },
                BmsFault::ShutdownRequest,
            ),
            (
                BmsInputs {
                    pack_voltage_prev_v: 96.0 * 4.26,
                    ..base
                },
                BmsFault::CellOverVoltage,
            ),
        ];
        for (u, f) in cases {
            let mut b = closed_bms(&base);
            for _ in 0..20 {
                b.step(DT, &u);
            }
            assert_eq!(b.fault(), f);
            assert_eq!(b.state(), BmsState::Fault);
        }
    }

    #[test]
    fn resistance_estimate_on_current_steps() {
        let mut u = BmsInputs::default();
        let mut b = closed_bms(&u);
        u.pack_current_prev_a = 10.0;
        u.pack_voltage_prev_v = 369.0;
        b.step(DT, &u);
        assert!(
            (b.resistance_estimate() - 0.1344).abs() < 1e-12,
            "10 A step: held"
        );
        u.pack_current_prev_a = 110.0;
        u.pack_voltage_prev_v = 369.0 - 100.0 * 0.15;
        b.step(DT, &u);
        assert!(
            (b.resistance_estimate() - 0.15).abs() < 1e-9,
            "{}",
            b.resistance_estimate()
        );
    }

    #[test]
    fn rejects_bad_parameters() {
        let mut v = params_value();
        v["bms"]["states"] = serde_json::json!(["OFF", "PRE", "CLOSED", "FAULT"]);
        let p: BmsParams = plant_core::params::from_value(&v).expect("schema");
        assert_eq!(Bms::new(p).expect_err("bad states").path, "bms.states");
        let mut v = params_value();
        v["bms"]["extra_s"] = serde_json::json!(1.0);
        let e = plant_core::params::from_value::<BmsParams>(&v).expect_err("unknown field");
        assert!(e.message.contains("extra_s"), "{e}");
        let mut v = params_value();
        v["mcu"]["dc_link_capacitance_F"] = serde_json::json!(-1.0);
        let p: BmsParams = plant_core::params::from_value(&v).expect("schema");
        assert_eq!(
            Bms::new(p).expect_err("negative C").path,
            "mcu.dc_link_capacitance_F"
        );
    }
}
