//! The HV bus junction (`ess.hv_bus`) and the accessory load (`ess.accessory`, A1).
//!
//! Sign convention: currents in A, positive = drawn from the pack (discharge); voltages in V.

use plant_core::{Component, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx};
use serde::Deserialize;

use crate::params::AccessoryParams;

/// BMS state index of `PRECHARGE` (SPEC Q2).
pub const BMS_PRECHARGE: f64 = 1.0;
/// BMS state index of `CLOSED` (SPEC Q2).
pub const BMS_CLOSED: f64 = 2.0;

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

impl HvBus {
    /// The bus state from the BMS state index and the main-contactor flag.
    #[inline]
    pub fn state(bms_state: f64, contactors_closed: bool) -> BusState {
        if contactors_closed || (bms_state - BMS_CLOSED).abs() < 0.5 {
            BusState::Closed
        } else if (bms_state - BMS_PRECHARGE).abs() < 0.5 {
            BusState::Precharge
        } else {
            BusState::Open
        }
    }

    /// Pack current, A (+ discharge): the sum of the loads when closed, the precharge
    /// current in precharge, 0 when open.
    #[inline]
    pub fn pack_current(
        state: BusState,
        precharge_current_a: f64,
        mcu_a: f64,
        accessory_a: f64,
        extra_a: f64,
    ) -> f64 {
        match state {
            BusState::Closed => mcu_a + accessory_a + extra_a,
            BusState::Precharge => precharge_current_a,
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

mod bus_ports {
    plant_core::ports! {
        inputs {
            /// BMS state index (0 OFF, 1 PRECHARGE, 2 CLOSED, 3 FAULT).
            bms_state: Index = 1.0;
            /// Main contactors closed (includes the BMS opening delay), 0/1.
            contactors_closed: Flag = 0.0;
            /// Precharge current drawn from the pack, A (+ discharge).
            precharge_current: Current = 0.0;
            /// DC-link voltage during precharge, V.
            precharge_voltage: Voltage = 0.0;
            /// Pack terminal voltage, V.
            pack_voltage: Voltage = 0.0;
            /// Inverter DC current, A (+ drawn from the bus); leave unconnected when the
            /// inverter is connected by its DC power instead.
            mcu_current: Current = 0.0, optional;
            /// Inverter DC power, W (+ drawn from the bus): drawn as `P / V_bus` (U2). Lets the
            /// e-machine stay outside the pack-current loop, whose only members are then the
            /// pack, this junction and the accessories.
            mcu_power: Power = 0.0, optional;
            /// Accessory (DC-DC) current, A (+ drawn from the bus).
            accessory_current: Current = 0.0;
            /// Extra bus load current, A (+ drawn from the bus).
            extra_current: Current = 0.0, optional;
        }
        outputs {
            /// Pack current, A (+ discharge).
            pack_current: Current = 0.0 => [bms_state, contactors_closed, precharge_current, precharge_voltage, pack_voltage, mcu_current, mcu_power, accessory_current, extra_current];
            /// Bus voltage, V.
            bus_voltage: Voltage = 0.0 => [contactors_closed, bms_state, pack_voltage, precharge_voltage];
            /// Inverter DC current, A (+ drawn from the bus): `mcu_current + mcu_power / V_bus`
            /// (the power term only above 1 V).
            mcu_dc_current: Current = 0.0 => [contactors_closed, bms_state, pack_voltage, precharge_voltage, mcu_current, mcu_power];
        }
    }
}

impl Component for HvBus {
    fn kind(&self) -> &'static str {
        "ess.hv_bus"
    }
    fn input_ports(&self) -> Vec<InputPort> {
        bus_ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        bus_ports::output_ports()
    }
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        use bus_ports::{input as i, output as o};
        let u = u.fixed::<{ i::COUNT }>();
        let mut y = y.fixed::<{ o::COUNT }>();
        let s = HvBus::state(u.get(i::bms_state), u.flag(i::contactors_closed));
        let v_bus = HvBus::bus_voltage(s, u.get(i::precharge_voltage), u.get(i::pack_voltage));
        let mcu = match s {
            BusState::Closed => {
                u.get(i::mcu_current) + HvBus::power_current(u.get(i::mcu_power), v_bus)
            }
            _ => 0.0,
        };
        let current = HvBus::pack_current(
            s,
            u.get(i::precharge_current),
            mcu,
            u.get(i::accessory_current),
            u.get(i::extra_current),
        );
        y.set(o::pack_current, current);
        y.set(o::bus_voltage, v_bus);
        y.set(o::mcu_dc_current, mcu);
    }
    fn update(&mut self, _ctx: &StepCtx, _u: Inputs<'_>) {}
    fn stateless(&self) -> bool {
        true
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(*self)
    }
}

/// Parameters of `ess.hv_bus`: none (an optional `description` is accepted).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HvBusParams {
    /// Human text (not used).
    #[serde(default)]
    pub description: Option<String>,
}

fn build_hv_bus(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    if !params.is_null() {
        let _: HvBusParams = plant_core::params::from_value(params)?;
    }
    Ok(Box::new(HvBus))
}

plant_core::register_component!(
    "ess.hv_bus",
    "HV bus junction: pack current and bus voltage from the contactor state (B8, Q1)",
    build_hv_bus
);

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

mod acc_ports {
    plant_core::ports! {
        inputs {
            /// Load enabled (main contactors closed), 0/1.
            enabled: Flag = 0.0;
            /// Bus voltage, V (for the extra power load).
            bus_voltage: Voltage = 0.0, optional;
        }
        outputs {
            /// Current drawn from the HV bus, A (+ drawn).
            current: Current = 0.0 => [enabled, bus_voltage];
        }
    }
}

impl Component for Accessory {
    fn kind(&self) -> &'static str {
        "ess.accessory"
    }
    fn input_ports(&self) -> Vec<InputPort> {
        acc_ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        let mut ports = acc_ports::output_ports();
        if self.extra_power_w == 0.0 {
            // A constant current does not depend on the bus voltage: declaring no such
            // feedthrough keeps the accessory out of the pack-bus algebraic loop.
            ports[acc_ports::output::current.index()]
                .feedthrough
                .retain(|&i| i != acc_ports::input::bus_voltage.index());
        }
        ports
    }
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ acc_ports::input::COUNT }>();
        let mut y = y.fixed::<{ acc_ports::output::COUNT }>();
        let c = self.current(
            u.flag(acc_ports::input::enabled),
            u.get(acc_ports::input::bus_voltage),
        );
        y.set(acc_ports::output::current, c);
    }
    fn update(&mut self, _ctx: &StepCtx, _u: Inputs<'_>) {}
    fn stateless(&self) -> bool {
        true
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build_accessory(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(Accessory::from_json(params)?))
}

plant_core::register_component!(
    "ess.accessory",
    "HV accessory load (A1): nominal DC-DC current plus an optional extra bus power",
    build_accessory
);
