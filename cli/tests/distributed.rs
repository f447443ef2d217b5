//! `forkflow run` as a distributed system: the split graph on two machines (two network
//! namespaces joined by a veth pair when run as root, loopback otherwise), losing the offboard
//! machine mid-run, and a planner killed with SIGKILL and restarted while the bridge's watchdog
//! holds the forklift.
//!
//! Each test runs its own copy of a shipped dataflow file under its own robot id and zenoh
//! ports, so nothing it starts can meet another test's graph (or a user's running one).

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{default_graph, forkflow, free_port, json_line, pids_running, root, variant};

/// The graphs of these tests run one at a time: two cores, and a watchdog of 40 ms of wall time
/// at `--speed 5`.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// A running `forkflow run`, its output collected as it comes.
struct Run {
    child: Child,
    out: Arc<Mutex<String>>,
    err: Arc<Mutex<String>>,
    pumps: Vec<std::thread::JoinHandle<()>>,
}

fn collect(
    stream: impl std::io::Read + Send + 'static,
    into: Arc<Mutex<String>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines() {
            let Ok(line) = line else { break };
            let mut s = into.lock().unwrap();
            s.push_str(&line);
            s.push('\n');
        }
    })
}

impl Run {
    /// `forkflow run <dataflow> --machine <machine> --speed <speed> --json`, inside network
    /// namespace `netns` if given.
    fn start(dataflow: &Path, machine: &str, speed: f64, netns: Option<&str>) -> Run {
        Self::start_with(dataflow, machine, speed, netns, &[])
    }

    /// [`Run::start`] with `more` arguments.
    fn start_with(
        dataflow: &Path,
        machine: &str,
        speed: f64,
        netns: Option<&str>,
        more: &[&str],
    ) -> Run {
        let bin = env!("CARGO_BIN_EXE_forkflow");
        let mut c = match netns {
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns, bin]);
                c
            }
            None => Command::new(bin),
        };
        c.env("FORKFLOW_DEV_CA", common::dev_ca());
        c.arg("run")
            .arg(dataflow)
            .args([
                "--machine",
                machine,
                "--speed",
                &speed.to_string(),
                "--json",
            ])
            .args(more)
            .current_dir(root())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = c.spawn().unwrap();
        let out = Arc::new(Mutex::new(String::new()));
        let err = Arc::new(Mutex::new(String::new()));
        let pumps = vec![
            collect(child.stdout.take().unwrap(), out.clone()),
            collect(child.stderr.take().unwrap(), err.clone()),
        ];
        Run {
            child,
            out,
            err,
            pumps,
        }
    }

    fn stdout(&self) -> String {
        self.out.lock().unwrap().clone()
    }

    fn stderr(&self) -> String {
        self.err.lock().unwrap().clone()
    }

    /// Waits until stdout holds `what`; panics with both outputs after `timeout`.
    fn wait_for(&mut self, what: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while !self.stdout().contains(what) {
            if Instant::now() > deadline || matches!(self.child.try_wait(), Ok(Some(_))) {
                panic!(
                    "no `{what}` within {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    self.stdout(),
                    self.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for the exit (killing it after `timeout`): (exit code, stdout, stderr).
    fn finish(mut self, timeout: Duration) -> (i32, String, String) {
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                break s;
            }
            if Instant::now() > deadline {
                // What every process of the run was doing when it did not end, for the failure.
                let threads = threads_below(self.child.id());
                self.err.lock().unwrap().push_str(&format!(
                    "[test] no exit within {timeout:?}; threads:\n{threads}"
                ));
                let _ = self.child.kill();
                break self.child.wait().unwrap();
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        for p in self.pumps.drain(..) {
            let _ = p.join();
        }
        (status.code().unwrap_or(-1), self.stdout(), self.stderr())
    }
}

impl Drop for Run {
    /// Stops a run still going the way Ctrl-C does (SIGTERM: its supervisor stops every node and
    /// cleans its shared memory), and kills it only if it does not end within 5 s.
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            // SAFETY: kill(2) on our own unreaped child.
            unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
            let deadline = Instant::now() + Duration::from_secs(5);
            while matches!(self.child.try_wait(), Ok(None)) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Every thread of process `root` and of its descendants: `pid/tid name state wchan`, one a
/// line (from /proc).
fn threads_below(root: u32) -> String {
    let read = |p: String| std::fs::read_to_string(p).unwrap_or_default();
    let mut parents: Vec<(u32, u32)> = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else {
            continue;
        };
        // `pid (comm) state ppid ...`: the fields after the last ')'.
        let stat = read(format!("/proc/{pid}/stat"));
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if let Some(ppid) = ppid {
            parents.push((pid, ppid));
        }
    }
    let mut tree = vec![root];
    let mut i = 0;
    while i < tree.len() {
        let p = tree[i];
        tree.extend(parents.iter().filter(|(_, pp)| *pp == p).map(|(c, _)| *c));
        i += 1;
    }
    let mut out = String::new();
    for pid in tree {
        let cmd = read(format!("/proc/{pid}/cmdline")).replace('\0', " ");
        out.push_str(&format!("{pid}: {}\n", cmd.trim()));
        for t in std::fs::read_dir(format!("/proc/{pid}/task"))
            .into_iter()
            .flatten()
            .flatten()
        {
            let tid = t.file_name().to_string_lossy().into_owned();
            let base = format!("/proc/{pid}/task/{tid}");
            let stat = read(format!("{base}/stat"));
            let state = stat
                .rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().next())
                .unwrap_or("?")
                .to_string();
            out.push_str(&format!(
                "  {tid} {} {state} {}\n",
                read(format!("{base}/comm")).trim(),
                read(format!("{base}/wchan")).trim()
            ));
        }
    }
    out
}

fn sh(args: &[&str]) -> bool {
    Command::new(args[0])
        .args(&args[1..])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Two network namespaces joined by a veth pair, `10.77.<n>.1` and `10.77.<n>.2`, loopback up
/// in both; removed (with whatever still runs in them) when dropped, whatever happened.
struct TwoHosts {
    names: [String; 2],
    addrs: [String; 2],
}

impl TwoHosts {
    /// `None` (with the reason) when this process is not root or cannot make namespaces.
    fn create() -> Result<TwoHosts, String> {
        let uid = std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find_map(|l| l.strip_prefix("Uid:"))
                    .and_then(|r| r.split_whitespace().next().map(str::to_string))
            })
            .unwrap_or_default();
        if uid != "0" {
            return Err("needs root (network namespaces)".into());
        }
        let n = std::process::id() % 250 + 1;
        let hosts = TwoHosts {
            names: [format!("ffrobot{n}"), format!("ffoffb{n}")],
            addrs: [format!("10.77.{n}.1"), format!("10.77.{n}.2")],
        };
        hosts.remove(); // left over from a killed run with the same pid
        let [a, b] = [&hosts.names[0], &hosts.names[1]];
        let (va, vb) = (format!("ffr{n}"), format!("ffo{n}"));
        let steps: Vec<Vec<String>> = vec![
            vec!["ip".into(), "netns".into(), "add".into(), a.clone()],
            vec!["ip".into(), "netns".into(), "add".into(), b.clone()],
            format!("ip link add {va} netns {a} type veth peer name {vb} netns {b}")
                .split(' ')
                .map(String::from)
                .collect(),
            format!("ip -n {a} addr add {}/24 dev {va}", hosts.addrs[0])
                .split(' ')
                .map(String::from)
                .collect(),
            format!("ip -n {b} addr add {}/24 dev {vb}", hosts.addrs[1])
                .split(' ')
                .map(String::from)
                .collect(),
            format!("ip -n {a} link set {va} up")
                .split(' ')
                .map(String::from)
                .collect(),
            format!("ip -n {b} link set {vb} up")
                .split(' ')
                .map(String::from)
                .collect(),
            format!("ip -n {a} link set lo up")
                .split(' ')
                .map(String::from)
                .collect(),
            format!("ip -n {b} link set lo up")
                .split(' ')
                .map(String::from)
                .collect(),
        ];
        for step in &steps {
            let args: Vec<&str> = step.iter().map(String::as_str).collect();
            if !sh(&args) {
                return Err(format!("`{}` failed", step.join(" ")));
            }
        }
        Ok(hosts)
    }

    fn remove(&self) {
        for ns in &self.names {
            if let Ok(out) = Command::new("ip").args(["netns", "pids", ns]).output() {
                for pid in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                    sh(&["kill", "-9", pid]);
                }
            }
            sh(&["ip", "netns", "del", ns]);
        }
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        self.remove();
    }
}

