//! `forkflow monitor`, `topics`, `echo`, `hz`: watching running graphs over zenoh, read-only.

use std::time::{Duration, Instant};

use runtime::watch::{Rates, RobotView, Watcher, snapshot};

use crate::exit;

/// Checks `--connect` and connects: exit 2 for a malformed endpoint, 1 when nothing answers.
pub(crate) fn connect(endpoint: &str) -> Result<Watcher, u8> {
    if let Err(e) = transport::remote::check_endpoint(endpoint, true, false) {
        eprintln!("error: --connect {endpoint}: {e}");
        return Err(exit::BAD_INPUT);
    }
    let tls = match crate::tools_tls(endpoint) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: --connect {endpoint}: {e}");
            return Err(exit::BAD_INPUT);
        }
    };
    Watcher::connect(endpoint, tls).map_err(|e| {
        eprintln!("error: {e} (is `forkflow run` running there?)");
        exit::FAILED
    })
}

fn window(for_s: Option<f64>) -> Result<Duration, u8> {
    match for_s {
        None => Ok(Duration::from_secs(365 * 24 * 3600)),
        Some(s) if s.is_finite() && s > 0.0 => Ok(Duration::from_secs_f64(s)),
        Some(s) => {
            eprintln!("error: --for {s}: must be a positive number of seconds");
            Err(exit::BAD_INPUT)
        }
    }
}

/// The listening window (checked first: a bad argument is refused before connecting) and the
/// connection.
fn setup(endpoint: &str, for_s: Option<f64>) -> Result<(Duration, Watcher), u8> {
    let d = window(for_s)?;
    Ok((d, connect(endpoint)?))
}

/// `forkflow monitor`.
pub fn monitor(endpoint: &str, robot: Option<&str>, once: bool, json: bool) -> u8 {
    let w = match connect(endpoint) {
        Ok(w) => w,
        Err(code) => return code,
    };
    if !once && std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return crate::dashboard::run(endpoint, w, robot.map(str::to_string));
    }
    // Not a terminal (a pipe, a log): a snapshot a second, as text or JSON lines.
    let stop = runtime::node::stop_flag();
    loop {
        let robots = match snapshot(&w, robot, Duration::from_millis(1500)) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {e}");
                return exit::FAILED;
            }
        };
        if json {
            let v = serde_json::json!({ "connect": endpoint, "robots": robots });
            println!("{v}");
        } else {
            print!("{}", render(endpoint, &robots));
        }
        if once || stop.load(std::sync::atomic::Ordering::Relaxed) {
            return exit::OK;
        }
        std::thread::sleep(Duration::from_millis(500));
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            return exit::OK;
        }
    }
}

/// A snapshot in words.
pub fn render(endpoint: &str, robots: &[RobotView]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    if robots.is_empty() {
        let _ = writeln!(s, "no robot reachable through {endpoint}");
        return s;
    }
    for r in robots {
        let _ = writeln!(s, "robot {}   machines: {}", r.robot, r.machines.join(", "));
        match &r.fsm {
            Some(f) => {
                let _ = writeln!(
                    s,
                    "  state  {} (from {} at {:.2} s: {})",
                    f.state, f.previous, f.t_s, f.cause
                );
            }
            None => {
                let _ = writeln!(s, "  state  (no FSM output seen)");
            }
        }
        if let Some(p) = &r.pose {
            let _ = writeln!(
                s,
                "  pose   x {:.2} m  y {:.2} m  yaw {:.2} rad  v {:.2} m/s  ω {:.2} rad/s  (t {:.2} s)",
                p.x, p.y, p.yaw, p.v, p.omega, p.t_s
            );
        }
        if let Some((p50, p99)) = r.loop_latency_us {
            let _ = writeln!(s, "  loop   p50 {p50} µs  p99 {p99} µs (scan → command)");
        }
        for n in &r.nodes {
            let _ = writeln!(
                s,
                "  {:<10} {:<9} {:<8} in {:>8} out {:>8} restarts {} rejected {} dropped {} stops {} caps {} malformed {} lost {} {}",
                n.node,
                n.machine.as_deref().unwrap_or("?"),
                if n.alive { "alive" } else { "LOST" },
                n.msgs_in
                    .map(|x| x.to_string())
                    .unwrap_or_else(|| "-".into()),
                n.msgs_out
                    .map(|x| x.to_string())
                    .unwrap_or_else(|| "-".into()),
                n.restarts.unwrap_or(0),
                n.rejected.unwrap_or(0),
                n.dropped.unwrap_or(0),
                n.stops.unwrap_or(0),
                n.caps.unwrap_or(0),
                n.malformed.unwrap_or(0),
                n.overflowed.unwrap_or(0),
                n.last_error.as_deref().unwrap_or("")
            );
        }
        if !r.lost_nodes.is_empty() {
            let _ = writeln!(s, "  lost: {}", r.lost_nodes.join(", "));
        }
    }
    s
}

