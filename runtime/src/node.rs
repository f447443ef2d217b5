//! One process of a graph: `forkflow node <id>… --dataflow <file>`, one node or several that
//! share it.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use flow::{
    Binding, Dataflow, Diagnostic, Finish, In, NodeContext, NodeIndex, NodeKind, Operator, Outputs,
    Registry,
};

use crate::recording::TraceEvent;
use transport::{
    LinkName, Local, LocalConfig, LocalPublisher, LocalQos, LocalSubscriber, Mode, RemoteConfig,
    RemotePublisher, RemoteSession, RemoteSubscriber, Waiter,
};
use zenoh::Wait;

/// How a node runs.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// Wall time runs this many times faster than the graph's time: ticks come every
    /// `tick / speed`.
    pub speed: f64,
    /// The graph's tick (the bridge's period), default 50 ms.
    pub tick: Duration,
    /// Where to write the run's report if a node of this process ends the run (set by the
    /// supervisor).
    pub report: Option<PathBuf>,
    /// The folder where each node writes, at exit, its operator's compute time per tick
    /// ([`stats_file`]; set by the supervisor).
    pub stats_dir: Option<PathBuf>,
    /// The zenoh endpoint of this machine's router (the supervisor's); default: the machine's
    /// first listen endpoint in the dataflow file.
    pub router: Option<String>,
    /// How many times the supervisor restarted this node before (reported in its health).
    pub restarts: u32,
    /// The run is recorded for an exact replay (`forkflow run --record`): each node writes every
    /// call its operator gets and every message it sends to its [`trace_file`] in this folder (a
    /// restarted node to [`crate::recording::life_file`]; [`crate::recording::Tracer`]); the
    /// supervisor makes the recording of them at the end.
    pub trace_dir: Option<PathBuf>,
}

impl Default for NodeOptions {
    fn default() -> Self {
        Self {
            speed: 1.0,
            tick: Duration::from_millis(50),
            report: None,
            stats_dir: None,
            router: None,
            restarts: 0,
            trace_dir: None,
        }
    }
}

/// How a node's process ended.
#[derive(Debug, Clone, PartialEq)]
pub enum NodeExit {
    /// The operator ended the run (the bridge, at the mission's end).
    Finished(Finish),
    /// It was told to stop (SIGTERM / SIGINT).
    Stopped,
}

/// Why a node could not run.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Bad input: the node or its parameters (exit code 2).
    #[error("{0}")]
    Config(Diagnostic),
    /// The operator failed (exit code 1).
    #[error("node `{node}` failed: {error}")]
    Operator {
        /// The node.
        node: String,
        /// What it said.
        error: flow::OpError,
    },
    /// A link could not be set up or used (exit code 1).
    #[error("node `{node}`: {what}")]
    Link {
        /// The node.
        node: String,
        /// What went wrong.
        what: String,
    },
}

impl NodeError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            NodeError::Config(_) => 2,
            _ => 1,
        }
    }
}

/// An output's zenoh side.
enum Tap {
    /// It feeds a node on another machine: put from the node's loop, at once.
    Link(RemotePublisher),
    /// Only watched: handed to the watchers' thread.
    Watched(WatchedTap),
}

/// A node's thread for its watched taps: it encodes and puts what the loop hands it, as a
/// background thread ([`crate::background_thread`]), so watching a graph (`monitor`,
/// `record`, Foxglove) takes from the control loop only the copy of each message watched. When
/// it falls behind, messages are dropped (never queued without bound) and counted.
struct Watchers {
    tx: std::sync::mpsc::SyncSender<(Arc<RemotePublisher>, msgs::Msg)>,
    dropped: Arc<std::sync::atomic::AtomicU64>,
    reported: std::sync::atomic::AtomicU64,
    error: Arc<std::sync::Mutex<Option<String>>>,
}

/// Messages a node's watchers' thread holds before it drops new ones.
const WATCHED_DEPTH: usize = 64;

impl Watchers {
    fn start() -> Self {
        let (tx, rx) =
            std::sync::mpsc::sync_channel::<(Arc<RemotePublisher>, msgs::Msg)>(WATCHED_DEPTH);
        let error: Arc<std::sync::Mutex<Option<String>>> = Arc::default();
        let e = error.clone();
        let _ = std::thread::Builder::new()
            .name("watched-taps".into())
            .spawn(move || {
                crate::background_thread();
                while let Ok((tap, msg)) = rx.recv() {
                    if let Err(err) = tap.publish(msg.as_ref())
                        && let Ok(mut slot) = e.lock()
                    {
                        *slot = Some(format!("{}: {err}", tap.key()));
                    }
                }
            });
        Self {
            tx,
            dropped: Arc::default(),
            reported: Default::default(),
            error,
        }
    }

