//! `forkflow fleet` and one forklift as processes (`forkflow run dataflows/fleet_robot.yml`),
//! talking over zenoh on loopback: the forklift does the mission the manager gives it. And the
//! fleet file: three forklifts, each its own graph as processes, under the manager.

mod common;

use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{forkflow, json_line, root, variant};

/// Both runs use the manager's default endpoint (and the machine's two cores): one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[test]
fn a_forklift_run_as_processes_does_the_mission_forkflow_fleet_gives_it() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let bin = env!("CARGO_BIN_EXE_forkflow");
    // Of the fleet's time: the forklift's (its mission's timetable is 195 s).
    let manager = fleet_manager(&["--robots", "forklift-1", "--missions", "1", "--for", "600"]);
    let run = Command::new(bin)
        .env("FORKFLOW_DEV_CA", common::dev_ca())
        .args([
            "run",
            "dataflows/fleet_robot.yml",
            "--speed",
            "10",
            "--json",
        ])
        .current_dir(root())
        .output()
        .expect("forkflow run");
    let fleet = manager.wait_with_output().expect("the manager ends");
    let log = String::from_utf8_lossy(&fleet.stderr);
    let out = String::from_utf8_lossy(&run.stdout);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(
        fleet.status.code(),
        Some(0),
        "{log}\nthe forklift's stderr:\n{err}"
    );
    assert!(log.contains("forklift-1 mission 1 done"), "{log}");
    assert_eq!(run.status.code(), Some(0), "{err}");
    let r = common::json_line(&out);
    one_bin_delivered_nothing_touched(&r);
}

/// `forkflow fleet --map maps/factory.geojson ARGS` in the background (its log on a pipe), with
/// the tests' development CA.
fn fleet_manager(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_forkflow"))
        .env("FORKFLOW_DEV_CA", common::dev_ca())
        .args(["fleet", "--map", "maps/factory.geojson"])
        .args(args)
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("forkflow fleet")
}

/// A forklift's report: one bin picked up and delivered, no collision, no corridor violation.
fn one_bin_delivered_nothing_touched(r: &serde_json::Value) {
    assert_eq!(
        (r["pickups"].as_u64(), r["deliveries"].as_u64()),
        (Some(1), Some(1)),
        "{r}"
    );
    assert_eq!(r["collisions"], 0, "{r}");
    assert_eq!(r["corridor_violations"], 0, "{r}");
}

#[test]
fn three_forklifts_as_processes_share_the_factory_under_the_manager() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let bin = env!("CARGO_BIN_EXE_forkflow");
    let run = Command::new(bin)
        .env("FORKFLOW_DEV_CA", common::dev_ca())
        .args(["run", "dataflows/fleet.yml", "--speed", "5", "--json"])
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("forkflow run");
    // While they work, the offboard machine's router shows all three robots, each with its nine
    // nodes alive.
    let deadline = Instant::now() + Duration::from_secs(60);
    let seen = loop {
        let (code, out, _) = forkflow(&[
            "monitor",
            "--once",
            "--json",
            "--connect",
            "tls/127.0.0.1:7460",
        ]);
        let mut robots: Vec<String> = if code == 0 {
            json_line(&out)["robots"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter(|r| {
                            r["nodes"].as_array().is_some_and(|n| {
                                n.len() == 9 && n.iter().all(|n| n["alive"] == true)
                            })
                        })
                        .filter_map(|r| r["robot"].as_str().map(String::from))
                        .collect()
                })
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        robots.sort();
        if robots.len() == 3 || Instant::now() > deadline {
            break robots;
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    let out = run.wait_with_output().expect("the fleet ends");
    let log = String::from_utf8_lossy(&out.stderr);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        seen,
        ["forklift-1", "forklift-2", "forklift-3"],
        "the monitor on the manager's router did not see the three forklifts"
    );
    assert_eq!(out.status.code(), Some(0), "{text}\n{log}");
    let lines: Vec<serde_json::Value> = text
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(lines.len(), 3, "{text}");
    for (k, r) in lines.iter().enumerate() {
        let me = format!("forklift-{}", k + 1);
        assert_eq!(r["robot"], me.as_str(), "{r}");
        assert_eq!(r["success"], true, "{r}");
        assert_eq!(r["missions_done"], 1, "{r}");
        one_bin_delivered_nothing_touched(r);
        // Each saw the two others in its world, and never came within 0.3 m of one.
        let others: Vec<String> = (1..=3)
            .map(|i| format!("forklift-{i}"))
            .filter(|o| *o != me)
            .collect();
        assert_eq!(r["forklifts_seen"], serde_json::json!(others), "{r}");
        assert!(
            r["closest_forklift_m"].as_f64().is_some_and(|c| c > 0.3),
            "{r}"
        );
    }
    // The order was enforced: someone waited for someone else.
    let waited = log.lines().any(|l| {
        l.contains(" waited ")
            && l.split(" waited ")
                .nth(1)
                .and_then(|w| w.split(' ').next())
                .and_then(|s| s.parse::<f64>().ok())
                .is_some_and(|s| s >= 5.0)
    });
    assert!(waited, "{log}");
}

