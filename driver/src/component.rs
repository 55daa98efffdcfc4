//! The `driver.pi` and `driver.pedal_feedforward` components: ports and the [`Component`]
//! impls, thin wrappers over [`Driver`] and [`PedalFeedforwardDriver`].

use plant_core::{
    BuildCtx, Component, FixedInputs, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx,
};

use crate::{Driver, DriverParams, PedalFeedforwardDriver, PedalInputs};

mod ports {
    plant_core::ports! {
        inputs {
            /// Cycle reference speed v_ref, m/s (linearly interpolated at t_k, R1).
            speed_ref: Velocity = 0.0;
            /// Cycle reference acceleration a_ref, m/s2 (slope of the segment starting at or before t_k, R1).
            accel_ref: Acceleration = 0.0;
            /// Vehicle speed v at t_k, m/s.
            vehicle_speed: Velocity = 0.0;
        }
        outputs {
            /// Accelerator pedal, % (0..100, R3).
            accel_pedal: Percent = 0.0 => [speed_ref, accel_ref, vehicle_speed];
            /// Brake pedal, % (0..100, R3).
            brake_pedal: Percent = 0.0 => [speed_ref, accel_ref, vehicle_speed];
        }
    }
}
pub use ports::{input, output};

impl Component for Driver {
    fn kind(&self) -> &'static str {
        Driver::KIND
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
        let (a, b) = self.pedals(
            u.get(input::speed_ref),
            u.get(input::accel_ref),
            u.get(input::vehicle_speed),
        );
        y.set(output::accel_pedal, a);
        y.set(output::brake_pedal, b);
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        Driver::update(
            self,
            ctx.dt,
            u.get(input::speed_ref),
            u.get(input::accel_ref),
            u.get(input::vehicle_speed),
        );
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p: DriverParams = plant_core::params::from_value(params)?;
    Ok(Box::new(Driver::new(p)?))
}

plant_core::register_component!(
    Driver::KIND,
    "PI speed-tracking driver with cycle acceleration feed-forward (R1-R3)",
    build
);

mod ff_ports {
    plant_core::ports! {
        inputs {
            /// Measured speed v_ref, m/s (the log's `vehicle_speed`, linear).
            speed_ref: Velocity = 0.0;
            /// Vehicle speed v at t_k, m/s.
            vehicle_speed: Velocity = 0.0;
            /// Measured accelerator pedal, % (the log's `accel_pedal`, linear).
            accel_ff: Percent = 0.0;
            /// Measured brake pedal, % (the log's `brake_pedal`, linear).
            brake_ff: Percent = 0.0;
        }
        outputs {
            /// Accelerator pedal, % (0..100).
            accel_pedal: Percent = 0.0 => [speed_ref, vehicle_speed, accel_ff, brake_ff];
            /// Brake pedal, % (0..100).
            brake_pedal: Percent = 0.0 => [speed_ref, vehicle_speed, accel_ff, brake_ff];
        }
    }
}

/// The pedal feed-forward driver's inputs from its input ports.
fn read_ff_inputs(u: &FixedInputs<'_, { ff_ports::input::COUNT }>) -> PedalInputs {
    use ff_ports::input;
    PedalInputs {
        speed_ref: u.get(input::speed_ref),
        vehicle_speed: u.get(input::vehicle_speed),
        accel_ff: u.get(input::accel_ff),
        brake_ff: u.get(input::brake_ff),
    }
}

impl Component for PedalFeedforwardDriver {
    fn kind(&self) -> &'static str {
        PedalFeedforwardDriver::KIND
    }
    fn input_ports(&self) -> Vec<InputPort> {
        ff_ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        ff_ports::output_ports()
    }
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        use ff_ports::{input, output};
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let (a, b) = self.pedals(&read_ff_inputs(&u));
        y.set(output::accel_pedal, a);
        y.set(output::brake_pedal, b);
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ ff_ports::input::COUNT }>();
        PedalFeedforwardDriver::update(self, ctx.dt, &read_ff_inputs(&u));
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build_ff(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p: DriverParams = plant_core::params::from_value(params)?;
    Ok(Box::new(PedalFeedforwardDriver::new(p)?))
}
plant_core::register_component!(
    PedalFeedforwardDriver::KIND,
    "PI driver following a measured speed on top of the measured pedals (bench driver for logs with pedals)",
    build_ff
);
