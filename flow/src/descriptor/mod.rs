//! The dataflow descriptor: `dataflow.yml` parsed, then checked as a whole before anything starts.
//!
//! Two stages, as in a well-made CLI: raw serde structs that keep every value's position
//! ([`config::Spanned`]), then a validated [`Dataflow`] with resolved links, machines and a
//! topological order. Every refusal is a [`config::Diagnostic`] at the line and column of the
//! offending value; all of them are reported at once.
//!
//! ```yaml
//! robot: forklift-1                  # namespaces every zenoh key: forkflow/<robot>/<node>/<output>
//! machines:                          # optional; default: one machine `local` on loopback
//!   - name: robot
//!     zenoh: { listen: [tls/127.0.0.1:7457] }
//! nodes:
//!   - id: lidar
//!     operator: lidar                # a built-in operator (see `forkflow operators`)
//!     machine: robot                 # optional when there is one machine
//!     params: { clear_range_m: 10 }  # the operator's own parameters
//!     inputs:
//!       scan: bridge/scan            # input: <node>/<output>
//!       odom: { from: bridge/odom, delay: 1 }   # delivered one tick later: breaks a cycle
//!     outputs: [points]              # optional for built-ins: default all of its outputs
//!     restart: on-failure            # never (default) | on-failure | { on-failure: N }
//!     process: stack                 # optional: share one process (one thread) with the other
//!                                    # nodes of this machine that name it
//!   - id: logger
//!     executable: ./my_logger        # an external program (docs/operators.md)
//!     args: [--verbose]
//!     inputs: { points: lidar/points }
//!     outputs: { }                   # an external node's outputs need types: { name: kind }
//! ```
//!
//! The file as written is `raw.rs`; the whole-file check, `validate.rs`; the command line's
//! changes, [`Overrides`] (`overrides.rs`); the graph in words and as Mermaid, `render.rs`.

use std::fmt;
use std::path::{Path, PathBuf};

use config::{Diagnostic, Diagnostics, Location, Seg, Source};
use msgs::MsgKind;
use serde::de::{self, DeserializeOwned, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};

use crate::registry::Registry;

/// The machine used when a dataflow file declares none.
pub const DEFAULT_MACHINE: &str = "local";
/// The robot id used when a dataflow file names none.
pub const DEFAULT_ROBOT: &str = "forklift";
/// The zenoh endpoint of the default machine: loopback only, mutual TLS.
pub const DEFAULT_LISTEN: &str = "tls/127.0.0.1:7457";

mod overrides;
mod raw;
mod render;
mod validate;

pub use overrides::Overrides;
use raw::RawDataflow;
use validate::{Validator, check_endpoint};

/// What the supervisor does when a node's process fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Restart {
    /// Leave it stopped (the bridge's watchdog keeps the forklift stopped).
    #[default]
    Never,
    /// Restart it, at most `max` times.
    OnFailure {
        /// Restarts allowed.
        max: u32,
    },
}

/// Restarts allowed by a bare `restart: on-failure`.
pub const DEFAULT_MAX_RESTARTS: u32 = 3;

impl<'de> Deserialize<'de> for Restart {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Restart;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("`never`, `on-failure` or `{ on-failure: <max restarts> }`")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Restart, E> {
                match v {
                    "never" => Ok(Restart::Never),
                    "on-failure" => Ok(Restart::OnFailure {
                        max: DEFAULT_MAX_RESTARTS,
                    }),
                    other => Err(de::Error::unknown_variant(other, &["never", "on-failure"])),
                }
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Restart, A::Error> {
                let k = map
                    .next_key::<String>()?
                    .ok_or_else(|| de::Error::missing_field("on-failure"))?;
                if k != "on-failure" {
                    return Err(de::Error::unknown_field(&k, &["on-failure"]));
                }
                let max = map.next_value::<u32>()?;
                if let Some(k) = map.next_key::<String>()? {
                    return Err(de::Error::unknown_field(&k, &["on-failure"]));
                }
                Ok(Restart::OnFailure { max })
            }
        }
        d.deserialize_any(V)
    }
}

// ---------------------------------------------------------------------------------------------
// Validated.

/// Index of a node in [`Dataflow::nodes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeIndex(pub usize);

/// Index of a machine in [`Dataflow::machines`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MachineIndex(pub usize);

/// A machine of the graph and how zenoh reaches it.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    /// Its name.
    pub name: String,
    /// zenoh endpoints to listen on (e.g. `tls/127.0.0.1:7457`).
    pub listen: Vec<String>,
    /// zenoh endpoints of other machines to connect to.
    pub connect: Vec<String>,
    /// How its zenoh links are secured.
    pub security: Security,
}

