//! `forkflow bench loop`: where the control loop's time goes. The graph's scenario runs once in
//! process (each node's compute per tick, [`stack::bench::sim`]) and then as processes
//! (`forkflow run --json`: each node's compute per tick as it measured it, and the bridge's scan
//! → command latency), once with the file's processes and once with every node in one process
//! (`--process *=stack`); side by side, with what the runtime adds: the loop's p99 as processes
//! over the in-process tick's p99 (the sum of every node's compute in a tick).

use std::path::Path;
use std::process::{Command, Stdio};

use flow::Dataflow;
use stack::bench::sim::{Budget, budget, median};

use crate::exit;

/// What the runtime may add to the in-process tick's p99 (the goal).
const GOAL_RATIO: f64 = 1.5;
/// The loop's p99 goal as processes at `--speed 1`, µs.
const GOAL_LOOP_P99_US: f64 = 2000.0;

/// One run as processes: each node's compute per tick (p50, p99, µs) and the loop's p50/p99.
#[derive(Debug, Clone, Default)]
struct ProcessRun {
    nodes: Vec<(String, f64, f64)>,
    /// Each local hop: ("<node>.<input>", "<node>/<output>", p50, p99).
    hops: Vec<(String, String, f64, f64)>,
    loop_p50_us: f64,
    loop_p99_us: f64,
    loops: u64,
    /// Times the bridge's watchdog held the forklift (no fresh command in time).
    watchdog_stops: u64,
}

/// Reads `forkflow run --json`'s line.
fn parse_run(out: &str) -> Option<ProcessRun> {
    let line = out.lines().rev().find(|l| l.starts_with('{'))?;
    let v: serde_json::Value = serde_json::from_str(line).ok()?;
    let nodes = v["compute_us"]
        .as_object()?
        .iter()
        .map(|(id, h)| {
            (
                id.clone(),
                h["p50_us"].as_f64().unwrap_or(0.0),
                h["p99_us"].as_f64().unwrap_or(0.0),
            )
        })
        .collect();
    let hops = v["hop_us"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(to, h)| {
            (
                to.clone(),
                h["from"].as_str().unwrap_or("").to_string(),
                h["p50_us"].as_f64().unwrap_or(0.0),
                h["p99_us"].as_f64().unwrap_or(0.0),
            )
        })
        .collect();
    let l = &v["loop_latency_us"]["cmd"];
    Some(ProcessRun {
        nodes,
        hops,
        loop_p50_us: l["p50_us"].as_f64()?,
        loop_p99_us: l["p99_us"].as_f64()?,
        loops: l["n"].as_u64().unwrap_or(0),
        watchdog_stops: v["watchdog_stops"].as_array().map_or(0, |w| w.len() as u64),
    })
}

/// `forkflow bench loop`: 0 when every run went through, 1 otherwise.
pub fn run(dataflow: &Path, speed: f64, rounds: usize, json: bool) -> u8 {
    if !(speed.is_finite() && speed > 0.0) || rounds == 0 {
        eprintln!("error: --speed must be a number above 0 and --rounds at least 1");
        return exit::BAD_INPUT;
    }
    let registry = crate::registry();
    let df = match Dataflow::load(dataflow, &registry) {
        Ok(df) => df,
        Err(e) => return exit::report(&e),
    };
    if df.machines().len() != 1 {
        eprintln!(
            "error: {}: bench loop runs a one-machine graph ({} machines)",
            dataflow.display(),
            df.machines().len()
        );
        return exit::BAD_INPUT;
    }
    let scenario = match stack::scenario::graph_scenario(&df) {
        Ok(s) => s,
        Err(e) => return exit::report(&e),
    };
    // In process: the nodes' own compute, nothing else.
    let inproc = match stack::run_scenario(
        &df,
        &registry,
        &scenario,
        &mut |_: u64, _: &str, _: &str, _: &msgs::Msg| {},
    ) {
        Ok(r) => budget(&r),
        Err(e) => return exit::report(&e),
    };
    let program = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: cannot find the forkflow program: {e}");
            return exit::FAILED;
        }
    };
    // The file's processes (one per node unless it groups them), then every node in one process
    // (`--process *=stack`), in turn round by round so a drift of the machine hits both alike.
    let modes: [(&str, &[&str]); 2] = [
        ("the file's processes", &[]),
        ("one process", &["--process", "*=stack"]),
    ];
    let mut runs: Vec<Vec<ProcessRun>> = vec![Vec::new(); modes.len()];
    for round in 0..rounds {
        for (m, (name, args)) in modes.iter().enumerate() {
            if !json {
                eprintln!(
                    "bench loop: run {} of {rounds}, {name} (--speed {speed})",
                    round + 1
                );
            }
            let out = Command::new(&program)
                .arg("run")
                .arg(dataflow)
                .args(*args)
                .arg("--speed")
                .arg(speed.to_string())
                .arg("--json")
                .stdin(Stdio::null())
                .stderr(Stdio::null())
                .output();
            match out
                .ok()
                .and_then(|o| parse_run(&String::from_utf8_lossy(&o.stdout)))
            {
                Some(r) => runs[m].push(r),
                None => {
                    eprintln!("error: run {} ({name}) gave no report", round + 1);
                    return exit::FAILED;
                }
            }
        }
    }
    let modes: Vec<(&str, Vec<ProcessRun>)> = modes.iter().map(|m| m.0).zip(runs).collect();
    report(&inproc, &modes, speed, json);
    exit::OK
}

