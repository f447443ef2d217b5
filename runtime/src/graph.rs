//! One machine's part of a graph as processes: `forkflow run`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use flow::supervisor::{ChildSpec, Event, Sink, Supervisor};
use flow::{Dataflow, MachineIndex, NodeKind};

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

fn child_spec(df: &Dataflow, i: flow::NodeIndex, opts: &RunOptions) -> ChildSpec {
    let node = df.node(i);
    let report = opts.work_dir.join(format!("{}.report.json", node.id()));
    let mut command = match &node.kind {
        NodeKind::Operator(_) => {
            let mut c = Command::new(&opts.program);
            c.arg("node")
                .arg(node.id())
                .arg("--dataflow")
                .arg(&opts.dataflow);
            c.arg("--speed")
                .arg(opts.speed.to_string())
                .arg("--tick-ms")
                .arg(opts.tick_ms.to_string());
            c
        }
        NodeKind::Executable { path, args } => {
            let mut c = Command::new(df.resolve_path(path));
            c.args(args);
            c
        }
    };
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
        .env("FORKFLOW_ROBOT", df.robot())
        .env("FORKFLOW_DATAFLOW", &opts.dataflow)
        .env("FORKFLOW_NAMESPACE", crate::namespace(df.robot()))
        .env("FORKFLOW_INPUTS", inputs.join(","))
        .env("FORKFLOW_OUTPUTS", outputs.join(","))
        .env(
            "FORKFLOW_PARAMS",
            node.params
                .as_ref()
                .map(|p| p.to_string())
                .unwrap_or_else(|| "{}".into()),
        )
        .env("FORKFLOW_REPORT", &report);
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

/// Runs the nodes of `opts.machine` as processes until one ends the run, all exit, or the
/// process is told to stop; returns how it ended. Nothing is left running.
pub fn run_graph(df: &Dataflow, opts: &RunOptions) -> Result<RunEnd, String> {
    let out: Sink = Arc::new(Mutex::new(std::io::stdout()));
    let err: Sink = Arc::new(Mutex::new(std::io::stderr()));
    let stop = crate::node::stop_flag();
    std::fs::create_dir_all(&opts.work_dir)
        .map_err(|e| format!("{}: {e}", opts.work_dir.display()))?;
    let specs: Vec<ChildSpec> = df
        .nodes_on(opts.machine)
        .map(|i| child_spec(df, i, opts))
        .collect();
    let ids: Vec<String> = specs.iter().map(|s| s.id.clone()).collect();
    for id in &ids {
        let _ = std::fs::remove_file(opts.work_dir.join(format!("{id}.report.json")));
    }
    say(
        &err,
        &format!(
            "starting {} node(s) on machine `{}`: {}",
            ids.len(),
            df.machines()[opts.machine.0].name,
            ids.join(", ")
        ),
    );
    let mut sup = Supervisor::start(specs, out, err.clone()).map_err(|e| e.to_string())?;
    let end = loop {
        if stop.load(Ordering::Relaxed) {
            say(
                &err,
                "interrupted: stopping every node (the bridge commands zero velocity)",
            );
            break RunEnd::Interrupted;
        }
        let mut finished = None;
        for ev in sup.poll() {
            match ev {
                Event::Failed {
                    id,
                    status,
                    restart,
                } => match restart {
                    Some(n) => say(
                        &err,
                        &format!("node `{id}` failed ({status}); restarting ({n})"),
                    ),
                    None => say(
                        &err,
                        &format!(
                            "node `{id}` failed ({status}); not restarted — the bridge's watchdog keeps the forklift stopped"
                        ),
                    ),
                },
                Event::Finished { id } => {
                    let path = opts.work_dir.join(format!("{id}.report.json"));
                    match std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| serde_json::from_str(&t).ok())
                    {
                        Some(v) => finished = Some(v),
                        None => say(&err, &format!("node `{id}` exited")),
                    }
                }
            }
        }
        if let Some(v) = finished {
            break RunEnd::Finished(v);
        }
        if sup.running() == 0 {
            break RunEnd::AllExited;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    sup.stop(Duration::from_secs(2));
    clean_shared_memory(df);
    Ok(end)
}

/// Removes what this robot's nodes left in shared memory (dead nodes' resources, and the
/// namespace itself once no node is left in it).
fn clean_shared_memory(df: &Dataflow) {
    if let Ok(cfg) = transport::LocalConfig::new(&crate::namespace(df.robot())) {
        drop(transport::Local::open(&cfg, "forkflow-supervisor"));
        let _ = transport::Local::purge_namespace(&cfg);
    }
}

/// The default place for the children's reports.
pub fn default_work_dir(dataflow: &Path, robot: &str) -> PathBuf {
    let stem = dataflow
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    std::env::temp_dir().join(format!("forkflow-{robot}-{stem}-{}", std::process::id()))
}
