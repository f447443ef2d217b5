//! The stack in ROS 2, tried with clients nobody here wrote: zenoh's own Python binding is the
//! ROS 2 system's router (standing in for rmw_zenohd) and a ROS 2 node, rosbags decodes and
//! encodes the messages in CDR (ROS 2 Jazzy's definitions), xxhash checks the publishers' GIDs
//! (`cli/tests/clients/ros2`, installed from PyPI into a venv under the target directory).

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use serde_json::Value;

/// Held by each test of this file: they run one at a time. The publishing bridge's loop is a
/// background thread, which keeps the stack's full rate only where a core is left idle (as on
/// the truck at 1×), and the benchmark saturates the machine.
static HEAVY: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The Python ROS 2 peer, listening on its own loopback port.
struct Peer {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    port: u16,
}

impl Peer {
    /// Starts it (`None`: its client cannot be installed here, said by [`common::skip`]).
    fn start(test: &str, extra: &[&str]) -> Option<Self> {
        let (python, dir) = match common::pip_client("ros2") {
            Ok(p) => p,
            Err(why) => {
                common::skip(test, &why);
                return None;
            }
        };
        let port = common::free_port();
        let mut child = Command::new(python)
            .arg(dir.join("ros2_peer.py"))
            .args(["--port", &port.to_string()])
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let stdin = child.stdin.take();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        assert_eq!(
            line.trim(),
            format!("ready {port}"),
            "the ROS 2 peer did not start"
        );
        Some(Self {
            child,
            stdin,
            stdout,
            port,
        })
    }

    fn endpoint(&self) -> String {
        format!("tcp/127.0.0.1:{}", self.port)
    }