/// The split graph and where its two machines run: in two namespaces when possible, else both
/// on loopback (a user's plain test run).
struct Split {
    dataflow: PathBuf,
    hosts: Option<TwoHosts>,
}

impl Split {
    fn new(robot: &str) -> Split {
        let hosts = match TwoHosts::create() {
            Ok(h) => Some(h),
            Err(why) => {
                eprintln!("two network namespaces skipped ({why}): both machines on loopback");
                None
            }
        };
        let (robot_ep, offboard_ep) = match &hosts {
            Some(h) => (
                format!("tls/{}:7457", h.addrs[0]),
                format!("tls/{}:7458", h.addrs[1]),
            ),
            None => (
                format!("tls/127.0.0.1:{}", free_port()),
                format!("tls/127.0.0.1:{}", free_port()),
            ),
        };
        let dataflow = variant(
            "dataflows/split.yml",
            robot,
            &[
                (
                    "zenoh: { listen: [tls/127.0.0.1:7457] }",
                    format!("zenoh: {{ listen: [{robot_ep}] }}"),
                ),
                (
                    "zenoh: { listen: [tls/127.0.0.1:7458], connect: [tls/127.0.0.1:7457] }",
                    format!("zenoh: {{ listen: [{offboard_ep}], connect: [{robot_ep}] }}"),
                ),
            ],
        );
        Split { dataflow, hosts }
    }

    fn start(&self, machine: &str, speed: f64) -> Run {
        self.start_with(machine, speed, &[])
    }

    /// [`Split::start`] with `more` arguments.
    fn start_with(&self, machine: &str, speed: f64, more: &[&str]) -> Run {
        let ns = self.hosts.as_ref().map(|h| match machine {
            "robot" => h.names[0].as_str(),
            _ => h.names[1].as_str(),
        });
        Run::start_with(&self.dataflow, machine, speed, ns, more)
    }
}

/// A process is a machine's: `--process '*=stack'` on both machines of the split graph runs one
/// process on each, the links between them over zenoh in that process's one wait.
#[test]
fn the_split_graph_with_one_process_per_machine_reaches_the_goal_on_both() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let split = Split::new(&format!("splitone-{}", std::process::id()));
    let one = ["--process", "*=stack"];
    let robot = split.start_with("robot", 5.0, &one);
    let offboard = split.start_with("offboard", 5.0, &one);
    let (code, out, robot_err) = robot.finish(Duration::from_secs(90));
    let mut on_robot = assert_clean_success("robot", code, &out, &robot_err);
    assert!(
        robot_err.contains("starting 7 node(s) on machine `robot` in 1 process(es)"),
        "{robot_err}"
    );
    let (code, out, err) = offboard.finish(Duration::from_secs(30));
    let mut on_offboard = assert_clean_success("offboard", code, &out, &err);
    assert!(
        err.contains("starting 2 node(s) on machine `offboard` in 1 process(es)"),
        "{err}"
    );
    for r in [&mut on_robot, &mut on_offboard] {
        let o = r.as_object_mut().unwrap();
        o.remove("compute_us");
        o.remove("hop_us");
    }
    assert_eq!(
        on_offboard, on_robot,
        "the offboard side prints the robot's result"
    );
    drop(split);
}

fn assert_clean_success(who: &str, code: i32, out: &str, err: &str) -> serde_json::Value {
    assert_eq!(code, 0, "{who}: stdout:\n{out}\nstderr:\n{err}");
    let r = json_line(out);
    assert_eq!(r["success"], true, "{who}: {r}");
    assert_eq!(r["collisions"], 0, "{who}: {r}");
    assert_eq!(r["corridor_violations"], 0, "{who}: {r}");
    r
}

