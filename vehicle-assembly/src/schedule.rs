//! Scheduling: the output-port graph with declared feedthrough, its strongly connected
//! components (Tarjan), an evaluation order, and algebraic loops torn and solved each step.

use plant_core::OutputPort;

use crate::assembly::Env;

/// One entry of the per-step schedule.
#[derive(Debug, Clone)]
pub(crate) enum Block {
    /// Evaluate one component.
    Compute(usize),
    /// Evaluate only the state-dependent outputs of one component (all its outputs needed at
    /// this point have no feedthrough).
    StateCompute(usize),
    /// Solve an algebraic loop.
    Loop(LoopBlock),
}

/// The schedule.
pub(crate) struct Plan {
    pub(crate) blocks: Vec<Block>,
    /// Per component: its last full evaluation in the step saw its final inputs (nothing
    /// writes them afterwards), so the commit can reuse the inputs gathered for it.
    pub(crate) inputs_final: Vec<bool>,
}

#[derive(Debug, Clone)]
struct LoopEntry {
    comp: usize,
    tear: Option<usize>,
}

/// An algebraic loop: the outputs in `tears` are guessed, the loop evaluated, and the guesses
/// corrected until the outputs reproduce them (secant for one tear variable, Newton with a
/// finite-difference Jacobian for several), warm-started from the last step.
#[derive(Debug, Clone)]
pub(crate) struct LoopBlock {
    seq: Vec<LoopEntry>,
    slots: Vec<usize>,
    x: Vec<f64>,
    g: Vec<f64>,
    slope: f64,
}

const MAX_ITER: usize = 40;

fn tol(x: f64) -> f64 {
    1e-10 * x.abs().max(1.0)
}

impl LoopBlock {
    fn eval(&mut self, env: &mut Env<'_>, x: &[f64]) {
        for (k, &s) in self.slots.iter().enumerate() {
            env.bus[s] = x[k];
        }
        for e in &self.seq {
            env.compute(e.comp);
            if let Some(k) = e.tear {
                self.g[k] = env.bus[self.slots[k]];
            }
            for (k, &s) in self.slots.iter().enumerate() {
                env.bus[s] = x[k];
            }
        }
    }

    /// Solves the loop; returns (evaluations, converged).
    pub(crate) fn solve(&mut self, env: &mut Env<'_>) -> (usize, bool) {
        if self.slots.len() == 1 {
            self.solve_scalar(env)
        } else {
            self.solve_newton(env)
        }
    }

    fn solve_scalar(&mut self, env: &mut Env<'_>) -> (usize, bool) {
        let mut x0 = self.x[0];
        if !x0.is_finite() {
            x0 = 0.0;
        }
        self.eval(env, &[x0]);
        let mut evals = 1;
        let mut r0 = self.g[0] - x0;
        let mut best = (r0.abs(), x0);
        if r0.abs() <= tol(x0) {
            self.x[0] = x0;
            return (evals, true);
        }
        // First step: Newton with the slope remembered from the last step, else fixed point.
        let mut x1 = if self.slope.is_finite() && self.slope.abs() > 1e-12 {
            x0 - r0 / self.slope
        } else {
            self.g[0]
        };
        let mut ok = false;
        for _ in 0..MAX_ITER {
            self.eval(env, &[x1]);
            evals += 1;
            let r1 = self.g[0] - x1;
            if r1.abs() < best.0 {
                best = (r1.abs(), x1);
            }
            if r1.abs() <= tol(x1) {
                ok = true;
                break;
            }
            let denom = r1 - r0;
            let x2 = if denom != 0.0 && (x1 - x0) != 0.0 {
                self.slope = denom / (x1 - x0);
                x1 - r1 / self.slope
            } else {
                self.g[0]
            };
            if !x2.is_finite() {
                break;
            }
            x0 = x1;
            r0 = r1;
            x1 = x2;
        }
        let x = if ok { x1 } else { best.1 };
        if !ok {
            self.eval(env, &[x]);
            evals += 1;
        }
        self.x[0] = x;
        (evals, ok)
    }

