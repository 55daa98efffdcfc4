//! Physics tests of the drivetrain: coast-down, engine drag through a locked converter,
//! converter characteristics, standstill, energy balance, parameters and ports.

use plant_core::{BuildCtx, Component, Inputs, Outputs, StepCtx};
use plant_drivetrain::{
    Chassis, ChassisInputs, ChassisParams, ConverterInputs, DrivelineParams, FinalDrive,
    TorqueConverter, TorqueConverterParams, Transmission,
};
use proptest::prelude::*;
use serde_json::Value;

const DT: f64 = 0.01;

fn chassis_json() -> Value {
    serde_json::from_str(include_str!("../../data/reference/wsu_p2/chassis.json"))
        .expect("chassis.json")
}
fn driveline_json() -> Value {
    serde_json::from_str(include_str!("../../data/reference/wsu_p2/driveline.json"))
        .expect("driveline.json")
}
fn tc_json() -> Value {
    serde_json::from_str(include_str!(
        "../../data/reference/wsu_p2/torque_converter.json"
    ))
    .expect("torque_converter.json")
}
fn tc_params() -> Value {
    serde_json::json!({"torque_converter": tc_json(), "driveline": driveline_json()})
}

fn chassis() -> Chassis {
    Chassis::new(&ChassisParams::from_json(&chassis_json()).expect("params")).expect("chassis")
}
fn converter() -> TorqueConverter {
    TorqueConverter::from_json(&tc_params()).expect("converter")
}

/// Heywood friction of the LEA engine (E8) at shaft speed `w` rad/s, Nm.
fn heywood_friction(w: f64) -> f64 {
    let n_k = w * 30.0 / std::f64::consts::PI / 1000.0;
    let fmep_bar = 0.97 + 0.15 * n_k + 0.05 * n_k * n_k;
    fmep_bar * 1e5 * 0.002384 / (4.0 * std::f64::consts::PI)
}

/// A component with its input and output vectors, addressed by port name.
struct Block {
    c: Box<dyn Component>,
    ins: Vec<String>,
    outs: Vec<String>,
    u: Vec<f64>,
    y: Vec<f64>,
}

impl Block {
    fn new(c: Box<dyn Component>) -> Self {
        let ip = c.input_ports();
        let op = c.output_ports();
        Block {
            ins: ip.iter().map(|p| p.name.to_string()).collect(),
            outs: op.iter().map(|p| p.name.to_string()).collect(),
            u: ip.iter().map(|p| p.start).collect(),
            y: op.iter().map(|p| p.start).collect(),
            c,
        }
    }
    fn set(&mut self, name: &str, v: f64) {
        let i = self
            .ins
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no input {name}"));
        self.u[i] = v;
    }
    fn get(&self, name: &str) -> f64 {
        let i = self
            .outs
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no output {name}"));
        self.y[i]
    }
    fn eval(&mut self, ctx: &StepCtx) {
        self.c
            .outputs(ctx, Inputs::new(&self.u), Outputs(&mut self.y));
    }
    fn update(&mut self, ctx: &StepCtx) {
        self.c.update(ctx, Inputs::new(&self.u));
    }
}

/// torque_converter -> transmission -> final_drive -> chassis, wired as in the vehicle.
struct Rig {
    tc: Block,
    tr: Block,
    fd: Block,
    ch: Block,
    k: u64,
}

/// What drives one step of the rig.
struct Drive<E> {
    gear: f64,
    locked: bool,
    /// Engine torque, Nm, as a function of the shaft speed, rad/s.
    engine: E,
    motor: f64,
    friction: f64,
    brake: f64,
    grade: f64,
}

impl Drive<fn(f64) -> f64> {
    /// Coasting in neutral on the level: no torque anywhere.
    fn coast() -> Self {
        Drive {
            gear: 0.0,
            locked: false,
            engine: |_| 0.0,
            motor: 0.0,
            friction: 0.0,
            brake: 0.0,
            grade: 0.0,
        }
    }
}

/// What one step of the rig computed (values at t_k).
#[derive(Debug, Clone, Copy)]
struct Sample {
    v: f64,
    a: f64,
    w_p: f64,
    w_t: f64,
    drive_power: f64,
    losses: f64,
    m_eq: f64,
}

