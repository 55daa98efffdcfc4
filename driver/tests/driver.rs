//! Tests of `driver.pi`: UDDS tracking on a point-mass vehicle, anti-windup, standstill hold,
//! parameter checks and the component contract.

use plant_core::{find_kind, BuildCtx, Inputs, Outputs, StepCtx};
use plant_driver::{input, output, Driver, DriverParams, PedalFeedforwardDriver, PedalInputs};

const DRIVER_JSON: &str = include_str!("../../data/reference/wsu_p2/driver.json");
const UDDS_CSV: &str = include_str!("data/udds.csv");

fn reference_driver() -> Driver {
    let v: serde_json::Value = serde_json::from_str(DRIVER_JSON).expect("driver.json parses");
    let p: DriverParams =
        plant_core::params::from_value(&v).expect("driver.json matches the schema");
    Driver::new(p).expect("reference parameters are valid")
}

/// The cycle as (time s, speed m/s) points.
fn udds() -> (Vec<f64>, Vec<f64>) {
    let mut t = Vec::new();
    let mut v = Vec::new();
    for line in UDDS_CSV.lines().skip(1) {
        let mut cols = line.split(',');
        let (Some(a), Some(b)) = (cols.next(), cols.next()) else {
            continue;
        };
        t.push(a.trim().parse::<f64>().expect("time"));
        v.push(b.trim().parse::<f64>().expect("speed"));
    }
    (t, v)
}

