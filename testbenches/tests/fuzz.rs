//! Fuzz-style properties of topologies and parameters: mutated shipped topologies (vehicles and
//! benches), random parameter values and random topology text go through
//! `Topology::from_json` and `Assembly::build` without a panic; an assembly that builds steps
//! (at most a few hundred steps: bounded time by construction) without a panic, whatever values
//! its mutated model produces; every rejection is an error whose message names the place (a
//! topology path, a component, the step, an override) and stays short.
//!
//! `P2SIM_FUZZ_CASES=N` sets the number of cases of every property (`scripts/fuzz.sh`).
#![allow(clippy::unwrap_used)]

use std::sync::LazyLock;

use plant_data::Log;
use plant_testbenches as _; // names every component crate: the registry keeps their kinds
use plant_testbenches::resolver::Resolver;
use plant_testbenches::source::LogSource;
use plant_vehicle_assembly::resolve::resolve_params;
use plant_vehicle_assembly::{Assembly, AssemblyError, BuildOptions, Topology};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::TestCaseError;
use serde_json::Value;

/// Longest error message accepted, bytes.
const MAX_MESSAGE: usize = 4000;
/// Steps an assembly that builds is run for.
const STEPS: usize = 200;
/// Where an error may say it is: one of these appears in every message.
const PLACES: &[&str] = &[
    "components[",
    "connections[",
    "inputs[",
    "record[",
    "component \"",
    "topology",
    "time_step_s",
    "--set",
    "inputs not driven",
];

/// `default` cases unless `P2SIM_FUZZ_CASES` says otherwise.
fn config(default: u32) -> ProptestConfig {
    let cases = std::env::var("P2SIM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        cases,
        // A shrink step builds an assembly: keep the search bounded.
        max_shrink_iters: 512,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------------------------
// The shipped topologies and the logs they run on

/// The UDDS cycle as a log (what `p2sim run` drives a vehicle with).
static UDDS: LazyLock<Log> = LazyLock::new(|| {
    plant_cycles::Cycle::builtin("udds")
        .unwrap()
        .to_log()
        .unwrap()
});

/// The UDDS log with every other LOG_SCHEMA signal as a constant (what a bench reads).
static BENCH_LOG: LazyLock<Log> = LazyLock::new(|| {
    let mut log = UDDS.clone();
    for s in plant_data::signals() {
        if s.name == "time" || log.has(s.name) {
            continue;
        }
        let v = match s.name {
            "accel_pedal" | "accel_pedal_2" | "throttle" => 20.0,
            "brake_pedal" | "road_grade" | "distance" | "fuel_used" => 0.0,
            "ambient_temp" | "battery_temp" => 25.0,
            "ambient_pressure" => 101.3,
            "shift_lever" | "gear" => 3.0,
            "tc_lockup" | "hsc_mode" => 1.0,
            "engine_speed" => 1500.0,
            "engine_torque" => 60.0,
            "manifold_pressure" => 60.0,
            "air_mass_flow" => 12.0,
            "fuel_rate" => 1.0,
            "motor_speed" | "trans_output_speed" => 1500.0,
            "motor_torque_cmd" | "motor_torque" => 40.0,
            "motor_temp" => 50.0,
            "battery_voltage" => 350.0,
            "battery_soc" => 60.0,
            "battery_current" | "mcu_dc_current" => 20.0,
            "dcdc_current" => 3.0,
            _ => 0.5 * (s.range.0 + s.range.1),
        };
        log = log.with_constant(s.name, v);
    }
    log
});

const VEHICLES: &[&str] = &["wsu_p2", "bmw_i3"];
const BENCHES: &[&str] = &[
    "ess",
    "emachine",
    "edrive",
    "engine",
    "drivetrain",
    "vehicle",
];

/// The base topologies as JSON, and whether each is a bench (fed by [`BENCH_LOG`]).
static BASES: LazyLock<Vec<(Value, bool)>> = LazyLock::new(|| {
    let mut out = Vec::new();
    for v in VEHICLES {
        let t = plant_testbenches::run::load_vehicle(v).unwrap();
        out.push((serde_json::to_value(&t).unwrap(), false));
    }
    for b in BENCHES {
        let t = plant_testbenches::bench::bench(b)
            .unwrap()
            .topology(None)
            .unwrap();
        out.push((serde_json::to_value(&t).unwrap(), true));
    }
    out
});

// ---------------------------------------------------------------------------------------------
// Checks

fn check_error(e: &AssemblyError, what: &str) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(!msg.is_empty(), "{}: empty message for {:?}", what, e);
    prop_assert!(
        msg.len() < MAX_MESSAGE,
        "{}: message of {} bytes: {}...",
        what,
        msg.len(),
        msg.chars().take(400).collect::<String>()
    );
    prop_assert!(
        PLACES.iter().any(|p| msg.contains(p)),
        "{}: the message names no place: {}",
        what,
        msg
    );
    Ok(())
}

/// Parses `text`, builds it on `log` with `overrides`, and steps what builds.
fn build_and_run(
    text: &str,
    log: &Log,
    overrides: Vec<(String, Value)>,
    what: &str,
) -> Result<(), TestCaseError> {
    let topo = match Topology::from_json(text) {
        Ok(t) => t,
        Err(message) => {
            let e = AssemblyError::Topology {
                file: "fuzz.json".into(),
                message,
            };
            return check_error(&e, what);
        }
    };
    let source = LogSource::new(log);
    let opts = BuildOptions {
        base: String::new(),
        overrides,
    };
    match Assembly::build(&topo, &Resolver, &source, &opts) {
        Ok(mut asm) => {
            prop_assert!(
                asm.dt() > 0.0 && asm.dt().is_finite(),
                "{}: dt {}",
                what,
                asm.dt()
            );
            asm.set_start_time(log.time[0]);
            for _ in 0..STEPS {
                asm.evaluate();
                asm.commit();
            }
            prop_assert_eq!(asm.steps(), STEPS as u64, "{}", what);
            // A mutated model may produce any value, but reading it must work.
            let _ = asm.first_non_finite();
            for c in asm.record_columns() {
                let _ = asm.value(c.slot);
            }
            Ok(())
        }
        Err(e) => check_error(&e, what),
    }
}

// ---------------------------------------------------------------------------------------------
// Edits of a topology

/// A short description of a (possibly long) text.
fn short(s: &str) -> String {
    s.chars().take(300).collect()
}

/// Text for a kind, a port, an id or a signal.
fn junk() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(String::new()),
        Just(".".to_string()),
        Just("x.".to_string()),
        Just(".y".to_string()),
        Just("a.b.c".to_string()),
        Just("ess".to_string()),
        Just("ess.voltage".to_string()),
        Just("chassis.vehicle_speed".to_string()),
        Just("builtin:wsu_p2/ess.json".to_string()),
        Just("builtin:nope.json".to_string()),
        Just("nope.json".to_string()),
        Just("x".repeat(300)),
        Just("y".repeat(5000)),
        Just("é".repeat(100)),
        "[a-z_.]{1,16}",
        "\\PC{0,12}",
    ]
}

