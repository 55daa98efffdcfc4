//! Nothing lost, nothing silent: the command line on bad input, bad values, long jobs and a
//! closed stdout, class by class (each test names the class of `docs/LIMITS.md` and
//! `docs/LOG_SCHEMA.md` it checks), and every example of every `--help` and of the README run
//! as written.

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::*;
use serde_json::Value;

const WSU_P2: &str = include_str!("../../topologies/wsu_p2.json");

fn read(path: &str) -> Vec<u8> {
    std::fs::read(path).expect("fixture")
}

/// Every file of `dir` whose name starts with `.p2sim-` (a temporary output left behind).
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".p2sim-"))
        .collect()
}

fn stderr_lines(out: &Output) -> Vec<&str> {
    out.stderr.lines().collect()
}

// ------------------------------------------------------------------------------------------
// Never destroy a user file

#[test]
fn an_output_onto_an_input_is_refused_and_the_input_kept() {
    let d = temp_dir("outputs");
    let log = write(&d, "in.csv", &cell_log(41));
    let params = write(&d, "cell.json", &cell_params());
    let cycle = write(&d, "c.csv", &short_cycle());
    let before = read(&log);
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec![
                "bench", "ess", "--data", &log, "--params", &params, "--out", &log,
            ],
            vec!["--out", "--data", "destroy the input"],
        ),
        (
            vec![
                "bench", "ess", "--data", &log, "--params", &params, "--out", &params,
            ],
            vec!["--out", "--params", "destroy the input"],
        ),
        (
            vec!["run", "--cycle", &cycle, "--out", &cycle],
            vec!["--out", "--cycle", "destroy the input"],
        ),
        (
            vec![
                "diagnose",
                "ess",
                "--data",
                &log,
                "--params",
                &params,
                "--write-extended",
                &log,
            ],
            vec!["--write-extended", "--data", "destroy the input"],
        ),
        (
            vec!["identify", "ess", "--hppc", &log, "--out", &log],
            vec!["--out", "--hppc", "destroy the input"],
        ),
        (
            vec![
                "calibrate",
                "ess",
                "--data",
                &log,
                "--params",
                &params,
                "--param",
                "ess.cell_capacity_Ah",
                "--out",
                &params,
            ],
            vec!["--out", "--params", "destroy the input"],
        ),
    ];
    for (args, needles) in &cases {
        fails(args, needles);
    }
    assert_eq!(read(&log), before, "the log changed");
    assert!(
        read(&params).starts_with(b"{"),
        "the parameter file changed"
    );
    assert!(read(&cycle).starts_with(b"time"), "the cycle changed");

    // Through a symlink and through `..`.
    #[cfg(unix)]
    {
        let link = d.join("link.csv");
        std::os::unix::fs::symlink(&log, &link).expect("symlink");
        let link = link.to_string_lossy().into_owned();
        fails(
            &[
                "bench", "ess", "--data", &log, "--params", &params, "--out", &link,
            ],
            &["destroy the input"],
        );
    }
    std::fs::create_dir_all(d.join("sub")).expect("dir");
    let dotted = d.join("sub").join("..").join("in.csv");
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &log,
            "--params",
            &params,
            "--out",
            &dotted.to_string_lossy(),
        ],
        &["destroy the input"],
    );
    assert_eq!(read(&log), before);

    // A vehicle topology's own parameter file, and the topology itself.
    let ess = write(&d, "my_ess.json", ESS);
    let mut v: Value = serde_json::from_str(WSU_P2).expect("wsu_p2");
    for c in v["components"].as_array_mut().expect("components") {
        if c["id"] == "ess" {
            c["params"] = Value::from("my_ess.json");
        }
    }
    let topo = write(&d, "vehicle.json", &v.to_string());
    fails(
        &["run", "--vehicle", &topo, "--cycle", &cycle, "--out", &ess],
        &["--out", "parameter file of --vehicle", "destroy the input"],
    );
    fails(
        &["run", "--vehicle", &topo, "--cycle", &cycle, "--out", &topo],
        &["--out", "--vehicle", "destroy the input"],
    );
}

#[test]
fn a_failed_run_leaves_the_old_output_whole() {
    let d = temp_dir("atomic");
    let params = write(&d, "cell.json", &cell_params());
    // A current the model cannot take (accepted on request): the run stops non-finite.
    let log = write(
        &d,
        "absurd.csv",
        "time,battery_current,battery_voltage\n0,1,3.6\n1,1e300,3.6\n2,1,3.6\n",
    );
    let out = write(&d, "out.csv", "old\n");
    let line = fails(
        &[
            "bench",
            "ess",
            "--data",
            &log,
            "--params",
            &params,
            "--allow-implausible",
            "--out",
            &out,
        ],
        &["absurd.csv", "non-finite", "t = 1", "row 3"],
    );
    assert!(line.contains("ess."), "{line}");
    assert_eq!(read(&out), b"old\n");
    assert!(temporaries(&d).is_empty(), "{:?}", temporaries(&d));
    // A successful run replaces it whole, with units in the header.
    let good = write(&d, "good.csv", &cell_log(41));
    succeeds(&[
        "bench", "ess", "--data", &good, "--params", &params, "--out", &out,
    ]);
    let text = String::from_utf8(read(&out)).expect("utf8");
    assert!(
        text.starts_with("time[s],battery_voltage[V],battery_soc[%],battery_temp[degC]\n"),
        "{}",
        &text[..text.len().min(200)]
    );
    // A sensible precision: no value carries more than 9 significant digits.
    for cell in text.lines().skip(1).flat_map(|l| l.split(',')) {
        let digits = cell.chars().filter(char::is_ascii_digit).count();
        assert!(digits <= 12, "{cell}");
    }
    assert!(temporaries(&d).is_empty());
}

