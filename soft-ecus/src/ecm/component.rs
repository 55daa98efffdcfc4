//! `soft_ecus.ecm` as a [`Component`]: the ports and [`EcmComponent`], a thin wrapper that
//! reads the ports into [`EcmInputs`] and writes the [`Ecm::decide`] decision back (the model
//! is [`Ecm`]).

use plant_core::{BuildCtx, Component, Inputs, Outputs, ParamError, StepCtx};

use super::{Ecm, EcmInputs};
use crate::flag;

/// The ports of `soft_ecus.ecm`: the typed handles (`input::engine_speed`, `output::throttle`)
/// a builder wires and their declarations.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// HSC engine command, flag (1 on).
            engine_on: Flag = 1.0, optional;
            /// Engine torque request, Nm.
            torque_request: Torque = 0.0, optional;
            /// Accelerator pedal, %.
            accel_pedal: Percent = 0.0, optional;
            /// Engine speed, rad/s.
            engine_speed: AngularVelocity = 0.0;
            /// Crank phase in progress (H10), flag.
            crank_active: Flag = 0.0, optional;
        }
        outputs {
            /// Throttle command, % (0..100).
            throttle: Percent = 0.0 => [engine_on, torque_request, accel_pedal, engine_speed, crank_active];
            /// Fuelling decision, flag.
            fuel_on: Flag = 0.0 => [engine_on, torque_request, accel_pedal, engine_speed, crank_active];
        }
    }
}
use ports::{input, output};

/// `soft_ecus.ecm` as a [`Component`]: the model and nothing else.
#[derive(Debug, Clone)]
pub struct EcmComponent {
    /// The plain controller the component steps.
    pub ecm: Ecm,
}

fn read_inputs(u: &plant_core::FixedInputs<'_, { input::COUNT }>) -> EcmInputs {
    EcmInputs {
        engine_on: u.flag(input::engine_on),
        torque_request_nm: u.get(input::torque_request),
        accel_pedal_pct: u.get(input::accel_pedal),
        engine_speed_rad_s: u.get(input::engine_speed),
        crank_active: u.flag(input::crank_active),
    }
}

impl EcmComponent {
    /// The registered kind `soft_ecus.ecm`.
    pub const KIND: &'static str = "soft_ecus.ecm";
}

impl Component for EcmComponent {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let d = self.ecm.decide(&read_inputs(&u));
        y.set(output::throttle, d.throttle_pct);
        y.set(output::fuel_on, flag(d.fuel_on));
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.ecm.update(ctx.dt, &read_inputs(&u));
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(EcmComponent {
        ecm: Ecm::from_json(params)?,
    }))
}

plant_core::register_component!(
    EcmComponent::KIND,
    "Engine control module: fuelling with rev limiter and DFCO latches, torque-to-throttle map, idle PI (E12-E13)",
    build
);
