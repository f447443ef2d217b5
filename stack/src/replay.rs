//! The replay executor: a recording played back into the in-process stack in place of its
//! bridge, and what the stack sends compared with what it sent, bit for bit (`forkflow replay`).
//!
//! A `forkflow run --record` recording holds each node's trace: every operator but the bridge is
//! rebuilt and driven with its own calls, in the file's order ([`ReplayResult::mode`] `traced`).
//! A recording without traces (`forkflow record`, `forkflow sim --record`) is replayed in
//! lockstep: the bridge's recorded outputs, tick by tick, into the in-process executor.

use std::path::Path;

use flow::{
    Binding, Dataflow, Diagnostics, Finish, In, InProcess, OpError, Operator, Out, Outcome, Outputs,
};
use msgs::{Msg, MsgRef};
use runtime::recording::{RUN_METADATA, Recorded, read_recording};
use runtime::watch::split_key;

/// Why a replay could not be made or did not finish.
#[derive(Debug)]
pub enum ReplayError {
    /// The graph does not validate (located diagnostics).
    Graph(Diagnostics),
    /// The recording or the request is wrong (the message says where).
    BadInput(String),
    /// The replayed stack failed or did not end.
    Failed(String),
}

impl From<Diagnostics> for ReplayError {
    fn from(d: Diagnostics) -> Self {
        ReplayError::Graph(d)
    }
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplayError::Graph(d) => write!(f, "{d}"),
            ReplayError::BadInput(e) | ReplayError::Failed(e) => write!(f, "{e}"),
        }
    }
}

/// In place of the bridge: each tick sends the recorded outputs of the next recorded stamp (what
/// the stack sends back is seen by the replay's observer, not here).
struct ReplayBridge {
    ticks: Vec<Vec<(Out, Msg)>>,
    next: usize,
}

impl Operator for ReplayBridge {
    fn on_input(&mut self, _: In, _: MsgRef<'_>, _: &mut Outputs) -> Result<(), OpError> {
        Ok(())
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        match self.ticks.get(self.next) {
            Some(msgs) => {
                for (port, m) in msgs {
                    out.send(*port, m.clone());
                }
            }
            // Two ticks more for the last command to come back (its link is delayed one tick).
            None if self.next >= self.ticks.len() + 2 => out.finish(Finish {
                success: true,
                reason: format!("replayed {} ticks", self.ticks.len()),
                report: None,
            }),
            None => {}
        }
        self.next += 1;
        Ok(())
    }
}

/// What a replay found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReplayResult {
    /// The robot.
    pub robot: String,
    /// `traced`: a `forkflow run --record` recording, each operator driven by its own trace;
    /// `lockstep`: the bridge's recorded outputs fed to the in-process executor, tick by tick.
    pub mode: &'static str,
    /// Ticks replayed (traced: the command node's ticks; lockstep: distinct stamps of the
    /// bridge's outputs).
    pub ticks: usize,
    /// Commands in the recording.
    pub recorded: usize,
    /// Commands the replayed stack produced.
    pub replayed: usize,
    /// Recorded commands the replay reproduced bit for bit (same stamp, same encoding).
    pub identical: usize,
    /// Recorded commands the replay reproduced within [`CLOSE_MPS`] and [`CLOSE_RPS`] (same
    /// stamp): what a lockstep replay of a recording taken from the taps can promise, since the
    /// live run's stages answered on the wall clock's time (traced: the identical ones).
    pub close: usize,
    /// The first recorded command that was not reproduced: its stamp (s), recorded and replayed
    /// (traced: the first output of any node that was not).
    pub first_difference: Option<serde_json::Value>,
    /// Traced: every replayed node's figures.
    pub nodes: Vec<NodeReplay>,
    /// Traced: inputs fed what the replayed stack sent (the recording held them by reference).
    pub fed_replayed: usize,
    /// Traced: inputs fed as recorded (the bridge's outputs, inputs from another machine).
    pub fed_recorded: usize,
}

/// How far a replayed command's speed may be from the recorded one and count as reproduced
/// ([`ReplayResult::close`]), m/s.
pub const CLOSE_MPS: f64 = 0.05;
/// The same for its yaw rate, rad/s.
pub const CLOSE_RPS: f64 = 0.1;