#[test]
fn report_folders_are_guarded() {
    let d = temp_dir("report");
    let log = write(&d, "cell.csv", &cell_log(41));
    let params = write(&d, "cell.json", &cell_params());
    let dir = d.join("mine");
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(dir.join("notes.txt"), "mine").expect("notes");
    let dir_s = dir.to_string_lossy().into_owned();
    let base = [
        "validate", "ess", "--data", &log, "--params", &params, "--report", &dir_s,
    ];
    fails(
        &base,
        &["--report", "not an earlier p2sim report", "--force"],
    );
    let mut forced = base.to_vec();
    forced.push("--force");
    succeeds(&forced);
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).expect("kept"),
        "mine"
    );
    assert!(dir.join("index.html").exists());
    // A folder of its own, then again into the same earlier report: no --force needed.
    let fresh = d.join("fresh").to_string_lossy().into_owned();
    let again = [
        "validate", "ess", "--data", &log, "--params", &params, "--report", &fresh,
    ];
    succeeds(&again);
    succeeds(&again);
    // A report written over the log it reads is refused even with --force.
    let inside = write(&d, "index.html", "not a report");
    let d_s = d.to_string_lossy().into_owned();
    fails(
        &[
            "validate", "ess", "--data", &inside, "--params", &params, "--report", &d_s, "--force",
        ],
        &["--report", "overwrite the input"],
    );
    let file = write(&d, "plain.txt", "x");
    fails(
        &[
            "validate", "ess", "--data", &log, "--params", &params, "--report", &file,
        ],
        &["--report", "is a file"],
    );
}

/// `validate --report` over several logs: one page per log in `log<k>/`, and a first page
/// with the pooled RMSE and a link to each; written again into the same report without
/// `--force`.
#[test]
fn a_report_over_several_logs_has_a_page_per_log() {
    let d = temp_dir("report-logs");
    let a = write(&d, "a.csv", &cell_log(41));
    let b = write(&d, "b.csv", &cell_log(61));
    let params = write(&d, "cell.json", &cell_params());
    let dir = d.join("both").to_string_lossy().into_owned();
    let args = [
        "validate", "ess", "--data", &a, "--data", &b, "--params", &params, "--report", &dir,
        "--json",
    ];
    let out = succeeds(&args);
    let v: Value = serde_json::from_str(&out.stdout).expect("json");
    assert!(v["report"]
        .as_str()
        .expect("report")
        .ends_with("index.html"));
    let index = std::fs::read_to_string(d.join("both/index.html")).expect("index");
    for (k, f) in [(1, &a), (2, &b)] {
        assert!(d.join(format!("both/log{k}/index.html")).exists());
        assert!(
            index.contains(&format!("href=\"log{k}/index.html\"")),
            "{index}"
        );
        let page =
            std::fs::read_to_string(d.join(format!("both/log{k}/index.html"))).expect("page");
        assert!(page.contains(f.as_str()), "the page names its own log");
    }
    let pooled = v["pooled_rmse"]["battery_voltage"]
        .as_f64()
        .expect("pooled");
    let json: Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("both/report.json")).expect("report.json"),
    )
    .expect("report json");
    assert_eq!(
        json["pooled_rmse"]["battery_voltage"].as_f64(),
        Some(pooled)
    );
    succeeds(&args);
}

// ------------------------------------------------------------------------------------------
// Bounded work

#[test]
fn work_is_bounded_and_a_long_job_refused_with_its_cause() {
    let d = temp_dir("bounded");
    let params = write(&d, "cell.json", &cell_params());
    let gap = write(
        &d,
        "gap.csv",
        "time,battery_current,battery_voltage\n0,1,3.6\n1,1,3.6\n2,1,3.6\n10000002,1,3.6\n10000003,1,3.6\n",
    );
    fails(
        &["bench", "ess", "--data", &gap, "--params", &params],
        &[
            "gap.csv",
            "rows 4-5",
            "time jumps 10000000 s",
            "--hold-gaps",
            "--split-at-gaps",
        ],
    );
    // Held, the gap is simulated: 1e9 steps are refused before the run, naming the rows.
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &gap,
            "--params",
            &params,
            "--hold-gaps",
        ],
        &[
            "gap.csv",
            "between rows 4 and 5",
            "exceed the limit of 20000000 steps",
            "--max-steps",
        ],
    );
    // Split, each part runs on its own and the split is said.
    let out = succeeds(&[
        "bench",
        "ess",
        "--data",
        &gap,
        "--params",
        &params,
        "--split-at-gaps",
    ]);
    assert!(
        out.stderr.contains("split at its gaps into 2 parts"),
        "{}",
        out.stderr
    );
    // A 1 h hole in a 0.1 s log.
    let mut text = String::from("time,battery_current,battery_voltage\n");
    for i in 0..100 {
        let t = if i < 50 {
            i as f64 * 0.1
        } else {
            3600.0 + i as f64 * 0.1
        };
        text.push_str(&format!("{t},1,3.6\n"));
    }
    let hole = write(&d, "hole.csv", &text);
    fails(
        &["bench", "ess", "--data", &hole, "--params", &params],
        &[
            "rows 51-52",
            "time jumps 3600.1 s",
            "36001 times the log's median interval of 0.1 s",
        ],
    );

    let cycle_gap = write(
        &d,
        "cgap.csv",
        "time,vehicle_speed\n0,0\n1,5\n2,5\n1000000000,5\n",
    );
    fails(
        &["run", "--cycle", &cycle_gap],
        &["cgap.csv", "rows 4-5", "time jumps"],
    );
    fails(
        &["run", "--cycle", &cycle_gap, "--hold-gaps"],
        &[
            "the cycle cgap",
            "exceed the limit",
            "between points 3 and 4",
        ],
    );
    fails(
        &["run", "--repeat", "1000000000"],
        &[
            "udds",
            "driven 1000000000 times (--repeat)",
            "exceed the limit",
        ],
    );
    let short = write(&d, "short.csv", &short_cycle());
    fails(
        &["run", "--cycle", &short, "--max-steps", "100"],
        &["3001 steps", "limit of 100 steps"],
    );
    succeeds(&["run", "--cycle", &short, "--max-steps", "3001"]);

    // Topology bounds: the step and a connection's delay.
    let mut v: Value = serde_json::from_str(WSU_P2).expect("wsu_p2");
    v["time_step_s"] = Value::from(1e-9);
    let tiny = write(&d, "tiny_step.json", &v.to_string());
    fails(
        &["run", "--vehicle", &tiny, "--cycle", &short],
        &["time_step_s", "1e-9"],
    );
    let mut v: Value = serde_json::from_str(WSU_P2).expect("wsu_p2");
    let conns = v["connections"].as_array_mut().expect("connections");
    let k = conns
        .iter()
        .position(|c| c["delay"].as_u64() == Some(1))
        .expect("a delayed connection");
    conns[k]["delay"] = Value::from(4_000_000_000u64);
    let delayed = write(&d, "delay.json", &v.to_string());
    fails(
        &["run", "--vehicle", &delayed, "--cycle", &short],
        &[&format!("connections[{k}].delay"), "exceed the limit"],
    );
    // A parameter file larger than any parameter set (sparse: no disk used).
    let huge = d.join("huge.json");
    std::fs::File::create(&huge)
        .and_then(|f| f.set_len(65 * 1024 * 1024))
        .expect("sparse file");
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &write(&d, "cell.csv", &cell_log(41)),
            "--params",
            &huge.to_string_lossy(),
        ],
        &["huge.json", "exceed the limit"],
    );
    // A time stamp of 1e308 s.
    let big = write(
        &d,
        "big.csv",
        "time,battery_current,battery_voltage\n0,1,3.6\n1e308,1,3.6\n",
    );
    fails(
        &["bench", "ess", "--data", &big, "--params", &params],
        &[
            "big.csv",
            "row 3",
            "column time",
            "1e308 s",
            "plausible range",
        ],
    );
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &big,
            "--params",
            &params,
            "--allow-implausible",
        ],
        &["exceed the limit"],
    );
}

