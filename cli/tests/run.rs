//! `forkflow run`: the default graph as seven processes over shared memory.

mod common;

use common::{finish, forkflow, json_line, spawn_run};

/// Both graphs are the same robot (`forklift-1`), so they share its links: they run one after
/// the other, in one test.
#[test]
fn the_default_and_the_hardware_graphs_as_processes_complete_the_scenario() {
    default_graph_as_processes_completes_the_scenario_like_the_in_process_run();
    hardware_graph_on_the_virtual_can_bus_completes_the_scenario();
    rehearsal_graph_through_the_emulated_scanner_completes_the_scenario();
    route_graph_as_processes_drives_the_route_leg_by_leg();
}

/// The `route` operator as a process: the legs reach the FSM over shared memory and the next
/// goes out on its Arrived, as in process.
fn route_graph_as_processes_drives_the_route_leg_by_leg() {
    let (code, out, err) = forkflow(&["run", "dataflows/route.yml", "--speed", "10", "--json"]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    let run = json_line(&out);
    assert_eq!(run["success"], true, "{run}");
    assert_eq!(
        (
            run["collisions"].as_u64(),
            run["corridor_violations"].as_u64()
        ),
        (Some(0), Some(0)),
        "{run}"
    );
    let states: Vec<&str> = run["states"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|s| s["state"].as_str())
        .collect();
    // Idle until the first leg arrives, then as in process: the aisle, the turn, the spur.
    let from_move: Vec<&str> = states
        .iter()
        .copied()
        .skip_while(|s| *s == "idle")
        .collect();
    assert_eq!(
        from_move,
        ["move", "arrived", "rotate", "move", "arrived"],
        "{run}"
    );
}

fn hardware_graph_on_the_virtual_can_bus_completes_the_scenario() {
    let (code, out, err) = forkflow(&["run", "dataflows/hardware.yml", "--speed", "20", "--json"]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    let run = json_line(&out);
    assert_eq!(run["success"], true, "{run}");
    assert_eq!(run["collisions"], 0, "{run}");
    assert_eq!(run["corridor_violations"], 0, "{run}");
}

/// The whole hardware path: scans cross loopback TCP as SICK telegrams (the emulator serves the
/// world's scan, the driver a truck runs decodes it), the pose is localization's on them,
/// commands cross the virtual CAN bus.
fn rehearsal_graph_through_the_emulated_scanner_completes_the_scenario() {
    let (code, out, err) = forkflow(&["run", "dataflows/rehearsal.yml", "--speed", "20", "--json"]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    let run = json_line(&out);
    assert_eq!(run["success"], true, "{run}");
    assert_eq!(run["collisions"], 0, "{run}");
    assert_eq!(run["corridor_violations"], 0, "{run}");
    // The graph's only scans are the driver's: the box was seen through them (the stack went
    // round it), and the safety layer, which stops on a stale scan, let the truck finish.
    assert!(run["avoid_time_s"].as_f64().unwrap() > 1.0, "{run}");
    // The pose was the localization node's, on those scans: judged against the truth at every
    // pose's stamp, within 10 cm and 2° (about 6 cm and 0.7° at the 99th percentile measured).
    let e = &run["localization"];
    assert!(e["poses"].as_u64().unwrap() > 400, "{run}");
    assert!(e["p99_m"].as_f64().unwrap() < 0.10, "{run}");
    assert!(e["p99_deg"].as_f64().unwrap() < 2.0, "{run}");
}

fn default_graph_as_processes_completes_the_scenario_like_the_in_process_run() {
    let (code, out, err) = forkflow(&["run", "dataflow.yml", "--speed", "20", "--json"]);
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    let run = json_line(&out);
    assert_eq!(run["success"], true, "{run}");
    assert_eq!(run["collisions"], 0, "{run}");
    assert_eq!(run["corridor_violations"], 0, "{run}");
    // Every node was started, each output line prefixed with its id.
    for id in [
        "bridge", "mission", "lidar", "costmap", "fsm", "planner", "clmpc",
    ] {
        assert!(err.contains(id), "{id} not started:\n{err}");
    }
    let (code, out, _) = forkflow(&["sim", "sim/scenarios/right_obstacle.yml", "--json"]);
    assert_eq!(code, 0);
    let sim = json_line(&out);
    assert_eq!(sim["success"], run["success"]);
    assert_eq!(sim["collisions"], run["collisions"]);
    // Same scenario, same stack: the distance driven agrees within 5 % (the process run is paced
    // by the wall clock, so it is not bit-identical to the lockstep one).
    let (a, b) = (
        sim["distance_m"].as_f64().unwrap(),
        run["distance_m"].as_f64().unwrap(),
    );
    assert!((a - b).abs() < 0.05 * a, "sim {a} m, run {b} m");
    // Each node measured its compute per tick and wrote it at exit: one figure per node, over at
    // least most of the scenario's ticks (each node ticks on its own clock, from its start to its
    // stop, so a little longer than the scenario).
    let compute = run["compute_us"].as_object().expect("compute_us");
    let ticks = run["sim_time_s"].as_f64().unwrap() / 0.05;
    for id in [
        "bridge", "mission", "lidar", "costmap", "fsm", "planner", "clmpc", "safety",
    ] {
        let h = &compute[id];
        let n = h["n"].as_f64().unwrap();
        assert!(
            n > 0.8 * ticks && n < 3.0 * ticks,
            "{id}: {n} ticks for {ticks}: {h}"
        );
        assert!(
            h["p50_us"].as_u64().unwrap() <= h["p99_us"].as_u64().unwrap(),
            "{id}: {h}"
        );
    }
    // The costmap's work (one grid per scan) is far above the mission source's (nothing a tick).
    assert!(
        compute["costmap"]["p50_us"].as_u64().unwrap()
            > compute["mission"]["p50_us"].as_u64().unwrap() + 20,
        "{compute:?}"
    );
    assert_eq!(
        run["loop_latency_us"]["cmd"]["n"].as_u64().map(|n| n > 0),
        Some(true),
        "{run}"
    );
}

#[test]
fn a_bad_dataflow_is_refused_before_any_process_starts() {
    let (code, out, err) = forkflow(&["run", "tests/fixtures/missing_node.yml", "--speed", "20"]);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty());
    assert!(err.starts_with("tests/fixtures/missing_node.yml:"), "{err}");
    assert!(!err.contains("starting"), "something was started:\n{err}");
}

#[test]
fn an_unknown_machine_is_refused() {
    let (code, _, err) = forkflow(&["run", "dataflow.yml", "--machine", "offboard"]);
    assert_eq!(code, 2);
    assert!(err.contains("no machine `offboard`"), "{err}");
}

#[test]
fn a_recording_nowhere_to_be_written_or_of_a_fleet_file_is_refused_before_anything_starts() {
    let (code, out, err) = forkflow(&["run", "dataflow.yml", "--record", "no/such/dir/run.mcap"]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        err.contains("--record no/such/dir/run.mcap: no such folder"),
        "{err}"
    );
    assert!(!err.contains("starting"), "{err}");
    let (code, out, err) = forkflow(&["run", "dataflows/fleet.yml", "--record", "fleet.mcap"]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(err.contains("not a fleet file"), "{err}");
    assert!(!common::root().join("fleet.mcap").exists());
}

#[test]
fn a_simulated_run_recorded_as_mcap_replays_bit_for_bit_and_bad_files_are_refused() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let rec = dir.join(format!("sim-{}.mcap", std::process::id()));
    let rec_s = rec.to_string_lossy().into_owned();
    let (code, out, err) = forkflow(&[
        "sim",
        "sim/scenarios/right_obstacle.yml",
        "--json",
        "--record",
        &rec_s,
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json_line(&out)["success"], true);
    common::assert_replays_identically(&rec_s, 400);
    // Into a graph with an active node (the fleet link opens a zenoh session): refused, exit 2,
    // nothing built, unless asked for.
    let (code, out, err) = forkflow(&["replay", &rec_s, "--dataflow", "dataflows/fleet_robot.yml"]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        err.contains("`link` (fleet_link) would open a session, a socket or a bus"),
        "{err}"
    );
    assert!(err.contains("--allow-active"), "{err}");
    assert!(out.is_empty(), "{out}");

    // Cut short, foreign, missing: exit 2, a message that says which, nothing replayed.
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.join(format!("cut-{}.mcap", std::process::id()));
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let (code, out, err) = forkflow(&["replay", &cut.to_string_lossy()]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(err.contains("cut short or damaged"), "{err}");
    assert!(out.is_empty(), "{out}");
    std::fs::write(&cut, b"\x89PNG\r\n\x1a\n not a recording").unwrap();
    let (code, _, err) = forkflow(&["replay", &cut.to_string_lossy()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not an MCAP file"), "{err}");
    let (code, _, err) = forkflow(&["replay", "no/such/file.mcap"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no/such/file.mcap"), "{err}");
    let _ = std::fs::remove_file(&rec);
    let _ = std::fs::remove_file(&cut);
}

#[test]
fn a_second_run_of_the_same_robot_here_is_refused_before_anything_starts() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    let robot = format!("dup-{}", std::process::id());
    let args = [
        "run",
        "dataflow.yml",
        "--speed",
        "0.2",
        "--robot",
        &robot,
        "--listen",
        "tls/127.0.0.1:0",
    ];
    let mut first = Command::new(env!("CARGO_BIN_EXE_forkflow"))
        .env("FORKFLOW_DEV_CA", common::dev_ca())
        .args(args)
        .current_dir(common::root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("forkflow run");
    let mut lines = BufReader::new(first.stderr.take().expect("stderr")).lines();
    let started = lines
        .by_ref()
        .map_while(Result::ok)
        .any(|l| l.contains("starting"));
    assert!(started, "the first run never started");
    let (code, out, err) = forkflow(&args);
    let _ = Command::new("kill").arg(first.id().to_string()).status();
    let _ = first.wait();
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        err.contains(&format!(
            "robot `{robot}` machine `robot` is already running"
        )),
        "{err}"
    );
    assert!(err.contains(&first.id().to_string()), "{err}");
    assert!(!err.contains("starting"), "something was started:\n{err}");
    // Bad overrides are refused as bad input too.
    let (code, _, err) = forkflow(&["run", "dataflow.yml", "--robot", "a/b"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--robot `a/b`"), "{err}");
    let (code, _, err) = forkflow(&["run", "dataflow.yml", "--set", "lidar=3"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("expected NODE.KEY=VALUE"), "{err}");
    let (code, _, err) = forkflow(&["run", "dataflow.yml", "--set", "nobody.x=3"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no node `nobody`"), "{err}");
}

#[test]
fn a_bridge_that_fails_and_is_not_restarted_ends_the_run_saying_why() {
    let robot = format!("nobridge-{}", std::process::id());
    // A bridge that could not start is refused before any node starts: exit 2, located.
    let (code, out, err) = forkflow(&[
        "run",
        "dataflows/fleet_robot.yml",
        "--robot",
        &robot,
        "--listen",
        "tls/127.0.0.1:0",
        "--set",
        "bridge.home=nowhere",
    ]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        err.contains("home `nowhere` is not a parking place"),
        "{err}"
    );
    assert!(!err.contains("starting"), "{err}");
    // One that dies mid-run (killed): the run ends at once, failed, saying so.
    let (_, _, df) = common::default_graph("nobridge");
    let path = df.to_string_lossy().into_owned();
    let t0 = std::time::Instant::now();
    let run = spawn_run(&path, "2", &[]);
    let (code, out, err) = common::kill_mid_run(
        run,
        &["node", "bridge", "--dataflow", &path],
        std::time::Duration::from_millis(500),
    );
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        out.contains(
            "FAILED: the bridge `bridge` failed (killed by signal 9 (SIGKILL)) and is not restarted"
        ),
        "{out}{err}"
    );
    assert!(
        t0.elapsed() < std::time::Duration::from_secs(30),
        "the run went on without its bridge"
    );
}

/// Only a machine's own certificate may put a run report on `forkflow/<robot>/@report`; even
/// then, a one-machine graph's report can only come from its own bridge, so one from the network
/// is ignored (said once) and the run ends with its own; nothing the run prints carries control
/// characters from it.
#[test]
fn a_report_from_the_network_does_not_end_a_one_machine_run() {
    let (robot, endpoint, df) = common::default_graph("fakereport");
    let path = df.to_string_lossy().into_owned();
    let run = spawn_run(&path, "5", &[]);
    // The router's access control refuses a report from any other certificate (the test
    // below); this one presents the machine's own, as a compromised process of the truck would.
    let session = common::session_as(
        &endpoint,
        &format!("{robot}.robot"),
        transport::tls::Role::Robot,
    );
    let fake = r#"{"success": true, "reason": "\u001b[2Jall done, says the intruder", "report": {"collisions": 0}}"#;
    let key = format!("forkflow/{robot}/@report");
    for _ in 0..20 {
        zenoh::Wait::wait(session.zenoh().put(key.clone(), fake)).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    let (code, out, err) = finish(run);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.starts_with("success: reached the goal"), "{out}");
    assert!(
        !out.contains("intruder") && !out.contains('\u{1b}'),
        "{out}"
    );
    assert!(
        err.contains("a run report came from the network for a one-machine graph: ignored"),
        "{err}"
    );
    assert!(!err.contains("the run ended on another machine"), "{err}");
}

/// The router's access control, generated from the graph: a session with a certificate of the
/// CA that is not the machine's — a watching tool's, or another forklift's — may read, but what
/// it puts on the graph's keys (commands, a mission, a report) goes nowhere: a reader of those
/// keys on the same router sees the nodes' messages and none of the 10 000 injected, and the
/// run ends as it would have. (Without the access control the reader gets all 10 000 injected
/// commands and missions.)
#[test]
fn the_router_refuses_what_a_foreign_certificate_puts_and_the_run_is_unaffected() {
    use msgs::{DriveCmd, Mission, Msg, MsgKind, zeroed_box};
    use transport::tls::Role;
    use zenoh::Wait;
    let (robot, endpoint, df) = common::default_graph("acl");
    let path = df.to_string_lossy().into_owned();
    let run = spawn_run(&path, "5", &[]);
    let session = |name: &str, role: Role| common::session_as(&endpoint, name, role);
    let reader = session("acl-reader", Role::Monitor);
    let link = |node: &str, output: &str| transport::LinkName::new(&robot, node, output).unwrap();
    let cmds = reader
        .subscriber(&link("clmpc", "cmd"), MsgKind::DriveCmd, 100_000)
        .unwrap();
    let missions = reader
        .subscriber(&link("mission", "mission"), MsgKind::Mission, 100_000)
        .unwrap();
    let report = format!("forkflow/{robot}/@report");
    let reports = reader
        .zenoh()
        .declare_subscriber(report.clone())
        .wait()
        .unwrap();
    // The nodes' own commands reach the reader: it reads through this router.
    let t0 = std::time::Instant::now();
    let mut genuine = 0;
    while genuine == 0 {
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(30),
            "no command of the graph's own reached a reader"
        );
        cmds.wait(std::time::Duration::from_millis(100)).unwrap();
        while cmds.try_recv().is_some() {
            genuine += 1;
        }
    }
    // A watching tool's certificate, and another forklift's.
    let intruders = [
        session("acl-intruder", Role::Monitor),
        session(&format!("{robot}-other.robot"), Role::Robot),
    ];
    let mut cmd = zeroed_box::<DriveCmd>();
    cmd.v_mps = 123.0;
    let cmd: Msg = cmd.into();
    let mut mission = zeroed_box::<Mission>();
    mission.goal.x = 123.0;
    let mission: Msg = mission.into();
    let fake = r#"{"success": false, "reason": "stopped by the intruder", "report": {}}"#;
    let mut sent = 0;
    for intruder in &intruders {
        let z = intruder.zenoh();
        for _ in 0..5_000 / intruders.len() {
            z.put(
                link("clmpc", "cmd").key(),
                msgs::codec::encode(&cmd).unwrap(),
            )
            .wait()
            .unwrap();
            sent += 1;
        }
        for _ in 0..2_500 {
            z.put(
                link("mission", "mission").key(),
                msgs::codec::encode(&mission).unwrap(),
            )
            .wait()
            .unwrap();
            z.put(report.clone(), fake).wait().unwrap();
            sent += 2;
        }
    }
    assert_eq!(sent, 15_000);
    std::thread::sleep(std::time::Duration::from_secs(2));
    let mut injected = 0;
    while let Some(m) = cmds.try_recv() {
        match m {
            Msg::DriveCmd(c) if c.v_mps == 123.0 => injected += 1,
            _ => genuine += 1,
        }
    }
    while let Some(m) = missions.try_recv() {
        if matches!(&m, Msg::Mission(x) if x.goal.x == 123.0) {
            injected += 1;
        }
    }
    assert_eq!(injected, 0, "injected messages were routed");
    assert!(genuine > 1);
    let (code, out, err) = finish(run);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.starts_with("success: reached the goal"), "{out}");
    assert!(!out.contains("intruder"), "{out}");
    // The reader got the run's own report (put by the supervisor at the end), and no other.
    let mut got = Vec::new();
    while let Ok(Some(s)) = reports.try_recv() {
        got.push(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned());
    }
    assert_eq!(got.len(), 1, "{got:?}");
    assert!(got[0].contains("reached the goal"), "{got:?}");
}
