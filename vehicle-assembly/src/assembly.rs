//! Building a checked, scheduled assembly from a topology, and stepping it.

use std::collections::HashMap;

use plant_core::{Component, InputPort, Inputs, OutputPort, Outputs, Quantity, StepCtx};
use serde_json::Value;

use crate::error::AssemblyError;
use crate::resolve::{resolve_params, set_path, FileResolver};
use crate::schedule::{plan, Block, Plan};
use crate::series::{Sampler, Series};
use crate::topology::{split_path, Interp, Topology};

/// Supplies the log signals that external inputs are bound to.
pub trait SignalSource {
    /// The series of `signal` and its quantity, in that quantity's bus unit, or `None` when
    /// the source lacks it. `expected` is the quantity of the input it will feed (used when
    /// the source does not know the signal's own quantity).
    fn series(
        &self,
        signal: &str,
        expected: Quantity,
    ) -> Result<Option<(Series, Quantity)>, String>;
    /// A value of `signal` in its canonical log unit converted to the bus unit of `quantity`.
    fn to_bus(&self, signal: &str, quantity: Quantity, value: f64) -> Result<f64, String>;
}

/// A source with no signals (a closed-loop run whose inputs all have defaults).
pub struct NoSignals;

impl SignalSource for NoSignals {
    fn series(
        &self,
        _signal: &str,
        _expected: Quantity,
    ) -> Result<Option<(Series, Quantity)>, String> {
        Ok(None)
    }
    fn to_bus(&self, _signal: &str, _quantity: Quantity, value: f64) -> Result<f64, String> {
        Ok(value)
    }
}

/// Options of a build.
#[derive(Debug, Clone, Default)]
pub struct BuildOptions {
    /// Where relative parameter references of the topology are resolved (a directory or
    /// `builtin:<dir>`).
    pub base: String,
    /// `--set ID.PARAM=VALUE` overrides, applied to the resolved parameters before building.
    pub overrides: Vec<(String, Value)>,
}

/// A recorded column: its log name, bus slot and quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordColumn {
    /// Log column name.
    pub name: String,
    /// Bus slot read.
    pub slot: usize,
    /// Quantity (the value on the bus is in its bus unit).
    pub quantity: Quantity,
}

#[derive(Debug, Clone)]
struct External {
    slot: usize,
    sampler: Sampler,
    interp: Interp,
    delay_s: f64,
    window_s: f64,
}

/// Where one component reads and writes the bus: its inputs are the bus slots
/// `slots[in_start..in_end]`, its outputs the bus range `out_start..out_end`.
#[derive(Debug, Clone, Copy)]
struct Wire {
    in_start: usize,
    in_end: usize,
    out_start: usize,
    out_end: usize,
}

#[derive(Debug, Clone)]
struct DelayLine {
    src: usize,
    dst: usize,
    start: usize,
    len: usize,
    pos: usize,
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopStats {
    /// Algebraic-loop solves.
    pub solves: u64,
    /// Loop evaluations over all solves.
    pub evaluations: u64,
    /// Solves that did not converge (the best iterate was kept).
    pub failures: u64,
}

/// A built assembly: components, the signal bus and the schedule. Cloning gives an
/// independent copy in the same state (for parallel runs).
#[derive(Clone)]
pub struct Assembly {
    name: String,
    ids: Vec<String>,
    kinds: Vec<&'static str>,
    comps: Vec<Box<dyn Component>>,
    in_ports: Vec<Vec<InputPort>>,
    out_ports: Vec<Vec<OutputPort>>,
    wires: Vec<Wire>,
    slots: Vec<usize>,
    /// Components with a state, and whether the inputs of their last evaluation are final.
    stateful: Vec<(usize, bool)>,
    bus: Vec<f64>,
    schedule: Vec<Block>,
    externals: Vec<External>,
    delays: Vec<DelayLine>,
    delay_buf: Vec<f64>,
    /// The inputs of each component's last evaluation (ranges as in `slots`).
    inputs: Vec<f64>,
    record: Vec<RecordColumn>,
    dt: f64,
    t0: f64,
    step: u64,
    stats: LoopStats,
    period: f64,
}

/// The index of port `port` among `names` (the inputs or outputs of component `id`), or an
/// error naming the known ports.
fn find_port<'n>(
    context: &str,
    id: &str,
    direction: &'static str,
    names: impl Iterator<Item = &'n std::borrow::Cow<'static, str>> + Clone,
    port: &str,
) -> Result<usize, AssemblyError> {
    names
        .clone()
        .position(|n| n == port)
        .ok_or_else(|| AssemblyError::UnknownPort {
            context: context.into(),
            id: id.into(),
            direction,
            port: port.into(),
            known: names.map(|n| n.as_ref()).collect::<Vec<_>>().join(", "),
        })
}