/// `forkflow topics`.
pub fn topics(endpoint: &str, for_s: f64, json: bool) -> u8 {
    let (d, w) = match setup(endpoint, Some(for_s)) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let mut rates = Rates::default();
    // Every output of every robot (health messages included), for the window.
    if let Err(e) = w.watch("forkflow/**", d, |seen| {
        rates.add(&seen);
        true
    }) {
        eprintln!("error: {e}");
        return exit::FAILED;
    }
    let mut n = 0;
    for (key, r) in rates.keys() {
        n += 1;
        if json {
            println!(
                "{}",
                serde_json::json!({"key": key, "type": r.kind, "hz": r.hz(), "count": r.count, "bytes": r.bytes})
            );
        } else {
            println!(
                "{key:<48} {:<10} {:>7.1} Hz  {:>6} msgs",
                r.kind,
                r.hz(),
                r.count
            );
        }
    }
    if n == 0 && !json {
        eprintln!("no topic seen through {endpoint} in {for_s} s");
    }
    exit::OK
}

/// `forkflow echo`.
pub fn echo(endpoint: &str, key: &str, count: Option<usize>, for_s: Option<f64>) -> u8 {
    let (d, w) = match setup(endpoint, for_s) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let stop = runtime::node::stop_flag();
    let mut n = 0usize;
    let r = w.watch(key, d, |seen| {
        match &seen.msg {
            Ok(m) => match serde_json::to_string(m) {
                Ok(j) => println!(
                    "{{\"key\":{},\"msg\":{j}}}",
                    serde_json::Value::from(seen.key.as_str())
                ),
                Err(e) => eprintln!("{}: cannot print: {e}", seen.key),
            },
            Err(e) => eprintln!(
                "{}: malformed payload of {} bytes dropped: {e}",
                seen.key, seen.bytes
            ),
        }
        n += 1;
        !stop.load(std::sync::atomic::Ordering::Relaxed) && count.is_none_or(|c| n < c)
    });
    match r {
        Ok(_) => exit::OK,
        Err(e) => {
            eprintln!("error: {e}");
            exit::FAILED
        }
    }
}

/// `forkflow hz`.
pub fn hz(endpoint: &str, key: &str, for_s: Option<f64>) -> u8 {
    let (d, w) = match setup(endpoint, for_s) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let stop = runtime::node::stop_flag();
    let mut rates = Rates::default();
    let mut next = Instant::now() + Duration::from_secs(1);
    let print = |rates: &Rates| {
        for (k, r) in rates.keys() {
            println!("{k}: {:.2} Hz ({} msgs, {})", r.hz(), r.count, r.kind);
        }
    };
    let r = w.watch(key, d, |seen| {
        rates.add(&seen);
        if Instant::now() >= next {
            print(&rates);
            next += Duration::from_secs(1);
        }
        !stop.load(std::sync::atomic::Ordering::Relaxed)
    });
    print(&rates);
    match r {
        Ok(_) => exit::OK,
        Err(e) => {
            eprintln!("error: {e}");
            exit::FAILED
        }
    }
}

/// A robot as the monitor sees it, for the tests of its views (text and dashboard).
#[cfg(test)]
pub(crate) fn sample_robot() -> RobotView {
    use runtime::watch::{FsmView, NodeView, PoseView};
    RobotView {
        robot: "forklift-1".into(),
        machines: vec!["offboard".into(), "robot".into()],
        nodes: vec![
            NodeView {
                node: "bridge".into(),
                machine: Some("robot".into()),
                alive: true,
                msgs_in: Some(1234),
                msgs_out: Some(2345),
                restarts: Some(0),
                last_error: Some(String::new()),
                pid: Some(7),
                rejected: Some(3),
                dropped: Some(5),
                stops: Some(41),
                caps: Some(9),
                malformed: Some(2),
                overflowed: Some(6),
            },
            NodeView {
                node: "planner".into(),
                machine: Some("robot".into()),
                restarts: Some(1),
                ..NodeView::default()
            },
        ],
        lost_nodes: vec!["planner".into()],
        fsm: Some(FsmView {
            state: "Avoid".into(),
            previous: "Move".into(),
            cause: "obstacle 3.0 m ahead on the centre line".into(),
            t_s: 7.25,
        }),
        pose: Some(PoseView {
            x: 4.36,
            y: 0.12,
            yaw: 0.01,
            v: 0.97,
            omega: 0.0,
            t_s: 7.3,
        }),
        loop_latency_us: Some((1593, 5398)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_snapshot_in_words_shows_state_pose_latency_and_lost_nodes() {
        assert!(render("tls/127.0.0.1:7457", &[]).contains("no robot reachable"));
        let text = render("tls/127.0.0.1:7457", &[sample_robot()]);
        for want in [
            "robot forklift-1   machines: offboard, robot",
            "state  Avoid (from Move at 7.25 s: obstacle 3.0 m ahead on the centre line)",
            "x 4.36 m",
            "p50 1593 µs  p99 5398 µs",
            "LOST",
            "lost: planner",
        ] {
            assert!(text.contains(want), "no `{want}` in:\n{text}");
        }
        let bridge = text.lines().find(|l| l.contains("bridge")).unwrap();
        assert!(
            bridge.contains("alive") && bridge.contains("2345"),
            "{bridge}"
        );
        // What the bridge dropped, refused and stopped for is on its line.
        assert!(
            bridge.contains("rejected 3 dropped 5 stops 41 caps 9 malformed 2 lost 6"),
            "{bridge}"
        );
    }
}
