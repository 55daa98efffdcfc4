//! Fits the BMW i3 e-drive loss model to the TUM real-driving trips and writes the i3 e-machine,
//! inverter and 12 V load files (`data/params/bmw_i3/`), then runs the `edrive` bench on the
//! held-out trips and prints the DC power errors.
//!
//! ```text
//! cargo run --release -p plant-testbenches --example fit_i3_edrive
//! ```
//!
//! Model (SPEC 3.7 loss form, machine and inverter together: the map includes the inverter, whose
//! efficiency is set to 1): `P_dc = T w + P_loss + P_12V + P_aux`,
//! `P_loss = k_cu T^2 + k_fe w^1.5 + k_w w^3 + p0` while the machine turns and carries torque,
//! with `P_dc = V I` (pack, + discharge), `P_aux = Heating Power CAN + AirCon Power` (logged) and
//! a constant 12 V (DC-DC) load `P_12V`. Linear in `(k_cu, k_fe, k_w, p0, P_12V)`: ordinary
//! least squares (nalgebra SVD on scaled columns) on the samples of TripA01 and TripA03 only:
//! standstill samples (v < 0.5 km/h, |T| < 1 Nm: only `P_12V`) and driving samples
//! (|T| >= 10 Nm, N >= 300 rpm). A loss coefficient that comes out negative is fixed at 0 and the
//! rest refitted. The efficiency map is the loss model tabulated as in the reference
//! (`eta = |T w| / (|T w| + P_loss)`, no zeros: no T = 0 column, the 0 rpm row repeats 100 rpm).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use plant_core::Quantity;
use plant_data::{Column, ColumnMap, Log};
use plant_testbenches::bench::{self, BenchOptions};
use serde_json::{json, Value};

const DATA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../data/measured/vehicle_bmw_i3_tum_realdriving"
);
const OUT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/params/bmw_i3");
/// The fit trips (never fit on others).
const FIT: &[&str] = &["TripA01", "TripA03"];
/// The held-out trips.
const VALIDATE: &[&str] = &["TripA04", "TripA06", "TripA07", "TripB02", "TripB33"];
/// Machine ratings (public specification): 125 kW, 250 Nm, 11400 rpm.
const PEAK_TORQUE_NM: f64 = 250.0;
const PEAK_POWER_W: f64 = 125_000.0;
const MAX_SPEED_RPM: f64 = 11_400.0;
/// Nominal pack voltage (96 s x 3.75 V) converting the 12 V load into a current.
const NOMINAL_VOLTAGE_V: f64 = 360.0;

/// A trip through the shipped map. TripB02 joins two recordings at row 1999 (speed 35 to
/// 0 km/h and elevation +28 m within 0.1 s), so its derived grade leaves the plausible range
/// there: read with implausible values allowed, which the e-drive fit never uses.
fn read_trip(name: &str) -> Log {
    let map = ColumnMap::builtin("bmw_i3_tum").expect("shipped map bmw_i3_tum");
    let path = PathBuf::from(DATA).join(format!("{name}.csv.gz"));
    let opts = plant_data::ReadOptions {
        allow_implausible: true,
        ..Default::default()
    };
    Log::read_with(&path, Some(&map), &opts).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Heating + air conditioning power, W, per row.
fn aux_power_w(log: &Log) -> Vec<f64> {
    let h = heating_w(log);
    let a = log
        .values("AirCon Power")
        .expect("pass-through column AirCon Power");
    h.iter().zip(a).map(|(h, a)| h + 1000.0 * a).collect()
}

/// Heating power, W, per row.
fn heating_w(log: &Log) -> Vec<f64> {
    let h = log
        .values("Heating Power CAN")
        .expect("pass-through column Heating Power CAN");
    h.iter().map(|h| 1000.0 * h).collect()
}

fn col<'a>(log: &'a Log, name: &str) -> &'a [f64] {
    log.values(name)
        .unwrap_or_else(|| panic!("{}: no {name}", log.source))
}

