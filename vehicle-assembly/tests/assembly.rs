#![allow(clippy::unwrap_used)]
#![allow(non_snake_case)]
//! Assembly checks and the run loop, on small test components registered here.

use plant_core::{
    params, BuildCtx, Component, InputPort, Inputs, OutputPort, Outputs, ParamError, StepCtx,
};
use plant_vehicle_assembly::{
    Assembly, AssemblyError, BuildOptions, FileResolver, NoSignals, Series, SignalSource, Topology,
};
use serde::Deserialize;
use serde_json::json;

mod topologies;

mod battery_ports {
    plant_core::ports! {
        inputs {
            /// Current, A.
            current: Current = 0.0;
        }
        outputs {
            /// Terminal voltage V = E - R I, V.
            voltage: Voltage = 0.0 => [current];
            /// Charge drawn, C (state).
            charge: Charge = 0.0 => [];
        }
    }
}

/// V = E - R I; charge integrates the current.
#[derive(Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Battery {
    emf_V: f64,
    r_ohm: f64,
    /// Declares the component stateless (the assembly must then skip its update).
    #[serde(default)]
    declare_stateless: bool,
    #[serde(skip)]
    q: f64,
}

impl Component for Battery {
    fn kind(&self) -> &'static str {
        "test.battery"
    }
    fn input_ports(&self) -> Vec<InputPort> {
        battery_ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        battery_ports::output_ports()
    }
    fn outputs(&self, _c: &StepCtx, u: Inputs<'_>, mut y: Outputs<'_>) {
        y.set(
            battery_ports::output::voltage,
            self.emf_V - self.r_ohm * u.get(battery_ports::input::current),
        );
        y.set(battery_ports::output::charge, self.q);
    }
    fn update(&mut self, c: &StepCtx, u: Inputs<'_>) {
        self.q += c.dt * u.get(battery_ports::input::current);
    }
    fn stateless(&self) -> bool {
        self.declare_stateless
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build_battery(
    _c: &BuildCtx<'_>,
    v: &serde_json::Value,
) -> Result<Box<dyn Component>, ParamError> {
    let b: Battery = params::from_value(v)?;
    params::check_positive("r_ohm", b.r_ohm)?;
    Ok(Box::new(b))
}
plant_core::register_component!("test.battery", "EMF behind a resistance", build_battery);

mod load_ports {
    plant_core::ports! {
        inputs {
            /// Bus voltage, V.
            voltage: Voltage = 0.0;
            /// Power demand, W.
            power: Power = 0.0, optional;
        }
        outputs {
            /// Current I = P / V, A.
            current: Current = 0.0 => [voltage, power];
        }
    }
}

/// Constant-power load.
#[derive(Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Load {
    power_W: f64,
}

