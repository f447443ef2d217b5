//! The whole-file check of a dataflow: every refusal located at its value, all at once.

use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap, HashMap};

use config::{Diagnostic, Diagnostics, Location, Source};
use msgs::MsgKind;

use super::raw::{RawDataflow, RawMachine, RawNode, RawOutputs};
use super::{
    DEFAULT_LISTEN, DEFAULT_MACHINE, DEFAULT_ROBOT, Input, Machine, MachineIndex, Node, NodeIndex,
    NodeKind, Output, Security, is_key_safe,
};
use crate::registry::Registry;

/// An endpoint of a machine with mutual TLS (`tls`) or plain TCP: `tls/<ip>:<port>` or
/// `tcp/<ip>:<port>`, the one its security asks for.
pub(super) fn check_endpoint(s: &str, tls: bool) -> Result<(), String> {
    let Some((proto, addr)) = s.split_once('/') else {
        return Err(format!(
            "endpoint `{s}`: expected `<protocol>/<ip>:<port>`, e.g. tls/127.0.0.1:7457"
        ));
    };
    if !matches!(proto, "tcp" | "tls") {
        return Err(format!(
            "endpoint `{s}`: unknown protocol `{proto}` (tls, or tcp with `insecure: true`)"
        ));
    }
    let port = addr.rsplit_once(':').map(|(_, p)| p);
    if port.and_then(|p| p.parse::<u16>().ok()).is_none() {
        return Err(format!(
            "endpoint `{s}`: expected `<ip>:<port>` after `{proto}/`"
        ));
    }
    match (proto, tls) {
        ("tcp", true) => Err(format!(
            "endpoint `{s}`: plain TCP on a machine with mutual TLS; write `tls/{addr}`, or set `insecure: true` (anyone who reaches it can then steer the truck)"
        )),
        ("tls", false) => Err(format!(
            "endpoint `{s}`: TLS on a machine set `insecure: true`; write `tcp/{addr}`, or drop `insecure`"
        )),
        _ => Ok(()),
    }
}

pub(super) type Validated = (String, Vec<Machine>, Vec<Node>, Vec<NodeIndex>);

pub(super) struct Validator<'a> {
    pub(super) src: &'a Source,
    pub(super) base_dir: &'a std::path::Path,
    pub(super) registry: &'a Registry,
    pub(super) errors: Vec<Diagnostic>,
}