/// A mode's figures: the median over its runs.
struct Medians<'a> {
    runs: &'a [ProcessRun],
    loop_p50: f64,
    loop_p99: f64,
    loops: u64,
    watchdog_stops: u64,
    ratio: f64,
}

impl<'a> Medians<'a> {
    fn of(runs: &'a [ProcessRun], inproc: &Budget) -> Self {
        let over = |f: fn(&ProcessRun) -> f64| median_over(runs, |r| Some(f(r))).unwrap_or(0.0);
        let loop_p99 = over(|r| r.loop_p99_us);
        Self {
            runs,
            loop_p50: over(|r| r.loop_p50_us),
            loop_p99,
            loops: runs.iter().map(|r| r.loops).sum(),
            watchdog_stops: runs.iter().map(|r| r.watchdog_stops).sum(),
            ratio: if inproc.tick_p99_us > 0.0 {
                loop_p99 / inproc.tick_p99_us
            } else {
                f64::INFINITY
            },
        }
    }

    /// Hop `to`'s (p50, p99): the medians over the runs.
    fn hop(&self, to: &str) -> (Option<f64>, Option<f64>) {
        let of = |pick: fn(&(String, String, f64, f64)) -> f64| {
            median_over(self.runs, |r| r.hops.iter().find(|h| h.0 == to).map(pick))
        };
        (of(|h| h.2), of(|h| h.3))
    }

    /// Node `id`'s figure (`pick`: p50 or p99) as processes: the median over the runs.
    fn node(&self, id: &str, pick: fn(&(String, f64, f64)) -> f64) -> Option<f64> {
        median_over(self.runs, |r| r.nodes.iter().find(|n| n.0 == id).map(pick))
    }
}

/// The median of `f` over the runs that have it.
fn median_over(runs: &[ProcessRun], f: impl Fn(&ProcessRun) -> Option<f64>) -> Option<f64> {
    median(&runs.iter().filter_map(f).collect::<Vec<_>>())
}

/// Every hop a mode's runs measured: ("<node>.<input>", "<node>/<output>"), by name.
fn hop_names(m: &Medians<'_>) -> Vec<(String, String)> {
    let mut names: Vec<(String, String)> = m
        .runs
        .iter()
        .flat_map(|r| r.hops.iter().map(|h| (h.0.clone(), h.1.clone())))
        .collect();
    names.sort();
    names.dedup();
    names
}

