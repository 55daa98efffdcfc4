//! Idle governor check of the reference (SPEC 3.6 `ecm.idle_pi_check`, section 5): engine +
//! ECM + a free shaft (J = 0.25 kg m2, neutral), engine on, pedal 0, torque request 0, a
//! 15 Nm load step 2 s after a steady start.

use plant_core::units::RPM_PER_RAD_S;

use plant_engine::{Engine, EngineInputs};
use plant_soft_ecus::ecm::{Ecm, EcmInputs};

const LEA: &str = include_str!("../../data/reference/wsu_p2/engine_lea.json");
const STOCK: &str = include_str!("../../data/reference/wsu_p2/engine_stock.json");

struct IdleResult {
    dip: f64,
    overshoot: f64,
    settle: f64,
    error_6s: f64,
    throttle_before: f64,
    throttle_after: f64,
}

fn run_idle(file: &str, torque_request: f64) -> (IdleResult, serde_json::Value) {
    let v: serde_json::Value = serde_json::from_str(file).expect("json");
    let mut engine = Engine::from_json(&v).expect("engine");
    let mut ecm = Ecm::from_json(&v).expect("ecm");
    let idle = ecm.idle_speed_rpm();
    let step = v["ecm"]["idle_pi_check"]["load_step_Nm"]
        .as_f64()
        .expect("load step");
    let (dt, j, t_step, t_end) = (0.01, 0.25, 2.0, 8.5);
    let mut w = idle / RPM_PER_RAD_S;
    // steady start: manifold at the equilibrium of the open-loop idle throttle (0 Nm request)
    let thr_idle = steady_zero_torque_throttle(&engine, w);
    let p0 = engine.steady_manifold_pressure(w, thr_idle, 298.15, 101_325.0);
    engine.set_manifold_pressure(p0);
    // steady idle with the throttle from the PI (SPEC 3.6 idle check): integrator at the
    // steady idle throttle, e = 0
    ecm.set_integrator(thr_idle);
    engine.set_fuelled_prev(true);
    let n_steps = (t_end / dt) as usize;
    let (mut min_n, mut max_n, mut last_out, mut err6) =
        (f64::INFINITY, f64::NEG_INFINITY, 0.0, f64::NAN);
    let (mut thr_before, mut thr_after) = (0.0, 0.0);
    for k in 0..n_steps {
        let t = k as f64 * dt;
        let n = w * RPM_PER_RAD_S;
        if t >= t_step {
            min_n = min_n.min(n);
            if n < idle - 1.0 || min_n < idle - 1.0 {
                max_n = max_n.max(n);
            }
            if (n - idle).abs()
                > v["ecm"]["idle_pi_check"]["band_rpm"]
                    .as_f64()
                    .expect("band")
            {
                last_out = t - t_step;
            }
            if (t - t_step - 6.0).abs() < 0.5 * dt {
                err6 = (n - idle).abs();
            }
        }
        let u = EcmInputs {
            engine_on: true,
            torque_request_nm: torque_request,
            accel_pedal_pct: 0.0,
            engine_speed_rad_s: w,
            crank_active: false,
        };
        let d = ecm.step(dt, &u);
        assert!(d.fuel_on, "DFCO must not cut at idle (t = {t}, N = {n})");
        if (t - (t_step - dt)).abs() < 0.5 * dt {
            thr_before = d.throttle_pct;
        }
        thr_after = d.throttle_pct;
        let o = engine.step(
            dt,
            &EngineInputs {
                throttle_pct: d.throttle_pct,
                fuel_on: d.fuel_on,
                speed_rad_s: w,
                ..Default::default()
            },
        );
        let load = if t >= t_step { step } else { 0.0 };
        w = (w + dt * (o.torque - load) / j).max(0.0);
    }
    (
        IdleResult {
            dip: idle - min_n,
            overshoot: (max_n - idle).max(0.0),
            settle: last_out,
            error_6s: err6,
            throttle_before: thr_before,
            throttle_after: thr_after,
        },
        v,
    )
}

/// Throttle (%) at which the steady brake torque at `w` rad/s is 0 (bisection).
fn steady_zero_torque_throttle(e: &Engine, w: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 30.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if e.steady_torque(w, mid, 298.15, 101_325.0) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn idle_pi_holds_idle_against_load_step() {
    // (name, file, torque request): 0 Nm (the HSC's request at idle: open-loop map + PI) and
    // -80 Nm (throttle_for_torque = 0: "throttle from the PI alone", the reference's check)
    for (name, file, t_req) in [
        ("lea", LEA, 0.0),
        ("lea PI alone", LEA, -80.0),
        ("stock PI alone", STOCK, -80.0),
        ("stock", STOCK, 0.0),
    ] {
        let (r, v) = run_idle(file, t_req);
        let c = &v["ecm"]["idle_pi_check"];
        let b = |k: &str| c[k].as_f64().expect("bound");
        println!(
            "{name}: dip {:.1} rpm, overshoot {:.1} rpm, within band after {:.2} s, error at 6 s {:.2} rpm, throttle {:.2} -> {:.2} %",
            r.dip, r.overshoot, r.settle, r.error_6s, r.throttle_before, r.throttle_after
        );
        assert!(r.dip <= b("max_dip_rpm"), "{name}: dip {}", r.dip);
        assert!(
            r.overshoot <= b("max_overshoot_rpm"),
            "{name}: overshoot {}",
            r.overshoot
        );
        assert!(
            r.settle <= b("settle_time_max_s"),
            "{name}: settle {}",
            r.settle
        );
        assert!(
            r.error_6s <= b("steady_error_max_rpm"),
            "{name}: error {}",
            r.error_6s
        );
        // the reference's own results (SPEC section 5) for its setup, the PI alone
        let reference = match name {
            "lea PI alone" => Some((57.0, 32.0, 1.39)),
            "stock PI alone" => Some((60.0, 38.0, 1.89)),
            _ => None,
        };
        if let Some((dip, over, settle)) = reference {
            assert!(
                (r.dip - dip).abs() < 3.0,
                "{name}: dip {} vs reference {dip}",
                r.dip
            );
            assert!(
                (r.overshoot - over).abs() < 3.0,
                "{name}: overshoot {} vs reference {over}",
                r.overshoot
            );
            assert!(
                (r.settle - settle).abs() < 0.1,
                "{name}: settle {} vs reference {settle}",
                r.settle
            );
        }
    }
}