/// How a machine's zenoh links are secured.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// Mutual TLS (the default): every link presents a certificate of one CA and takes only
    /// such certificates.
    Tls {
        /// The certificate directory (`forkflow certs init`), resolved against the dataflow
        /// file's folder; [`None`]: the development CA.
        certs: Option<std::path::PathBuf>,
        /// The certificate the machine presents; [`None`]: `<robot>.<machine>`.
        identity: Option<String>,
    },
    /// Plain TCP, asked for with `insecure: true`: anyone who reaches the machine's router can
    /// read and steer it.
    Insecure,
}

impl Machine {
    /// The name of the certificate the machine presents (the robot id may change with
    /// `--robot`, and so the default).
    pub fn identity(&self, robot: &str) -> Option<String> {
        match &self.security {
            Security::Tls { identity, .. } => Some(
                identity
                    .clone()
                    .unwrap_or_else(|| format!("{robot}.{}", self.name)),
            ),
            Security::Insecure => None,
        }
    }
}

/// What runs a node.
#[derive(Debug, Clone, PartialEq)]
pub enum NodeKind {
    /// A built-in operator, by name.
    Operator(String),
    /// An external program, and its arguments.
    Executable {
        /// The program, relative to the dataflow file's folder unless absolute.
        path: String,
        /// Its arguments.
        args: Vec<String>,
    },
}

/// One output of a node.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// Its name.
    pub name: String,
    /// The message type it carries.
    pub kind: MsgKind,
}

/// One linked input of a node.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// The input's name.
    pub name: String,
    /// The node it comes from.
    pub from: NodeIndex,
    /// The output of that node (index in its `outputs`).
    pub output: usize,
    /// Ticks of delay (0: same tick); a cycle needs at least one delayed link.
    pub delay: u32,
    /// The message type.
    pub kind: MsgKind,
    loc: Location,
}

/// A node of the validated graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    id: String,
    /// What runs it.
    pub kind: NodeKind,
    /// Where it runs.
    pub machine: MachineIndex,
    /// Its linked inputs, sorted by name.
    pub inputs: Vec<Input>,
    /// Its outputs, in declaration order.
    pub outputs: Vec<Output>,
    /// What happens when it fails.
    pub restart: Restart,
    /// The process it shares with other nodes of its machine (`process: NAME`), or [`None`]:
    /// a process of its own. See [`Dataflow::processes_on`].
    pub process: Option<String>,
    /// Its parameters as written (for external programs, passed as JSON).
    pub params: Option<serde_json::Value>,
    raw_index: usize,
    loc: Location,
    params_loc: Option<Location>,
    /// Some parameters were set from the command line ([`Overrides`]): `params` holds them all.
    overridden: bool,
}

impl Node {
    /// The node's id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The operator's name, if a built-in.
    pub fn operator(&self) -> Option<&str> {
        match &self.kind {
            NodeKind::Operator(o) => Some(o),
            NodeKind::Executable { .. } => None,
        }
    }

    /// The index of the output called `name`.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|o| o.name == name)
    }
}

/// One process of a machine: the nodes it runs, one after another on one thread
/// ([`Dataflow::processes_on`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Process {
    /// Its name: the `process:` its nodes share, or the id of the one node it runs.
    pub name: String,
    /// Its nodes, in the graph's order.
    pub nodes: Vec<NodeIndex>,
}

impl Process {
    /// Whether it runs nodes that named it (`process: NAME`), rather than one node of its own.
    pub fn is_shared(&self, df: &Dataflow) -> bool {
        self.nodes
            .first()
            .is_some_and(|&i| df.node(i).process.is_some())
    }

    /// What the supervisor does when it fails: its nodes fail together, so it restarts only if
    /// every one of them may be restarted, and at most as often as the strictest allows.
    pub fn restart(&self, df: &Dataflow) -> Restart {
        self.nodes
            .iter()
            .map(|&i| df.node(i).restart)
            .reduce(|a, b| match (a, b) {
                (Restart::OnFailure { max: x }, Restart::OnFailure { max: y }) => {
                    Restart::OnFailure { max: x.min(y) }
                }
                _ => Restart::Never,
            })
            .unwrap_or_default()
    }
}