    fn solve_newton(&mut self, env: &mut Env<'_>) -> (usize, bool) {
        let n = self.slots.len();
        let mut x = self.x.clone();
        for v in &mut x {
            if !v.is_finite() {
                *v = 0.0;
            }
        }
        let mut evals = 0;
        let mut ok = false;
        for _ in 0..MAX_ITER {
            self.eval(env, &x);
            evals += 1;
            let r: Vec<f64> = (0..n).map(|k| self.g[k] - x[k]).collect();
            if r.iter().zip(&x).all(|(ri, xi)| ri.abs() <= tol(*xi)) {
                ok = true;
                break;
            }
            let mut jac = nalgebra::DMatrix::<f64>::zeros(n, n);
            for j in 0..n {
                let h = 1e-7 * x[j].abs().max(1.0);
                let mut xp = x.clone();
                xp[j] += h;
                self.eval(env, &xp);
                evals += 1;
                for i in 0..n {
                    let rp = self.g[i] - xp[i];
                    jac[(i, j)] = (rp - r[i]) / h;
                }
            }
            let rhs = nalgebra::DVector::from_vec(r.iter().map(|v| -v).collect());
            match jac.lu().solve(&rhs) {
                Some(dx) => {
                    for k in 0..n {
                        x[k] += dx[k];
                    }
                }
                None => {
                    x.clone_from(&self.g);
                }
            }
        }
        self.eval(env, &x);
        evals += 1;
        self.x = x;
        (evals, ok)
    }
}

