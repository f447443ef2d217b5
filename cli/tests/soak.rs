//! The memory soak of the process runtime (not part of the default test run: it takes half an
//! hour). Run it with
//!
//! ```sh
//! cargo test --release -p forkflow --test soak -- --ignored --nocapture
//! FORKFLOW_SOAK_MIN=5 cargo test --release -p forkflow --test soak -- --ignored --nocapture
//! ```
//!
//! The default graph runs at `--speed 20` on a corridor closed by pallets (the `blocked`
//! scenario with a time limit of `FORKFLOW_SOAK_MIN` × 20 minutes of graph time): the forklift
//! stops short of them and every node keeps working every cycle, the planner looking for a way
//! round each time. The supervisor samples the machine's proportional set size; the test asserts
//! that the whole graph stays under 300 MB and that the last minute is within 10 % (+ 2 MB) of the
//! second (the first minute holds the start-up).

use std::path::Path;
use std::process::Command;

#[test]
#[ignore = "a 30-minute soak: run with --ignored"]
fn the_robot_graph_stays_small_and_flat_over_a_soak() {
    let minutes: f64 = std::env::var("FORKFLOW_SOAK_MIN")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(30.0);
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let blocked = std::fs::read_to_string(repo.join("sim/scenarios/blocked.yml")).unwrap();
    let limit_s = minutes * 60.0 * 20.0;
    assert!(blocked.contains("time_limit_s: 30\n"));
    let scenario = dir.join("soak_blocked.yml");
    std::fs::write(
        &scenario,
        blocked.replace("time_limit_s: 30\n", &format!("time_limit_s: {limit_s}\n")),
    )
    .unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let df = std::fs::read_to_string(repo.join("dataflow.yml"))
        .unwrap()
        .replace("robot: forklift-1", "robot: soak")
        .replace("tls/127.0.0.1:7457", &format!("tls/127.0.0.1:{port}"))
        .replace(
            "sim/scenarios/right_obstacle.yml",
            &scenario.to_string_lossy(),
        );
    let dataflow = dir.join("soak.yml");
    std::fs::write(&dataflow, df).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_forkflow"))
        .env(
            "FORKFLOW_DEV_CA",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("dev-ca"),
        )
        .arg("run")
        .arg(&dataflow)
        .args(["--speed", "20"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let field = |name: &str| -> Vec<f64> {
        let line = stdout
            .lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap_or_else(|| panic!("no `{name}` in:\n{stdout}"));
        line[line.find(name).unwrap() + name.len()..]
            .split(|c: char| !(c.is_ascii_digit() || c == '.'))
            .filter_map(|x| x.parse().ok())
            .collect()
    };
    // The run's ground truth: the blocked corridor ends stopped short of it, as expected, having
    // touched nothing and never left the corridor, however long it ran.
    assert!(
        stdout.lines().any(|l| l.starts_with("success:")),
        "{stdout}"
    );
    assert_eq!(field("collisions"), [0.0], "{stdout}");
    assert_eq!(field("corridor_violations"), [0.0], "{stdout}");
    let pss = field("machine PSS (MB)");
    assert!(pss[1] < 300.0, "peak {} MB", pss[1]);
    let minutes = field("PSS by minute (MB)");
    assert!(minutes.len() >= 3, "{minutes:?}");
    let (second, last) = (minutes[1], minutes[minutes.len() - 1]);
    assert!(
        last <= second * 1.10 + 2.0,
        "grew from {second} to {last} MB: {minutes:?}"
    );
}