/// What is wrong with the nodes' `process:` names: (node, message) for each refusal. A shared
/// process holds built-in operators, and its name is no other node's id (a process is named like
/// the node it runs when it runs one). A process is a machine's: nodes of two machines that name
/// the same one run in one process on each.
fn process_errors(nodes: &[Node]) -> Vec<(usize, String)> {
    let mut errors = Vec::new();
    for (i, n) in nodes.iter().enumerate() {
        let Some(p) = n.process.as_deref() else {
            continue;
        };
        if !is_key_safe(p) {
            errors.push((
                i,
                format!("process name `{p}`: use letters, digits, `_` and `-` only"),
            ));
            continue;
        }
        if n.operator().is_none() {
            errors.push((
                i,
                format!(
                    "node `{}`: an external program runs as a process of its own; drop `process:`",
                    n.id
                ),
            ));
            continue;
        }
        if let Some(other) = nodes
            .iter()
            .find(|o| o.id == p && o.process.as_deref() != Some(p))
        {
            errors.push((
                i,
                format!(
                    "process `{p}`: node `{}` has that id and is not in it; name the process otherwise",
                    other.id
                ),
            ));
        }
    }
    errors
}

/// A validated dataflow graph.
#[derive(Debug, Clone)]
pub struct Dataflow {
    source: Source,
    base_dir: PathBuf,
    robot: String,
    machines: Vec<Machine>,
    nodes: Vec<Node>,
    order: Vec<NodeIndex>,
}