/// Any small JSON value: what a field holds after a bad edit.
fn junk_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<f64>().prop_map(Value::from),
        Just(Value::from(1e308)),
        Just(Value::from(-1e308)),
        Just(Value::from(0.0)),
        Just(Value::from(-1.0)),
        Just(Value::from(4_000_000_000u64)),
        junk().prop_map(Value::from),
    ];
    leaf.prop_recursive(3, 12, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::from),
            prop::collection::btree_map("[a-z_]{1,8}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// A number for a parameter: ordinary, absurd, or the old value scaled.
#[derive(Debug, Clone)]
enum Num {
    Set(f64),
    Scale(f64),
}

fn num() -> impl Strategy<Value = Num> {
    prop_oneof![
        prop_oneof![
            Just(0.0),
            Just(-1.0),
            Just(1.0),
            Just(1e308),
            Just(-1e308),
            Just(1e-308),
            Just(1e9),
            Just(-1e9),
            Just(1e-9),
            Just(4e9),
            -1e4f64..1e4,
            any::<f64>(),
        ]
        .prop_map(Num::Set),
        prop_oneof![
            Just(0.0),
            Just(-1.0),
            Just(10.0),
            Just(0.1),
            Just(1e6),
            Just(1e-6),
            Just(1.01),
            0.5f64..2.0,
        ]
        .prop_map(Num::Scale),
    ]
}

/// What a port path becomes.
#[derive(Debug, Clone)]
enum PathEdit {
    /// Any text.
    Text(String),
    /// The same component, another port name.
    Port(String),
    /// Another component, the same port name.
    Id(String),
    /// Another path of the topology.
    Other(Index),
}

fn path_edit() -> impl Strategy<Value = PathEdit> {
    prop_oneof![
        junk().prop_map(PathEdit::Text),
        prop_oneof![
            Just("voltage".to_string()),
            Just("soc".to_string()),
            Just("vehicle_speed".to_string()),
            Just("current".to_string()),
            Just("torque_cmd".to_string()),
            junk()
        ]
        .prop_map(PathEdit::Port),
        prop_oneof![
            Just("ess".to_string()),
            Just("bus".to_string()),
            Just("chassis".to_string()),
            Just("em".to_string()),
            junk()
        ]
        .prop_map(PathEdit::Id),
        any::<Index>().prop_map(PathEdit::Other),
    ]
}

#[derive(Debug, Clone)]
enum Edit {
    DeleteComponent(Index),
    DuplicateComponent(Index),
    RenameComponent(Index, String),
    Kind(Index, String),
    /// A connection's `from` (true) or `to`.
    ConnectionPath(Index, bool, PathEdit),
    InputPath(Index, PathEdit),
    RecordPath(Index, PathEdit),
    DeleteConnection(Index),
    DuplicateConnection(Index),
    DeleteInput(Index),
    DuplicateInput(Index),
    Delay(Index, Value),
    TimeStep(Value),
    Params(Index, Value),
    /// A numeric leaf of a component's resolved parameters.
    Leaf(Index, Index, Num),
    /// Any leaf of a component's resolved parameters, replaced by junk.
    LeafJunk(Index, Index, Value),
    /// A key of a component's resolved parameters removed.
    DropKey(Index, Index),
    InputField(Index, &'static str, Value),
    RecordSignal(Index, String),
    Top(&'static str, Value),
}

fn edit() -> impl Strategy<Value = Edit> {
    let delay = prop_oneof![
        any::<u32>().prop_map(Value::from),
        Just(Value::from(4_000_000_000u32)),
        Just(Value::from(u32::MAX)),
        Just(Value::from(1_000_000u32)),
        Just(Value::from(1_000_001u32)),
        Just(Value::from(0u32)),
        Just(Value::from(1u32)),
        Just(Value::from(-1)),
        Just(Value::from(1.5)),
        Just(Value::from(4e9)),
        Just(Value::from("1")),
    ];
    let dt = prop_oneof![
        Just(Value::from(1e-12)),
        Just(Value::from(1e9)),
        Just(Value::from(-1.0)),
        Just(Value::from(0.0)),
        Just(Value::from(1e308)),
        Just(Value::from(5e-324)),
        Just(Value::from(1e-4)),
        Just(Value::from(9.9e-5)),
        Just(Value::from(1.0)),
        Just(Value::from(1.0000001)),
        Just(Value::from(0.02)),
        Just(Value::from(0.1)),
        Just(Value::from("0.01")),
        (1e-4f64..1.0).prop_map(Value::from),
        any::<f64>().prop_map(Value::from),
    ];
    let input_field = prop_oneof![
        Just("signal"),
        Just("interp"),
        Just("default"),
        Just("delay_s"),
        Just("window_s"),
        Just("to"),
        Just("extra"),
    ];
    let input_value = prop_oneof![
        junk_json(),
        Just(Value::from("linear")),
        Just(Value::from("slope")),
        Just(Value::from("cubic")),
        Just(Value::from(1e308)),
        Just(Value::from(-1e308)),
        Just(Value::from(-5.0)),
        Just(Value::from(1e9)),
        Just(Value::from("battery_current")),
        Just(Value::from("vehicle_speed")),
        Just(Value::from("no_such_signal")),
    ];
    prop_oneof![
        any::<Index>().prop_map(Edit::DeleteComponent),
        any::<Index>().prop_map(Edit::DuplicateComponent),
        (any::<Index>(), junk()).prop_map(|(i, s)| Edit::RenameComponent(i, s)),
        (
            any::<Index>(),
            prop_oneof![
                prop::sample::select(plant_testbenches::EXPECTED_KINDS).prop_map(str::to_string),
                junk()
            ]
        )
            .prop_map(|(i, s)| Edit::Kind(i, s)),
        (any::<Index>(), any::<bool>(), path_edit())
            .prop_map(|(i, f, p)| Edit::ConnectionPath(i, f, p)),
        (any::<Index>(), path_edit()).prop_map(|(i, p)| Edit::InputPath(i, p)),
        (any::<Index>(), path_edit()).prop_map(|(i, p)| Edit::RecordPath(i, p)),
        any::<Index>().prop_map(Edit::DeleteConnection),
        any::<Index>().prop_map(Edit::DuplicateConnection),
        any::<Index>().prop_map(Edit::DeleteInput),
        any::<Index>().prop_map(Edit::DuplicateInput),
        (any::<Index>(), delay).prop_map(|(i, v)| Edit::Delay(i, v)),
        dt.prop_map(Edit::TimeStep),
        (any::<Index>(), junk_json()).prop_map(|(i, v)| Edit::Params(i, v)),
        (any::<Index>(), any::<Index>(), num()).prop_map(|(i, j, n)| Edit::Leaf(i, j, n)),
        (any::<Index>(), any::<Index>(), num()).prop_map(|(i, j, n)| Edit::Leaf(i, j, n)),
        (any::<Index>(), any::<Index>(), num()).prop_map(|(i, j, n)| Edit::Leaf(i, j, n)),
        (any::<Index>(), any::<Index>(), junk_json()).prop_map(|(i, j, v)| Edit::LeafJunk(i, j, v)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, j)| Edit::DropKey(i, j)),
        (any::<Index>(), input_field, input_value).prop_map(|(i, f, v)| Edit::InputField(i, f, v)),
        (any::<Index>(), junk()).prop_map(|(i, s)| Edit::RecordSignal(i, s)),
        (
            prop_oneof![
                Just("name"),
                Just("components"),
                Just("connections"),
                Just("inputs"),
                Just("record"),
                Just("extra")
            ],
            junk_json()
        )
            .prop_map(|(k, v)| Edit::Top(k, v)),
    ]
}

/// The array at `key` of the topology (empty when absent or not an array).
fn list<'a>(v: &'a mut Value, key: &str) -> Option<&'a mut Vec<Value>> {
    v.get_mut(key)
        .and_then(Value::as_array_mut)
        .filter(|a| !a.is_empty())
}