#[test]
fn the_split_graph_runs_on_two_machines_and_the_robot_survives_losing_the_offboard_one() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let robot_id = format!("split-{}", std::process::id());
    let split = Split::new(&robot_id);

    // 1. Both sides to the end: the mission comes from offboard, the monitor there sees the
    //    robot's state, and both print the robot's result.
    let robot = split.start("robot", 5.0);
    let offboard = split.start("offboard", 5.0);
    let (code, out, robot_err) = robot.finish(Duration::from_secs(90));
    let on_robot = assert_clean_success("robot", code, &out, &robot_err);
    assert!(
        robot_err.contains("machine `offboard` joined"),
        "{robot_err}"
    );
    let (code, out, err) = offboard.finish(Duration::from_secs(30));
    let mut on_offboard = assert_clean_success(
        "offboard",
        code,
        &out,
        &format!("{err}\nthe robot's stderr:\n{robot_err}"),
    );
    let mut on_robot = on_robot;
    // Each side gives the compute of its own machine's nodes; the rest is the robot's result.
    let nodes = |r: &mut serde_json::Value| -> Vec<String> {
        let c = r.as_object_mut().and_then(|o| o.remove("compute_us"));
        let mut ids: Vec<String> = c
            .as_ref()
            .and_then(|c| c.as_object())
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default();
        ids.sort();
        ids
    };
    assert_eq!(
        nodes(&mut on_robot),
        [
            "bridge", "clmpc", "costmap", "fsm", "lidar", "planner", "safety"
        ]
    );
    assert_eq!(nodes(&mut on_offboard), ["mission", "monitor"]);
    // … and the hops of its own machine's links: the robot's local chain; none offboard, whose
    // nodes' inputs all come over zenoh.
    let hops = |r: &mut serde_json::Value| -> Vec<String> {
        let h = r.as_object_mut().and_then(|o| o.remove("hop_us"));
        h.as_ref()
            .and_then(|h| h.as_object())
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default()
    };
    let on_robot_hops = hops(&mut on_robot);
    for hop in [
        "lidar.scan",
        "costmap.points",
        "fsm.grid",
        "clmpc.path",
        "bridge.cmd",
    ] {
        assert!(
            on_robot_hops.iter().any(|h| h == hop),
            "{hop}: {on_robot_hops:?}"
        );
    }
    assert_eq!(hops(&mut on_offboard), Vec::<String>::new());
    assert_eq!(
        on_offboard, on_robot,
        "the offboard side prints the robot's result"
    );
    for seen in ["[monitor] t=", "state=Move", "state=Avoid", "→ Arrived"] {
        assert!(
            out.contains(seen),
            "offboard never saw `{seen}`:\n{out}\noffboard's stderr:\n{err}\nrobot's stderr:\n{robot_err}"
        );
    }

    // 2. The offboard side dies mid-run (SIGKILL to its supervisor; its nodes follow): the robot
    //    goes on with the mission it holds, reports the lost machine, and arrives.
    let robot = split.start("robot", 5.0);
    let mut offboard = split.start("offboard", 5.0);
    offboard.wait_for("state=Avoid", Duration::from_secs(60));
    offboard.child.kill().unwrap();
    let (code, out, err) = robot.finish(Duration::from_secs(90));
    assert_clean_success("robot after losing offboard", code, &out, &err);
    assert!(
        err.contains("machine `offboard` lost"),
        "the loss was not reported:\n{err}"
    );
    drop(offboard);
    // What the killed side left in shared memory, as its next start would clean it.
    let cfg = transport::LocalConfig::new(&runtime::namespace(&robot_id, "offboard")).unwrap();
    drop(transport::Local::open(&cfg, "test-cleanup"));
    transport::Local::purge_namespace(&cfg).unwrap();
    drop(split); // the namespaces go, with anything left in them
}