impl Component for Load {
    fn kind(&self) -> &'static str {
        "test.load"
    }
    fn input_ports(&self) -> Vec<InputPort> {
        load_ports::input_ports()
    }
    fn output_ports(&self) -> Vec<OutputPort> {
        load_ports::output_ports()
    }
    fn outputs(&self, _c: &StepCtx, u: Inputs<'_>, mut y: Outputs<'_>) {
        let p = self.power_W + u.get(load_ports::input::power);
        y.set(
            load_ports::output::current,
            p / u.get(load_ports::input::voltage).max(1.0),
        );
    }
    fn update(&mut self, _c: &StepCtx, _u: Inputs<'_>) {}
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

fn build_load(_c: &BuildCtx<'_>, v: &serde_json::Value) -> Result<Box<dyn Component>, ParamError> {
    Ok(Box::new(params::from_value::<Load>(v)?))
}
plant_core::register_component!("test.load", "constant-power load", build_load);

struct NoFiles;
impl FileResolver for NoFiles {
    fn read(&self, _b: &str, r: &str) -> Result<(String, String), String> {
        Err(format!("{r}: no such file"))
    }
}

fn topo(v: serde_json::Value) -> Topology {
    Topology::from_json(&v.to_string()).unwrap()
}

fn loop_topology() -> serde_json::Value {
    json!({
        "name": "loop",
        "components": [
            {"id": "bat", "kind": "test.battery", "params": {"emf_V": 400.0, "r_ohm": 0.1}},
            {"id": "load", "kind": "test.load", "params": {"power_W": 50000.0}}
        ],
        "connections": [
            {"from": "bat.voltage", "to": "load.voltage"},
            {"from": "load.current", "to": "bat.current"}
        ]
    })
}

fn build(v: serde_json::Value) -> Result<Assembly, AssemblyError> {
    Assembly::build(&topo(v), &NoFiles, &NoSignals, &BuildOptions::default())
}

#[test]
fn algebraic_loop_matches_the_quadratic() {
    let mut a = build(loop_topology()).unwrap();
    a.step();
    a.evaluate();
    let i = a.value(a.output_slot("load.current").unwrap());
    // P = (E - R I) I  ->  R I^2 - E I + P = 0, smaller root
    let (e, r, p) = (400.0f64, 0.1f64, 50000.0f64);
    let expect = (e - (e * e - 4.0 * r * p).sqrt()) / (2.0 * r);
    assert!((i - expect).abs() < 1e-8, "{i} vs {expect}");
    assert!(
        a.schedule_summary().contains("loop"),
        "{}",
        a.schedule_summary()
    );
    assert_eq!(a.loop_stats().failures, 0);
    // warm start: later steps converge in few evaluations
    let before = a.loop_stats();
    for _ in 0..100 {
        a.step();
    }
    let after = a.loop_stats();
    assert!((after.evaluations - before.evaluations) as f64 / 100.0 <= 3.0);
}

#[test]
fn a_stateless_component_is_left_out_of_the_commit() {
    let mut v = loop_topology();
    v["components"][0]["params"]["declare_stateless"] = json!(true);
    let mut a = build(v).unwrap();
    a.run_steps(10, |_| {}).expect("finite");
    a.evaluate();
    // the update that would integrate the charge never ran; the loop still solves
    assert_eq!(a.value(a.output_slot("bat.charge").unwrap()), 0.0);
    assert!(a.value(a.output_slot("load.current").unwrap()) > 100.0);
}

#[test]
fn a_delay_breaks_the_loop() {
    let mut v = loop_topology();
    v["connections"][1]["delay"] = json!(1);
    let mut a = build(v).unwrap();
    assert!(!a.schedule_summary().contains("loop"));
    a.evaluate();
    // first step: delayed current is the start value 0 -> V = E
    assert_eq!(a.value(a.output_slot("bat.voltage").unwrap()), 400.0);
    a.commit();
    a.evaluate();
    let v1 = a.value(a.output_slot("bat.voltage").unwrap());
    assert!((v1 - (400.0 - 0.1 * 125.0)).abs() < 1e-9, "{v1}");
}

#[test]
fn state_integrates_with_the_step() {
    let mut a = build(loop_topology()).unwrap();
    a.run_steps(100, |_| {}).expect("finite");
    a.evaluate();
    let q = a.value(a.output_slot("bat.charge").unwrap());
    let i = a.value(a.output_slot("load.current").unwrap());
    assert!((q - i * 100.0 * 0.01).abs() < 1e-6);
}

#[test]
fn unknown_kind_lists_the_known_ones() {
    let mut v = loop_topology();
    v["components"][0]["kind"] = json!("test.batery");
    let e = build(v).unwrap_err().to_string();
    assert!(
        e.contains("unknown kind \"test.batery\"")
            && e.contains("test.battery")
            && e.contains("test.load"),
        "{e}"
    );
}

#[test]
fn unknown_port_lists_the_ports() {
    let mut v = loop_topology();
    v["connections"][0]["to"] = json!("load.volts");
    let e = build(v).unwrap_err().to_string();
    assert!(
        e.contains("connections[0].to")
            && e.contains("no input \"volts\"")
            && e.contains("voltage, power"),
        "{e}"
    );
    let mut v = loop_topology();
    v["connections"][0]["from"] = json!("batt.voltage");
    let e = build(v).unwrap_err().to_string();
    assert!(
        e.contains("no component \"batt\"") && e.contains("bat, load"),
        "{e}"
    );
}

#[test]
fn quantity_mismatch_is_refused() {
    let mut v = loop_topology();
    v["connections"][0]["from"] = json!("bat.charge");
    let e = build(v).unwrap_err().to_string();
    assert!(
        e.contains("cannot connect bat.charge") && e.contains("Charge") && e.contains("Voltage"),
        "{e}"
    );
}

#[test]
fn inputs_driven_twice_or_not_at_all() {
    let mut v = loop_topology();
    v["connections"]
        .as_array_mut()
        .unwrap()
        .push(json!({"from": "bat.voltage", "to": "load.voltage"}));
    let e = build(v).unwrap_err().to_string();
    assert!(
        e.contains("driven twice") && e.contains("load.voltage"),
        "{e}"
    );
    let mut v = loop_topology();
    v["connections"].as_array_mut().unwrap().remove(1);
    let e = build(v).unwrap_err().to_string();
    assert!(e.contains("not driven") && e.contains("bat.current"), "{e}");
}

#[test]
fn parameter_errors_name_component_and_path() {
    let mut v = loop_topology();
    v["components"][0]["params"]["r_ohm"] = json!(-1.0);
    let e = build(v).unwrap_err().to_string();
    assert!(
        e.contains("component \"bat\"") && e.contains("r_ohm") && e.contains("positive"),
        "{e}"
    );
    let mut v = loop_topology();
    v["components"][0]["params"] = json!("battery.json");
    let e = build(v).unwrap_err().to_string();
    assert!(e.contains("battery.json"), "{e}");
}

#[test]
fn overrides_apply_and_unknown_paths_fail() {
    let opts = BuildOptions {
        overrides: vec![("bat.r_ohm".into(), json!(0.2))],
        ..Default::default()
    };
    let mut a = Assembly::build(&topo(loop_topology()), &NoFiles, &NoSignals, &opts).unwrap();
    a.evaluate();
    let i = a.value(a.output_slot("load.current").unwrap());
    let expect = (400.0 - (160000.0f64 - 4.0 * 0.2 * 50000.0).sqrt()) / 0.4;
    assert!((i - expect).abs() < 1e-8);
    let opts = BuildOptions {
        overrides: vec![("bat.r".into(), json!(0.2))],
        ..Default::default()
    };
    let e = Assembly::build(&topo(loop_topology()), &NoFiles, &NoSignals, &opts)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("--set bat.r") && e.contains("r_ohm"), "{e}");
    let opts = BuildOptions {
        overrides: vec![("nope.r".into(), json!(0.2))],
        ..Default::default()
    };
    let e = Assembly::build(&topo(loop_topology()), &NoFiles, &NoSignals, &opts)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no component \"nope\""), "{e}");
}