impl Rig {
    fn new(v0: f64, w_p0: f64) -> Self {
        let mut ch = chassis();
        ch.set_speed(v0);
        let mut tc = converter();
        tc.set_shaft_speed(w_p0);
        let dl = DrivelineParams::from_json(&driveline_json()).expect("driveline");
        Rig {
            tc: Block::new(Box::new(tc)),
            tr: Block::new(Box::new(Transmission::new(&dl).expect("trans"))),
            fd: Block::new(Box::new(FinalDrive::new(&dl).expect("fd"))),
            ch: Block::new(Box::new(ch)),
            k: 1,
        }
    }

    /// One step with gear, clutch, engine torque as a function of the shaft speed, motor
    /// torque and brake torque.
    fn step(&mut self, d: &Drive<impl Fn(f64) -> f64>) -> Sample {
        let Drive {
            gear,
            locked,
            ref engine,
            motor,
            friction,
            brake,
            grade,
        } = *d;
        let ctx = StepCtx {
            t: self.k as f64 * DT,
            dt: DT,
            step: self.k,
        };
        self.ch.set("brake_torque", brake);
        self.ch.set("road_grade", grade);
        for _ in 0..2 {
            self.ch.eval(&ctx);
            self.fd.set("wheel_speed", self.ch.get("wheel_speed"));
            self.fd.eval(&ctx);
            self.tr.set("gear", gear);
            self.tr.set("output_speed", self.fd.get("input_speed"));
            self.tr.eval(&ctx);
            self.tc.set("turbine_speed", self.tr.get("input_speed"));
            self.tc.set("gear_ratio", self.tr.get("ratio"));
            self.tc.set("locked", if locked { 1.0 } else { 0.0 });
            self.tc.set("motor_torque", motor);
            self.tc.set("engine_friction", friction);
            self.tc.eval(&ctx);
            self.tc
                .set("engine_torque", engine(self.tc.get("shaft_speed")));
            self.tc.eval(&ctx);
            self.tr.set("input_torque", self.tc.get("turbine_torque"));
            self.tr
                .set("input_inertia", self.tc.get("reflected_inertia"));
            self.tr.eval(&ctx);
            self.fd.set("input_torque", self.tr.get("output_torque"));
            self.fd
                .set("input_inertia", self.tr.get("reflected_inertia"));
            self.fd.eval(&ctx);
            self.ch.set("axle_torque", self.fd.get("axle_torque"));
            self.ch
                .set("drive_inertia", self.fd.get("reflected_inertia"));
            self.ch.eval(&ctx);
        }
        let w_p = self.tc.get("shaft_speed");
        let s = Sample {
            v: self.ch.get("vehicle_speed"),
            a: self.ch.get("acceleration"),
            w_p,
            w_t: self.tr.get("input_speed"),
            drive_power: (engine(w_p) + motor) * w_p,
            losses: self.tc.get("loss_power")
                + self.tr.get("loss_power")
                + self.fd.get("loss_power")
                + self.ch.get("aero_power")
                + self.ch.get("rolling_power")
                + self.ch.get("grade_power")
                + self.ch.get("brake_power"),
            m_eq: 1850.0 + (4.8 + self.fd.get("reflected_inertia")) / (0.34 * 0.34),
        };
        self.tc.update(&ctx);
        self.tr.update(&ctx);
        self.fd.update(&ctx);
        self.ch.update(&ctx);
        self.k += 1;
        s
    }
}

/// Coast-down coefficients computed by hand from chassis.json (flat, 101.325 kPa, 25 degC).
fn coast_coefficients() -> (f64, f64, f64) {
    let (m, g) = (1850.0, 9.81);
    let rho = 101_325.0 / (287.05 * 298.15);
    (m * g * 0.009, m * g * 0.0001, 0.5 * rho * 0.35 * 2.2)
}

