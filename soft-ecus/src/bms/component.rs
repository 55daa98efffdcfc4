//! `soft_ecus.bms` as a [`Component`]: the ports and [`BmsComponent`], a thin wrapper that
//! reads the ports into [`BmsInputs`] and writes [`BmsOutputs`](super::BmsOutputs) back (the
//! model is [`Bms`]).

use plant_core::{BuildCtx, Component, Inputs, Outputs, ParamError, StepCtx};

use super::{Bms, BmsInputs, BmsParams};
use crate::flag;

/// The ports of `soft_ecus.bms`: the typed handles (`input::soc`, `output::state`) a builder
/// wires and their declarations.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// State of charge at t_k, %.
            soc: Percent = 0.0;
            /// Cell temperature at t_k, K.
            cell_temp: Temperature = 298.15;
            /// Zero-current pack voltage Ns (OCV - V1 - V2) at t_k, V (V_pack of Q1 and Q4).
            ocv_voltage: Voltage = 0.0;
            /// Pack current of step k-1 (delay 1), A, positive discharging.
            pack_current_prev: Current = 0.0;
            /// Pack terminal voltage of step k-1 (delay 1), V.
            pack_voltage_prev: Voltage = 0.0;
            /// HV insulation resistance, ohm (unconnected: healthy 5 Mohm).
            insulation_resistance: Resistance = 5e6, optional;
            /// MCU fault (U3), flag.
            mcu_fault: Flag = 0.0, optional;
            /// HV shutdown request (MCU U3 or HSC), flag; treated as a fault (latched FAULT).
            shutdown_request: Flag = 0.0, optional;
        }
        outputs {
            /// BMS state: 0 OFF, 1 PRECHARGE, 2 CLOSED, 3 FAULT (Q2).
            state: Index = 1.0 => [];
            /// Main contactors closed (1), including the opening delay after a fault (Q2).
            contactors_closed: Flag = 0.0 => [];
            /// Precharge current drawn from the pack while PRECHARGE, else 0, A, positive discharging (Q1).
            precharge_current: Current = 0.0 => [ocv_voltage];
            /// Precharge (DC-link) voltage state V_bus, V (Q1; held after the precharge).
            precharge_voltage: Voltage = 0.0 => [];
            /// Discharge current limit, A, positive (Q3).
            discharge_limit: Current = 0.0 => [soc, cell_temp];
            /// Charge current limit, A, positive (Q3).
            charge_limit: Current = 0.0 => [soc, cell_temp];
            /// Pack resistance estimate, ohm (Q5).
            resistance_estimate: Resistance = 0.1344 => [];
            /// Fault code: 0 none, 1 precharge timeout, 2/3 over-current discharge/charge, 4/5 cell over/under voltage, 6 over-temperature, 7 insulation, 8 MCU fault, 9 shutdown request.
            fault_code: Index = 0.0 => [];
        }
    }
}
use ports::{input, output};

/// `soft_ecus.bms` as a [`Component`]: the model and nothing else.
#[derive(Debug, Clone)]
pub struct BmsComponent {
    /// The plain controller the component steps.
    pub bms: Bms,
}

impl BmsComponent {
    /// The registered kind ([`Bms::KIND`]).
    pub const KIND: &'static str = Bms::KIND;
}

fn read_inputs(u: &plant_core::FixedInputs<'_, { input::COUNT }>) -> BmsInputs {
    BmsInputs {
        soc_pct: u.get(input::soc),
        cell_temp_k: u.get(input::cell_temp),
        ocv_voltage_v: u.get(input::ocv_voltage),
        pack_current_prev_a: u.get(input::pack_current_prev),
        pack_voltage_prev_v: u.get(input::pack_voltage_prev),
        insulation_resistance_ohm: u.get(input::insulation_resistance),
        mcu_fault: u.flag(input::mcu_fault),
        shutdown_request: u.flag(input::shutdown_request),
    }
}