struct OneSignal;
impl SignalSource for OneSignal {
    fn series(
        &self,
        signal: &str,
        _q: plant_core::Quantity,
    ) -> Result<Option<(Series, plant_core::Quantity)>, String> {
        Ok((signal == "extra_power").then(|| {
            (
                Series::new(
                    vec![0.0, 1.0, 2.0].into(),
                    vec![0.0, 10000.0, 10000.0].into(),
                )
                .unwrap(),
                plant_core::Quantity::Power,
            )
        }))
    }
    fn to_bus(&self, _s: &str, _q: plant_core::Quantity, v: f64) -> Result<f64, String> {
        Ok(v)
    }
}

#[test]
fn external_inputs_are_sampled_and_missing_signals_reported() {
    let mut v = loop_topology();
    v["inputs"] = json!([{"to": "load.power", "signal": "extra_power", "interp": "linear"}]);
    let mut a = Assembly::build(
        &topo(v.clone()),
        &NoFiles,
        &OneSignal,
        &BuildOptions::default(),
    )
    .unwrap();
    a.run_steps(50, |_| {}).expect("finite");
    a.evaluate();
    // t = 0.5 s -> 5 kW extra
    let i = a.value(a.output_slot("load.current").unwrap());
    let p = 55000.0f64;
    let expect = (400.0 - (160000.0 - 4.0 * 0.1 * p).sqrt()) / 0.2;
    assert!((i - expect).abs() < 1e-6, "{i} {expect}");
    v["inputs"] = json!([{"to": "bat.current", "signal": "battery_current"}]);
    v["connections"].as_array_mut().unwrap().remove(1);
    let e = Assembly::build(&topo(v), &NoFiles, &OneSignal, &BuildOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no signal \"battery_current\""), "{e}");
}
