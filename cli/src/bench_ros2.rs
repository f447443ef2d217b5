//! `forkflow bench ros2`: what the ROS 2 bridge costs the control loop. The default graph runs
//! without the bridge (`dataflow.yml`) and with it (`dataflows/ros2.yml`: the same graph and a
//! `ros2_bridge` node), in turn, in one invocation; for the runs with it, the benchmark is the
//! ROS 2 system's router — a zenoh router on a free loopback port standing in for rmw_zenohd —
//! and subscribes to every topic through it, so each message is encoded, routed and received.
//! Each run's bridge measures its loop (scan → command); the two are printed side by side with
//! what the subscriber received per topic.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};

use transport::remote::{Mode, RemoteConfig, RemoteSession};
use zenoh::Wait;

use crate::bench_monitoring::{mode_figures, parse_loop, runs_program};
use crate::exit;

/// The goal: the bridge adds at most this to the loop's p99.
const GOAL_RATIO: f64 = 1.05;

/// Messages and bytes received on each topic key.
type Received = Arc<Mutex<BTreeMap<String, (u64, u64)>>>;

/// `forkflow bench ros2`.
pub fn run(speed: f64, rounds: usize, json: bool) -> u8 {
    let program = match runs_program(speed, rounds) {
        Ok(p) => p,
        Err(code) => return code,
    };
    // The stand-in for rmw_zenohd, and a subscriber of every topic of domain 0 through it.
    let router = match RemoteSession::open(&RemoteConfig {
        listen: vec!["tcp/127.0.0.1:0".into()],
        mode: Mode::Router,
        ..RemoteConfig::default()
    }) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: the benchmark's ROS 2 router: {e}");
            return exit::FAILED;
        }
    };
    let Some(port) = router.listen_port() else {
        eprintln!("error: the benchmark's ROS 2 router has no port");
        return exit::FAILED;
    };
    let received: Received = Arc::default();
    let into = received.clone();
    let sub = router
        .zenoh()
        .declare_subscriber("0/**")
        .callback(move |s: zenoh::sample::Sample| {
            let mut m = into.lock().unwrap_or_else(|p| p.into_inner());
            let e = m.entry(s.key_expr().as_str().to_string()).or_default();
            e.0 += 1;
            e.1 += s.payload().len() as u64;
        })
        .wait();
    let _sub = match sub {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: subscribing through the benchmark's router: {e}");
            return exit::FAILED;
        }
    };
    let connect = format!("ros2.connect=tcp/127.0.0.1:{port}");
    let modes: [(&str, &Path, Vec<&str>); 2] = [
        ("off", Path::new("dataflow.yml"), vec![]),
        (
            "on",
            Path::new("dataflows/ros2.yml"),
            vec!["--set", &connect],
        ),
    ];
    let mut runs: Vec<(&str, f64, f64, u64)> = Vec::new();
    let mut per_topic: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for round in 0..rounds {
        for (mode, file, extra) in &modes {
            eprintln!(
                "bench ros2: round {}/{rounds}: {} (the bridge {mode}) at --speed {speed} …",
                round + 1,
                file.display()
            );
            received.lock().unwrap_or_else(|p| p.into_inner()).clear();
            let out = Command::new(&program)
                .arg("run")
                .arg(file)
                .args(["--speed", &speed.to_string()])
                .args(extra)
                .stdin(Stdio::null())
                .stderr(Stdio::null())
                .output();
            let out = match out {
                Ok(o) => String::from_utf8_lossy(&o.stdout).into_owned(),
                Err(e) => {
                    eprintln!("error: cannot run `forkflow run`: {e}");
                    return exit::FAILED;
                }
            };
            let Some((p50, p99, loops)) = parse_loop(&out) else {
                eprintln!("error: the run with the bridge {mode} reported no loop latency:\n{out}");
                return exit::FAILED;
            };
            runs.push((mode, p50, p99, loops));
            if *mode == "on" {
                for (k, (n, b)) in received.lock().unwrap_or_else(|p| p.into_inner()).iter() {
                    let e = per_topic.entry(topic_of(k)).or_default();
                    e.0 += n;
                    e.1 += b;
                }
            }
        }
    }
    let (off, on) = (mode_figures(&runs, "off"), mode_figures(&runs, "on"));
    let ratio = on.1 / off.1.max(1.0);
    if json {
        for (mode, (p50, p99, loops)) in [("off", off), ("on", on)] {
            println!(
                "{}",
                serde_json::json!({"bridge": mode, "p50_us": p50, "p99_us": p99, "loops": loops, "rounds": rounds})
            );
        }
        for (topic, (n, b)) in &per_topic {
            println!(
                "{}",
                serde_json::json!({"topic": topic, "messages": n, "bytes": b, "per_loop": *n as f64 / on.2.max(1) as f64})
            );
        }
        println!(
            "{}",
            serde_json::json!({"p99_ratio": ratio, "goal_ratio": GOAL_RATIO, "met": ratio <= GOAL_RATIO})
        );
        return exit::OK;
    }
    println!(
        "the control loop (scan → command) at --speed {speed}, median of {rounds} run(s) each:"
    );
    println!(
        "{:<11} {:>9} {:>9} {:>8} {:>11}",
        "ROS 2 bridge", "p50 µs", "p99 µs", "loops", "p99 vs off"
    );
    for (mode, (p50, p99, loops)) in [("off", off), ("on", on)] {
        println!(
            "{mode:<12} {p50:>8.0} {p99:>9.0} {loops:>8} {:>10.2}×",
            p99 / off.1.max(1.0)
        );
    }
    println!("received through the router (every run with the bridge on):");
    for (topic, (n, b)) in &per_topic {
        println!(
            "  {topic:<28} {n:>7} msgs  {:>6.2} per loop  {:>8.1} kB each",
            *n as f64 / on.2.max(1) as f64,
            *b as f64 / (*n).max(1) as f64 / 1e3
        );
    }
    println!(
        "goal: the bridge adds <= {:.0} % to the loop's p99: {} ({ratio:.2}×)",
        (GOAL_RATIO - 1.0) * 100.0,
        if ratio <= GOAL_RATIO {
            "met"
        } else {
            "not met"
        }
    );
    exit::OK
}

/// `0/forklift_1/scan/<type>/<hash>` → `/forklift_1/scan`.
fn topic_of(key: &str) -> String {
    let parts: Vec<&str> = key.split('/').collect();
    if parts.len() < 4 {
        return key.to_string();
    }
    format!("/{}", parts[1..parts.len() - 2].join("/"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_key_names_its_topic() {
        assert_eq!(
            super::topic_of("0/forklift_1/scan/sensor_msgs::msg::dds_::LaserScan_/RIHS01_64"),
            "/forklift_1/scan"
        );
        assert_eq!(
            super::topic_of("0/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_e3"),
            "/tf"
        );
    }
}
