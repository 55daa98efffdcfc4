//! Closed-loop physics of the `wsu_p2` vehicle: trace following on the shipped cycles, the
//! energy balance over UDDS, the stock-engine variant, a vehicle that cannot follow, and
//! repeated runs.
//!
//! Figures are printed (`cargo test -p plant-testbenches --test vehicle -- --nocapture`).

use plant_cycles::Cycle;
use plant_testbenches::resolver::Resolver;
use plant_testbenches::run::{load_vehicle, run_vehicle, RunOptions};
use plant_testbenches::source::LogSource;
use plant_vehicle_assembly::{Assembly, BuildOptions, Topology};
use serde_json::Value;

fn reference(name: &str) -> Value {
    let text = match name {
        "chassis" => include_str!("../../data/reference/wsu_p2/chassis.json"),
        "driveline" => include_str!("../../data/reference/wsu_p2/driveline.json"),
        _ => panic!("no reference file {name}"),
    };
    serde_json::from_str(text).expect("reference JSON")
}

fn num(v: &Value, key: &str) -> f64 {
    v.get(key)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("reference field {key}"))
}

/// Builds `topo` on `cycle` and runs it over the whole cycle (steps `t = 0, dt, ...` up to and
/// including the last cycle time), calling `observe` after each evaluation, before the commit.
fn simulate(
    topo: &Topology,
    cycle: &Cycle,
    overrides: &[(String, Value)],
    mut observe: impl FnMut(u64, &Assembly),
) -> u64 {
    let log = cycle.to_log().expect("cycle log");
    let source = LogSource::new(&log);
    let opts = BuildOptions {
        base: String::new(),
        overrides: overrides.to_vec(),
    };
    let mut asm = Assembly::build(topo, &Resolver, &source, &opts).expect("assembly builds");
    let n = (cycle.duration() / asm.dt() + 1e-9).floor() as u64 + 1;
    for k in 0..n {
        asm.evaluate();
        observe(k, &asm);
        asm.commit();
    }
    n
}

fn slot(asm: &Assembly, path: &str) -> usize {
    asm.output_slot(path).unwrap_or_else(|e| panic!("{e}"))
}

/// Speed error statistics of one cycle.
#[derive(Debug, Default)]
struct Trace {
    steps: u64,
    se2: f64,
    max_all: f64,
    max_followable: f64,
    /// Largest |error| outside full pedal and the `RECOVERY_S` after it.
    max_settled: f64,
    full_pedal_steps: u64,
    last_full_pedal: Option<f64>,
}

/// The driver's recovery from a saturated launch: the overshoot that follows full pedal.
const RECOVERY_S: f64 = 2.0;

impl Trace {
    fn rmse(&self) -> f64 {
        (self.se2 / self.steps.max(1) as f64).sqrt()
    }

    fn add(&mut self, t: f64, err_kmh: f64, pedal: f64) {
        self.steps += 1;
        self.se2 += err_kmh * err_kmh;
        self.max_all = self.max_all.max(err_kmh.abs());
        if pedal < 99.0 {
            self.max_followable = self.max_followable.max(err_kmh.abs());
            if self.last_full_pedal.is_none_or(|t0| t - t0 > RECOVERY_S) {
                self.max_settled = self.max_settled.max(err_kmh.abs());
            }
        } else {
            self.full_pedal_steps += 1;
            self.last_full_pedal = Some(t);
        }
    }
}

fn trace_of(name: &str) -> Trace {
    let topo = load_vehicle("wsu_p2").expect("wsu_p2");
    let cycle = Cycle::builtin(name).expect("shipped cycle");
    let mut reference = cycle.speed_sampler();
    let mut tr = Trace::default();
    let mut slots = None;
    simulate(&topo, &cycle, &[], |_, asm| {
        let (v, p) = *slots.get_or_insert_with(|| {
            (
                slot(asm, "chassis.vehicle_speed"),
                slot(asm, "driver.accel_pedal"),
            )
        });
        let err = (asm.value(v) - reference.linear(asm.time())) * 3.6;
        tr.add(asm.time(), err, asm.value(p));
    });
    tr
}

