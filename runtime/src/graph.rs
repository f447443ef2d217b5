//! One machine's part of a graph as processes: `forkflow run`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use flow::supervisor::{ChildSpec, Event, Sink, Supervisor};
use flow::{Dataflow, MachineIndex, NodeKind};
use transport::{Mode, RemoteConfig, RemoteSession};
use zenoh::Wait;

/// What `forkflow run` was asked.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The dataflow file (children re-read it).
    pub dataflow: PathBuf,
    /// The machine whose nodes to run.
    pub machine: MachineIndex,
    /// Wall time × `speed` = graph time.
    pub speed: f64,
    /// The graph's tick, ms (the bridge's period).
    pub tick_ms: u64,
    /// The program that runs built-in nodes (`forkflow`, itself): `<program> node <id> …`.
    pub program: PathBuf,
    /// Where the children's reports go.
    pub work_dir: PathBuf,
    /// The command line's changes to the file, handed to every node started.
    pub overrides: flow::Overrides,
    /// Record the run here for an exact replay (`--record`): every output of this machine's
    /// nodes and every node's trace ([`crate::recording::write_run_recording`]).
    pub record: Option<PathBuf>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEnd {
    /// A node ended the run with this report (`{"success", "reason", "report"}`).
    Finished(serde_json::Value),
    /// Ctrl-C or SIGTERM.
    Interrupted,
    /// Every node exited, none with a report.
    AllExited,
}

/// The command that runs process `p` of the graph, with the node API in its environment.
fn child_spec(
    df: &Dataflow,
    p: &flow::Process,
    opts: &RunOptions,
    router: &str,
    tls: Option<&transport::tls::Tls>,
) -> ChildSpec {
    let i = p.nodes[0];
    let node = df.node(i);
    let report = opts.work_dir.join(format!("{}.report.json", p.name));
    let mut command = match &node.kind {
        NodeKind::Operator(_) => {
            let mut c = Command::new(&opts.program);
            c.arg("node");
            c.args(p.nodes.iter().map(|&n| df.node(n).id()))
                .arg("--dataflow")
                .arg(&opts.dataflow);
            c.arg("--speed")
                .arg(opts.speed.to_string())
                .arg("--tick-ms")
                .arg(opts.tick_ms.to_string())
                .args(opts.overrides.to_args());
            c.env("FORKFLOW_STATS_DIR", &opts.work_dir);
            if opts.record.is_some() {
                c.env("FORKFLOW_TRACE_DIR", &opts.work_dir);
            }
            c
        }
        NodeKind::Executable { path, args } => {
            let mut c = Command::new(df.resolve_path(path));
            c.args(args);
            c
        }
    };
    command
        .env("FORKFLOW_REPORT", &report)
        .env("FORKFLOW_ROBOT", df.robot())
        .env("FORKFLOW_DATAFLOW", &opts.dataflow)
        .env(
            "FORKFLOW_NAMESPACE",
            crate::namespace(df.robot(), &df.machines()[node.machine.0].name),
        )
        .env("FORKFLOW_ZENOH", router);
    if p.is_shared(df) {
        // Built-in operators only: they read their own ports and parameters from the file.
        let ids: Vec<&str> = p.nodes.iter().map(|&n| df.node(n).id()).collect();
        command.env("FORKFLOW_NODE", ids.join(","));
        return ChildSpec {
            id: p.name.clone(),
            command,
            restart: p.restart(df),
        };
    }
    // The node API: what an external program (and a built-in node) is told about itself.
    let inputs: Vec<String> = node
        .inputs
        .iter()
        .map(|inp| {
            let src = df.node(inp.from);
            format!(
                "{}=forkflow/{}/{}/{}:{}",
                inp.name,
                df.robot(),
                src.id(),
                src.outputs[inp.output].name,
                inp.kind
            )
        })
        .collect();
    let outputs: Vec<String> = node
        .outputs
        .iter()
        .map(|o| {
            format!(
                "{}=forkflow/{}/{}/{}:{}",
                o.name,
                df.robot(),
                node.id(),
                o.name,
                o.kind
            )
        })
        .collect();
    command
        .env("FORKFLOW_NODE", node.id())
        .env("FORKFLOW_INPUTS", inputs.join(","))
        .env("FORKFLOW_OUTPUTS", outputs.join(","))
        .env(
            "FORKFLOW_PARAMS",
            node.params
                .as_ref()
                .map(|p| p.to_string())
                .unwrap_or_else(|| "{}".into()),
        )
        .env("FORKFLOW_STATS", stats_file(opts, node.id()));
    // An external program reaches the router with the machine's certificate.
    if let Some(t) = tls {
        command
            .env("FORKFLOW_TLS_CA", &t.ca)
            .env("FORKFLOW_TLS_CERT", &t.cert)
            .env("FORKFLOW_TLS_KEY", &t.key);
    }
    ChildSpec {
        id: node.id().to_string(),
        command,
        restart: node.restart,
    }
}