fn parse_path<'a>(context: &str, path: &'a str) -> Result<(&'a str, &'a str), AssemblyError> {
    split_path(path).ok_or_else(|| AssemblyError::BadPath {
        context: context.into(),
        path: path.into(),
    })
}

impl Assembly {
    /// Builds and checks `topo`: resolves parameters, builds every component through the
    /// registry, resolves every port, checks quantities, checks that every input is driven
    /// exactly once, binds external inputs to `signals`, and schedules the outputs (with
    /// algebraic loops torn).
    pub fn build(
        topo: &Topology,
        resolver: &dyn FileResolver,
        signals: &dyn SignalSource,
        opts: &BuildOptions,
    ) -> Result<Assembly, AssemblyError> {
        crate::limits::check_time_step(&topo.name, topo.time_step_s)?;
        let dt = topo.time_step_s;
        let mut index: HashMap<&str, usize> = HashMap::new();
        for (i, c) in topo.components.iter().enumerate() {
            if index.insert(c.id.as_str(), i).is_some() {
                return Err(AssemblyError::DuplicateId {
                    index: i,
                    id: c.id.clone(),
                });
            }
        }
        // Overrides grouped per component; an unknown component id is an error.
        let mut overrides: Vec<Vec<(String, Value)>> = vec![Vec::new(); topo.components.len()];
        for (path, value) in &opts.overrides {
            let (id, rest) = split_path(path).ok_or_else(|| AssemblyError::Override {
                path: path.clone(),
                message: "expected ID.PARAM=VALUE".into(),
            })?;
            let Some(&c) = index.get(id) else {
                return Err(AssemblyError::Override {
                    path: path.clone(),
                    message: format!("no component \"{id}\"; components: {}", ids_of(topo)),
                });
            };
            overrides[c].push((rest.to_string(), value.clone()));
        }

        let mut comps = Vec::new();
        let mut kinds = Vec::new();
        for (i, spec) in topo.components.iter().enumerate() {
            let Some(kind) = plant_core::find_kind(&spec.kind) else {
                let known: Vec<&str> = plant_core::kinds().iter().map(|k| k.kind).collect();
                return Err(AssemblyError::UnknownKind {
                    id: spec.id.clone(),
                    kind: spec.kind.clone(),
                    known: known.join(", "),
                });
            };
            let (mut params, file) = resolve_params(resolver, &spec.id, &opts.base, &spec.params)?;
            for (p, v) in &overrides[i] {
                set_path(&mut params, p, v.clone()).map_err(|message| AssemblyError::Override {
                    path: format!("{}.{p}", spec.id),
                    message: message.to_string(),
                })?;
            }
            let ctx = plant_core::BuildCtx { id: &spec.id, dt };
            let comp = (kind.build)(&ctx, &params).map_err(|e| AssemblyError::Param {
                id: spec.id.clone(),
                kind: spec.kind.clone(),
                file: (!file.is_empty()).then(|| file.clone()),
                path: if e.path.is_empty() {
                    "(top level)".into()
                } else {
                    e.path.clone()
                },
                message: e.message.clone(),
            })?;
            kinds.push(kind.kind);
            comps.push(comp);
        }
        Self::assemble(topo, comps, kinds, signals)
    }

