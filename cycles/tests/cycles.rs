//! Cycle files, checks and transformations.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use plant_cycles::{Cycle, CycleError};
use plant_data::{Log, LogError, ReadOptions};

fn tmp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plant_cycles_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn csv_cycle() {
    let p = tmp(
        "mine.csv",
        "time,vehicle_speed,road_grade\n0,0,0\n1,36,1\n2,72,2\n3,0,\n",
    );
    let c = Cycle::from_csv(&p).unwrap();
    assert_eq!(c.name, "mine");
    assert_eq!(c.speed, vec![0.0, 10.0, 20.0, 0.0]);
    assert_eq!(c.grade.as_deref(), Some(&[0.0, 1.0, 2.0, 2.0][..]));
    assert!((c.distance_km() - 0.03).abs() < 1e-12);
    let c2 = Cycle::load(p.to_str().unwrap()).unwrap();
    assert_eq!(c2, c);
    let p = tmp("mph.csv", "time,vehicle_speed[mph]\n0,0\n1,10\n");
    assert!((Cycle::from_csv(&p).unwrap().speed[1] - 4.4704).abs() < 1e-12);
    let p = tmp(
        "fast.csv",
        "cycSecs,cycMps,cycGrade,cycRoadType\n0,0,0,0\n1,2,0.01,0\n",
    );
    let c = Cycle::from_csv(&p).unwrap();
    assert!(c.speed[0] == 0.0 && (c.speed[1] - 2.0).abs() < 1e-12);
    assert!((c.grade.unwrap()[1] - 1.0).abs() < 1e-12);
}

#[test]
fn bad_cycles_name_the_row() {
    let p = tmp("neg.csv", "time,vehicle_speed\n0,0\n1,5\n2,-3\n");
    let e = Cycle::from_csv(&p).unwrap_err();
    assert!(
        matches!(&e, CycleError::Log(LogError::Implausible { row: 4, file, .. }) if file.ends_with("neg.csv")),
        "{e}"
    );
    // Read past the plausibility check, the cycle still refuses a negative speed.
    let e = Cycle::from_csv_with(&p, None, &ReadOptions::PERMISSIVE).unwrap_err();
    assert!(
        matches!(&e, CycleError::Invalid { row: 4, file, .. } if file.ends_with("neg.csv")),
        "{e}"
    );
    assert!(
        e.to_string().contains("row 4") && e.to_string().contains("negative"),
        "{e}"
    );
    // Implausible speed and grade, in a file or built: errors naming the row.
    let p = tmp(
        "grade.csv",
        "time,vehicle_speed,road_grade\n0,0,0\n1,5,1e6\n",
    );
    let e = Cycle::from_csv(&p).unwrap_err();
    assert!(
        matches!(&e, CycleError::Log(LogError::Implausible { row: 3, .. })),
        "{e}"
    );
    let e = Cycle::new("x", vec![0.0, 1.0], vec![0.0, 1e4], None).unwrap_err();
    assert!(
        matches!(&e, CycleError::Invalid { row: 2, message, .. } if message.contains("plausible")),
        "{e}"
    );
    let e = Cycle::new("x", vec![0.0, 1.0], vec![0.0, 1.0], Some(vec![0.0, -80.0])).unwrap_err();
    assert!(matches!(&e, CycleError::Invalid { row: 2, .. }), "{e}");
    // A gap of 1e9 s in a 1 s cycle is an error naming the rows.
    let p = tmp(
        "gap.csv",
        "time,vehicle_speed\n0,0\n1,5\n2,5\n1000000000,5\n",
    );
    let e = Cycle::from_csv(&p).unwrap_err();
    assert!(
        matches!(
            &e,
            CycleError::Log(LogError::Gap {
                row_before: 4,
                row: 5,
                ..
            })
        ),
        "{e}"
    );
    let p = tmp("back.csv", "time,vehicle_speed\n0,0\n2,5\n1,3\n");
    let e = Cycle::from_csv(&p).unwrap_err();
    assert!(
        matches!(
            &e,
            CycleError::Log(LogError::TimeNotIncreasing { row: 4, .. })
        ),
        "{e}"
    );
    assert!(e.to_string().contains("back.csv: row 4"), "{e}");
    let p = tmp("inf.csv", "time,vehicle_speed\n0,0\n1,inf\n");
    let e = Cycle::from_csv(&p).unwrap_err();
    assert!(
        matches!(&e, CycleError::Log(LogError::NonFinite { row: 3, .. })),
        "{e}"
    );
    let p = tmp("nospeed.csv", "time,gear\n0,0\n1,1\n");
    let e = Cycle::from_csv(&p).unwrap_err();
    assert!(
        matches!(&e, CycleError::Log(LogError::MissingColumn { column, .. }) if column == "vehicle_speed"),
        "{e}"
    );
    let e = Cycle::new("x", vec![0.0, 1.0, 1.0], vec![0.0; 3], None).unwrap_err();
    assert!(matches!(e, CycleError::Invalid { row: 3, .. }), "{e}");
    let e = Cycle::new("x", vec![0.0, 1.0], vec![0.0, f64::NAN], None).unwrap_err();
    assert!(matches!(e, CycleError::Invalid { row: 2, .. }), "{e}");
    assert!(Cycle::new("x", vec![0.0], vec![0.0], None).is_err());
}

#[test]
fn resample_repeat() {
    let c = Cycle::builtin("udds").unwrap();
    let r = c.resample(0.1).unwrap();
    assert_eq!(r.len(), 13691);
    assert!((r.distance_km() - c.distance_km()).abs() < 1e-9);
    assert_eq!(*r.time.last().unwrap(), 1369.0);
    let r = c.resample(7.0).unwrap();
    assert_eq!(r.time.last(), Some(&(195.0 * 7.0)));
    assert!(c.resample(0.0).is_err());
    let x3 = c.repeat(3);
    assert_eq!(x3.len(), 3 * c.len());
    assert!((x3.distance_km() - 3.0 * c.distance_km()).abs() < 1e-9);
    assert_eq!(x3.duration(), 3.0 * 1370.0 - 1.0);
    assert!(Cycle::new(x3.name.clone(), x3.time.clone(), x3.speed.clone(), None).is_ok());
    let mut s = c.speed_sampler();
    assert_eq!(s.linear(100.5), 0.5 * (c.speed[100] + c.speed[101]));
    assert_eq!(c.speed_at(100.0), c.speed[100]);
    assert_eq!(
        c.speed_at(100.25),
        c.speed[100] + 0.25 * (c.speed[101] - c.speed[100])
    );
    assert_eq!(c.grade_at(3.0), 0.0);
}

#[test]
fn log_round_trip() {
    let c = Cycle::builtin("us06").unwrap();
    let log: Log = c.to_log().unwrap();
    let back = Cycle::from_log(&log).unwrap();
    assert_eq!(back.time, c.time);
    for (a, b) in back.speed.iter().zip(&c.speed) {
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn bmw_trip_as_cycle() {
    let map = plant_data::ColumnMap::builtin("bmw_i3_tum").unwrap();
    let p = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/measured/vehicle_bmw_i3_tum_realdriving/TripA01.csv.gz"
    ));
    let c = Cycle::from_csv_with_map(&p, &map).unwrap();
    assert_eq!(c.name, "TripA01");
    assert!(c.grade.is_some());
    assert!(c.max_speed() * 3.6 < 60.0);
    assert!(c.distance_km() > 3.0, "{}", c.distance_km());
}
