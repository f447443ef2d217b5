//! One node as a process: `forkflow node <id> --dataflow <file>`.

use std::path::PathBuf;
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
    /// Where to write the run's report if this node ends the run (set by the supervisor).
    pub report: Option<PathBuf>,
    /// Where to write, at exit, the operator's compute time per tick (set by the supervisor).
    pub stats: Option<PathBuf>,
    /// The zenoh endpoint of this machine's router (the supervisor's); default: the machine's
    /// first listen endpoint in the dataflow file.
    pub router: Option<String>,
    /// How many times the supervisor restarted this node before (reported in its health).
    pub restarts: u32,
    /// The run is recorded for an exact replay (`forkflow run --record`): the node writes every
    /// call its operator gets and every message it sends to this file (a restarted node to
    /// [`crate::recording::life_file`]; [`crate::recording::Tracer`]); the supervisor makes the
    /// recording of them at the end.
    pub trace: Option<PathBuf>,
}

impl Default for NodeOptions {
    fn default() -> Self {
        Self {
            speed: 1.0,
            tick: Duration::from_millis(50),
            report: None,
            stats: None,
            router: None,
            restarts: 0,
            trace: None,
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
    let (ni, mut op, binding) = build(df, registry, id)?;
    let mut io = NodeIo::open(df, ni, opts, &binding)?;
    let waiter = Waiter::new().map_err(|e| io.link_err(e))?;
    let mut list = waiter.list();
    for input in &io.inputs {
        match &input.link {
            InputPort::Local(s) => list.add_local(s),
            InputPort::Remote(s) => list.add_remote(s),
        }
        .map_err(|e| io.link_err(e))?;
    }
    io.trace(TraceEvent::Start);
    let mut out = binding.outputs();
    let mut stats = NodeStats {
        restarts: opts.restarts,
        ..NodeStats::default()
    };
    let mut pace = crate::pace::Pace::new(opts.speed, opts.tick);
    let exit = drive(
        &mut *op, &io, &mut list, &mut out, &mut stats, &mut pace, opts, &stop,
    )?;
    drop(list);
    if let NodeExit::Finished(f) = &exit {
        write_report(opts, f, &stats, &pace);
    }
    write_stats(opts, &stats);
    io.trace(TraceEvent::Stop);
    op.on_stop(&mut out);
    io.flush(&mut out, &mut stats)?;
    if let Some(t) = io.tracer.take() {
        t.close().map_err(|e| io.link_err(e))?;
    }
    Ok(exit)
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
        let remote_inputs = node
            .inputs
            .iter()
            .filter(|inp| df.node(inp.from).machine != node.machine)
            .count();
        let zenoh = match open_zenoh(df, node, opts) {
            Ok(s) => Some(s),
            Err(e) if remote_inputs > 0 => return Err(link_err(e)),
            Err(e) => {
                eprintln!("warning: {e}; this node runs without monitoring taps");
                None
            }
        };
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
            publishers.push(Publisher { local: p, tap });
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
        let tracer = match &opts.trace {
            Some(path) => Some(
                crate::recording::Tracer::open(&crate::recording::life_file(path, opts.restarts))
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
    /// waits for a tap's encoding), then the trace's copy, then the taps.
    fn flush(&self, out: &mut Outputs, stats: &mut NodeStats) -> Result<(), NodeError> {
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
            self.publishers[*k]
                .local
                .send_copy(msg.as_ref())
                .map_err(|e| self.link_err(e))?;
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
    op: &mut dyn Operator,
    io: &NodeIo,
    input: &WiredInput,
    msg: msgs::MsgRef<'_>,
    out: &mut Outputs,
    stats: &mut NodeStats,
) -> Result<(), NodeError> {
    stats.received(&input.name, msg.header().stamp_ns);
    if io.tracer.is_some() {
        io.trace(TraceEvent::Input {
            input: input.name.clone(),
            msg: msg.to_owned(),
        });
    }
    let started = Instant::now();
    let r = op.on_input(input.port, msg, out);
    stats.computed(started.elapsed(), false);
    r.map_err(|error| NodeError::Operator {
        node: io.node.clone(),
        error,
    })
}

/// The node's loop: what arrives goes to the operator as it comes, a tick every period, health
/// once a second; until the operator ends the run or `stop` is set. Above real time a tick the
/// operator holds ([`Operator::awaiting`]) waits for what it awaits, up to the bound it gives.
#[allow(clippy::too_many_arguments)]
fn drive(
    op: &mut dyn Operator,
    io: &NodeIo,
    list: &mut transport::WaitList<'_>,
    out: &mut Outputs,
    stats: &mut NodeStats,
    pace: &mut crate::pace::Pace,
    opts: &NodeOptions,
    stop: &AtomicBool,
) -> Result<NodeExit, NodeError> {
    let fail = |node: &str, error: flow::OpError| NodeError::Operator {
        node: node.to_string(),
        error,
    };
    let period = Duration::from_secs_f64(opts.tick.as_secs_f64() / opts.speed.max(1e-3));
    let mut next_tick = Instant::now();
    let mut next_health = Instant::now();
    // While the due tick is held for the operator's answer: until when at the latest.
    let mut held_until: Option<Instant> = None;
    let mut ready: Vec<usize> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let timeout = held_until
            .unwrap_or(next_tick)
            .saturating_duration_since(Instant::now())
            .min(Duration::from_millis(100));
        ready.clear();
        list.wait(timeout, |i| {
            if !ready.contains(&i) {
                ready.push(i); // an input can be signalled twice in one wait
            }
        })
        .map_err(|e| io.link_err(e))?;
        for &i in &ready {
            let input = &io.inputs[i];
            loop {
                match &input.link {
                    InputPort::Local(sub) => match sub.receive() {
                        // Read in place from its shared-memory block.
                        Ok(Some(sample)) => deliver(op, io, input, sample.msg(), out, stats)?,
                        _ => break,
                    },
                    InputPort::Remote(sub) => match sub.try_recv() {
                        Some(msg) => deliver(op, io, input, msg.as_ref(), out, stats)?,
                        None => break,
                    },
                }
                io.flush(out, stats)?;
            }
        }
        let now = Instant::now();
        // Asked only of a due tick, and only above real time.
        let awaits = (now >= next_tick && pace.waits())
            .then(|| op.awaiting())
            .flatten();
        let hold = awaits.is_some_and(|bound| now < *held_until.get_or_insert(next_tick + bound));
        if now >= next_tick && !hold {
            let waited = match held_until.take() {
                Some(_) => now - next_tick,
                None => Duration::ZERO,
            };
            pace.tick(now, waited);
            io.trace(TraceEvent::Tick);
            let started = Instant::now();
            let r = op.on_tick(out);
            stats.computed(started.elapsed(), true);
            r.map_err(|e| fail(&io.node, e))?;
            io.flush(out, stats)?;
            next_tick += period;
            if next_tick < now {
                next_tick = now + period; // fell behind (or waited): do not burst to catch up
            }
        }
        if now >= next_health {
            if let Some(h) = &io.health {
                h.publish(stats, op.counters(), io.dropped_on_links());
            }
            if let Some(line) = pace.slow_line(now) {
                eprintln!("{line}");
            }
            next_health = now + Duration::from_secs(1);
        }
        if let Some(f) = out.take_finish() {
            return Ok(NodeExit::Finished(f));
        }
    }
    Ok(NodeExit::Stopped)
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

/// `{"compute_us": {"n", "p50_us", "p99_us", "max_us"}}`, for the supervisor's report.
fn write_stats(opts: &NodeOptions, stats: &NodeStats) {
    let Some(path) = &opts.stats else { return };
    let v = serde_json::json!({ "compute_us": stats.compute.summary() });
    let _ = std::fs::write(path, v.to_string());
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