    fn add(&self, r: RemotePublisher) -> WatchedTap {
        WatchedTap {
            publisher: Arc::new(r),
            tx: self.tx.clone(),
            dropped: self.dropped.clone(),
        }
    }

    /// The last error a put met, once; or how many watched messages were dropped, when more
    /// were since last asked.
    fn last_error(&self) -> Option<String> {
        use std::sync::atomic::Ordering::Relaxed;
        let dropped = self.dropped.load(Relaxed);
        if dropped > self.reported.swap(dropped, Relaxed) {
            return Some(format!(
                "{dropped} watched message(s) dropped so far: the node's thread for its taps fell behind"
            ));
        }
        self.error.lock().ok().and_then(|mut e| e.take())
    }
}

/// One watched output: its publisher (to ask whether anyone watches) and the way to its thread.
struct WatchedTap {
    publisher: Arc<RemotePublisher>,
    tx: std::sync::mpsc::SyncSender<(Arc<RemotePublisher>, msgs::Msg)>,
    dropped: Arc<std::sync::atomic::AtomicU64>,
}

impl WatchedTap {
    /// Hands `msg` to the watchers' thread if anyone watches (else nothing, not even a copy).
    fn hand(&self, msg: msgs::Msg) {
        if !self.publisher.has_subscribers() {
            return;
        }
        if self.tx.try_send((self.publisher.clone(), msg)).is_err() {
            self.dropped
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// One input of a node: a local link, or one from another machine over zenoh.
enum InputPort {
    Local(Box<LocalSubscriber>),
    Remote(RemoteSubscriber),
}

/// The zenoh side of a node: its monitoring taps and remote inputs go through the machine's
/// router (the supervisor), as a client of it.
fn open_zenoh(
    df: &Dataflow,
    node: &flow::Node,
    opts: &NodeOptions,
) -> Result<RemoteSession, String> {
    let endpoint = match &opts.router {
        Some(e) => e.clone(),
        None => crate::router_endpoint(&df.machines()[node.machine.0]).ok_or_else(|| {
            "the machine has no zenoh endpoint to reach its router on".to_string()
        })?,
    };
    // The supervisor made the certificate before it started the node: nothing is issued here.
    let (tls, _) = crate::security::machine_tls(df, node.machine)?;
    RemoteSession::open(&RemoteConfig {
        connect: vec![endpoint.clone()],
        mode: Mode::Client,
        // The endpoint is the dataflow file's own (or the supervisor's): an address of this machine.
        allow_off_host: true,
        tls,
        ..RemoteConfig::default()
    })
    .map_err(|e| format!("zenoh router at {endpoint}: {e}"))
}

/// Runs node `id` of `df` until its operator ends the run or `stop` is set.
pub fn run_node(
    df: &Dataflow,
    registry: &Registry,
    id: &str,
    opts: &NodeOptions,
    stop: Arc<AtomicBool>,
) -> Result<NodeExit, NodeError> {
    run_nodes(df, registry, &[id], opts, stop)
}

/// Runs nodes `ids` of `df` in this process, on this thread, until one of their operators ends
/// the run or `stop` is set: one process of the graph ([`flow::Process`]), one node or several
/// that share it. Every node keeps its own links, tick, health and statistics, as it would in
/// a process of its own; the thread waits on all their inputs at once, so a tick that passes
/// through them wakes it once rather than once per node.
pub fn run_nodes(
    df: &Dataflow,
    registry: &Registry,
    ids: &[&str],
    opts: &NodeOptions,
    stop: Arc<AtomicBool>,
) -> Result<NodeExit, NodeError> {
    if ids.is_empty() {
        return Err(NodeError::Config(
            df.source().error("no node given to run".to_string()),
        ));
    }
    let mut states = Vec::new();
    let mut built = Vec::new();
    for id in ids {
        let (ni, op, binding) = build(df, registry, id)?;
        if op.runs_in_background() && ids.len() > 1 {
            return Err(NodeError::Config(df.error_at_node(
                ni,
                format!(
                    "node `{id}` runs off the control loop (in the background): give it a process of its own"
                ),
            )));
        }
        built.push((ni, binding));
        states.push(op);
    }
    let zenoh = open_process_zenoh(df, &built, ids, opts)?;
    let mut ios = Vec::new();
    for (ni, binding) in &built {
        ios.push(NodeIo::open(df, *ni, opts, binding, zenoh.as_ref())?);
    }
    let waiter = Waiter::new().map_err(|e| NodeError::Link {
        node: ids.join(","),
        what: e.to_string(),
    })?;
    // What each entry of the wait list is: (node, input), in the order they are added.
    let entries: Vec<(usize, usize)> = ios
        .iter()
        .enumerate()
        .flat_map(|(m, io)| (0..io.inputs.len()).map(move |k| (m, k)))
        .collect();
    quiet_links_on_this_thread(df, &built, &mut ios, &entries);
    let mut list = waiter.list();
    for &(m, k) in &entries {
        let io = &ios[m];
        match &io.inputs[k].link {
            InputPort::Local(s) => list.add_local(s),
            InputPort::Remote(s) => list.add_remote(s),
        }
        .map_err(|e| io.link_err(e))?;
    }
    let now = Instant::now();
    let mut members: Vec<Member> = states
        .into_iter()
        .zip(&built)
        .map(|(op, (_, binding))| Member {
            op,
            out: binding.outputs(),
            stats: NodeStats {
                restarts: opts.restarts,
                ..NodeStats::default()
            },
            pace: crate::pace::Pace::new(opts.speed, opts.tick),
            next_tick: now,
            next_health: now,
            held_until: None,
        })
        .collect();
    for io in &ios {
        io.trace(TraceEvent::Start);
    }
    let exit = drive(&mut members, &ios, &entries, &mut list, opts, &stop)?;
    drop(list);
    if let (NodeExit::Finished(f), Some(k)) = &exit {
        write_report(opts, f, &members[*k].stats, &members[*k].pace);
    }
    for (m, io) in members.iter_mut().zip(ios.iter_mut()) {
        write_stats(opts, &io.node, &m.stats);
        io.trace(TraceEvent::Stop);
        m.op.on_stop(&mut m.out);
        io.flush(&mut m.out, &mut m.stats, &mut Vec::new())?;
        if let Some(t) = io.tracer.take() {
            t.close().map_err(|e| io.link_err(e))?;
        }
    }
    Ok(exit.0)
}

/// Links whose every reader on this machine is a node of this process: their sends wake no one
/// (the thread drains the readers itself, [`Publisher::on_this_thread`]). `entries[e]` is
/// (node, input) of wait-list entry `e`.
fn quiet_links_on_this_thread(
    df: &Dataflow,
    built: &[(NodeIndex, Binding)],
    ios: &mut [NodeIo],
    entries: &[(usize, usize)],
) {
    let member = |n: NodeIndex| built.iter().position(|(i, _)| *i == n);
    for (m, io) in ios.iter_mut().enumerate() {
        let from = built[m].0;
        let machine = df.node(from).machine;
        for (k, p) in io.publishers.iter_mut().enumerate() {
            let readers: Vec<(NodeIndex, usize)> = df
                .links()
                .filter(|(to, inp)| {
                    inp.from == from && inp.output == k && df.node(*to).machine == machine
                })
                .map(|(to, inp)| {
                    let at = df.node(to).inputs.iter().position(|x| std::ptr::eq(x, inp));
                    (to, at.unwrap_or(usize::MAX))
                })
                .collect();
            let on_this_thread: Option<Vec<usize>> = readers
                .iter()
                .map(|&(to, at)| {
                    let r = member(to)?;
                    entries.iter().position(|&e| e == (r, at))
                })
                .collect();
            if let Some(list) = on_this_thread {
                p.local.set_notify(false);
                p.on_this_thread = list;
            }
        }
    }
}

/// The zenoh session of a process's nodes (their taps, remote inputs and health), shared by
/// them; [`None`] with a warning when the router cannot be reached and no node needs it for an
/// input.
fn open_process_zenoh(
    df: &Dataflow,
    built: &[(NodeIndex, Binding)],
    ids: &[&str],
    opts: &NodeOptions,
) -> Result<Option<RemoteSession>, NodeError> {
    let Some(&(ni, _)) = built.first() else {
        return Ok(None);
    };
    let node = df.node(ni);
    let remote_inputs = built.iter().any(|(i, _)| {
        let n = df.node(*i);
        n.inputs
            .iter()
            .any(|inp| df.node(inp.from).machine != n.machine)
    });
    match open_zenoh(df, node, opts) {
        Ok(s) => Ok(Some(s)),
        Err(what) if remote_inputs => Err(NodeError::Link {
            node: ids.join(","),
            what,
        }),
        Err(e) => {
            eprintln!("warning: {e}; this process runs without monitoring taps");
            Ok(None)
        }
    }
}

/// What changes as one node of a process runs: its operator, its outputs waiting to be sent,
/// its statistics and its tick.
struct Member {
    op: Box<dyn Operator>,
    out: Outputs,
    stats: NodeStats,
    pace: crate::pace::Pace,
    next_tick: Instant,
    next_health: Instant,
    /// While the due tick is held for the operator's answer: until when at the latest.
    held_until: Option<Instant>,
}

/// Node `id`'s operator, built from its parameters, and its ports resolved against its spec.
fn build(
    df: &Dataflow,
    registry: &Registry,
    id: &str,
) -> Result<(NodeIndex, Box<dyn Operator>, Binding), NodeError> {
    let Some(ni) = df.find(id) else {
        return Err(NodeError::Config(
            df.source().error(format!("no node `{id}` in this graph")),
        ));
    };
    let node = df.node(ni);
    let NodeKind::Operator(op_name) = &node.kind else {
        return Err(NodeError::Config(df.error_at_node(
            ni,
            format!("node `{id}` is an external program: run it directly"),
        )));
    };
    let factory = registry.factory(op_name).ok_or_else(|| {
        NodeError::Config(df.error_at_node(ni, format!("unknown operator `{op_name}`")))
    })?;
    let binding = Binding::resolve(registry.spec(op_name), node)
        .map_err(|e| NodeError::Config(df.error_at_node(ni, e)))?;
    let op = factory(&NodeContext {
        dataflow: df,
        node: ni,
    })
    .map_err(NodeError::Config)?;
    if op.runs_in_background() {
        // Off the control loop: this thread, which runs the node's loop, and what it starts from
        // here on give way to the loop's processes (the threads the factory started keep theirs).
        crate::background_thread();
    }
    Ok((ni, op, binding))
}

/// One output of a node: its local link and its zenoh side, if any.
struct Publisher {
    local: LocalPublisher,
    tap: Option<Tap>,
    /// When every reader of the output on this machine runs on this thread: their entries in
    /// the wait list, drained after a send without a wake-up ([`LocalPublisher::set_notify`]).
    on_this_thread: Vec<usize>,
}

/// One linked input of a node: its name (for the statistics and the trace), the operator's
/// port it is, and where it comes from.
struct WiredInput {
    name: String,
    port: In,
    link: InputPort,
}

/// Everything a node's loop talks to: its outputs (index = the node's output), its inputs, its
/// health on zenoh and the trace of a recorded run.
struct NodeIo {
    node: String,
    publishers: Vec<Publisher>,
    inputs: Vec<WiredInput>,
    watchers: Option<Watchers>,
    health: Option<Health>,
    tracer: Option<crate::recording::Tracer>,
    /// Keeps the zenoh session of the taps and remote inputs open.
    _zenoh: Option<RemoteSession>,
}

impl NodeIo {
    /// What its inputs dropped so far: (malformed, lost to a full queue or an overflowed
    /// buffer).
    fn dropped_on_links(&self) -> (u64, u64) {
        self.inputs.iter().fold((0, 0), |(m, o), i| match &i.link {
            InputPort::Local(s) => {
                let st = s.stats();
                (m + st.malformed, o + st.missed)
            }
            InputPort::Remote(s) => {
                let st = s.stats();
                (m + st.malformed, o + st.overflowed)
            }
        })
    }

    fn open(
        df: &Dataflow,
        ni: NodeIndex,
        opts: &NodeOptions,
        binding: &Binding,
        zenoh: Option<&RemoteSession>,
    ) -> Result<Self, NodeError> {
        let node = df.node(ni);
        let id = node.id();
        let link_err = |what: String| NodeError::Link {
            node: id.to_string(),
            what,
        };
        let machine = &df.machines()[node.machine.0].name;
        let cfg = LocalConfig::new(&crate::namespace(df.robot(), machine))
            .map_err(|e| link_err(e.to_string()))?;
        let local = Local::open(&cfg, id).map_err(|e| link_err(e.to_string()))?;
        let zenoh = zenoh.cloned();
        let qos = LocalQos::default();
        let mut publishers = Vec::new();
        let mut watchers = None;
        for (k, o) in node.outputs.iter().enumerate() {
            let name =
                LinkName::new(df.robot(), id, &o.name).map_err(|e| link_err(e.to_string()))?;
            let p = local
                .publisher(&name, o.kind, &qos)
                .map_err(|e| link_err(e.to_string()))?;
            // The tap: the same output on zenoh, encoded only while a remote subscriber matches.
            let tap = match &zenoh {
                Some(z) => {
                    let r = z
                        .publisher(&name, o.kind)
                        .map_err(|e| link_err(e.to_string()))?;
                    // An output another machine's node reads is a link: put at once. One only
                    // watched (monitor, record, Foxglove) goes to the watchers' thread.
                    let feeds_remote = df.links().any(|(to, inp)| {
                        inp.from == ni && inp.output == k && df.node(to).machine != node.machine
                    });
                    Some(if feeds_remote {
                        Tap::Link(r)
                    } else {
                        Tap::Watched(watchers.get_or_insert_with(Watchers::start).add(r))
                    })
                }
                None => None,
            };
            publishers.push(Publisher {
                local: p,
                tap,
                on_this_thread: Vec::new(),
            });
        }
        let mut inputs = Vec::new();
        for (k, inp) in node.inputs.iter().enumerate() {
            let src = df.node(inp.from);
            let name = LinkName::new(df.robot(), src.id(), &src.outputs[inp.output].name)
                .map_err(|e| link_err(e.to_string()))?;
            let link = match &zenoh {
                Some(z) if src.machine != node.machine => InputPort::Remote(
                    z.subscriber(&name, inp.kind, REMOTE_DEPTH)
                        .map_err(|e| link_err(e.to_string()))?,
                ),
                _ => InputPort::Local(Box::new(
                    local
                        .subscriber(&name, inp.kind, &qos)
                        .map_err(|e| link_err(e.to_string()))?,
                )),
            };
            inputs.push(WiredInput {
                name: inp.name.clone(),
                port: binding.input(k),
                link,
            });
        }
        let tracer = match &opts.trace_dir {
            Some(dir) => Some(
                crate::recording::Tracer::open(&crate::recording::life_file(
                    &trace_file(dir, id),
                    opts.restarts,
                ))
                .map_err(link_err)?,
            ),
            None => None,
        };
        let health = match &zenoh {
            Some(z) => Some(Health::declare(z, df.robot(), id).map_err(link_err)?),
            None => None,
        };
        Ok(Self {
            node: id.to_string(),
            publishers,
            inputs,
            watchers,
            health,
            tracer,
            _zenoh: zenoh,
        })
    }

    fn link_err(&self, what: impl ToString) -> NodeError {
        NodeError::Link {
            node: self.node.clone(),
            what: what.to_string(),
        }
    }

    fn trace(&self, event: TraceEvent) {
        if let Some(t) = &self.tracer {
            t.event(event);
        }
    }

    /// Sends what the operator put in `out`: every local reader first (the control loop never
    /// waits for a tap's encoding), then the trace's copy, then the taps. The readers on this
    /// thread are added to `drain`.
    fn flush(
        &self,
        out: &mut Outputs,
        stats: &mut NodeStats,
        drain: &mut Vec<usize>,
    ) -> Result<(), NodeError> {
        if let Some(error) = out.take_error() {
            return Err(NodeError::Operator {
                node: self.node.clone(),
                error,
            });
        }
        let now = Instant::now();
        let sent: Vec<(usize, msgs::Msg)> = out.drain_indexed().collect();
        for (k, msg) in &sent {
            // One copy into a loaned shared-memory block; readers use it in place.
            let p = &self.publishers[*k];
            p.local
                .send_copy(msg.as_ref())
                .map_err(|e| self.link_err(e))?;
            for &i in &p.on_this_thread {
                if !drain.contains(&i) {
                    drain.push(i);
                }
            }
            stats.sent(msg.header().stamp_ns, now);
        }
        if let Some(t) = &self.tracer {
            for (k, msg) in &sent {
                t.output(out.name(*k), msg.clone());
            }
        }
        for (k, msg) in sent {
            // Monitoring and remote readers never stop the local loop.
            match &self.publishers[k].tap {
                Some(Tap::Link(r)) => {
                    if let Err(e) = r.publish(msg.as_ref()) {
                        stats.error(format!("{}: {e}", r.key()));
                    }
                }
                Some(Tap::Watched(w)) => w.hand(msg),
                None => {}
            }
        }
        if let Some(w) = &self.watchers
            && let Some(e) = w.last_error()
        {
            stats.error(e);
        }
        Ok(())
    }
}

/// `msg`, arrived on `input`: counted, traced for a recorded run, handed to the operator.
fn deliver(
    m: &mut Member,
    io: &NodeIo,
    input: &WiredInput,
    msg: msgs::MsgRef<'_>,
) -> Result<(), NodeError> {
    m.stats.received(&input.name, msg.header().stamp_ns);
    if io.tracer.is_some() {
        io.trace(TraceEvent::Input {
            input: input.name.clone(),
            msg: msg.to_owned(),
        });
    }
    let started = Instant::now();
    let r = m.op.on_input(input.port, msg, &mut m.out);
    m.stats.computed(started.elapsed(), false);
    r.map_err(|error| NodeError::Operator {
        node: io.node.clone(),
        error,
    })
}

/// Drains wait-list entries `ready`: each message to its node's operator, what it sends sent
/// (readers on this thread added to `drain`).
fn deliver_ready(
    members: &mut [Member],
    ios: &[NodeIo],
    entries: &[(usize, usize)],
    ready: &[usize],
    drain: &mut Vec<usize>,
) -> Result<(), NodeError> {
    for &i in ready {
        let Some(&(m, k)) = entries.get(i) else {
            continue;
        };
        let (member, io) = (&mut members[m], &ios[m]);
        let input = &io.inputs[k];
        loop {
            match &input.link {
                InputPort::Local(sub) => match sub.receive() {
                    // Read in place from its shared-memory block.
                    Ok(Some(sample)) => {
                        let took = transport::monotonic_ns().saturating_sub(sample.sent_ns());
                        member.stats.hop(k, &input.name, took / 1000);
                        deliver(member, io, input, sample.msg())?
                    }
                    _ => break,
                },
                InputPort::Remote(sub) => match sub.try_recv() {
                    Some(msg) => deliver(member, io, input, msg.as_ref())?,
                    None => break,
                },
            }
            io.flush(&mut member.out, &mut member.stats, drain)?;
        }
    }
    Ok(())
}

/// Delivers what sends on this thread left in `drain`, and what those deliveries send in turn,
/// breadth first (a node gets every input of a round before the next round), until nothing is
/// left; `ready` is scratch.
fn drain_all(
    members: &mut [Member],
    ios: &[NodeIo],
    entries: &[(usize, usize)],
    ready: &mut Vec<usize>,
    drain: &mut Vec<usize>,
) -> Result<(), NodeError> {
    while !drain.is_empty() {
        std::mem::swap(ready, drain);
        drain.clear();
        deliver_ready(members, ios, entries, ready, drain)?;
    }
    Ok(())
}

/// The process's loop: what arrives goes to its node's operator as it comes, each node's tick
/// every period, each node's health once a second; until an operator ends the run (returned
/// with its node) or `stop` is set. Above real time a tick the operator holds
/// ([`Operator::awaiting`]) waits for what it awaits, up to the bound it gives, while the
/// process's other nodes go on.
fn drive(
    members: &mut [Member],
    ios: &[NodeIo],
    entries: &[(usize, usize)],
    list: &mut transport::WaitList<'_>,
    opts: &NodeOptions,
    stop: &AtomicBool,
) -> Result<(NodeExit, Option<usize>), NodeError> {
    let fail = |node: &str, error: flow::OpError| NodeError::Operator {
        node: node.to_string(),
        error,
    };
    let period = Duration::from_secs_f64(opts.tick.as_secs_f64() / opts.speed.max(1e-3));
    let mut ready: Vec<usize> = Vec::new();
    // Inputs of this thread's nodes that a send here filled without waking anyone.
    let mut drain: Vec<usize> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let due = members
            .iter()
            .map(|m| m.held_until.unwrap_or(m.next_tick))
            .min()
            .unwrap_or_else(Instant::now);
        let timeout = due
            .saturating_duration_since(Instant::now())
            .min(Duration::from_millis(100));
        ready.clear();
        list.wait(timeout, |i| {
            if !ready.contains(&i) {
                ready.push(i); // an input can be signalled twice in one wait
            }
        })
        .map_err(|e| ios[0].link_err(e))?;
        deliver_ready(members, ios, entries, &ready, &mut drain)?;
        drain_all(members, ios, entries, &mut ready, &mut drain)?;
        for k in 0..members.len() {
            let (m, io) = (&mut members[k], &ios[k]);
            let now = Instant::now();
            // Asked only of a due tick, and only above real time.
            let awaits = (now >= m.next_tick && m.pace.waits())
                .then(|| m.op.awaiting())
                .flatten();
            let hold =
                awaits.is_some_and(|bound| now < *m.held_until.get_or_insert(m.next_tick + bound));
            if now >= m.next_tick && !hold {
                let waited = match m.held_until.take() {
                    Some(_) => now - m.next_tick,
                    None => Duration::ZERO,
                };
                m.pace.tick(now, waited);
                io.trace(TraceEvent::Tick);
                let started = Instant::now();
                let r = m.op.on_tick(&mut m.out);
                m.stats.computed(started.elapsed(), true);
                r.map_err(|e| fail(&io.node, e))?;
                io.flush(&mut m.out, &mut m.stats, &mut drain)?;
                m.next_tick += period;
                if m.next_tick < now {
                    m.next_tick = now + period; // fell behind (or waited): do not burst to catch up
                }
            }
            if now >= m.next_health {
                if let Some(h) = &io.health {
                    h.publish(&m.stats, m.op.counters(), io.dropped_on_links());
                }
                if let Some(line) = m.pace.slow_line(now) {
                    eprintln!("{line}");
                }
                m.next_health = now + Duration::from_secs(1);
            }
            if let Some(f) = m.out.take_finish() {
                return Ok((NodeExit::Finished(f), Some(k)));
            }
            // What the tick sent to this thread's nodes goes through them before the next
            // node's tick: the chain it starts (the bridge's scan to the command) is the loop.
            drain_all(members, ios, entries, &mut ready, &mut drain)?;
        }
    }
    Ok((NodeExit::Stopped, None))
}

/// How many messages a remote input queues before it drops its oldest.
const REMOTE_DEPTH: usize = 16;

/// What a node counts about itself: messages in and out, its last error, and the loop latency
/// of each input that answers one of its outputs.
#[derive(Debug, Default)]
pub struct NodeStats {
    msgs_in: u64,
    msgs_out: u64,
    restarts: u32,
    last_error: String,
    sent_at: crate::latency::StampRing,
    loops: Vec<(String, crate::latency::Histogram)>,
    /// The operator's compute time per tick: what its inputs since the last tick and the tick
    /// itself took (as the in-process executor counts a node's tick), without the links.
    compute: crate::latency::Histogram,
    /// Each local input's hop: from its publisher's send to this node taking the message, by
    /// input index (its name beside it).
    hops: Vec<Option<(String, crate::latency::Histogram)>>,
    /// Of the tick under way, so far.
    compute_now: Duration,
}

impl NodeStats {
    /// The operator spent `d` in a call; `tick` when the call was its tick, which closes the
    /// tick's sum.
    fn computed(&mut self, d: Duration, tick: bool) {
        self.compute_now += d;
        if tick {
            self.compute
                .record_us(self.compute_now.as_micros().min(u128::from(u64::MAX)) as u64);
            self.compute_now = Duration::ZERO;
        }
    }

    /// A message of local input `k` (`name`) reached the operator `us` after it was sent.
    fn hop(&mut self, k: usize, name: &str, us: u64) {
        if self.hops.len() <= k {
            self.hops.resize_with(k + 1, || None);
        }
        self.hops[k]
            .get_or_insert_with(|| (name.to_string(), crate::latency::Histogram::default()))
            .1
            .record_us(us);
    }

    fn sent(&mut self, stamp_ns: u64, at: Instant) {
        self.msgs_out += 1;
        self.sent_at.sent(stamp_ns, at);
    }

    fn received(&mut self, input: &str, stamp_ns: u64) {
        self.msgs_in += 1;
        let Some(t) = self.sent_at.when(stamp_ns) else {
            return;
        };
        let us = t.elapsed().as_micros() as u64;
        match self.loops.iter_mut().find(|(n, _)| n == input) {
            Some((_, h)) => h.record_us(us),
            None => {
                let mut h = crate::latency::Histogram::default();
                h.record_us(us);
                self.loops.push((input.to_string(), h));
            }
        }
    }

    fn error(&mut self, e: String) {
        if self.last_error != e {
            eprintln!("warning: {e}");
        }
        self.last_error = e;
    }

    /// The loop latency of the input that answers most often (the bridge's `cmd`).
    fn main_loop(&self) -> Option<&crate::latency::Histogram> {
        self.loops.iter().map(|(_, h)| h).max_by_key(|h| h.count())
    }

    /// `{input: {"n", "p50_us", "p99_us", "max_us"}}`.
    fn loops_json(&self) -> serde_json::Value {
        serde_json::Value::Object(
            self.loops
                .iter()
                .map(|(n, h)| (n.clone(), h.summary()))
                .collect(),
        )
    }
}

/// A node's presence and health on zenoh: a liveliness token at
/// `forkflow/<robot>/@health/<node>` (gone within a second when the process dies) and a
/// [`msgs::Health`] put on the same key once a second.
struct Health {
    session: RemoteSession,
    key: String,
    node: String,
    _token: zenoh::liveliness::LivelinessToken,
}

impl Health {
    fn declare(session: &RemoteSession, robot: &str, node: &str) -> Result<Self, String> {
        let key = crate::health_key(robot, node);
        let token = session
            .zenoh()
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| format!("{key}: declaring the liveliness token: {e}"))?;
        Ok(Self {
            session: session.clone(),
            key,
            node: node.to_string(),
            _token: token,
        })
    }

    fn publish(&self, s: &NodeStats, c: flow::Counters, (malformed, overflowed): (u64, u64)) {
        let main = s.main_loop();
        let q = |p: f64| {
            main.and_then(|h| h.quantile_us(p))
                .map(|v| v.min(u64::from(u32::MAX)) as u32)
                .unwrap_or(0)
        };
        let h = msgs::Health {
            header: msgs::Header::new(transport::monotonic_ns(), s.msgs_out, msgs::Frame::Map),
            node: msgs::Text::new(&self.node),
            msgs_in: s.msgs_in,
            msgs_out: s.msgs_out,
            restarts: s.restarts,
            last_error: msgs::Text::new(&s.last_error),
            pid: std::process::id(),
            loop_p50_us: q(0.5),
            loop_p99_us: q(0.99),
            loop_samples: main.map_or(0, |h| h.count()),
            rejected: c.rejected,
            dropped: c.dropped,
            stops: c.stops,
            caps: c.caps,
            malformed,
            overflowed,
        };
        if let Ok(bytes) = msgs::codec::encode(&msgs::Msg::from(h)) {
            let _ = self.session.zenoh().put(self.key.clone(), bytes).wait();
        }
    }
}

/// Where node `id` writes its operator's compute time per tick at exit, in the run's folder
/// `dir` (read back by the supervisor).
pub fn stats_file(dir: &Path, id: &str) -> PathBuf {
    dir.join(format!("{id}.stats.json"))
}

/// Where node `id` keeps its trace in the run's folder `dir` while the run is recorded for
/// replay.
pub fn trace_file(dir: &Path, id: &str) -> PathBuf {
    dir.join(format!("{id}.trace"))
}

/// `{"compute_us": {"n", "p50_us", "p99_us", "max_us"}, "hop_us": {input: {…}}}` of node `id`,
/// for the supervisor's report.
fn write_stats(opts: &NodeOptions, id: &str, stats: &NodeStats) {
    let Some(dir) = &opts.stats_dir else { return };
    let hops: serde_json::Map<String, serde_json::Value> = stats
        .hops
        .iter()
        .flatten()
        .map(|(name, h)| (name.clone(), h.summary()))
        .collect();
    let v = serde_json::json!({ "compute_us": stats.compute.summary(), "hop_us": hops });
    let _ = std::fs::write(stats_file(dir, id), v.to_string());
}

fn write_report(opts: &NodeOptions, f: &Finish, stats: &NodeStats, pace: &crate::pace::Pace) {
    let Some(path) = &opts.report else { return };
    let v = serde_json::json!({
        "success": f.success,
        "reason": f.reason,
        "report": f.report,
        "loop_latency_us": stats.loops_json(),
        "pacing": pace.json(),
    });
    let _ = std::fs::write(path, v.to_string());
}

/// Registers SIGTERM and SIGINT to set the returned flag.
pub fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        let _ = signal_hook::flag::register(sig, flag.clone());
    }
    flag
}