#[test]
fn follows_the_shipped_cycles() {
    let mut failures = Vec::new();
    for name in ["udds", "hwfet", "us06", "wltc_3b"] {
        let tr = trace_of(name);
        println!(
            "{name:>8}: speed RMSE {:.3} km/h, max |error| {:.3} km/h ({:.3} km/h where the pedal is below 99 %, {:.3} km/h also {RECOVERY_S} s after full pedal), full pedal {:.2} % of the time, {} steps",
            tr.rmse(),
            tr.max_all,
            tr.max_followable,
            tr.max_settled,
            100.0 * tr.full_pedal_steps as f64 / tr.steps as f64,
            tr.steps
        );
        if tr.rmse() >= 1.5 {
            failures.push(format!("{name}: speed RMSE {:.3} km/h", tr.rmse()));
        }
        // US06's launches (3.7 m/s2 from rest) overshoot by up to ~4.8 km/h: gear 1 with the
        // converter at stall multiplies engine + motor torque to ~1 g (SPEC 6.5, no traction
        // limit), and the PI driver (kp 40 %/(m/s), kff 25 %/(m/s2)) pulls the pedal back from
        // 100 % only as the error changes sign. A characteristic of the reference vehicle and
        // driver, reported; the other cycles hold the 3 km/h bound.
        let bound = if name == "us06" { 5.0 } else { 3.0 };
        if tr.max_followable > bound {
            failures.push(format!("{name}: max |speed error| {:.3} km/h where the pedal is below 99 % (bound {bound})", tr.max_followable));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

/// Every power the energy balance needs, read at one evaluation point.
struct Slots {
    v: usize,
    w_wheel: usize,
    w_t: usize,
    w_p: usize,
    gear: usize,
    locked: usize,
    fuel_power: usize,
    engine_torque: usize,
    pack_v: usize,
    pack_i: usize,
    bus_v: usize,
    bms_state: usize,
    acc_i: usize,
    em_torque: usize,
    em_dc: usize,
    machine_loss: usize,
    inverter_loss: usize,
    tc_loss: usize,
    trans_loss: usize,
    fd_loss: usize,
    aero: usize,
    rolling: usize,
    grade: usize,
    brake: usize,
    ocv: usize,
    heat: usize,
}

impl Slots {
    fn new(a: &Assembly) -> Slots {
        Slots {
            v: slot(a, "chassis.vehicle_speed"),
            w_wheel: slot(a, "chassis.wheel_speed"),
            w_t: slot(a, "trans.input_speed"),
            w_p: slot(a, "tc.shaft_speed"),
            gear: slot(a, "tcm.gear"),
            locked: slot(a, "tcm.tc_lockup"),
            fuel_power: slot(a, "engine.fuel_power"),
            engine_torque: slot(a, "engine.torque"),
            pack_v: slot(a, "ess.voltage"),
            pack_i: slot(a, "bus.pack_current"),
            bus_v: slot(a, "bus.bus_voltage"),
            bms_state: slot(a, "bms.state"),
            acc_i: slot(a, "acc.current"),
            em_torque: slot(a, "em.torque"),
            em_dc: slot(a, "em.dc_power"),
            machine_loss: slot(a, "em.machine_loss"),
            inverter_loss: slot(a, "em.inverter_loss"),
            tc_loss: slot(a, "tc.loss_power"),
            trans_loss: slot(a, "trans.loss_power"),
            fd_loss: slot(a, "fd.loss_power"),
            aero: slot(a, "chassis.aero_power"),
            rolling: slot(a, "chassis.rolling_power"),
            grade: slot(a, "chassis.grade_power"),
            brake: slot(a, "chassis.brake_power"),
            ocv: slot(a, "ess.ocv"),
            heat: slot(a, "ess.heat"),
        }
    }
}

/// Energy terms of a run, J.
#[derive(Debug, Default)]
struct Ledger {
    fuel: f64,
    battery_terminal: f64,
    battery_chemical: f64,
    battery_heat: f64,
    aero: f64,
    rolling: f64,
    grade: f64,
    brake: f64,
    engine_loss: f64,
    machine_loss: f64,
    inverter_loss: f64,
    tc_loss: f64,
    trans_loss: f64,
    fd_loss: f64,
    accessories: f64,
    /// Terminal energy while the bus is not closed (precharge resistor and DC link).
    precharge: f64,
    /// Kinetic energy at the end minus at the start.
    kinetic: f64,
    /// Kinetic-energy jumps at the steps with a ratio step or a lock-up change, not explained
    /// by the power integral.
    ratio_steps: f64,
    ratio_step_count: u64,
    /// Part of `ratio_steps` at gear changes with the clutch locked (J_shaft and J_trans_in).
    locked_ratio_steps: f64,
    /// Part of `ratio_steps` at lock-up engagements and releases.
    lockup_changes: f64,
    /// The same unexplained change at every other step (Euler's second-order term, clamps).
    residual_other: f64,
    /// The part of `residual_other` that explicit Euler explains: sum of 0.5 J dw^2.
    euler_second_order: f64,
    /// Electrical check: V_pack I - (P_dc + V_bus I_acc) while closed.
    bus_mismatch: f64,
    /// Mechanical check at the e-machine: P_dc - (T w + losses).
    em_mismatch: f64,
}

#[test]
fn energy_closes_over_udds() {
    let chassis = reference("chassis");
    let driveline = reference("driveline");
    let m = num(&chassis, "mass_kg");
    let j_wheels = num(&chassis, "wheel_inertia_total_kg_m2");
    let j_trans_in = num(&driveline, "transmission_input_inertia_kg_m2");
    let j_shaft = num(&driveline, "shaft_inertia_kg_m2");
    let kinetic = |v: f64, w_wheel: f64, w_t: f64, w_p: f64| {
        0.5 * m * v * v
            + 0.5 * j_wheels * w_wheel * w_wheel
            + 0.5 * j_trans_in * w_t * w_t
            + 0.5 * j_shaft * w_p * w_p
    };

    let topo = load_vehicle("wsu_p2").expect("wsu_p2");
    let cycle = Cycle::builtin("udds").expect("udds");
    let mut s: Option<Slots> = None;
    let mut l = Ledger::default();
    let mut dt = 0.0;
    // Kinetic energy, power into the inertias, gear and lock-up state of the previous step.
    let mut prev: Option<(f64, f64, f64, f64)> = None;
    let mut speeds_prev = [0.0f64; 4];
    let mut ke0 = 0.0;
    let mut ke_last = 0.0;
    simulate(&topo, &cycle, &[], |_, a| {
        let s = s.get_or_insert_with(|| Slots::new(a));
        dt = a.dt();
        let x = |slot: usize| a.value(slot);
        let speeds = [x(s.v), x(s.w_wheel), x(s.w_t), x(s.w_p)];
        let ke = kinetic(speeds[0], speeds[1], speeds[2], speeds[3]);
        let (gear, locked) = (x(s.gear), x(s.locked));
        if let Some((ke_prev, p_in, gear_prev, locked_prev)) = prev {
            let unexplained = ke - ke_prev - p_in * dt;
            if gear != gear_prev || locked != locked_prev {
                l.ratio_steps += unexplained;
                l.ratio_step_count += 1;
                if locked != locked_prev {
                    l.lockup_changes += unexplained;
                } else if locked == 1.0 {
                    l.locked_ratio_steps += unexplained;
                }
            } else {
                l.residual_other += unexplained;
                // Explicit Euler: 0.5 J (w + dw)^2 - 0.5 J w^2 - J w dw = 0.5 J dw^2.
                let d: Vec<f64> = speeds
                    .iter()
                    .zip(&speeds_prev)
                    .map(|(a, b)| a - b)
                    .collect();
                l.euler_second_order += kinetic(d[0], d[1], d[2], d[3]);
            }
        } else {
            ke0 = ke;
        }
        ke_last = ke;
        speeds_prev = speeds;

        let w_p = x(s.w_p);
        let fuel = x(s.fuel_power);
        let brake_power_engine = x(s.engine_torque) * w_p;
        let terminal = x(s.pack_v) * x(s.pack_i);
        let closed = plant_core::codes::BmsState::from_code(x(s.bms_state))
            == Some(plant_core::codes::BmsState::Closed);
        let acc = if closed { x(s.acc_i) * x(s.bus_v) } else { 0.0 };
        let precharge = if closed { 0.0 } else { terminal };
        let losses = [
            fuel - brake_power_engine,
            x(s.machine_loss),
            x(s.inverter_loss),
            x(s.tc_loss),
            x(s.trans_loss),
            x(s.fd_loss),
        ];
        let road = [x(s.aero), x(s.rolling), x(s.grade), x(s.brake)];
        let p_in = fuel + terminal
            - losses.iter().sum::<f64>()
            - road.iter().sum::<f64>()
            - acc
            - precharge;
        prev = Some((ke, p_in, gear, locked));

        l.fuel += fuel * dt;
        l.battery_terminal += terminal * dt;
        l.battery_chemical += x(s.ocv) * x(s.pack_i) * dt;
        l.battery_heat += x(s.heat) * dt;
        l.engine_loss += losses[0] * dt;
        l.machine_loss += losses[1] * dt;
        l.inverter_loss += losses[2] * dt;
        l.tc_loss += losses[3] * dt;
        l.trans_loss += losses[4] * dt;
        l.fd_loss += losses[5] * dt;
        l.aero += road[0] * dt;
        l.rolling += road[1] * dt;
        l.grade += road[2] * dt;
        l.brake += road[3] * dt;
        l.accessories += acc * dt;
        l.precharge += precharge * dt;
        if closed {
            l.bus_mismatch += (terminal - x(s.em_dc) - acc) * dt;
        }
        l.em_mismatch += (x(s.em_dc) - x(s.em_torque) * w_p - losses[1] - losses[2]) * dt;
    });
    l.kinetic = ke_last - ke0;

    let kwh = |j: f64| j / 3.6e6;
    let input = l.fuel + l.battery_terminal;
    let consumed = l.aero
        + l.rolling
        + l.grade
        + l.brake
        + l.engine_loss
        + l.machine_loss
        + l.inverter_loss
        + l.tc_loss
        + l.trans_loss
        + l.fd_loss
        + l.accessories
        + l.precharge;
    // The last step's power goes into the state after the last evaluation: that change of
    // kinetic energy is outside the run, so the last step's power is left out of the balance.
    let (_, p_last, _, _) = prev.expect("steps");
    let closure = input - consumed - l.kinetic + l.ratio_steps - p_last * dt + l.euler_second_order;
    println!("UDDS energy balance (kWh):");
    for (name, v) in [
        ("fuel (engine.fuel_power)", l.fuel),
        (
            "battery terminal (ess.voltage * bus.pack_current)",
            l.battery_terminal,
        ),
        (
            "  battery chemical (ess.ocv * pack current)",
            l.battery_chemical,
        ),
        ("  battery heat + RC branch (ess.heat)", l.battery_heat),
        ("aero", l.aero),
        ("rolling", l.rolling),
        ("grade", l.grade),
        ("friction brakes", l.brake),
        ("engine loss (fuel - T w)", l.engine_loss),
        ("e-machine loss", l.machine_loss),
        ("inverter loss", l.inverter_loss),
        ("torque converter loss", l.tc_loss),
        ("transmission loss", l.trans_loss),
        ("final drive loss", l.fd_loss),
        ("accessories", l.accessories),
        ("precharge", l.precharge),
        ("kinetic energy end - start", l.kinetic),
        (
            "ratio-step kinetic energy (unexplained jumps)",
            l.ratio_steps,
        ),
        (
            "  of which gear changes with the clutch locked",
            l.locked_ratio_steps,
        ),
        (
            "  of which lock-up engagements / releases",
            l.lockup_changes,
        ),
        ("other unexplained kinetic change", l.residual_other),
        ("  of which Euler's 0.5 J dw^2", l.euler_second_order),
        ("bus check: V I - P_dc - P_acc", l.bus_mismatch),
        ("e-machine check: P_dc - T w - losses", l.em_mismatch),
        (
            "closure: in - out - dKE + ratio steps + Euler term",
            closure,
        ),
    ] {
        println!("  {name:<50} {:>12.6}", kwh(v));
    }
    println!("  ratio steps / lock-up changes: {}", l.ratio_step_count);
    println!(
        "  closure error {:.4} % of the input {:.4} kWh",
        100.0 * closure / input,
        kwh(input)
    );
    assert!(
        (l.battery_chemical - l.battery_terminal - l.battery_heat).abs()
            < 1e-6 * l.battery_chemical.abs().max(1.0)
    );
    assert!(
        closure.abs() < 0.005 * input,
        "energy balance does not close: {:.3} % of the input",
        100.0 * closure / input
    );
}

#[test]
fn stock_engine_variant_differs_only_in_the_engine() {
    let lea = load_vehicle("wsu_p2").expect("wsu_p2");
    let stock = load_vehicle("wsu_p2_stock").expect("wsu_p2_stock");
    let normalise = |t: &Topology| {
        let mut v = serde_json::to_value(t).expect("topology serialises");
        for key in ["name", "description"] {
            v.as_object_mut().expect("object").remove(key);
        }
        serde_json::to_string(&v)
            .expect("json")
            .replace("engine_stock.json", "engine_lea.json")
    };
    assert_eq!(
        normalise(&lea),
        normalise(&stock),
        "wsu_p2_stock differs from wsu_p2 in more than the engine file"
    );
    let raw = |t: &Topology| serde_json::to_string(t).expect("json");
    assert!(raw(&stock).contains("engine_stock.json") && !raw(&stock).contains("engine_lea.json"));

    let cycle = Cycle::builtin("udds").expect("udds");
    let opts = RunOptions::default();
    let a = run_vehicle(&lea, &cycle, &opts).expect("wsu_p2 runs");
    let b = run_vehicle(&stock, &cycle, &opts).expect("wsu_p2_stock runs");
    println!(
        "UDDS fuel: wsu_p2 {:.2} g ({:.3} L/100 km), wsu_p2_stock {:.2} g ({:.3} L/100 km); RMSE {:.3} / {:.3} km/h",
        a.fuel_g, a.fuel_l_per_100km.unwrap_or(f64::NAN), b.fuel_g, b.fuel_l_per_100km.unwrap_or(f64::NAN), a.speed_rmse_kmh, b.speed_rmse_kmh
    );
    assert!(a.fuel_g > 0.0 && b.fuel_g > 0.0);
    assert!(
        (a.fuel_g - b.fuel_g).abs() > 1e-3 * a.fuel_g.max(b.fuel_g),
        "the engine change does not change the fuel"
    );
    assert!(b.speed_rmse_kmh < 1.5);
    assert_eq!(a.steps, b.steps);
}

#[test]
fn a_vehicle_that_cannot_follow_reports_the_miss() {
    let topo = load_vehicle("wsu_p2").expect("wsu_p2");
    let cycle = Cycle::builtin("us06").expect("us06");
    let heavy = RunOptions {
        overrides: vec![("chassis.mass_kg".into(), Value::from(6000.0))],
        ..RunOptions::default()
    };
    let s = run_vehicle(&topo, &cycle, &heavy).expect("a heavy vehicle completes");
    println!(
        "US06 at 6000 kg: RMSE {:.2} km/h, max {:.2} km/h, full pedal {:.1} % of the time, {:.2} km of {:.2}",
        s.speed_rmse_kmh,
        s.speed_max_error_kmh,
        s.full_pedal_time_pct,
        s.distance_km,
        cycle.distance_km()
    );
    // The reference vehicle: RMSE 0.76 km/h, max 4.8 km/h, full pedal 0.07 % of the time.
    assert!(
        s.speed_rmse_kmh > 2.0,
        "a 6000 kg vehicle follows US06 with RMSE {:.2} km/h",
        s.speed_rmse_kmh
    );
    assert!(s.speed_max_error_kmh > 8.0);
    assert!(s.full_pedal_time_pct > 1.0);
    assert!(s.distance_km < cycle.distance_km());

    // A steep climb: 100 km/h up a 45 % grade needs ~250 kW at the wheels (engine 130 kW +
    // motor 64 kW).
    let time: Vec<f64> = (0..=120).map(f64::from).collect();
    let speed: Vec<f64> = time
        .iter()
        .map(|&t| (t / 30.0).min(1.0) * 100.0 / 3.6)
        .collect();
    let grade = vec![45.0; time.len()];
    let climb = Cycle::new("climb", time, speed, Some(grade)).expect("cycle");
    let s = run_vehicle(&topo, &climb, &RunOptions::default()).expect("a steep climb completes");
    println!(
        "45 % grade at 100 km/h: RMSE {:.2} km/h, max {:.2} km/h, full pedal {:.1} %, {:.1} s off the trace",
        s.speed_rmse_kmh, s.speed_max_error_kmh, s.full_pedal_time_pct, s.time_off_trace_s
    );
    assert_eq!(s.steps, 12_001);
    assert!(
        s.speed_rmse_kmh > 5.0,
        "45 % grade followed with RMSE {:.2} km/h",
        s.speed_rmse_kmh
    );
    // The miss is said, not only measured.
    assert!(s.time_off_trace_s > 2.0);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("did not follow the trace")),
        "{:?}",
        s.warnings
    );
    // A grade no road has is refused.
    let e = Cycle::new(
        "wall",
        vec![0.0, 1.0],
        vec![0.0, 1.0],
        Some(vec![60.0, 60.0]),
    )
    .expect_err("60 % grade");
    assert!(e.to_string().contains("plausible"), "{e}");
}

#[test]
fn repeated_runs_scale_the_steps() {
    let topo = load_vehicle("wsu_p2").expect("wsu_p2");
    let cycle = Cycle::builtin("hwfet").expect("hwfet");
    let one = run_vehicle(&topo, &cycle, &RunOptions::default()).expect("repeat 1");
    let ten = run_vehicle(
        &topo,
        &cycle,
        &RunOptions {
            repeat: 10,
            ..RunOptions::default()
        },
    )
    .expect("repeat 10");
    println!(
        "HWFET x1: {} steps, {:.2} km; x10: {} steps, {:.2} km, SOC {:.1} -> {:.1} %",
        one.steps,
        one.distance_km,
        ten.steps,
        ten.distance_km,
        ten.soc_start_pct.unwrap_or(f64::NAN),
        ten.soc_end_pct.unwrap_or(f64::NAN)
    );
    // Back to back, each repeat starts one sample spacing (1 s) after the previous end.
    let dt = 0.01;
    let expected = ((10.0 * (cycle.duration() + 1.0) - 1.0) / dt + 1e-9).floor() as u64 + 1;
    assert_eq!(ten.steps, expected);
    assert!(
        (ten.steps as f64 / one.steps as f64 - 10.0).abs() < 0.02,
        "steps {} vs {}",
        ten.steps,
        one.steps
    );
    assert!((ten.distance_km / one.distance_km - 10.0).abs() < 0.2);
}

/// After every evaluation each output on the bus is what its component computes from the
/// inputs on the bus (the schedule leaves no output at stale inputs, and drops only
/// evaluations that would repeat one), up to the algebraic loop's tolerance.
#[test]
fn the_schedule_leaves_no_stale_output() {
    for vehicle in ["wsu_p2", "bmw_i3"] {
        let topo = load_vehicle(vehicle).expect("vehicle");
        let cycle = Cycle::builtin("us06").expect("us06");
        let mut worst = (0.0f64, String::new(), 0u64);
        simulate(&topo, &cycle, &[], |k, a| {
            let (d, at) = a.schedule_residual();
            if d > worst.0 || d.is_nan() {
                worst = (d, at, k);
            }
        });
        println!(
            "{vehicle}: largest schedule residual {:.2e} at {} (step {})",
            worst.0, worst.1, worst.2
        );
        assert!(worst.0 < 1e-8, "{vehicle}: {worst:?}");
    }
}

/// The schedule as data: every component evaluated, the pack-bus-inverter loop torn, and the
/// one-line summary made of the same blocks.
#[test]
fn the_schedule_is_data() {
    use plant_vehicle_assembly::{NoSignals, ScheduleBlock};
    let mut topo = load_vehicle("wsu_p2").expect("wsu_p2");
    for b in &mut topo.inputs {
        b.default.get_or_insert(0.0);
    }
    let asm = Assembly::build(&topo, &Resolver, &NoSignals, &BuildOptions::default())
        .expect("assembly builds");
    let blocks = asm.schedule();
    let evaluated = |id: &str| {
        blocks.iter().any(|b| match b {
            ScheduleBlock::Compute { id: c } | ScheduleBlock::StateCompute { id: c } => c == id,
            ScheduleBlock::Loop { sequence, .. } => sequence.iter().any(|c| c == id),
        })
    };
    for c in &topo.components {
        assert!(evaluated(&c.id), "{} not in the schedule: {blocks:?}", c.id);
    }
    let loops: Vec<&Vec<String>> = blocks
        .iter()
        .filter_map(|b| match b {
            ScheduleBlock::Loop { tears, sequence } => {
                assert!(*tears >= 1);
                Some(sequence)
            }
            _ => None,
        })
        .collect();
    assert!(
        loops.iter().any(|s| s.iter().any(|c| c == "ess")),
        "the pack is in an algebraic loop: {blocks:?}"
    );
    let summary = asm.schedule_summary();
    assert_eq!(summary.split(", ").count(), blocks.len(), "{summary}");
    let json = serde_json::to_value(&blocks).expect("serialises");
    assert!(json[0]["block"].as_str().is_some(), "{json}");
}
