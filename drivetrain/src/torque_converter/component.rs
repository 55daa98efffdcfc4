//! The `drivetrain.torque_converter` component: ports and the [`Component`] impl, a thin
//! wrapper over [`TorqueConverter::shaft_speed`], [`TorqueConverter::open_torques`] and
//! [`TorqueConverter::advance`].

use plant_core::{Component, Inputs, Outputs, ParamError, StepCtx};

use super::{ConverterInputs, TorqueConverter};

mod ports {
    plant_core::ports! {
        inputs {
            /// Engine torque T_eng on the shaft (E7/E9), Nm, positive driving (0 at rest).
            engine_torque: Torque = 0.0;
            /// Motor torque T_mot on the shaft (M1), Nm, positive motoring.
            motor_torque: Torque = 0.0;
            /// Static friction limit T_f(0) >= 0 holding the shaft at rest (E9), Nm.
            engine_friction: Torque = 0.0;
            /// Turbine (transmission input) speed w_t, rad/s.
            turbine_speed: AngularVelocity = 0.0;
            /// Ratio i_g engaged in this step (from the transmission; 0 = neutral), -.
            gear_ratio: Dimensionless = 1.0;
            /// Lock-up clutch locked (TCM, T7), flag (ignored in neutral).
            locked: Flag = 0.0;
        }
        outputs {
            /// Shaft (pump = engine = motor) speed w_p, rad/s (= w_t when locked).
            shaft_speed: AngularVelocity = 0.0 => [turbine_speed, locked, gear_ratio];
            /// Torque into the transmission T_t (T2/T3 open, T_eng + T_mot locked), Nm.
            turbine_torque: Torque = 0.0 => [engine_torque, motor_torque, engine_friction, turbine_speed, gear_ratio, locked];
            /// J_shaft when locked (at the turbine), 0 when open or in neutral, kg m2.
            reflected_inertia: Inertia = 0.0 => [locked, gear_ratio];
            /// Torque taken from the shaft T_p (T2/T3 open; T_eng + T_mot locked), Nm.
            pump_torque: Torque = 0.0 => [engine_torque, motor_torque, turbine_speed, gear_ratio, locked];
            /// Converter loss T_p w_p - T_t w_t when open, 0 locked, W (>= 0).
            loss_power: Power = 0.0 => [engine_torque, motor_torque, turbine_speed, gear_ratio, locked];
        }
    }
}
pub use ports::{input, output};

impl Component for TorqueConverter {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let ratio = u.get(input::gear_ratio);
        let locked = u.flag(input::locked) && ratio > 0.0;
        let w_t = u.get(input::turbine_speed);
        let w_p = self.shaft_speed(locked, w_t, ratio);
        let drive = u.get(input::engine_torque) + u.get(input::motor_torque);
        y.set(output::shaft_speed, w_p);
        if locked {
            y.set(output::turbine_torque, drive);
            y.set(output::pump_torque, drive);
            y.set(output::reflected_inertia, self.shaft_inertia);
            y.set(output::loss_power, 0.0);
        } else {
            let t = self.open_torques(w_p, w_t, ratio);
            y.set(output::turbine_torque, t.turbine);
            y.set(output::pump_torque, t.pump);
            y.set(output::reflected_inertia, 0.0);
            y.set(output::loss_power, t.pump * w_p - t.turbine * w_t);
        }
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let inputs = ConverterInputs {
            drive_torque: u.get(input::engine_torque) + u.get(input::motor_torque),
            static_friction: u.get(input::engine_friction),
            turbine_speed: u.get(input::turbine_speed),
            ratio: u.get(input::gear_ratio),
            locked: u.flag(input::locked),
        };
        self.advance(ctx.dt, &inputs);
    }
}

fn build(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(TorqueConverter::from_json(params)?))
}

plant_core::register_component!(
    TorqueConverter::KIND,
    "K-factor torque converter with lock-up clutch and the engine/motor shaft state (T1-T6)",
    build
);