#[test]
fn coast_down_in_neutral_matches_road_load() {
    let (a, b, c) = coast_coefficients();
    // The SPEC's rounded values.
    assert!(
        (a - 163.3).abs() < 0.05 && (b - 1.815).abs() < 0.001 && (c - 0.4558).abs() < 0.0001,
        "{a} {b} {c}"
    );
    let m_eq = 1850.0 + 4.8 / (0.34 * 0.34);
    let mut rig = Rig::new(100.0 / 3.6, 0.0);
    let mut checked = Vec::new();
    let mut worst: f64 = 0.0;
    for _ in 0..20_000 {
        let s = rig.step(&Drive::coast());
        if s.v <= 0.0 {
            break;
        }
        let expected = -(a + b * s.v + c * s.v * s.v) / m_eq;
        let err = ((s.a - expected) / expected).abs();
        worst = worst.max(err);
        for target in [100.0, 80.0, 60.0, 40.0, 20.0, 5.0] {
            if (s.v * 3.6 - target).abs() < 0.02 && !checked.iter().any(|&(t, _)| t == target) {
                checked.push((target, s.a));
            }
        }
    }
    assert_eq!(checked.len(), 6, "{checked:?}");
    assert!(worst < 1e-12, "worst relative coast-down error {worst:e}");
    // At 100 km/h the chassis alone takes about 565 N (SPEC 3.2).
    let v = 100.0 / 3.6;
    let f = a + b * v + c * v * v;
    assert!((f - 565.0).abs() < 1.0, "{f}");
    eprintln!("coast-down: decelerations {checked:?}, worst relative error {worst:e}, F(100 km/h) = {f:.2} N");
}

#[test]
fn eighth_gear_locked_engine_drag_matches_d2_to_d4() {
    let (a, b, c) = coast_coefficients();
    let (i_g, i_fd, eta_g, eta_d, r) = (0.66, 3.27, 0.975, 0.98, 0.34);
    let j_red = 4.8 + (0.05 + 0.25) * (i_g * i_fd) * (i_g * i_fd);
    let m_eq = 1850.0 + j_red / (r * r);
    let mut rig = Rig::new(100.0 / 3.6, 0.0);
    let mut at_100 = None;
    for k in 0..3000 {
        let s = rig.step(&Drive {
            gear: 8.0,
            locked: true,
            engine: |w| -heywood_friction(w),
            motor: 0.0,
            friction: 0.0,
            brake: 0.0,
            grade: 0.0,
        });
        let w_t = s.v / r * i_fd * i_g;
        assert!((s.w_p - w_t).abs() < 1e-9 && (s.w_t - w_t).abs() < 1e-9);
        assert!((s.m_eq - m_eq).abs() < 1e-9, "{} {}", s.m_eq, m_eq);
        let extra = -s.a * m_eq - (a + b * s.v + c * s.v * s.v);
        let expected =
            (heywood_friction(w_t) + 2.0 + 0.01 * w_t) * i_g * i_fd / (eta_g * eta_d) / r;
        assert!(
            (extra - expected).abs() < 1e-9 * expected,
            "step {k}: {extra} vs {expected}"
        );
        if k == 0 {
            at_100 = Some((
                extra,
                heywood_friction(w_t),
                w_t * 30.0 / std::f64::consts::PI,
            ));
        }
    }
    let (extra, t_f, n) = at_100.expect("first step");
    assert!((extra - 197.0).abs() < 1.5, "drag at 100 km/h {extra} N");
    eprintln!("8th locked at 100 km/h: shaft {n:.0} rpm, T_f {t_f:.2} Nm, extra drag {extra:.2} N (SPEC: about 197 N)");
}

#[test]
fn k_factor_converter() {
    let tc = converter();
    let rpm = std::f64::consts::PI / 30.0;
    // Stall.
    let t = tc.torques(2000.0 * rpm, 0.0);
    let t_p = (2000.0f64 / 145.0).powi(2);
    assert!(
        (t.pump - t_p).abs() < 1e-9 && (t.turbine - 2.1 * t_p).abs() < 1e-9,
        "{t:?}"
    );
    // Coupling point SR = 0.87: TR = 1, K = 260 + 0.7 * 140 = 358.
    let t = tc.torques(2000.0 * rpm, 0.87 * 2000.0 * rpm);
    assert!((t.pump - (2000.0f64 / 358.0).powi(2)).abs() < 1e-9);
    assert!((t.turbine - t.pump).abs() < 1e-12);
    // Above the coupling point TR stays 1; at SR = 1 the torque vanishes (K = 1e6).
    let t = tc.torques(2000.0 * rpm, 2000.0 * rpm);
    assert!(t.pump.abs() < 1e-5 && t.pump >= 0.0);
    // Overrun: turbine faster, both torques negative, K at w_p / w_t.
    let t = tc.torques(1000.0 * rpm, 2000.0 * rpm);
    let k = 167.0;
    assert!(
        (t.pump + (2000.0f64 / k).powi(2)).abs() < 1e-9 && t.pump == t.turbine,
        "{t:?}"
    );
    // Shaft at rest, wheels turning: overrun with K(0).
    let t = tc.torques(0.0, 500.0 * rpm);
    assert!((t.pump + (500.0f64 / 145.0).powi(2)).abs() < 1e-9);
    // Low-speed cutoff (1 rpm): both below -> nothing; one above -> transmits.
    let t = tc.torques(0.9 * rpm, 0.5 * rpm);
    assert_eq!((t.pump, t.turbine), (0.0, 0.0));
    let t = tc.torques(1.5 * rpm, 0.0);
    assert!(t.pump > 0.0 && (t.turbine - 2.1 * t.pump).abs() < 1e-15);
}

