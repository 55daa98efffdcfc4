//! `p2sim calibrate`: base parameters of a bench fitted on the training rows of one or
//! several logs and scored on the held-out rows.

use plant_data::Log;
use plant_testbenches::bench::{inline_params, BenchDef};
use plant_vehicle_assembly::Topology;
use serde::Serialize;
use serde_json::Value;

use crate::candidate::{apply, Candidate, PathTarget, SearchParam, Target};
use crate::diagnose::Cause;
use crate::fit::fit;
use crate::problem::{LogInput, Problem};
use crate::DiagnosisError;

/// One base parameter to calibrate: `ID.PATH[=LO..HI]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateSpec {
    /// Component id.
    pub id: String,
    /// JSON path in its parameters (dot-separated). A number is searched directly; a table
    /// (or list) is searched as a scale factor of its values.
    pub path: String,
    /// Search bounds (value, or scale for a table); default: 0.5x..1.5x the value (0.5..2 for a
    /// scale).
    pub bounds: Option<(f64, f64)>,
}

impl CalibrateSpec {
    /// Parses `ID.PATH` or `ID.PATH=LO..HI`.
    pub fn parse(text: &str) -> Result<CalibrateSpec, DiagnosisError> {
        let bad = |message: String| DiagnosisError::Param {
            param: text.into(),
            message,
        };
        let (lhs, bounds) = match text.split_once('=') {
            Some((l, r)) => {
                let (a, b) = r
                    .split_once("..")
                    .ok_or_else(|| bad("bounds must read LO..HI".into()))?;
                let lo: f64 = a
                    .trim()
                    .parse()
                    .map_err(|_| bad(format!("\"{a}\" is not a number")))?;
                let hi: f64 = b
                    .trim()
                    .parse()
                    .map_err(|_| bad(format!("\"{b}\" is not a number")))?;
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(bad("need finite bounds with LO < HI".into()));
                }
                (l, Some((lo, hi)))
            }
            None => (text, None),
        };
        let (id, path) = lhs
            .split_once('.')
            .ok_or_else(|| bad("expected ID.PARAM".into()))?;
        Ok(CalibrateSpec {
            id: id.trim().into(),
            path: path.trim().into(),
            bounds,
        })
    }
}

/// The result of `p2sim calibrate`.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// The calibrated parameters and their held-out effect (as a diagnosis cause).
    pub result: Cause,
    /// The baseline run's warnings.
    #[serde(skip)]
    pub warnings: Vec<String>,
    /// The calibrated topology.
    #[serde(skip)]
    pub topology: Topology,
}

/// Calibrates base parameters of the bench topology on the training rows of `log`.
pub fn calibrate(
    def: &BenchDef,
    topo: Topology,
    log: &Log,
    specs: &[CalibrateSpec],
    train_fraction: f64,
    max_steps: u64,
) -> Result<Calibration, DiagnosisError> {
    calibrate_logs(
        def,
        vec![LogInput {
            log,
            topo,
            held_out: false,
        }],
        specs,
        train_fraction,
        max_steps,
    )
}

/// Calibrates base parameters of the bench topology jointly on the training rows of every
/// log not held out; scored on the held-out rows of each. The calibrated topology is that of
/// the first log.
pub fn calibrate_logs(
    def: &BenchDef,
    logs: Vec<LogInput<'_>>,
    specs: &[CalibrateSpec],
    train_fraction: f64,
    max_steps: u64,
) -> Result<Calibration, DiagnosisError> {
    if specs.is_empty() {
        return Err(DiagnosisError::NoParameter);
    }
    let Some(first) = logs.first() else {
        return Err(DiagnosisError::NoParameter);
    };
    let mut t = first.topo.clone();
    let mut targets = Vec::new();
    let mut params = Vec::new();
    for s in specs {
        if t.component(&s.id).is_none() {
            let ids: Vec<&str> = t.components.iter().map(|c| c.id.as_str()).collect();
            return Err(DiagnosisError::Param {
                param: format!("{}.{}", s.id, s.path),
                message: format!("no component \"{}\"; components: {}", s.id, ids.join(", ")),
            });
        }
        let p = inline_params(&mut t, &s.id)?;
        let mut cur = &*p;
        for part in s.path.split('.') {
            cur = match cur {
                Value::Object(m) => m.get(part),
                Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
                _ => None,
            }
            .ok_or_else(|| DiagnosisError::Param {
                param: format!("{}.{}", s.id, s.path),
                message: format!("no parameter \"{part}\" there"),
            })?;
        }
        let (scale, neutral) = match cur {
            Value::Number(n) => (false, n.as_f64().unwrap_or(0.0)),
            Value::Object(_) | Value::Array(_) => (true, 1.0),
            _ => {
                return Err(DiagnosisError::Param {
                    param: format!("{}.{}", s.id, s.path),
                    message: "not a number or a table".into(),
                })
            }
        };
        let (lo, hi) = s.bounds.unwrap_or(if scale {
            (0.5, 2.0)
        } else if neutral != 0.0 {
            let (a, b) = (0.5 * neutral, 1.5 * neutral);
            (a.min(b), a.max(b))
        } else {
            (-1.0, 1.0)
        });
        params.push(SearchParam {
            key: format!("{}.{}{}", s.id, s.path, if scale { " (scale)" } else { "" }),
            unit: if scale { "-".into() } else { String::new() },
            lo,
            hi,
            neutral: neutral.clamp(lo, hi),
        });
        targets.push(PathTarget {
            id: s.id.clone(),
            path: s.path.split('.').map(String::from).collect(),
            scale,
            original: cur.clone(),
        });
    }
    let cand = Candidate {
        id: "calibration".into(),
        key: "calibration".into(),
        cause: "base parameters calibrated on the training rows".into(),
        params,
        fixed: Vec::new(),
        target: Target::Paths(targets),
    };
    // Every log's topology with the parameters inlined the same way (the paths refer to
    // inlined parameters).
    let mut inputs = Vec::new();
    for l in logs {
        let mut topo = l.topo;
        for s in specs {
            inline_params(&mut topo, &s.id)?;
        }
        inputs.push(LogInput { topo, ..l });
    }
    let problem = Problem::new(def, inputs, train_fraction, max_steps)?;
    let tops = problem.base_topologies();
    let f = fit(&problem, &tops, &cand, false)?;
    let base = problem.base_scores();
    let result = crate::diagnose::cause_of(&problem, &f, &base, 1.0);
    let topology = apply(&t, &cand, &f.values)?;
    let mut warnings: Vec<String> = problem
        .cases
        .iter()
        .flat_map(|c| c.base_run.warnings.iter().cloned())
        .collect();
    if result.gain_percent < 0.0 {
        warnings.push(format!(
            "the calibrated parameters make the held-out error of {} {:.1} % worse than the parameters they start from: the fit on the training rows does not carry over (narrower bounds, another parameter, or more data)",
            problem.primary(),
            -result.gain_percent
        ));
    }
    for (k, at) in f.at_bound.iter().enumerate() {
        if *at {
            warnings.push(format!(
                "{} is fitted at a bound of its search range ({}): the best value may lie beyond it (give wider bounds with =LO..HI)",
                f.cand.params[k].key,
                crate::diagnose::fmt_value(f.values[k])
            ));
        }
    }
    Ok(Calibration {
        result,
        warnings,
        topology,
    })
}
