//! `soft_ecus.mcu` as a [`Component`]: the ports and [`McuComponent`], a thin wrapper that
//! reads the ports into [`McuInputs`] and writes [`McuOutput`](super::McuOutput) back (the
//! model is [`Mcu`]).

use plant_core::{BuildCtx, Component, Inputs, Outputs, ParamError, StepCtx};

use super::{Mcu, McuInputs};
use crate::flag;

/// The ports of `soft_ecus.mcu`: the typed handles (`input::torque_request`,
/// `output::torque_cmd`) a builder wires and their declarations.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// Torque request, Nm, positive motoring.
            torque_request: Torque = 0.0;
            /// Shaft speed, rad/s.
            speed: AngularVelocity = 0.0;
            /// DC voltage, V (previous step's bus voltage in the vehicle: delay 1).
            dc_voltage: Voltage = 0.0;
            /// Winding temperature, K.
            motor_temp: Temperature = 338.15;
            /// Inverter enable, 0/1 (unconnected: 1).
            enable: Flag = 1.0, optional;
        }
        outputs {
            /// Delivered torque command, Nm, positive motoring.
            torque_cmd: Torque = 0.0 => [torque_request, speed, dc_voltage, motor_temp, enable];
            /// Latched fault, 0/1 (state only).
            fault: Flag = 0.0 => [];
            /// Over-voltage warning, 0/1.
            ov_warning: Flag = 0.0 => [dc_voltage];
            /// Over-voltage severe warning, 0/1.
            ov_severe: Flag = 0.0 => [dc_voltage];
            /// HV shutdown request to the BMS, 0/1 (= latched fault, state only).
            shutdown_request: Flag = 0.0 => [];
        }
    }
}
use ports::{input, output};

/// `soft_ecus.mcu` as a [`Component`]: the model and nothing else.
#[derive(Debug, Clone)]
pub struct McuComponent {
    /// The plain controller the component steps.
    pub mcu: Mcu,
}

impl McuComponent {
    /// The registered kind ([`Mcu::KIND`]).
    pub const KIND: &'static str = Mcu::KIND;
}

#[inline]
fn read(u: &plant_core::FixedInputs<'_, { input::COUNT }>) -> McuInputs {
    McuInputs {
        torque_request: u.get(input::torque_request),
        speed: u.get(input::speed),
        dc_voltage: u.get(input::dc_voltage),
        motor_temp: u.get(input::motor_temp),
        enable: u.flag(input::enable),
    }
}

impl Component for McuComponent {
    plant_core::component_basics!();
    fn outputs(&self, ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let o = self.mcu.evaluate(ctx.dt, &read(&u));
        y.set(output::torque_cmd, o.torque_cmd);
        y.set(output::fault, flag(o.fault));
        y.set(output::ov_warning, flag(o.ov_warning));
        y.set(output::ov_severe, flag(o.ov_severe));
        y.set(output::shutdown_request, flag(o.shutdown_request));
    }
    fn state_outputs(&self, _ctx: &StepCtx, _u: Inputs<'_>, y: Outputs<'_>) {
        let mut y = y.fixed::<{ output::COUNT }>();
        // The latched fault alone (the schedule asks for it before the command is known).
        let faulted = self.mcu.is_faulted();
        y.set(output::fault, flag(faulted));
        y.set(output::shutdown_request, flag(faulted));
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.mcu.step(ctx.dt, &read(&u));
    }
    fn update_with_outputs(&mut self, _ctx: &StepCtx, u: Inputs<'_>, y: &[f64]) {
        let u = u.fixed::<{ input::COUNT }>();
        let y = plant_core::fixed_outputs::<{ output::COUNT }>(y);
        // The step's command is an output already: latch the faults and keep the command
        // (the start of the next ramp) without evaluating the torque curves again.
        self.mcu.commit(&read(&u), y[output::torque_cmd.index()]);
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(McuComponent {
        mcu: Mcu::from_json(params)?,
    }))
}

plant_core::register_component!(
    McuComponent::KIND,
    "Motor controller: torque saturation at the machine curves, voltage / speed / temperature protections, optional torque ramp",
    build
);

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use plant_core::units::{RPM_PER_RAD_S, ZERO_CELSIUS_K};
    use serde_json::{json, Value};

    fn params() -> Value {
        json!({
            "mcu": serde_json::from_str::<Value>(include_str!("../../../data/reference/wsu_p2/mcu.json")).unwrap(),
            "emachine": serde_json::from_str::<Value>(include_str!("../../../data/reference/wsu_p2/emachine.json")).unwrap(),
        })
    }
    fn rad(rpm: f64) -> f64 {
        rpm / RPM_PER_RAD_S
    }
    fn k(c: f64) -> f64 {
        c + ZERO_CELSIUS_K
    }

    #[test]
    fn registered_with_contract_ports() {
        let kind = plant_core::find_kind(McuComponent::KIND).unwrap();
        let c = (kind.build)(
            &BuildCtx {
                id: "mcu",
                dt: 0.01,
            },
            &params(),
        )
        .unwrap();
        let names: Vec<_> = c
            .output_ports()
            .iter()
            .map(|p| p.name.to_string())
            .collect();
        assert_eq!(
            names,
            [
                "torque_cmd",
                "fault",
                "ov_warning",
                "ov_severe",
                "shutdown_request"
            ]
        );
        let ins: Vec<_> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
        assert_eq!(
            ins,
            [
                "torque_request",
                "speed",
                "dc_voltage",
                "motor_temp",
                "enable"
            ]
        );
        assert!(c.input_ports()[4].optional && c.input_ports()[4].start == 1.0);
        assert_eq!(c.output_ports()[0].feedthrough, vec![0, 1, 2, 3, 4]);
        assert!(c.output_ports()[1].feedthrough.is_empty());
        assert_eq!(c.output_ports()[2].feedthrough, vec![2]);
    }

    #[test]
    fn slew_ramp_uses_the_step_of_the_context() {
        let mut p = params();
        p["ext"] = json!({"torque_slew_Nm_per_s": 1500.0});
        let mut c: Box<dyn Component> = Box::new(McuComponent {
            mcu: Mcu::from_json(&p).unwrap(),
        });
        let ctx = StepCtx {
            t: 0.0,
            dt: 0.02,
            step: 0,
        };
        let u = [100.0, rad(2000.0), 360.0, k(65.0), 1.0];
        let mut y = [0.0; output::COUNT];
        c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
        assert!((y[output::torque_cmd.index()] - 30.0).abs() < 1e-9);
        c.update(&ctx, Inputs::new(&u));
        c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
        assert!((y[output::torque_cmd.index()] - 60.0).abs() < 1e-9);
    }
}
