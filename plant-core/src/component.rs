//! The `Component` contract.

use crate::{InputPort, Inputs, OutputPort, Outputs};

/// Timing of the present step, handed to every evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepCtx {
    /// Time at the start of the step, s.
    pub t: f64,
    /// Step length, s.
    pub dt: f64,
    /// Step number k (t = t0 + k dt).
    pub step: u64,
}

/// A part of the plant or a controller, seen through its ports.
///
/// The contract:
/// - [`outputs`](Component::outputs) computes y = g(x, u) from the state and the present
///   inputs. It is pure: it may be called several times in one step (inside an algebraic loop,
///   or once per group of outputs the schedule needs at different points).
/// - [`update`](Component::update) advances the state once per step with the converged inputs
///   of the step (exact discretisation where one exists, forward Euler otherwise).
/// - Outputs without declared feedthrough depend on the state only.
pub trait Component: Send + Sync {
    /// Registered kind name, `"<crate>.<model>"`.
    fn kind(&self) -> &'static str;
    /// Input declarations, in the order of the input slice.
    fn input_ports(&self) -> Vec<InputPort>;
    /// Output declarations, in the order of the output slice.
    fn output_ports(&self) -> Vec<OutputPort>;
    /// y = g(x, u): writes every output.
    fn outputs(&self, ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>);
    /// Writes at least the outputs that depend on the state only (no declared feedthrough);
    /// the others may be left as they are. The assembly calls it where the schedule needs only
    /// such outputs, so a component with an expensive `outputs` can override it with a cheap
    /// version. The default evaluates every output. The assembly calls it before any full
    /// evaluation of the step and hands it the inputs of the component's last evaluation
    /// (state-only outputs do not depend on them).
    fn state_outputs(&self, ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        self.outputs(ctx, u, y);
    }
    /// Advances the state from `ctx.t` to `ctx.t + ctx.dt`.
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>);
    /// Advances the state like [`update`](Component::update), also given `y`, the outputs of
    /// this step's final evaluation (in output order, with the converged inputs). A component
    /// whose next state is already decided in its outputs (a controller's latches) overrides
    /// this to commit it without deciding twice. The assembly calls this method; the default
    /// calls [`update`](Component::update).
    fn update_with_outputs(&mut self, ctx: &StepCtx, u: Inputs<'_>, y: &[f64]) {
        let _ = y;
        self.update(ctx, u);
    }
    /// True when [`update`](Component::update) does nothing (the component has no state):
    /// the assembly then leaves it out of the commit. The default is false.
    fn stateless(&self) -> bool {
        false
    }
    /// A boxed copy (same parameters and state), so that an assembly can be cloned for
    /// parallel runs.
    fn clone_box(&self) -> Box<dyn Component>;
}

impl Clone for Box<dyn Component> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}
