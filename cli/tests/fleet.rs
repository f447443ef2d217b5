//! `forkflow fleet` and one forklift as processes (`forkflow run dataflows/fleet_robot.yml`),
//! talking over zenoh on loopback: the forklift does the mission the manager gives it.

mod common;

use std::process::{Command, Stdio};

use common::root;

#[test]
fn a_forklift_run_as_processes_does_the_mission_forkflow_fleet_gives_it() {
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
            "--for",
            "240",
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
    assert_eq!(
        (r["pickups"].as_u64(), r["deliveries"].as_u64()),
        (Some(1), Some(1)),
        "{r}"
    );
    assert_eq!(r["collisions"], 0, "{r}");
    assert_eq!(r["corridor_violations"], 0, "{r}");
}
