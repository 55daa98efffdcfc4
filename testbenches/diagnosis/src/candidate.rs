//! Candidates: the catalogue extensions that apply to a bench topology (or a set of base
//! parameters to calibrate), and how their values enter the topology.

use plant_core::extension::INPUT_DELAY;
use plant_core::{ExtParam, Extension};
use plant_data::Log;
use plant_testbenches::bench::inline_params;
use plant_vehicle_assembly::Topology;
use serde_json::{json, Value};

use crate::DiagnosisError;

/// How a calibrated base parameter enters the topology.
#[derive(Debug, Clone)]
pub struct PathTarget {
    /// Component id.
    pub id: String,
    /// JSON path inside its parameters.
    pub path: Vec<String>,
    /// The path holds a table (or list): the value scales all its numbers; else it is set.
    pub scale: bool,
    /// The value at the path before calibration (scale: the table itself).
    pub original: Value,
}

/// Where a candidate's parameters go in the topology.
#[derive(Debug, Clone)]
pub enum Target {
    /// `ext.<key>` of component `id`.
    Param {
        /// Component id.
        id: String,
    },
    /// The delay of the inputs bound to `signal`.
    Delay {
        /// Log signal.
        signal: String,
    },
    /// Base parameters (`p2sim calibrate`), one target per parameter.
    Paths(Vec<PathTarget>),
    /// Two candidates fitted jointly (the forward selection's refit): the values are the
    /// first's parameters, then the second's.
    Pair(Box<Candidate>, Box<Candidate>),
}

/// A parameter searched by a candidate.
#[derive(Debug, Clone)]
pub struct SearchParam {
    /// Reported key.
    pub key: String,
    /// The parameter's unit as the report prints it.
    pub unit: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Baseline value.
    pub neutral: f64,
}

impl From<&ExtParam> for SearchParam {
    fn from(p: &ExtParam) -> Self {
        SearchParam {
            key: p.key.to_string(),
            unit: p.unit.to_string(),
            lo: p.lo,
            hi: p.hi,
            neutral: p.neutral,
        }
    }
}

/// An applicable extension (bound to a component or an input of the bench), or a set of base
/// parameters to calibrate.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// Catalogue id (or `calibration`).
    pub id: String,
    /// Unique name among the candidates of a diagnosis: the id, with the component or the
    /// signal in brackets where the id applies to several (`signal.delay[battery_current]`).
    pub key: String,
    /// The physical cause.
    pub cause: String,
    /// Parameters searched.
    pub params: Vec<SearchParam>,
    /// Parameters of the extension held at their neutral value (a nested variant that
    /// searches only some of them), by key; reported with the fitted ones.
    pub fixed: Vec<(String, f64)>,
    /// Where they apply.
    pub target: Target,
}

impl Candidate {
    /// A catalogue extension at `target`.
    pub fn of(ext: &'static Extension, target: Target) -> Self {
        Candidate {
            id: ext.id.to_string(),
            key: ext.id.to_string(),
            cause: ext.cause.to_string(),
            params: ext.params.iter().map(SearchParam::from).collect(),
            fixed: Vec::new(),
            target,
        }
    }

    /// The nested variants searched for the candidate: itself, and for an extension of
    /// several parameters also each parameter alone (the others neutral). Over one log the
    /// parameters of an extension often trade off (a constant drag against a speed-dependent
    /// one); the simplest variant that explains the data as well names the effect.
    pub fn variants(&self) -> Vec<Candidate> {
        let mut out = vec![self.clone()];
        if self.params.len() > 1 && matches!(self.target, Target::Param { .. }) {
            for (k, p) in self.params.iter().enumerate() {
                let mut v = self.clone();
                v.params = vec![p.clone()];
                v.fixed = self
                    .params
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != k)
                    .map(|(_, q)| (q.key.clone(), q.neutral))
                    .collect();
                out.push(v);
            }
        }
        out
    }

    /// The pair `first` then `second`, fitted jointly.
    pub fn pair(first: &Candidate, second: &Candidate) -> Candidate {
        Candidate {
            id: format!("{} + {}", first.id, second.id),
            key: format!("{} + {}", first.key, second.key),
            cause: format!("{} {}", first.cause, second.cause),
            params: first.params.iter().chain(&second.params).cloned().collect(),
            fixed: Vec::new(),
            target: Target::Pair(Box::new(first.clone()), Box::new(second.clone())),
        }
    }

    /// The component id (or the delayed signal) it applies to.
    pub fn component(&self) -> String {
        match &self.target {
            Target::Param { id } => id.clone(),
            Target::Delay { signal } => format!("input {signal}"),
            Target::Paths(t) => {
                let mut ids: Vec<&str> = t.iter().map(|p| p.id.as_str()).collect();
                ids.dedup();
                ids.join(", ")
            }
            Target::Pair(a, b) => format!("{} + {}", a.component(), b.component()),
        }
    }
    pub(crate) fn params(&self) -> &[SearchParam] {
        &self.params
    }
}

