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
    let manager = Command::new(bin)
        .args([
            "fleet",
            "--map",
            "maps/factory.geojson",
            "--robots",
            "forklift-1",
            "--missions",
            "1",
            // Of the fleet's time: the forklift's (its mission's timetable is 195 s).
            "--for",
            "600",
        ])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("forkflow fleet");
    let run = Command::new(bin)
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
    assert_eq!(fleet.status.code(), Some(0), "{log}");
    assert!(log.contains("forklift-1 mission 1 done"), "{log}");
    let out = String::from_utf8_lossy(&run.stdout);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{err}");
    let r = common::json_line(&out);
    one_bin_delivered_nothing_touched(&r);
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
            "tcp/127.0.0.1:7460",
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