/// One node of a traced replay.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NodeReplay {
    /// The node.
    pub node: String,
    /// Trace events it was driven with.
    pub events: usize,
    /// Times its operator was built (1, plus its restarts).
    pub starts: usize,
    /// Its outputs in the recording.
    pub recorded: usize,
    /// Its outputs in the replay.
    pub replayed: usize,
    /// Recorded outputs reproduced bit for bit, in order on each output.
    pub identical: usize,
    /// Errors its operator returned (each ended that operator, as it ended the live process).
    pub errors: usize,
    /// Outputs the replay sent in a life that was killed, after the last one its trace holds
    /// (not compared: the live process died before writing them).
    pub lost: usize,
}

impl NodeReplay {
    /// Every recorded output reproduced, and nothing more.
    pub fn exact(&self) -> bool {
        self.identical == self.recorded && self.replayed == self.recorded
    }
}

/// Replays `recording` through the graph `dataflow` (default: the one the recording names, else
/// `dataflow.yml`), its node `bridge` replaced by the recording. Only passive operators are built
/// unless `allow_active`: a node whose operator opens a session, a socket or a bus
/// ([`flow::Registry::is_active`]: a bridge, `fleet_link`, a shared world) is refused, so that a
/// recording from elsewhere cannot make a replay drive a truck or talk to a fleet.
pub fn replay_file(
    recording: &Path,
    dataflow: Option<&Path>,
    bridge: &str,
    robot: Option<&str>,
    allow_active: bool,
) -> Result<ReplayResult, ReplayError> {
    let bad = ReplayError::BadInput;
    let rec = read_recording(recording).map_err(bad)?;
    let (df, dataflow) = match (dataflow, rec.metadata.get(RUN_METADATA)) {
        (Some(p), _) => (
            Dataflow::load(p, &crate::registry())?,
            p.display().to_string(),
        ),
        (None, Some(m)) => recorded_dataflow(recording, m)?,
        (None, None) => {
            let p = Path::new("dataflow.yml");
            (
                Dataflow::load(p, &crate::registry())?,
                p.display().to_string(),
            )
        }
    };
    let all = &rec.messages;
    let robots: std::collections::BTreeSet<&str> = all
        .iter()
        .map(|r| r.key.as_str())
        .chain(rec.traces.iter().map(|t| t.key.as_str()))
        .filter_map(|k| split_key(k).map(|k| k.0))
        .collect();
    let robot = match robot {
        Some(r) if robots.contains(r) => r.to_string(),
        Some(r) => {
            return Err(bad(format!(
                "{}: no robot `{r}` in it",
                recording.display()
            )));
        }
        None => match robots.iter().collect::<Vec<_>>()[..] {
            [r] => r.to_string(),
            [] => {
                return Err(bad(format!(
                    "{}: the recording is empty",
                    recording.display()
                )));
            }
            _ => {
                return Err(bad(format!(
                    "{}: several robots ({}); say which with --robot",
                    recording.display(),
                    robots.iter().copied().collect::<Vec<_>>().join(", ")
                )));
            }
        },
    };
    let Some(b) = df.find(bridge) else {
        return Err(bad(format!(
            "{dataflow}: no node `{bridge}` to replace with the recording (--bridge)"
        )));
    };
    let registry = crate::registry();
    let active: Vec<String> = df
        .nodes()
        .iter()
        .filter(|n| n.id() != bridge)
        .filter_map(|n| {
            n.operator()
                .filter(|o| registry.is_active(o))
                .map(|o| format!("`{}` ({o})", n.id()))
        })
        .collect();
    if !active.is_empty() {
        let which = active.join(", ");
        if !allow_active {
            return Err(bad(format!(
                "{dataflow}: a replay builds only passive operators, and {which} would open a session, a socket or a bus; replace it with --bridge, or pass --allow-active to build it anyway"
            )));
        }
        eprintln!(
            "warning: --allow-active: the replay builds {which}, which opens a session, a socket or a bus"
        );
    }
    let node = df.node(b);
    let cmd_key = node
        .inputs
        .iter()
        .find(|i| i.name == "cmd")
        .map(|i| {
            let src = df.node(i.from);
            format!(
                "forkflow/{robot}/{}/{}",
                src.id(),
                src.outputs[i.output].name
            )
        })
        .ok_or_else(|| bad(format!("node `{bridge}` has no `cmd` input to compare")))?;
    if rec
        .traces
        .iter()
        .any(|t| split_key(&t.key).is_some_and(|(r, n, _)| r == robot && n == "@trace"))
    {
        return replay_traced(&rec, &df, &dataflow, bridge, &robot, &cmd_key);
    }
    // The bridge's recorded outputs, by stamp, in the dataflow's output order within a stamp.
    let mut by_stamp: std::collections::BTreeMap<u64, Vec<(usize, String, Msg)>> =
        std::collections::BTreeMap::new();
    let mut recorded_cmds: Vec<&Recorded> = Vec::new();
    for r in all {
        let Some((rb, n, o)) = split_key(&r.key) else {
            continue;
        };
        if rb != robot {
            continue;
        }
        if r.key == cmd_key {
            recorded_cmds.push(r);
        }
        if n == bridge
            && let Some(i) = node.outputs.iter().position(|x| x.name == o)
        {
            by_stamp.entry(r.msg.header().stamp_ns).or_default().push((
                i,
                o.to_string(),
                r.msg.clone(),
            ));
        }
    }
    if by_stamp.is_empty() {
        return Err(bad(format!(
            "{}: nothing from node `{bridge}` of robot `{robot}` to replay",
            recording.display()
        )));
    }
    // Each recorded output as the bridge operator's port (its node's own when it has no spec).
    let spec = node.operator().and_then(|o| registry.spec(o));
    let port = |i: usize, name: &str| match spec {
        Some(s) => Out::find(s.outputs, name)
            .ok_or_else(|| bad(format!("operator `{}` has no output `{name}`", s.name))),
        None => Ok(Out::at(i)),
    };
    let ticks: Vec<Vec<(Out, Msg)>> = by_stamp
        .into_values()
        .map(|mut v| {
            v.sort_by_key(|(i, _, _)| *i);
            v.into_iter()
                .map(|(i, n, m)| Ok((port(i, &n)?, m)))
                .collect::<Result<Vec<_>, ReplayError>>()
        })
        .collect::<Result<_, _>>()?;
    let n_ticks = ticks.len();
    let op = ReplayBridge { ticks, next: 0 };
    let mut ex =
        InProcess::with_overrides(&df, &registry, vec![(bridge.to_string(), Box::new(op))])?;
    // What the stack sends on the command's output, as it sends it (its last word on stop too).
    let (cmd_node, cmd_output) = match split_key(&cmd_key) {
        Some((_, n, o)) => (n.to_string(), o.to_string()),
        None => return Err(bad(format!("bad command key {cmd_key}"))),
    };
    let mut replayed: Vec<msgs::DriveCmd> = Vec::new();
    let mut observe = |_: u64, node: &str, output: &str, msg: &Msg| {
        if node == cmd_node
            && output == cmd_output
            && let Msg::DriveCmd(c) = msg
        {
            replayed.push(**c);
        }
    };
    match ex.run(n_ticks as u64 + 10, &mut observe) {
        Ok(Outcome::Finished(_)) => {}
        Ok(Outcome::TickLimit(n)) => {
            return Err(ReplayError::Failed(format!(
                "the replay did not end within {n} ticks"
            )));
        }
        Err(e) => {
            return Err(ReplayError::Failed(format!(
                "the replayed stack failed: {e}"
            )));
        }
    }
    let encode = |c: &msgs::DriveCmd| msgs::codec::encode(&Msg::from(*c)).unwrap_or_default();
    let mut identical = 0;
    let mut close = 0;
    let mut first_difference = None;
    for r in &recorded_cmds {
        let Msg::DriveCmd(want) = &r.msg else {
            continue;
        };
        let same_stamp: Vec<&msgs::DriveCmd> = replayed
            .iter()
            .filter(|c| c.header.stamp_ns == want.header.stamp_ns)
            .collect();
        if same_stamp.iter().any(|c| {
            (c.v_mps - want.v_mps).abs() <= CLOSE_MPS
                && (c.omega_rps - want.omega_rps).abs() <= CLOSE_RPS
        }) {
            close += 1;
        }
        if same_stamp.iter().any(|c| encode(c) == encode(want)) {
            identical += 1;
        } else if first_difference.is_none() {
            first_difference = Some(serde_json::json!({
                "t_s": want.header.stamp_ns as f64 * 1e-9,
                "recorded": **want,
                "replayed": same_stamp.first().map(|c| **c),
            }));
        }
    }
    Ok(ReplayResult {
        robot,
        mode: "lockstep",
        ticks: n_ticks,
        recorded: recorded_cmds.len(),
        replayed: replayed.len(),
        identical,
        close,
        first_difference,
        nodes: Vec::new(),
        fed_replayed: 0,
        fed_recorded: 0,
    })
}

