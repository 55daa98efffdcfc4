//! The `drivetrain.chassis` component: ports and the [`Component`] impl, a thin wrapper over
//! [`Chassis::forces`] and [`Chassis::step`].

use plant_core::{Component, FixedInputs, Inputs, Outputs, ParamError, StepCtx};

use super::{Chassis, ChassisInputs, ChassisParams};

mod ports {
    plant_core::ports! {
        inputs {
            /// Axle torque T_axle (D4), Nm, positive driving.
            axle_torque: Torque = 0.0;
            /// Friction brake torque, wheel total (H9), Nm, >= 0.
            brake_torque: Torque = 0.0, optional;
            /// Brake pedal, %: adds brake_torque_max * pedal / 100 (benches without an HSC).
            brake_pedal: Percent = 0.0, optional;
            /// Driveline inertia reflected at the axle, kg m2.
            drive_inertia: Inertia = 0.0, optional;
            /// Road grade, %, positive uphill.
            road_grade: Percent = 0.0, optional;
            /// Ambient temperature, K.
            ambient_temp: Temperature = 298.15, optional;
            /// Ambient pressure, Pa.
            ambient_pressure: Pressure = 101325.0, optional;
            /// Extra force opposing forward motion, N (negative pushes).
            extra_force: Force = 0.0, optional;
        }
        outputs {
            /// Vehicle speed v (state), m/s, >= 0.
            vehicle_speed: Velocity = 0.0 => [];
            /// Wheel speed v / r (C8), rad/s.
            wheel_speed: AngularVelocity = 0.0 => [];
            /// Distance travelled (state), m.
            distance: Length = 0.0 => [];
            /// dv/dt of this step (C7 with the standstill rule), m/s2.
            acceleration: Acceleration = 0.0 => [axle_torque, brake_torque, brake_pedal, drive_inertia, road_grade, ambient_temp, ambient_pressure, extra_force];
            /// F_aero v, W (>= 0).
            aero_power: Power = 0.0 => [axle_torque, brake_torque, brake_pedal, drive_inertia, road_grade, ambient_temp, ambient_pressure, extra_force];
            /// (F_rr + road-load extension + extra_force) v, W (> 0 taking energy).
            rolling_power: Power = 0.0 => [axle_torque, brake_torque, brake_pedal, drive_inertia, road_grade, ambient_temp, ambient_pressure, extra_force];
            /// F_grade v, W (> 0 uphill).
            grade_power: Power = 0.0 => [axle_torque, brake_torque, brake_pedal, drive_inertia, road_grade, ambient_temp, ambient_pressure, extra_force];
            /// T_brake v / r, W (>= 0).
            brake_power: Power = 0.0 => [axle_torque, brake_torque, brake_pedal, drive_inertia, road_grade, ambient_temp, ambient_pressure, extra_force];
        }
    }
}
pub use ports::{input, output};

/// The chassis inputs from the component's input ports.
fn read_inputs(u: &FixedInputs<'_, { input::COUNT }>) -> ChassisInputs {
    ChassisInputs {
        axle_torque: u.get(input::axle_torque),
        brake_torque: u.get(input::brake_torque),
        brake_pedal: u.get(input::brake_pedal),
        drive_inertia: u.get(input::drive_inertia),
        road_grade_pct: u.get(input::road_grade),
        ambient_temp_k: u.get(input::ambient_temp),
        ambient_pressure_pa: u.get(input::ambient_pressure),
        extra_force: u.get(input::extra_force),
    }
}

impl Component for Chassis {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let f = self.forces(self.v, &read_inputs(&u));
        let v = self.v;
        y.set(output::vehicle_speed, v);
        y.set(output::wheel_speed, v / self.radius);
        y.set(output::distance, self.distance);
        y.set(output::acceleration, f.acceleration);
        y.set(output::aero_power, f.aero * v);
        y.set(output::rolling_power, f.rolling * v);
        y.set(output::grade_power, f.grade * v);
        y.set(output::brake_power, f.brake_torque * v / self.radius);
    }
    fn state_outputs(&self, _ctx: &StepCtx, _u: Inputs<'_>, y: Outputs<'_>) {
        let mut y = y.fixed::<{ output::COUNT }>();
        y.set(output::vehicle_speed, self.v);
        y.set(output::wheel_speed, self.v / self.radius);
        y.set(output::distance, self.distance);
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.step(ctx.dt, &read_inputs(&u));
    }
}

fn build(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p = ChassisParams::from_json(params)?;
    Ok(Box::new(Chassis::new(&p)?))
}

plant_core::register_component!(
    Chassis::KIND,
    "Road load, friction brakes and longitudinal dynamics with the standstill rule (C1-C8)",
    build
);