    /// Wires already built components (ids and order as in `topo.components`).
    pub fn assemble(
        topo: &Topology,
        comps: Vec<Box<dyn Component>>,
        kinds: Vec<&'static str>,
        signals: &dyn SignalSource,
    ) -> Result<Assembly, AssemblyError> {
        let n = comps.len();
        let ids: Vec<String> = topo.components.iter().map(|c| c.id.clone()).collect();
        let index: HashMap<&str, usize> = ids
            .iter()
            .enumerate()
            .map(|(i, s)| (s.as_str(), i))
            .collect();
        let in_ports: Vec<Vec<InputPort>> = comps.iter().map(|c| c.input_ports()).collect();
        let out_ports: Vec<Vec<OutputPort>> = comps.iter().map(|c| c.output_ports()).collect();

        let mut bus: Vec<f64> = Vec::new();
        let mut out_base = Vec::with_capacity(n);
        for ports in &out_ports {
            out_base.push(bus.len());
            bus.extend(ports.iter().map(|p| p.start));
        }
        let find_comp = |context: &str, id: &str| -> Result<usize, AssemblyError> {
            index
                .get(id)
                .copied()
                .ok_or_else(|| AssemblyError::UnknownComponent {
                    context: context.into(),
                    id: id.into(),
                    known: ids.join(", "),
                })
        };
        let find_in = |context: &str, c: usize, port: &str| {
            find_port(
                context,
                &ids[c],
                "input",
                in_ports[c].iter().map(|p| &p.name),
                port,
            )
        };
        let find_out = |context: &str, c: usize, port: &str| {
            find_port(
                context,
                &ids[c],
                "output",
                out_ports[c].iter().map(|p| &p.name),
                port,
            )
        };

        // driver of each input: (slot, description); direct[c][i] = Some((src comp, src output)).
        let mut in_slots: Vec<Vec<Option<usize>>> =
            in_ports.iter().map(|p| vec![None; p.len()]).collect();
        let mut drivers: Vec<Vec<String>> = in_ports
            .iter()
            .map(|p| vec![String::new(); p.len()])
            .collect();
        let mut direct: Vec<Vec<Option<(usize, usize)>>> =
            in_ports.iter().map(|p| vec![None; p.len()]).collect();
        let mut delays = Vec::new();
        let mut delay_buf = Vec::new();
        for (k, conn) in topo.connections.iter().enumerate() {
            let ctx_from = format!("connections[{k}].from");
            let ctx_to = format!("connections[{k}].to");
            let (fid, fport) = parse_path(&ctx_from, &conn.from)?;
            let (tid, tport) = parse_path(&ctx_to, &conn.to)?;
            let fc = find_comp(&ctx_from, fid)?;
            let fo = find_out(&ctx_from, fc, fport)?;
            let tc = find_comp(&ctx_to, tid)?;
            let ti = find_in(&ctx_to, tc, tport)?;
            let (fq, tq) = (out_ports[fc][fo].quantity, in_ports[tc][ti].quantity);
            if fq != tq {
                return Err(AssemblyError::QuantityMismatch {
                    context: format!("connections[{k}]"),
                    from: conn.from.clone(),
                    from_q: fq,
                    to: conn.to.clone(),
                    to_q: tq,
                });
            }
            if in_slots[tc][ti].is_some() {
                return Err(AssemblyError::DrivenTwice {
                    context: format!("connections[{k}]"),
                    input: conn.to.clone(),
                    first: drivers[tc][ti].clone(),
                });
            }
            let src = out_base[fc] + fo;
            if conn.delay > crate::limits::MAX_DELAY_STEPS {
                return Err(AssemblyError::Invalid(format!(
                    "connections[{k}].delay: {} steps exceed the limit of {} steps",
                    conn.delay,
                    crate::limits::MAX_DELAY_STEPS
                )));
            }
            if conn.delay == 0 {
                in_slots[tc][ti] = Some(src);
                direct[tc][ti] = Some((fc, fo));
            } else {
                let dst = bus.len();
                bus.push(out_ports[fc][fo].start);
                let len = conn.delay as usize;
                delays.push(DelayLine {
                    src,
                    dst,
                    start: delay_buf.len(),
                    len,
                    pos: 0,
                });
                delay_buf.extend(std::iter::repeat_n(out_ports[fc][fo].start, len));
                in_slots[tc][ti] = Some(dst);
            }
            drivers[tc][ti] = format!("connection from {}", conn.from);
        }

        let mut externals = Vec::new();
        for (k, b) in topo.inputs.iter().enumerate() {
            let context = format!("inputs[{k}]");
            let (tid, tport) = parse_path(&context, &b.to)?;
            let tc = find_comp(&context, tid)?;
            let ti = find_in(&context, tc, tport)?;
            if in_slots[tc][ti].is_some() {
                return Err(AssemblyError::DrivenTwice {
                    context: context.clone(),
                    input: b.to.clone(),
                    first: drivers[tc][ti].clone(),
                });
            }
            let q = in_ports[tc][ti].quantity;
            let series = signals
                .series(&b.signal, q)
                .map_err(|message| AssemblyError::Source {
                    context: format!("{context} ({})", b.signal),
                    message,
                })?;
            let series = match (series, b.default) {
                (Some((s, sq)), _) => {
                    let fits = match b.interp {
                        Interp::Slope => derivative_of(sq) == Some(q),
                        _ => sq == q,
                    };
                    if !fits {
                        return Err(AssemblyError::Source {
                            context: format!("{context} ({})", b.signal),
                            message: format!(
                                "signal {} is a {} and cannot feed {} ({}){}",
                                b.signal,
                                sq.name(),
                                b.to,
                                q.name(),
                                if b.interp == Interp::Slope {
                                    " as a slope"
                                } else {
                                    ""
                                }
                            ),
                        });
                    }
                    s
                }
                (None, Some(d)) => {
                    Series::constant(signals.to_bus(&b.signal, q, d).map_err(|message| {
                        AssemblyError::Source {
                            context: context.clone(),
                            message,
                        }
                    })?)
                }
                (None, None) if in_ports[tc][ti].optional => continue,
                (None, None) => {
                    return Err(AssemblyError::MissingSignal {
                        context,
                        signal: b.signal.clone(),
                        input: b.to.clone(),
                    })
                }
            };
            if !b.delay_s.is_finite() {
                return Err(AssemblyError::Invalid(format!(
                    "{context}.delay_s: must be finite, found {}",
                    plant_core::text::num(b.delay_s)
                )));
            }
            let slot = bus.len();
            bus.push(in_ports[tc][ti].start);
            if !(b.window_s.is_finite() && b.window_s >= 0.0) {
                return Err(AssemblyError::Invalid(format!(
                    "{context}.window_s: must be finite and >= 0, found {}",
                    plant_core::text::num(b.window_s)
                )));
            }
            externals.push(External {
                slot,
                sampler: Sampler::new(series),
                interp: b.interp,
                delay_s: b.delay_s,
                window_s: if b.interp == Interp::Slope {
                    b.window_s
                } else {
                    0.0
                },
            });
            in_slots[tc][ti] = Some(slot);
            drivers[tc][ti] = format!("log signal {}", b.signal);
        }

        let mut undriven = Vec::new();
        let mut slots: Vec<Vec<usize>> = Vec::with_capacity(n);
        for c in 0..n {
            let mut row = Vec::with_capacity(in_ports[c].len());
            for (i, p) in in_ports[c].iter().enumerate() {
                match in_slots[c][i] {
                    Some(s) => row.push(s),
                    None if p.optional => {
                        row.push(bus.len());
                        bus.push(p.start);
                    }
                    None => {
                        undriven.push(format!("{}.{}", ids[c], p.name));
                        row.push(0);
                    }
                }
            }
            slots.push(row);
        }
        if !undriven.is_empty() {
            return Err(AssemblyError::Undriven {
                inputs: undriven.join(", "),
            });
        }

        let mut record = Vec::new();
        for (k, r) in topo.record.iter().enumerate() {
            let context = format!("record[{k}].from");
            let (id, port) = parse_path(&context, &r.from)?;
            let c = find_comp(&context, id)?;
            let o = find_out(&context, c, port)?;
            record.push(RecordColumn {
                name: r.signal.clone(),
                slot: out_base[c] + o,
                quantity: out_ports[c][o].quantity,
            });
        }

        let Plan {
            blocks,
            inputs_final,
        } = plan(&out_ports, &direct, &out_base);
        let mut wires = Vec::with_capacity(n);
        let mut flat = Vec::with_capacity(slots.iter().map(Vec::len).sum());
        for (c, row) in slots.iter().enumerate() {
            let in_start = flat.len();
            flat.extend_from_slice(row);
            wires.push(Wire {
                in_start,
                in_end: flat.len(),
                out_start: out_base[c],
                out_end: out_base[c] + out_ports[c].len(),
            });
        }
        let stateful = (0..n)
            .filter(|&c| !comps[c].stateless())
            .map(|c| (c, inputs_final[c]))
            .collect();
        let inputs = vec![0.0; flat.len()];
        Ok(Assembly {
            name: topo.name.clone(),
            ids,
            kinds,
            comps,
            in_ports,
            out_ports,
            wires,
            slots: flat,
            stateful,
            bus,
            schedule: blocks,
            externals,
            delays,
            delay_buf,
            inputs,
            record,
            dt: topo.time_step_s,
            t0: 0.0,
            step: 0,
            stats: LoopStats::default(),
            period: 0.0,
        })
    }

