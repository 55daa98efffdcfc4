//! `soft_ecus.vcu` as a [`Component`]: the ports and [`VcuComponent`], a thin stateless
//! wrapper that reads the ports into [`VcuInputs`] and writes
//! [`VcuOutput`](super::VcuOutput) back (the model is [`Vcu`]).

use plant_core::codes::BmsState;
use plant_core::{BuildCtx, Component, Inputs, Outputs, ParamError, StepCtx};

use super::{Vcu, VcuInputs, VcuParams};

/// The ports of `soft_ecus.vcu`: the typed handles (`input::accel_pedal`,
/// `output::motor_torque_cmd`) a builder wires and their declarations.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// Accelerator pedal, %.
            accel_pedal: Percent = 0.0;
            /// Brake pedal, %.
            brake_pedal: Percent = 0.0;
            /// Motor shaft speed, rad/s.
            motor_speed: AngularVelocity = 0.0;
            /// Motoring torque limit of the machine, Nm (>= 0).
            motor_torque_max: Torque = 0.0;
            /// Generating torque limit of the machine, Nm (<= 0).
            motor_torque_min: Torque = 0.0;
            /// BMS discharge current limit, A.
            discharge_limit: Current = 0.0;
            /// BMS charge current limit, A.
            charge_limit: Current = 0.0;
            /// Bus voltage of the previous step, V.
            bus_voltage_prev: Voltage = 0.0;
            /// BMS state code ([`BmsState`]; unconnected: CLOSED).
            bms_state: Index = 2.0, optional;
        }
        outputs {
            /// Motor torque command, Nm.
            motor_torque_cmd: Torque = 0.0 => [accel_pedal, brake_pedal, motor_speed, motor_torque_max, motor_torque_min, discharge_limit, charge_limit, bus_voltage_prev, bms_state];
            /// Friction brake torque at the wheels, Nm.
            brake_torque: Torque = 0.0 => [accel_pedal, brake_pedal, motor_speed, motor_torque_max, motor_torque_min, discharge_limit, charge_limit, bus_voltage_prev, bms_state];
        }
    }
}
use ports::{input, output};

/// `soft_ecus.vcu` as a [`Component`]: the model and nothing else.
#[derive(Debug, Clone)]
pub struct VcuComponent {
    /// The plain controller the component evaluates.
    pub vcu: Vcu,
}

impl VcuComponent {
    /// The registered kind ([`Vcu::KIND`]).
    pub const KIND: &'static str = Vcu::KIND;
}

impl Component for VcuComponent {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let o = self.vcu.decide(&VcuInputs {
            accel_pedal_pct: u.get(input::accel_pedal),
            brake_pedal_pct: u.get(input::brake_pedal),
            motor_speed_rad_s: u.get(input::motor_speed),
            motor_torque_max_nm: u.get(input::motor_torque_max),
            motor_torque_min_nm: u.get(input::motor_torque_min),
            discharge_limit_a: u.get(input::discharge_limit),
            charge_limit_a: u.get(input::charge_limit),
            bus_voltage_prev_v: u.get(input::bus_voltage_prev),
            closed: BmsState::from_code(u.get(input::bms_state)) == Some(BmsState::Closed),
        });
        y.set(output::motor_torque_cmd, o.motor_torque_cmd);
        y.set(output::brake_torque, o.brake_torque);
    }
    fn update(&mut self, _ctx: &StepCtx, _u: Inputs<'_>) {}
    fn stateless(&self) -> bool {
        true
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p: VcuParams = plant_core::params::from_value(params)?;
    Ok(Box::new(VcuComponent { vcu: Vcu::new(p)? }))
}

plant_core::register_component!(
    VcuComponent::KIND,
    "Simple BEV supervisory controller: pedal to motor torque within machine and battery limits, regenerative braking first, friction for the rest",
    build
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn component_contract() {
        let kind = plant_core::find_kind(VcuComponent::KIND).expect("registered");
        let params = serde_json::json!({
            "total_ratio": 10.0,
            "brake_torque_max_Nm": 4000.0,
            "regen_fade_start_rpm": 100.0,
            "regen_fade_end_rpm": 500.0,
            "min_speed_for_power_limit_rad_s": 10.0,
        });
        let c = (kind.build)(
            &BuildCtx {
                id: "vcu",
                dt: 0.01,
            },
            &params,
        )
        .expect("builds");
        assert!(c.stateless());
        let ins: Vec<_> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
        assert_eq!(
            ins,
            [
                "accel_pedal",
                "brake_pedal",
                "motor_speed",
                "motor_torque_max",
                "motor_torque_min",
                "discharge_limit",
                "charge_limit",
                "bus_voltage_prev",
                "bms_state"
            ]
        );
        let outs: Vec<_> = c
            .output_ports()
            .iter()
            .map(|p| p.name.to_string())
            .collect();
        assert_eq!(outs, ["motor_torque_cmd", "brake_torque"]);
        let plain =
            Vcu::new(plant_core::params::from_value(&params).expect("schema")).expect("valid");
        let u = [
            80.0,
            10.0,
            100.0,
            250.0,
            -250.0,
            1e4,
            1e4,
            360.0,
            BmsState::Closed.code(),
        ];
        let mut y = [0.0; output::COUNT];
        let ctx = StepCtx {
            t: 0.0,
            dt: 0.01,
            step: 0,
        };
        c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
        let o = plain.decide(&VcuInputs {
            accel_pedal_pct: 80.0,
            brake_pedal_pct: 10.0,
            ..crate::vcu::tests::at_speed()
        });
        assert_eq!(y, [o.motor_torque_cmd, o.brake_torque]);
    }
}