/// Every port path of the topology (connections, inputs, record).
fn all_paths(v: &Value) -> Vec<String> {
    let mut out = Vec::new();
    for (key, fields) in [
        ("connections", &["from", "to"][..]),
        ("inputs", &["to"][..]),
        ("record", &["from"][..]),
    ] {
        if let Some(a) = v.get(key).and_then(Value::as_array) {
            for x in a {
                for f in fields {
                    if let Some(s) = x.get(*f).and_then(Value::as_str) {
                        out.push(s.to_string());
                    }
                }
            }
        }
    }
    out
}

fn edit_path(old: &str, e: &PathEdit, paths: &[String]) -> String {
    let (id, port) = old.split_once('.').unwrap_or((old, ""));
    match e {
        PathEdit::Text(s) => s.clone(),
        PathEdit::Port(p) => format!("{id}.{p}"),
        PathEdit::Id(i) => format!("{i}.{port}"),
        PathEdit::Other(k) if !paths.is_empty() => paths[k.index(paths.len())].clone(),
        PathEdit::Other(_) => old.to_string(),
    }
}

/// Changes entry `i` of the list `key` through `f` (when it is an object).
fn edit_entry(v: &mut Value, key: &str, i: &Index, f: impl FnOnce(&mut Value)) {
    if let Some(a) = list(v, key) {
        let k = i.index(a.len());
        if a[k].is_object() {
            f(&mut a[k]);
        }
    }
}