fn say(sink: &Sink, line: &str) {
    if let Ok(mut w) = sink.lock() {
        let _ = writeln!(w, "[forkflow] {line}");
    }
}

/// The machine's zenoh router: it listens on the machine's endpoints (a free loopback port if
/// the file gives none), connects to the other machines', and carries its nodes' taps and
/// remote links. Endpoints written in the dataflow file are the user's choice, so addresses off
/// loopback are allowed there (never an unspecified one).
fn open_router(
    df: &Dataflow,
    m: MachineIndex,
    err: &Sink,
) -> Result<(RemoteSession, String, Option<transport::tls::Tls>), String> {
    let machine = &df.machines()[m.0];
    let (tls, note) = crate::security::machine_tls(df, m)?;
    if let Some(note) = note {
        say(err, &note);
    }
    if tls.is_none() {
        say(
            err,
            &format!(
                "WARNING: machine `{}` is `insecure: true`: its links are plain TCP, and anyone who reaches its router can read and steer the truck",
                machine.name
            ),
        );
    }
    let listen = if machine.listen.is_empty() {
        let proto = if tls.is_some() { "tls" } else { "tcp" };
        vec![format!("{proto}/127.0.0.1:0")]
    } else {
        machine.listen.clone()
    };
    let session = RemoteSession::open(&RemoteConfig {
        listen: listen.clone(),
        connect: machine.connect.clone(),
        mode: Mode::Router,
        allow_off_host: true,
        tls: tls.clone(),
        access_control: crate::security::machine_acl(df, m).map(|a| a.to_zenoh().to_string()),
        ..RemoteConfig::default()
    })
    .map_err(|e| {
        format!(
            "machine `{}`: the zenoh router cannot start on {} ({e}); is another `forkflow run` using it?",
            machine.name,
            listen.join(", ")
        )
    })?;
    let locators = session.locators();
    let router = locators
        .iter()
        .find(|l| l.starts_with("tls/127.") || l.starts_with("tcp/127."))
        .or_else(|| locators.first())
        .cloned()
        .ok_or_else(|| {
            format!(
                "machine `{}`: the zenoh router listens nowhere",
                machine.name
            )
        })?;
    Ok((session, router, tls))
}

/// What the router hears from the other machines.
enum Remote {
    Joined(String),
    Left(String),
    Report(serde_json::Value),
}

/// What keeps the machine's token and its listeners alive (dropped: undeclared).
type Watch = Vec<Box<dyn std::any::Any>>;