    /// Closes its stdin: it decodes what it recorded and says it in one JSON line.
    fn finish(mut self) -> Value {
        drop(self.stdin.take());
        let mut out = String::new();
        self.stdout.read_to_string(&mut out).unwrap();
        let status = self.child.wait().unwrap();
        assert!(status.success(), "the ROS 2 peer failed: {status}");
        common::json_line(&out)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `forkflow run FILE` as robot `robot`, its router on a free port, the bridge connected to
/// `ros2`; (the child, the router's endpoint).
fn spawn_run(file: &str, robot: &str, speed: &str, ros2: &str) -> (Child, String) {
    spawn_run_with(file, robot, speed, ros2, &[])
}

/// [`spawn_run`] with more `--set`s.
fn spawn_run_with(
    file: &str,
    robot: &str,
    speed: &str,
    ros2: &str,
    sets: &[String],
) -> (Child, String) {
    let listen = format!("tls/127.0.0.1:{}", common::free_port());
    let child = Command::new(env!("CARGO_BIN_EXE_forkflow"))
        .env("FORKFLOW_DEV_CA", common::dev_ca())
        .args(["run", file, "--speed", speed, "--json", "--robot", robot])
        .args([
            "--listen",
            &listen,
            "--set",
            &format!("ros2.connect={ros2}"),
        ])
        .args(sets.iter().flat_map(|s| ["--set", s.as_str()]))
        .current_dir(common::root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    (child, listen)
}

fn finish_run(run: Child) -> (Value, String) {
    let o = run.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(0), "{err}");
    (common::json_line(&String::from_utf8_lossy(&o.stdout)), err)
}

/// dataflows/ros2.yml at 4×: every topic, with its type and hash, its publisher's token and a
/// well-formed attachment on every sample (GID = xxh3-128 of the token, sequence from 1 with no
/// gap), at the stack's full rate (one message a tick); and what the messages say is what the
/// run did — the FSM's transitions and causes, the final pose at the goal, the frames.
#[test]
fn the_default_graph_is_a_ros2_node_that_ros2s_own_decoders_read() {
    let test = "the_default_graph_is_a_ros2_node_that_ros2s_own_decoders_read";
    let _heavy = HEAVY.lock().unwrap_or_else(|p| p.into_inner());
    let Some(peer) = Peer::start(test, &[]) else {
        return;
    };
    let robot = format!("rosa-{}", std::process::id());
    let ns = format!("/rosa_{}", std::process::id());
    // At 4×: the bridge's loop is a background thread, which must find idle CPU to keep up
    // (on the truck, 1×); the other tests of this file run beside it.
    let (run, _) = spawn_run("dataflows/ros2.yml", &robot, "4", &peer.endpoint());
    let (report, _) = finish_run(run);
    let ros = peer.finish();
    assert_eq!(report["success"], true, "{report}");
    let ticks = report["pacing"]["ticks"].as_u64().unwrap();

    let tokens: Vec<&str> = ros["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    let mangled = ns.replace('/', "%");
    assert!(
        tokens.iter().any(|t| t.starts_with("@ros2_lv/0/")
            && t.ends_with(&format!("/0/0/NN/%/{mangled}/forkflow"))),
        "no node token: {tokens:?}"
    );
    let expect = [
        ("scan", "sensor_msgs/msg/LaserScan"),
        ("odom", "nav_msgs/msg/Odometry"),
        ("plan", "nav_msgs/msg/Path"),
        ("cmd_vel", "geometry_msgs/msg/Twist"),
        ("costmap", "nav_msgs/msg/OccupancyGrid"),
        ("state", "std_msgs/msg/String"),
    ];
    let topics = &ros["topics"];
    for (name, ty) in expect
        .iter()
        .map(|(n, t)| (format!("{ns}/{n}"), *t))
        .chain([("/tf".to_string(), "tf2_msgs/msg/TFMessage")])
    {
        let t = &topics[&name];
        assert_eq!(t["type"], ty, "{name}: {t}");
        assert!(
            tokens.iter().any(|k| k.contains("/MP/") && k.contains(&format!("/{}/", name.replace('/', "%")))),
            "{name}: no publisher token"
        );
        assert_eq!(t["bad_attachments"], 0, "{name}: {t}");
        assert_eq!(t["errors"], 0, "{name}: rosbags could not decode some: {t}");
        assert_eq!(t["gids_are_its_tokens"], true, "{name}: {t}");
        assert_eq!(t["seq_in_order"], true, "{name}: {t}");
        assert_eq!(t["first_seq"], 1, "{name}: {t}");
        // One message a tick (the tf topic two: the pose's and the scan's mount), none lost on
        // the way: the sequence numbers have no gap.
        let per_tick = if name == "/tf" { 2 } else { 1 };
        // (The first few may come before the bridge has joined: at most 2 % of the ticks.)
        let count = t["count"].as_u64().unwrap();
        assert_eq!(t["seq_gaps"], 0, "{name}: {t}");
        assert!(
            count * 50 >= per_tick * ticks * 49 && count <= per_tick * (ticks + 1),
            "{name}: {count} messages in {ticks} ticks"
        );
    }
    // The FSM's transitions as the run reported them, word for word.
    let said: Vec<String> = topics[format!("{ns}/state")]["distinct"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let did: Vec<String> = report["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            format!(
                "{}: {}",
                s["state"].as_str().unwrap(),
                s["cause"].as_str().unwrap()
            )
        })
        .collect();
    assert_eq!(said, did);
    // The last pose is at the goal, in the map frame; the scan is the simulated lidar's.
    let odom = &topics[format!("{ns}/odom")]["last"];
    let (gx, gy) = common::goal_of("sim/scenarios/right_obstacle.yml");
    let off = ((odom["x"].as_f64().unwrap() - gx).powi(2)
        + (odom["y"].as_f64().unwrap() - gy).powi(2))
    .sqrt();
    assert!(
        off < 0.2,
        "the last odometry is {off:.3} m from the goal: {odom}"
    );
    assert_eq!(
        (odom["frame"].as_str(), odom["child"].as_str()),
        (Some("map"), Some("base_link"))
    );
    let scan = &topics[format!("{ns}/scan")]["last"];
    assert_eq!(scan["frame"], "laser");
    assert_eq!(scan["beams"], 1081);
    let last_stamp_s = scan["stamp_ns"].as_f64().unwrap() * 1e-9;
    assert!(last_stamp_s <= report["sim_time_s"].as_f64().unwrap() + 1e-9);
    let fov = scan["angle_max"].as_f64().unwrap() - scan["angle_min"].as_f64().unwrap();
    let inc = scan["angle_increment"].as_f64().unwrap();
    assert!((fov / inc - 1080.0).abs() < 0.05, "{scan}");
    assert_eq!(
        topics["/tf"]["frames"],
        serde_json::json!(["base_link->laser", "map->base_link"])
    );
    // The costmap: a full grid on ROS's scale, with the obstacle lethal; the planner's path was
    // published while avoiding it; the commands stay within the truck's speed.
    let grid = &topics[format!("{ns}/costmap")]["last"];
    assert_eq!(
        grid["cells"].as_u64(),
        Some(grid["width"].as_u64().unwrap() * grid["height"].as_u64().unwrap())
    );
    assert!(grid["min"].as_i64().unwrap() >= -1 && grid["max"].as_i64().unwrap() <= 100);
    assert!(
        topics[format!("{ns}/costmap")]["max_lethal_cells"]
            .as_u64()
            .unwrap()
            > 0
    );
    assert!(topics[format!("{ns}/plan")]["max_poses"].as_u64().unwrap() > 1);
    let vmax = topics[format!("{ns}/cmd_vel")]["max_speed_mps"]
        .as_f64()
        .unwrap();
    assert!(
        vmax > 0.1 && vmax <= safety::Limits::default().max_mps + 1e-9,
        "{vmax}"
    );
}

/// tests/fixtures/ros2_scan_in.yml: the lidar stage takes its scans from a ROS 2 topic that the
/// Python peer publishes (each simulated scan decoded and encoded again by rosbags, as a ROS 2
/// driver's), and the forklift still sees the obstacle, avoids it and arrives. A LaserScan cut
/// in half and a String on that topic are dropped and counted by the bridge (its health, as
/// `forkflow monitor` shows it), and change nothing else.
#[test]
fn a_scan_from_ros2_drives_the_stack_and_what_is_not_a_scan_is_dropped_and_counted() {
    let _heavy = HEAVY.lock().unwrap_or_else(|p| p.into_inner());
    let test = "a_scan_from_ros2_drives_the_stack_and_what_is_not_a_scan_is_dropped_and_counted";
    let robot = format!("rosb-{}", std::process::id());
    let ns = format!("/rosb_{}", std::process::id());
    let Some(peer) = Peer::start(
        test,
        &["--relay", &format!("{ns}/scan"), "/lidar_driver/scan"],
    ) else {
        return;
    };
    let (mut run, listen) = spawn_run(
        "tests/fixtures/ros2_scan_in.yml",
        &robot,
        "4",
        &peer.endpoint(),
    );
    let mut counted: Option<Value> = None;
    while run.try_wait().unwrap().is_none() {
        let (code, out, _) = common::forkflow(&[
            "monitor",
            "--once",
            "--json",
            "--connect",
            &listen,
            "--robot",
            &robot,
        ]);
        if code == 0
            && let Some(node) = common::json_line(&out)["robots"][0]["nodes"]
                .as_array()
                .and_then(|n| n.iter().find(|n| n["node"] == "ros2"))
            && node["dropped"].as_u64().unwrap_or(0) >= 2
        {
            counted = Some(node.clone());
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
    }
    let (report, err) = finish_run(run);
    let ros = peer.finish();
    assert_eq!(report["success"], true, "{report}\n{err}");
    // The obstacle was seen through the ROS 2 scans: the only scans the lidar stage had.
    assert!(report["avoid_time_s"].as_f64().unwrap() > 0.0, "{report}");
    assert_eq!(report["collisions"], 0);
    let ticks = report["pacing"]["ticks"].as_u64().unwrap();
    let relayed = ros["relayed"].as_u64().unwrap();
    assert!(
        relayed + 2 >= ticks,
        "{relayed} scans relayed in {ticks} ticks"
    );
    let node =
        counted.unwrap_or_else(|| panic!("the bridge never counted the two bad samples\n{err}"));
    // Both said where they came, and counted (with any scan a full queue pushed out).
    assert!(
        err.contains("LaserScan_/RIHS01_64c1")
            && err.contains("not a LaserScan: unexpected end of input"),
        "{err}"
    );
    assert!(
        err.contains("scan/std_msgs::msg::dds_::String_/")
            && err.contains("its key names another type"),
        "{err}"
    );
    assert!(node["dropped"].as_u64().unwrap() >= 2, "{node}\n{err}");
    assert_eq!(node["rejected"], 0, "{node}\n{err}");
    let _ = std::io::stderr().flush();
}

/// A ROS 2 router that demands mutual TLS (its own CA, not the graph's: here a site CA made with
/// `forkflow certs`): the bridge given `tls: { ca, cert, key }` joins it and its topics come
/// through, the FSM's transitions as the run reported them.
#[test]
fn the_bridge_joins_a_ros2_router_that_demands_mutual_tls() {
    let _heavy = HEAVY.lock().unwrap_or_else(|p| p.into_inner());
    let test = "the_bridge_joins_a_ros2_router_that_demands_mutual_tls";
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ros2-ca-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_string_lossy().into_owned();
    for args in [
        vec!["certs", "init", &d],
        vec!["certs", "issue", &d, "ros2-router", "--role", "offboard"],
        vec!["certs", "issue", &d, "ros2-bridge", "--role", "robot"],
    ] {
        let (code, out, err) = common::forkflow(&args);
        assert_eq!(code, 0, "{args:?}: {out}{err}");
    }
    let file = |n: &str| dir.join(n).to_string_lossy().into_owned();
    let Some(peer) = Peer::start(
        test,
        &[
            "--tls",
            &file("ca.pem"),
            &file("ros2-router.pem"),
            &file("ros2-router.key"),
        ],
    ) else {
        return;
    };
    let robot = format!("rosc-{}", std::process::id());
    let ns = format!("/rosc_{}", std::process::id());
    let tls = serde_json::json!({"ca": file("ca.pem"), "cert": file("ros2-bridge.pem"), "key": file("ros2-bridge.key")});
    let endpoint = format!("tls/127.0.0.1:{}", peer.port);
    let (run, _) = spawn_run_with(
        "dataflows/ros2.yml",
        &robot,
        "4",
        &endpoint,
        &[format!("ros2.tls={tls}")],
    );
    let (report, _) = finish_run(run);
    let ros = peer.finish();
    assert_eq!(report["success"], true, "{report}");
    let state = &ros["topics"][format!("{ns}/state")];
    let said: Vec<&str> = state["distinct"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    let last = report["states"].as_array().unwrap().last().unwrap().clone();
    let arrived = format!(
        "{}: {}",
        last["state"].as_str().unwrap(),
        last["cause"].as_str().unwrap()
    );
    assert_eq!(said.last(), Some(&arrived.as_str()), "{state}");
    assert!(
        ros["topics"][format!("{ns}/scan")]["count"]
            .as_u64()
            .unwrap()
            > 100
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `forkflow bench ros2` runs the default graph without and with the bridge and receives every
/// topic through the router it starts: both runs' loops measured, each of the seven topics
/// received (at most one message a loop, two on `/tf`), the ratio of the p99s what it says; a pace
/// of 0 is refused.
#[test]
fn bench_ros2_measures_the_loop_without_and_with_the_bridge_and_receives_every_topic() {
    let _heavy = HEAVY.lock().unwrap_or_else(|p| p.into_inner());
    let (code, out, err) =
        common::forkflow(&["bench", "ros2", "--speed", "20", "--rounds", "1", "--json"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let mode = |m: &str| {
        lines
            .iter()
            .find(|l| l["bridge"] == m)
            .unwrap_or_else(|| panic!("no `{m}` row:\n{out}"))
    };
    let (off, on) = (mode("off"), mode("on"));
    assert!(
        off["loops"].as_u64().unwrap() > 400 && on["loops"].as_u64().unwrap() > 400,
        "{out}"
    );
    let topics: Vec<&Value> = lines.iter().filter(|l| l.get("topic").is_some()).collect();
    let names: Vec<&str> = topics
        .iter()
        .map(|t| t["topic"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "/forklift_1/cmd_vel",
            "/forklift_1/costmap",
            "/forklift_1/odom",
            "/forklift_1/plan",
            "/forklift_1/scan",
            "/forklift_1/state",
            "/tf"
        ],
        "{out}"
    );
    for t in &topics {
        let per_loop = t["per_loop"].as_f64().unwrap();
        let most = if t["topic"] == "/tf" { 2.0 } else { 1.0 };
        // The bridge runs in the background: on a saturated machine (this test's) it may drop.
        assert!(per_loop > 0.3 * most && per_loop <= most + 0.02, "{t}");
    }
    let summary = lines.last().unwrap();
    let ratio = on["p99_us"].as_f64().unwrap() / off["p99_us"].as_f64().unwrap();
    assert!(
        (summary["p99_ratio"].as_f64().unwrap() - ratio).abs() < 1e-9,
        "{summary}"
    );
    assert_eq!(summary["met"], ratio <= 1.05, "{summary}");
    let (code, _, err) = common::forkflow(&["bench", "ros2", "--speed", "0"]);
    assert_eq!(code, 2, "{err}");
}

/// A `ros2_bridge` node whose parameters ROS 2 or the network rule would refuse is refused by
/// `forkflow check` and `forkflow run` before anything starts: exit 2, at the node, saying which
/// parameter and why.
#[test]
fn bad_ros2_parameters_are_refused_at_their_node_before_anything_starts() {
    let src = std::fs::read_to_string(common::root().join("dataflows/ros2.yml")).unwrap();
    let domain = "      domain_id: 0                  # ROS_DOMAIN_ID\n";
    let connect = "connect: tcp/127.0.0.1:7447";
    assert!(src.contains(domain) && src.contains(connect));
    let add = |param: &str| (domain, format!("{domain}      {param}\n"));
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let cases: Vec<((&str, String), &str)> = vec![
        (add("namespace: forklift"), "namespace `forklift`: a namespace starts with `/`"),
        (add("topics: { scan: sc-an }"), "topics.scan `sc-an`: `-` is not allowed"),
        (add("node_name: 2d"), "node_name `2d`: a part may not start with a digit"),
        (add("scan_in: /a//b"), "scan_in `/a//b`: an empty part"),
        (
            add("tls: { ca: /no/ca.pem, cert: /no/c.pem, key: /no/c.key }"),
            "plain TCP on a session with a certificate",
        ),
        (
            (connect, "connect: tls/127.0.0.1:7447\n      tls: { ca: /no/ca.pem, cert: /no/c.pem, key: /no/c.key }".into()),
            "tls.ca /no/ca.pem: no such file",
        ),
        ((connect, "connect: tcp/10.1.2.3:7447".into()), "outside 127.0.0.0/8; set `allow_off_host`"),
    ];
    for (i, ((from, to), why)) in cases.iter().enumerate() {
        let text = src
            .replacen(from, to, 1)
            .replace("../sim/", &format!("{}/sim/", common::root().display()));
        let path = dir.join(format!("ros2-bad-{}-{i}.yml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let p = path.to_string_lossy().into_owned();
        for cmd in ["check", "run"] {
            let (code, out, err) = common::forkflow(&[cmd, &p]);
            assert_eq!(code, 2, "{cmd} {to}: {out}{err}");
            assert!(
                err.contains(&format!("{p}:")) && err.contains("node `ros2`"),
                "{err}"
            );
            assert!(err.contains(why), "{to}: {err}");
            assert!(err.contains("nothing was started"), "{err}");
        }
        let _ = std::fs::remove_file(&path);
    }
}