/// Builds the schedule. `direct[c][i] = Some((src_comp, src_output))` for inputs driven by an
/// undelayed connection.
pub(crate) fn plan(
    out_ports: &[Vec<OutputPort>],
    direct: &[Vec<Option<(usize, usize)>>],
    out_base: &[usize],
) -> Plan {
    let n_nodes: usize = out_ports.iter().map(|p| p.len()).sum();
    let mut comp_of = vec![0usize; n_nodes];
    for (c, ports) in out_ports.iter().enumerate() {
        for o in 0..ports.len() {
            comp_of[out_base[c] + o] = c;
        }
    }
    let mut succ: Vec<Vec<usize>> = vec![Vec::new(); n_nodes];
    for (c2, ports) in out_ports.iter().enumerate() {
        for (o2, p) in ports.iter().enumerate() {
            for &i in &p.feedthrough {
                if let Some(Some((c1, o1))) = direct[c2].get(i) {
                    succ[out_base[*c1] + o1].push(out_base[c2] + o2);
                }
            }
        }
    }
    for s in &mut succ {
        s.sort_unstable();
        s.dedup();
    }
    let sccs = tarjan(&succ);
    let mut scc_of = vec![0usize; n_nodes];
    for (k, s) in sccs.iter().enumerate() {
        for &v in s {
            scc_of[v] = k;
        }
    }
    // Condensation graph and Kahn order, preferring to stay on the component computed last.
    let m = sccs.len();
    let mut indeg = vec![0usize; m];
    let mut csucc: Vec<Vec<usize>> = vec![Vec::new(); m];
    for v in 0..n_nodes {
        for &w in &succ[v] {
            let (a, b) = (scc_of[v], scc_of[w]);
            if a != b {
                csucc[a].push(b);
            }
        }
    }
    for s in &mut csucc {
        s.sort_unstable();
        s.dedup();
        for &b in s.iter() {
            indeg[b] += 1;
        }
    }
    // Levels: every output is evaluated as late as its consumers allow (ALAP), so that the
    // outputs of one component that can share an evaluation do. Outputs nobody reads inside
    // the step join the latest evaluation of their component at or after their earliest
    // possible level. Edges always go from a lower to a higher level, so evaluating level by
    // level respects every dependency.
    let order = topo_sort(m, &csucc);
    let mut height = vec![0usize; m];
    for &k in order.iter().rev() {
        height[k] = csucc[k].iter().map(|&b| height[b] + 1).max().unwrap_or(0);
    }
    let mut asap = vec![0usize; m];
    for &k in &order {
        for &b in &csucc[k] {
            asap[b] = asap[b].max(asap[k] + 1);
        }
    }
    let top = height.iter().copied().max().unwrap_or(0);
    let single = |k: usize| sccs[k].len() == 1 && !succ[sccs[k][0]].contains(&sccs[k][0]);
    let mut level: Vec<usize> = (0..m).map(|k| top - height[k]).collect();
    let n_comp = out_ports.len();
    for k in 0..m {
        if single(k) && csucc[k].is_empty() {
            let c = comp_of[sccs[k][0]];
            let host = (0..m)
                .filter(|&j| {
                    j != k
                        && single(j)
                        && comp_of[sccs[j][0]] == c
                        && !csucc[j].is_empty()
                        && level[j] >= asap[k]
                })
                .map(|j| level[j])
                .max();
            level[k] = host.unwrap_or(top).max(asap[k]);
        }
    }
    // Pull each output back into an earlier evaluation of its component when its inputs are
    // ready by then (processing in level order, so predecessors are final).
    let mut preds: Vec<Vec<usize>> = vec![Vec::new(); m];
    for (a, bs) in csucc.iter().enumerate() {
        for &b in bs {
            preds[b].push(a);
        }
    }
    let mut by_level: Vec<usize> = (0..m).collect();
    by_level.sort_by_key(|&k| level[k]);
    let mut comp_levels: Vec<Vec<usize>> = vec![Vec::new(); n_comp];
    for &k in &by_level {
        if single(k) {
            let c = comp_of[sccs[k][0]];
            let earliest = preds[k].iter().map(|&p| level[p] + 1).max().unwrap_or(0);
            // Outputs nobody reads in the step stay with their host evaluation (pulling them
            // into an earlier one could turn a cheap state-only evaluation into a full one).
            let movable = !csucc[k].is_empty();
            if let Some(&l) = comp_levels[c]
                .iter()
                .filter(|&&l| movable && l >= earliest && l < level[k])
                .max()
            {
                level[k] = l;
            }
            if movable && !comp_levels[c].contains(&level[k]) {
                comp_levels[c].push(level[k]);
            }
        }
    }
    // Outputs nobody reads in the step join the last evaluation of their component that
    // comes after their inputs (or get one of their own).
    for &k in &by_level {
        if single(k) && csucc[k].is_empty() {
            let c = comp_of[sccs[k][0]];
            let earliest = preds[k].iter().map(|&p| level[p] + 1).max().unwrap_or(0);
            if let Some(&l) = comp_levels[c].iter().filter(|&&l| l >= earliest).max() {
                level[k] = l;
            } else {
                level[k] = level[k].max(earliest);
            }
        }
    }
    let mut blocks: Vec<Block> = Vec::new();
    let mut last_comp: Option<usize> = None;
    for lv in 0..=top {
        let at: Vec<usize> = (0..m).filter(|&k| level[k] == lv).collect();
        let mut comps: Vec<usize> = Vec::new();
        for &k in &at {
            if single(k) {
                let c = comp_of[sccs[k][0]];
                if !comps.contains(&c) {
                    comps.push(c);
                }
            }
        }
        comps.sort_unstable();
        // Continue with the component evaluated last, when it has outputs here.
        if let Some(c) = last_comp {
            if let Some(pos) = comps.iter().position(|&x| x == c) {
                comps.remove(pos);
                comps.insert(0, c);
            }
        }
        for &k in &at {
            if !single(k) {
                blocks.push(Block::Loop(make_loop(&sccs[k], &succ, &comp_of)));
                last_comp = None;
            }
        }
        for c in comps {
            let state_only = at
                .iter()
                .filter(|&&k| single(k) && comp_of[sccs[k][0]] == c)
                .all(|&k| {
                    let node = sccs[k][0];
                    out_ports[c][node - out_base[c]].feedthrough.is_empty()
                });
            if last_comp != Some(c) {
                blocks.push(if state_only {
                    Block::StateCompute(c)
                } else {
                    Block::Compute(c)
                });
                last_comp = Some(c);
            } else if !state_only {
                if let Some(b @ Block::StateCompute(_)) = blocks.last_mut() {
                    *b = Block::Compute(c);
                }
            }
        }
    }
    // Components with no outputs at all still need no compute; those with outputs appear
    // above. (Every output node belongs to exactly one SCC, so every component with outputs
    // is computed at least once.)
    let (blocks, inputs_final) = drop_repeats(blocks, out_ports, direct, out_base);
    Plan {
        blocks,
        inputs_final,
    }
}