    /// Topology name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Step length, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Time of the present step, s.
    pub fn time(&self) -> f64 {
        self.t0 + self.step as f64 * self.dt
    }
    /// Steps committed so far.
    pub fn steps(&self) -> u64 {
        self.step
    }
    /// Sets the start time (before the first step).
    pub fn set_start_time(&mut self, t0: f64) {
        self.t0 = t0;
    }

    /// Makes every external input periodic: it is read at `t0 + (t - t0) mod period` (0 switches this
    /// off). A cycle driven N times back to back then needs no N-fold copy of its data, so
    /// memory does not grow with the run.
    pub fn set_input_period(&mut self, period: f64) {
        self.period = if period.is_finite() && period > 0.0 {
            period
        } else {
            0.0
        };
    }
    /// Algebraic-loop counters.
    pub fn loop_stats(&self) -> LoopStats {
        self.stats
    }
    /// Component ids in topology order.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }
    /// The recorded columns of the topology.
    pub fn record_columns(&self) -> &[RecordColumn] {
        &self.record
    }
    /// The evaluations of one step in order: components, state-only evaluations and torn
    /// algebraic loops.
    pub fn schedule(&self) -> Vec<crate::schedule::ScheduleBlock> {
        crate::schedule::blocks(&self.schedule, &self.ids)
    }