/// The graph a `forkflow run --record` recording was made with: the file's text as it was then
/// (relative paths resolve beside the file), with the run's overrides.
fn recorded_dataflow(
    recording: &Path,
    m: &std::collections::BTreeMap<String, String>,
) -> Result<(Dataflow, String), ReplayError> {
    let bad = ReplayError::BadInput;
    let (Some(file), Some(text)) = (m.get("dataflow"), m.get("dataflow_yaml")) else {
        return Err(bad(format!(
            "{}: its `{RUN_METADATA}` record names no dataflow; say which with --dataflow",
            recording.display()
        )));
    };
    let path = Path::new(file);
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut df = Dataflow::from_source(
        config::Source::new(format!("{file} (as recorded)"), text.clone()),
        base,
        &crate::registry(),
    )?;
    let args: Vec<String> = m
        .get("overrides")
        .and_then(|o| serde_json::from_str(o).ok())
        .unwrap_or_default();
    let overrides = flow::Overrides::from_args(&args).map_err(|e| {
        bad(format!(
            "{}: the recorded overrides: {e}",
            recording.display()
        ))
    })?;
    df.apply(&overrides)
        .map_err(|e| bad(format!("{file} (as recorded): {e}")))?;
    Ok((df, format!("{file} (as recorded)")))
}

