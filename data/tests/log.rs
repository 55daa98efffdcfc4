//! Integration tests of the LOG_SCHEMA reader, column maps and writer.
#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::path::Path;

use plant_data::{ColumnMap, GapPolicy, Log, LogError, LogWriter, ReadOptions, Sampler};
use proptest::prelude::*;

fn read(text: &str) -> Result<Log, LogError> {
    Log::from_reader("t.csv", text.as_bytes(), None)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn non_numeric_cell() {
    let e = read("time,battery_current\n0,1\n1,abc\n").unwrap_err();
    assert_eq!(
        e,
        LogError::NonNumeric {
            file: "t.csv".into(),
            row: 3,
            column: "battery_current".into(),
            value: "abc".into()
        }
    );
    assert_eq!(
        e.to_string(),
        "t.csv: row 3, column battery_current: \"abc\" is not a number"
    );
    assert_eq!(
        (e.row(), e.column(), e.file()),
        (Some(3), Some("battery_current"), "t.csv")
    );
}

#[test]
fn infinite_cell() {
    for inf in ["inf", "-inf", "Infinity", "1e999"] {
        let e = read(&format!("time,engine_speed[rpm]\n0,1\n1,2\n2,{inf}\n")).unwrap_err();
        assert!(
            matches!(&e, LogError::NonFinite { row: 4, column, .. } if column == "engine_speed[rpm]"),
            "{inf}: {e}"
        );
        assert!(
            e.to_string()
                .starts_with("t.csv: row 4, column engine_speed[rpm]:"),
            "{e}"
        );
    }
}

#[test]
fn time_backwards_and_repeated() {
    let e = read("time,gear\n0,1\n1,1\n0.5,2\n").unwrap_err();
    assert!(
        matches!(e, LogError::TimeNotIncreasing { row: 4, ref column, .. } if column == "time"),
        "{e}"
    );
    let e = read("time,gear\n0,1\n1,1\n1,2\n").unwrap_err();
    assert!(
        matches!(e, LogError::TimeNotIncreasing { row: 4, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("row 4, column time"), "{e}");
    let e = read("time,gear\n0,1\n,1\n").unwrap_err();
    assert!(matches!(e, LogError::MissingTime { row: 3, .. }), "{e}");
}

#[test]
fn missing_columns() {
    let e = read("vehicle_speed\n1\n").unwrap_err();
    assert_eq!(
        e,
        LogError::MissingColumn {
            file: "t.csv".into(),
            column: "time".into()
        }
    );
    let log = read("time,vehicle_speed,gear\n0,1,\n1,2,\n").unwrap();
    assert!(log.has("vehicle_speed") && log.has("time"));
    assert!(!log.has("gear"), "a column never sampled is absent");
    assert!(log.require(&["time", "vehicle_speed"]).is_ok());
    let e = log
        .require(&["vehicle_speed", "gear", "brake_pedal"])
        .unwrap_err();
    assert_eq!(
        e,
        LogError::MissingColumn {
            file: "t.csv".into(),
            column: "gear".into()
        }
    );
    assert_eq!(e.to_string(), "t.csv: required column gear is missing");
}

#[test]
fn unknown_unit() {
    let e = read("time,vehicle_speed[furlong/fortnight]\n0,1\n").unwrap_err();
    assert!(
        matches!(&e, LogError::UnknownUnit { column, unit, .. } if column == "vehicle_speed[furlong/fortnight]" && unit == "furlong/fortnight"),
        "{e}"
    );
    // A known unit of another quantity is also rejected.
    let e = read("time,vehicle_speed[rpm]\n0,1\n").unwrap_err();
    assert!(
        e.to_string().contains("column vehicle_speed[rpm]") && e.to_string().contains("mph"),
        "{e}"
    );
    let e = read("time[parsec],x\n0,1\n").unwrap_err();
    assert!(matches!(e, LogError::UnknownUnit { .. }), "{e}");
}

#[test]
fn malformed_and_empty() {
    let e = read("time,gear\n0,1,5\n").unwrap_err();
    assert!(matches!(e, LogError::Malformed { row: 2, .. }), "{e}");
    assert!(matches!(read("").unwrap_err(), LogError::Empty { .. }));
    assert!(matches!(
        read("time,gear\n").unwrap_err(),
        LogError::Empty { .. }
    ));
    let e = read("time,vehicle_speed,vehicle_speed[mph]\n0,1,1\n").unwrap_err();
    assert!(matches!(e, LogError::DuplicateColumn { .. }), "{e}");
    let e = Log::read(Path::new("/no/such/file.csv"), None).unwrap_err();
    assert!(
        matches!(e, LogError::Io { .. }) && e.to_string().starts_with("/no/such/file.csv: "),
        "{e}"
    );
}

#[test]
fn zero_order_hold_and_leading_gap() {
    let log =
        read("time,battery_current,gear,extra\n0,,1,\n1,NaN,,7\n2,3,,nan\n3,,2,\n4,5,,\n").unwrap();
    assert_eq!(
        log.values("battery_current").unwrap(),
        &[3.0, 3.0, 3.0, 3.0, 5.0]
    );
    assert_eq!(log.values("gear").unwrap(), &[1.0, 1.0, 1.0, 2.0, 2.0]);
    assert_eq!(log.values("extra").unwrap(), &[7.0, 7.0, 7.0, 7.0, 7.0]);
    assert_eq!(log.len(), 5);
    assert_eq!(log.duration(), 4.0);
    assert_eq!(log.line_of(0), Some(2));
    // A short row is an error naming it (a cell not sampled is an empty cell, not a missing one).
    let e = read("time,a,b\n0,1,2\n1\n2,3\n").unwrap_err();
    assert!(
        matches!(&e, LogError::Malformed { row: 3, message, .. } if message.contains("1 cells for 3 columns")),
        "{e}"
    );
    let log = read("time,a,b\n0,1,2\n1,,\n2,3,\n").unwrap();
    assert_eq!(log.values("a").unwrap(), &[1.0, 1.0, 3.0]);
    assert_eq!(log.values("b").unwrap(), &[2.0, 2.0, 2.0]);
}

#[test]
fn unit_conversion() {
    let log = read(
        "time[ms],vehicle_speed[mph],ambient_temp[degF],battery_temp[K],motor_speed[rad/s],distance[mi],\
         ambient_pressure[bar],fuel_rate[kg/h],fuel_used[kg],accel_pedal[-],x[kW],y\n\
         0,10,122,300,100,1,1,3.6,1,0.5,2,3\n\
         500,20,32,273.15,0,2,1,3.6,1,0.5,2,3\n",
    )
    .unwrap();
    assert_eq!(log.time, vec![0.0, 0.5]);
    let v = |n: &str| log.values(n).unwrap().to_vec();
    assert!(close(v("vehicle_speed")[0], 16.09344, 1e-9));
    assert!(close(v("ambient_temp")[0], 50.0, 1e-9) && close(v("ambient_temp")[1], 0.0, 1e-9));
    assert!(close(v("battery_temp")[0], 26.85, 1e-9));
    assert!(close(v("motor_speed")[0], 954.929_658_551_372, 1e-9));
    assert!(close(v("distance")[1], 3.218_688, 1e-12));
    assert!(close(v("ambient_pressure")[0], 100.0, 1e-9));
    assert!(close(v("fuel_rate")[0], 1.0, 1e-12));
    assert!(close(v("fuel_used")[0], 1000.0, 1e-9));
    assert!(close(v("accel_pedal")[0], 50.0, 1e-12));
    let x = log.column("x").unwrap();
    assert_eq!(
        (x.unit.as_str(), x.values[0]),
        ("kW", 2.0),
        "pass-through keeps raw values"
    );
    assert_eq!(x.quantity, Some(plant_core::Quantity::Power));
    assert!(log.column("x[kW]").is_some());
    let s = log.column("motor_speed").unwrap();
    assert_eq!(s.unit, "rpm");
    assert!(close(s.bus_values().unwrap()[0], 100.0, 1e-9));
    assert_eq!(log.column("y").unwrap().unit, "");
}

#[test]
fn sampling() {
    let log = read("time,vehicle_speed,gear\n0,0,1\n1,10,2\n3,30,3\n").unwrap();
    assert_eq!(log.value_at("vehicle_speed", 0.5), Some(5.0));
    assert_eq!(log.value_at("gear", 2.9), Some(2.0), "indices are held");
    assert_eq!(log.hold_at("vehicle_speed", 2.0), Some(10.0));
    assert_eq!(log.linear_at("vehicle_speed", 2.0), Some(20.0));
    assert_eq!(log.linear_at("vehicle_speed", -1.0), Some(0.0));
    assert_eq!(log.linear_at("vehicle_speed", 9.0), Some(30.0));
    assert_eq!(log.hold_at("gear", 3.0), Some(3.0));
    assert_eq!(log.value_at("nope", 1.0), None);
    let mut s = log.sampler("vehicle_speed").unwrap();
    let expect = [
        (0.0, 0.0, 0.0, 10.0),
        (0.5, 0.0, 5.0, 10.0),
        (1.0, 10.0, 10.0, 10.0),
        (2.0, 10.0, 20.0, 10.0),
        (3.0, 30.0, 30.0, 10.0),
        (4.0, 30.0, 30.0, 10.0),
    ];
    for (t, h, l, d) in expect {
        assert_eq!((s.hold(t), s.linear(t), s.slope(t)), (h, l, d), "t = {t}");
    }
    // Backwards jumps still work.
    assert_eq!(s.linear(0.25), 2.5);
    assert_eq!(s.slope(-5.0), 10.0);
    let mut one = Sampler::new(vec![0.0], vec![4.0]);
    assert_eq!(
        (one.hold(3.0), one.linear(-1.0), one.slope(0.0)),
        (4.0, 4.0, 0.0)
    );
}

#[test]
fn sampler_matches_search() {
    let time: Vec<f64> = (0..500)
        .map(|i| i as f64 * 0.1 + ((i * 7) % 3) as f64 * 0.01)
        .collect();
    let vals: Vec<f64> = (0..500).map(|i| ((i * 13) % 17) as f64).collect();
    let mut log = Log::new("x", time.clone()).unwrap();
    log.add_column(plant_data::Column {
        name: "a".into(),
        unit: "-".into(),
        quantity: None,
        values: vals,
    })
    .unwrap();
    let mut s = log.sampler("a").unwrap();
    let mut t = -1.0;
    while t < 52.0 {
        assert_eq!(s.hold(t), log.hold_at("a", t).unwrap());
        assert!(close(s.linear(t), log.linear_at("a", t).unwrap(), 1e-12));
        t += 0.037;
    }
}

#[test]
fn split_constant_retain() {
    let log = read("time,vehicle_speed,gear\n0,0,1\n1,10,2\n2,30,3\n3,30,3\n").unwrap();
    let (a, b) = log.split_at_fraction(0.5);
    assert_eq!(a.time, vec![0.0, 1.0]);
    assert_eq!(b.time, vec![2.0, 3.0]);
    assert_eq!(b.values("gear").unwrap(), &[3.0, 3.0]);
    assert_eq!(b.line_of(0), Some(4));
    let (a0, b0) = log.split_at_fraction(0.0);
    assert_eq!((a0.len(), b0.len()), (1, 3));
    let mut log = log.with_constant("ambient_temp", 0.0);
    let c = log.column("ambient_temp").unwrap();
    assert_eq!(
        (c.unit.as_str(), c.values.as_slice()),
        ("degC", &[0.0; 4][..])
    );
    assert!(close(c.bus_values().unwrap()[0], 273.15, 1e-12));
    log.retain(&["gear"]);
    assert!(
        log.has("gear") && !log.has("vehicle_speed") && !log.has("ambient_temp") && log.has("time")
    );
    let mut b2 = b.clone();
    b2.rebase_time();
    assert_eq!(b2.time, vec![0.0, 1.0]);
}

#[test]
fn gz_read() {
    let dir = std::env::temp_dir().join(format!("plant_data_gz_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("log.csv.gz");
    let mut enc = flate2::write::GzEncoder::new(
        std::fs::File::create(&path).unwrap(),
        flate2::Compression::fast(),
    );
    enc.write_all(b"time,vehicle_speed[m/s]\n0,1\n1,2\n")
        .unwrap();
    enc.finish().unwrap();
    let log = Log::read(&path, None).unwrap();
    let v = log.values("vehicle_speed").unwrap();
    assert!(close(v[0], 3.6, 1e-12) && close(v[1], 7.2, 1e-12), "{v:?}");
    assert_eq!(log.source, path.display().to_string());
    // Writer to .gz and back.
    let path2 = dir.join("out.csv.gz");
    {
        let mut w = LogWriter::create(&path2, &[("vehicle_speed", ""), ("gear", "")]).unwrap();
        w.write_bus_row(0.0, &[10.0, 1.0]).unwrap();
        w.write_bus_row(0.5, &[f64::NAN, 2.0]).unwrap();
        // Nothing is in place before the writer closes.
        assert!(!path2.exists());
        w.close().unwrap();
    }
    let log = Log::read(&path2, None).unwrap();
    assert!(close(log.values("vehicle_speed").unwrap()[1], 36.0, 1e-12));
    assert_eq!(log.values("gear").unwrap(), &[1.0, 2.0]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn user_map() {
    let map = ColumnMap::from_json(
        "m.json",
        r#"{"name": "m", "columns": {
            "time": {"from": "t_ms", "unit": "ms"},
            "battery_current": {"from": "I", "scale": -1},
            "motor_speed": {"from": "v [km/h]", "unit": "rpm", "scale": 73.3},
            "vehicle_speed": {"from": "v [km/h]"},
            "ambient_temp": {"from": "T_amb", "unit": "degF", "optional": true},
            "engine_speed": {"from": "n_eng", "unit": "rad/s", "offset": 1.0}
        }, "keep_unmapped": true}"#,
    )
    .unwrap();
    let text = "t_ms,I,v [km/h],n_eng,gear,other [V]\n0,-2,10,0,1,5\n100,-4,20,,2,6\n";
    let log = Log::from_reader("u.csv", text.as_bytes(), Some(&map)).unwrap();
    assert_eq!(log.time, vec![0.0, 0.1]);
    assert_eq!(log.values("battery_current").unwrap(), &[2.0, 4.0]);
    assert!(close(log.values("motor_speed").unwrap()[1], 1466.0, 1e-9));
    assert_eq!(log.values("vehicle_speed").unwrap(), &[10.0, 20.0]);
    assert!(close(
        log.values("engine_speed").unwrap()[1],
        30.0 / std::f64::consts::PI,
        1e-9
    ));
    assert!(!log.has("ambient_temp"));
    assert_eq!(
        log.values("gear").unwrap(),
        &[1.0, 2.0],
        "unmapped table signal kept"
    );
    assert_eq!(log.values("other").unwrap(), &[5.0, 6.0]);
    assert!(!log.has("I"), "a used source column is not passed through");
    let mut m2 = map.clone();
    m2.columns.get_mut("ambient_temp").unwrap().optional = false;
    let e = Log::from_reader("u.csv", text.as_bytes(), Some(&m2)).unwrap_err();
    assert!(
        matches!(&e, LogError::MissingSource { target, source_column, .. } if target == "ambient_temp" && source_column == "T_amb"),
        "{e}"
    );
    assert!(
        e.to_string().contains("ambient_temp") && e.to_string().contains("T_amb"),
        "{e}"
    );
    let mut m3 = map.clone();
    m3.keep_unmapped = false;
    let log = Log::from_reader("u.csv", text.as_bytes(), Some(&m3)).unwrap();
    assert!(!log.has("gear") && !log.has("other"));
    // Row numbers of a mapped source column.
    let e = Log::from_reader(
        "u.csv",
        "t_ms,I,v [km/h],n_eng\n0,1,1,1\n0,1,x,1\n".as_bytes(),
        Some(&map),
    )
    .unwrap_err();
    assert!(
        matches!(&e, LogError::NonNumeric { row: 3, column, .. } if column == "v [km/h]"),
        "{e}"
    );
    let e = Log::from_reader(
        "u.csv",
        "t_ms,I,v [km/h],n_eng\n0,1,1,1\n0,1,1,1\n".as_bytes(),
        Some(&map),
    )
    .unwrap_err();
    assert!(
        matches!(&e, LogError::TimeNotIncreasing { row: 3, column, .. } if column == "t_ms"),
        "{e}"
    );
}

#[test]
fn derived_grade() {
    // 36 km/h = 10 m/s on a 5 % slope, 1 Hz.
    let mut text = String::from("Time [s],Velocity [km/h],Elevation [m]\n");
    for i in 0..100 {
        text.push_str(&format!("{i},36,{}\n", 100.0 + 0.5 * i as f64));
    }
    let map = ColumnMap::builtin("bmw_i3_tum").unwrap();
    let mut m = map.clone();
    for k in [
        "motor_torque",
        "battery_voltage",
        "battery_current",
        "battery_temp",
        "battery_soc",
        "accel_pedal",
    ] {
        m.columns.get_mut(k).unwrap().optional = true;
    }
    let log = Log::from_reader("g.csv", text.as_bytes(), Some(&m)).unwrap();
    let g = log.values("road_grade").unwrap();
    assert!(g.iter().all(|&x| close(x, 5.0, 1e-9)), "{g:?}");
    assert!(close(
        log.values("motor_speed").unwrap()[0],
        36.0 * 73.249_167_856,
        1e-3
    ));
}

fn measured(rel: &str) -> std::path::PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/measured/")).join(rel)
}

#[test]
fn panasonic_us06_25c() {
    let map = ColumnMap::builtin("panasonic_18650pf").unwrap();
    let log = Log::read(
        &measured("battery_panasonic_18650pf/pan18650pf_25C_us06.csv.gz"),
        Some(&map),
    )
    .unwrap();
    log.require(&[
        "time",
        "battery_voltage",
        "battery_current",
        "battery_temp",
        "ambient_temp",
    ])
    .unwrap();
    assert!(log.len() > 1000);
    let i = log.values("battery_current").unwrap();
    let mean = i.iter().sum::<f64>() / i.len() as f64;
    assert!(mean > 0.0, "discharge is positive: mean current {mean} A");
    let v = log.values("battery_voltage").unwrap();
    // 2.5..4.25 V; the test ends at the 2.5 V cut-off, which the last pulse overshoots by a few
    // mV (2.49369 V at line 45061 under 15.6 A): allow 10 mV below.
    let (lo, hi) = v
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(lo >= 2.49 && hi <= 4.25, "voltage range {lo}..{hi}");
    assert!(v.iter().filter(|&&x| x < 2.5).count() <= 1);
    let t = log.values("battery_temp").unwrap();
    assert!(t.iter().all(|&x| (15.0..50.0).contains(&x)));
    assert!(
        log.has("ah_Ah") && log.has("wh_Wh"),
        "unmapped columns kept"
    );
}

#[test]
fn bmw_i3_trip() {
    let map = ColumnMap::load("bmw_i3_tum").unwrap();
    let log = Log::read(
        &measured("vehicle_bmw_i3_tum_realdriving/TripA01.csv.gz"),
        Some(&map),
    )
    .unwrap();
    log.require(&[
        "vehicle_speed",
        "motor_speed",
        "motor_torque",
        "battery_voltage",
        "battery_current",
        "battery_soc",
        "battery_temp",
        "road_grade",
        "ambient_temp",
    ])
    .unwrap();
    let v = log.values("vehicle_speed").unwrap();
    let n = log.values("motor_speed").unwrap();
    let k = v
        .iter()
        .position(|&x| (x - 50.0).abs() < 0.5)
        .expect("a sample near 50 km/h");
    let at50 = n[k] * 50.0 / v[k];
    assert!(
        (at50 - 3660.0).abs() < 10.0,
        "motor speed at 50 km/h: {at50}"
    );
    // Discharge positive: over the trip, mean power into the motor is positive.
    let i = log.values("battery_current").unwrap();
    let mean = i.iter().sum::<f64>() / i.len() as f64;
    assert!(mean > 0.0, "mean current {mean}");
    let g = log.values("road_grade").unwrap();
    assert!(g.iter().all(|x| x.abs() < 30.0), "grade within +-30 %");
    assert!(log.has("Longitudinal Acceleration [m/s^2]"));
    assert!((log.line_of(0), log.time[0]) == (Some(2), 0.0));
}

#[test]
fn other_measured_files_read() {
    let pan = ColumnMap::builtin("panasonic_18650pf").unwrap();
    for f in [
        "pan18650pf_25C_c20_ocv.csv",
        "pan18650pf_0C_hppc.csv.gz",
        "pan18650pf_n20C_trise_us06.csv.gz",
    ] {
        // HPPC tests log their hour-long rests sparsely: read as identification reads them.
        let log = Log::read_with(
            &measured(&format!("battery_panasonic_18650pf/{f}")),
            Some(&pan),
            &ReadOptions {
                gaps: GapPolicy::Keep,
                ..Default::default()
            },
        )
        .unwrap();
        log.require(&["battery_voltage", "battery_current"])
            .unwrap();
    }
    let bmw = ColumnMap::builtin("bmw_i3_tum").unwrap();
    let log = Log::read(
        &measured("vehicle_bmw_i3_tum_realdriving/TripB33.csv.gz"),
        Some(&bmw),
    )
    .unwrap();
    assert!(log.duration() > 300.0);
}

fn column_strategy(rows: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(
        prop_oneof![
            3 => any::<f64>().prop_filter("finite", |x| x.is_finite()),
            1 => Just(f64::NAN),
            1 => -1e6f64..1e6,
        ],
        rows,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn writer_reader_round_trip(
        dts in prop::collection::vec(1e-6f64..10.0, 1..40),
        t0 in -1e3f64..1e3,
        ncols in 1usize..5,
        seed in prop::collection::vec(column_strategy(40), 5),
    ) {
        let rows = dts.len();
        let mut time = Vec::with_capacity(rows);
        let mut t = t0;
        for dt in &dts {
            time.push(t);
            let next = t + dt;
            t = if next > t { next } else { t + 1.0 };
        }
        let names_all = ["vehicle_speed", "gear", "battery_current", "my_signal", "ambient_temp"];
        let names = &names_all[..ncols];
        let cols: Vec<Vec<f64>> = seed[..ncols].iter().map(|c| c[..rows].to_vec()).collect();
        let mut buf = Vec::new();
        {
            let mut w = LogWriter::new(&mut buf, names).unwrap();
            for r in 0..rows {
                let vals: Vec<f64> = cols.iter().map(|c| c[r]).collect();
                w.write_row(time[r], &vals).unwrap();
            }
            w.finish().unwrap();
        }
        let log = Log::from_reader_with("rt.csv", buf.as_slice(), None, &ReadOptions::PERMISSIVE).unwrap();
        prop_assert_eq!(&log.time, &time);
        for (name, col) in names.iter().zip(&cols) {
            // Expected: zero-order hold with the leading gap backfilled; never sampled = absent.
            match col.iter().position(|v| !v.is_nan()) {
                None => prop_assert!(!log.has(name)),
                Some(first) => {
                    let mut last = col[first];
                    let expect: Vec<f64> = col.iter().map(|&v| { if !v.is_nan() { last = v; } last }).collect();
                    let mut expect = expect;
                    for e in expect.iter_mut().take(first) { *e = col[first]; }
                    prop_assert_eq!(log.values(name).unwrap(), expect.as_slice());
                }
            }
        }
    }
}

#[test]
fn repeated_time_policy() {
    let text = "t,I\n0,1\n1,2\n1,3\n2,4\n";
    let mut map = ColumnMap::from_json(
        "m",
        r#"{"name":"m","columns":{"time":{"from":"t"},"battery_current":{"from":"I"}}}"#,
    )
    .unwrap();
    let e = Log::from_reader("r.csv", text.as_bytes(), Some(&map)).unwrap_err();
    assert!(
        matches!(e, LogError::TimeNotIncreasing { row: 4, .. }),
        "{e}"
    );
    map.repeated_time = plant_data::RepeatedTime::KeepLast;
    let log = Log::from_reader("r.csv", text.as_bytes(), Some(&map)).unwrap();
    assert_eq!(
        (log.time.as_slice(), log.values("battery_current").unwrap()),
        (&[0.0, 1.0, 2.0][..], &[1.0, 3.0, 4.0][..])
    );
    assert_eq!(log.line_of(2), Some(5));
    map.repeated_time = plant_data::RepeatedTime::KeepFirst;
    let log = Log::from_reader("r.csv", text.as_bytes(), Some(&map)).unwrap();
    assert_eq!(log.values("battery_current").unwrap(), &[1.0, 2.0, 4.0]);
    let e = Log::from_reader("r.csv", "t,I\n0,1\n1,2\n0.5,3\n".as_bytes(), Some(&map)).unwrap_err();
    assert!(
        matches!(e, LogError::TimeNotIncreasing { row: 4, .. }),
        "{e}"
    );
}

#[test]
fn bmw_grade_stats() {
    let map = ColumnMap::builtin("bmw_i3_tum").unwrap();
    for trip in ["TripA01", "TripA06"] {
        let log = Log::read(
            &measured(&format!("vehicle_bmw_i3_tum_realdriving/{trip}.csv.gz")),
            Some(&map),
        )
        .unwrap();
        let g = log.values("road_grade").unwrap();
        let mean_abs = g.iter().map(|x| x.abs()).sum::<f64>() / g.len() as f64;
        let max = g.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        eprintln!("{trip}: mean |grade| {mean_abs:.2} %, max {max:.1} %");
        assert!(mean_abs < 6.0, "{trip}: mean |grade| {mean_abs}");
    }
}

#[test]
fn implausible_values_name_row_column_and_range() {
    // A current of 1e30 A, a SOC of 150 %, a grade of 1e6 %: each an error naming where.
    for (text, row, column, signal) in [
        (
            "time,battery_current\n0,1\n1,1e30\n",
            3,
            "battery_current",
            "battery_current",
        ),
        ("time,battery_soc\n0,150\n", 2, "battery_soc", "battery_soc"),
        (
            "time,road_grade[-]\n0,0\n1,0\n2,1e4\n",
            4,
            "road_grade[-]",
            "road_grade",
        ),
        (
            "time,vehicle_speed\n0,0\n1,-3\n",
            3,
            "vehicle_speed",
            "vehicle_speed",
        ),
        ("time\n1e308\n", 2, "time", "time"),
    ] {
        let e = read(text).unwrap_err();
        assert!(
            matches!(&e, LogError::Implausible { row: r, column: c, signal: s, .. }
                if *r == row && c == column && *s == signal),
            "{text:?}: {e}"
        );
        let msg = e.to_string();
        assert!(msg.contains("plausible range") && msg.len() < 300, "{msg}");
        // Allowed on request: the values are read as written.
        let opts = ReadOptions {
            allow_implausible: true,
            ..Default::default()
        };
        Log::from_reader_with("t.csv", text.as_bytes(), None, &opts).unwrap();
    }
    // The map's scaling comes first: a sign flip of a negative speed column is plausible, a
    // scale of 1e308 overflows (not finite even when implausible values are allowed).
    let map = ColumnMap::from_json(
        "m",
        r#"{"name":"m","columns":{"time":{"from":"t"},"vehicle_speed":{"from":"v","scale":-1},
            "battery_current":{"from":"i","scale":1e308}}}"#,
    )
    .unwrap();
    let e =
        Log::from_reader("m.csv", "t,v,i\n0,-5,1\n1,-6,10\n".as_bytes(), Some(&map)).unwrap_err();
    assert!(
        matches!(&e, LogError::Implausible { row: 2, column, .. } if column == "i (as battery_current)"),
        "{e}"
    );
    let e = Log::from_reader_with(
        "m.csv",
        "t,v,i\n0,-5,1\n1,-6,10\n".as_bytes(),
        Some(&map),
        &ReadOptions::PERMISSIVE,
    )
    .unwrap_err();
    assert!(matches!(&e, LogError::NonFinite { row: 3, .. }), "{e}");
    // A clamp bounds a data set's known quirk before the check.
    let map = ColumnMap::from_json(
        "m",
        r#"{"name":"m","columns":{"time":{"from":"t"},"accel_pedal":{"from":"p","clamp":[0,100]}}}"#,
    )
    .unwrap();
    let log = Log::from_reader("m.csv", "t,p\n0,50\n1,135\n".as_bytes(), Some(&map)).unwrap();
    assert_eq!(log.values("accel_pedal").unwrap(), &[50.0, 100.0]);
    assert!(ColumnMap::from_json(
        "m",
        r#"{"name":"m","columns":{"accel_pedal":{"from":"p","clamp":[5,1]}}}"#
    )
    .is_err());
    // Every plausible range holds the signal's own everyday values and excludes absurd ones.
    for s in plant_data::signals() {
        assert!(s.range.0 < s.range.1, "{}", s.name);
        assert!(!s.plausible(1e30) && !s.plausible(-1e30), "{}", s.name);
    }
}

#[test]
fn gaps_are_errors_unless_held_or_split() {
    // 0.1 s rows with a 1 h hole after row 5 (line 6).
    let mut text = String::from("time,battery_current\n");
    for i in 0..10 {
        let t = if i < 5 {
            i as f64 * 0.1
        } else {
            3600.0 + i as f64 * 0.1
        };
        text.push_str(&format!("{t},{}\n", i));
    }
    let e = read(&text).unwrap_err();
    assert!(
        matches!(
            &e,
            LogError::Gap {
                row_before: 6,
                row: 7,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("--hold-gaps"), "{e}");
    let opts = |gaps| ReadOptions {
        gaps,
        ..Default::default()
    };
    // Hold: one row inserted before the row after the gap, with the values before it.
    let log =
        Log::from_reader_with("t.csv", text.as_bytes(), None, &opts(GapPolicy::Hold)).unwrap();
    assert_eq!(log.len(), 11);
    assert_eq!(log.values("battery_current").unwrap()[5], 4.0);
    assert!((log.time[5] - (log.time[6] - 0.1)).abs() < 1e-9);
    assert!((log.linear_at("battery_current", 1800.0).unwrap() - 4.0).abs() < 1e-12);
    // Split: the rows as they are, in two parts; a slice keeps the parts it holds.
    let log =
        Log::from_reader_with("t.csv", text.as_bytes(), None, &opts(GapPolicy::Split)).unwrap();
    assert_eq!(log.len(), 10);
    assert_eq!(log.segments(), vec![0..5, 5..10]);
    assert_eq!(log.slice(2, 8).segments(), vec![0..3, 3..6]);
    assert_eq!(log.slice(5, 10).segments(), vec![0..5]);
    // Keep: as before.
    let log =
        Log::from_reader_with("t.csv", text.as_bytes(), None, &opts(GapPolicy::Keep)).unwrap();
    assert_eq!(log.segments(), vec![0..10]);
    // An uneven log within the limit is no gap.
    let log = read("time,a\n0,1\n0.1,1\n0.2,1\n30,1\n30.1,1\n").unwrap();
    assert_eq!(log.gaps().0, Vec::<usize>::new());
}

#[test]
fn long_cells_are_quoted_short() {
    let cell = "x".repeat(20_000);
    let e = read(&format!("time,a\n0,{cell}\n")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.len() < 200, "{} bytes", msg.len());
    assert!(msg.contains("row 2") && msg.contains("column a"), "{msg}");
}

#[test]
fn first_sampled_rows() {
    let log = read("time,battery_soc,gear\n0,,1\n1,,\n2,80,\n3,79,2\n").unwrap();
    assert_eq!(log.first_sampled("battery_soc"), Some(2));
    assert_eq!(log.line_number(2), 4);
    assert_eq!(log.first_sampled("gear"), Some(0));
    assert_eq!(log.first_sampled("nope"), None);
    assert_eq!(log.slice(1, 4).first_sampled("battery_soc"), Some(1));
    assert_eq!(
        log.clone()
            .with_constant("battery_soc", 50.0)
            .first_sampled("battery_soc"),
        Some(0)
    );
}

#[test]
fn a_real_recording_joint_is_found() {
    // TripB02 joins two recordings at row 1999: speed 35 -> 0 km/h, elevation +28 m in 0.1 s.
    // The grade derived over 50 m of distance jumps past any road's; the reader says where.
    let bmw = ColumnMap::builtin("bmw_i3_tum").unwrap();
    let path = measured("vehicle_bmw_i3_tum_realdriving/TripB02.csv.gz");
    let e = Log::read(&path, Some(&bmw)).unwrap_err();
    assert!(
        matches!(&e, LogError::Implausible { row, column, signal, .. }
            if (1950..=2010).contains(row) && column == "Elevation [m] (as road_grade)" && *signal == "road_grade"),
        "{e}"
    );
    let opts = ReadOptions {
        allow_implausible: true,
        ..Default::default()
    };
    let log = Log::read_with(&path, Some(&bmw), &opts).unwrap();
    assert_eq!(log.len(), 16113);
}

#[test]
fn a_stream_without_line_breaks_is_refused() {
    // As /dev/zero would be: refused after the line limit, not read without end.
    let zeros = std::io::Read::take(std::io::repeat(0u8), 8 << 20);
    let e = Log::from_reader("zeros", zeros, None).unwrap_err();
    assert!(
        matches!(&e, LogError::Io { message, .. } if message.contains("line longer than")),
        "{e}"
    );
}