impl Component for BmsComponent {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let o = self.bms.outputs(&read_inputs(&u));
        y.set(output::state, o.state.code());
        y.set(output::contactors_closed, flag(o.contactors_closed));
        y.set(output::precharge_current, o.precharge_current_a);
        y.set(output::precharge_voltage, o.precharge_voltage_v);
        y.set(output::discharge_limit, o.discharge_limit_a);
        y.set(output::charge_limit, o.charge_limit_a);
        y.set(output::resistance_estimate, o.resistance_estimate_ohm);
        y.set(output::fault_code, o.fault.code());
    }
    fn update(&mut self, ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.bms.update(ctx.dt, &read_inputs(&u));
    }
    fn update_with_outputs(&mut self, ctx: &StepCtx, u: Inputs<'_>, y: &[f64]) {
        let u = u.fixed::<{ input::COUNT }>();
        let y = plant_core::fixed_outputs::<{ output::COUNT }>(y);
        // The step's limits are outputs already: the update does not read the tables again.
        let limits = (
            y[output::discharge_limit.index()],
            y[output::charge_limit.index()],
        );
        self.bms
            .update_with_limits(ctx.dt, &read_inputs(&u), Some(limits));
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p: BmsParams = plant_core::params::from_value(params)?;
    Ok(Box::new(BmsComponent { bms: Bms::new(p)? }))
}

plant_core::register_component!(
    BmsComponent::KIND,
    "Battery management: precharge, contactors, current limits, protections, resistance estimate (Q1-Q5)",
    build
);

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.01;

    fn params_value() -> serde_json::Value {
        let f =
            |s: &str| serde_json::from_str::<serde_json::Value>(s).expect("reference file parses");
        serde_json::json!({
            "bms": f(include_str!("../../../data/reference/wsu_p2/bms.json")),
            "ess": f(include_str!("../../../data/reference/wsu_p2/ess.json")),
            "mcu": f(include_str!("../../../data/reference/wsu_p2/mcu.json")),
        })
    }

    fn reference_bms() -> Bms {
        let p: BmsParams = plant_core::params::from_value(&params_value()).expect("schema");
        Bms::new(p).expect("valid")
    }

    #[test]
    fn component_contract() {
        let kind = plant_core::find_kind(BmsComponent::KIND).expect("registered");
        let mut c = (kind.build)(&BuildCtx { id: "bms", dt: DT }, &params_value()).expect("builds");
        let ins: Vec<_> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
        assert_eq!(
            ins,
            [
                "soc",
                "cell_temp",
                "ocv_voltage",
                "pack_current_prev",
                "pack_voltage_prev",
                "insulation_resistance",
                "mcu_fault",
                "shutdown_request"
            ]
        );
        let outs = c.output_ports();
        let names: Vec<_> = outs.iter().map(|p| p.name.to_string()).collect();
        assert_eq!(
            names,
            [
                "state",
                "contactors_closed",
                "precharge_current",
                "precharge_voltage",
                "discharge_limit",
                "charge_limit",
                "resistance_estimate",
                "fault_code"
            ]
        );
        assert!(outs[0].feedthrough.is_empty());
        assert_eq!(outs[2].feedthrough, vec![input::ocv_voltage.index()]);
        assert_eq!(outs[4].feedthrough, vec![0, 1]);
        let ports = c.input_ports();
        assert!(ports[5].optional && ports[5].start == 5e6);
        let mut u = [0.0; input::COUNT];
        u[input::soc.index()] = 50.0;
        u[input::cell_temp.index()] = 298.15;
        u[input::ocv_voltage.index()] = 370.0;
        u[input::pack_voltage_prev.index()] = 370.0;
        u[input::insulation_resistance.index()] = 5e6;
        let mut y = [0.0; output::COUNT];
        let mut plain = reference_bms();
        for k in 0..80u64 {
            let ctx = StepCtx {
                t: k as f64 * DT,
                dt: DT,
                step: k,
            };
            c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
            c.update(&ctx, Inputs::new(&u));
            let o = plain.step(DT, &read_inputs(&Inputs::new(&u).fixed()));
            assert_eq!(y[output::state.index()], o.state.code());
            assert_eq!(y[output::precharge_current.index()], o.precharge_current_a);
        }
        assert_eq!(y[output::state.index()], 2.0);
        assert_eq!(y[output::contactors_closed.index()], 1.0);
        assert!((y[output::discharge_limit.index()] - 300.0).abs() < 1.0);
    }
}