/// Every leaf of `v` as a JSON pointer, with whether it is a number.
fn leaves(v: &Value) -> Vec<(String, bool)> {
    fn walk(v: &Value, here: &mut String, out: &mut Vec<(String, bool)>) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    let n = here.len();
                    here.push('/');
                    here.push_str(&k.replace('~', "~0").replace('/', "~1"));
                    walk(x, here, out);
                    here.truncate(n);
                }
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    let n = here.len();
                    here.push_str(&format!("/{i}"));
                    walk(x, here, out);
                    here.truncate(n);
                }
            }
            _ => out.push((here.clone(), v.is_number())),
        }
    }
    let mut out = Vec::new();
    walk(v, &mut String::new(), &mut out);
    out
}

/// The resolved (inline) parameters of component `i`, or `None` when they do not resolve.
fn resolved(v: &Value, i: usize) -> Option<(String, Value)> {
    let c = v.get("components")?.as_array()?.get(i)?;
    let id = c.get("id")?.as_str()?.to_string();
    let params = c
        .get("params")
        .cloned()
        .unwrap_or(Value::Object(Default::default()));
    let (p, _) = resolve_params(&Resolver, &id, "", &params).ok()?;
    Some((id, p))
}

/// Replaces the parameters of component `i` by its resolved parameters changed by `f` at a
/// leaf chosen by `j` (numbers only when `numbers`).
fn edit_leaf(v: &mut Value, i: &Index, j: &Index, numbers: bool, f: impl FnOnce(&mut Value)) {
    let Some(n) = v.get("components").and_then(Value::as_array).map(Vec::len) else {
        return;
    };
    if n == 0 {
        return;
    }
    let ci = i.index(n);
    let Some((_, mut p)) = resolved(v, ci) else {
        return;
    };
    let ls: Vec<String> = leaves(&p)
        .into_iter()
        .filter(|(_, is_num)| *is_num || !numbers)
        .map(|(l, _)| l)
        .collect();
    if ls.is_empty() {
        return;
    }
    if let Some(slot) = p.pointer_mut(&ls[j.index(ls.len())]) {
        f(slot);
    }
    v["components"][ci]["params"] = p;
}