fn report(inproc: &Budget, modes: &[(&str, Vec<ProcessRun>)], speed: f64, json: bool) {
    let ms: Vec<(&str, Medians<'_>)> = modes
        .iter()
        .map(|(name, runs)| (*name, Medians::of(runs, inproc)))
        .collect();
    if json {
        let mode = |m: &Medians<'_>| {
            let nodes: Vec<serde_json::Value> = inproc
                .nodes
                .iter()
                .map(|n| {
                    serde_json::json!({
                        "id": n.id,
                        "in_process_p50_us": n.p50_us,
                        "in_process_p99_us": n.p99_us,
                        "processes_p50_us": m.node(&n.id, |x| x.1),
                        "processes_p99_us": m.node(&n.id, |x| x.2),
                    })
                })
                .collect();
            let hops: serde_json::Map<String, serde_json::Value> = hop_names(m)
                .into_iter()
                .map(|(to, from)| {
                    let (p50, p99) = m.hop(&to);
                    (
                        to,
                        serde_json::json!({ "from": from, "p50_us": p50, "p99_us": p99 }),
                    )
                })
                .collect();
            serde_json::json!({
                "hops": hops,
                "loop_p50_us": m.loop_p50,
                "loop_p99_us": m.loop_p99,
                "loops": m.loops,
                "watchdog_stops": m.watchdog_stops,
                "runtime_ratio_p99": m.ratio,
                "nodes": nodes,
            })
        };
        let mut v = serde_json::json!({
            "speed": speed,
            "rounds": ms[0].1.runs.len(),
            "in_process_tick_p50_us": inproc.tick_p50_us,
            "in_process_tick_p99_us": inproc.tick_p99_us,
            "one_process": mode(&ms[1].1),
        });
        // The file's processes at the top level, as before there were two modes.
        if let (Some(o), serde_json::Value::Object(file)) = (v.as_object_mut(), mode(&ms[0].1)) {
            o.extend(file);
        }
        println!("{v}");
        return;
    }
    println!(
        "bench loop: compute per tick in process and as processes (--speed {speed}, median of {} run(s) each), µs",
        ms[0].1.runs.len()
    );
    println!(
        "{:<12} {:>21} | {:>29} | {:>29}",
        "", "in process", ms[0].0, ms[1].0
    );
    println!(
        "{:<12} {:>10} {:>10} | {:>10} {:>10} {:>7} | {:>10} {:>10} {:>7}",
        "node", "p50", "p99", "p50", "p99", "ratio", "p50", "p99", "ratio"
    );
    let cell = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.0}"));
    for n in &inproc.nodes {
        let mut line = format!("{:<12} {:>10.1} {:>10.1}", n.id, n.p50_us, n.p99_us);
        for (_, m) in &ms {
            let p99 = m.node(&n.id, |x| x.2);
            let r = p99
                .filter(|_| n.p99_us > 0.0)
                .map_or("-".to_string(), |p| format!("{:.2}x", p / n.p99_us));
            line += &format!(
                " | {:>10} {:>10} {:>7}",
                cell(m.node(&n.id, |x| x.1)),
                cell(p99),
                r
            );
        }
        println!("{line}");
    }
    let mut line = format!(
        "{:<12} {:>10.1} {:>10.1}",
        "loop", inproc.tick_p50_us, inproc.tick_p99_us
    );
    for (_, m) in &ms {
        line += &format!(
            " | {:>10.0} {:>10.0} {:>6.2}x",
            m.loop_p50, m.loop_p99, m.ratio
        );
    }
    println!("{line}");
    println!(
        "(loop: in process the tick, all nodes; as processes the bridge's scan → command, {} and {} loops)",
        ms[0].1.loops, ms[1].1.loops
    );
    println!(
        "hops, µs (from the send to the reader taking the message)  {:>21} | {:>21}",
        ms[0].0, ms[1].0
    );
    for (to, from) in hop_names(&ms[0].1) {
        let mut line = format!("{:<58}", format!("{from} → {to}"));
        for (_, m) in &ms {
            let (p50, p99) = m.hop(&to);
            line += &format!(" {:>10} {:>10} |", cell(p50), cell(p99));
        }
        println!("{}", line.trim_end_matches(" |"));
    }
    println!(
        "watchdog stops (all runs): {} {}, {} {}",
        ms[0].0, ms[0].1.watchdog_stops, ms[1].0, ms[1].1.watchdog_stops
    );
    let verdict = |ok: bool| if ok { "met" } else { "not met" };
    for (name, m) in &ms {
        println!(
            "goal, {name}: the runtime adds <= {GOAL_RATIO}x to the tick's p99: {} ({:.2}x); the loop's p99 <= {:.0} ms at --speed 1: {}",
            verdict(m.ratio <= GOAL_RATIO),
            m.ratio,
            GOAL_LOOP_P99_US / 1e3,
            if speed == 1.0 {
                verdict(m.loop_p99 <= GOAL_LOOP_P99_US).to_string()
            } else {
                format!("not measured (--speed {speed})")
            }
        );
    }
}
