//! The `drivetrain.transmission` component: ports and the [`Component`] impl, a thin wrapper
//! over [`Transmission::evaluate`].

use plant_core::{Component, Inputs, Outputs, ParamError, StepCtx};

use super::Transmission;
use crate::driveline::DrivelineParams;

mod ports {
    plant_core::ports! {
        inputs {
            /// Turbine (input shaft) torque T_t, Nm, positive driving the vehicle.
            input_torque: Torque = 0.0;
            /// Engaged gear 1..8 (0 = neutral; rounded, clamped at 8).
            gear: Index = 1.0;
            /// Output shaft speed w_out = w_wheel * i_fd, rad/s.
            output_speed: AngularVelocity = 0.0;
            /// Inertia upstream of the input, at the input (J_shaft while locked), kg m2.
            input_inertia: Inertia = 0.0, optional;
        }
        outputs {
            /// Input (turbine) speed w_t = w_out * i_g (D1; 0 in neutral), rad/s.
            input_speed: AngularVelocity = 0.0 => [gear, output_speed];
            /// Output torque T_out (D3), Nm, positive driving.
            output_torque: Torque = 0.0 => [input_torque, gear, output_speed, input_inertia];
            /// Ratio i_g of the engaged gear (0 in neutral), -.
            ratio: Dimensionless = 1.0 => [gear];
            /// (J_trans_in + input_inertia) i_g^2 at the output, kg m2 (0 in neutral).
            reflected_inertia: Inertia = 0.0 => [gear, input_inertia];
            /// Spin and mesh loss T_t w_t - T_out w_out, W (>= 0).
            loss_power: Power = 0.0 => [input_torque, gear, output_speed, input_inertia];
        }
    }
}
pub use ports::{input, output};

impl Component for Transmission {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let gear = Self::gear_index(u.get(input::gear));
        let r = self.evaluate(gear, u.get(input::input_torque), u.get(input::output_speed));
        y.set(output::input_speed, r.input_speed);
        y.set(output::output_torque, r.output_torque);
        y.set(output::ratio, self.ratio_output(gear));
        y.set(
            output::reflected_inertia,
            self.reflected_inertia(gear, u.get(input::input_inertia)),
        );
        y.set(output::loss_power, r.loss_power);
    }
    fn update(&mut self, _ctx: &StepCtx, _u: Inputs<'_>) {}
    fn stateless(&self) -> bool {
        true
    }
}

fn build(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p = DrivelineParams::from_json(params)?;
    Ok(Box::new(Transmission::new(&p)?))
}

plant_core::register_component!(
    Transmission::KIND,
    "8-speed transmission: ratio, spin loss and mesh efficiency (D1-D3)",
    build
);