#[test]
fn converter_static_friction_lockup_and_release() {
    let mut tc = converter();
    // At rest below the static friction (T_f(0) = 18.4 Nm): the shaft stays.
    let t_f0 = heywood_friction(0.0);
    assert!((t_f0 - 18.40).abs() < 0.01, "{t_f0}");
    for _ in 0..10 {
        let w = tc
            .step(
                DT,
                &ConverterInputs {
                    drive_torque: 15.0,
                    static_friction: t_f0,
                    turbine_speed: 0.0,
                    ratio: 4.62,
                    locked: false,
                },
            )
            .shaft_speed;
        assert_eq!(w, 0.0);
    }
    assert_eq!(tc.shaft_speed_state(), 0.0);
    // Above it the excess accelerates the shaft.
    tc.step(
        DT,
        &ConverterInputs {
            drive_torque: 30.0,
            static_friction: t_f0,
            turbine_speed: 0.0,
            ratio: 4.62,
            locked: false,
        },
    );
    assert!((tc.shaft_speed_state() - (30.0 - t_f0) / 0.25 * DT).abs() < 1e-12);
    // Open, turning: T5 without friction term.
    let w0 = tc.shaft_speed_state();
    let t_p = tc.torques(w0, 0.0).pump;
    tc.step(
        DT,
        &ConverterInputs {
            drive_torque: 30.0,
            static_friction: t_f0,
            turbine_speed: 0.0,
            ratio: 4.62,
            locked: false,
        },
    );
    assert!((tc.shaft_speed_state() - (w0 + (30.0 - t_p) / 0.25 * DT)).abs() < 1e-12);
    // Engagement: w_p := w_t at once.
    let st = tc.step(
        DT,
        &ConverterInputs {
            drive_torque: 50.0,
            static_friction: t_f0,
            turbine_speed: 150.0,
            ratio: 1.66,
            locked: true,
        },
    );
    assert_eq!((st.shaft_speed, st.turbine_torque), (150.0, 50.0));
    // Release with a ratio step 4th -> 5th: the turbine now turns 150 * 1.26 / 1.66 at the same
    // vehicle speed; w_p keeps the 4th-gear value.
    let w_t5 = 150.0 * 1.26 / 1.66;
    let w = tc
        .step(
            DT,
            &ConverterInputs {
                drive_torque: 0.0,
                static_friction: t_f0,
                turbine_speed: w_t5,
                ratio: 1.26,
                locked: false,
            },
        )
        .shaft_speed;
    assert!((w - 150.0).abs() < 1e-12, "{w}");
    // Open again: a ratio step leaves w_p unchanged.
    let w_before = tc.shaft_speed_state();
    let w = tc
        .step(
            DT,
            &ConverterInputs {
                drive_torque: 0.0,
                static_friction: t_f0,
                turbine_speed: w_t5 * 1.0 / 1.26,
                ratio: 1.0,
                locked: false,
            },
        )
        .shaft_speed;
    assert_eq!(w, w_before);
}

