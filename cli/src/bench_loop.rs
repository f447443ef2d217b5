//! `forkflow bench loop`: where the control loop's time goes. The graph's scenario runs once in
//! process (each node's compute per tick, [`stack::bench::sim`]) and then as processes
//! (`forkflow run --json`: each node's compute per tick as it measured it, and the bridge's scan
//! → command latency); side by side, with what the runtime adds: the loop's p99 as processes over
//! the in-process tick's p99 (the sum of every node's compute in a tick).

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
    loop_p50_us: f64,
    loop_p99_us: f64,
    loops: u64,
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
    let l = &v["loop_latency_us"]["cmd"];
    Some(ProcessRun {
        nodes,
        loop_p50_us: l["p50_us"].as_f64()?,
        loop_p99_us: l["p99_us"].as_f64()?,
        loops: l["n"].as_u64().unwrap_or(0),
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
    let mut runs = Vec::new();
    for round in 0..rounds {
        if !json {
            eprintln!(
                "bench loop: run {} of {rounds} as processes (--speed {speed})",
                round + 1
            );
        }
        let out = Command::new(&program)
            .arg("run")
            .arg(dataflow)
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
            Some(r) => runs.push(r),
            None => {
                eprintln!("error: run {} as processes gave no report", round + 1);
                return exit::FAILED;
            }
        }
    }
    report(&inproc, &runs, speed, json);
    exit::OK
}

fn report(inproc: &Budget, runs: &[ProcessRun], speed: f64, json: bool) {
    // Each node's figure as processes: the median over the runs.
    let of = |id: &str, pick: fn(&(String, f64, f64)) -> f64| -> Option<f64> {
        let xs: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.nodes.iter().find(|n| n.0 == id).map(pick))
            .collect();
        median(&xs)
    };
    let loop_p50 = median(&runs.iter().map(|r| r.loop_p50_us).collect::<Vec<_>>()).unwrap_or(0.0);
    let loop_p99 = median(&runs.iter().map(|r| r.loop_p99_us).collect::<Vec<_>>()).unwrap_or(0.0);
    let loops: u64 = runs.iter().map(|r| r.loops).sum();
    let ratio = if inproc.tick_p99_us > 0.0 {
        loop_p99 / inproc.tick_p99_us
    } else {
        f64::INFINITY
    };
    if json {
        let nodes: Vec<serde_json::Value> = inproc
            .nodes
            .iter()
            .map(|n| {
                serde_json::json!({
                    "id": n.id,
                    "in_process_p50_us": n.p50_us,
                    "in_process_p99_us": n.p99_us,
                    "processes_p50_us": of(&n.id, |x| x.1),
                    "processes_p99_us": of(&n.id, |x| x.2),
                })
            })
            .collect();
        let v = serde_json::json!({
            "speed": speed,
            "rounds": runs.len(),
            "in_process_tick_p50_us": inproc.tick_p50_us,
            "in_process_tick_p99_us": inproc.tick_p99_us,
            "loop_p50_us": loop_p50,
            "loop_p99_us": loop_p99,
            "loops": loops,
            "runtime_ratio_p99": ratio,
            "nodes": nodes,
        });
        println!("{v}");
        return;
    }
    println!(
        "bench loop: compute per tick in process and as processes (--speed {speed}, median of {} run(s)), µs",
        runs.len()
    );
    println!(
        "{:<12} {:>12} {:>12} {:>12} {:>12} {:>9}",
        "node", "in-proc p50", "in-proc p99", "procs p50", "procs p99", "p99 ratio"
    );
    let cell = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.0}"));
    for n in &inproc.nodes {
        let p99 = of(&n.id, |x| x.2);
        let r = p99
            .filter(|_| n.p99_us > 0.0)
            .map_or("-".to_string(), |p| format!("{:.2}x", p / n.p99_us));
        println!(
            "{:<12} {:>12.1} {:>12.1} {:>12} {:>12} {:>9}",
            n.id,
            n.p50_us,
            n.p99_us,
            cell(of(&n.id, |x| x.1)),
            cell(p99),
            r
        );
    }
    println!(
        "{:<12} {:>12.1} {:>12.1} {:>12.0} {:>12.0} {:>8.2}x   (in process: the tick, all nodes; as processes: scan → command, {loops} loops)",
        "loop", inproc.tick_p50_us, inproc.tick_p99_us, loop_p50, loop_p99, ratio
    );
    let verdict = |ok: bool| if ok { "met" } else { "not met" };
    println!(
        "goal: the runtime adds <= {GOAL_RATIO}x to the tick's p99: {} ({ratio:.2}x); the loop's p99 <= {:.0} ms at --speed 1: {}",
        verdict(ratio <= GOAL_RATIO),
        GOAL_LOOP_P99_US / 1e3,
        if speed == 1.0 {
            verdict(loop_p99 <= GOAL_LOOP_P99_US).to_string()
        } else {
            format!("not measured (--speed {speed})")
        }
    );
}