/// Regressor rows and targets of one trip.
fn rows(log: &Log, a: &mut Vec<[f64; 5]>, b: &mut Vec<f64>) {
    let (t, n, v, u, i) = (
        col(log, "motor_torque"),
        col(log, "motor_speed"),
        col(log, "vehicle_speed"),
        col(log, "battery_voltage"),
        col(log, "battery_current"),
    );
    let aux = aux_power_w(log);
    for k in 0..log.len() {
        let w = n[k] * PI / 30.0;
        let y = u[k] * i[k] - aux[k] - t[k] * w;
        if v[k] < 0.5 && t[k].abs() < 1.0 {
            a.push([0.0, 0.0, 0.0, 0.0, 1.0]);
            b.push(y);
        } else if t[k].abs() >= 10.0 && n[k] >= 300.0 {
            a.push([t[k] * t[k], w.powf(1.5), w.powi(3), 1.0, 1.0]);
            b.push(y);
        }
    }
}

/// Least squares with the columns in `active`; inactive coefficients are 0.
fn solve(a: &[[f64; 5]], b: &[f64], active: &[bool; 5]) -> [f64; 5] {
    let idx: Vec<usize> = (0..5).filter(|&j| active[j]).collect();
    let scale: Vec<f64> = idx
        .iter()
        .map(|&j| {
            (a.iter().map(|r| r[j] * r[j]).sum::<f64>() / a.len() as f64)
                .sqrt()
                .max(1e-300)
        })
        .collect();
    let m = DMatrix::from_fn(a.len(), idx.len(), |r, c| a[r][idx[c]] / scale[c]);
    let y = DVector::from_column_slice(b);
    let x = m.svd(true, true).solve(&y, 1e-12).expect("least squares");
    let mut out = [0.0; 5];
    for (c, &j) in idx.iter().enumerate() {
        out[j] = x[c] / scale[c];
    }
    out
}

fn loss_w(k: &[f64; 5], torque: f64, w: f64) -> f64 {
    k[0] * torque * torque + k[1] * w.abs().powf(1.5) + k[2] * w.abs().powi(3) + k[3]
}

fn curve(speeds: &[f64], values: Vec<f64>) -> Value {
    json!({"axes": [{"name": "speed", "unit": "rpm", "values": speeds}], "unit": "Nm", "values": values})
}

fn round(x: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (x * f).round() / f
}