    /// [`schedule`](Self::schedule) as one line (`bms, hsc, loop[1 tear(s): ess -> bus]`).
    pub fn schedule_summary(&self) -> String {
        crate::schedule::summary(&self.schedule())
    }

    /// The bus slot of output `"id.port"`.
    pub fn output_slot(&self, path: &str) -> Result<usize, AssemblyError> {
        let (id, port) = parse_path("probe", path)?;
        let c = self.ids.iter().position(|s| s == id).ok_or_else(|| {
            AssemblyError::UnknownComponent {
                context: "probe".into(),
                id: id.into(),
                known: self.ids.join(", "),
            }
        })?;
        let names = self.out_ports[c].iter().map(|p| &p.name);
        let o = find_port("probe", id, "output", names, port)?;
        Ok(self.wires[c].out_start + o)
    }

    /// The quantity of output `"id.port"`.
    pub fn output_quantity(&self, path: &str) -> Option<Quantity> {
        let (id, port) = split_path(path)?;
        let c = self.ids.iter().position(|s| s == id)?;
        self.out_ports[c]
            .iter()
            .find(|p| p.name == port)
            .map(|p| p.quantity)
    }

    /// Every input as `("id.port", quantity)`.
    pub fn inputs(&self) -> Vec<(String, Quantity)> {
        let mut v = Vec::new();
        for (c, ports) in self.in_ports.iter().enumerate() {
            for p in ports {
                v.push((format!("{}.{}", self.ids[c], p.name), p.quantity));
            }
        }
        v
    }

    /// Every output as `("id.port", quantity)`.
    pub fn outputs(&self) -> Vec<(String, Quantity)> {
        let mut v = Vec::new();
        for (c, ports) in self.out_ports.iter().enumerate() {
            for p in ports {
                v.push((format!("{}.{}", self.ids[c], p.name), p.quantity));
            }
        }
        v
    }