/// Drops a full evaluation of a component whose inputs nobody has written since its last full
/// evaluation in the step: outputs are a pure function of state and inputs, so it would write
/// the same values again. (After an algebraic loop, its components were last evaluated at the
/// converged tear values, which the tear slots keep.) Also returns, per component, whether
/// its inputs are final at its last full evaluation.
fn drop_repeats(
    blocks: Vec<Block>,
    out_ports: &[Vec<OutputPort>],
    direct: &[Vec<Option<(usize, usize)>>],
    out_base: &[usize],
) -> (Vec<Block>, Vec<bool>) {
    let n_slots = out_base
        .iter()
        .zip(out_ports)
        .map(|(b, p)| b + p.len())
        .max()
        .unwrap_or(0);
    // Time of the last write of each output slot, and of each component's last full
    // evaluation (0: none yet).
    let mut written = vec![0usize; n_slots];
    let mut full = vec![0usize; out_ports.len()];
    let mut clock = 0usize;
    let inputs_unchanged = |c: usize, written: &[usize], full: &[usize]| {
        full[c] > 0
            && direct[c]
                .iter()
                .flatten()
                .all(|&(src, o)| written[out_base[src] + o] < full[c])
    };
    let stamp = |c: usize, written: &mut [usize], clock: usize, skip: &[usize]| {
        for o in 0..out_ports[c].len() {
            let slot = out_base[c] + o;
            if !skip.contains(&slot) {
                written[slot] = clock;
            }
        }
    };
    let mut kept = Vec::with_capacity(blocks.len());
    for block in blocks {
        clock += 1;
        match &block {
            Block::Compute(c) => {
                if inputs_unchanged(*c, &written, &full) {
                    continue;
                }
                stamp(*c, &mut written, clock, &[]);
                full[*c] = clock;
            }
            Block::StateCompute(c) => {
                // State-only outputs do not change within a step: after a full evaluation
                // they are on the bus already.
                if full[*c] > 0 {
                    continue;
                }
                stamp(*c, &mut written, clock, &[]);
            }
            Block::Loop(l) => {
                // The tear slots are set at the start and restored after every evaluation.
                for &s in &l.slots {
                    written[s] = clock;
                }
                for e in &l.seq {
                    clock += 1;
                    stamp(e.comp, &mut written, clock, &l.slots);
                    full[e.comp] = clock;
                }
            }
        }
        kept.push(block);
    }
    let inputs_final = (0..out_ports.len())
        .map(|c| inputs_unchanged(c, &written, &full))
        .collect();
    (kept, inputs_final)
}

fn make_loop(nodes: &[usize], succ: &[Vec<usize>], comp_of: &[usize]) -> LoopBlock {
    let inside = |v: usize| nodes.contains(&v);
    let mut tears: Vec<usize> = Vec::new();
    // Greedy feedback vertex set: tear the node with most in*out edges until acyclic.
    loop {
        let order = topo_order(nodes, succ, &tears);
        if let Some(order) = order {
            let seq = order
                .iter()
                .map(|&v| LoopEntry {
                    comp: comp_of[v],
                    tear: tears.iter().position(|&t| t == v),
                })
                .collect();
            let slots = tears.clone();
            let k = slots.len();
            return LoopBlock {
                seq,
                slots,
                x: vec![0.0; k],
                g: vec![0.0; k],
                slope: f64::NAN,
            };
        }
        let mut best = (0usize, usize::MAX);
        for &v in nodes {
            if tears.contains(&v) {
                continue;
            }
            let outd = succ[v].iter().filter(|&&w| inside(w)).count();
            let ind = nodes
                .iter()
                .filter(|&&u| !tears.contains(&u) && succ[u].contains(&v))
                .count();
            let score = outd * ind;
            if best.1 == usize::MAX || score > best.0 {
                best = (score, v);
            }
        }
        tears.push(best.1);
    }
}