#[test]
fn a_bad_fleet_file_is_refused_located_with_nothing_started() {
    let dir = std::env::temp_dir().join(format!("ff-fleet-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("fleet.yml");
    let maps = root().join("maps/factory.geojson");
    let graph = root().join("dataflows/fleet_robot.yml");
    std::fs::write(
        &file,
        format!(
            "fleet:\n  map: {}\n  listen: tcp/0.0.0.0:7460\nforklifts:\n  graph: {}\n  robots: [a, b, c, d]\n  time_limit_s: 600\n",
            maps.display(),
            graph.display()
        ),
    )
    .unwrap();
    let path = file.to_string_lossy().into_owned();
    for cmd in ["check", "run"] {
        let t0 = Instant::now();
        let (code, out, err) = forkflow(&[cmd, &path]);
        assert_eq!(code, 2, "{cmd}: {out}{err}");
        // The unspecified address (line 3) and one forklift too many for 3 parking places (line 6).
        assert!(err.contains("fleet.yml:3:11"), "{err}");
        assert!(err.contains("fleet.yml:6:11"), "{err}");
        assert!(err.contains("3 parking places"), "{err}");
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "{cmd} took long: nothing should start"
        );
    }
    // Plain TCP is refused unless the file says `insecure: true` (at the endpoint), and so is
    // `insecure: true` on a TLS endpoint (at the flag); the command line likewise.
    for (listen, at) in [
        ("listen: tcp/127.0.0.1:7460", "fleet.yml:3:11"),
        (
            "listen: tls/127.0.0.1:7460\n  insecure: true",
            "fleet.yml:4:13",
        ),
    ] {
        std::fs::write(
            &file,
            format!(
                "fleet:\n  map: {}\n  {listen}\nforklifts:\n  graph: {}\n  robots: [a]\n  time_limit_s: 600\n",
                maps.display(),
                graph.display()
            ),
        )
        .unwrap();
        let (code, out, err) = forkflow(&["check", &path]);
        assert_eq!(code, 2, "{listen}: {out}{err}");
        assert!(
            err.contains(at) && err.contains("insecure"),
            "{listen}: {err}"
        );
    }
    let maps = maps.to_string_lossy();
    for (args, says) in [
        (vec!["--listen", "tcp/127.0.0.1:7460"], "add --insecure"),
        (
            vec!["--listen", "tls/127.0.0.1:7460", "--insecure"],
            "plain TCP is `tcp/…`",
        ),
    ] {
        let mut cmd = vec!["fleet", "--map", &maps, "--robots", "a"];
        cmd.extend(args.iter().copied());
        let (code, out, err) = forkflow(&cmd);
        assert_eq!(code, 2, "{cmd:?}: {out}{err}");
        assert!(err.contains(says), "{cmd:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `check` of a fleet file builds the forklifts' graph with each forklift's settings (its home,
/// the manager's endpoint), opening nothing: a parameter every forklift shares the fault of is
/// listed once, located in the graph.
#[test]
fn check_of_a_fleet_file_builds_the_forklifts_graph_and_lists_a_shared_fault_once() {
    let maps = root().join("maps/");
    let graph = variant(
        "dataflows/fleet_robot.yml",
        &format!("fleet-check-{}", std::process::id()),
        &[
            ("map: ../maps/", format!("map: {}", maps.display())),
            (
                "    operator: safety\n",
                "    operator: safety\n    params: { margin_m: 50.0 }\n".into(),
            ),
        ],
    );
    let file = graph.with_extension("fleet.yml");
    std::fs::write(
        &file,
        format!(
            "fleet:\n  map: {}\nforklifts:\n  graph: {}\n  robots: [a, b]\n  time_limit_s: 600\n",
            maps.join("factory.geojson").display(),
            graph.display()
        ),
    )
    .unwrap();
    let t0 = Instant::now();
    let (code, out, err) = forkflow(&["check", &file.to_string_lossy()]);
    assert_eq!(code, 2, "{out}{err}");
    let refusal = format!(
        "{}:{}:13: node `safety`: the protective field",
        graph.display(),
        std::fs::read_to_string(&graph)
            .unwrap()
            .lines()
            .position(|l| l.contains("margin_m: 50.0"))
            .unwrap()
            + 1
    );
    assert_eq!(err.matches(&refusal).count(), 1, "{err}");
    assert!(
        err.ends_with("error: 1 problem found; nothing was started\n"),
        "{err}"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(10),
        "nothing should start"
    );
    let _ = std::fs::remove_file(&file);
    let _ = std::fs::remove_file(&graph);
}

#[test]
fn the_fleet_file_checks_and_draws_the_manager_and_every_forklift() {
    let (code, out, err) = forkflow(&["check", "dataflows/fleet.yml"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("forklifts forklift-1, forklift-2, forklift-3"),
        "{out}"
    );
    let (code, out, err) = forkflow(&["graph", "dataflows/fleet.yml"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("flowchart LR\n"), "{out}");
    for k in 1..=3 {
        assert!(
            out.contains(&format!("[\"forklift-{k}: machine robot\"]")),
            "{out}"
        );
        assert!(
            out.contains(&format!(
                "manager -.->|\"orders (zenoh)\"| forklift_{k}__link"
            )),
            "{out}"
        );
        // Each forklift's own links stay inside its graph.
        assert!(
            out.contains(&format!(
                "forklift_{k}__mission -->|\"forks: forks\"| forklift_{k}__fsm"
            )),
            "{out}"
        );
    }
}

/// The manager's router under access control from the fleet: another forklift's certificate
/// (forklift-2's) cannot put forklift-1's progress (which would release its reservations or end
/// its missions), its orders (which would steer it), or its footprint in the shared world; the
/// same certificate's own progress goes through. A reader on the router with a watching tool's
/// certificate sees what was let in.
#[test]
fn one_forklifts_certificate_cannot_put_anothers_orders_progress_or_footprint() {
    use msgs::{Msg, MsgKind, MsgRef, zeroed_box};
    use transport::tls::Role;
    use zenoh::Wait;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let endpoint = format!("tls/127.0.0.1:{}", common::free_port());
    let mut manager = fleet_manager(&[
        "--robots",
        "forklift-1,forklift-2",
        "--listen",
        &endpoint,
        "--for",
        "60",
    ]);
    let session = |name: &str, role: Role| common::session_as(&endpoint, name, role);
    let reader = session("fleet-reader", Role::Monitor);
    let key = |robot: &str, node: &str, output: &str| {
        transport::LinkName::new(robot, node, output).unwrap()
    };
    let progress_1 = key("forklift-1", "fleet-link", "progress");
    let progress_2 = key("forklift-2", "fleet-link", "progress");
    let orders_1 = key("forklift-1", "fleet-manager", "orders");
    let read =
        |k: &transport::LinkName, kind: MsgKind| reader.subscriber(k, kind, 100_000).unwrap();
    let (p1, p2, o1) = (
        read(&progress_1, MsgKind::FleetProgress),
        read(&progress_2, MsgKind::FleetProgress),
        read(&orders_1, MsgKind::FleetOrders),
    );
    let world = reader
        .zenoh()
        .declare_subscriber(runtime::world_key("forklift-1"))
        .wait()
        .unwrap();
    let intruder = session("forklift-2.robot", Role::Robot);
    let publisher = |k: &transport::LinkName, kind: MsgKind| intruder.publisher(k, kind).unwrap();
    let (to_p1, to_p2, to_o1) = (
        publisher(&progress_1, MsgKind::FleetProgress),
        publisher(&progress_2, MsgKind::FleetProgress),
        publisher(&orders_1, MsgKind::FleetOrders),
    );
    // Marked, to tell them from the manager's own orders to forklift-1.
    const MARK: f64 = 4321.0;
    let mut progress = zeroed_box::<msgs::FleetProgress>();
    progress.grant = 1;
    progress.along_m = MARK;
    progress.done = 1;
    let progress: Msg = progress.into();
    let mut orders = zeroed_box::<msgs::FleetOrders>();
    orders.grant = 99;
    orders.limit_m = MARK;
    let orders: Msg = orders.into();
    // Its own progress reaches the reader once the links are up; then the rest is sent.
    let t0 = Instant::now();
    let mut own = 0;
    while own == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "forklift-2's own progress never got through"
        );
        let _ = to_p2.publish(progress.as_ref());
        std::thread::sleep(Duration::from_millis(50));
        while p2.try_recv().is_some() {
            own += 1;
        }
    }
    let n = 2_000;
    let mut sent = [0u32; 3];
    for _ in 0..n {
        for (i, (p, m)) in [(&to_p1, &progress), (&to_o1, &orders)]
            .into_iter()
            .enumerate()
        {
            if matches!(
                p.publish(m.as_ref()),
                Ok(transport::remote::Published::Sent { .. })
            ) {
                sent[i] += 1;
            }
        }
        intruder
            .zenoh()
            .put(runtime::world_key("forklift-1"), vec![0u8; 48])
            .wait()
            .unwrap();
        sent[2] += 1;
        let _ = to_p2.publish(progress.as_ref());
    }
    std::thread::sleep(Duration::from_secs(1));
    let marked = |s: &transport::RemoteSubscriber| {
        let mut k = 0;
        while let Some(m) = s.try_recv() {
            match m.as_ref() {
                MsgRef::FleetProgress(p) if p.along_m == MARK => k += 1,
                MsgRef::FleetOrders(o) if o.limit_m == MARK => k += 1,
                _ => {}
            }
        }
        k
    };
    let mut own_after = 0;
    while p2.try_recv().is_some() {
        own_after += 1;
    }
    let got = [marked(&p1), marked(&o1), world.drain().count()];
    let _ = manager.kill();
    let _ = manager.wait();
    // Everything was put (a subscriber matched each key), none of it was let in.
    assert_eq!(sent, [n, n, n], "the intruder's puts did not all go out");
    assert_eq!(
        got,
        [0, 0, 0],
        "let in: progress, orders, footprints of forklift-1"
    );
    assert!(
        own_after > n as usize / 2,
        "forklift-2's own progress: {own_after} of {n}"
    );
}