#[test]
fn standstill_with_brake_holds_below_threshold_and_starts_above() {
    let mut ch = chassis();
    let brake = 500.0;
    let m_g_c0 = 1850.0 * 9.81 * 0.009;
    let threshold = brake + m_g_c0 * 0.34; // axle torque, Nm
    let m_eq = 1850.0 + 4.8 / (0.34 * 0.34);
    let u = |t: f64| ChassisInputs {
        axle_torque: t,
        brake_torque: brake,
        ..Default::default()
    };
    for _ in 0..500 {
        let f = ch.step(DT, &u(threshold - 0.5));
        assert_eq!(f.acceleration, 0.0);
    }
    assert_eq!((ch.speed(), ch.distance()), (0.0, 0.0));
    // Negative axle torque (regeneration at rest) does not roll back.
    ch.step(DT, &u(-800.0));
    assert_eq!(ch.speed(), 0.0);
    // Just above: leaves rest with ((T_axle - T_brake) / r) / m_eq, no rolling resistance.
    let f = ch.step(DT, &u(threshold + 0.5));
    let expected = ((threshold + 0.5 - brake) / 0.34) / m_eq;
    assert!(
        (f.acceleration - expected).abs() < 1e-12,
        "{} {}",
        f.acceleration,
        expected
    );
    assert!((ch.speed() - expected * DT).abs() < 1e-15);
    // Next step, with v > 0, rolling resistance acts and the net force is tiny but the
    // distance grows by v(t_k) dt.
    let v1 = ch.speed();
    ch.step(DT, &u(threshold + 0.5));
    assert!((ch.distance() - v1 * DT).abs() < 1e-15);
    // Uphill 10 %: the hold condition includes the grade force.
    let mut ch = chassis();
    let theta = (0.1f64).atan();
    let hold = (1850.0 * 9.81 * theta.sin() + 1850.0 * 9.81 * theta.cos() * 0.009) * 0.34 + brake;
    let ug = |t: f64| ChassisInputs {
        axle_torque: t,
        brake_torque: brake,
        road_grade_pct: 10.0,
        ..Default::default()
    };
    assert_eq!(ch.step(DT, &ug(hold - 1.0)).acceleration, 0.0);
    assert!(ch.step(DT, &ug(hold + 1.0)).acceleration > 0.0);
    // Pedal-only brake (benches): 100 % pedal = 6000 Nm.
    let ch = chassis();
    let f = ch.forces(
        0.0,
        &ChassisInputs {
            axle_torque: 6000.0,
            brake_pedal: 100.0,
            ..Default::default()
        },
    );
    assert_eq!((f.acceleration, f.brake_torque), (0.0, 6000.0));
}

/// A small deterministic pseudo-random sequence in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn energy_balance(gear: f64, locked: bool, seed: u64) -> f64 {
    let v0 = 15.0;
    let i_tot: f64 = 1.66 * 3.27;
    let w_p0 = v0 / 0.34 * i_tot * 1.1;
    let mut rig = Rig::new(v0, w_p0);
    let mut rng = Lcg(seed);
    let (mut motor, mut brake) = (0.0, 0.0);
    let (mut w_in, mut losses, mut gross) = (0.0, 0.0, 0.0);
    let mut first: Option<Sample> = None;
    let mut last = None;
    for k in 0..3000 {
        if k % 50 == 0 {
            motor = -80.0 + 300.0 * rng.next();
            brake = if rng.next() < 0.3 {
                400.0 * rng.next()
            } else {
                0.0
            };
        }
        let s = rig.step(&Drive {
            gear,
            locked,
            motor,
            brake,
            grade: 2.0,
            ..Drive::coast()
        });
        assert!(s.v > 1.0, "keep away from standstill: {}", s.v);
        first.get_or_insert(s);
        w_in += s.drive_power * DT;
        gross += s.drive_power.abs() * DT;
        losses += s.losses * DT;
        last = Some(s);
    }
    // Kinetic energy at the end from a final evaluation.
    let end = rig.step(&Drive {
        gear,
        locked,
        grade: 2.0,
        ..Drive::coast()
    });
    let s0 = first.expect("first");
    let _ = last;
    let shaft_ke = |s: &Sample| {
        if locked {
            0.0
        } else {
            0.5 * 0.25 * s.w_p * s.w_p
        }
    };
    let ke = |s: &Sample| 0.5 * s.m_eq * s.v * s.v + shaft_ke(s);
    let d_ke = ke(&end) - ke(&s0);
    let err = (w_in - d_ke - losses) / gross;
    eprintln!(
        "energy gear {gear} locked {locked}: in {:.1} kJ, dKE {:.1} kJ, losses {:.1} kJ, error {:.4} % of gross {:.1} kJ",
        w_in / 1e3,
        d_ke / 1e3,
        losses / 1e3,
        100.0 * err,
        gross / 1e3
    );
    err
}