/// Declares this machine's liveliness token and listens for the others' and for a report.
fn watch_machines(
    session: &RemoteSession,
    df: &Dataflow,
    me: &str,
    ids: &[String],
) -> Result<(Watch, mpsc::Receiver<Remote>), String> {
    let z = session.zenoh();
    let robot = df.robot();
    // Who runs here, for `forkflow monitor`: a node in this list without a liveliness token is
    // lost (crashed, waiting for its restart, or stalled).
    let nodes = serde_json::json!({ "robot": robot, "machine": me, "nodes": ids }).to_string();
    let nodes_key = format!("{}/nodes", crate::machine_key(robot, me));
    let answer_key = nodes_key.clone();
    let queryable = z
        .declare_queryable(nodes_key.clone())
        .callback(move |query: zenoh::query::Query| {
            let _ = query.reply(answer_key.clone(), nodes.clone()).wait();
        })
        .wait()
        .map_err(|e| format!("{nodes_key}: declaring the node list: {e}"))?;
    let token = z
        .liveliness()
        .declare_token(crate::machine_key(robot, me))
        .wait()
        .map_err(|e| format!("declaring the machine's liveliness token: {e}"))?;
    let (tx, rx) = mpsc::channel();
    let prefix = crate::machine_key(robot, "");
    let me_owned = me.to_string();
    let tx_live = tx.clone();
    let live = z
        .liveliness()
        .declare_subscriber(crate::machine_key(robot, "*"))
        .history(true)
        .callback(move |sample: zenoh::sample::Sample| {
            let name = sample
                .key_expr()
                .as_str()
                .strip_prefix(&prefix)
                .unwrap_or("")
                .to_string();
            if name == me_owned || name.is_empty() {
                return;
            }
            let ev = match sample.kind() {
                zenoh::sample::SampleKind::Put => Remote::Joined(name),
                zenoh::sample::SampleKind::Delete => Remote::Left(name),
            };
            let _ = tx_live.send(ev);
        })
        .wait()
        .map_err(|e| format!("watching the other machines: {e}"))?;
    let report = z
        .declare_subscriber(crate::report_key(robot))
        .callback(move |sample: zenoh::sample::Sample| {
            // A malformed report from the network is ignored, never a panic.
            let bytes = sample.payload().to_bytes();
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&bytes)
                && v.get("success").is_some()
            {
                let _ = tx.send(Remote::Report(v));
            }
        })
        .wait()
        .map_err(|e| format!("listening for the run's report: {e}"))?;
    Ok((
        vec![
            Box::new(token),
            Box::new(live),
            Box::new(report),
            Box::new(queryable),
        ],
        rx,
    ))
}

/// Tells the other machines of the graph how the run ended. The report is said once: it waits
/// for room in the links' queues (a dropped one would leave the other side running) and goes
/// ahead of the data.
fn tell_others(session: &RemoteSession, df: &Dataflow, report: &serde_json::Value) {
    let _ = session
        .zenoh()
        .put(crate::report_key(df.robot()), report.to_string())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .priority(zenoh::qos::Priority::InteractiveHigh)
        .wait();
}

/// Where node `id` writes its operator's compute time per tick at exit.
fn stats_file(opts: &RunOptions, id: &str) -> PathBuf {
    crate::node::stats_file(&opts.work_dir, id)
}

/// Each node's figures as it wrote them at exit (a node that wrote nothing — killed, or an
/// external program — is left out): `{node: {"n", "p50_us", "p99_us", "max_us"}}`, its compute
/// per tick, and `{"<node>.<input>": {"from": "<node>/<output>", "n", "p50_us", …}}`, each local
/// hop (from the send to the reader taking the message).
fn figures_of(
    df: &Dataflow,
    opts: &RunOptions,
    ids: &[String],
) -> (serde_json::Value, serde_json::Value) {
    let (mut compute, mut hops) = (serde_json::Map::new(), serde_json::Map::new());
    for id in ids {
        let path = stats_file(opts, id);
        let Some(v) = own_file(&path)
            .then(|| std::fs::read_to_string(&path).ok())
            .flatten()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        else {
            continue;
        };
        if let Some(c) = v.get("compute_us") {
            compute.insert(id.clone(), c.clone());
        }
        let node = df.find(id).map(|i| df.node(i));
        for (input, h) in v["hop_us"].as_object().into_iter().flatten() {
            let Some(inp) = node.and_then(|n| n.inputs.iter().find(|x| &x.name == input)) else {
                continue;
            };
            let src = df.node(inp.from);
            let mut h = h.clone();
            if let Some(o) = h.as_object_mut() {
                o.insert(
                    "from".into(),
                    format!("{}/{}", src.id(), src.outputs[inp.output].name).into(),
                );
            }
            hops.insert(format!("{id}.{input}"), h);
        }
    }
    (compute.into(), hops.into())
}

