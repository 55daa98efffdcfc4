//! The `ess.hv_bus` and `ess.accessory` components: ports and [`Component`] impls, thin
//! wrappers over [`HvBus`] and [`Accessory`].

use plant_core::{Component, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx};

use super::{Accessory, BusLoads, BusState, HvBus, HvBusParams};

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
        HvBus::KIND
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
        let loads = BusLoads {
            precharge_current_a: u.get(i::precharge_current),
            mcu_a: mcu,
            accessory_a: u.get(i::accessory_current),
            extra_a: u.get(i::extra_current),
        };
        let current = HvBus::pack_current(s, &loads);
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
    HvBus::KIND,
    "HV bus junction: pack current and bus voltage from the contactor state (B8, Q1)",
    build_hv_bus
);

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
        Accessory::KIND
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
    Accessory::KIND,
    "HV accessory load (A1): nominal DC-DC current plus an optional extra bus power",
    build_accessory
);