    /// Whether every value on the signal bus (outputs, external inputs, delayed copies) is
    /// finite: a model driven outside its valid range shows as a NaN or an infinity here.
    #[inline]
    pub fn bus_is_finite(&self) -> bool {
        self.bus.iter().fold(0.0f64, |a, &v| a + v * 0.0) == 0.0
    }

    /// The first output whose value is not finite, as `("id.port", value)`.
    pub fn first_non_finite(&self) -> Option<(String, f64)> {
        for (c, ports) in self.out_ports.iter().enumerate() {
            let start = self.wires[c].out_start;
            for (o, p) in ports.iter().enumerate() {
                let v = self.bus[start + o];
                if !v.is_finite() {
                    return Some((format!("{}.{}", self.ids[c], p.name), v));
                }
            }
        }
        None
    }

    /// Kind of component `id`.
    pub fn kind_of(&self, id: &str) -> Option<&'static str> {
        self.ids.iter().position(|s| s == id).map(|c| self.kinds[c])
    }

    /// The value in bus slot `slot` (bus unit).
    #[inline]
    pub fn value(&self, slot: usize) -> f64 {
        self.bus[slot]
    }

    /// Evaluates every output at the present step time: external inputs, then the schedule
    /// (with the algebraic loops solved). Call once per step, then [`commit`](Self::commit).
    pub fn evaluate(&mut self) {
        let t = self.time();
        let ctx = StepCtx {
            t,
            dt: self.dt,
            step: self.step,
        };
        let ts = if self.period > 0.0 {
            self.t0 + (t - self.t0).rem_euclid(self.period)
        } else {
            t
        };
        for e in &mut self.externals {
            self.bus[e.slot] = if e.window_s > 0.0 {
                e.sampler.window_slope(ts - e.delay_s, e.window_s)
            } else {
                e.sampler.sample(ts - e.delay_s, e.interp)
            };
        }
        let mut env = Env {
            comps: &self.comps,
            wires: &self.wires,
            slots: &self.slots,
            bus: &mut self.bus,
            inputs: &mut self.inputs,
            ctx,
        };
        for block in &mut self.schedule {
            match block {
                Block::Compute(c) => env.compute(*c),
                Block::StateCompute(c) => env.compute_state(*c),
                Block::Loop(l) => {
                    let (evals, ok) = l.solve(&mut env);
                    self.stats.solves += 1;
                    self.stats.evaluations += evals as u64;
                    if !ok {
                        self.stats.failures += 1;
                    }
                }
            }
        }
    }

    /// Re-evaluates every component at the inputs now on the bus and returns the largest
    /// difference from the outputs on the bus, relative to `max(1, |value|)`, with the output
    /// it occurs at. After [`evaluate`](Self::evaluate) it is zero up to the algebraic loops'
    /// tolerance when the schedule is sound (no output left at stale inputs). A check for tests
    /// and new topologies: it allocates.
    pub fn schedule_residual(&self) -> (f64, String) {
        let ctx = StepCtx {
            t: self.time(),
            dt: self.dt,
            step: self.step,
        };
        let mut worst = (0.0, String::new());
        for (c, comp) in self.comps.iter().enumerate() {
            let w = self.wires[c];
            let u: Vec<f64> = self.slots[w.in_start..w.in_end]
                .iter()
                .map(|&s| self.bus[s])
                .collect();
            let mut y = self.bus[w.out_start..w.out_end].to_vec();
            comp.outputs(&ctx, Inputs::new(&u), Outputs(&mut y));
            for (o, (&fresh, &on_bus)) in y.iter().zip(&self.bus[w.out_start..]).enumerate() {
                let d = (fresh - on_bus).abs() / on_bus.abs().max(1.0);
                if d > worst.0 || (d.is_nan() && !worst.0.is_nan()) {
                    worst = (d, format!("{}.{}", self.ids[c], self.out_ports[c][o].name));
                }
            }
        }
        worst
    }

    /// Advances every state by one step with the converged inputs, then the delay lines.
    pub fn commit(&mut self) {
        let ctx = StepCtx {
            t: self.time(),
            dt: self.dt,
            step: self.step,
        };
        let bus = &self.bus[..];
        for &(c, inputs_final) in &self.stateful {
            let w = self.wires[c];
            let u = &mut self.inputs[w.in_start..w.in_end];
            if !inputs_final {
                gather(u, bus, &self.slots[w.in_start..w.in_end]);
            }
            let y = &bus[w.out_start..w.out_end];
            self.comps[c].update_with_outputs(&ctx, Inputs::new(u), y);
        }
        for d in &mut self.delays {
            self.delay_buf[d.start + d.pos] = self.bus[d.src];
            d.pos += 1;
            if d.pos == d.len {
                d.pos = 0;
            }
            self.bus[d.dst] = self.delay_buf[d.start + d.pos];
        }
        self.step += 1;
    }

    /// One step: [`evaluate`](Self::evaluate) then [`commit`](Self::commit).
    pub fn step(&mut self) {
        self.evaluate();
        self.commit();
    }

    /// Runs `n` steps, calling `observe` after each evaluation (before the commit): the
    /// moment the log row of that step is taken (SPEC section 2, log timing).
    /// [`run_observed`](Self::run_observed) without a recorder: `n` steps, or fewer and the
    /// error at the first non-finite value on the bus.
    pub fn run_steps(
        &mut self,
        n: u64,
        mut observe: impl FnMut(&Assembly),
    ) -> Result<u64, crate::run::NonFinite> {
        self.run_observed::<crate::run::NoSink>(n, None, |s| observe(s.asm))
    }
}

