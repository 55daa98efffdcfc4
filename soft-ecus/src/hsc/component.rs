//! `soft_ecus.hsc` as a [`Component`]: the ports and [`HscComponent`], a thin wrapper that
//! reads the ports into [`HscInputs`], writes [`HscOutputs`](super::HscOutputs) back and
//! commits the decided [`HscState`] through the `state_code` output (the model is [`Hsc`]).

use plant_core::codes::HscMode;
use plant_core::{BuildCtx, Component, Inputs, Outputs, ParamError, StepCtx};

use super::{Hsc, HscInputs, HscParams, HscState};
use crate::flag;

/// The ports of `soft_ecus.hsc`: the typed handles (`input::accel_pedal`,
/// `output::motor_torque_cmd`) a builder wires and their declarations.
pub mod ports {
    plant_core::ports! {
        inputs {
            /// Accelerator pedal of step k, %.
            accel_pedal: Percent = 0.0;
            /// Brake pedal of step k, %.
            brake_pedal: Percent = 0.0;
            /// Shaft (engine = motor) speed at t_k, rad/s.
            shaft_speed: AngularVelocity = 0.0;
            /// Vehicle speed at t_k, m/s.
            vehicle_speed: Velocity = 0.0;
            /// State of charge at t_k, %.
            soc: Percent = 0.0;
            /// Motor winding temperature at t_k, K (M1 derating).
            motor_temp: Temperature = 338.15;
            /// BMS state code ([`BmsState`]: 0 OFF, 1 PRECHARGE, 2 CLOSED, 3 FAULT).
            bms_state: Index = 1.0;
            /// BMS discharge current limit, A, positive.
            discharge_limit: Current = 0.0;
            /// BMS charge current limit, A, positive.
            charge_limit: Current = 0.0;
            /// Bus voltage of step k-1 (delay 1), V.
            bus_voltage_prev: Voltage = 0.0;
            /// MCU fault flag.
            mcu_fault: Flag = 0.0;
            /// Converter clutch locked flag.
            tc_locked: Flag = 0.0;
            /// Engaged gear index (0 neutral, 1..8).
            gear: Index = 1.0;
            /// Reported engine torque T_eng,rep (E14), Nm.
            engine_reported_torque: Torque = 0.0;
        }
        outputs {
            /// Engine commanded on, flag (H5).
            engine_on: Flag = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// Crank phase in progress (ECM does not fuel), flag (H10).
            crank_active: Flag = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// Engine torque request to the ECM, Nm (H6).
            engine_torque_request: Torque = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// Motor torque command, Nm, positive motoring (H7, H10).
            motor_torque_cmd: Torque = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// Friction brake torque, wheel total, Nm, >= 0 (H9).
            brake_torque: Torque = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// Logged hsc_mode code ([`HscMode`]): 0 off, 1 CD, 2 CS, 3 engine-only (forced, safe, SOC floor), 4 EV (H4).
            mode: Index = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// Motoring torque limit T_mot_max, Nm, >= 0 (H2).
            motor_torque_max: Torque = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// Generating torque limit T_gen_min, Nm, <= 0 (H2).
            motor_torque_min: Torque = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
            /// The state this step's decision leads to, packed as an integer (bits: HV seen,
            /// safe mode, SOC-floor latch, engine on, cranking; then the mode number): what
            /// `update` commits.
            state_code: Index = 0.0 => [accel_pedal, brake_pedal, shaft_speed, vehicle_speed, soc, motor_temp, bms_state, discharge_limit, charge_limit, bus_voltage_prev, mcu_fault, tc_locked, gear, engine_reported_torque];
        }
    }
}
use ports::{input, output};

/// `soft_ecus.hsc` as a [`Component`]: the model and nothing else.
#[derive(Debug, Clone)]
pub struct HscComponent {
    /// The plain controller the component steps.
    pub hsc: Hsc,
}

impl HscComponent {
    /// The registered kind ([`Hsc::KIND`]).
    pub const KIND: &'static str = Hsc::KIND;
}

fn read_inputs(u: &plant_core::FixedInputs<'_, { input::COUNT }>) -> HscInputs {
    HscInputs {
        accel_pedal_pct: u.get(input::accel_pedal),
        brake_pedal_pct: u.get(input::brake_pedal),
        shaft_speed_rad_s: u.get(input::shaft_speed),
        vehicle_speed_mps: u.get(input::vehicle_speed),
        soc_pct: u.get(input::soc),
        motor_temp_k: u.get(input::motor_temp),
        bms_state: u.get(input::bms_state),
        discharge_limit_a: u.get(input::discharge_limit),
        charge_limit_a: u.get(input::charge_limit),
        bus_voltage_prev_v: u.get(input::bus_voltage_prev),
        mcu_fault: u.flag(input::mcu_fault),
        tc_locked: u.flag(input::tc_locked),
        gear: u.get(input::gear),
        engine_reported_torque_nm: u.get(input::engine_reported_torque),
    }
}

/// Packs a state into the `state_code` output (exact in an f64): five flag bits, then the
/// mode's bus code.
fn encode_state(s: &HscState) -> f64 {
    let bits = s.hv_seen as u32
        | (s.safe as u32) << 1
        | (s.floor_latched as u32) << 2
        | (s.engine_on as u32) << 3
        | (s.cranking as u32) << 4
        | (s.mode.code() as u32) << 5;
    bits as f64
}

/// Unpacks [`encode_state`].
fn decode_state(code: f64) -> HscState {
    let bits = code as u32;
    HscState {
        hv_seen: bits & 1 != 0,
        safe: bits & 2 != 0,
        floor_latched: bits & 4 != 0,
        engine_on: bits & 8 != 0,
        cranking: bits & 16 != 0,
        // The code was written by encode_state from a valid mode.
        mode: HscMode::from_code((bits >> 5) as f64).unwrap_or(HscMode::Cd),
    }
}