/// R1: v_ref linearly interpolated, a_ref the slope of the segment [t_j, t_j+1] with
/// t_j <= t (the last segment after the last point).
fn reference(t: &[f64], v: &[f64], time: f64) -> (f64, f64) {
    let n = t.len();
    let j = t
        .partition_point(|&x| x <= time)
        .saturating_sub(1)
        .min(n - 2);
    let a = (v[j + 1] - v[j]) / (t[j + 1] - t[j]);
    let w = ((time - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
    (v[j] + w * (v[j + 1] - v[j]), a)
}

/// Point-mass vehicle of the brief: 1850 kg; drive force pedal/100 * min(12 kN, 171 kW / v);
/// brake 6000 Nm / 0.34 m at 100 %; road load A + B v + C v^2.
struct PointMass {
    v: f64,
}

impl PointMass {
    const MASS: f64 = 1850.0;
    fn step(&mut self, dt: f64, accel: f64, brake: f64) {
        let drive = accel / 100.0 * 12_000.0_f64.min(171_000.0 / self.v.max(1e-3));
        let brake_force = if self.v > 0.0 {
            brake / 100.0 * 6000.0 / 0.34
        } else {
            0.0
        };
        let road = if self.v > 0.0 {
            163.3 + 1.815 * self.v + 0.4558 * self.v * self.v
        } else {
            0.0
        };
        let a = (drive - brake_force - road) / Self::MASS;
        self.v = (self.v + a * dt).max(0.0);
    }
}

#[test]
fn follows_udds_on_a_point_mass() {
    let (t, v) = udds();
    let mut d = reference_driver();
    let mut car = PointMass { v: 0.0 };
    let dt = 0.01;
    let t_end = *t.last().expect("cycle has points");
    let steps = (t_end / dt).round() as usize;
    let (mut sum_sq, mut max_err, mut n) = (0.0, 0.0_f64, 0usize);
    for k in 0..=steps {
        let time = k as f64 * dt;
        let (v_ref, a_ref) = reference(&t, &v, time);
        let err_kmh = (v_ref - car.v) * 3.6;
        sum_sq += err_kmh * err_kmh;
        max_err = max_err.max(err_kmh.abs());
        n += 1;
        let (acc, brk) = d.step(dt, v_ref, a_ref, car.v);
        assert!((0.0..=100.0).contains(&acc) && (0.0..=100.0).contains(&brk));
        assert!(acc == 0.0 || brk == 0.0, "both pedals at t = {time}");
        car.step(dt, acc, brk);
    }
    let rms = (sum_sq / n as f64).sqrt();
    println!("UDDS point mass: RMS {rms:.3} km/h, max {max_err:.3} km/h over {n} steps");
    assert!(rms < 1.0, "RMS speed error {rms} km/h");
    assert!(max_err < 5.0, "max speed error {max_err} km/h");
}

#[test]
fn saturated_accelerator_does_not_wind_up() {
    let mut d = reference_driver();
    // The vehicle cannot move (v = 0) while the reference asks for 20 m/s: u >= 100 with e > 0.
    for _ in 0..10_000 {
        let (acc, brk) = d.step(0.01, 20.0, 0.0, 0.0);
        assert_eq!((acc, brk), (100.0, 0.0));
    }
    assert_eq!(
        d.integrator(),
        0.0,
        "no integration while saturated in the direction of e"
    );
    // Once the reference is reached the pedal drops at once (no wound-up integrator).
    assert_eq!(d.pedals(20.0, 0.0, 20.0), (0.0, 0.0));

    // A small positive error integrates until u reaches 100 and stops there.
    let mut d = reference_driver();
    for _ in 0..100_000 {
        d.step(0.01, 10.0, 0.0, 9.5); // kp e = 20 %
    }
    let i = d.integrator();
    assert!(
        (80.0..80.0 + 8.0 * 0.5 * 0.01 + 1e-9).contains(&i),
        "integrator {i}"
    );
    assert_eq!(d.pedals(10.0, 0.0, 9.5).0, 100.0);

    // Braking side: brake_gain * u <= -100 needs u <= -200, beyond the 100 % limit: |I| <= 100.
    let mut d = reference_driver();
    for _ in 0..100_000 {
        d.step(0.01, 10.0, 0.0, 10.5);
    }
    assert!(
        (d.integrator() + 100.0).abs() < 1e-12,
        "integrator {}",
        d.integrator()
    );
    let (acc, brk) = d.pedals(10.0, 0.0, 10.5);
    assert_eq!(acc, 0.0);
    assert!((brk - 0.5 * 120.0).abs() < 1e-9, "brake {brk}");

    // Saturated braking (large negative error) does not integrate either.
    let mut d = reference_driver();
    for _ in 0..1000 {
        let (_, brk) = d.step(0.01, 5.0, -3.0, 20.0);
        assert_eq!(brk, 100.0);
    }
    assert_eq!(d.integrator(), 0.0);
}

#[test]
fn standstill_hold() {
    let mut d = reference_driver();
    // Build up some integrator while moving.
    for _ in 0..500 {
        d.step(0.01, 5.0, 0.0, 4.0);
    }
    assert!(d.integrator() > 1.0);
    // Both speeds below 0.5 km/h: accel 0, brake 30 %, integrator reset, PI not evaluated
    // (a large feed-forward is ignored).
    let (acc, brk) = d.step(0.01, 0.4 / 3.6, 2.0, 0.3 / 3.6);
    assert_eq!((acc, brk), (0.0, 30.0));
    assert_eq!(d.integrator(), 0.0);
    // Reference moving away: the PI acts again.
    let (acc, brk) = d.pedals(0.6 / 3.6, 0.5, 0.0);
    assert!(acc > 0.0 && brk == 0.0);
    // Vehicle still rolling above the threshold with the reference at 0: PI (braking).
    let (acc, brk) = d.pedals(0.0, 0.0, 0.6 / 3.6);
    assert!(acc == 0.0 && brk > 0.0 && brk < 30.0, "{acc} {brk}");
}

#[test]
fn rejects_bad_parameters() {
    let mut v: serde_json::Value = serde_json::from_str(DRIVER_JSON).expect("parses");
    v["brake_gain"] = serde_json::json!(0.0);
    let p: DriverParams = plant_core::params::from_value(&v).expect("schema");
    let e = Driver::new(p).expect_err("zero brake gain");
    assert_eq!(e.path, "brake_gain");
    let mut v: serde_json::Value = serde_json::from_str(DRIVER_JSON).expect("parses");
    v["kd_pct"] = serde_json::json!(1.0);
    let e = plant_core::params::from_value::<DriverParams>(&v).expect_err("unknown field");
    assert!(e.message.contains("kd_pct"), "{e}");
}

#[test]
fn component_contract() {
    let kind = find_kind(Driver::KIND).expect("driver.pi is registered");
    let params: serde_json::Value = serde_json::from_str(DRIVER_JSON).expect("parses");
    let mut c = (kind.build)(
        &BuildCtx {
            id: "driver",
            dt: 0.01,
        },
        &params,
    )
    .expect("builds");
    assert_eq!(c.kind(), Driver::KIND);
    let ins: Vec<_> = c.input_ports().iter().map(|p| p.name.to_string()).collect();
    assert_eq!(ins, ["speed_ref", "accel_ref", "vehicle_speed"]);
    let outs = c.output_ports();
    let names: Vec<_> = outs.iter().map(|p| p.name.to_string()).collect();
    assert_eq!(names, ["accel_pedal", "brake_pedal"]);
    assert!(outs.iter().all(|p| p.feedthrough == vec![0, 1, 2]));

    let mut plain = reference_driver();
    let ctx = StepCtx {
        t: 0.0,
        dt: 0.01,
        step: 0,
    };
    let mut u = [0.0; input::COUNT];
    let mut y = [0.0; output::COUNT];
    for k in 0..200 {
        u[input::speed_ref.index()] = 0.05 * k as f64;
        u[input::accel_ref.index()] = 5.0;
        u[input::vehicle_speed.index()] = 0.04 * k as f64;
        c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
        c.outputs(&ctx, Inputs::new(&u), Outputs(&mut y)); // pure: twice gives the same
        c.update(&ctx, Inputs::new(&u));
        let (a, b) = plain.step(0.01, u[0], u[1], u[2]);
        assert_eq!(
            (
                y[output::accel_pedal.index()],
                y[output::brake_pedal.index()]
            ),
            (a, b)
        );
    }
}

fn reference_ff() -> plant_driver::PedalFeedforwardDriver {
    plant_driver::PedalFeedforwardDriver::new(reference_driver().params().clone()).expect("valid")
}

proptest::proptest! {
    /// On the measured speed the pedal feed-forward driver replays the measured pedals
    /// exactly, and its integrator stays at 0 (a log of the model is reproduced).
    #[test]
    fn pedal_feedforward_replays_pedals_on_the_measured_speed(
        v in 0.0f64..40.0,
        accel in 0.0f64..100.0,
        brake in 0.0f64..100.0,
        pressed in 0usize..3,
    ) {
        let mut d = reference_ff();
        // A driver presses one pedal at a time (or neither).
        let (a, b) = match pressed { 0 => (accel, 0.0), 1 => (0.0, brake), _ => (0.0, 0.0) };
        for _ in 0..50 {
            let out = d.pedals(&PedalInputs { speed_ref: v, vehicle_speed: v, accel_ff: a, brake_ff: b });
            // u_ff inverts R3, so the replay is exact up to the brake gain's rounding.
            proptest::prop_assert!((out.0 - a).abs() < 1e-9 && (out.1 - b).abs() < 1e-9, "{out:?} vs {a} {b}");
            d.update(0.01, &PedalInputs { speed_ref: v, vehicle_speed: v, accel_ff: a, brake_ff: b });
        }
        proptest::prop_assert_eq!(d.integrator(), 0.0);
    }
}

#[test]
fn pedal_feedforward_corrects_toward_the_measured_speed() {
    let mut d = reference_ff();
    // Slower than the log: more accelerator than logged, growing with the integrator.
    let (a0, _) = d.pedals(&PedalInputs {
        speed_ref: 10.0,
        vehicle_speed: 9.5,
        accel_ff: 20.0,
        brake_ff: 0.0,
    });
    assert!((a0 - (20.0 + 40.0 * 0.5)).abs() < 1e-12, "{a0}");
    d.update(
        0.1,
        &PedalInputs {
            speed_ref: 10.0,
            vehicle_speed: 9.5,
            accel_ff: 20.0,
            brake_ff: 0.0,
        },
    );
    assert!((d.integrator() - 8.0 * 0.5 * 0.1).abs() < 1e-12);
    let (a1, _) = d.pedals(&PedalInputs {
        speed_ref: 10.0,
        vehicle_speed: 9.5,
        accel_ff: 20.0,
        brake_ff: 0.0,
    });
    assert!(a1 > a0);
    // Faster than the log while coasting: the correction brakes (brake gain 0.5).
    let mut d = reference_ff();
    let (a, b) = d.pedals(&PedalInputs {
        speed_ref: 10.0,
        vehicle_speed: 10.5,
        accel_ff: 0.0,
        brake_ff: 0.0,
    });
    assert!(a == 0.0 && (b - 0.5 * 40.0 * 0.5).abs() < 1e-12, "{a} {b}");
    // At standstill (both speeds below 0.5 km/h) the logged pedals pass unchanged, I = 0.
    d.update(
        1.0,
        &PedalInputs {
            speed_ref: 0.1,
            vehicle_speed: 0.05,
            accel_ff: 12.0,
            brake_ff: 0.0,
        },
    );
    assert_eq!(d.integrator(), 0.0);
    assert_eq!(
        d.pedals(&PedalInputs {
            speed_ref: 0.1,
            vehicle_speed: 0.05,
            accel_ff: 12.0,
            brake_ff: 30.0
        }),
        (12.0, 30.0)
    );
}

#[test]
fn pedal_feedforward_is_registered() {
    assert!(find_kind(PedalFeedforwardDriver::KIND).is_some());
}

#[test]
fn kinds_keep_their_topology_names() {
    // Topology files name these kinds: the constants are part of the file format.
    assert_eq!(Driver::KIND, "driver.pi");
    assert_eq!(PedalFeedforwardDriver::KIND, "driver.pedal_feedforward");
}