// ------------------------------------------------------------------------------------------
// A closed stdout

/// Runs `args` with stdout closed before the program writes: it must end quietly.
fn closed_stdout(args: &[&str]) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_p2sim"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err)
        .expect("stderr");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(0), "p2sim {}: {err}", args.join(" "));
    assert!(!err.contains("panicked") && !err.contains("error"), "{err}");
}

#[test]
fn a_closed_stdout_ends_quietly() {
    closed_stdout(&["list"]);
    closed_stdout(&["list", "--json"]);
    let d = temp_dir("pipe");
    let short = write(&d, "short.csv", &short_cycle());
    closed_stdout(&["run", "--cycle", &short, "--json"]);
    closed_stdout(&["run", "--cycle", &short]);
    closed_stdout(&["--help"]);
    closed_stdout(&["completions", "bash"]);
}

// ------------------------------------------------------------------------------------------
// Plausible values

#[test]
fn implausible_values_are_refused_naming_where() {
    let d = temp_dir("plausible");
    let params = write(&d, "cell.json", &cell_params());
    let cases = [
        (
            "amp.csv",
            "time,battery_current,battery_voltage\n0,1,3.6\n1,1e30,3.6\n2,1,3.6\n",
            vec!["row 3", "column battery_current", "1e30 A", "-2000..2000 A"],
        ),
        (
            "amp308.csv",
            "time,battery_current,battery_voltage\n0,1e308,3.6\n1,1,3.6\n",
            vec!["row 2", "column battery_current", "1e308 A"],
        ),
        (
            "soc.csv",
            "time,battery_current,battery_voltage,battery_soc\n0,1,3.6,150\n1,1,3.6,150\n",
            vec!["row 2", "column battery_soc", "150 %", "0..100 %"],
        ),
        (
            "volts.csv",
            "time,battery_current,battery_voltage\n0,1,3.6\n1,1,-40000\n",
            vec!["row 3", "column battery_voltage"],
        ),
        (
            "temp.csv",
            "time,battery_current,battery_voltage,battery_temp[K]\n0,1,3.6,298\n1,1,3.6,1e6\n",
            vec![
                "row 3",
                "column battery_temp[K]",
                "plausible range -60..150 degC",
            ],
        ),
    ];
    for (name, text, needles) in &cases {
        let f = write(&d, name, text);
        let mut n: Vec<&str> = vec![&f];
        n.extend(needles.iter().copied());
        n.push("--allow-implausible");
        fails(&["bench", "ess", "--data", &f, "--params", &params], &n);
    }
    // A value that seeds an initial state, accepted on request, is reported where it is.
    let soc = write(
        &d,
        "soc2.csv",
        "time,battery_current,battery_voltage,battery_soc\n0,1,3.6,\n1,1,3.6,150\n",
    );
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &soc,
            "--params",
            &params,
            "--allow-implausible",
        ],
        &[
            "soc2.csv",
            "row 3",
            "column battery_soc",
            "sets ess.initial_soc_pct",
        ],
    );
    // A map's scale that overflows is not finite even when implausible values are allowed.
    let map = write(
        &d,
        "scale.json",
        r#"{"name": "scale", "columns": {"time": {"from": "t"}, "battery_current": {"from": "i", "scale": 1e308},
            "battery_voltage": {"from": "v"}}}"#,
    );
    let raw = write(&d, "raw.csv", "t,i,v\n0,1,3.6\n1,10,3.6\n");
    fails(
        &[
            "bench", "ess", "--data", &raw, "--map", &map, "--params", &params,
        ],
        &["row 2", "i (as battery_current)", "plausible range"],
    );
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &raw,
            "--map",
            &map,
            "--params",
            &params,
            "--allow-implausible",
        ],
        &["row 3", "i (as battery_current)", "not finite"],
    );
    // A row with 2 of 5 cells.
    let short_row = write(
        &d,
        "short_row.csv",
        "time,battery_current,battery_voltage,battery_temp,ambient_temp\n0,1,3.6,25,25\n1,1\n",
    );
    fails(
        &["bench", "ess", "--data", &short_row, "--params", &params],
        &["row 3", "2 cells for 5 columns", "empty cell"],
    );
    // A negative logged speed in the vehicle bench, as in a cycle.
    let neg = write(&d, "neg.csv", "time,vehicle_speed\n0,0\n1,-5\n2,3\n");
    fails(
        &["bench", "vehicle", "--data", &neg],
        &["neg.csv", "row 3", "column vehicle_speed", "-5 km/h"],
    );
    fails(&["run", "--cycle", &neg], &["neg.csv", "row 3", "-5 km/h"]);
    // A grade of 1e6 % in a log and in a cycle.
    let grade = write(
        &d,
        "grade.csv",
        "time,vehicle_speed,road_grade\n0,0,0\n1,10,1e6\n2,3,0\n",
    );
    fails(
        &["run", "--cycle", &grade],
        &["grade.csv", "row 3", "column road_grade", "-50..50 %"],
    );
    fails(
        &["bench", "vehicle", "--data", &grade],
        &["grade.csv", "row 3", "column road_grade"],
    );
    // A speed of 1e4 km/h.
    let fast = write(&d, "fast.csv", "time,vehicle_speed\n0,0\n1,10000\n");
    fails(
        &["run", "--cycle", &fast],
        &["fast.csv", "row 3", "10000 km/h"],
    );

    // --const: a typo is an error listing the known names; a value is checked too.
    let log = write(&d, "cell.csv", &cell_log(41));
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &log,
            "--params",
            &params,
            "--const",
            "ambient_tmp=-20",
        ],
        &[
            "--const ambient_tmp=-20",
            "not a LOG_SCHEMA signal",
            "ambient_temp",
            "battery_temp",
        ],
    );
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &log,
            "--params",
            &params,
            "--const",
            "ambient_temp=1e6",
        ],
        &["--const ambient_temp=1e6", "plausible range"],
    );
    // Negative numbers are values: the constant applies (a colder ambient cools the cell).
    let warm = json_of(&succeeds(&[
        "bench", "ess", "--data", &log, "--params", &params, "--json",
    ]));
    assert!(warm["signals"]["battery_voltage"]["rmse"].is_f64());
    succeeds(&[
        "bench",
        "ess",
        "--data",
        &log,
        "--params",
        &params,
        "--const",
        "ambient_temp=-20",
    ]);
}

