//! The `drivetrain.final_drive` component: ports and the [`Component`] impl, a thin wrapper
//! over [`FinalDrive`].

use plant_core::{Component, Inputs, Outputs, ParamError, StepCtx};

use super::FinalDrive;
use crate::driveline::DrivelineParams;

mod ports {
    plant_core::ports! {
        inputs {
            /// Transmission output torque T_o, Nm, positive driving.
            input_torque: Torque = 0.0;
            /// Wheel speed w_wheel = v / r, rad/s.
            wheel_speed: AngularVelocity = 0.0;
            /// Inertia upstream, at the final-drive input, kg m2.
            input_inertia: Inertia = 0.0, optional;
        }
        outputs {
            /// Final-drive input speed w_wheel * i_fd, rad/s.
            input_speed: AngularVelocity = 0.0 => [wheel_speed];
            /// Axle torque T_axle (D4), Nm, positive driving.
            axle_torque: Torque = 0.0 => [input_torque];
            /// input_inertia * i_fd^2, at the axle, kg m2.
            reflected_inertia: Inertia = 0.0 => [input_inertia];
            /// Differential loss T_o w_in - T_axle w_wheel, W (>= 0).
            loss_power: Power = 0.0 => [input_torque, wheel_speed];
        }
    }
}
pub use ports::{input, output};

impl Component for FinalDrive {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let t_o = u.get(input::input_torque);
        let w = u.get(input::wheel_speed);
        y.set(output::input_speed, self.input_speed(w));
        y.set(output::axle_torque, self.axle_torque(t_o));
        y.set(
            output::reflected_inertia,
            self.reflected_inertia(u.get(input::input_inertia)),
        );
        y.set(output::loss_power, self.loss_power(t_o, w));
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
    if !p.ext.is_neutral() {
        return Err(ParamError::new("ext", "drivetrain.final_drive has no extensions (spin_loss_* belong to drivetrain.transmission)"));
    }
    Ok(Box::new(FinalDrive::new(&p)?))
}

plant_core::register_component!(
    FinalDrive::KIND,
    "Final drive and differential with efficiency (D4)",
    build
);
