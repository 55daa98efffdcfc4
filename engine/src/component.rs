//! The registered component `engine.mean_value` (ports as in docs/ARCHITECTURE.md).

use plant_core::{BuildCtx, Component, Inputs, Outputs, ParamError, StepCtx};

use crate::model::{Engine, EngineInputs, EngineOutputs};

/// Port declarations of `engine.mean_value`.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// Throttle command, % (0..100).
            throttle: Percent = 0.0;
            /// Fuelling decision of the ECM, flag (1 fuelled).
            fuel_on: Flag = 0.0;
            /// Engine (shaft) speed, rad/s, >= 0.
            speed: AngularVelocity = 0.0;
            /// Ambient temperature, K.
            ambient_temp: Temperature = 298.15, optional;
            /// Ambient pressure, Pa.
            ambient_pressure: Pressure = 101325.0, optional;
        }
        outputs {
            /// Shaft torque, Nm, positive driving: T_b fuelled (E7), -T_f unfuelled (E9), 0 at rest.
            torque: Torque = 0.0 => [fuel_on, speed];
            /// Reported torque (E14), Nm: T_b if the previous step was fuelled, else -T_f(N).
            reported_torque: Torque = 0.0 => [speed];
            /// Friction torque T_f(N) >= 0 (E8), Nm, also at N = 0 (the shaft's static friction limit).
            friction_torque: Torque = 0.0 => [speed];
            /// Intake manifold pressure (state), Pa.
            manifold_pressure: Pressure = 101325.0 => [];
            /// Air flow into the cylinders (E4), kg/s.
            air_mass_flow: MassFlow = 0.0 => [speed];
            /// Fuel rate (E10), kg/s.
            fuel_rate: MassFlow = 0.0 => [fuel_on, speed];
            /// Fuel used (state), kg.
            fuel_used: Mass = 0.0 => [];
            /// Fuel power = fuel rate x LHV, W.
            fuel_power: Power = 0.0 => [fuel_on, speed];
            /// Engine-out CO2 (E11), kg/s.
            co2_rate: MassFlow = 0.0 => [fuel_on, speed];
            /// Engine-out CO (E11), kg/s.
            co_rate: MassFlow = 0.0 => [fuel_on, speed];
            /// Engine-out HC (E11), kg/s.
            hc_rate: MassFlow = 0.0 => [fuel_on, speed];
            /// Engine-out NOx (E11), kg/s.
            nox_rate: MassFlow = 0.0 => [fuel_on, speed];
        }
    }
}
use ports::{input, output};

/// `engine.mean_value` as a [`Component`]: a thin wrapper around [`Engine`].
#[derive(Debug, Clone)]
pub struct MeanValueEngine {
    /// The plain model the component steps.
    pub engine: Engine,
}

impl MeanValueEngine {
    /// The registered kind.
    pub const KIND: &'static str = "engine.mean_value";
}

/// The step's inputs from the bus.
fn read_inputs(u: &plant_core::FixedInputs<'_, { input::COUNT }>) -> EngineInputs {
    EngineInputs {
        throttle_pct: u.get(input::throttle),
        fuel_on: u.flag(input::fuel_on),
        speed_rad_s: u.get(input::speed),
        ambient_temp_k: u.get(input::ambient_temp),
        ambient_pressure_pa: u.get(input::ambient_pressure),
    }
}

impl Component for MeanValueEngine {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let o = self
            .engine
            .outputs(u.flag(input::fuel_on), u.get(input::speed));
        y.set(output::torque, o.torque);
        y.set(output::reported_torque, o.reported_torque);
        y.set(output::friction_torque, o.friction_torque);
        y.set(output::manifold_pressure, o.manifold_pressure);
        y.set(output::air_mass_flow, o.air_mass_flow);
        y.set(output::fuel_rate, o.fuel_rate);
        y.set(output::fuel_used, o.fuel_used);
        y.set(output::fuel_power, o.fuel_power);
        y.set(output::co2_rate, o.co2_rate);
        y.set(output::co_rate, o.co_rate);
        y.set(output::hc_rate, o.hc_rate);
        y.set(output::nox_rate, o.nox_rate);
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.engine.update(ctx.dt, &read_inputs(&u));
    }
    fn update_with_outputs(&mut self, ctx: &StepCtx, u: Inputs<'_>, y: &[f64]) {
        let u = u.fixed::<{ input::COUNT }>();
        let y = plant_core::fixed_outputs::<{ output::COUNT }>(y);
        // The step's outputs are on the bus already: advance without evaluating them again.
        let o = EngineOutputs {
            torque: y[output::torque.index()],
            reported_torque: y[output::reported_torque.index()],
            friction_torque: y[output::friction_torque.index()],
            manifold_pressure: y[output::manifold_pressure.index()],
            air_mass_flow: y[output::air_mass_flow.index()],
            fuel_rate: y[output::fuel_rate.index()],
            fuel_used: y[output::fuel_used.index()],
            fuel_power: y[output::fuel_power.index()],
            co2_rate: y[output::co2_rate.index()],
            co_rate: y[output::co_rate.index()],
            hc_rate: y[output::hc_rate.index()],
            nox_rate: y[output::nox_rate.index()],
        };
        self.engine.update_with(&o, ctx.dt, &read_inputs(&u));
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(MeanValueEngine {
        engine: Engine::from_json(params)?,
    }))
}

plant_core::register_component!(
    MeanValueEngine::KIND,
    "Mean-value engine: backward-Euler manifold, speed-density air, torque/fuel/emission maps (SPEC 3.6)",
    build
);
