//! `emachine.map` as a [`Component`]: a thin wrapper around the model [`EMachine`].

use plant_core::{
    BuildCtx, Component, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx,
};

use crate::EMachine;

/// Port declarations of `emachine.map`.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// Torque command, Nm, positive motoring.
            torque_cmd: Torque = 0.0;
            /// Shaft speed, rad/s.
            speed: AngularVelocity = 0.0;
            /// Bus voltage of this step, V, for the DC current (U2). Optional: a vehicle that
            /// feeds `dc_power` to the bus junction leaves it unconnected (dc_current then 0).
            dc_voltage: Voltage = 0.0, optional;
            /// DC voltage for the torque curves (M1), V (previous step's bus voltage in the vehicle).
            dc_voltage_limit: Voltage = 0.0;
        }
        outputs {
            /// Delivered torque, Nm, positive motoring (M1).
            torque: Torque = 0.0 => [torque_cmd, speed, dc_voltage_limit];
            /// DC power, W, positive drawn from the bus (U1).
            dc_power: Power = 0.0 => [torque_cmd, speed, dc_voltage_limit];
            /// DC current, A, positive drawn from the bus (U2); 0 below 1 V.
            dc_current: Current = 0.0 => [torque_cmd, speed, dc_voltage, dc_voltage_limit];
            /// Winding temperature, K (M5 state).
            motor_temp: Temperature = 338.15 => [];
            /// Machine loss P_elec - P_mech, W, >= 0 (heat of M5).
            machine_loss: Power = 0.0 => [torque_cmd, speed, dc_voltage_limit];
            /// Inverter loss P_dc - P_elec, W, >= 0.
            inverter_loss: Power = 0.0 => [torque_cmd, speed, dc_voltage_limit];
            /// Upper torque limit, Nm (M1).
            torque_max: Torque = 0.0 => [speed, dc_voltage_limit];
            /// Lower torque limit, Nm (M1), <= 0.
            torque_min: Torque = 0.0 => [speed, dc_voltage_limit];
        }
    }
}
use ports::{input, output};

/// `emachine.map` as a [`Component`]: the model and nothing else.
#[derive(Debug, Clone)]
pub struct EMachineComponent {
    /// The plain model the component steps.
    pub machine: EMachine,
}

impl EMachineComponent {
    /// The registered kind.
    pub const KIND: &'static str = "emachine.map";
}

impl Component for EMachineComponent {
    fn kind(&self) -> &'static str {
        Self::KIND
    }
    fn input_ports(&self) -> Vec<InputPort> {
        ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        let mut v = ports::output_ports();
        v[output::motor_temp.index()].start = self.machine.coolant_temp();
        v
    }
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let op = self.machine.operate(
            u.get(input::torque_cmd),
            u.get(input::speed),
            u.get(input::dc_voltage_limit),
        );
        y.set(output::torque, op.torque);
        y.set(output::dc_power, op.dc_power);
        y.set(
            output::dc_current,
            EMachine::dc_current(op.dc_power, u.get(input::dc_voltage)),
        );
        y.set(output::motor_temp, self.machine.winding_temp());
        y.set(output::machine_loss, op.machine_loss);
        y.set(output::inverter_loss, op.inverter_loss);
        y.set(output::torque_max, op.torque_max);
        y.set(output::torque_min, op.torque_min);
    }
    fn state_outputs(&self, _ctx: &StepCtx, _u: Inputs<'_>, y: Outputs<'_>) {
        let mut y = y.fixed::<{ output::COUNT }>();
        y.set(output::motor_temp, self.machine.winding_temp());
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.machine.step(
            ctx.dt,
            u.get(input::torque_cmd),
            u.get(input::speed),
            u.get(input::dc_voltage_limit),
        );
    }
    fn update_with_outputs(&mut self, ctx: &StepCtx, _u: Inputs<'_>, y: &[f64]) {
        let y = plant_core::fixed_outputs::<{ output::COUNT }>(y);
        // The machine loss of this step's operating point is an output already.
        self.machine
            .advance_thermal(ctx.dt, y[output::machine_loss.index()]);
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

/// Build function of `emachine.map`: `{"machine": emachine.json, "inverter": mcu.json,
/// "ext": {"loss_scale": s}}`.
pub fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(EMachineComponent {
        machine: EMachine::from_json(params)?,
    }))
}

plant_core::register_component!(
    EMachineComponent::KIND,
    "Map-based e-machine and inverter: torque curves with field weakening and derating, efficiency map, DC current, winding thermal model",
    build
);

// The model-extension catalogue entries this crate's components carry (see
// `plant_core::extension`); the equations are in the components' `ext` parameters.
plant_core::register_extension!(plant_core::Extension {
    id: "emachine.loss_scale",
    kind: EMachineComponent::KIND,
    cause: "The machine's losses are larger or smaller than its efficiency map says (another map, temperature, wear).",
    reveals: "steady operation at several torque and speed points with the DC current logged",
    params: &[plant_core::ExtParam { key: "loss_scale", unit: "-", lo: 0.0, hi: 4.0, neutral: 1.0 }],
});

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn registered() {
        let k = plant_core::find_kind(EMachineComponent::KIND).expect("registered");
        let p = serde_json::json!({
            "machine": serde_json::from_str::<serde_json::Value>(include_str!("../../data/reference/wsu_p2/emachine.json")).unwrap(),
            "inverter": serde_json::from_str::<serde_json::Value>(include_str!("../../data/reference/wsu_p2/mcu.json")).unwrap(),
        });
        let c = (k.build)(&BuildCtx { id: "em", dt: 0.01 }, &p).unwrap();
        assert_eq!(c.kind(), EMachineComponent::KIND);
        assert_eq!(c.output_ports()[output::motor_temp.index()].start, 338.15);
    }
}