#[test]
fn energy_balance_over_a_random_torque_profile() {
    for (gear, locked, seed) in [
        (4.0, true, 1),
        (4.0, false, 2),
        (3.0, false, 3),
        (6.0, true, 4),
    ] {
        let err = energy_balance(gear, locked, seed);
        assert!(
            err.abs() < 0.005,
            "gear {gear} locked {locked}: energy error {:.3} %",
            100.0 * err
        );
    }
}

#[test]
fn extensions_change_the_equations() {
    let mut p = chassis_json();
    p["ext"] = serde_json::json!({"road_load_a_N": 50.0, "road_load_b_N_s_per_m": 2.0, "road_load_c_N_s2_per_m2": 0.1, "extra_mass_kg": 100.0});
    let ch = Chassis::new(&ChassisParams::from_json(&p).expect("ext")).expect("chassis");
    let base = chassis();
    let v = 20.0;
    let u = ChassisInputs::default();
    let f0 = base.forces(v, &u);
    let f1 = ch.forces(v, &u);
    let extra_rr = 100.0 * 9.81 * (0.009 + 0.0001 * v);
    assert!((f1.rolling - f0.rolling - (50.0 + 2.0 * v + 0.1 * v * v) - extra_rr).abs() < 1e-9);
    assert!((f1.m_eq - f0.m_eq - 100.0).abs() < 1e-9);
    let mut d = driveline_json();
    d["ext"] = serde_json::json!({"spin_loss_a_Nm": 1.0, "spin_loss_b_Nm_s_per_rad": 0.02});
    let tr = Transmission::new(&DrivelineParams::from_json(&d).expect("ext")).expect("trans");
    assert!((tr.spin_loss(100.0) - (3.0 + 0.03 * 100.0)).abs() < 1e-12);
    let fd_build = plant_core::find_kind(FinalDrive::KIND)
        .expect("fd kind")
        .build;
    let e = fd_build(&BuildCtx { id: "fd", dt: DT }, &d)
        .err()
        .expect("fd has no ext");
    assert_eq!(e.path, "ext");
}

fn build_err(kind: &str, params: &Value) -> plant_core::ParamError {
    let k = plant_core::find_kind(kind).unwrap_or_else(|| panic!("kind {kind}"));
    (k.build)(&BuildCtx { id: "x", dt: DT }, params)
        .err()
        .unwrap_or_else(|| panic!("{kind} accepted bad params"))
}

#[test]
fn bad_parameters_name_the_field() {
    let mut c = chassis_json();
    c["mass_kg"] = serde_json::json!(-3.0);
    assert_eq!(build_err(Chassis::KIND, &c).path, "mass_kg");
    let mut c = chassis_json();
    c["spare_tyre"] = serde_json::json!(1.0);
    assert!(build_err(Chassis::KIND, &c).message.contains("spare_tyre"));

    let mut d = driveline_json();
    d["gear_efficiency"][2] = serde_json::json!(1.02);
    assert_eq!(build_err(Transmission::KIND, &d).path, "gear_efficiency[2]");
    let mut d = driveline_json();
    d["gear_ratios"] = serde_json::json!([4.62, 3.04, 2.07, 1.66, 1.26, 1.0, 0.85]);
    let e = build_err(Transmission::KIND, &d);
    assert_eq!(e.path, "gear_ratios");
    assert!(e.message.contains("found 7"), "{e}");
    assert_eq!(build_err(FinalDrive::KIND, &d).path, "gear_ratios");

    let mut t = tc_params();
    t["torque_converter"]["capacity_factor"]["axes"][0]["values"][3] = serde_json::json!(0.15);
    let e = build_err(TorqueConverter::KIND, &t);
    assert!(
        e.path.starts_with("torque_converter.capacity_factor"),
        "{e}"
    );
    assert!(e.message.contains("strictly increasing"), "{e}");
    let mut t = tc_params();
    t["driveline"]["shaft_inertia_kg_m2"] = serde_json::json!(0.0);
    assert_eq!(
        build_err(TorqueConverter::KIND, &t).path,
        "driveline.shaft_inertia_kg_m2"
    );
    let mut t = tc_params();
    t["torque_converter"]["lockup"]["locked_slip_rpm"] = serde_json::json!(50.0);
    assert_eq!(
        build_err(TorqueConverter::KIND, &t).path,
        "torque_converter.lockup.locked_slip_rpm"
    );
}

