//! `forkflow run` and `forkflow node`: the graph as processes.

use std::path::Path;
use std::time::Duration;

use runtime::graph::{RunEnd, RunOptions, default_work_dir, run_graph};
use runtime::node::{NodeExit, NodeOptions, run_nodes, stop_flag};

use crate::exit;
use crate::graph::OverrideArgs;

/// `--speed` positive and `--tick-ms` at least 1, else the bad-input exit code (said why).
pub(crate) fn check_speed(speed: f64, tick_ms: u64) -> Result<(), u8> {
    if !(speed.is_finite() && speed > 0.0) || tick_ms == 0 {
        eprintln!("error: --speed must be a positive number and --tick-ms at least 1");
        return Err(exit::BAD_INPUT);
    }
    Ok(())
}

/// `forkflow run`: returns the exit code.
pub fn run(
    dataflow: &Path,
    machine: Option<&str>,
    speed: f64,
    tick_ms: u64,
    json: bool,
    record: Option<&Path>,
    args: &OverrideArgs,
) -> u8 {
    if let Err(code) = check_speed(speed, tick_ms) {
        return code;
    }
    if stack::fleet_file::is_fleet_file(dataflow) {
        if record.is_some() {
            eprintln!(
                "error: {}: --record records the graph of one robot, not a fleet file",
                dataflow.display()
            );
            return exit::BAD_INPUT;
        }
        if !args.overrides().is_ok_and(|o| o.is_empty()) {
            eprintln!(
                "error: {}: a fleet file takes no --robot, --set, --listen or --connect",
                dataflow.display()
            );
            return exit::BAD_INPUT;
        }
        return crate::fleet_file::run(dataflow, machine, speed, tick_ms, json);
    }
    match args.overrides() {
        Ok(o) => run_graph_file(dataflow, machine, speed, tick_ms, json, record, &o),
        Err(e) => {
            eprintln!("error: {e}");
            exit::BAD_INPUT
        }
    }
}

/// `forkflow run` of a dataflow file with `overrides`: returns the exit code.
pub fn run_graph_file(
    dataflow: &Path,
    machine: Option<&str>,
    speed: f64,
    tick_ms: u64,
    json: bool,
    record: Option<&Path>,
    overrides: &flow::Overrides,
) -> u8 {
    if let Err(code) = check_speed(speed, tick_ms) {
        return code;
    }
    if let Some(r) = record {
        let dir = r.parent().filter(|d| !d.as_os_str().is_empty());
        if dir.is_some_and(|d| !d.is_dir()) || r.is_dir() {
            eprintln!(
                "error: --record {}: no such folder to write the recording in",
                r.display()
            );
            return exit::BAD_INPUT;
        }
    }
    let df = match crate::graph::load_with(dataflow, overrides) {
        Ok(df) => df,
        Err(code) => return code,
    };
    let m = match machine {
        Some(name) => match df.find_machine(name) {
            Some(m) => m,
            None => {
                let known: Vec<&str> = df.machines().iter().map(|m| m.name.as_str()).collect();
                eprintln!(
                    "error: no machine `{name}` in {} (machines: {})",
                    dataflow.display(),
                    known.join(", ")
                );
                return exit::BAD_INPUT;
            }
        },
        None if df.machines().len() == 1 => flow::MachineIndex(0),
        None => {
            let known: Vec<&str> = df.machines().iter().map(|m| m.name.as_str()).collect();
            eprintln!(
                "error: {} has several machines; say which with --machine ({})",
                dataflow.display(),
                known.join(", ")
            );
            return exit::BAD_INPUT;
        }
    };
    // Every node of this machine built (or its parameters checked) before one starts: a
    // refused parameter is exit 2 with nothing started, as in `forkflow check`.
    if let Err(e) = crate::registry().check_operators_on(&df, Some(m)) {
        return exit::report(&e);
    }
    // The machine's certificate, read and checked (or made by the development CA) before anything
    // starts: a missing or foreign one is bad input, like a bad file.
    match runtime::security::machine_tls(&df, m) {
        Ok((_, Some(note))) => eprintln!("[forkflow] {note}"),
        Ok(_) => {}
        Err(e) => {
            eprintln!("error: {e}; nothing was started");
            return exit::BAD_INPUT;
        }
    }
    // One run of a robot's machine per computer; refused before anything starts.
    let _claim = match runtime::graph::claim(&df, m) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return exit::BAD_INPUT;
        }
    };
    let program = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: cannot find the forkflow program to start nodes with: {e}");
            return exit::FAILED;
        }
    };
    let work_dir = match default_work_dir(dataflow, df.robot()) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {e}");
            return exit::FAILED;
        }
    };
    let opts = RunOptions {
        dataflow: dataflow.to_path_buf(),
        machine: m,
        speed,
        tick_ms,
        program,
        work_dir,
        overrides: overrides.clone(),
        record: record.map(Path::to_path_buf),
    };
    let end = run_graph(&df, &opts);
    let _ = std::fs::remove_dir_all(&opts.work_dir);
    match end {
        Ok(RunEnd::Finished(v)) => {
            let success = v["success"].as_bool().unwrap_or(false);
            if json {
                // The world's report, and how the run was paced.
                let mut r = v["report"].clone();
                if let Some(o) = r.as_object_mut() {
                    o.insert("pacing".into(), v["pacing"].clone());
                    o.insert("compute_us".into(), v["compute_us"].clone());
                    o.insert("hop_us".into(), v["hop_us"].clone());
                    o.insert("loop_latency_us".into(), v["loop_latency_us"].clone());
                }
                println!("{r}");
            } else {
                // The reason may have come over the network: no control characters reach the
                // terminal (an escape sequence could rewrite what it shows).
                let reason: String = v["reason"]
                    .as_str()
                    .unwrap_or("")
                    .chars()
                    .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
                    .collect();
                println!("{}: {reason}", if success { "success" } else { "FAILED" });
                if let Some(r) = v["report"].as_object() {
                    for k in [
                        "collisions",
                        "corridor_violations",
                        "distance_m",
                        "avoid_time_s",
                        "energy_j",
                        "min_clearance_m",
                        "sim_time_s",
                    ] {
                        if let Some(x) = r.get(k) {
                            println!("  {k:<20} {x}");
                        }
                    }
                }
                print_process_figures(&v);
            }
            if success { exit::OK } else { exit::FAILED }
        }
        Ok(RunEnd::Interrupted) => exit::FAILED,
        Ok(RunEnd::AllExited) => {
            eprintln!("error: every node exited before the mission ended");
            exit::FAILED
        }
        Err(e) => {
            eprintln!("error: {e}");
            exit::FAILED
        }
    }
}

