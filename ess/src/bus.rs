//! The HV bus junction (`ess.hv_bus`) and the accessory load (`ess.accessory`, A1); their
//! components wrap them in [`component`].
//!
//! Sign convention: currents in A, positive = drawn from the pack (discharge); voltages in V.

use plant_core::ParamError;
use serde::{Deserialize, Serialize};

use plant_core::codes::BmsState;

use crate::params::AccessoryParams;

pub mod component;

/// Connection state of the bus as seen by the junction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusState {
    /// Main contactors closed (`bms_state == 2` or `contactors_closed`, which includes the
    /// BMS opening delay): `I = mcu + accessory + extra`, `V_bus = V_pack`.
    Closed,
    /// Precharge (`bms_state == 1`, main contactors open): `I = precharge current`,
    /// `V_bus = precharge voltage`.
    Precharge,
    /// Open (OFF, FAULT after the delay): `I = 0`, `V_bus = 0`.
    Open,
}

/// The HV bus junction: routes the loads to the pack and the pack voltage to the loads
/// according to the contactor state. Stateless.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HvBus;

/// The currents the bus routes to the pack, A (+ drawn from the pack).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BusLoads {
    /// Precharge current drawn while the main contactors are open, A.
    pub precharge_current_a: f64,
    /// Inverter DC current, A.
    pub mcu_a: f64,
    /// Accessory (DC-DC) current, A.
    pub accessory_a: f64,
    /// Extra bus load current, A.
    pub extra_a: f64,
}

impl HvBus {
    /// The registered component kind of the junction.
    pub const KIND: &'static str = "ess.hv_bus";

    /// The bus state from the BMS state index and the main-contactor flag.
    #[inline]
    pub fn state(bms_state: f64, contactors_closed: bool) -> BusState {
        if contactors_closed {
            return BusState::Closed;
        }
        match BmsState::from_code(bms_state) {
            Some(BmsState::Closed) => BusState::Closed,
            Some(BmsState::Precharge) => BusState::Precharge,
            _ => BusState::Open,
        }
    }

    /// Pack current, A (+ discharge): the sum of the loads when closed, the precharge
    /// current in precharge, 0 when open.
    #[inline]
    pub fn pack_current(state: BusState, loads: &BusLoads) -> f64 {
        match state {
            BusState::Closed => loads.mcu_a + loads.accessory_a + loads.extra_a,
            BusState::Precharge => loads.precharge_current_a,
            BusState::Open => 0.0,
        }
    }

    /// Current drawn by a power `p_w` at bus voltage `v`, A (0 at or below 1 V).
    #[inline]
    pub fn power_current(p_w: f64, v: f64) -> f64 {
        if v > 1.0 {
            p_w / v
        } else {
            0.0
        }
    }

    /// Bus voltage, V: the pack voltage when closed, the precharge (DC-link) voltage in
    /// precharge, 0 when open.
    #[inline]
    pub fn bus_voltage(state: BusState, precharge_voltage_v: f64, pack_voltage_v: f64) -> f64 {
        match state {
            BusState::Closed => pack_voltage_v,
            BusState::Precharge => precharge_voltage_v,
            BusState::Open => 0.0,
        }
    }
}

/// Parameters of `ess.hv_bus`: none (an optional `description` is accepted).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HvBusParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

/// The HV accessory load (A1): `hv_current_A` while enabled, plus `ext.extra_power_W / V_bus`
/// while enabled and `V_bus > 1 V`. Stateless.
#[derive(Debug, Clone, PartialEq)]
pub struct Accessory {
    hv_current_a: f64,
    extra_power_w: f64,
}

/// Bus voltage below which the extra power load draws nothing, V.
pub const ACCESSORY_MIN_BUS_V: f64 = 1.0;

impl Accessory {
    /// The registered component kind of the accessory load.
    pub const KIND: &'static str = "ess.accessory";

    /// An accessory load from validated parameters.
    pub fn new(p: &AccessoryParams) -> Result<Self, ParamError> {
        p.validate()?;
        Ok(Accessory {
            hv_current_a: p.hv_current_a,
            extra_power_w: p.ext.extra_power_w,
        })
    }

    /// From the JSON of `accessories.json` (+ `ext`).
    pub fn from_json(value: &serde_json::Value) -> Result<Self, ParamError> {
        Self::new(&plant_core::params::from_value(value)?)
    }

    /// Current drawn from the HV bus, A (+ drawn): `enabled * (hv_current_A + P_extra / V_bus)`
    /// (the power term only above 1 V).
    #[inline]
    pub fn current(&self, enabled: bool, bus_voltage_v: f64) -> f64 {
        if !enabled {
            return 0.0;
        }
        let extra = if bus_voltage_v > ACCESSORY_MIN_BUS_V {
            self.extra_power_w / bus_voltage_v
        } else {
            0.0
        };
        self.hv_current_a + extra
    }

    /// Nominal HV current, A.
    pub fn hv_current_a(&self) -> f64 {
        self.hv_current_a
    }

    /// Extra bus power, W.
    pub fn extra_power_w(&self) -> f64 {
        self.extra_power_w
    }
}