/// Whether `s` may be a robot or node id: letters, digits, `_` and `-` (it is part of zenoh keys).
pub fn is_key_safe(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

impl Dataflow {
    /// Reads, parses and validates a dataflow file against the operators of `registry`.
    pub fn load(path: &Path, registry: &Registry) -> Result<Dataflow, Diagnostics> {
        let source = Source::read(path)?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_source(source, base, registry)
    }

    /// Parses and validates a dataflow held in memory; relative paths resolve against `base_dir`.
    pub fn from_source(
        source: Source,
        base_dir: PathBuf,
        registry: &Registry,
    ) -> Result<Dataflow, Diagnostics> {
        let raw: RawDataflow = source.parse()?;
        Validator {
            src: &source,
            base_dir: &base_dir,
            registry,
            errors: Vec::new(),
        }
        .run(raw)
        .map(|(robot, machines, nodes, order)| Dataflow {
            source: source.clone(),
            base_dir,
            robot,
            machines,
            nodes,
            order,
        })
    }

    /// The robot id: the namespace of every zenoh key of this graph.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The machines.
    pub fn machines(&self) -> &[Machine] {
        &self.machines
    }

    /// The nodes, in declaration order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// A node.
    pub fn node(&self, i: NodeIndex) -> &Node {
        &self.nodes[i.0]
    }

    /// The node called `id`.
    pub fn find(&self, id: &str) -> Option<NodeIndex> {
        self.nodes.iter().position(|n| n.id == id).map(NodeIndex)
    }

    /// The machine called `name`.
    pub fn find_machine(&self, name: &str) -> Option<MachineIndex> {
        self.machines
            .iter()
            .position(|m| m.name == name)
            .map(MachineIndex)
    }

    /// Applies changes given on the command line: the robot id, node parameters, the processes
    /// nodes run in, and the endpoints of the graph's only machine. Refused (nothing changed) when an id is not
    /// key-safe, a node does not exist, a node is an external program, or an endpoint is
    /// malformed.
    pub fn apply(&mut self, o: &Overrides) -> Result<(), String> {
        let mut next = self.clone();
        if let Some(r) = &o.robot {
            if !is_key_safe(r) {
                return Err(format!(
                    "--robot `{r}`: use letters, digits, `_` and `-` only (it is part of zenoh keys)"
                ));
            }
            next.robot = r.clone();
        }
        for (id, key, value) in &o.sets {
            let Some(i) = next.find(id) else {
                let known: Vec<&str> = next.nodes.iter().map(|n| n.id.as_str()).collect();
                return Err(format!(
                    "--set {id}.{key}: no node `{id}` (nodes: {})",
                    known.join(", ")
                ));
            };
            let node = &mut next.nodes[i.0];
            let params = node
                .params
                .get_or_insert_with(|| serde_json::Value::Object(Default::default()));
            let Some(map) = params.as_object_mut() else {
                return Err(format!(
                    "--set {id}.{key}: node `{id}`'s params are not a map"
                ));
            };
            map.insert(key.clone(), value.clone());
            node.overridden = true;
        }
        for (id, process) in &o.processes {
            let all = id == "*";
            if !all && next.find(id).is_none() {
                let known: Vec<&str> = next.nodes.iter().map(|n| n.id.as_str()).collect();
                return Err(format!(
                    "--process {id}={process}: no node `{id}` (nodes: {}, or `*` for every built-in one)",
                    known.join(", ")
                ));
            }
            for n in next.nodes.iter_mut() {
                if n.id == *id || (all && n.operator().is_some()) {
                    n.process = Some(process.clone());
                }
            }
        }
        if let Some((_, msg)) = process_errors(&next.nodes).into_iter().next() {
            return Err(format!("--process: {msg}"));
        }
        if !o.listen.is_empty() || !o.connect.is_empty() {
            if next.machines.len() != 1 {
                return Err(format!(
                    "--listen / --connect: the graph has {} machines; they apply to a graph of one",
                    next.machines.len()
                ));
            }
            let tls = next.machines[0].security != Security::Insecure;
            for e in o.listen.iter().chain(&o.connect) {
                check_endpoint(e, tls)?;
            }
            let m = &mut next.machines[0];
            if !o.listen.is_empty() {
                m.listen = o.listen.clone();
            }
            m.connect.extend(o.connect.iter().cloned());
        }
        *self = next;
        Ok(())
    }

    /// Nodes in dependency order (delayed links ignored); ties keep declaration order.
    pub fn order(&self) -> &[NodeIndex] {
        &self.order
    }

    /// The file the graph came from.
    pub fn source(&self) -> &Source {
        &self.source
    }

    /// Every link: (from node, output index) → (to node, input index).
    pub fn links(&self) -> impl Iterator<Item = (NodeIndex, &Input)> + '_ {
        self.nodes
            .iter()
            .enumerate()
            .flat_map(|(i, n)| n.inputs.iter().map(move |inp| (NodeIndex(i), inp)))
    }

    /// The parameters of node `i` parsed as `P`; errors point into the dataflow file.
    pub fn params<P: DeserializeOwned>(&self, i: NodeIndex) -> Result<P, Diagnostic> {
        let node = &self.nodes[i.0];
        if node.overridden {
            let value = node.params.clone().unwrap_or_else(|| serde_json::json!({}));
            return serde_json::from_value(value).map_err(|e| {
                self.error_at_node(i, format!("node `{}`: params (with --set): {e}", node.id))
            });
        }
        let path = [
            Seg::Key("nodes"),
            Seg::Index(node.raw_index),
            Seg::Key("params"),
        ];
        match self.source.parse_at::<P>(&path)? {
            Some(p) => Ok(p),
            None => config::from_empty::<P>()
                .map_err(|e| self.error_at_node(i, format!("node `{}`: params: {e}", node.id))),
        }
    }

    /// A diagnostic located at node `i`'s `params:` if it has them, else at its id.
    pub fn error_at_node(&self, i: NodeIndex, message: impl Into<String>) -> Diagnostic {
        let node = &self.nodes[i.0];
        self.source
            .error_at(node.params_loc.unwrap_or(node.loc), message)
    }

    /// `p` resolved against the dataflow file's folder (absolute paths unchanged).
    pub fn resolve_path(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// The processes that run machine `m`'s nodes: one per `process:` name its nodes share, and
    /// one for each other node; in the graph's order of their first node.
    pub fn processes_on(&self, m: MachineIndex) -> Vec<Process> {
        let mut out: Vec<Process> = Vec::new();
        for i in self.nodes_on(m) {
            let node = &self.nodes[i.0];
            match &node.process {
                Some(p) => match out.iter_mut().find(|x| &x.name == p && x.is_shared(self)) {
                    Some(x) => x.nodes.push(i),
                    None => out.push(Process {
                        name: p.clone(),
                        nodes: vec![i],
                    }),
                },
                None => out.push(Process {
                    name: node.id.clone(),
                    nodes: vec![i],
                }),
            }
        }
        out
    }

    /// The process that runs node `i` ([`Dataflow::processes_on`]).
    pub fn process_of(&self, i: NodeIndex) -> Process {
        self.processes_on(self.nodes[i.0].machine)
            .into_iter()
            .find(|p| p.nodes.contains(&i))
            .unwrap_or_else(|| Process {
                name: self.nodes[i.0].id.clone(),
                nodes: vec![i],
            })
    }

    /// The nodes placed on machine `m`.
    pub fn nodes_on(&self, m: MachineIndex) -> impl Iterator<Item = NodeIndex> + '_ {
        self.order
            .iter()
            .copied()
            .filter(move |&i| self.nodes[i.0].machine == m)
    }
}