fn scale_numbers(v: &Value, k: f64) -> Value {
    match v {
        Value::Number(n) => n
            .as_f64()
            .map(|x| Value::from(x * k))
            .unwrap_or(Value::Null),
        Value::Array(a) => Value::Array(a.iter().map(|x| scale_numbers(x, k)).collect()),
        Value::Object(o) => Value::Object(
            o.iter()
                // A table scales its values, not its axes.
                .map(|(key, x)| {
                    (
                        key.clone(),
                        if key == "axes" {
                            x.clone()
                        } else {
                            scale_numbers(x, k)
                        },
                    )
                })
                .collect(),
        ),
        other => other.clone(),
    }
}

/// Whether `signal` varies in any of `logs` (a delay of a constant input changes nothing).
fn varies(signal: &str, logs: &[&Log]) -> bool {
    logs.is_empty()
        || logs.iter().any(|l| {
            l.values(signal).is_some_and(|v| {
                let (lo, hi) = v
                    .iter()
                    .filter(|x| x.is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(*x), b.max(*x))
                    });
                hi > lo && (hi - lo) > 1e-9 * hi.abs().max(lo.abs()).max(1e-12)
            })
        })
}

/// The applicable candidates of a bench topology: one per component of the extension's kind,
/// one `signal.delay` per delayable input signal that varies in one of `logs` (every one
/// when `logs` is empty).
pub fn candidates(topo: &Topology, logs: &[&Log]) -> Vec<Candidate> {
    let mut out = Vec::new();
    for ext in plant_core::extensions() {
        if ext.kind == INPUT_DELAY {
            let mut seen: Vec<&str> = Vec::new();
            for b in &topo.inputs {
                let s = b.signal.as_str();
                let skip = matches!(
                    s,
                    "ambient_temp" | "ambient_pressure" | "road_grade" | "vehicle_speed"
                );
                if !skip
                    && !seen.contains(&s)
                    && b.interp != plant_vehicle_assembly::Interp::Slope
                    && varies(s, logs)
                {
                    seen.push(s);
                    let mut c = Candidate::of(
                        ext,
                        Target::Delay {
                            signal: s.to_string(),
                        },
                    );
                    c.key = format!("{}[{s}]", ext.id);
                    out.push(c);
                }
            }
        } else {
            let ids: Vec<&str> = topo
                .components
                .iter()
                .filter(|c| c.kind == ext.kind)
                .map(|c| c.id.as_str())
                .collect();
            for id in &ids {
                let mut c = Candidate::of(ext, Target::Param { id: id.to_string() });
                if ids.len() > 1 {
                    c.key = format!("{}[{id}]", ext.id);
                }
                out.push(c);
            }
        }
    }
    out
}

/// `topo` with `cand` applied at `values`.
pub fn apply(
    topo: &Topology,
    cand: &Candidate,
    values: &[f64],
) -> Result<Topology, DiagnosisError> {
    let mut t = topo.clone();
    match &cand.target {
        Target::Param { id } => {
            let params = inline_params(&mut t, id)?;
            let obj = params
                .as_object_mut()
                .ok_or_else(|| DiagnosisError::Params {
                    target: id.clone(),
                    message: "the parameters are not an object".into(),
                })?;
            let ext = obj.entry("ext").or_insert_with(|| json!({}));
            let ext = ext.as_object_mut().ok_or_else(|| DiagnosisError::Params {
                target: format!("{id}.ext"),
                message: "not an object".into(),
            })?;
            for (p, v) in cand.params().iter().zip(values) {
                ext.insert(p.key.to_string(), Value::from(*v));
            }
            for (key, v) in &cand.fixed {
                ext.insert(key.clone(), Value::from(*v));
            }
        }
        Target::Pair(a, b) => {
            let n = a.params.len().min(values.len());
            let t1 = apply(&t, a, &values[..n])?;
            return apply(&t1, b, &values[n..]);
        }
        Target::Delay { signal } => {
            // Added to the binding's own delay (a bench may bind a signal with one, such as
            // the half-interval lead of the vehicle bench's pedal replay).
            for b in t.inputs.iter_mut().filter(|b| &b.signal == signal) {
                b.delay_s += values[0].max(0.0);
            }
        }
        Target::Paths(targets) => {
            for (pt, v) in targets.iter().zip(values) {
                let params = inline_params(&mut t, &pt.id)?;
                let new = if pt.scale {
                    scale_numbers(&pt.original, *v)
                } else {
                    Value::from(*v)
                };
                let path = pt.path.join(".");
                plant_vehicle_assembly::resolve::set_path(params, &path, new).map_err(|m| {
                    DiagnosisError::Params {
                        target: format!("{}.{path}", pt.id),
                        message: m.to_string(),
                    }
                })?;
            }
        }
    }
    Ok(t)
}
