//! A validated graph in words and as a Mermaid flowchart.

use super::{Dataflow, NodeKind};

impl Dataflow {
    /// One node's box in a Mermaid chart: its id over its operator or program.
    fn mermaid_box(&self, prefix: &str, n: &super::Node, indent: &str) -> String {
        let what = match &n.kind {
            NodeKind::Operator(o) => o.clone(),
            NodeKind::Executable { path, .. } => format!("exec {path}"),
        };
        format!(
            "{indent}{}[\"{}<br/><small>{}</small>\"]\n",
            Self::mermaid_node(prefix, &n.id),
            n.id,
            what
        )
    }

    /// The graph as a Mermaid flowchart (one subgraph per machine, and in it one per shared
    /// process; delayed links dotted).
    pub fn to_mermaid(&self) -> String {
        String::from("flowchart LR\n") + &self.mermaid_body("")
    }

    /// The Mermaid id of node `id` in a chart drawn with [`Dataflow::mermaid_body`] and `prefix`.
    pub fn mermaid_node(prefix: &str, id: &str) -> String {
        mermaid_id(&format!("{prefix}{id}"))
    }

    /// The machines, nodes and links of [`Dataflow::to_mermaid`] without the chart's first line,
    /// every id prefixed by `prefix` (several graphs in one chart: a fleet's forklifts); with a
    /// prefix, each machine's title names the robot.
    pub fn mermaid_body(&self, prefix: &str) -> String {
        let mut s = String::new();
        for (mi, m) in self.machines.iter().enumerate() {
            let title = if prefix.is_empty() {
                format!("machine: {}", m.name)
            } else {
                format!("{}: machine {}", self.robot, m.name)
            };
            s += &format!(
                "  subgraph {}[\"{title}\"]\n",
                mermaid_id(&format!("{prefix}m_{}", m.name)),
            );
            // Nodes that share a process are drawn inside it.
            let procs = self.processes_on(super::MachineIndex(mi));
            for n in self.nodes.iter().filter(|n| n.machine.0 == mi) {
                if n.process.is_none() {
                    s += &self.mermaid_box(prefix, n, "    ");
                }
            }
            for p in procs.iter().filter(|p| p.is_shared(self)) {
                s += &format!(
                    "    subgraph {}[\"process: {}\"]\n",
                    mermaid_id(&format!("{prefix}p_{}_{}", m.name, p.name)),
                    p.name
                );
                for &i in &p.nodes {
                    s += &self.mermaid_box(prefix, &self.nodes[i.0], "      ");
                }
                s += "    end\n";
            }
            s += "  end\n";
        }
        for (to, inp) in self.links() {
            let from = &self.nodes[inp.from.0];
            let out = &from.outputs[inp.output].name;
            let to = &self.nodes[to.0];
            let label = if out == &inp.name {
                format!("{out}: {}", inp.kind)
            } else {
                format!("{out} → {}: {}", inp.name, inp.kind)
            };
            let arrow = if inp.delay > 0 { "-.->" } else { "-->" };
            let label = if inp.delay > 0 {
                format!("{label} (delay {})", inp.delay)
            } else {
                label
            };
            s += &format!(
                "  {} {arrow}|\"{label}\"| {}\n",
                Self::mermaid_node(prefix, &from.id),
                Self::mermaid_node(prefix, &to.id)
            );
        }
        s
    }

    /// A plain-text summary: nodes with their machine and operator, then links.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "robot `{}`: {} node(s) on {} machine(s)\n",
            self.robot,
            self.nodes.len(),
            self.machines.len()
        );
        for &i in &self.order {
            let n = &self.nodes[i.0];
            let what = match &n.kind {
                NodeKind::Operator(o) => format!("operator {o}"),
                NodeKind::Executable { path, .. } => format!("executable {path}"),
            };
            let outs: Vec<String> = n
                .outputs
                .iter()
                .map(|o| format!("{}:{}", o.name, o.kind))
                .collect();
            s += &format!(
                "  {:<12} on {:<10} {:<26} out [{}]\n",
                n.id,
                self.machines[n.machine.0].name,
                what,
                outs.join(", ")
            );
        }
        for (mi, m) in self.machines.iter().enumerate() {
            let procs = self.processes_on(super::MachineIndex(mi));
            let shared: Vec<String> = procs
                .iter()
                .filter(|p| p.is_shared(self))
                .map(|p| {
                    let ids: Vec<&str> = p.nodes.iter().map(|&i| self.nodes[i.0].id()).collect();
                    format!("{} [{}]", p.name, ids.join(", "))
                })
                .collect();
            if !shared.is_empty() {
                s += &format!(
                    "processes on {}: {} ({} shared: {}; each other node its own)\n",
                    m.name,
                    procs.len(),
                    shared.len(),
                    shared.join(", ")
                );
            }
        }
        s += "links:\n";
        for (to, inp) in self.links() {
            let from = &self.nodes[inp.from.0];
            let delay = if inp.delay > 0 {
                format!("  (delay {})", inp.delay)
            } else {
                String::new()
            };
            s += &format!(
                "  {}/{} -> {}/{}  [{}]{delay}\n",
                from.id, from.outputs[inp.output].name, self.nodes[to.0].id, inp.name, inp.kind
            );
        }
        s
    }
}

fn mermaid_id(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}
