//! `soft_ecus.tcm` as a [`Component`]: the ports and [`TcmComponent`], a thin wrapper over
//! [`Tcm::decide`] that outputs the whole decided [`TcmState`] and commits it (the model is
//! [`Tcm`]).

use plant_core::{BuildCtx, Component, FixedInputs, Inputs, Outputs, ParamError, StepCtx};

use super::{Tcm, TcmInputs, TcmState};
use crate::flag;

/// The ports of `soft_ecus.tcm`: the typed handles (`input::vehicle_speed`, `output::gear`)
/// a builder wires and their declarations.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// Vehicle speed V at the start of the step (chassis state), m/s.
            vehicle_speed: Velocity = 0.0;
            /// Accelerator pedal of the previous step (delay 1), %.
            accel_pedal: Percent = 0.0;
            /// Brake pedal of the previous step (delay 1), %.
            brake_pedal: Percent = 0.0;
        }
        outputs {
            /// Engaged gear 1..8 for this step.
            gear: Index = 1.0 => [vehicle_speed, accel_pedal, brake_pedal];
            /// Lock-up clutch locked for this step (T7), flag.
            tc_lockup: Flag = 0.0 => [vehicle_speed, accel_pedal, brake_pedal];
            /// A shift is in progress (decided, ratio not yet stepped), flag.
            shifting: Flag = 0.0 => [vehicle_speed, accel_pedal, brake_pedal];
            /// Target gear of the shift in progress (= gear when none).
            target_gear: Index = 1.0 => [vehicle_speed, accel_pedal, brake_pedal];
            /// Time since the shift decision, s (0 when not shifting).
            shift_timer: Time = 0.0 => [vehicle_speed, accel_pedal, brake_pedal];
            /// Time since the last ratio step, s.
            time_in_gear: Time = 0.0 => [vehicle_speed, accel_pedal, brake_pedal];
        }
    }
}
use ports::{input, output};

/// `soft_ecus.tcm` as a [`Component`]: the model and nothing else.
#[derive(Debug, Clone)]
pub struct TcmComponent {
    /// The plain controller the component steps.
    pub tcm: Tcm,
}

impl TcmComponent {
    /// The registered kind ([`Tcm::KIND`]).
    pub const KIND: &'static str = Tcm::KIND;

    /// The state this step leads to: at step 0 the initial state (no decision), else the
    /// decision from the present state and the inputs.
    #[inline]
    fn step_state(&self, ctx: &StepCtx, u: &FixedInputs<'_, { input::COUNT }>) -> TcmState {
        if ctx.step == 0 {
            self.tcm.state()
        } else {
            self.tcm.decide(
                &self.tcm.state(),
                &TcmInputs {
                    vehicle_speed_mps: u.get(input::vehicle_speed),
                    accel_pedal_pct: u.get(input::accel_pedal),
                    brake_pedal_pct: u.get(input::brake_pedal),
                },
                ctx.dt,
            )
        }
    }
}

impl Component for TcmComponent {
    plant_core::component_basics!();
    fn outputs(&self, ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let s = self.step_state(ctx, &u);
        y.set(output::gear, s.gear as f64);
        y.set(output::tc_lockup, flag(s.locked));
        y.set(output::shifting, flag(s.shifting));
        y.set(output::target_gear, s.target as f64);
        y.set(output::shift_timer, s.shift_timer);
        y.set(output::time_in_gear, s.time_in_gear);
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let s = self.step_state(ctx, &u);
        self.tcm.set_state(s);
    }
    fn update_with_outputs(&mut self, _ctx: &StepCtx, _u: Inputs<'_>, y: &[f64]) {
        let y = plant_core::fixed_outputs::<{ output::COUNT }>(y);
        // The outputs carry the whole decided state: commit it without deciding again.
        self.tcm.set_state(TcmState {
            gear: y[output::gear.index()] as u8,
            target: y[output::target_gear.index()] as u8,
            shifting: y[output::shifting.index()] > 0.5,
            shift_timer: y[output::shift_timer.index()],
            time_in_gear: y[output::time_in_gear.index()],
            locked: y[output::tc_lockup.index()] > 0.5,
        });
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(TcmComponent {
        tcm: Tcm::from_json(params)?,
    }))
}

plant_core::register_component!(
    TcmComponent::KIND,
    "Shift schedule (S1-S5) and torque-converter lock-up logic (T7)",
    build
);

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const DT: f64 = 0.01;

    fn tcm() -> TcmComponent {
        TcmComponent {
            tcm: Tcm::from_json(&crate::tcm::tests::params()).expect("tcm"),
        }
    }

    fn kmh(v: f64) -> f64 {
        v / 3.6
    }

    #[test]
    fn component_timing() {
        let mut t = tcm();
        let u = [kmh(150.0), 20.0, 0.0];
        let mut y = [0.0; 6];
        let ctx0 = StepCtx {
            t: 0.0,
            dt: DT,
            step: 0,
        };
        t.outputs(&ctx0, Inputs::new(&u), Outputs(&mut y));
        assert_eq!(
            y,
            [1.0, 0.0, 0.0, 1.0, 0.0, 1.0],
            "time in gear starts at the minimum"
        );
        t.update(&ctx0, Inputs::new(&u));
        assert_eq!(
            t.tcm.state(),
            Tcm::initial_state(1.0),
            "no decision, no timer at step 0"
        );
        for k in 1..200u64 {
            let ctx = StepCtx {
                t: k as f64 * DT,
                dt: DT,
                step: k,
            };
            t.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
            let y2 = y;
            t.outputs(&ctx, Inputs::new(&u), Outputs(&mut y)); // pure
            assert_eq!(y, y2);
            t.update(&ctx, Inputs::new(&u));
            let s = t.tcm.state();
            assert_eq!(
                y,
                [
                    s.gear as f64,
                    if s.locked { 1.0 } else { 0.0 },
                    if s.shifting { 1.0 } else { 0.0 },
                    s.target as f64,
                    s.shift_timer,
                    s.time_in_gear,
                ]
            );
            if k == 1 {
                assert_eq!(y[..4], [1.0, 0.0, 1.0, 2.0], "first decision in step 1");
            }
            if k == 41 {
                assert_eq!(y[0], 2.0);
            }
        }
        let names: Vec<String> = t
            .output_ports()
            .iter()
            .map(|p| p.name.to_string())
            .collect();
        assert_eq!(
            names,
            [
                "gear",
                "tc_lockup",
                "shifting",
                "target_gear",
                "shift_timer",
                "time_in_gear"
            ]
        );
        let names: Vec<String> = t.input_ports().iter().map(|p| p.name.to_string()).collect();
        assert_eq!(names, ["vehicle_speed", "accel_pedal", "brake_pedal"]);
        assert!(plant_core::find_kind(TcmComponent::KIND).is_some());
    }

    proptest! {
        #[test]
        fn committing_the_outputs_equals_deciding_again(
            steps in proptest::collection::vec((0.0f64..260.0, 0.0f64..100.0, 0.0f64..100.0, 1u32..100), 1..30),
        ) {
            let (mut a, mut b) = (tcm(), tcm());
            let mut k = 0u64;
            for (v, p, br, n) in steps {
                for _ in 0..n {
                    let ctx = StepCtx { t: k as f64 * DT, dt: DT, step: k };
                    let u = [kmh(v), p, br];
                    let mut y = [0.0; 6];
                    a.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
                    a.update_with_outputs(&ctx, Inputs::new(&u), &y);
                    b.update(&ctx, Inputs::new(&u));
                    prop_assert_eq!(a.tcm.state(), b.tcm.state());
                    k += 1;
                }
            }
        }
    }
}
