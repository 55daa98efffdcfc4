//! `drivetrain.final_drive`: final drive and differential (SPEC D4).
//!
//! ```text
//! w_in   = w_wheel * i_fd                                   (D1)
//! T_axle = i_fd T_o eta_d  if T_o >= 0,  i_fd T_o / eta_d  if T_o < 0   (D4)
//! ```

use plant_core::{Component, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx};

use crate::driveline::{DrivelineExt, DrivelineParams};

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

/// Final drive and differential of `driveline.json` (D4), stateless.
#[derive(Debug, Clone, PartialEq)]
pub struct FinalDrive {
    ratio: f64,
    efficiency: f64,
}

impl FinalDrive {
    /// A final drive from validated driveline parameters. The final drive has no extensions:
    /// `ext` (the transmission's spin-loss extension) is ignored here, and the registered
    /// component rejects a non-neutral one.
    pub fn new(p: &DrivelineParams) -> Result<Self, ParamError> {
        p.validate()?;
        Ok(FinalDrive {
            ratio: p.final_drive_ratio,
            efficiency: p.differential_efficiency,
        })
    }

    /// `i_fd`, -.
    pub fn ratio(&self) -> f64 {
        self.ratio
    }

    /// `eta_d`, -.
    pub fn efficiency(&self) -> f64 {
        self.efficiency
    }

    /// Axle torque (D4) from the transmission output torque `t_o`, Nm.
    #[inline]
    pub fn axle_torque(&self, t_o: f64) -> f64 {
        if t_o >= 0.0 {
            self.ratio * t_o * self.efficiency
        } else {
            self.ratio * t_o / self.efficiency
        }
    }

    /// Input speed from the wheel speed, rad/s.
    #[inline]
    pub fn input_speed(&self, wheel_speed: f64) -> f64 {
        wheel_speed * self.ratio
    }

    /// Upstream inertia reflected to the axle, kg m2.
    #[inline]
    pub fn reflected_inertia(&self, input_inertia: f64) -> f64 {
        input_inertia * self.ratio * self.ratio
    }

    /// Loss power at torque `t_o` and wheel speed `w_wheel`, W.
    #[inline]
    pub fn loss_power(&self, t_o: f64, wheel_speed: f64) -> f64 {
        t_o * self.input_speed(wheel_speed) - self.axle_torque(t_o) * wheel_speed
    }
}

impl Component for FinalDrive {
    fn kind(&self) -> &'static str {
        "drivetrain.final_drive"
    }
    fn input_ports(&self) -> Vec<InputPort> {
        ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        ports::output_ports()
    }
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
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p = DrivelineParams::from_json(params)?;
    if p.ext != DrivelineExt::default() {
        return Err(ParamError::new("ext", "drivetrain.final_drive has no extensions (spin_loss_* belong to drivetrain.transmission)"));
    }
    Ok(Box::new(FinalDrive::new(&p)?))
}
plant_core::register_component!(
    "drivetrain.final_drive",
    "Final drive and differential with efficiency (D4)",
    build
);
