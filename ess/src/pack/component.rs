//! The `ess.thevenin` component: the ports of [`Pack`] and its [`Component`] impl, a thin
//! wrapper over the plain API ([`Pack::terminal_voltage`], [`Pack::step`], ...).

use plant_core::{Component, Inputs, Outputs, ParamError, StepCtx};

use super::Pack;

/// The ports of `ess.thevenin`: the typed handles (`input::current`, `output::voltage`) a
/// builder wires and their declarations.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// Pack current, A, positive discharging.
            current: Current = 0.0;
            /// Ambient temperature, K.
            ambient_temp: Temperature = 298.15, optional;
        }
        outputs {
            /// Pack terminal voltage Ns (OCV - i R0 - V1 - V2), V.
            voltage: Voltage = 0.0 => [current];
            /// State of charge, % (0..100).
            soc: Percent = 0.0 => [];
            /// Cell (pack) temperature, K.
            cell_temp: Temperature = 298.15 => [];
            /// Zero-current pack voltage Ns (OCV - V1 - V2), V.
            ocv_voltage: Voltage = 0.0 => [];
            /// Pack open-circuit voltage Ns OCV(SOC), V.
            ocv: Voltage = 0.0 => [];
            /// Pack heat Q of B5/B6, W (positive heating the pack).
            heat: Power = 0.0 => [current];
            /// HV isolation resistance, ohm.
            insulation_resistance: Resistance = 5.0e6 => [];
        }
    }
}

impl Component for Pack {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ ports::input::COUNT }>();
        let mut y = y.fixed::<{ ports::output::COUNT }>();
        let i = u.get(ports::input::current);
        y.set(ports::output::voltage, self.terminal_voltage(i));
        y.set(ports::output::soc, self.soc_pct());
        y.set(ports::output::cell_temp, self.cell_temp_k());
        y.set(ports::output::ocv_voltage, self.ocv_voltage());
        y.set(ports::output::ocv, self.ocv());
        y.set(ports::output::heat, self.heat(i));
        y.set(
            ports::output::insulation_resistance,
            self.params.insulation_resistance_ohm,
        );
    }
    fn state_outputs(&self, _ctx: &StepCtx, _u: Inputs<'_>, y: Outputs<'_>) {
        let mut y = y.fixed::<{ ports::output::COUNT }>();
        y.set(ports::output::soc, self.soc_pct());
        y.set(ports::output::cell_temp, self.cell_temp_k());
        y.set(ports::output::ocv_voltage, self.ocv_voltage());
        y.set(ports::output::ocv, self.ocv());
        y.set(
            ports::output::insulation_resistance,
            self.params.insulation_resistance_ohm,
        );
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ ports::input::COUNT }>();
        self.step(
            ctx.dt,
            u.get(ports::input::current),
            u.get(ports::input::ambient_temp),
        );
    }
}

fn build_thevenin(
    _ctx: &plant_core::BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(Pack::from_json(params)?))
}

plant_core::register_component!(
    Pack::KIND,
    "Thevenin 1-RC / 2-RC cell model scaled to a pack, coulomb counting, lumped thermal model",
    build_thevenin
);
