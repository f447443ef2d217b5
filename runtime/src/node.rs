//! One node as a process: `forkflow node <id> --dataflow <file>`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use flow::{Dataflow, Diagnostic, Finish, NodeContext, NodeKind, Outputs, Registry};
use transport::{LinkName, Local, LocalConfig, LocalPublisher, LocalQos, LocalSubscriber, Waiter};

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
}

impl Default for NodeOptions {
    fn default() -> Self {
        Self {
            speed: 1.0,
            tick: Duration::from_millis(50),
            report: None,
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

/// Runs node `id` of `df` until its operator ends the run or `stop` is set.
pub fn run_node(
    df: &Dataflow,
    registry: &Registry,
    id: &str,
    opts: &NodeOptions,
    stop: Arc<AtomicBool>,
) -> Result<NodeExit, NodeError> {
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
    let mut op = factory(&NodeContext {
        dataflow: df,
        node: ni,
    })
    .map_err(NodeError::Config)?;

    let link_err = |what: String| NodeError::Link {
        node: id.to_string(),
        what,
    };
    let cfg =
        LocalConfig::new(&crate::namespace(df.robot())).map_err(|e| link_err(e.to_string()))?;
    let local = Local::open(&cfg, id).map_err(|e| link_err(e.to_string()))?;
    let qos = LocalQos::default();
    let mut publishers: Vec<(String, LocalPublisher)> = Vec::new();
    for o in &node.outputs {
        let name = LinkName::new(df.robot(), id, &o.name).map_err(|e| link_err(e.to_string()))?;
        let p = local
            .publisher(&name, o.kind, &qos)
            .map_err(|e| link_err(e.to_string()))?;
        publishers.push((o.name.clone(), p));
    }
    let mut subscribers: Vec<(String, LocalSubscriber)> = Vec::new();
    for inp in &node.inputs {
        let src = df.node(inp.from);
        if src.machine != node.machine {
            return Err(link_err(format!(
                "input `{}` comes from `{}` on machine `{}`: links between machines are not built yet",
                inp.name,
                src.id(),
                df.machines()[src.machine.0].name
            )));
        }
        let name = LinkName::new(df.robot(), src.id(), &src.outputs[inp.output].name)
            .map_err(|e| link_err(e.to_string()))?;
        let s = local
            .subscriber(&name, inp.kind, &qos)
            .map_err(|e| link_err(e.to_string()))?;
        subscribers.push((inp.name.clone(), s));
    }
    let waiter = Waiter::new().map_err(|e| link_err(e.to_string()))?;
    let mut list = waiter.list();
    for (_, s) in &subscribers {
        list.add_local(s).map_err(|e| link_err(e.to_string()))?;
    }

    let mut out = Outputs::new(node.outputs.iter().map(|o| o.name.clone()).collect());
    let period = Duration::from_secs_f64(opts.tick.as_secs_f64() / opts.speed.max(1e-3));
    let mut next_tick = Instant::now();
    let fail = |error: flow::OpError| NodeError::Operator {
        node: id.to_string(),
        error,
    };
    let flush = |out: &mut Outputs| -> Result<(), NodeError> {
        if let Some(e) = out.take_error() {
            return Err(fail(e));
        }
        for (name, msg) in out.drain() {
            if let Some((_, p)) = publishers.iter().find(|(n, _)| n == name) {
                // One copy into a loaned shared-memory block; readers use it in place.
                p.send_copy(msg.as_ref())
                    .map_err(|e| link_err(e.to_string()))?;
            }
        }
        Ok(())
    };
    let mut ready: Vec<usize> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let timeout = next_tick
            .saturating_duration_since(Instant::now())
            .min(Duration::from_millis(100));
        ready.clear();
        list.wait(timeout, |i| {
            if !ready.contains(&i) {
                ready.push(i); // an input can be signalled twice in one wait
            }
        })
        .map_err(|e| link_err(e.to_string()))?;
        for &i in &ready {
            let (name, sub) = &subscribers[i];
            while let Ok(Some(sample)) = sub.receive() {
                op.on_input(name, sample.msg(), &mut out).map_err(fail)?;
                flush(&mut out)?;
            }
        }
        let now = Instant::now();
        if now >= next_tick {
            op.on_tick(&mut out).map_err(fail)?;
            flush(&mut out)?;
            next_tick += period;
            if next_tick < now {
                next_tick = now + period; // fell behind: do not burst to catch up
            }
        }
        if let Some(f) = out.take_finish() {
            write_report(opts, &f);
            op.on_stop(&mut out);
            flush(&mut out)?;
            return Ok(NodeExit::Finished(f));
        }
    }
    op.on_stop(&mut out);
    flush(&mut out)?;
    Ok(NodeExit::Stopped)
}

fn write_report(opts: &NodeOptions, f: &Finish) {
    let Some(path) = &opts.report else { return };
    let v = serde_json::json!({ "success": f.success, "reason": f.reason, "report": f.report });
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