/// One node of a traced replay while it runs.
struct Replaying<'a> {
    id: &'a str,
    ni: flow::NodeIndex,
    names: Vec<String>,
    op: Option<Box<dyn Operator>>,
    binding: Binding,
    out: Outputs,
    /// Where each of its lives starts in the file.
    starts: Vec<usize>,
    /// Whether each life reached its stop.
    stopped: Vec<bool>,
    /// The life being replayed.
    life: Option<usize>,
    /// (life, output) → what the replay sent.
    produced: std::collections::HashMap<(usize, String), Vec<Msg>>,
    events: usize,
    errors: usize,
    is_cmd: bool,
}

impl Replaying<'_> {
    fn life_of(&self, index: usize) -> usize {
        self.starts
            .partition_point(|&s| s <= index)
            .saturating_sub(1)
    }
}

/// A `forkflow run --record` recording, replayed as a stack in place of its bridge: every
/// operator but the bridge is rebuilt from the graph and driven with its own trace — the same
/// calls in the same order, all nodes' interleaved as the file has them. An input the trace
/// holds by reference ([`runtime::recording::TraceEvent::InputFrom`]) is fed what the replayed
/// sender sent (the bridge's: what the recording holds); one held whole (from another machine,
/// or not found among the sender's latest) is fed as recorded. Each node's outputs are compared
/// with the recorded ones, in order on each output, by their encoding, and each life of a node
/// (from one Start to the next) on its own; a life that ended without its stop (the process was
/// killed) up to its last recorded output, since what it sent after its trace's last flush died
/// with it.
fn replay_traced(
    rec: &runtime::recording::Recording,
    df: &Dataflow,
    dataflow: &str,
    bridge: &str,
    robot: &str,
    cmd_key: &str,
) -> Result<ReplayResult, ReplayError> {
    use runtime::recording::TraceEvent;
    use std::collections::HashMap;
    let bad = ReplayError::BadInput;
    let traced = |key: &str| -> Option<String> {
        match split_key(key) {
            Some((r, "@trace", node)) if r == robot => Some(node.to_string()),
            _ => None,
        }
    };
    let mut recorded: HashMap<&str, Vec<(usize, &Recorded)>> = HashMap::new();
    for r in &rec.messages {
        recorded
            .entry(r.key.as_str())
            .or_default()
            .push((r.index, r));
    }
    let registry = crate::registry();
    let mut nodes: Vec<Replaying> = Vec::new();
    let mut slot: HashMap<String, usize> = HashMap::new();
    for t in &rec.traces {
        let Some(id) = traced(&t.key) else { continue };
        if id == bridge {
            continue;
        }
        let k = match slot.get(&id) {
            Some(&k) => k,
            None => {
                let Some(ni) = df.find(&id) else {
                    return Err(bad(format!(
                        "the recording traces node `{id}`, which {dataflow} does not have"
                    )));
                };
                let node = df.node(ni);
                if node.operator().and_then(|o| registry.factory(o)).is_none() {
                    return Err(bad(format!(
                        "{dataflow}: node `{id}` is not a built-in operator: it cannot be replayed"
                    )));
                }
                let binding =
                    Binding::resolve(node.operator().and_then(|o| registry.spec(o)), node)
                        .map_err(|e| bad(format!("{dataflow}: node `{id}`: {e}")))?;
                let names: Vec<String> = node.outputs.iter().map(|o| o.name.clone()).collect();
                let key_of = |o: &String| format!("forkflow/{robot}/{}/{o}", node.id());
                nodes.push(Replaying {
                    id: node.id(),
                    ni,
                    is_cmd: names.iter().any(|o| key_of(o) == cmd_key),
                    out: binding.outputs(),
                    binding,
                    names,
                    op: None,
                    starts: Vec::new(),
                    stopped: Vec::new(),
                    life: None,
                    produced: HashMap::new(),
                    events: 0,
                    errors: 0,
                });
                slot.insert(id, nodes.len() - 1);
                nodes.len() - 1
            }
        };
        let n = &mut nodes[k];
        n.events += 1;
        if t.event == TraceEvent::Start {
            n.starts.push(t.index);
            n.stopped.push(false);
        }
        if let Some(s) = n.stopped.last_mut() {
            *s = t.event == TraceEvent::Stop;
        }
    }
    // Per output key: the ordinal of the first message of each life of its node.
    let firsts = |n: &Replaying, key: &str| -> Vec<usize> {
        let all = recorded.get(key).map_or(&[][..], |v| &v[..]);
        (0..n.starts.len())
            .map(|l| all.partition_point(|(i, _)| n.life_of(*i) < l))
            .collect()
    };
    let mut firsts_of: HashMap<String, Vec<usize>> = HashMap::new();
    for n in &nodes {
        for o in &n.names {
            let key = format!("forkflow/{robot}/{}/{o}", n.id);
            let f = firsts(n, &key);
            firsts_of.insert(key, f);
        }
    }
    let (mut fed_replayed, mut fed_recorded) = (0usize, 0usize);
    let mut ticks = 0;
    for t in &rec.traces {
        let Some(id) = traced(&t.key) else { continue };
        let Some(&k) = slot.get(&id) else { continue };
        // An input by reference: what the replayed sender sent there, else the recording's.
        let referenced = match &t.event {
            TraceEvent::InputFrom { key, index, .. } => {
                let index = *index as usize;
                let replayed = split_key(key).and_then(|(_, src, output)| {
                    let s = &nodes[*slot.get(src)?];
                    let firsts = firsts_of.get(key.as_str())?;
                    let life = firsts.partition_point(|&f| f <= index).checked_sub(1)?;
                    s.produced
                        .get(&(life, output.to_string()))?
                        .get(index - firsts[life])
                        .cloned()
                });
                match replayed {
                    Some(m) => {
                        fed_replayed += 1;
                        Some(m)
                    }
                    None => {
                        fed_recorded += 1;
                        let r = recorded
                            .get(key.as_str())
                            .and_then(|v| v.get(index))
                            .map(|(_, r)| *r)
                            .ok_or_else(|| {
                                bad(format!(
                                    "the trace of `{id}` refers to message {index} of {key}, which the recording does not hold"
                                ))
                            })?;
                        if r.digest.is_some() {
                            return Err(bad(format!(
                                "the trace of `{id}` refers to message {index} of {key}, which the recording holds as a digest only, and its sender was not replayed"
                            )));
                        }
                        Some(r.msg.clone())
                    }
                }
            }
            _ => None,
        };
        let n = &mut nodes[k];
        if t.event == TraceEvent::Start {
            let factory = df
                .node(n.ni)
                .operator()
                .and_then(|o| registry.factory(o))
                .ok_or_else(|| bad(format!("node `{id}` has no operator")))?;
            n.op = Some(
                factory(&flow::NodeContext {
                    dataflow: df,
                    node: n.ni,
                })
                .map_err(Diagnostics::from)?,
            );
            n.life = Some(n.life.map_or(0, |l| l + 1));
            continue;
        }
        let (Some(o), Some(l)) = (n.op.as_mut(), n.life) else {
            continue;
        };
        let (binding, node) = (&n.binding, df.node(n.ni));
        let port_of = |input: &str| {
            binding.input_named(node, input).ok_or_else(|| {
                bad(format!(
                    "the trace of `{id}` names input `{input}`, which {dataflow} does not link"
                ))
            })
        };
        let r = match &t.event {
            TraceEvent::Input { input, msg } => {
                fed_recorded += 1;
                o.on_input(port_of(input)?, msg.as_ref(), &mut n.out)
            }
            TraceEvent::InputFrom { input, .. } => match &referenced {
                Some(m) => o.on_input(port_of(input)?, m.as_ref(), &mut n.out),
                None => Ok(()),
            },
            TraceEvent::Tick => {
                if n.is_cmd {
                    ticks += 1;
                }
                o.on_tick(&mut n.out)
            }
            TraceEvent::Stop => {
                o.on_stop(&mut n.out);
                Ok(())
            }
            TraceEvent::Start => Ok(()),
        };
        if r.is_err() || n.out.take_error().is_some() {
            // The live process failed here too: its operator is gone until the restart.
            n.errors += 1;
            n.op = None;
        }
        for (name, m) in n.out.drain() {
            n.produced.entry((l, name.to_string())).or_default().push(m);
        }
    }
    let mut results = Vec::new();
    // The difference earliest in the file.
    let mut first: Option<(usize, serde_json::Value)> = None;
    let mut commands = (0, 0, 0); // recorded, replayed, identical
    nodes.sort_by(|a, b| a.id.cmp(b.id));
    for n in &nodes {
        let mut r = NodeReplay {
            node: n.id.to_string(),
            events: n.events,
            starts: n.starts.len(),
            recorded: 0,
            replayed: 0,
            identical: 0,
            errors: n.errors,
            lost: 0,
        };
        for o in &n.names {
            let key = format!("forkflow/{robot}/{}/{o}", n.id);
            let all = recorded.get(key.as_str()).map_or(&[][..], |v| &v[..]);
            let mut totals = (0, 0, 0);
            for (l, &reached_stop) in n.stopped.iter().enumerate() {
                let want: Vec<&(usize, &Recorded)> =
                    all.iter().filter(|(i, _)| n.life_of(*i) == l).collect();
                let mut got: &[Msg] = n.produced.get(&(l, o.clone())).map_or(&[][..], |v| &v[..]);
                if !reached_stop && got.len() > want.len() {
                    // Sent live after the trace's last flush: lost with the process.
                    r.lost += got.len() - want.len();
                    got = &got[..want.len()];
                }
                let same = want
                    .iter()
                    .zip(got)
                    .take_while(|((_, w), g)| w.is(g))
                    .count();
                totals.0 += want.len();
                totals.1 += got.len();
                totals.2 += same;
                if same < want.len() || got.len() != want.len() {
                    let at = want.get(same).map_or(usize::MAX, |(i, _)| *i);
                    if first.as_ref().is_none_or(|(f, _)| at < *f) {
                        first = Some((
                            at,
                            serde_json::json!({
                                "node": n.id,
                                "output": o,
                                "life": l,
                                "index": same,
                                "t_s": want.get(same).map(|(_, r)| r.msg.header().stamp_ns as f64 * 1e-9),
                                "recorded": want.get(same).map(|(_, r)| match &r.digest {
                                    Some(d) => serde_json::json!(d),
                                    None => serde_json::json!(r.msg),
                                }),
                                "replayed": got.get(same).map(|m| serde_json::json!(m)),
                            }),
                        ));
                    }
                }
            }
            r.recorded += totals.0;
            r.replayed += totals.1;
            r.identical += totals.2;
            if key == cmd_key {
                commands = totals;
            }
        }
        results.push(r);
    }
    Ok(ReplayResult {
        robot: robot.to_string(),
        mode: "traced",
        ticks,
        recorded: commands.0,
        replayed: commands.1,
        identical: commands.2,
        close: commands.2,
        first_difference: first.map(|(_, v)| v),
        nodes: results,
        fed_replayed,
        fed_recorded,
    })
}