fn apply(v: &mut Value, e: &Edit) {
    let paths = all_paths(v);
    match e {
        Edit::DeleteComponent(i) => {
            if let Some(a) = list(v, "components") {
                let k = i.index(a.len());
                a.remove(k);
            }
        }
        Edit::DuplicateComponent(i) => {
            if let Some(a) = list(v, "components") {
                let k = i.index(a.len());
                let c = a[k].clone();
                a.push(c);
            }
        }
        Edit::RenameComponent(i, s) => {
            edit_entry(v, "components", i, |c| c["id"] = Value::from(s.clone()))
        }
        Edit::Kind(i, s) => edit_entry(v, "components", i, |c| c["kind"] = Value::from(s.clone())),
        Edit::ConnectionPath(i, from, p) => {
            let f = if *from { "from" } else { "to" };
            edit_entry(v, "connections", i, |c| {
                let old = c[f].as_str().unwrap_or("").to_string();
                c[f] = Value::from(edit_path(&old, p, &paths));
            })
        }
        Edit::InputPath(i, p) => edit_entry(v, "inputs", i, |c| {
            let old = c["to"].as_str().unwrap_or("").to_string();
            c["to"] = Value::from(edit_path(&old, p, &paths));
        }),
        Edit::RecordPath(i, p) => edit_entry(v, "record", i, |c| {
            let old = c["from"].as_str().unwrap_or("").to_string();
            c["from"] = Value::from(edit_path(&old, p, &paths));
        }),
        Edit::DeleteConnection(i) | Edit::DeleteInput(i) => {
            let key = if matches!(e, Edit::DeleteConnection(_)) {
                "connections"
            } else {
                "inputs"
            };
            if let Some(a) = list(v, key) {
                let k = i.index(a.len());
                a.remove(k);
            }
        }
        Edit::DuplicateConnection(i) | Edit::DuplicateInput(i) => {
            let key = if matches!(e, Edit::DuplicateConnection(_)) {
                "connections"
            } else {
                "inputs"
            };
            if let Some(a) = list(v, key) {
                let k = i.index(a.len());
                let c = a[k].clone();
                a.push(c);
            }
        }
        Edit::Delay(i, d) => edit_entry(v, "connections", i, |c| c["delay"] = d.clone()),
        Edit::TimeStep(d) => v["time_step_s"] = d.clone(),
        Edit::Params(i, p) => edit_entry(v, "components", i, |c| c["params"] = p.clone()),
        Edit::Leaf(i, j, n) => edit_leaf(v, i, j, true, |x| {
            let old = x.as_f64().unwrap_or(0.0);
            *x = Value::from(match n {
                Num::Set(a) => *a,
                Num::Scale(s) => old * s,
            });
        }),
        Edit::LeafJunk(i, j, junk) => edit_leaf(v, i, j, false, |x| *x = junk.clone()),
        Edit::DropKey(i, j) => {
            let Some(n) = v.get("components").and_then(Value::as_array).map(Vec::len) else {
                return;
            };
            if n == 0 {
                return;
            }
            let ci = i.index(n);
            let Some((_, mut p)) = resolved(v, ci) else {
                return;
            };
            let ls = leaves(&p);
            if ls.is_empty() {
                return;
            }
            let leaf = &ls[j.index(ls.len())].0;
            if let Some(k) = leaf.rfind('/') {
                let (parent, key) = (&leaf[..k], &leaf[k + 1..]);
                match p.pointer_mut(parent) {
                    Some(Value::Object(m)) => {
                        m.remove(&key.replace("~1", "/").replace("~0", "~"));
                    }
                    Some(Value::Array(a)) => {
                        if let Ok(x) = key.parse::<usize>() {
                            if x < a.len() {
                                a.remove(x);
                            }
                        }
                    }
                    _ => {}
                }
            }
            v["components"][ci]["params"] = p;
        }
        Edit::InputField(i, f, x) => edit_entry(v, "inputs", i, |c| c[*f] = x.clone()),
        Edit::RecordSignal(i, s) => {
            edit_entry(v, "record", i, |c| c["signal"] = Value::from(s.clone()))
        }
        Edit::Top(k, x) => v[*k] = x.clone(),
    }
}