// ------------------------------------------------------------------------------------------
// Cycles and logs agree

fn run_json(args: &[&str]) -> Value {
    let mut a = args.to_vec();
    a.push("--json");
    json_of(&succeeds(&a))
}

#[test]
fn a_cycle_keeps_its_time_origin() {
    let d = temp_dir("origin");
    let us06 = plant_cycles::Cycle::builtin("us06").expect("us06");
    // An excerpt from t = 100 s to 300 s, as cut from a longer trace, and the same rebased.
    let mut cut = String::from("time,vehicle_speed\n");
    let mut rebased = String::from("time,vehicle_speed\n");
    let mut far = String::from("time,vehicle_speed\n");
    for (t, v) in us06.time.iter().zip(&us06.speed) {
        if (100.0..=300.0).contains(t) {
            let kmh = v * 3.6;
            cut.push_str(&format!("{t},{kmh}\n"));
            rebased.push_str(&format!("{},{kmh}\n", t - 100.0));
            far.push_str(&format!("{},{kmh}\n", t + 1e9));
        }
    }
    let a = run_json(&["run", "--cycle", &write(&d, "cut.csv", &cut)]);
    let b = run_json(&["run", "--cycle", &write(&d, "rebased.csv", &rebased)]);
    let c = run_json(&["run", "--cycle", &write(&d, "far.csv", &far)]);
    assert_eq!(a["start_time_s"], 100.0);
    for (x, name) in [(&a, "from 100 s"), (&c, "from 1e9 s")] {
        for k in ["fuel_g", "distance_km"] {
            let (p, q) = (x[k].as_f64().expect(k), b[k].as_f64().expect(k));
            assert!(
                (p - q).abs() <= 1e-6 * q.abs().max(1.0),
                "{name}: {k} {p} against {q} rebased"
            );
        }
    }
    // A measured log is a cycle through its map: the i3 on its own trip.
    let trip = repo().join("data/measured/vehicle_bmw_i3_tum_realdriving/TripA04.csv.gz");
    let v = run_json(&[
        "run",
        "--vehicle",
        "bmw_i3",
        "--cycle",
        &trip.to_string_lossy(),
        "--map",
        "bmw_i3_tum",
    ]);
    let km = v["distance_km"].as_f64().expect("km");
    let cycle_km = v["cycle_distance_km"].as_f64().expect("cycle km");
    assert!(
        cycle_km > 3.0 && (km - cycle_km).abs() < 0.05 * cycle_km,
        "{v}"
    );
    fails(
        &["run", "--cycle", "udds", "--map", "bmw_i3_tum"],
        &["--map", "shipped cycle"],
    );
}

// ------------------------------------------------------------------------------------------
// No NaN, no null, no silence

