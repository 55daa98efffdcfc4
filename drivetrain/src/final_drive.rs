//! `drivetrain.final_drive`: final drive and differential (SPEC D4).
//!
//! ```text
//! w_in   = w_wheel * i_fd                                   (D1)
//! T_axle = i_fd T_o eta_d  if T_o >= 0,  i_fd T_o / eta_d  if T_o < 0   (D4)
//! ```

use plant_core::ParamError;

use crate::driveline::DrivelineParams;

pub mod component;

pub use component::{input, output};

/// Final drive and differential of `driveline.json` (D4), stateless.
#[derive(Debug, Clone, PartialEq)]
pub struct FinalDrive {
    ratio: f64,
    efficiency: f64,
}

impl FinalDrive {
    /// The registered component kind of the final drive.
    pub const KIND: &'static str = "drivetrain.final_drive";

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
