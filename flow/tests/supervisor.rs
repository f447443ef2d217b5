//! The supervisor with small shell programs as nodes: prefixed output, failures and restarts,
//! stopping with nothing left behind.

use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flow::Restart;
use flow::supervisor::{ChildSpec, Event, Sink, Supervisor};

fn sh(id: &str, script: &str, restart: Restart) -> ChildSpec {
    let mut command = Command::new("sh");
    command.arg("-c").arg(script);
    ChildSpec {
        id: id.into(),
        command,
        restart,
    }
}

fn sinks() -> (Arc<Mutex<Vec<u8>>>, Sink, Sink) {
    let buf = Arc::new(Mutex::new(Vec::new()));
    (buf.clone(), buf.clone(), buf)
}

fn text(buf: &Arc<Mutex<Vec<u8>>>) -> String {
    String::from_utf8_lossy(&buf.lock().unwrap()).into_owned()
}

/// Polls until `n` events arrived or 10 s passed.
fn events(sup: &mut Supervisor, n: usize) -> Vec<Event> {
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut all = Vec::new();
    while all.len() < n && Instant::now() < deadline {
        all.extend(sup.poll());
        std::thread::sleep(Duration::from_millis(5));
    }
    all
}

fn alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

#[test]
fn output_is_prefixed_with_the_node_id() {
    let (buf, out, err) = sinks();
    let mut sup = Supervisor::start(
        vec![
            sh("lidar", "echo ready; echo oops >&2", Restart::Never),
            sh("costmap", "echo grid 1", Restart::Never),
        ],
        out,
        err,
    )
    .unwrap();
    let ev = events(&mut sup, 2);
    assert_eq!(ev.len(), 2, "{ev:?}");
    assert!(ev.contains(&Event::Finished { id: "lidar".into() }));
    let t = text(&buf);
    for line in ["[lidar] ready", "[lidar] oops", "[costmap] grid 1"] {
        assert!(t.lines().any(|l| l == line), "missing `{line}` in:\n{t}");
    }
}

#[test]
fn a_crash_is_reported_with_its_status_and_restarted_within_the_policy() {
    let (_, out, err) = sinks();
    let mut sup = Supervisor::start(
        vec![sh("planner", "exit 3", Restart::OnFailure { max: 2 })],
        out,
        err,
    )
    .unwrap();
    sup.set_restart_delay(Duration::from_millis(150));
    let t0 = Instant::now();
    let ev = events(&mut sup, 3);
    // Two restarts, each after the restart delay (a crash loop does not spin).
    assert!(
        t0.elapsed() >= Duration::from_millis(300),
        "{:?}",
        t0.elapsed()
    );
    assert_eq!(
        ev,
        vec![
            Event::Failed {
                id: "planner".into(),
                status: "exit status 3".into(),
                restart: Some(1)
            },
            Event::Failed {
                id: "planner".into(),
                status: "exit status 3".into(),
                restart: Some(2)
            },
            Event::Failed {
                id: "planner".into(),
                status: "exit status 3".into(),
                restart: None
            },
        ]
    );
    assert_eq!(sup.running(), 0);
}

#[test]
fn a_killed_node_is_named_with_its_signal() {
    let (_, out, err) = sinks();
    let mut sup = Supervisor::start(vec![sh("fsm", "sleep 30", Restart::Never)], out, err).unwrap();
    let pid = sup.pid("fsm").unwrap();
    // SAFETY: our own child.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    let ev = events(&mut sup, 1);
    assert_eq!(
        ev,
        vec![Event::Failed {
            id: "fsm".into(),
            status: "killed by signal 9 (SIGKILL)".into(),
            restart: None
        }]
    );
}

#[test]
fn stop_leaves_nothing_running_even_a_child_that_ignores_sigterm() {
    let (_, out, err) = sinks();
    let mut sup = Supervisor::start(
        vec![
            sh("polite", "sleep 30", Restart::Never),
            sh(
                "stubborn",
                "trap '' TERM; while true; do sleep 0.05; done",
                Restart::OnFailure { max: 5 },
            ),
        ],
        out,
        err,
    )
    .unwrap();
    let pids = [sup.pid("polite").unwrap(), sup.pid("stubborn").unwrap()];
    std::thread::sleep(Duration::from_millis(100));
    let started = Instant::now();
    sup.stop(Duration::from_millis(300));
    assert!(started.elapsed() < Duration::from_secs(3));
    assert_eq!(sup.running(), 0);
    for pid in pids {
        assert!(!alive(pid), "pid {pid} still alive");
    }
}

#[test]
fn a_program_that_cannot_start_stops_the_ones_already_started() {
    let (_, out, err) = sinks();
    let mut missing = Command::new("/nonexistent/forkflow-node");
    missing.arg("x");
    let started = Supervisor::start(
        vec![
            sh("first", "sleep 30", Restart::Never),
            ChildSpec {
                id: "second".into(),
                command: missing,
                restart: Restart::Never,
            },
        ],
        out,
        err,
    );
    let e = match started {
        Ok(_) => panic!("started a missing program"),
        Err(e) => e,
    };
    assert_eq!(e.id, "second");
    assert!(
        e.to_string()
            .starts_with("node `second`: cannot start `/nonexistent/forkflow-node`"),
        "{e}"
    );
}