/// `forkflow node`: returns the exit code.
pub fn node(ids: &[String], dataflow: &Path, speed: f64, tick_ms: u64, args: &OverrideArgs) -> u8 {
    if let Err(code) = check_speed(speed, tick_ms) {
        return code;
    }
    let overrides = match args.overrides() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e}");
            return exit::BAD_INPUT;
        }
    };
    let df = match crate::graph::load_with(dataflow, &overrides) {
        Ok(df) => df,
        Err(code) => return code,
    };
    let opts = NodeOptions {
        speed,
        tick: Duration::from_millis(tick_ms),
        report: std::env::var_os("FORKFLOW_REPORT").map(Into::into),
        stats_dir: std::env::var_os("FORKFLOW_STATS_DIR").map(Into::into),
        router: std::env::var("FORKFLOW_ZENOH").ok(),
        restarts: std::env::var("FORKFLOW_RESTARTS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(0),
        trace_dir: std::env::var_os("FORKFLOW_TRACE_DIR").map(Into::into),
    };
    let ids: Vec<&str> = ids.iter().map(String::as_str).collect();
    match run_nodes(&df, &crate::registry(), &ids, &opts, stop_flag()) {
        Ok(NodeExit::Finished(_)) | Ok(NodeExit::Stopped) => exit::OK,
        Err(e) => {
            eprintln!("{e}");
            e.exit_code()
        }
    }
}

/// The figures only a run as processes has: the control loop's latency (the bridge's output to
/// the command that answers it) and the machine's memory.
fn print_process_figures(v: &serde_json::Value) {
    if let Some(line) = runtime::pace::describe(&v["pacing"]) {
        println!("  pace                 {line}");
    }
    if let Some(loops) = v["loop_latency_us"].as_object() {
        for (input, h) in loops {
            println!(
                "  loop latency → {input:<7} p50 {} µs, p99 {} µs, max {} µs ({} loops)",
                h["p50_us"], h["p99_us"], h["max_us"], h["n"]
            );
        }
    }
    if let Some(nodes) = v["compute_us"].as_object()
        && !nodes.is_empty()
    {
        let list: Vec<String> = nodes
            .iter()
            .map(|(n, h)| format!("{n} {}/{}", h["p50_us"], h["p99_us"]))
            .collect();
        println!("  compute per tick     (p50/p99 µs) {}", list.join(", "));
    }
    if let Some(hops) = v["hop_us"].as_object()
        && !hops.is_empty()
    {
        let list: Vec<String> = hops
            .iter()
            .map(|(to, h)| {
                format!(
                    "{} → {to} {}/{}",
                    h["from"].as_str().unwrap_or("?"),
                    h["p50_us"],
                    h["p99_us"]
                )
            })
            .collect();
        // Several to a line: one per link of the machine.
        let mut lines = vec![String::new()];
        for item in list {
            let last = lines.last().map_or(0, String::len);
            if last > 0 && last + item.len() > 72 {
                lines.push(String::new());
            }
            if let Some(l) = lines.last_mut() {
                if !l.is_empty() {
                    l.push_str(", ");
                }
                l.push_str(&item);
            }
        }
        for (i, l) in lines.iter().enumerate() {
            let head = if i == 0 { "hops (p50/p99 µs)" } else { "" };
            println!("  {head:<20} {l}");
        }
    }
    let m = &v["memory"];
    if let Some(peaks) = m["peak_rss_kb"].as_object() {
        let list: Vec<String> = peaks
            .iter()
            .map(|(n, k)| format!("{n} {:.1}", k.as_f64().unwrap_or(0.0) / 1024.0))
            .collect();
        println!("  peak RSS (MB)        {}", list.join(", "));
        let t = &m["total_pss_kb"];
        let mb = |x: &serde_json::Value| x.as_f64().unwrap_or(0.0) / 1024.0;
        println!(
            "  machine PSS (MB)     first {:.1}, peak {:.1}, last {:.1}",
            mb(&t["first"]),
            mb(&t["peak"]),
            mb(&t["last"])
        );
        if let Some(minutes) = t["by_minute"].as_array()
            && minutes.len() > 1
        {
            let list: Vec<String> = minutes.iter().map(|x| format!("{:.1}", mb(x))).collect();
            println!("  PSS by minute (MB)   {}", list.join(" "));
        }
    }
    if let Some(lost) = v["lost_machines"].as_array()
        && !lost.is_empty()
    {
        let names: Vec<&str> = lost.iter().filter_map(|x| x.as_str()).collect();
        println!("  lost machines        {}", names.join(", "));
    }
}