/// Topological order of `nodes` ignoring edges out of `tears`; `None` if cyclic.
fn topo_order(nodes: &[usize], succ: &[Vec<usize>], tears: &[usize]) -> Option<Vec<usize>> {
    let inside = |v: usize| nodes.contains(&v);
    let mut indeg: Vec<usize> = vec![0; nodes.len()];
    let pos = |v: usize| nodes.iter().position(|&u| u == v);
    for &u in nodes {
        if tears.contains(&u) {
            continue;
        }
        for &w in &succ[u] {
            if inside(w) {
                if let Some(p) = pos(w) {
                    indeg[p] += 1;
                }
            }
        }
    }
    let mut ready: Vec<usize> = nodes
        .iter()
        .copied()
        .filter(|&v| pos(v).map(|p| indeg[p] == 0).unwrap_or(false))
        .collect();
    let mut order = Vec::new();
    while let Some(v) = ready.pop() {
        order.push(v);
        if tears.contains(&v) {
            continue;
        }
        for &w in &succ[v] {
            if let Some(p) = pos(w) {
                indeg[p] -= 1;
                if indeg[p] == 0 {
                    ready.push(w);
                }
            }
        }
    }
    // Torn nodes last: their components produce the new guesses.
    let (mut torn, mut rest): (Vec<usize>, Vec<usize>) =
        order.into_iter().partition(|v| tears.contains(v));
    if rest.len() + torn.len() != nodes.len() {
        return None;
    }
    rest.append(&mut torn);
    Some(rest)
}

/// A topological order of a DAG given by successor lists.
fn topo_sort(m: usize, succ: &[Vec<usize>]) -> Vec<usize> {
    let mut indeg = vec![0usize; m];
    for s in succ {
        for &b in s {
            indeg[b] += 1;
        }
    }
    let mut ready: Vec<usize> = (0..m).filter(|&k| indeg[k] == 0).collect();
    let mut order = Vec::with_capacity(m);
    while let Some(k) = ready.pop() {
        order.push(k);
        for &b in &succ[k] {
            indeg[b] -= 1;
            if indeg[b] == 0 {
                ready.push(b);
            }
        }
    }
    order
}

/// Tarjan's strongly connected components (iterative).
fn tarjan(succ: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let n = succ.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0usize; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut out = Vec::new();
    let mut next = 0usize;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = next;
        low[root] = next;
        next += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut i)) = call.last_mut() {
            if *i < succ[v].len() {
                let w = succ[v][*i];
                *i += 1;
                if index[w] == usize::MAX {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(u, _)) = call.last() {
                    low[u] = low[u].min(low[v]);
                }
                if low[v] == index[v] {
                    let mut comp = Vec::new();
                    while let Some(w) = stack.pop() {
                        on_stack[w] = false;
                        comp.push(w);
                        if w == v {
                            break;
                        }
                    }
                    out.push(comp);
                }
            }
        }
    }
    out
}

/// One evaluation of a step's schedule, as data (what [`crate::Assembly::schedule`]
/// returns).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "block", rename_all = "snake_case")]
pub enum ScheduleBlock {
    /// A full evaluation of the component (`outputs`).
    Compute {
        /// Component id.
        id: String,
    },
    /// An evaluation of the component's state-only outputs (`state_outputs`).
    StateCompute {
        /// Component id.
        id: String,
    },
    /// An algebraic loop solved each step.
    Loop {
        /// Number of torn output ports (the iteration variables).
        tears: usize,
        /// The evaluations of one iteration, in order (component ids).
        sequence: Vec<String>,
    },
}

/// The schedule as data.
pub(crate) fn blocks(blocks: &[Block], ids: &[String]) -> Vec<ScheduleBlock> {
    blocks
        .iter()
        .map(|b| match b {
            Block::Compute(c) => ScheduleBlock::Compute {
                id: ids[*c].clone(),
            },
            Block::StateCompute(c) => ScheduleBlock::StateCompute {
                id: ids[*c].clone(),
            },
            Block::Loop(l) => ScheduleBlock::Loop {
                tears: l.slots.len(),
                sequence: l.seq.iter().map(|e| ids[e.comp].clone()).collect(),
            },
        })
        .collect()
}

/// One line per block, for `p2sim` diagnostics.
pub(crate) fn summary(blocks: &[ScheduleBlock]) -> String {
    let parts: Vec<String> = blocks
        .iter()
        .map(|b| match b {
            ScheduleBlock::Compute { id } => id.clone(),
            ScheduleBlock::StateCompute { id } => format!("{id}(state)"),
            ScheduleBlock::Loop { tears, sequence } => {
                format!("loop[{tears} tear(s): {}]", sequence.join(" -> "))
            }
        })
        .collect();
    parts.join(", ")
}
