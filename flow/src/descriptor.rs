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
//!     zenoh: { listen: [tcp/127.0.0.1:7447] }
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
//!   - id: logger
//!     executable: ./my_logger        # an external program (docs/operators.md)
//!     args: [--verbose]
//!     inputs: { points: lidar/points }
//!     outputs: { }                   # an external node's outputs need types: { name: kind }
//! ```

use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};

use config::{Diagnostic, Diagnostics, Location, Seg, Source, Spanned};
use msgs::MsgKind;
use serde::de::{self, DeserializeOwned, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

use crate::registry::Registry;

/// The machine used when a dataflow file declares none.
pub const DEFAULT_MACHINE: &str = "local";
/// The robot id used when a dataflow file names none.
pub const DEFAULT_ROBOT: &str = "forklift";
/// The zenoh endpoint of the default machine: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

// ---------------------------------------------------------------------------------------------
// Raw: what the file says, with positions.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDataflow {
    #[serde(default)]
    robot: Option<Spanned<String>>,
    #[serde(default)]
    machines: Option<Vec<RawMachine>>,
    nodes: Spanned<Vec<RawNode>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMachine {
    name: Spanned<String>,
    #[serde(default)]
    zenoh: Option<RawZenoh>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawZenoh {
    #[serde(default)]
    listen: Vec<Spanned<String>>,
    #[serde(default)]
    connect: Vec<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNode {
    id: Spanned<String>,
    #[serde(default)]
    operator: Option<Spanned<String>>,
    #[serde(default)]
    executable: Option<Spanned<String>>,
    #[serde(default)]
    args: Vec<String>,
    #[serde(default)]
    machine: Option<Spanned<String>>,
    #[serde(default)]
    params: Option<Spanned<serde_json::Value>>,
    #[serde(default)]
    inputs: BTreeMap<String, Spanned<RawInput>>,
    #[serde(default)]
    outputs: Option<Spanned<RawOutputs>>,
    #[serde(default)]
    restart: Option<Spanned<Restart>>,
}

#[derive(Debug)]
struct RawInput {
    from: String,
    delay: u32,
}

impl<'de> Deserialize<'de> for RawInput {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawInput;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("`<node>/<output>` or `{ from: <node>/<output>, delay: <ticks> }`")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawInput, E> {
                Ok(RawInput {
                    from: v.to_string(),
                    delay: 0,
                })
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawInput, A::Error> {
                let (mut from, mut delay) = (None, 0);
                while let Some(k) = map.next_key::<String>()? {
                    match k.as_str() {
                        "from" => from = Some(map.next_value::<String>()?),
                        "delay" => delay = map.next_value::<u32>()?,
                        other => return Err(de::Error::unknown_field(other, &["from", "delay"])),
                    }
                }
                let from = from.ok_or_else(|| de::Error::missing_field("from"))?;
                Ok(RawInput { from, delay })
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug)]
enum RawOutputs {
    Names(Vec<String>),
    Typed(Vec<(String, String)>),
}

impl<'de> Deserialize<'de> for RawOutputs {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawOutputs;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a list of output names, or a mapping `name: message type`")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawOutputs, A::Error> {
                let mut v = Vec::new();
                while let Some(s) = seq.next_element::<String>()? {
                    v.push(s);
                }
                Ok(RawOutputs::Names(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawOutputs, A::Error> {
                let mut v = Vec::new();
                while let Some((k, t)) = map.next_entry::<String, String>()? {
                    v.push((k, t));
                }
                Ok(RawOutputs::Typed(v))
            }
            fn visit_unit<E: de::Error>(self) -> Result<RawOutputs, E> {
                Ok(RawOutputs::Names(Vec::new()))
            }
        }
        d.deserialize_any(V)
    }
}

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
    /// zenoh endpoints to listen on (e.g. `tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// zenoh endpoints of other machines to connect to.
    pub connect: Vec<String>,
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

/// Changes to a dataflow given on the command line (`forkflow run FILE --robot ID --set
/// NODE.KEY=VALUE --listen EP --connect EP`): one graph file serves several forklifts, each run
/// with its own id, parameters and router endpoint. `forkflow run` hands the same to every node
/// it starts ([`Overrides::to_args`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// The robot id in place of the file's.
    pub robot: Option<String>,
    /// Node parameters set: (node id, key, value).
    pub sets: Vec<(String, String, serde_json::Value)>,
    /// The machine's listen endpoints in place of the file's.
    pub listen: Vec<String>,
    /// Endpoints the machine connects to as well as the file's.
    pub connect: Vec<String>,
}

impl Overrides {
    /// Parses `NODE.KEY=VALUE`; VALUE is read as JSON when it is JSON (a number, `true`, a
    /// list…), else taken as a string.
    pub fn parse_set(s: &str) -> Result<(String, String, serde_json::Value), String> {
        let Some((path, value)) = s.split_once('=') else {
            return Err(format!("--set `{s}`: expected NODE.KEY=VALUE"));
        };
        let Some((node, key)) = path.split_once('.') else {
            return Err(format!("--set `{s}`: expected NODE.KEY=VALUE"));
        };
        if !is_key_safe(node) || key.is_empty() {
            return Err(format!("--set `{s}`: expected NODE.KEY=VALUE"));
        }
        let value = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        Ok((node.to_string(), key.to_string(), value))
    }

    /// Nothing to change.
    pub fn is_empty(&self) -> bool {
        self == &Self::default()
    }

    /// The same overrides as command-line arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(r) = &self.robot {
            a.extend(["--robot".to_string(), r.clone()]);
        }
        for (n, k, v) in &self.sets {
            // A string goes bare unless it would read back as something else (`"7"`, `"true"`).
            let v = match v {
                serde_json::Value::String(s)
                    if serde_json::from_str::<serde_json::Value>(s).is_err() =>
                {
                    s.clone()
                }
                v => v.to_string(),
            };
            a.extend(["--set".to_string(), format!("{n}.{k}={v}")]);
        }
        for e in &self.listen {
            a.extend(["--listen".to_string(), e.clone()]);
        }
        for e in &self.connect {
            a.extend(["--connect".to_string(), e.clone()]);
        }
        a
    }

    /// [`Overrides::to_args`] read back (a recorded run's overrides): `--robot R`, `--set
    /// NODE.KEY=VALUE`, `--listen E` and `--connect E`, each flag followed by its value (also as
    /// `--flag=value`); anything else is an error that names it.
    pub fn from_args(args: &[String]) -> Result<Self, String> {
        let mut o = Overrides::default();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let (flag, inline) = match a.split_once('=') {
                Some((f, v)) if f.starts_with("--") => (f, Some(v.to_string())),
                _ => (a.as_str(), None),
            };
            let mut value = || -> Result<String, String> {
                match &inline {
                    Some(v) => Ok(v.clone()),
                    None => it
                        .next()
                        .cloned()
                        .ok_or(format!("`{flag}` without its value")),
                }
            };
            match flag {
                "--robot" => o.robot = Some(value()?),
                "--set" => o.sets.push(Overrides::parse_set(&value()?)?),
                "--listen" => o.listen.push(value()?),
                "--connect" => o.connect.push(value()?),
                other => return Err(format!("unexpected argument `{other}`")),
            }
        }
        Ok(o)
    }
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

fn check_endpoint(s: &str) -> Result<(), String> {
    let Some((proto, addr)) = s.split_once('/') else {
        return Err(format!(
            "endpoint `{s}`: expected `<protocol>/<host>:<port>`, e.g. tcp/127.0.0.1:7447"
        ));
    };
    if !matches!(proto, "tcp" | "udp" | "quic" | "tls" | "unixsock-stream") {
        return Err(format!(
            "endpoint `{s}`: unknown protocol `{proto}` (tcp, udp, quic, tls, unixsock-stream)"
        ));
    }
    if proto != "unixsock-stream" {
        let port = addr.rsplit_once(':').map(|(_, p)| p);
        if port.and_then(|p| p.parse::<u16>().ok()).is_none() {
            return Err(format!(
                "endpoint `{s}`: expected `<host>:<port>` after `{proto}/`"
            ));
        }
    }
    Ok(())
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

    /// Applies changes given on the command line: the robot id, node parameters, and the
    /// endpoints of the graph's only machine. Refused (nothing changed) when an id is not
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
        if !o.listen.is_empty() || !o.connect.is_empty() {
            if next.machines.len() != 1 {
                return Err(format!(
                    "--listen / --connect: the graph has {} machines; they apply to a graph of one",
                    next.machines.len()
                ));
            }
            for e in o.listen.iter().chain(&o.connect) {
                check_endpoint(e)?;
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

    /// The nodes placed on machine `m`.
    pub fn nodes_on(&self, m: MachineIndex) -> impl Iterator<Item = NodeIndex> + '_ {
        self.order
            .iter()
            .copied()
            .filter(move |&i| self.nodes[i.0].machine == m)
    }

    /// The graph as a Mermaid flowchart (one subgraph per machine; delayed links dotted).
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
            for n in self.nodes.iter().filter(|n| n.machine.0 == mi) {
                let what = match &n.kind {
                    NodeKind::Operator(o) => o.clone(),
                    NodeKind::Executable { path, .. } => format!("exec {path}"),
                };
                s += &format!(
                    "    {}[\"{}<br/><small>{}</small>\"]\n",
                    Self::mermaid_node(prefix, &n.id),
                    n.id,
                    what
                );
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

type Validated = (String, Vec<Machine>, Vec<Node>, Vec<NodeIndex>);

struct Validator<'a> {
    src: &'a Source,
    registry: &'a Registry,
    errors: Vec<Diagnostic>,
}

impl Validator<'_> {
    fn err(&mut self, loc: Location, msg: impl Into<String>) {
        self.errors.push(self.src.error_at(loc, msg));
    }

    fn run(mut self, raw: RawDataflow) -> Result<Validated, Diagnostics> {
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
            for e in z.listen.iter().chain(&z.connect) {
                if let Err(msg) = check_endpoint(&e.value) {
                    self.err(e.referenced, msg);
                }
            }
            out.push(Machine {
                name: m.name.value,
                listen: z.listen.into_iter().map(|s| s.value).collect(),
                connect: z.connect.into_iter().map(|s| s.value).collect(),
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
