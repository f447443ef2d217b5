//! Several nodes in one process (`process:` in the file, `--process NODE=NAME`): one thread
//! runs them through the same links, each node keeps its own figures, a recorded run replays bit
//! for bit, and the process fails and restarts as one.

mod common;

use std::time::Duration;

use common::{
    default_graph, forkflow, json_line, kill_mid_run, pids_running, spawn_run, variant, wait_for,
};

const NODES: [&str; 8] = [
    "bridge", "mission", "lidar", "costmap", "fsm", "planner", "clmpc", "safety",
];

#[test]
fn the_default_graph_in_one_process_completes_the_scenario_each_node_measured_and_replays_bit_for_bit()
 {
    let (robot, _, df) = default_graph("oneproc");
    let path = df.to_string_lossy().into_owned();
    let rec = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{robot}.mcap"));
    let rec_s = rec.to_string_lossy().into_owned();
    let (code, out, err) = forkflow(&[
        "run",
        &path,
        "--process",
        "*=stack",
        "--speed",
        "20",
        "--json",
        "--record",
        &rec_s,
    ]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    assert!(
        err.contains("starting 8 node(s) on machine `robot` in 1 process(es)"),
        "{err}"
    );
    assert!(
        err.contains(
            "process `stack`: bridge, mission, lidar, costmap, fsm, planner, clmpc, safety"
        ),
        "{err}"
    );
    let run = json_line(&out);
    assert_eq!(run["success"], true, "{run}");
    assert_eq!(run["collisions"], 0, "{run}");
    assert_eq!(run["corridor_violations"], 0, "{run}");
    // Each node still measured its own compute per tick over the scenario's ticks.
    let ticks = run["sim_time_s"].as_f64().unwrap() / 0.05;
    for id in NODES {
        let n = run["compute_us"][id]["n"].as_f64().unwrap_or(0.0);
        assert!(n > 0.8 * ticks && n < 3.0 * ticks, "{id}: {n} for {ticks}");
    }
    assert!(
        run["compute_us"]["costmap"]["p50_us"].as_u64()
            > run["compute_us"]["mission"]["p50_us"].as_u64(),
        "{run}"
    );
    assert!(
        run["loop_latency_us"]["cmd"]["n"].as_u64().unwrap() > 100,
        "{run}"
    );
    // Each node traced what its operator got: the replay in process gives the same outputs.
    common::assert_replays_identically(&rec_s, 400);
    let _ = std::fs::remove_file(&rec);
}

/// Killed mid-run: a shared process restarts as a whole when each of its nodes may be
/// restarted, and the mission goes on; one that runs the bridge ends the run, saying so.
#[test]
fn a_shared_process_fails_as_one_and_restarts_only_when_each_of_its_nodes_may() {
    let robot = format!("perception-{}", std::process::id());
    let df = variant(
        "dataflow.yml",
        &robot,
        &[
            (
                "tls/127.0.0.1:7457",
                format!("tls/127.0.0.1:{}", common::free_port()),
            ),
            (
                "    operator: lidar\n",
                "    operator: lidar\n    process: perception\n    restart: on-failure\n".into(),
            ),
            (
                "    operator: costmap\n",
                "    operator: costmap\n    process: perception\n    restart: on-failure\n".into(),
            ),
        ],
    );
    let path = df.to_string_lossy().into_owned();
    let run = spawn_run(&path, "2", &[]);
    let (code, out, err) = kill_mid_run(
        run,
        &["node", "lidar", "costmap", "--dataflow", &path],
        Duration::from_millis(1500),
    );
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(
        err.contains(
            "process `perception` (nodes lidar, costmap) failed (killed by signal 9 (SIGKILL)); restarting"
        ),
        "{err}"
    );
    assert!(out.starts_with("success: reached the goal"), "{out}");
    assert!(out.contains("collisions           0"), "{out}");

    // The bridge in a process with the rest: no restart (the bridge's is `never`), the end.
    let (_, _, df) = default_graph("stackdies");
    let path = df.to_string_lossy().into_owned();
    let run = spawn_run(&path, "2", &["--process", "*=stack"]);
    let mut words = vec!["node"];
    words.extend(NODES);
    words.extend(["--dataflow", &path]);
    wait_for(&words);
    // One process runs them all: no node has one of its own.
    for id in NODES {
        assert!(
            pids_running(&["node", id, "--dataflow", &path]).is_empty(),
            "{id}"
        );
    }
    let (code, out, err) = kill_mid_run(run, &words, Duration::from_millis(500));
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        out.contains(
            "FAILED: process `stack` (nodes bridge, mission, lidar, costmap, fsm, planner, clmpc, safety), which runs the bridge, failed (killed by signal 9 (SIGKILL)) and is not restarted"
        ),
        "{out}{err}"
    );
}

#[test]
fn a_process_given_wrong_on_the_command_line_is_refused_before_anything_starts() {
    for (arg, says) in [
        ("planner", "--process `planner`: expected NODE=NAME"),
        ("nope=p", "no node `nope`"),
        (
            "bridge=planner",
            "node `planner` has that id and is not in it",
        ),
    ] {
        let (code, out, err) = forkflow(&["run", "dataflow.yml", "--process", arg]);
        assert_eq!(code, 2, "{arg}: {out}{err}");
        assert!(err.contains(says), "{arg}: {err}");
        assert!(!err.contains("starting"), "{arg}: {err}");
    }
}

/// `forkflow bench loop` runs the graph in process, as a process per node and as one process,
/// and gives each layout's loop, nodes and hops (a smoke run: one round, fast).
#[test]
fn bench_loop_puts_a_process_per_node_beside_one_process_with_every_node_and_hop() {
    let (_, _, df) = default_graph("benchloop");
    let path = df.to_string_lossy().into_owned();
    let (code, out, err) = forkflow(&[
        "bench",
        "loop",
        "--dataflow",
        &path,
        "--speed",
        "20",
        "--rounds",
        "1",
        "--json",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let v = json_line(&out);
    assert_eq!(v["rounds"], 1, "{v}");
    for mode in [&v, &v["one_process"]] {
        assert!(mode["loops"].as_u64().unwrap() > 100, "{mode}");
        let (p50, p99) = (
            mode["loop_p50_us"].as_f64().unwrap(),
            mode["loop_p99_us"].as_f64().unwrap(),
        );
        assert!(0.0 < p50 && p50 <= p99, "{mode}");
        assert!(mode["watchdog_stops"].as_u64().is_some(), "{mode}");
        let nodes = mode["nodes"].as_array().unwrap();
        let ids: Vec<&str> = nodes.iter().filter_map(|n| n["id"].as_str()).collect();
        for id in NODES {
            assert!(ids.contains(&id), "{id} missing: {mode}");
        }
        assert!(
            nodes
                .iter()
                .all(|n| n["processes_p50_us"].as_f64().is_some()),
            "{mode}"
        );
        assert_eq!(mode["hops"]["fsm.grid"]["from"], "costmap/grid", "{mode}");
        assert_eq!(mode["hops"]["bridge.cmd"]["from"], "safety/cmd", "{mode}");
    }
}