/// Runs the nodes of `opts.machine` as processes until one ends the run (here or on another
/// machine of the graph), all exit, or the process is told to stop; returns how it ended.
/// Nothing is left running.
pub fn run_graph(df: &Dataflow, opts: &RunOptions) -> Result<RunEnd, String> {
    let out: Sink = Arc::new(Mutex::new(std::io::stdout()));
    let err: Sink = Arc::new(Mutex::new(std::io::stderr()));
    let stop = crate::node::stop_flag();
    transport::private::private_dir(&opts.work_dir)?;
    let machine = df.machines()[opts.machine.0].name.clone();
    let (session, router, tls) = open_router(df, opts.machine, &err)?;
    let processes = df.processes_on(opts.machine);
    let specs: Vec<ChildSpec> = processes
        .iter()
        .map(|p| child_spec(df, p, opts, &router, tls.as_ref()))
        .collect();
    // The supervisor's children are the processes; the nodes are what they run.
    let procs: Vec<String> = specs.iter().map(|s| s.id.clone()).collect();
    let ids: Vec<String> = df
        .nodes_on(opts.machine)
        .map(|i| df.node(i).id().to_string())
        .collect();
    let (_watch, remote) = watch_machines(&session, df, &machine, &ids)?;
    for p in &procs {
        let _ = std::fs::remove_file(opts.work_dir.join(format!("{p}.report.json")));
    }
    for id in &ids {
        let _ = std::fs::remove_file(stats_file(opts, id));
        remove_traces(opts, id);
    }
    let shared: Vec<String> = processes
        .iter()
        .filter(|p| p.is_shared(df))
        .map(|p| {
            let ids: Vec<&str> = p.nodes.iter().map(|&n| df.node(n).id()).collect();
            format!("process `{}`: {}", p.name, ids.join(", "))
        })
        .collect();
    say(
        &err,
        &format!(
            "starting {} node(s) on machine `{machine}` in {} process(es) (zenoh router at {router}): {}{}",
            ids.len(),
            procs.len(),
            ids.join(", "),
            if shared.is_empty() {
                String::new()
            } else {
                format!("; {}", shared.join("; "))
            }
        ),
    );
    let mut sup = Supervisor::start(specs, out, err.clone()).map_err(|e| e.to_string())?;
    let memory = MemorySampler::start();
    let mut next_sample = Instant::now();
    let mut others: Vec<String> = Vec::new();
    let mut lost: Vec<String> = Vec::new();
    let mut refused_report = false;
    let end = loop {
        if stop.load(Ordering::Relaxed) {
            say(
                &err,
                "interrupted: stopping every node (the bridge commands zero velocity)",
            );
            break RunEnd::Interrupted;
        }
        let mut finished = None;
        while let Ok(ev) = remote.try_recv() {
            match ev {
                Remote::Joined(m) => {
                    say(&err, &format!("machine `{m}` joined"));
                    lost.retain(|x| x != &m);
                    others.push(m);
                }
                Remote::Left(m) => {
                    say(
                        &err,
                        &format!(
                            "machine `{m}` lost: its nodes' outputs no longer arrive; the nodes here go on with what they last had"
                        ),
                    );
                    others.retain(|x| x != &m);
                    lost.push(m);
                }
                // Every node of a one-machine graph is here: a report from the network is
                // nobody's word but an intruder's (until the links say who sent it).
                Remote::Report(_) if df.machines().len() == 1 => {
                    if !refused_report {
                        say(
                            &err,
                            "a run report came from the network for a one-machine graph: ignored",
                        );
                        refused_report = true;
                    }
                }
                Remote::Report(v) => {
                    say(&err, "the run ended on another machine");
                    finished = Some(v);
                }
            }
        }
        for ev in sup.poll() {
            match ev {
                Event::Failed {
                    id,
                    status,
                    restart,
                } => {
                    // A shared process's nodes fail, and restart, together.
                    let shared = processes
                        .iter()
                        .find(|p| p.name == id && p.is_shared(df))
                        .map(|p| {
                            let ids: Vec<&str> = p.nodes.iter().map(|&n| df.node(n).id()).collect();
                            format!("process `{id}` (nodes {})", ids.join(", "))
                        });
                    let what = shared.clone().unwrap_or_else(|| format!("node `{id}`"));
                    match restart {
                        Some(n) => say(
                            &err,
                            &format!(
                                "{what} failed ({status}); restarting in {:.1} s (restart {n}) — the bridge's watchdog holds the forklift meanwhile",
                                sup.restart_delay().as_secs_f64()
                            ),
                        ),
                        None if is_bridge(df, opts.machine, &id) => {
                            // Nothing drives the forklift any more (and a simulated world is
                            // gone): the run ends here, failed, saying why.
                            let who = match &shared {
                                Some(p) => format!("{p}, which runs the bridge,"),
                                None => format!("the bridge `{id}`"),
                            };
                            let reason = format!(
                                "{who} failed ({status}) and is not restarted: nothing drives the forklift"
                            );
                            finished = Some(bridge_lost(&session, df, &err, reason));
                        }
                        None => say(
                            &err,
                            &format!(
                                "{what} failed ({status}); not restarted{} — the bridge's watchdog keeps the forklift stopped",
                                if shared.is_some() {
                                    " (a process restarts only when each of its nodes may)"
                                } else {
                                    ""
                                }
                            ),
                        ),
                    }
                }
                Event::Finished { id } => {
                    let path = opts.work_dir.join(format!("{id}.report.json"));
                    // Only a file the node wrote: a regular file of this user's (the work dir
                    // is private, and the run removed any before it started).
                    match own_file(&path)
                        .then(|| std::fs::read_to_string(&path).ok())
                        .flatten()
                        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                    {
                        Some(v) => {
                            tell_others(&session, df, &v);
                            finished = Some(v);
                        }
                        None => say(&err, &format!("node `{id}` exited")),
                    }
                }
            }
        }
        if Instant::now() >= next_sample {
            memory.sample(&sup, &procs);
            next_sample = Instant::now() + Duration::from_millis(500);
        }
        if let Some(mut v) = finished {
            memory.sample(&sup, &procs);
            let memory = memory.finish();
            if let Some(o) = v.as_object_mut() {
                o.insert("machine".into(), machine.clone().into());
                o.insert("memory".into(), memory.json());
                o.insert("lost_machines".into(), lost.clone().into());
            }
            break RunEnd::Finished(v);
        }
        if sup.running() == 0 && !procs.is_empty() {
            break RunEnd::AllExited;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    sup.stop(Duration::from_secs(2));
    let mut end = end;
    if let RunEnd::Finished(v) = &mut end
        && let Some(o) = v.as_object_mut()
    {
        let (compute, hops) = figures_of(df, opts, &ids);
        o.insert("compute_us".into(), compute);
        o.insert("hop_us".into(), hops);
    }
    if let Some(out) = &opts.record {
        record_run(df, opts, &machine, out, &err);
    }
    clean_shared_memory(df, &machine);
    if !others.is_empty() {
        // Give the report a moment to leave before the router closes.
        std::thread::sleep(Duration::from_millis(200));
    }
    drop(session);
    Ok(end)
}

/// Where node `id` keeps its trace while the run is recorded for replay.
fn trace_file(opts: &RunOptions, id: &str) -> PathBuf {
    crate::node::trace_file(&opts.work_dir, id)
}

/// The recording of a run recorded for replay, made from its nodes' trace files; said how it went.
fn record_run(df: &Dataflow, opts: &RunOptions, machine: &str, out: &Path, err: &Sink) {
    let traced: Vec<(String, PathBuf)> = df
        .nodes_on(opts.machine)
        .filter(|&i| df.node(i).operator().is_some())
        .map(|i| {
            let id = df.node(i).id().to_string();
            let file = trace_file(opts, &id);
            (id, file)
        })
        .collect();
    let started = Instant::now();
    let metadata = run_metadata(df, opts, machine);
    // Which output feeds each input of this machine's nodes (inputs from another machine are
    // kept whole: their sender is not recorded here).
    let mut sources = std::collections::HashMap::new();
    for (to, inp) in df.links() {
        let (dst, src) = (df.node(to), df.node(inp.from));
        if dst.machine == opts.machine && src.machine == opts.machine {
            sources.insert(
                (dst.id().to_string(), inp.name.clone()),
                format!(
                    "forkflow/{}/{}/{}",
                    df.robot(),
                    src.id(),
                    src.outputs[inp.output].name
                ),
            );
        }
    }
    match crate::recording::write_run_recording(out, df.robot(), &traced, &sources, metadata) {
        Ok(r) => {
            say(
                err,
                &format!(
                    "recorded {}: {} messages on {} topics, {} of them the traces of {} node(s) ({} inputs by reference to the output that sent them; {:.1} s to write)",
                    r.path.display(),
                    r.messages,
                    r.channels,
                    r.trace_events,
                    traced.len(),
                    r.by_reference,
                    started.elapsed().as_secs_f64()
                ),
            );
            for (node, n) in &r.cut {
                say(
                    err,
                    &format!(
                        "the trace of {node} was cut {n} time(s) (killed and restarted): what it sent after its last write is not in the recording, and the replay compares up to there"
                    ),
                );
            }
            if !r.unfinished.is_empty() {
                say(
                    err,
                    &format!(
                        "warning: the trace of {} does not reach its stop (killed?): a replay of its last moments is incomplete",
                        r.unfinished.join(", ")
                    ),
                );
            }
        }
        Err(e) => say(err, &format!("error: the recording failed: {e}")),
    }
    for (id, _) in &traced {
        remove_traces(opts, id);
    }
}

/// Removes the trace files of node `id`'s lives.
fn remove_traces(opts: &RunOptions, id: &str) {
    let first = trace_file(opts, id);
    for life in 0.. {
        if std::fs::remove_file(crate::recording::life_file(&first, life)).is_err() {
            break;
        }
    }
}

/// The `forkflow.run` metadata of a recorded run: what `forkflow replay` rebuilds the graph from.
fn run_metadata(
    df: &Dataflow,
    opts: &RunOptions,
    machine: &str,
) -> std::collections::BTreeMap<String, String> {
    let file = std::fs::canonicalize(&opts.dataflow).unwrap_or_else(|_| opts.dataflow.clone());
    [
        ("dataflow", file.display().to_string()),
        ("dataflow_yaml", df.source().text().to_string()),
        (
            "overrides",
            serde_json::to_string(&opts.overrides.to_args()).unwrap_or_default(),
        ),
        ("robot", df.robot().to_string()),
        ("machine", machine.to_string()),
        ("speed", opts.speed.to_string()),
        ("tick_ms", opts.tick_ms.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// The run's end when the process of the bridge failed for good: said, told to the other
/// machines, failed.
fn bridge_lost(
    session: &RemoteSession,
    df: &Dataflow,
    err: &Sink,
    reason: String,
) -> serde_json::Value {
    say(err, &reason);
    let v = serde_json::json!({
        "success": false,
        "reason": reason,
        "report": serde_json::Value::Null,
    });
    tell_others(session, df, &v);
    v
}

/// Whether process `name` of machine `m` runs the graph's bridge to the drive (the simulated
/// forklift or the CAN bus).
fn is_bridge(df: &Dataflow, m: MachineIndex, name: &str) -> bool {
    df.processes_on(m)
        .iter()
        .filter(|p| p.name == name)
        .flat_map(|p| p.nodes.iter())
        .filter_map(|&i| df.node(i).operator())
        .any(|op| matches!(op, "sim_bridge" | "can_bridge"))
}

/// Resident memory of the machine's processes (the nodes and this supervisor), sampled while
/// the graph runs: each one's peak (`VmHWM`) and the peak and last of the whole machine's
/// proportional set size (`Pss`: shared memory is counted once, split between its users).
#[derive(Debug, Default)]
struct Memory {
    peak_kb: Vec<(String, u64)>,
    first_total_pss_kb: Option<u64>,
    peak_total_pss_kb: u64,
    last_total_pss_kb: u64,
    samples: u64,
    started: Option<Instant>,
    /// The machine's total PSS at each whole minute of the run (a soak's drift), at most a day.
    by_minute_kb: Vec<u64>,
}

/// [`Memory`] sampled on a thread of its own that gives way to the control loop
/// ([`crate::background_thread`]): reading a process's `smaps_rollup` walks its page tables,
/// which for processes mapping shared memory costs as much as a node's tick.
struct MemorySampler {
    tx: Option<mpsc::SyncSender<Vec<(String, u32)>>>,
    thread: Option<std::thread::JoinHandle<Memory>>,
}

impl MemorySampler {
    fn start() -> Self {
        // A sample asked for while the thread is still behind on two is skipped.
        let (tx, rx) = mpsc::sync_channel::<Vec<(String, u32)>>(2);
        let thread = std::thread::Builder::new()
            .name("memory".into())
            .spawn(move || {
                crate::background_thread();
                let mut m = Memory::default();
                while let Ok(pids) = rx.recv() {
                    m.sample(&pids);
                }
                m
            })
            .ok();
        Self {
            tx: Some(tx),
            thread,
        }
    }

    /// Asks for a sample of the supervisor's processes `procs` (and this one).
    fn sample(&self, sup: &Supervisor, procs: &[String]) {
        let pids = procs
            .iter()
            .filter_map(|id| sup.pid(id).map(|p| (id.clone(), p)))
            .chain(std::iter::once((
                "forkflow-run".to_string(),
                std::process::id(),
            )))
            .collect();
        if let Some(tx) = &self.tx {
            let _ = tx.try_send(pids);
        }
    }

    /// Every sample asked for taken: the figures.
    fn finish(mut self) -> Memory {
        self.tx = None;
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }
}

impl Memory {
    fn sample(&mut self, pids: &[(String, u32)]) {
        let mut total = 0u64;
        let mut seen = 0;
        for (id, pid) in pids.iter().map(|(id, p)| (id.as_str(), *p)) {
            if let Some(hwm) = proc_kb(pid, "status", "VmHWM:") {
                match self.peak_kb.iter_mut().find(|(n, _)| n == id) {
                    Some((_, p)) => *p = (*p).max(hwm),
                    None => self.peak_kb.push((id.to_string(), hwm)),
                }
            }
            if let Some(pss) = proc_kb(pid, "smaps_rollup", "Pss:") {
                total += pss;
                seen += 1;
            }
        }
        if seen == 0 {
            return;
        }
        self.samples += 1;
        let started = *self.started.get_or_insert_with(Instant::now);
        let minute = (started.elapsed().as_secs() / 60) as usize;
        if minute >= self.by_minute_kb.len() && self.by_minute_kb.len() < 24 * 60 {
            self.by_minute_kb.push(total);
        }
        self.first_total_pss_kb.get_or_insert(total);
        self.peak_total_pss_kb = self.peak_total_pss_kb.max(total);
        self.last_total_pss_kb = total;
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "peak_rss_kb": serde_json::Value::Object(
                self.peak_kb.iter().map(|(n, k)| (n.clone(), (*k).into())).collect()
            ),
            "total_pss_kb": {
                "first": self.first_total_pss_kb,
                "peak": self.peak_total_pss_kb,
                "last": self.last_total_pss_kb,
                "samples": self.samples,
                "by_minute": self.by_minute_kb,
            },
        })
    }
}

/// A `kB` field of `/proc/<pid>/<file>`.
fn proc_kb(pid: u32, file: &str, field: &str) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/{file}")).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
}

/// Removes what this robot's nodes left in shared memory (dead nodes' resources, and the
/// namespace itself once no node is left in it).
fn clean_shared_memory(df: &Dataflow, machine: &str) {
    if let Ok(cfg) = transport::LocalConfig::new(&crate::namespace(df.robot(), machine)) {
        drop(transport::Local::open(&cfg, "forkflow-supervisor"));
        let _ = transport::Local::purge_namespace(&cfg);
    }
}

/// A machine of a robot running on this computer: while it is held, another `forkflow run` of
/// the same robot and machine here is refused (the two would share one shared-memory namespace,
/// and each would clean up after the other). Held by an exclusive lock on a file in this user's
/// private directory ([`transport::private::runtime_dir`]; the file opened without following a
/// link), which the system lets go when the process ends, however it ends.
#[derive(Debug)]
pub struct Claim {
    _file: std::fs::File,
}

/// Claims machine `m` of `df`'s robot on this computer, or says who holds it.
pub fn claim(df: &Dataflow, m: MachineIndex) -> Result<Claim, String> {
    use std::io::{Read, Seek, Write};
    use std::os::unix::fs::OpenOptionsExt;
    let machine = &df.machines()[m.0].name;
    let dir = transport::private::runtime_dir()?;
    let path = dir.join(format!("{}.lock", crate::namespace(df.robot(), machine)));
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {
            let _ = file.set_len(0);
            let _ = write!(file, "{}", std::process::id());
            Ok(Claim { _file: file })
        }
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut pid = String::new();
            let _ = file.rewind();
            let _ = file.read_to_string(&mut pid);
            Err(format!(
                "robot `{}` machine `{machine}` is already running on this computer (process {}); give this run another robot id (`--robot`)",
                df.robot(),
                if pid.is_empty() { "?" } else { pid.trim() }
            ))
        }
        Err(std::fs::TryLockError::Error(e)) => Err(format!("{}: {e}", path.display())),
    }
}

/// Whether `path` is a regular file (not a link) of this user's.
fn own_file(path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::symlink_metadata(path)
        .is_ok_and(|m| m.file_type().is_file() && m.uid() == transport::private::uid())
}

/// The default place for the children's reports and traces: a directory of this run's own in
/// this user's private directory ([`transport::private::runtime_dir`]).
pub fn default_work_dir(dataflow: &Path, robot: &str) -> Result<PathBuf, String> {
    let stem = dataflow
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(transport::private::runtime_dir()?.join(format!("{robot}-{stem}-{}", std::process::id())))
}