#[test]
fn a_planner_killed_mid_run_stops_the_forklift_restarts_the_mission_resumes_and_the_recording_replays()
 {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let robot = format!("kill-{}", std::process::id());
    let dataflow = variant(
        "dataflow.yml",
        &robot,
        &[
            (
                "tls/127.0.0.1:7457",
                format!("tls/127.0.0.1:{}", free_port()),
            ),
            (
                "    operator: planner\n",
                "    operator: planner\n    restart: on-failure\n".into(),
            ),
        ],
    );
    let path = dataflow.to_string_lossy().into_owned();
    let rec = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{robot}.mcap"));
    let rec_s = rec.to_string_lossy().into_owned();
    let run = Run::start_with(&dataflow, "robot", 2.0, None, &["--record", &rec_s]);
    let deadline = Instant::now() + Duration::from_secs(30);
    let planner = loop {
        if let Some(&pid) = pids_running(&["node", "planner", "--dataflow", &path]).first() {
            break pid;
        }
        assert!(
            Instant::now() < deadline,
            "the planner never started:\n{}",
            run.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    // Mid-Avoid, beside the obstacle (Avoid lasts from ~6 s to ~16 s of graph time): about 8 s
    // of graph time in at 2×.
    std::thread::sleep(Duration::from_millis(4000));
    assert!(sh(&["kill", "-9", &planner.to_string()]));
    let (code, out, err) = run.finish(Duration::from_secs(90));
    let r = assert_clean_success("run", code, &out, &err);
    assert!(
        err.contains("node `planner` failed (killed by signal 9 (SIGKILL)); restarting"),
        "{err}"
    );
    // What held the forklift while the planner restarted: the safety layer (the tracker silent
    // for 0.2 s: zero, `stale`, every 50 ms scan) or, should it lag, the bridge's watchdog.
    let stops = r["watchdog_stops"].as_array().unwrap();
    if stops.is_empty() {
        // The gap lasted the restart: 0.5 s of wall time at 2×, less the one pacing wait and
        // the layer's 0.2 s: at least 0.35 s of graph time, 7 scans of zero.
        let n = r["safety_stops"].as_u64().unwrap_or(0);
        assert!(
            n >= 7,
            "neither the safety layer nor the watchdog held the forklift: {r}"
        );
    } else {
        // Ground truth from the simulator: the longest stretch without fresh commands.
        let stops = r["watchdog_stops"].as_array().unwrap();
        let w = stops
            .iter()
            .max_by(|a, b| {
                let d = |w: &serde_json::Value| {
                    w["resumed_s"].as_f64().unwrap_or(f64::MAX) - w["tripped_s"].as_f64().unwrap()
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap_or_else(|| panic!("the watchdog never held the forklift: {r}"));
        let f = |k: &str| w[k].as_f64().unwrap_or_else(|| panic!("no {k} in {w}"));
        // The kill came in Avoid: the state in force when the watchdog tripped.
        let state_at = |t: f64| {
            r["states"]
                .as_array()
                .unwrap()
                .iter()
                .take_while(|s| s["t"].as_f64().unwrap() <= t)
                .last()
                .map(|s| s["state"].as_str().unwrap().to_string())
        };
        assert_eq!(
            state_at(f("tripped_s")).as_deref(),
            Some("avoid"),
            "not killed in Avoid: {r}"
        );
        // The drive was zeroed within the watchdog period (200 ms) and one tick (50 ms) of the last
        // command; the gap lasted the restart: 0.5 s of wall time, of which the world may spend up
        // to one pacing wait (200 ms, no graph time: above real time it waits once for the answer
        // that does not come) standing, the rest at 2×, less the watchdog's 0.25 s: at least 0.35 s.
        assert!(f("tripped_s") - f("last_command_s") <= 0.25 + 1e-6, "{w}");
        let held = f("resumed_s") - f("tripped_s");
        assert!(held >= 0.35 - 1e-6, "{w}");
        // It braked meanwhile at its acceleration limit (0.5 m/s²), or stood still.
        let braked = f("speed_at_trip_mps") - f("speed_at_resume_mps");
        assert!(
            w["standstill_s"].is_number() || braked >= 0.4 * held,
            "did not brake: {w}"
        );
    }
    // And after the restart the mission went on to the goal (success above).

    // The run was recorded: the planner's two lives replay, each from its own start; the
    // killed one up to the last output its trace holds.
    assert!(
        err.contains("the trace of planner was cut 1 time(s) (killed and restarted)"),
        "{err}"
    );
    let (code, out, err) = forkflow(&["replay", &rec_s, "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    let r = json_line(&out);
    assert!(r["recorded"].as_u64().unwrap() > 400, "{r}");
    assert_eq!(r["identical"], r["recorded"], "{r}");
    for n in r["nodes"].as_array().unwrap() {
        let starts = if n["node"] == "planner" { 2 } else { 1 };
        assert_eq!(n["starts"], starts, "{n}");
        assert!(n["recorded"].as_u64().unwrap() > 0, "{n}");
        assert_eq!(n["identical"], n["recorded"], "{n}");
        assert_eq!(n["replayed"], n["recorded"], "{n}");
    }
    let _ = std::fs::remove_file(&rec);
}

/// `forkflow monitor --once --json` of `robot` on `endpoint`, polled until `want` holds of it
/// (exit 1, an error, until the run's router is up); panics with the last snapshot after
/// `timeout`.
fn monitor_until(
    endpoint: &str,
    robot: &str,
    timeout: Duration,
    want: &dyn Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let deadline = Instant::now() + timeout;
    loop {
        let (code, out, err) = forkflow(&[
            "monitor",
            "--once",
            "--json",
            "--connect",
            endpoint,
            "--robot",
            robot,
        ]);
        let v = if code == 0 {
            json_line(&out)
        } else {
            serde_json::json!({ "error": err })
        };
        if want(&v) {
            return v;
        }
        assert!(
            Instant::now() < deadline,
            "never saw what was wanted; last: {v}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// `forkflow echo KEY` on `endpoint` while it runs, its JSON lines collected; stopped when
/// dropped.
struct Echo {
    child: Child,
    out: Arc<Mutex<String>>,
}

impl Echo {
    fn start(endpoint: &str, key: &str) -> Echo {
        let mut child = Command::new(env!("CARGO_BIN_EXE_forkflow"))
            .env("FORKFLOW_DEV_CA", common::dev_ca())
            .args(["echo", key, "--connect", endpoint, "--for", "120"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let out = Arc::new(Mutex::new(String::new()));
        collect(child.stdout.take().unwrap(), out.clone());
        Echo { child, out }
    }

    /// The messages so far: (key, message), in arrival order.
    fn messages(&self) -> Vec<(String, serde_json::Value)> {
        self.out
            .lock()
            .unwrap()
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .map(|v| {
                (
                    v["key"].as_str().unwrap_or("").to_string(),
                    v["msg"].clone(),
                )
            })
            .collect()
    }
}

impl Drop for Echo {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The tracker killed with SIGKILL mid-Avoid, swerving past the box. `dataflow.yml` restarts no
/// node, so it stays dead: the forklift must come to a standstill within its braking from the
/// speed it had, touch nothing, and stay stopped until the run's time limit ends the run.
///
/// Seen from outside the run: the run's JSON report (ground truth: collisions, the states, and
/// the bridge's watchdog stops with the last command, the speed and when the simulated truck
/// stood), and the tracker's and the safety layer's commands and the bridge's wheel odometry on
/// their zenoh taps (`forkflow echo`; the simulated encoders read the true wheel speeds to
/// within a few per cent, and exactly zero at a standstill). Times are graph time (message
/// stamps), which the machine's load slows but does not stretch.
///
/// What stops it is the bridge's watchdog, 200 ms after the last command it took (the safety
/// layer says `stale` on every scan, and makes up no command). Should a zero come from
/// elsewhere, no watchdog stop opens, and the odometry says when the truck stood: held to the
/// same bound.
#[test]
fn a_tracker_killed_mid_run_stops_the_forklift_within_its_braking_and_touches_nothing() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let (robot, endpoint, dataflow) = default_graph("trk");
    let path = dataflow.to_string_lossy().into_owned();
    // Avoid lasts from ~6 s to ~16 s of graph time; the run ends at 20 s (10 s of wall time at
    // 2×), the truck standing since shortly after the kill.
    let limit_s = 20.0;
    let run = Run::start_with(
        &dataflow,
        "robot",
        2.0,
        None,
        &["--set", &format!("bridge.time_limit_s={limit_s}")],
    );
    // In Avoid, swerving up to the box (it spans x 7.6–8.4 m), whatever the machine's load.
    monitor_until(&endpoint, &robot, Duration::from_secs(40), &|v| {
        let r = &v["robots"][0];
        r["fsm"]["state"] == "Avoid" && r["pose"]["x"].as_f64().is_some_and(|x| x > 6.0)
    });
    let cmds = Echo::start(&endpoint, &format!("forkflow/{robot}/*/cmd"));
    let odom = Echo::start(&endpoint, &format!("forkflow/{robot}/bridge/odom"));
    let deadline = Instant::now() + Duration::from_secs(10);
    while cmds.messages().len() < 4 || odom.messages().len() < 2 {
        assert!(Instant::now() < deadline, "the taps were not heard");
        std::thread::sleep(Duration::from_millis(20));
    }
    let clmpc = pids_running(&["node", "clmpc", "--dataflow", &path]);
    assert_eq!(clmpc.len(), 1, "{clmpc:?}");
    assert!(sh(&["kill", "-9", &clmpc[0].to_string()]));
    let (code, out, err) = run.finish(Duration::from_secs(60));
    let (cmds, odom) = (cmds.messages(), odom.messages());
    assert!(
        err.contains("node `clmpc` failed (killed by signal 9 (SIGKILL)); not restarted"),
        "{err}"
    );
    // Without its tracker the mission cannot end: the time limit does, exit 1, nothing touched.
    assert_eq!(code, 1, "stdout:\n{out}\nstderr:\n{err}");
    let r = json_line(&out);
    assert!(
        r["reason"]
            .as_str()
            .is_some_and(|s| s.starts_with(&format!("time limit of {limit_s} s passed"))),
        "{r}"
    );
    assert_eq!(r["collisions"], 0, "touched something: {r}");
    assert_eq!(r["corridor_violations"], 0, "{r}");

    let stamp = |m: &serde_json::Value, kind: &str| {
        m[kind]["header"]["stamp_ns"].as_u64().unwrap() as f64 * 1e-9
    };
    // The taps drop what they cannot keep up with (a loaded machine loses some): each figure
    // below takes the simulator's record first, and bounds what the taps saw by it.
    // The tracker's last command as heard: its own, or the safety layer passing one on (with
    // the tracker's stamp; the safety layer moves the truck only on the tracker's word).
    let heard_s = cmds
        .iter()
        .filter(|(k, m)| {
            k.ends_with("/clmpc/cmd")
                || (k.ends_with("/safety/cmd")
                    && (m["DriveCmd"]["v_mps"] != 0.0 || m["DriveCmd"]["omega_rps"] != 0.0))
        })
        .map(|(_, m)| stamp(m, "DriveCmd"))
        .fold(f64::NEG_INFINITY, f64::max);
    // The wheel odometry: (t, v, ω); still as the simulator counts a standstill.
    let odom: Vec<(f64, f64, f64)> = odom
        .iter()
        .map(|(_, m)| {
            let tw = &m["Odometry"]["twist"];
            (
                stamp(m, "Odometry"),
                tw["v"].as_f64().unwrap(),
                tw["omega"].as_f64().unwrap(),
            )
        })
        .collect();
    let still = |o: &(f64, f64, f64)| {
        o.1.abs() <= sim::world::STOPPED_SPEED_MPS && o.2.abs() <= sim::world::STOPPED_YAW_RATE_RPS
    };
    // What stopped it. The bridge's watchdog: the stop the kill opened is the only one never
    // resumed (others, a command late under load, closed again), and the simulator saw the
    // truck stand. Or the safety layer, zeroing a silent tracker itself: the odometry says when
    // the truck stood.
    let open: Vec<&serde_json::Value> = r["watchdog_stops"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| w["resumed_s"].is_null())
        .collect();
    let (last_s, v0, stood_s, by) = match open.as_slice() {
        [w] => {
            let f = |k: &str| w[k].as_f64().unwrap_or_else(|| panic!("no {k} in {w}"));
            assert!(heard_s <= f("last_command_s") + 1e-6, "{heard_s} s: {w}");
            // Zeroed within the watchdog period (200 ms) and a tick (50 ms).
            assert!(f("tripped_s") - f("last_command_s") <= 0.25 + 1e-6, "{w}");
            let stood = w["standstill_s"]
                .as_f64()
                .unwrap_or_else(|| panic!("never stood: {w}"));
            (
                f("last_command_s"),
                f("speed_at_trip_mps"),
                stood,
                "the bridge's watchdog",
            )
        }
        [] => {
            let zeros = cmds
                .iter()
                .any(|(k, m)| k.ends_with("/safety/cmd") && stamp(m, "DriveCmd") > heard_s);
            assert!(
                zeros,
                "neither the watchdog nor the safety layer stopped it: {r}"
            );
            let moving_s = odom
                .iter()
                .filter(|o| !still(o))
                .map(|o| o.0)
                .fold(heard_s, f64::max);
            let stood = odom
                .iter()
                .find(|o| o.0 > moving_s)
                .map_or(f64::INFINITY, |o| o.0);
            let v0 = odom
                .iter()
                .rev()
                .find(|o| o.0 <= heard_s)
                .map_or(0.0, |o| o.1);
            (heard_s, v0, stood, "the safety layer")
        }
        _ => panic!("several stops never resumed: {r}"),
    };
    // Killed while moving, in Avoid.
    let state_at = |t: f64| {
        r["states"]
            .as_array()
            .unwrap()
            .iter()
            .take_while(|s| s["t"].as_f64().unwrap() <= t)
            .last()
            .map(|s| s["state"].as_str().unwrap().to_string())
    };
    assert_eq!(state_at(last_s).as_deref(), Some("avoid"), "{r}");
    assert!(v0 >= 0.2, "not moving when killed: {v0} m/s at {last_s} s");
    // Stood within the drive's zeroing (0.25 s) and its braking from v0 at 0.5 m/s² (the
    // simulated truck's), with 0.5 s to spare for the drive's lag and the ticks.
    let took = stood_s - last_s;
    let bound = 0.25 + v0 / 0.5 + 0.5;
    assert!(
        took <= bound,
        "stood {took:.2} s after the last command (at {v0:.2} m/s), more than {bound:.2} s, by {by}"
    );
    // And stayed stopped to the end of the run, as the odometry saw it (a tick after the
    // standstill on; its last message within 2 s of the time limit).
    let end_s = odom.last().map_or(0.0, |o| o.0);
    assert!(end_s >= limit_s - 2.0, "the odometry stops at {end_s} s");
    let moved: Vec<&(f64, f64, f64)> = odom
        .iter()
        .filter(|o| o.0 >= stood_s + 0.05 + 1e-6 && !still(o))
        .collect();
    assert!(
        moved.is_empty(),
        "moved after the standstill at {stood_s} s: {moved:?}"
    );
    eprintln!(
        "tracker's last command at {last_s:.2} s (heard {heard_s:.2} s) at {v0:.2} m/s; standstill {took:.2} s later (bound {bound:.2} s), by {by}; min clearance {} m",
        r["min_clearance_m"]
    );
}

#[test]
fn monitor_sees_the_robot_its_nodes_and_its_state_and_reports_a_killed_node_lost() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    // Nothing to watch yet: a plain error, at once, no hang.
    let port = free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let t0 = Instant::now();
    let (code, _, err) = forkflow(&["monitor", "--once", "--json", "--connect", &endpoint]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("cannot reach a forkflow router"), "{err}");
    assert!(
        !err.contains(" at /"),
        "a source path in the message: {err}"
    );
    assert!(t0.elapsed() < Duration::from_secs(10));

    let robot = format!("mon-{}", std::process::id());
    let dataflow = variant(
        "dataflow.yml",
        &robot,
        &[("tls/127.0.0.1:7457", endpoint.clone())],
    );
    let run = Run::start(&dataflow, "robot", 0.5, None);
    let snapshot = |want: &dyn Fn(&serde_json::Value) -> bool| {
        monitor_until(&endpoint, &robot, Duration::from_secs(30), want)
    };
    let v = snapshot(&|v| {
        v["robots"][0]["fsm"]["state"] == "Move"
            && v["robots"][0]["nodes"]
                .as_array()
                .is_some_and(|n| n.len() == 8 && n.iter().all(|n| n["alive"] == true))
    });
    let r = &v["robots"][0];
    assert_eq!(r["robot"], robot.as_str());
    assert_eq!(r["machines"], serde_json::json!(["robot"]));
    assert!(r["pose"]["x"].as_f64().unwrap() > 0.4, "{r}");
    assert_eq!(r["lost_nodes"], serde_json::json!([]));
    // The router is mutual TLS: plain TCP to its port, or a certificate of another CA, opens no
    // session (the monitor that presents the development CA's `monitor` just did).
    let port = endpoint.rsplit(':').next().unwrap();
    let (code, _, err) = forkflow(&[
        "monitor",
        "--once",
        "--json",
        "--connect",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    assert_eq!(code, 1, "plain TCP reached the router: {err}");
    assert!(err.contains("cannot reach a forkflow router"), "{err}");
    let other = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{robot}-other-ca"));
    let _ = std::fs::remove_dir_all(&other);
    let other_s = other.to_string_lossy().into_owned();
    assert_eq!(forkflow(&["certs", "init", &other_s]).0, 0);
    assert_eq!(
        forkflow(&["certs", "issue", &other_s, "intruder", "--role", "monitor"]).0,
        0
    );
    let (code, _, err) = forkflow(&[
        "monitor",
        "--once",
        "--json",
        "--connect",
        &endpoint,
        "--certs",
        &other_s,
        "--identity",
        "intruder",
    ]);
    assert_eq!(
        code, 1,
        "another CA's certificate reached the router: {err}"
    );
    assert!(err.contains("cannot reach a forkflow router"), "{err}");
    // Every node's counters come with its health (what it refused, dropped, stopped for).
    // What stops the forklift when a stage dies: the safety layer (`stale`) or the bridge's
    // watchdog.
    let bridge_stops = |v: &serde_json::Value| -> Option<u64> {
        let nodes = v["robots"][0]["nodes"].as_array()?;
        let stops = |id: &str| nodes.iter().find(|n| n["node"] == id)?["stops"].as_u64();
        Some(stops("bridge")? + stops("safety")?)
    };
    for n in r["nodes"].as_array().unwrap() {
        for k in [
            "rejected",
            "dropped",
            "stops",
            "caps",
            "malformed",
            "overflowed",
        ] {
            assert!(n[k].is_u64(), "{k} of {n}");
        }
    }
    let stops_before = bridge_stops(&v).unwrap();
    // The lidar dies (dataflow.yml restarts nothing): it is reported lost.
    let path = dataflow.to_string_lossy().into_owned();
    let lidar = pids_running(&["node", "lidar", "--dataflow", &path]);
    assert_eq!(lidar.len(), 1, "{lidar:?}");
    assert!(sh(&["kill", "-9", &lidar[0].to_string()]));
    let v = snapshot(&|v| v["robots"][0]["lost_nodes"] == serde_json::json!(["lidar"]));
    let lidar = v["robots"][0]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node"] == "lidar")
        .cloned()
        .unwrap();
    assert_eq!(lidar["alive"], false, "{v}");
    // Without the lidar nothing downstream answers: the safety layer (or the bridge's watchdog)
    // stops the forklift, and the monitor sees it counted.
    let v = snapshot(&|v| bridge_stops(v).is_some_and(|s| s > stops_before));
    assert!(bridge_stops(&v).unwrap() > stops_before, "{v}");
    drop(run);
}

/// A copy of `dataflow.yml` as robot `<prefix>-<pid>` on a free loopback port, and where its
/// recording goes: (robot, endpoint, dataflow file, recording).
fn default_to_record(prefix: &str) -> (String, String, PathBuf, PathBuf) {
    let (robot, endpoint, dataflow) = default_graph(prefix);
    let rec = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{robot}.mcap"));
    (robot, endpoint, dataflow, rec)
}

#[test]
fn a_run_recorded_from_its_taps_holds_every_output_and_replays() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let (robot, endpoint, dataflow, rec) = default_to_record("rec");
    let rec_s = rec.to_string_lossy().into_owned();
    let run = Run::start(&dataflow, "robot", 5.0, None);
    // The recorder waits for the router, then records until the run ends.
    let deadline = Instant::now() + Duration::from_secs(30);
    let recorder = loop {
        let out = Command::new(env!("CARGO_BIN_EXE_forkflow"))
            .env("FORKFLOW_DEV_CA", common::dev_ca())
            .args(["record", &rec_s, "--connect", &endpoint, "--robot", &robot])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        if out.status.code() == Some(0) {
            break String::from_utf8_lossy(&out.stdout).into_owned();
        }
        assert!(
            err.contains("cannot reach") && Instant::now() < deadline,
            "{err}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let (code, out, err) = run.finish(Duration::from_secs(60));
    assert_clean_success("run", code, &out, &err);
    assert!(recorder.contains("(the run ended;"), "{recorder}");
    // Every output of the graph, from the start (or nearly) to the end.
    let (code, out, err) = forkflow(&[
        "replay",
        &rec_s,
        "--dataflow",
        &dataflow.to_string_lossy(),
        "--json",
    ]);
    assert!(code == 0 || code == 1, "{out}{err}");
    let r = json_line(&out);
    assert!(r["ticks"].as_u64().unwrap() > 400, "{r}");
    let recorded = r["recorded"].as_u64().unwrap();
    assert!(recorded > 400, "{r}");
    assert!(r["replayed"].as_u64().unwrap() > 400, "{r}");
    // Not bit for bit (the live stages answered on the wall clock's time), but the stack fed the
    // recorded world drives as it did: most commands within 0.05 m/s and 0.1 rad/s (about 89 %
    // measured, 88 % of them bit for bit; at least 70 % asked).
    let close = r["close"].as_u64().unwrap();
    eprintln!(
        "attached recording: {close} of {recorded} commands within tolerance, {} bit for bit",
        r["identical"]
    );
    assert!(
        close * 10 >= recorded * 7,
        "only {close} of {recorded} commands close: {r}"
    );
    let _ = std::fs::remove_file(&rec);
}

#[test]
fn a_run_recorded_from_its_start_replays_bit_for_bit_as_a_stack_in_place_of_its_bridge() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let (robot, endpoint, dataflow, rec) = default_to_record("trace");
    let rec_s = rec.to_string_lossy().into_owned();
    let df_s = dataflow.to_string_lossy().into_owned();
    let (code, out, err) = forkflow(&["run", &df_s, "--speed", "5", "--json", "--record", &rec_s]);
    assert_clean_success("run", code, &out, &err);
    assert!(
        err.contains(&format!("recorded {rec_s}: ")) && err.contains("the traces of 8 node(s)"),
        "{err}"
    );
    assert!(!err.contains("does not reach its stop"), "{err}");
    // The graph is rebuilt from the recording itself (no --dataflow); every operator but the
    // bridge is driven by its own trace, fed what the replayed nodes send (the bridge's
    // outputs as recorded), and every output it sent comes out again, exactly.
    let (code, out, err) = forkflow(&["replay", &rec_s, "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    let r = json_line(&out);
    assert_eq!(r["mode"], "traced", "{r}");
    let cmds = r["recorded"].as_u64().unwrap();
    assert!(cmds > 400, "{r}");
    assert_eq!(r["identical"].as_u64(), Some(cmds), "{r}");
    assert_eq!(r["replayed"].as_u64(), Some(cmds), "{r}");
    assert!(r["ticks"].as_u64().unwrap() > 400, "{r}");
    // Inputs came from the replayed stack itself (over 3000 in 500 ticks) and, as recorded, from
    // the bridge (its pose, scan, odometry and forks: about as many, now that the safety layer
    // reads three of them).
    let (from_stack, as_recorded) = (
        r["fed_replayed"].as_u64().unwrap(),
        r["fed_recorded"].as_u64().unwrap(),
    );
    assert!(from_stack > 3000 && as_recorded > 1000, "{r}");
    let nodes = r["nodes"].as_array().unwrap();
    let names: Vec<&str> = nodes.iter().map(|n| n["node"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "clmpc", "costmap", "fsm", "lidar", "mission", "planner", "safety"
        ],
        "{r}"
    );
    for n in nodes {
        let recorded = n["recorded"].as_u64().unwrap();
        assert!(recorded > 0, "{n}");
        assert_eq!(n["identical"].as_u64(), Some(recorded), "{n}");
        assert_eq!(n["replayed"].as_u64(), Some(recorded), "{n}");
        assert_eq!(
            (n["starts"].as_u64(), n["errors"].as_u64()),
            (Some(1), Some(0)),
            "{n}"
        );
    }
    // The same recording against a planner smoothing differently: the replay finds where its
    // paths part from the recorded ones first, the tracker's commands follow them, and it fails.
    let changed = variant(
        "dataflow.yml",
        &robot,
        &[
            ("tls/127.0.0.1:7457", endpoint.clone()),
            ("smoothing_window_m: 2.0", "smoothing_window_m: 3.0".into()),
        ],
    );
    let (code, out, err) = forkflow(&[
        "replay",
        &rec_s,
        "--dataflow",
        &changed.to_string_lossy(),
        "--json",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    let r = json_line(&out);
    assert_eq!(r["first_difference"]["node"], "planner", "{r}");
    assert_eq!(r["first_difference"]["output"], "path", "{r}");
    assert!(r["identical"].as_u64() < r["recorded"].as_u64(), "{r}");
    let _ = std::fs::remove_file(&rec);
}

/// `forkflow foxglove` process, killed whatever happens to the test.
struct Fox(std::process::Child);

impl Drop for Fox {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `forkflow foxglove` fed from `endpoint`, once the run's router there is up, with the port it
/// listens on (it prints it).
fn start_foxglove(endpoint: &str, robot: &str) -> (Fox, u16) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let mut c = Command::new(env!("CARGO_BIN_EXE_forkflow"))
            .env("FORKFLOW_DEV_CA", common::dev_ca())
            .args([
                "foxglove",
                "--connect",
                endpoint,
                "--port",
                "0",
                "--robot",
                robot,
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        let mut reader = BufReader::new(c.stdout.take().unwrap());
        let _ = reader.read_line(&mut line);
        if let Some(port) = line
            .split("ws://127.0.0.1:")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|p| p.parse::<u16>().ok())
        {
            return (Fox(c), port);
        }
        let _ = c.wait();
        assert!(
            Instant::now() < deadline,
            "the Foxglove bridge never started: {line}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn the_open_foxglove_client_from_npm_speaks_foxglove_websocket_v1_and_decodes_a_message() {
    const TEST: &str =
        "the_open_foxglove_client_from_npm_speaks_foxglove_websocket_v1_and_decodes_a_message";
    let dir = match common::npm_client("foxglove") {
        Ok(d) => d,
        Err(why) => return common::skip(TEST, &why),
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let (robot, endpoint, dataflow) = default_graph("foxnpm");
    let run = Run::start(&dataflow, "robot", 1.0, None);
    let (fox, port) = start_foxglove(&endpoint, &robot);
    let topic = format!("forkflow/{robot}/fsm/state");
    let out = Command::new("node")
        .args(["client.mjs", &format!("ws://127.0.0.1:{port}"), &topic])
        .current_dir(&dir)
        .output()
        .unwrap();
    drop(fox);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the npm client failed: {stdout}\n{}\nthe run's stderr:\n{}",
        String::from_utf8_lossy(&out.stderr),
        run.stderr()
    );
    let r = json_line(&stdout);
    // It asked for the published name only, and the server agreed to it.
    assert_eq!(r["protocol"], "foxglove.websocket.v1", "{r}");
    assert_eq!(r["server"], "forkflow", "{r}");
    let channels = r["channels"].as_array().unwrap();
    let of = |schema: &str| {
        channels
            .iter()
            .find(|c| c["schemaName"] == schema)
            .map(|c| c["topic"].as_str().unwrap_or("").to_string())
    };
    assert_eq!(of("foxglove.FrameTransform").as_deref(), Some("/tf"), "{r}");
    assert_eq!(
        of("foxglove.LaserScan"),
        Some(format!("/{robot}/scan")),
        "{r}"
    );
    assert_eq!(
        of("foxglove.Grid"),
        Some(format!("/{robot}/costmap")),
        "{r}"
    );
    let state = channels
        .iter()
        .find(|c| c["topic"] == topic.as_str())
        .unwrap();
    assert_eq!(state["encoding"], "json", "{r}");
    assert_eq!(state["schemaName"], "forkflow.fsm_state", "{r}");
    // Its decoding of the message is the stack's own FSM state.
    let msg: msgs::Msg = serde_json::from_value(r["message"].clone()).unwrap();
    assert!(matches!(msg, msgs::Msg::FsmState(_)), "{msg:?}");
    drop(run);
}

#[test]
fn a_foxglove_client_subscribes_to_a_live_channel_and_decodes_a_message() {
    use tungstenite::Message;
    use tungstenite::client::IntoClientRequest;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let (robot, endpoint, dataflow) = default_graph("fox");
    let run = Run::start(&dataflow, "robot", 1.0, None);
    let (fox, port) = start_foxglove(&endpoint, &robot);
    let stream = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(1)))
        .unwrap();
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::client::client(req, stream).unwrap();
    let topic = format!("forkflow/{robot}/fsm/state");
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut subscription: Option<serde_json::Value> = None;
    // The 3D panel's channels, in Foxglove's own schemas.
    let mut typed: std::collections::BTreeMap<String, String> = Default::default();
    let mut got = None;
    while got.is_none() || typed.len() < 4 {
        assert!(
            Instant::now() < deadline,
            "no message on {topic}, or missing typed channels: {typed:?}"
        );
        let m = match ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {
                continue;
            }
            Err(e) => panic!("{e}"),
        };
        match m {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                // The SDK (0.30) sends a channel's advertisement before it records the channel
                // as advertised to the client; a subscription that comes back in between is
                // refused as an unknown channel. A client asks again.
                if v["op"] == "status"
                    && v["message"]
                        .as_str()
                        .is_some_and(|m| m.starts_with("Unknown channel ID"))
                    && let Some(sub) = &subscription
                {
                    std::thread::sleep(Duration::from_millis(50));
                    ws.send(Message::Text(sub.to_string().into())).unwrap();
                    continue;
                }
                if v["op"] != "advertise" {
                    continue;
                }
                for c in v["channels"].as_array().into_iter().flatten() {
                    let name = c["schemaName"].as_str().unwrap_or("");
                    if [
                        "foxglove.LaserScan",
                        "foxglove.FrameTransform",
                        "foxglove.SceneUpdate",
                        "foxglove.Grid",
                    ]
                    .contains(&name)
                    {
                        typed.insert(name.to_string(), c["topic"].as_str().unwrap_or("").into());
                    }
                }
                if subscription.is_some() {
                    continue;
                }
                let Some(ch) = v["channels"]
                    .as_array()
                    .and_then(|c| c.iter().find(|c| c["topic"] == topic.as_str()))
                else {
                    continue;
                };
                assert_eq!(ch["encoding"], "json", "{ch}");
                assert_eq!(ch["schemaName"], "forkflow.fsm_state", "{ch}");
                let sub = serde_json::json!({
                    "op": "subscribe",
                    "subscriptions": [{ "id": 7, "channelId": ch["id"] }],
                });
                ws.send(Message::Text(sub.to_string().into())).unwrap();
                subscription = Some(sub);
            }
            Message::Binary(b) if subscription.is_some() && got.is_none() => {
                // Message data: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
                assert_eq!(b[0], 1);
                assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
                got = Some(serde_json::from_slice::<msgs::Msg>(&b[13..]).unwrap());
            }
            _ => {}
        }
    }
    assert!(matches!(got, Some(msgs::Msg::FsmState(_))), "{got:?}");
    assert_eq!(typed["foxglove.FrameTransform"], "/tf");
    assert_eq!(typed["foxglove.LaserScan"], format!("/{robot}/scan"));
    assert_eq!(typed["foxglove.SceneUpdate"], format!("/{robot}/footprint"));
    assert_eq!(typed["foxglove.Grid"], format!("/{robot}/costmap"));
    drop(fox);
    drop(run);
}

/// 10 000 random payloads on every key a node of the split graph reads from the network — the
/// mission (the truck's nodes read it from the offboard machine), and the pose, state and command
/// (the offboard nodes read them from the truck) — each put with the certificate of the machine
/// whose key it is, which the routers let through, as they would a compromised computer's: every
/// node counts each payload of each key it reads as malformed, none is taken for a message,
/// nothing fails or restarts, and the forklift still reaches its goal.
#[test]
fn random_payloads_on_every_key_the_nodes_read_are_counted_malformed_and_the_run_succeeds() {
    use transport::tls::Role;
    use zenoh::Wait;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let robot = format!("noise-{}", std::process::id());
    let (robot_ep, offboard_ep) = (
        format!("tls/127.0.0.1:{}", free_port()),
        format!("tls/127.0.0.1:{}", free_port()),
    );
    let dataflow = variant(
        "dataflows/split.yml",
        &robot,
        &[
            (
                "zenoh: { listen: [tls/127.0.0.1:7457] }",
                format!("zenoh: {{ listen: [{robot_ep}] }}"),
            ),
            (
                "zenoh: { listen: [tls/127.0.0.1:7458], connect: [tls/127.0.0.1:7457] }",
                format!("zenoh: {{ listen: [{offboard_ep}], connect: [{robot_ep}] }}"),
            ),
        ],
    );
    // The keys that cross between the machines, who puts each, and how many of them each node
    // reads.
    let df = flow::Dataflow::load(&dataflow, &stack::registry()).unwrap();
    let mut crossing: Vec<(String, String)> = Vec::new(); // (key, the putting machine)
    let mut reads: std::collections::BTreeMap<String, u64> = Default::default();
    for i in 0..df.nodes().len() {
        let n = df.node(flow::NodeIndex(i));
        for input in &n.inputs {
            let from = df.node(input.from);
            if from.machine == n.machine {
                continue;
            }
            let key = format!(
                "forkflow/{robot}/{}/{}",
                from.id(),
                from.outputs[input.output].name
            );
            let machine = df.machines()[from.machine.0].name.clone();
            if !crossing.iter().any(|(k, _)| *k == key) {
                crossing.push((key, machine));
            }
            *reads.entry(n.id().to_string()).or_default() += 1;
        }
    }
    assert_eq!(crossing.len(), 4, "{crossing:?}");
    let robot_run = Run::start(&dataflow, "robot", 1.0, None);
    let offboard_run = Run::start(&dataflow, "offboard", 1.0, None);
    let counts = |v: &serde_json::Value| -> Vec<(String, u64, bool, u64)> {
        let mut c: Vec<(String, u64, bool, u64)> = v["robots"][0]["nodes"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|n| {
                (
                    n["node"].as_str().unwrap_or("").to_string(),
                    n["malformed"].as_u64().unwrap_or(0),
                    n["alive"] == true,
                    n["restarts"].as_u64().unwrap_or(0),
                )
            })
            .collect();
        c.sort();
        c
    };
    let all_up = |v: &serde_json::Value| {
        let c = counts(v);
        c.len() == 9 && c.iter().all(|(_, _, alive, _)| *alive)
    };
    monitor_until(&robot_ep, &robot, Duration::from_secs(30), &all_up);
    let session = |machine: &str, role: Role| {
        common::session_as(&robot_ep, &format!("{robot}.{machine}"), role)
    };
    let as_robot = session("robot", Role::Robot);
    let as_offboard = session("offboard", Role::Offboard);
    // xorshift64*: lengths 0..600, bytes uniform; every one sent (the put waits for room).
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    const N: u64 = 10_000;
    for (key, machine) in &crossing {
        let s = if machine == "robot" {
            &as_robot
        } else {
            &as_offboard
        };
        for _ in 0..N {
            let len = (next() % 600) as usize;
            let payload: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            s.zenoh()
                .put(key.clone(), payload)
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .unwrap();
        }
    }
    let expected = |id: &str| N * reads.get(id).copied().unwrap_or(0);
    let v = monitor_until(&robot_ep, &robot, Duration::from_secs(30), &|v| {
        all_up(v)
            && counts(v)
                .iter()
                .all(|(id, malformed, ..)| *malformed >= expected(id))
    });
    for (id, malformed, alive, restarts) in counts(&v) {
        assert_eq!(
            (malformed, alive, restarts),
            (expected(&id), true, 0),
            "node `{id}`: {v}"
        );
    }
    drop((as_robot, as_offboard));
    let (code, out, err) = robot_run.finish(Duration::from_secs(120));
    assert_clean_success("the robot, amid the noise", code, &out, &err);
    drop(offboard_run);
}