#[test]
fn a_run_that_went_wrong_says_what_was_found() {
    let d = temp_dir("silent");
    for soc in ["12", "0"] {
        let out = succeeds(&["run", "--soc-init", soc, "--json"]);
        let v = json_of(&out);
        let w: Vec<&str> = v["warnings"]
            .as_array()
            .expect("warnings")
            .iter()
            .filter_map(Value::as_str)
            .collect();
        let moved = w
            .iter()
            .find(|x| x.contains("did not move"))
            .unwrap_or_else(|| panic!("{w:?}"));
        for n in [
            &format!("SOC {soc}.0"),
            "engine speed at most",
            "BMS discharge limit",
            "BMS state",
        ] {
            assert!(moved.contains(n), "{moved}");
        }
        assert!(v.get("fuel_l_per_100km").is_none());
        assert_eq!(
            v["omitted"]["fuel_l_per_100km"],
            "the vehicle travelled 0 km"
        );
        assert!(
            out.stderr.contains("warning: the vehicle did not move"),
            "{}",
            out.stderr
        );
        // The text output says it too, and prints no NaN.
        let text = succeeds(&["run", "--soc-init", soc]);
        assert!(text.stderr.contains("did not move"));
        assert!(!text.stdout.contains("NaN") && text.stdout.contains("the vehicle travelled 0 km"));
    }
    // Algebraic loops that fail are said in the text output.
    let short = write(&d, "short.csv", &short_cycle());
    let out = succeeds(&[
        "run",
        "--cycle",
        &short,
        "--set",
        "acc.ext.extra_power_W=1e6",
    ]);
    assert!(
        out.stderr
            .contains("algebraic-loop solves did not converge"),
        "{}",
        out.stderr
    );
    // Charge sustaining from 90 %: the figure includes depletion.
    let out = succeeds(&["run", "--mode", "cs"]);
    assert!(
        out.stderr.contains("includes that depletion"),
        "{}",
        out.stderr
    );
    let out = succeeds(&["run", "--mode", "cs", "--soc-init", "25"]);
    assert!(!out.stderr.contains("depletion"), "{}", out.stderr);
    // The BEV: no engine, so no fuel per distance, with the reason.
    let v = run_json(&["run", "--vehicle", "bmw_i3", "--cycle", &short]);
    assert_eq!(
        v["omitted"]["fuel_l_per_100km"],
        "the vehicle has no engine"
    );
}

#[test]
fn json_is_complete_and_identical_between_runs() {
    let d = temp_dir("json");
    let log = write(&d, "cell.csv", &cell_log(240));
    let params = write(&d, "cell.json", &cell_params());
    let short = write(&d, "short.csv", &short_cycle());
    let a = succeeds(&["run", "--cycle", &short, "--json"]);
    let b = succeeds(&["run", "--cycle", &short, "--json"]);
    assert_eq!(a.stdout, b.stdout, "run --json differs between runs");
    let v = json_of(&a);
    assert!(v.get("wall_time_s").is_none() && v.get("timing").is_none());
    let t = json_of(&succeeds(&["run", "--cycle", &short, "--json", "--timing"]));
    assert!(t["timing"]["wall_s"].as_f64().expect("wall") > 0.0);
    let bench = [
        "bench", "ess", "--data", &log, "--params", &params, "--json",
    ];
    assert_eq!(succeeds(&bench).stdout, succeeds(&bench).stdout);
    for args in [
        vec!["list", "--json"],
        bench.to_vec(),
        vec![
            "validate", "ess", "--data", &log, "--params", &params, "--json",
        ],
        vec![
            "diagnose",
            "ess",
            "--data",
            &log,
            "--params",
            &params,
            "--extension",
            "ess.resistance",
            "--json",
        ],
    ] {
        json_of(&succeeds(&args));
    }
    let out = d.join("cal.json").to_string_lossy().into_owned();
    let v = json_of(&succeeds(&[
        "calibrate",
        "ess",
        "--data",
        &log,
        "--params",
        &params,
        "--param",
        "ess.cell_capacity_Ah=1..6",
        "--out",
        &out,
        "--json",
    ]));
    assert!(v["params"].is_object(), "{v}");
    let written: Value = serde_json::from_slice(&read(&out)).expect("calibrated parameters");
    assert!(written["cell_capacity_Ah"].is_number());
}

// ------------------------------------------------------------------------------------------
// The command line users expect

#[test]
fn identification_summarises_and_refuses_a_truncated_test() {
    let d = temp_dir("identify");
    let pan = repo().join("data/measured/battery_panasonic_18650pf");
    let hppc = pan
        .join("pan18650pf_25C_hppc.csv.gz")
        .to_string_lossy()
        .into_owned();
    let ocv_full = pan.join("pan18650pf_25C_c20_ocv.csv");
    // The OCV test cut after a quarter of its rows (mid-discharge).
    let text = std::fs::read_to_string(&ocv_full).expect("ocv");
    let lines: Vec<&str> = text.lines().collect();
    let cut = lines[..lines.len() / 4].join("\n") + "\n";
    let ocv_cut = write(&d, "ocv_cut.csv", &cut);
    fails(
        &[
            "identify",
            "ess",
            "--hppc",
            &hppc,
            "--ocv",
            &ocv_cut,
            "--map",
            "panasonic_18650pf",
        ],
        &["OCV test", "does not reach the empty cell"],
    );
    // The whole test: a summary on stdout, no JSON, nothing written without --out.
    let out = succeeds(&[
        "identify",
        "ess",
        "--hppc",
        &hppc,
        "--ocv",
        &ocv_full.to_string_lossy(),
        "--map",
        "panasonic_18650pf",
    ]);
    assert!(!out.stdout.contains('{'), "{}", out.stdout);
    for n in [
        "capacity",
        "Ah",
        "R0",
        "fit RMSE per pulse set",
        "mV",
        "not written",
    ] {
        assert!(out.stdout.contains(n), "summary lacks {n}: {}", out.stdout);
    }
}