/// A `--set` override: a real parameter path (of a resolved leaf) or any text, and a value.
#[derive(Debug, Clone)]
enum Set {
    Leaf(Index, Index, Value),
    Text(String, Value),
}

fn set() -> impl Strategy<Value = Set> {
    let value = prop_oneof![
        junk_json(),
        (-1e3f64..1e3).prop_map(Value::from),
        Just(Value::from(0.0)),
        Just(Value::from(1e308)),
    ];
    prop_oneof![
        3 => (any::<Index>(), any::<Index>(), value.clone()).prop_map(|(i, j, v)| Set::Leaf(i, j, v)),
        1 => (
            prop_oneof![
                junk(),
                Just("ess.ext.bogus".to_string()),
                Just("ess.capacity_Ah".to_string()),
                Just("nobody.x".to_string()),
                Just("chassis.mass_kg.0".to_string()),
            ],
            value
        )
            .prop_map(|(p, v)| Set::Text(p, v)),
    ]
}

fn overrides(v: &Value, sets: &[Set]) -> Vec<(String, Value)> {
    let n = v
        .get("components")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    let mut out = Vec::new();
    for s in sets {
        match s {
            Set::Leaf(i, j, x) if n > 0 => {
                let Some((id, p)) = resolved(v, i.index(n)) else {
                    continue;
                };
                let ls = leaves(&p);
                if ls.is_empty() {
                    continue;
                }
                let leaf = &ls[j.index(ls.len())].0;
                let path = leaf.trim_start_matches('/').replace('/', ".");
                out.push((format!("{id}.{path}"), x.clone()));
            }
            Set::Text(p, x) => out.push((p.clone(), x.clone())),
            _ => {}
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Properties

proptest! {
    #![proptest_config(config(256))]

    /// Edited shipped topologies (vehicles and benches): no panic building or stepping; every
    /// error names its place.
    #[test]
    fn edited_topologies(
        base in any::<Index>(),
        edits in prop::collection::vec(edit(), 1..4),
    ) {
        let (v0, bench) = &BASES[base.index(BASES.len())];
        let mut v = v0.clone();
        for e in &edits {
            apply(&mut v, e);
        }
        let text = serde_json::to_string(&v).unwrap();
        let log = if *bench { &*BENCH_LOG } else { &*UDDS };
        build_and_run(&text, log, Vec::new(), &format!("{} after {:?}", v0["name"], edits))?;
    }

    /// Random numbers in the parameters of a shipped topology: the components either refuse them
    /// with the parameter's path, or build and step without a panic.
    #[test]
    fn random_parameter_values(
        base in any::<Index>(),
        leaves in prop::collection::vec((any::<Index>(), any::<Index>(), num()), 1..4),
    ) {
        let (v0, bench) = &BASES[base.index(BASES.len())];
        let mut v = v0.clone();
        for (i, j, n) in &leaves {
            apply(&mut v, &Edit::Leaf(*i, *j, n.clone()));
        }
        let text = serde_json::to_string(&v).unwrap();
        let log = if *bench { &*BENCH_LOG } else { &*UDDS };
        build_and_run(&text, log, Vec::new(), &format!("{} after {:?}", v0["name"], leaves))?;
    }

    /// `--set` overrides on real and made-up paths, with any value.
    #[test]
    fn random_overrides(
        base in any::<Index>(),
        sets in prop::collection::vec(set(), 1..3),
    ) {
        let (v0, bench) = &BASES[base.index(BASES.len())];
        let ov = overrides(v0, &sets);
        let text = serde_json::to_string(v0).unwrap();
        let log = if *bench { &*BENCH_LOG } else { &*UDDS };
        build_and_run(&text, log, ov.clone(), &format!("{} with {:?}", v0["name"], ov))?;
    }

    /// Random bytes as topology text.
    #[test]
    fn random_topology_bytes(bytes in prop::collection::vec(any::<u8>(), 0..1500)) {
        let text = String::from_utf8_lossy(&bytes);
        build_and_run(&text, &UDDS, Vec::new(), &short(&text))?;
    }

    /// Random JSON as a topology (objects of the right shape now and then).
    #[test]
    fn random_topology_json(
        v in junk_json(),
        components in prop::collection::vec(
            (junk(), prop::sample::select(plant_testbenches::EXPECTED_KINDS), junk_json()),
            0..3,
        ),
        dt in prop_oneof![Just(Value::from(0.01)), junk_json()],
    ) {
        let comps: Vec<Value> = components
            .into_iter()
            .map(|(id, kind, params)| serde_json::json!({"id": id, "kind": kind, "params": params}))
            .collect();
        let text = serde_json::json!({"name": "fuzz", "time_step_s": dt, "components": comps}).to_string();
        build_and_run(&text, &BENCH_LOG, Vec::new(), &short(&text))?;
        build_and_run(&v.to_string(), &BENCH_LOG, Vec::new(), "junk json")?;
    }
}

/// The shipped topologies build and run unchanged (the properties start from working inputs).
#[test]
fn shipped_topologies_build() {
    for (v, bench) in BASES.iter() {
        let topo: Topology = serde_json::from_value(v.clone()).unwrap();
        let log = if *bench { &*BENCH_LOG } else { &*UDDS };
        let mut asm = Assembly::build(
            &topo,
            &Resolver,
            &LogSource::new(log),
            &BuildOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{}: {e}", topo.name));
        for _ in 0..STEPS {
            asm.evaluate();
            asm.commit();
        }
        assert!(
            asm.bus_is_finite(),
            "{}: {:?}",
            topo.name,
            asm.first_non_finite()
        );
    }
}

/// The failures the properties found: a 5000-character id, kind, `--set` path or topology name
/// was echoed whole (messages of 5000+ bytes); each is shown clipped.
#[test]
fn long_names_give_short_messages() {
    let long = "y".repeat(5000);
    let (v0, _) = &BASES[0];
    let cases: Vec<(Value, Vec<(String, Value)>)> = vec![
        (
            {
                let mut v = v0.clone();
                v["components"][0]["id"] = Value::from(long.clone());
                v
            },
            vec![],
        ),
        (
            {
                let mut v = v0.clone();
                v["components"][0]["kind"] = Value::from(long.clone());
                v
            },
            vec![],
        ),
        (
            {
                let mut v = v0.clone();
                v["components"][0]["params"] = Value::from(long.clone());
                v
            },
            vec![],
        ),
        (
            {
                let mut v = v0.clone();
                v["name"] = Value::from(long.clone());
                v["time_step_s"] = Value::from(-1.0);
                v
            },
            vec![],
        ),
        (
            {
                let mut v = v0.clone();
                v["connections"][0]["to"] = Value::from(format!("driver.{long}"));
                v
            },
            vec![],
        ),
        (v0.clone(), vec![(long.clone(), Value::from(1.0))]),
        (v0.clone(), vec![(format!("ess.{long}"), Value::from(1.0))]),
    ];
    for (v, ov) in cases {
        let topo: Topology = serde_json::from_value(v).unwrap();
        let opts = BuildOptions {
            base: String::new(),
            overrides: ov,
        };
        let e = match Assembly::build(&topo, &Resolver, &LogSource::new(&UDDS), &opts) {
            Ok(_) => panic!("built"),
            Err(e) => e.to_string(),
        };
        assert!(e.len() < MAX_MESSAGE, "{} bytes: {}", e.len(), &e[..300]);
    }
    let e = AssemblyError::Topology {
        file: "t.json".into(),
        message: Topology::from_json(&format!(r#"{{"name":"x","components":[],"{long}":1}}"#))
            .unwrap_err(),
    };
    assert!(e.to_string().len() < MAX_MESSAGE, "{e}");
}