fn machine_file(k: &[f64; 5]) -> Value {
    let base_rpm = PEAK_POWER_W / PEAK_TORQUE_NM * 30.0 / PI;
    let mut speeds: Vec<f64> = (0..=45).map(|j| j as f64 * 250.0).collect();
    speeds.push(MAX_SPEED_RPM);
    speeds.push(round(base_rpm, 1));
    speeds.sort_by(f64::total_cmp);
    let peak: Vec<f64> = speeds
        .iter()
        .map(|&n| {
            let w = n * PI / 30.0;
            round(
                if w > 0.0 {
                    PEAK_TORQUE_NM.min(PEAK_POWER_W / w)
                } else {
                    PEAK_TORQUE_NM
                },
                3,
            )
        })
        .collect();
    let cont: Vec<f64> = peak.iter().map(|t| round(0.6 * t, 3)).collect();
    let neg = |v: &[f64]| v.iter().map(|t| -t).collect::<Vec<f64>>();
    let mut e_speeds: Vec<f64> = (0..=22).map(|j| j as f64 * 500.0).collect();
    e_speeds.push(MAX_SPEED_RPM);
    let mut torques: Vec<f64> = (1..=10).map(|j| j as f64 * 25.0).collect();
    torques.extend([5.0, 10.0]);
    torques.sort_by(f64::total_cmp);
    let mut t_axis: Vec<f64> = torques.iter().rev().map(|t| -t).collect();
    t_axis.extend(&torques);
    let eff: Vec<Vec<f64>> = e_speeds
        .iter()
        .map(|&n| {
            let w = n.max(100.0) * PI / 30.0;
            t_axis
                .iter()
                .map(|&t| {
                    let p = (t * w).abs();
                    round(p / (p + loss_w(k, t, w).max(0.0)), 4)
                })
                .collect()
        })
        .collect();
    json!({
        "description": "BMW i3 (60 Ah) rear e-machine, hybrid-synchronous PM, 125 kW / 250 Nm, 11400 rpm (public specification). Curves: 250 Nm up to the base speed, 125 kW above; generating curves mirrored; continuous curves 60 % of peak (assumption). Efficiency: the fitted loss model (machine + inverter, the inverter file has efficiency 1) tabulated as in the reference, fitted by testbenches/examples/fit_i3_edrive.rs on TripA01 and TripA03 of the TUM i3 real-driving data. Rotor inertia, thermal block and curve reference voltage: placeholders (reference values / assumptions), not i3 data.",
        "max_speed_rpm": MAX_SPEED_RPM,
        "rotor_inertia_kg_m2": 0.05,
        "peak_torque_Nm": PEAK_TORQUE_NM,
        "peak_power_W": PEAK_POWER_W,
        "base_speed_rpm": round(base_rpm, 1),
        "peak_torque_motoring": curve(&speeds, peak.clone()),
        "peak_torque_generating": curve(&speeds, neg(&peak)),
        "continuous_torque_motoring": curve(&speeds, cont.clone()),
        "continuous_torque_generating": curve(&speeds, neg(&cont)),
        "efficiency": {
            "axes": [
                {"name": "speed", "unit": "rpm", "values": e_speeds},
                {"name": "torque", "unit": "Nm", "values": t_axis}
            ],
            "unit": "-",
            "values": eff
        },
        "efficiency_floor": 0.01,
        "curve_reference_dc_voltage_V": 300.0,
        "thermal": {
            "heat_capacity_J_per_K": 6000.0,
            "thermal_resistance_K_per_W": 0.038,
            "coolant_temp_degC": 65.0,
            "derate_start_degC": 130.0,
            "derate_end_degC": 145.0
        },
        "loss_model": {
            "description": "P_loss = k_copper*T^2 + k_iron*w^1.5 + k_windage*w^3 + p_const (w in rad/s), machine + inverter, least squares on TripA01 + TripA03 DC power minus heating, air conditioning and the 12 V load (fit_i3_edrive.rs).",
            "k_copper_W_per_Nm2": k[0],
            "k_iron_W_per_rad_s_pow_1p5": k[1],
            "k_windage_W_per_rad_s_pow_3": k[2],
            "p_const_W": k[3]
        }
    })
}

fn mcu_file() -> Value {
    json!({
        "description": "BMW i3 inverter / motor controller levels for a 96s NMC pack (about 280..403 V): assumptions, not i3 data. inverter_efficiency 1.0 because the fitted e-machine map includes the inverter losses.",
        "inverter_efficiency": 1.0,
        "dc_voltage_min_V": 250.0,
        "dc_voltage_max_V": 420.0,
        "torque_command_saturation": "emachine.peak_torque_motoring / emachine.peak_torque_generating",
        "over_voltage_warning_V": 405.0,
        "over_voltage_severe_warning_V": 410.0,
        "over_voltage_fault_V": 420.0,
        "over_speed_fault_rpm": 11700.0,
        "over_temperature_fault_degC": 150.0,
        "dc_link_capacitance_F": 0.001
    })
}