impl Validator<'_> {
    fn err(&mut self, loc: Location, msg: impl Into<String>) {
        self.errors.push(self.src.error_at(loc, msg));
    }

    pub(super) fn run(mut self, raw: RawDataflow) -> Result<Validated, Diagnostics> {
        let robot = match raw.robot {
            Some(r) => {
                if !is_key_safe(&r.value) {
                    self.err(r.referenced, format!("robot id `{}`: use letters, digits, `_` and `-` only (it is part of zenoh keys)", r.value));
                }
                r.value
            }
            None => DEFAULT_ROBOT.to_string(),
        };

        let machines = self.machines(raw.machines);
        let nodes_loc = raw.nodes.referenced;
        let raw_nodes = raw.nodes.value;
        if raw_nodes.is_empty() {
            self.err(
                nodes_loc,
                "`nodes` is empty: a graph needs at least one node",
            );
        }

        // Ids first, so links can be resolved against all of them.
        let mut ids: HashMap<String, usize> = HashMap::new();
        for (i, n) in raw_nodes.iter().enumerate() {
            if !is_key_safe(&n.id.value) {
                self.err(
                    n.id.referenced,
                    format!(
                        "node id `{}`: use letters, digits, `_` and `-` only",
                        n.id.value
                    ),
                );
            }
            if let Some(&first) = ids.get(&n.id.value) {
                let line = raw_nodes[first].id.referenced.line();
                self.err(
                    n.id.referenced,
                    format!(
                        "duplicate node id `{}` (first declared on line {line})",
                        n.id.value
                    ),
                );
            } else {
                ids.insert(n.id.value.clone(), i);
            }
        }

        // Nodes without their inputs.
        let mut nodes: Vec<Node> = Vec::new();
        for (i, n) in raw_nodes.iter().enumerate() {
            let kind = match (&n.operator, &n.executable) {
                (Some(op), None) => {
                    if self.registry.spec(&op.value).is_none() {
                        let known: Vec<&str> = self.registry.names().collect();
                        self.err(
                            op.referenced,
                            format!(
                                "unknown operator `{}` (known: {})",
                                op.value,
                                known.join(", ")
                            ),
                        );
                    }
                    NodeKind::Operator(op.value.clone())
                }
                (None, Some(ex)) => NodeKind::Executable {
                    path: ex.value.clone(),
                    args: n.args.clone(),
                },
                (Some(op), Some(_)) => {
                    self.err(
                        op.referenced,
                        format!(
                            "node `{}`: give either `operator` or `executable`, not both",
                            n.id.value
                        ),
                    );
                    NodeKind::Operator(op.value.clone())
                }
                (None, None) => {
                    self.err(n.id.referenced, format!("node `{}`: missing `operator` (a built-in) or `executable` (a program)", n.id.value));
                    NodeKind::Executable {
                        path: String::new(),
                        args: Vec::new(),
                    }
                }
            };
            let machine = self.node_machine(n, &machines);
            let outputs = self.outputs(n, &kind);
            nodes.push(Node {
                id: n.id.value.clone(),
                kind,
                machine,
                inputs: Vec::new(),
                outputs,
                restart: n.restart.as_ref().map(|r| r.value).unwrap_or_default(),
                process: n.process.as_ref().map(|p| p.value.clone()),
                params: n.params.as_ref().map(|p| p.value.clone()),
                raw_index: i,
                loc: n.id.referenced,
                params_loc: n.params.as_ref().map(|p| p.referenced),
                overridden: false,
            });
        }

        // Inputs.
        for (i, n) in raw_nodes.iter().enumerate() {
            let spec = nodes[i]
                .operator()
                .and_then(|o| self.registry.spec(o))
                .cloned();
            let mut inputs = Vec::new();
            for (name, v) in &n.inputs {
                let loc = v.referenced;
                let port = match &spec {
                    Some(spec) => match spec.input(name) {
                        Some(p) => Some(p.kind),
                        None => {
                            let known: Vec<&str> = spec.inputs.iter().map(|p| p.name).collect();
                            self.err(
                                loc,
                                format!(
                                    "operator `{}` has no input `{name}` (its inputs: {})",
                                    spec.name,
                                    known.join(", ")
                                ),
                            );
                            continue;
                        }
                    },
                    None => None,
                };
                let Some((from_id, out_name)) = v.value.from.split_once('/') else {
                    self.err(
                        loc,
                        format!(
                            "input `{name}`: expected `<node>/<output>`, found `{}`",
                            v.value.from
                        ),
                    );
                    continue;
                };
                let Some(&from) = ids.get(from_id) else {
                    self.err(
                        loc,
                        format!("input `{name}`: no node `{from_id}` in this graph"),
                    );
                    continue;
                };
                if nodes[from]
                    .operator()
                    .is_some_and(|o| self.registry.spec(o).is_none())
                {
                    continue; // already reported: unknown operator, its outputs are unknown too
                }
                let Some(output) = nodes[from].output_index(out_name) else {
                    let known: Vec<&str> = nodes[from]
                        .outputs
                        .iter()
                        .map(|o| o.name.as_str())
                        .collect();
                    self.err(loc, format!("input `{name}`: node `{from_id}` has no output `{out_name}` (its outputs: {})", known.join(", ")));
                    continue;
                };
                let kind = nodes[from].outputs[output].kind;
                if let Some(want) = port
                    && want != kind
                {
                    self.err(loc, format!("input `{name}` takes `{want}` messages but `{from_id}/{out_name}` sends `{kind}`"));
                    continue;
                }
                inputs.push(Input {
                    name: name.clone(),
                    from: NodeIndex(from),
                    output,
                    delay: v.value.delay,
                    kind,
                    loc,
                });
            }
            if let Some(spec) = &spec {
                for p in spec.inputs.iter().filter(|p| p.required) {
                    if !n.inputs.contains_key(p.name) {
                        self.err(
                            n.id.referenced,
                            format!(
                                "node `{}`: operator `{}` needs its input `{}` ({}) linked",
                                n.id.value, spec.name, p.name, p.kind
                            ),
                        );
                    }
                }
            }
            nodes[i].inputs = inputs;
        }

        for (i, msg) in super::process_errors(&nodes) {
            let loc = raw_nodes[i]
                .process
                .as_ref()
                .map_or(raw_nodes[i].id.referenced, |p| p.referenced);
            self.err(loc, msg);
        }
        let order = self.order(&nodes);
        if self.errors.is_empty() {
            Ok((robot, machines, nodes, order))
        } else {
            Err(Diagnostics(self.errors))
        }
    }

    fn machines(&mut self, raw: Option<Vec<RawMachine>>) -> Vec<Machine> {
        let Some(raw) = raw else {
            return vec![Machine {
                name: DEFAULT_MACHINE.into(),
                listen: vec![DEFAULT_LISTEN.into()],
                connect: Vec::new(),
                security: Security::Tls {
                    certs: None,
                    identity: None,
                },
            }];
        };
        let mut out: Vec<Machine> = Vec::new();
        for m in raw {
            if !is_key_safe(&m.name.value) {
                self.err(
                    m.name.referenced,
                    format!(
                        "machine name `{}`: use letters, digits, `_` and `-` only",
                        m.name.value
                    ),
                );
            }
            if out.iter().any(|o| o.name == m.name.value) {
                self.err(
                    m.name.referenced,
                    format!("duplicate machine `{}`", m.name.value),
                );
                continue;
            }
            let z = m.zenoh.unwrap_or_default();
            let insecure = z.insecure.as_ref().is_some_and(|i| i.value);
            if insecure {
                for (what, s) in [("certs", &z.certs), ("identity", &z.identity)] {
                    if let Some(s) = s {
                        self.err(
                            s.referenced,
                            format!("`{what}` on a machine set `insecure: true` (plain TCP presents no certificate)"),
                        );
                    }
                }
            }
            for e in z.listen.iter().chain(&z.connect) {
                if let Err(msg) = check_endpoint(&e.value, !insecure) {
                    self.err(e.referenced, msg);
                }
            }
            let security = if insecure {
                Security::Insecure
            } else {
                Security::Tls {
                    certs: z.certs.map(|c| self.base_dir.join(c.value)),
                    identity: z.identity.map(|i| i.value),
                }
            };
            out.push(Machine {
                name: m.name.value,
                listen: z.listen.into_iter().map(|s| s.value).collect(),
                connect: z.connect.into_iter().map(|s| s.value).collect(),
                security,
            });
        }
        out
    }

    fn node_machine(&mut self, n: &RawNode, machines: &[Machine]) -> MachineIndex {
        match &n.machine {
            Some(m) => match machines.iter().position(|x| x.name == m.value) {
                Some(i) => MachineIndex(i),
                None => {
                    let known: Vec<&str> = machines.iter().map(|m| m.name.as_str()).collect();
                    self.err(
                        m.referenced,
                        format!(
                            "node `{}`: machine `{}` is not declared (machines: {})",
                            n.id.value,
                            m.value,
                            known.join(", ")
                        ),
                    );
                    MachineIndex(0)
                }
            },
            None if machines.len() > 1 => {
                let known: Vec<&str> = machines.iter().map(|m| m.name.as_str()).collect();
                self.err(
                    n.id.referenced,
                    format!(
                        "node `{}`: say which machine it runs on (`machine:` one of {})",
                        n.id.value,
                        known.join(", ")
                    ),
                );
                MachineIndex(0)
            }
            None => MachineIndex(0),
        }
    }

    fn outputs(&mut self, n: &RawNode, kind: &NodeKind) -> Vec<Output> {
        let spec = match kind {
            NodeKind::Operator(o) => self.registry.spec(o).cloned(),
            NodeKind::Executable { .. } => None,
        };
        let Some(raw) = &n.outputs else {
            return match (&spec, kind) {
                (Some(spec), _) => spec
                    .outputs
                    .iter()
                    .map(|p| Output {
                        name: p.name.into(),
                        kind: p.kind,
                    })
                    .collect(),
                _ => Vec::new(),
            };
        };
        let loc = raw.referenced;
        let declared: Vec<(String, Option<String>)> = match &raw.value {
            RawOutputs::Names(v) => v.iter().map(|s| (s.clone(), None)).collect(),
            RawOutputs::Typed(v) => v
                .iter()
                .map(|(a, b)| (a.clone(), Some(b.clone())))
                .collect(),
        };
        let mut out: Vec<Output> = Vec::new();
        for (name, ty) in declared {
            if out.iter().any(|o| o.name == name) {
                self.err(
                    loc,
                    format!("node `{}`: output `{name}` declared twice", n.id.value),
                );
                continue;
            }
            let ty_kind = match &ty {
                Some(t) => match MsgKind::from_name(t) {
                    Some(k) => Some(k),
                    None => {
                        let known: Vec<&str> = MsgKind::ALL.iter().map(|k| k.name()).collect();
                        self.err(
                            loc,
                            format!(
                                "output `{name}`: unknown message type `{t}` (types: {})",
                                known.join(", ")
                            ),
                        );
                        continue;
                    }
                },
                None => None,
            };
            let kind = match (&spec, ty_kind) {
                (Some(spec), k) => match spec.output(&name) {
                    Some(p) => {
                        if let Some(k) = k.filter(|&k| k != p.kind) {
                            self.err(
                                loc,
                                format!(
                                    "output `{name}` of operator `{}` carries `{}`, not `{k}`",
                                    spec.name, p.kind
                                ),
                            );
                        }
                        p.kind
                    }
                    None => {
                        let known: Vec<&str> = spec.outputs.iter().map(|p| p.name).collect();
                        self.err(
                            loc,
                            format!(
                                "operator `{}` has no output `{name}` (its outputs: {})",
                                spec.name,
                                known.join(", ")
                            ),
                        );
                        continue;
                    }
                },
                (None, Some(k)) => k,
                (None, None) => {
                    if matches!(kind, NodeKind::Executable { .. }) {
                        self.err(loc, format!("output `{name}` of external node `{}` needs a type: write `outputs: {{ {name}: <type> }}`", n.id.value));
                    }
                    continue;
                }
            };
            out.push(Output { name, kind });
        }
        if let Some(spec) = &spec {
            for p in spec.outputs.iter().filter(|p| p.required) {
                if !out.iter().any(|o| o.name == p.name) {
                    self.err(
                        loc,
                        format!(
                            "node `{}`: operator `{}` always sends `{}`; declare it",
                            n.id.value, spec.name, p.name
                        ),
                    );
                }
            }
        }
        out
    }

    /// Kahn's algorithm over undelayed links, smallest declaration index first.
    fn order(&mut self, nodes: &[Node]) -> Vec<NodeIndex> {
        let n = nodes.len();
        let mut indeg = vec![0usize; n];
        let mut succ: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        for (to, node) in nodes.iter().enumerate() {
            for inp in node.inputs.iter().filter(|i| i.delay == 0) {
                if succ[inp.from.0].insert(to) {
                    indeg[to] += 1;
                }
            }
        }
        let mut ready: BinaryHeap<Reverse<usize>> =
            (0..n).filter(|&i| indeg[i] == 0).map(Reverse).collect();
        let mut order = Vec::with_capacity(n);
        while let Some(Reverse(i)) = ready.pop() {
            order.push(NodeIndex(i));
            for &j in &succ[i] {
                indeg[j] -= 1;
                if indeg[j] == 0 {
                    ready.push(Reverse(j));
                }
            }
        }
        if order.len() < n {
            self.report_cycle(nodes, &indeg);
        }
        order
    }

    fn report_cycle(&mut self, nodes: &[Node], indeg: &[usize]) {
        // Walk backwards along undelayed inputs among the nodes left over until one repeats.
        let Some(start) = (0..nodes.len()).find(|&i| indeg[i] > 0) else {
            return;
        };
        let mut path = vec![start];
        let mut cur = start;
        loop {
            let Some(inp) = nodes[cur]
                .inputs
                .iter()
                .find(|i| i.delay == 0 && indeg[i.from.0] > 0)
            else {
                return;
            };
            let prev = inp.from.0;
            if let Some(pos) = path.iter().position(|&p| p == prev) {
                let mut cycle: Vec<usize> = path[pos..].to_vec();
                cycle.reverse();
                // Start at the node declared first, so the message does not depend on the walk.
                if let Some(first) = cycle
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, n)| **n)
                    .map(|(i, _)| i)
                {
                    cycle.rotate_left(first);
                }
                let names: Vec<&str> = cycle
                    .iter()
                    .chain(cycle.first())
                    .map(|&i| nodes[i].id.as_str())
                    .collect();
                // Point at the input that closes the cycle.
                let closing = nodes[cur]
                    .inputs
                    .iter()
                    .find(|i| i.delay == 0 && i.from.0 == prev)
                    .map(|i| i.loc)
                    .unwrap_or(nodes[cur].loc);
                self.err(closing, format!("cycle without a declared delay: {}; give one of its inputs `{{ from: …, delay: 1 }}`", names.join(" → ")));
                return;
            }
            path.push(prev);
            cur = prev;
        }
    }
}