impl std::fmt::Debug for Assembly {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Assembly")
            .field("name", &self.name)
            .field("components", &self.ids)
            .field("step", &self.step)
            .field("schedule", &self.schedule_summary())
            .finish()
    }
}

/// The quantity of the time derivative of `q`, where the bus has one.
pub fn derivative_of(q: Quantity) -> Option<Quantity> {
    match q {
        Quantity::Length => Some(Quantity::Velocity),
        Quantity::Velocity => Some(Quantity::Acceleration),
        Quantity::Energy => Some(Quantity::Power),
        Quantity::Charge => Some(Quantity::Current),
        Quantity::Mass => Some(Quantity::MassFlow),
        _ => None,
    }
}

fn ids_of(topo: &Topology) -> String {
    topo.components
        .iter()
        .map(|c| c.id.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// What a schedule block needs to evaluate components.
pub(crate) struct Env<'a> {
    comps: &'a [Box<dyn Component>],
    wires: &'a [Wire],
    slots: &'a [usize],
    pub(crate) bus: &'a mut [f64],
    inputs: &'a mut [f64],
    ctx: StepCtx,
}

impl Env<'_> {
    /// Evaluates the state-only outputs of component `c`. They do not depend on the inputs,
    /// so no inputs are gathered: it sees those of its last evaluation.
    #[inline]
    pub(crate) fn compute_state(&mut self, c: usize) {
        let w = self.wires[c];
        self.comps[c].state_outputs(
            &self.ctx,
            Inputs::new(&self.inputs[w.in_start..w.in_end]),
            Outputs(&mut self.bus[w.out_start..w.out_end]),
        );
    }

    /// Evaluates component `c`: its inputs are copied out of the bus first (into its own
    /// input buffer, which the commit reuses), because its outputs are written into the same
    /// bus.
    #[inline]
    pub(crate) fn compute(&mut self, c: usize) {
        let w = self.wires[c];
        let u = &mut self.inputs[w.in_start..w.in_end];
        gather(u, self.bus, &self.slots[w.in_start..w.in_end]);
        self.comps[c].outputs(
            &self.ctx,
            Inputs::new(u),
            Outputs(&mut self.bus[w.out_start..w.out_end]),
        );
    }
}

/// Copies the bus values of `slots` into `u` (same length).
#[inline(always)]
fn gather(u: &mut [f64], bus: &[f64], slots: &[usize]) {
    for (d, &s) in u.iter_mut().zip(slots) {
        *d = bus[s];
    }
}