fn write(path: &Path, v: &Value) {
    let text = serde_json::to_string_pretty(v).expect("json") + "\n";
    std::fs::write(path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

fn main() {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for t in FIT {
        rows(&read_trip(t), &mut a, &mut b);
    }
    let mut active = [true; 5];
    let k = loop {
        let k = solve(&a, &b, &active);
        let worst = (0..4)
            .filter(|&j| active[j] && k[j] < 0.0)
            .min_by(|&i, &j| k[i].total_cmp(&k[j]));
        match worst {
            Some(j) => active[j] = false,
            None => break k,
        }
    };
    let res: f64 = a
        .iter()
        .zip(&b)
        .map(|(r, y)| {
            let p: f64 = r.iter().zip(&k).map(|(x, c)| x * c).sum();
            (p - y).powi(2)
        })
        .sum::<f64>()
        / a.len() as f64;
    println!(
        "fit on {FIT:?}: {} samples, residual RMS {:.3} kW",
        a.len(),
        res.sqrt() / 1000.0
    );
    println!(
        "k_copper {:.5e} W/Nm2, k_iron {:.5e} W/(rad/s)^1.5, k_windage {:.5e} W/(rad/s)^3, p_const {:.1} W, P_12V {:.1} W",
        k[0], k[1], k[2], k[3], k[4]
    );

    let out = PathBuf::from(OUT);
    std::fs::create_dir_all(&out).expect("output folder");
    write(&out.join("emachine.json"), &machine_file(&k));
    write(&out.join("mcu.json"), &mcu_file());
    write(
        &out.join("accessories.json"),
        &json!({
            "description": format!("BMW i3 12 V load served by the DC-DC converter: {:.0} W fitted on TripA01 + TripA03 standstill samples (fit_i3_edrive.rs), as a current at the 360 V nominal pack voltage.", k[4]),
            "hv_current_A": round(k[4] / NOMINAL_VOLTAGE_V, 4),
            "dcdc_efficiency": 0.92
        }),
    );

    // The bench with the files just written (not the copies compiled into p2sim).
    let abs = std::fs::canonicalize(&out).expect("output folder");
    let em = std::env::temp_dir().join("fit_i3_edrive_em.json");
    write(
        &em,
        &json!({"machine": abs.join("emachine.json").to_string_lossy(), "inverter": abs.join("mcu.json").to_string_lossy()}),
    );
    let def = bench::bench("edrive").expect("edrive bench");
    println!(
        "{:<8} {:>9} {:>10} {:>10} {:>10} {:>11} {:>11} {:>13}",
        "trip", "rows", "RMSE kW", "bias kW", "E meas kWh", "E sim kWh", "E err %", "E heat kWh"
    );
    for (set, trips) in [("fit", FIT), ("held-out", VALIDATE)] {
        println!("-- {set}");
        for t in trips {
            let mut log = read_trip(t);
            let v = col(&log, "battery_voltage").to_vec();
            let aux: Vec<f64> = aux_power_w(&log)
                .iter()
                .zip(&v)
                .map(|(p, v)| p / v.max(1.0))
                .collect();
            log.add_column(Column {
                name: "aux_current".into(),
                unit: "A".into(),
                quantity: Some(Quantity::Current),
                values: aux,
            })
            .expect("aux column");
            let mut topo = def
                .topology(Some(em.to_str().expect("path")))
                .expect("topology");
            topo.component_mut("acc").expect("acc").params =
                Value::String(abs.join("accessories.json").to_string_lossy().into_owned());
            topo.component_mut("mcu").expect("mcu").params = json!({"mcu": abs.join("mcu.json").to_string_lossy(), "emachine": abs.join("emachine.json").to_string_lossy()});
            (def.prepare)(&mut topo, &log).expect("prepare");
            let run = bench::simulate(def, &topo, &log, &BenchOptions::default()).expect("bench");
            let k = run
                .trace
                .signals
                .iter()
                .position(|s| s == "battery_current")
                .expect("battery_current");
            let (sim, meas) = (&run.trace.sim[k], &run.trace.meas[k]);
            let time = &run.trace.time;
            let heat = heating_w(&log);
            let (mut se, mut bias, mut es, mut em_, mut eh) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for j in 0..time.len() {
                let (ps, pm) = (sim[j] * v[j], meas[j] * v[j]);
                se += (ps - pm).powi(2);
                bias += ps - pm;
                let dt = if j + 1 < time.len() {
                    time[j + 1] - time[j]
                } else {
                    0.0
                };
                es += ps * dt;
                em_ += pm * dt;
                eh += heat[j] * dt;
            }
            let n = time.len() as f64;
            println!(
                "{:<8} {:>9} {:>10.3} {:>10.3} {:>10.3} {:>11.3} {:>11.2} {:>13.3}",
                t,
                time.len(),
                (se / n).sqrt() / 1000.0,
                bias / n / 1000.0,
                em_ / 3.6e6,
                es / 3.6e6,
                100.0 * (es - em_) / em_,
                eh / 3.6e6
            );
        }
    }
}