impl Component for HscComponent {
    plant_core::component_basics!();
    fn outputs(&self, _ctx: &StepCtx, u: Inputs<'_>, y: Outputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        let mut y = y.fixed::<{ output::COUNT }>();
        let (o, next) = self.hsc.decide(&read_inputs(&u));
        y.set(output::state_code, encode_state(&next));
        y.set(output::engine_on, flag(o.engine_on));
        y.set(output::crank_active, flag(o.crank_active));
        y.set(output::engine_torque_request, o.engine_torque_request_nm);
        y.set(output::motor_torque_cmd, o.motor_torque_cmd_nm);
        y.set(output::brake_torque, o.brake_torque_nm);
        y.set(output::mode, o.mode_id);
        y.set(output::motor_torque_max, o.motor_torque_max_nm);
        y.set(output::motor_torque_min, o.motor_torque_min_nm);
    }
    fn update(&mut self, _ctx: &StepCtx, u: Inputs<'_>) {
        let u = u.fixed::<{ input::COUNT }>();
        self.hsc.update(&read_inputs(&u));
    }
    fn update_with_outputs(&mut self, _ctx: &StepCtx, _u: Inputs<'_>, y: &[f64]) {
        let y = plant_core::fixed_outputs::<{ output::COUNT }>(y);
        // The decision of this step is in the outputs: commit it without deciding again.
        self.hsc
            .set_state(decode_state(y[output::state_code.index()]));
    }
}

fn build(
    _ctx: &BuildCtx<'_>,
    params: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let p: HscParams = plant_core::params::from_value(params)?;
    Ok(Box::new(HscComponent { hsc: Hsc::new(p)? }))
}
plant_core::register_component!(
    HscComponent::KIND,
    "Reference rule-based supervisory controller: modes, engine on/off, torque split, regeneration, cranking (H1-H10)",
    build
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hsc::tests::{at, params_value};
    use plant_core::codes::BmsState;
    #[test]
    fn state_code_round_trips_and_commits_the_same_state() {
        for bits in 0u32..32 {
            for &mode in HscMode::FORCEABLE {
                let s = HscState {
                    hv_seen: bits & 1 != 0,
                    safe: bits & 2 != 0,
                    floor_latched: bits & 4 != 0,
                    engine_on: bits & 8 != 0,
                    cranking: bits & 16 != 0,
                    mode,
                };
                assert_eq!(decode_state(encode_state(&s)), s);
            }
        }
        let mut a = crate::hsc::tests::hsc(None);
        let mut u = at(&a, 3000.0, 5.0);
        u.accel_pedal_pct = 90.0;
        let mut b = a.clone();
        a.update(&u);
        let (_, next) = b.decide(&u);
        b.set_state(decode_state(encode_state(&next)));
        assert_eq!(a.state(), b.state());
    }

    #[test]
    fn component_contract() {
        let kind = plant_core::find_kind(HscComponent::KIND).expect("registered");
        let mut c = (kind.build)(
            &BuildCtx {
                id: "hsc",
                dt: 0.01,
            },
            &params_value(None),
        )
        .expect("builds");
        let ins: Vec<_> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
        assert_eq!(
            ins,
            [
                "accel_pedal",
                "brake_pedal",
                "shaft_speed",
                "vehicle_speed",
                "soc",
                "motor_temp",
                "bms_state",
                "discharge_limit",
                "charge_limit",
                "bus_voltage_prev",
                "mcu_fault",
                "tc_locked",
                "gear",
                "engine_reported_torque"
            ]
        );
        let outs = c.output_ports();
        let names: Vec<_> = outs.iter().map(|p| p.name.to_string()).collect();
        assert_eq!(
            names,
            [
                "engine_on",
                "crank_active",
                "engine_torque_request",
                "motor_torque_cmd",
                "brake_torque",
                "mode",
                "motor_torque_max",
                "motor_torque_min",
                "state_code"
            ]
        );
        // Every output reads every input.
        let all: Vec<usize> = (0..input::COUNT).collect();
        assert!(outs.iter().all(|p| p.feedthrough == all));
        let mut plain = crate::hsc::tests::hsc(None);
        let mut y = [0.0; output::COUNT];
        for k in 0..300u64 {
            let ctx = StepCtx {
                t: k as f64 * 0.01,
                dt: 0.01,
                step: k,
            };
            let n = 10.0 * k as f64;
            let mut pu = at(&plain, n, 3.0);
            pu.bms_state = if k < 60 {
                BmsState::Precharge
            } else {
                BmsState::Closed
            }
            .code();
            pu.accel_pedal_pct = (k % 100) as f64;
            pu.brake_pedal_pct = if k % 100 > 80 { 20.0 } else { 0.0 };
            let u = [
                pu.accel_pedal_pct,
                pu.brake_pedal_pct,
                pu.shaft_speed_rad_s,
                pu.vehicle_speed_mps,
                pu.soc_pct,
                pu.motor_temp_k,
                pu.bms_state,
                pu.discharge_limit_a,
                pu.charge_limit_a,
                pu.bus_voltage_prev_v,
                0.0,
                1.0,
                pu.gear,
                pu.engine_reported_torque_nm,
            ];
            c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
            c.update(&ctx, Inputs::new(&u));
            let o = plain.step(&pu);
            assert_eq!(y[output::mode.index()], o.mode_id);
            assert_eq!(y[output::motor_torque_cmd.index()], o.motor_torque_cmd_nm);
            assert_eq!(y[output::brake_torque.index()], o.brake_torque_nm);
            assert_eq!(
                y[output::engine_on.index()],
                if o.engine_on { 1.0 } else { 0.0 }
            );
        }
    }
}