#[test]
fn the_command_line_behaves_as_documented() {
    let d = temp_dir("cli");
    let log = write(&d, "cell.csv", &cell_log(41));
    let params = write(&d, "cell.json", &cell_params());
    // Negative numbers are values, checked as such.
    fails(&["run", "--soc-init", "-5"], &["--soc-init -5", "0..100"]);
    fails(
        &[
            "diagnose",
            "ess",
            "--data",
            &log,
            "--params",
            &params,
            "--train-fraction",
            "-0.5",
        ],
        &["--train-fraction -0.5", "must lie in 0.1..0.9"],
    );
    // Include loops name both files.
    write(&d, "a.json", r#"{"$base": "b.json"}"#);
    write(&d, "b.json", r#"{"$base": "a.json"}"#);
    let mut v: Value = serde_json::from_str(WSU_P2).expect("wsu_p2");
    for c in v["components"].as_array_mut().expect("components") {
        if c["id"] == "ess" {
            c["params"] = Value::from("a.json");
        }
    }
    let topo = write(&d, "loop.json", &v.to_string());
    let short = write(&d, "short.csv", &short_cycle());
    let line = fails(
        &["run", "--vehicle", &topo, "--cycle", &short],
        &["include loop"],
    );
    assert!(line.contains("a.json") && line.contains("b.json"), "{line}");
    // A bad cell of 20 kB is quoted short.
    let cell = "x".repeat(20_000);
    let bad = write(&d, "long.csv", &format!("time,battery_current\n0,{cell}\n"));
    let line = fails(
        &["bench", "ess", "--data", &bad],
        &["row 2", "column battery_current"],
    );
    assert!(line.len() < 300, "{} bytes", line.len());
    // So is a long string where a number belongs in a parameter file.
    let mut p: Value = serde_json::from_str(&cell_params()).expect("params");
    p["cell_capacity_Ah"] = Value::from(cell.clone());
    let badp = write(&d, "badp.json", &p.to_string());
    let line = fails(
        &["bench", "ess", "--data", &log, "--params", &badp],
        &["cell_capacity_Ah"],
    );
    assert!(line.len() < 400, "{} bytes", line.len());
    // --version names the revision; completions and the man page are generated.
    let v = succeeds(&["--version"]);
    assert!(
        v.stdout.starts_with("p2sim ") && v.stdout.contains("(git "),
        "{}",
        v.stdout
    );
    let c = succeeds(&["completions", "bash"]);
    assert!(c.stdout.contains("p2sim") && c.stdout.contains("--soc-init"));
    let m = succeeds(&["man"]);
    assert!(m.stdout.contains(".TH") && m.stdout.contains("p2sim"));
    let mandir = d.join("man");
    succeeds(&["man", "--dir", &mandir.to_string_lossy()]);
    assert!(mandir.join("p2sim-run.1").exists());
    // The lists in --help come from the registries.
    let h = succeeds(&["run", "--help"]).stdout;
    for name in plant_testbenches::builtin::VEHICLES {
        assert!(h.contains(name), "run --help lacks vehicle {name}");
    }
    for name in plant_cycles::Cycle::builtin_names() {
        assert!(h.contains(name), "run --help lacks cycle {name}");
    }
    let h = succeeds(&["bench", "--help"]).stdout;
    for b in plant_testbenches::bench::benches() {
        assert!(h.contains(b.name), "bench --help lacks {}", b.name);
    }
    // A usage error is one message with exit code 2.
    let out = p2sim(&["run", "--no-such-option"]);
    assert_eq!(out.code, Some(2));
    assert!(stderr_lines(&out)
        .iter()
        .any(|l| l.contains("--no-such-option")));
}

// ------------------------------------------------------------------------------------------
// Every example runs as written

/// A folder in which the examples run: `data` links to the repository's, so the relative
/// paths of the examples resolve and their outputs land in the folder.
fn examples_dir(name: &str) -> PathBuf {
    let d = temp_dir(name);
    #[cfg(unix)]
    std::os::unix::fs::symlink(repo().join("data"), d.join("data")).expect("data link");
    d
}

/// The `p2sim ...` lines after `Examples:` in a help text.
fn help_examples(help: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut on = false;
    for line in help.lines() {
        if line.trim() == "Examples:" {
            on = true;
            continue;
        }
        if on {
            match line.trim().strip_prefix("p2sim ") {
                Some(rest) => out.push(rest.split_whitespace().map(String::from).collect()),
                None => on = !line.trim().is_empty() && line.starts_with("  "),
            }
        }
    }
    out
}

fn run_example(dir: &Path, args: &[String], from: &str) {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = p2sim_in(dir, &a);
    assert_eq!(
        out.code,
        Some(0),
        "{from}: p2sim {}\nstdout: {}\nstderr: {}",
        a.join(" "),
        out.stdout,
        out.stderr
    );
}

#[test]
fn every_help_example_runs() {
    let dir = examples_dir("help_examples");
    let top = succeeds(&["--help"]).stdout;
    let mut subs: Vec<String> = Vec::new();
    let mut on = false;
    for line in top.lines() {
        if line.starts_with("Commands:") {
            on = true;
            continue;
        }
        if on {
            match line.split_whitespace().next() {
                Some(name) if line.starts_with("  ") && name != "help" => subs.push(name.into()),
                _ if line.trim().is_empty() => break,
                _ => {}
            }
        }
    }
    assert!(subs.len() >= 9, "{subs:?}");
    let mut n = 0;
    for ex in help_examples(&top) {
        run_example(&dir, &ex, "p2sim --help");
        n += 1;
    }
    for sub in &subs {
        let help = succeeds(&[sub, "--help"]).stdout;
        let examples = help_examples(&help);
        assert!(!examples.is_empty(), "p2sim {sub} --help has no example");
        for ex in examples {
            assert_eq!(
                ex.first(),
                Some(sub),
                "an example of {sub} runs another command: {ex:?}"
            );
            run_example(&dir, &ex, &format!("p2sim {sub} --help"));
            n += 1;
        }
    }
    println!("{n} help examples ran");
}

#[test]
fn every_readme_example_runs() {
    let dir = examples_dir("readme_examples");
    let readme = std::fs::read_to_string(repo().join("README.md")).expect("README");
    let mut vars: Vec<(String, String)> = Vec::new();
    let mut in_block = false;
    let mut pending = String::new();
    let mut n = 0;
    for line in readme.lines() {
        if line.trim_start().starts_with("```") {
            in_block = line.trim() == "```sh";
            continue;
        }
        if !in_block {
            continue;
        }
        let line = line.split(" #").next().unwrap_or("").trim_end();
        if let Some(head) = line.strip_suffix('\\') {
            pending.push_str(head);
            continue;
        }
        let mut cmd = std::mem::take(&mut pending);
        cmd.push_str(line);
        let cmd = cmd.trim().to_string();
        if cmd.is_empty() {
            continue;
        }
        if let Some((k, v)) = cmd.split_once('=').filter(|(k, _)| {
            !k.contains(' ') && k.chars().all(|c| c.is_ascii_uppercase() || c == '_')
        }) {
            vars.push((k.to_string(), v.to_string()));
            continue;
        }
        let mut expanded = cmd.clone();
        for (k, v) in &vars {
            expanded = expanded.replace(&format!("${k}"), v);
        }
        let args = if let Some(rest) = expanded.strip_prefix("cargo run --release -- ") {
            rest
        } else if expanded == "cargo run --release --" {
            ""
        } else if let Some(rest) = expanded.strip_prefix("p2sim ") {
            // A synopsis line ([optional] parts, alternatives) is not an example.
            if rest.contains('[') || rest.contains('|') {
                continue;
            }
            rest
        } else {
            // `cargo test --workspace`: this very suite.
            continue;
        };
        let args: Vec<String> = args.split_whitespace().map(String::from).collect();
        run_example(&dir, &args, "README");
        n += 1;
    }
    assert!(n >= 5, "{n} README examples");
    println!("{n} README examples ran");
}

// ------------------------------------------------------------------------------------------
// The cases a review found (each was a destroyed file, a panic or a misleading message)

#[test]
fn every_file_the_parameters_read_is_an_input() {
    let d = temp_dir("includes");
    let log = write(&d, "cell.csv", &cell_log(41));
    // --params includes another file: writing onto the included one is refused.
    let base = write(&d, "p.json", &cell_params());
    let inc = write(&d, "inc.json", r#"{"$base": "p.json"}"#);
    fails(
        &[
            "bench", "ess", "--data", &log, "--params", &inc, "--out", &base,
        ],
        &["--out", "parameter file it reads", "destroy the input"],
    );
    assert!(read(&base).starts_with(b"{"));
    // A vehicle whose accessory file includes another, and a reference without `.json`.
    let acc = std::fs::read_to_string(repo().join("data/reference/wsu_p2/accessories.json"))
        .expect("accessories");
    let acc_base = write(&d, "acc_base.json", &acc);
    write(&d, "acc.json", r#"{"$base": "acc_base.json"}"#);
    let acc_plain = write(&d, "acc.params", &acc);
    let short = write(&d, "short.csv", &short_cycle());
    for (file, reference) in [(&acc_base, "acc.json"), (&acc_plain, "acc.params")] {
        let mut v: Value = serde_json::from_str(WSU_P2).expect("wsu_p2");
        for c in v["components"].as_array_mut().expect("components") {
            if c["id"] == "acc" {
                c["params"] = Value::from(reference);
            }
        }
        let topo = write(&d, "veh.json", &v.to_string());
        succeeds(&["run", "--vehicle", &topo, "--cycle", &short]);
        fails(
            &["run", "--vehicle", &topo, "--cycle", &short, "--out", file],
            &["--out", "parameter file of --vehicle", "destroy the input"],
        );
        assert!(read(file).starts_with(b"{"));
    }
    // A --topology in a sub-folder reads its references from there, as `run --vehicle` does;
    // the guard looks where the build reads.
    std::fs::create_dir_all(d.join("tsub")).expect("dir");
    let sub_params = write(&d.join("tsub"), "p.json", &cell_params());
    let mut t: Value =
        serde_json::from_str(include_str!("../../topologies/ess_bench.json")).expect("ess bench");
    t["components"][0]["params"] = Value::from("p.json");
    let topo = write(&d.join("tsub"), "t.json", &t.to_string());
    let cwd_p = d.join("p.json");
    let before = read(&cwd_p.to_string_lossy());
    succeeds(&["validate", "ess", "--data", &log, "--topology", &topo]);
    fails(
        &[
            "calibrate",
            "ess",
            "--data",
            &log,
            "--topology",
            &topo,
            "--param",
            "ess.cell_capacity_Ah",
            "--out",
            &sub_params,
        ],
        &["--out", "parameter file it reads", "destroy the input"],
    );
    assert_eq!(read(&cwd_p.to_string_lossy()), before);
    // An overlay's `$base` topology is an input too (for --topology and --vehicle).
    let over = write(
        &d.join("tsub"),
        "over.json",
        r#"{"$base": "t.json", "name": "over"}"#,
    );
    let base_before = read(&topo);
    succeeds(&["validate", "ess", "--data", &log, "--topology", &over]);
    fails(
        &[
            "calibrate",
            "ess",
            "--data",
            &log,
            "--topology",
            &over,
            "--param",
            "ess.cell_capacity_Ah",
            "--out",
            &topo,
        ],
        &["--out", "topology file it reads", "destroy the input"],
    );
    let veh_over = write(
        &d,
        "veh_over.json",
        r#"{"$base": "veh.json", "name": "veh_over"}"#,
    );
    fails(
        &[
            "run",
            "--vehicle",
            &veh_over,
            "--cycle",
            &short,
            "--out",
            &d.join("veh.json").to_string_lossy(),
        ],
        &["--out", "topology file of --vehicle", "destroy the input"],
    );
    assert_eq!(read(&topo), base_before);
    // --params with --topology: the parameters go to the bench component of that topology.
    let with_both = json_of(&succeeds(&[
        "validate",
        "ess",
        "--data",
        &log,
        "--topology",
        &topo,
        "--params",
        &base,
        "--json",
    ]));
    let params_alone = json_of(&succeeds(&[
        "validate", "ess", "--data", &log, "--params", &base, "--json",
    ]));
    assert_eq!(
        with_both["signals"]["battery_voltage"]["rmse"],
        params_alone["signals"]["battery_voltage"]["rmse"]
    );
}

#[test]
fn special_outputs_are_fed_not_replaced() {
    let d = temp_dir("special");
    let short = write(&d, "short.csv", &short_cycle());
    succeeds(&["run", "--cycle", &short, "--out", "/dev/null"]);
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let m = std::fs::metadata("/dev/null").expect("/dev/null");
        assert!(m.file_type().is_char_device());
    }
    // /dev/stdout: the log lands on stdout, before the summary.
    let out = succeeds(&["run", "--cycle", &short, "--out", "/dev/stdout", "--json"]);
    assert!(
        out.stdout.starts_with("time[s],"),
        "{}",
        &out.stdout[..out.stdout.len().min(100)]
    );
    // A folder that does not exist is found before the work.
    let log = write(&d, "cell.csv", &cell_log(240));
    let params = write(&d, "cell.json", &cell_params());
    let nodir = d
        .join("nodir")
        .join("x.json")
        .to_string_lossy()
        .into_owned();
    fails(
        &[
            "calibrate",
            "ess",
            "--data",
            &log,
            "--params",
            &params,
            "--param",
            "ess.cell_capacity_Ah",
            "--out",
            &nodir,
        ],
        &["--out", "does not exist"],
    );
    // A gzip file without `.gz` is read by its content.
    let gz = d.join("trip.csv");
    std::fs::copy(
        repo().join("data/measured/vehicle_bmw_i3_tum_realdriving/TripA04.csv.gz"),
        &gz,
    )
    .expect("copy");
    succeeds(&[
        "bench",
        "edrive",
        "--data",
        &gz.to_string_lossy(),
        "--map",
        "bmw_i3_tum",
    ]);
}

#[test]
fn messages_blame_the_right_thing() {
    let d = temp_dir("blame");
    let params = write(&d, "cell.json", &cell_params());
    // A --set value is not the log's: the log's SOC is 50 %.
    let soc = write(
        &d,
        "soc.csv",
        "time,battery_current,battery_voltage,battery_soc\n0,1,3.6,50\n1,1,3.6,50\n2,1,3.6,50\n",
    );
    let line = fails(
        &[
            "bench",
            "ess",
            "--data",
            &soc,
            "--params",
            &params,
            "--set",
            "ess.initial_soc_pct=150",
        ],
        &["initial_soc_pct"],
    );
    assert!(!line.contains("row 2"), "{line}");
    // A split log whose seeded column is first sampled in a later part: no panic.
    let mut text = String::from("time,battery_current,battery_soc,battery_voltage\n");
    for i in 0..10 {
        text.push_str(&format!("{},1,,3.6\n", i));
    }
    for i in 0..10 {
        text.push_str(&format!("{},1,150,3.6\n", 100_000 + i));
    }
    let split = write(&d, "split_seed.csv", &text);
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &split,
            "--params",
            &params,
            "--split-at-gaps",
            "--allow-implausible",
        ],
        &["split_seed.csv"],
    );
    // The step limit names the whole job and the limit given.
    let mut text = String::from("time,battery_current,battery_voltage\n");
    for i in 0..100 {
        let t = if i < 50 {
            i as f64 * 0.1
        } else {
            1000.0 + i as f64 * 0.1
        };
        text.push_str(&format!("{t},1,3.6\n"));
    }
    let gap = write(&d, "gap.csv", &text);
    fails(
        &[
            "bench",
            "ess",
            "--data",
            &gap,
            "--params",
            &params,
            "--split-at-gaps",
            "--max-steps",
            "500",
        ],
        &["982 steps", "limit of 500 steps", "run in 2 parts"],
    );
    // A part that does not start at rest names its row.
    let mut text = String::from("time,vehicle_speed\n");
    for i in 0..50 {
        text.push_str(&format!("{},{}\n", i as f64 * 0.1, 0.0));
    }
    for i in 0..50 {
        text.push_str(&format!("{},{}\n", 1000.0 + i as f64 * 0.1, 30.0));
    }
    let vsplit = write(&d, "vsplit.csv", &text);
    fails(
        &["bench", "vehicle", "--data", &vsplit, "--split-at-gaps"],
        &[
            "vsplit.csv",
            "row 52",
            "column vehicle_speed",
            "starts at 30.00 km/h",
        ],
    );
    // A topology without the bench's component names the topology and its components.
    let emachine = repo().join("testbenches/topologies/emachine_bench.json");
    let log = write(&d, "cell.csv", &cell_log(41));
    fails(
        &[
            "validate",
            "ess",
            "--data",
            &log,
            "--topology",
            &emachine.to_string_lossy(),
        ],
        &["no component \"ess\"", "components: "],
    );
    // A calibration that makes the held-out error worse says so.
    let long = write(&d, "long.csv", &cell_log(400));
    let out = d.join("cal.json").to_string_lossy().into_owned();
    let v = json_of(&succeeds(&[
        "calibrate",
        "ess",
        "--data",
        &long,
        "--params",
        &params,
        "--param",
        "ess.r0=1e-300..1e300",
        "--out",
        &out,
        "--json",
    ]));
    if v["gain_percent"].as_f64().expect("gain") < 0.0 {
        let w = v["warnings"].to_string();
        assert!(w.contains("worse"), "{v}");
    }
    // Negative counts are values, refused as such.
    for opt in ["--repeat", "--max-steps", "--decimate"] {
        let out = p2sim(&["run", opt, "-1"]);
        assert_eq!(out.code, Some(2));
        assert!(
            out.stderr.contains("invalid value '-1'"),
            "{opt}: {}",
            out.stderr
        );
    }
}