#[test]
fn registered_ports_follow_the_architecture() {
    let names = |kind: &str, p: &Value| {
        let c =
            (plant_core::find_kind(kind).expect("kind").build)(&BuildCtx { id: "x", dt: DT }, p)
                .expect("build");
        assert_eq!(c.kind(), kind);
        let i: Vec<String> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
        let o: Vec<String> = c
            .output_ports()
            .iter()
            .map(|p| p.name.to_string())
            .collect();
        (i, o)
    };
    let (i, o) = names(TorqueConverter::KIND, &tc_params());
    assert_eq!(
        i,
        [
            "engine_torque",
            "motor_torque",
            "engine_friction",
            "turbine_speed",
            "gear_ratio",
            "locked"
        ]
    );
    assert_eq!(
        o,
        [
            "shaft_speed",
            "turbine_torque",
            "reflected_inertia",
            "pump_torque",
            "loss_power"
        ]
    );
    let (i, o) = names(Transmission::KIND, &driveline_json());
    assert_eq!(i, ["input_torque", "gear", "output_speed", "input_inertia"]);
    assert_eq!(
        o,
        [
            "input_speed",
            "output_torque",
            "ratio",
            "reflected_inertia",
            "loss_power"
        ]
    );
    let (i, o) = names(FinalDrive::KIND, &driveline_json());
    assert_eq!(i, ["input_torque", "wheel_speed", "input_inertia"]);
    assert_eq!(
        o,
        [
            "input_speed",
            "axle_torque",
            "reflected_inertia",
            "loss_power"
        ]
    );
    let (i, o) = names(Chassis::KIND, &chassis_json());
    assert_eq!(
        i,
        [
            "axle_torque",
            "brake_torque",
            "brake_pedal",
            "drive_inertia",
            "road_grade",
            "ambient_temp",
            "ambient_pressure",
            "extra_force"
        ]
    );
    assert_eq!(
        o,
        [
            "vehicle_speed",
            "wheel_speed",
            "distance",
            "acceleration",
            "aero_power",
            "rolling_power",
            "grade_power",
            "brake_power"
        ]
    );
    // State-only outputs of the chassis declare no feedthrough.
    let c = (plant_core::find_kind(Chassis::KIND).expect("kind").build)(
        &BuildCtx { id: "x", dt: DT },
        &chassis_json(),
    )
    .expect("build");
    let op = c.output_ports();
    assert!(
        op[0].feedthrough.is_empty()
            && op[1].feedthrough.is_empty()
            && op[2].feedthrough.is_empty()
    );
}

proptest! {
    #[test]
    fn transmission_and_final_drive_never_create_energy(gear in 0u8..9, t in -500.0f64..500.0, w in 0.0f64..300.0) {
        let dl = DrivelineParams::from_json(&driveline_json()).expect("driveline");
        let tr = Transmission::new(&dl).expect("trans");
        let fd = FinalDrive::new(&dl).expect("fd");
        let r = tr.evaluate(gear as usize, t, w);
        prop_assert!(r.loss_power >= -1e-9);
        prop_assert!(fd.loss_power(r.output_torque, w / 3.27) >= -1e-9);
    }

    #[test]
    fn converter_loss_is_never_negative(n_p in 0.0f64..7000.0, n_t in 0.0f64..7000.0) {
        let tc = converter();
        let rpm = std::f64::consts::PI / 30.0;
        let t = tc.torques(n_p * rpm, n_t * rpm);
        prop_assert!(t.pump * n_p - t.turbine * n_t >= -1e-9);
    }
}

#[test]
fn converter_params_struct_parses_the_file() {
    let p: TorqueConverterParams = plant_core::params::from_value(&tc_json()).expect("tc");
    assert_eq!(p.lockup.min_gear, 3.0);
}

#[test]
fn kinds_keep_their_topology_names() {
    // Topology files name these kinds: the constants are part of the file format.
    assert_eq!(TorqueConverter::KIND, "drivetrain.torque_converter");
    assert_eq!(Transmission::KIND, "drivetrain.transmission");
    assert_eq!(FinalDrive::KIND, "drivetrain.final_drive");
    assert_eq!(Chassis::KIND, "drivetrain.chassis");
}
