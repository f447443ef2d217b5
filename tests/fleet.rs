//! Several forklifts, each its own whole stack, in one simulated world on the factory's road map,
//! sharing its corridors under the fleet manager: ground truth from the simulator.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use forkflow_tests::{graph, graph_variant, root};
use stack::{FleetSim, run_fleet};

#[test]
fn three_forklifts_share_the_factory_and_deliver_two_bins_each_without_touching() {
    let cfg = FleetSim {
        map: root().join("maps/factory.geojson"),
        forklifts: 3,
        missions: 2,
        seed: 7,
        time_limit_s: 1500.0,
        lose_manager_at_s: None,
    };
    let run = run_fleet(&graph("fleet_robot"), &stack::registry(), &cfg)
        .unwrap_or_else(|e| panic!("{e}"));
    for f in &run.forklifts {
        let r = &f.report;
        eprintln!(
            "{}: {} missions done, {:.1} m, {} collisions, {} violations, min clearance {:?}, pickups {} deliveries {}",
            f.robot,
            f.missions_done,
            r.distance_m,
            r.collisions,
            r.corridor_violations,
            r.min_clearance_m,
            r.pickups,
            r.deliveries
        );
    }
    eprintln!("closest approach {:.3} m", run.min_gap_m);
    for f in &run.forklifts {
        for w in &f.waits {
            eprintln!(
                "{} waited {:.1} s {} for {:?}",
                f.robot, w.wait_s, w.at, w.for_robot
            );
        }
    }
    // The manager did keep them apart: someone stood at the end of its grant for another.
    assert!(
        run.forklifts.iter().any(|f| f
            .waits
            .iter()
            .any(|w| w.wait_s >= 5.0 && w.for_robot.is_some())),
        "nobody waited for anybody"
    );
    assert_eq!(run.error, None, "sim time {:.1} s", run.sim_time_s);
    // Ground truth between the forklifts: never closer than the lidar-stopped margin.
    assert!(
        run.min_gap_m > 0.3,
        "closest approach {:.3} m",
        run.min_gap_m
    );
    for f in &run.forklifts {
        let r = &f.report;
        assert_eq!(r.collisions, 0, "{}: {}", f.robot, r.reason);
        assert_eq!(r.corridor_violations, 0, "{}: {}", f.robot, r.reason);
        assert_eq!(f.missions_done, 2, "{}: {}", f.robot, r.reason);
        assert_eq!((r.pickups, r.deliveries), (2, 2), "{}", f.robot);
        assert!(r.success, "{}: {}", f.robot, r.reason);
    }
}

/// The fleet manager is gone 60 s into the run: every forklift stops where its last orders let
/// it (the end of its segment, or short of a resource it was not given), and stays there.
#[test]
fn forklifts_that_lose_the_fleet_manager_stop_within_what_they_were_granted() {
    let cfg = FleetSim {
        map: root().join("maps/factory.geojson"),
        forklifts: 3,
        missions: 1,
        seed: 7,
        time_limit_s: 140.0,
        lose_manager_at_s: Some(60.0),
    };
    let run = run_fleet(&graph("fleet_robot"), &stack::registry(), &cfg)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        run.error.as_deref().is_some_and(|e| e.contains("lost")),
        "{:?}",
        run.error
    );
    let mut short = 0;
    for f in &run.forklifts {
        let r = &f.report;
        assert_eq!(r.collisions, 0, "{}: {}", f.robot, r.reason);
        assert!(f.path_m > 0.0, "{} had a grant", f.robot);
        // The goal tolerance of a leg is 0.20 m.
        assert!(
            f.along_m <= f.granted_m + 0.2,
            "{}: {:.2} m along, {:.2} m granted",
            f.robot,
            f.along_m,
            f.granted_m
        );
        eprintln!(
            "{}: {:.1} m along, {:.1} m granted, path {:.1} m",
            f.robot, f.along_m, f.granted_m, f.path_m
        );
        if f.granted_m < f.path_m - 1.0 {
            short += 1;
        }
        // Standing still at the end: 80 s after the loss, nothing moves.
        let w = f.world.as_ref().expect("world");
        let last = w.trace().samples.last().expect("trace");
        assert!(
            last.v_mps.abs() < 0.01,
            "{} still moving: {last:?}",
            f.robot
        );
        assert_eq!(f.missions_done, 0, "{}", f.robot);
    }
    assert!(
        short >= 1,
        "every forklift had been granted its whole path: no test"
    );
}

/// One forklift's whole stack in process, its `fleet_link` connected over zenoh (loopback) to the
/// fleet manager of `forkflow fleet` (a thread here), which gives up after `for_s` of the fleet's
/// time (the forklift's: its progress's stamps).
/// Ticks the forklift for at most `sim_s` of sim time (about 25× real time), or until the
/// manager is done and then `after_s` more. Its world at the end, and what the manager said.
fn over_zenoh(for_s: f64, sim_s: f64, after_s: f64) -> (sim::World, stack::fleet_manager::Served) {
    let map_path = root().join("maps/factory.geojson");
    let map = roadmap::RoadMap::load(&map_path).unwrap_or_else(|e| panic!("{e}"));
    let args = stack::fleet_manager::FleetArgs {
        map: map_path.clone(),
        robots: vec!["forklift-1".into()],
        missions: 1,
        seed: 7,
        listen: "tls/127.0.0.1:0".into(),
        certs: None,
        identity: None,
        insecure: false,
        graph: None,
        for_s: Some(for_s),
        speed: 1.0,
    };
    // The manager and the forklift's link present the development CA's certificates.
    transport::tls::set_development_dir(
        std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dev-ca"),
    );
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel();
    let manager = {
        let (map, stop) = (map.clone(), stop.clone());
        std::thread::spawn(move || {
            stack::fleet_manager::serve(
                &map,
                &args,
                &stop,
                &mut |port| {
                    let _ = tx.send(port);
                },
                &mut |l| eprintln!("fleet: {l}"),
            )
        })
    };
    let port = rx
        .recv_timeout(std::time::Duration::from_secs(20))
        .expect("the manager listens")
        .expect("a port");
    // The route graph with a fleet link: the `route` node takes its orders from it.
    let df = graph_variant(
        "dataflows/route.yml",
        &[
            (
                "params: { map: ../maps/factory.geojson, from: j_hall, to: h_press1 }",
                "params: { map: ../maps/factory.geojson, home: charger }".into(),
            ),
            (
                "      forks: bridge/forks                    # whether the forks lifted, and took the bin",
                "      forks: bridge/forks\n      orders: { from: link/orders, delay: 1 }".into(),
            ),
            (
                "  # Section 3: the constrained linear MPC",
                format!(
                    "  - id: link\n    operator: fleet_link\n    params: {{ connect: tls/127.0.0.1:{port} }}\n    inputs:\n      progress: mission/progress\n\n  # Section 3: the constrained linear MPC"
                ),
            ),
        ],
    );
    let home = map.parking_places()[0];
    let scenario = sim_bridge::parked_scenario(&map_path, &map, home, "forklift-1", 0, sim_s)
        .unwrap_or_else(|e| panic!("{e}"));
    let slot: sim_bridge::WorldSlot = Arc::new(Mutex::new(None));
    let bridge = sim_bridge::SimBridge::new(&scenario, 50, 200)
        .with_slot(slot.clone())
        .in_fleet(Arc::new(Mutex::new(vec![None])), 0);
    let mut ex = flow::InProcess::with_overrides(
        &df,
        &stack::registry(),
        vec![("bridge".into(), Box::new(bridge) as Box<dyn flow::Operator>)],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut observer = |_: u64, _: &str, _: &str, _: &msgs::Msg| {};
    let mut ended_at = None;
    for tick in 0..(sim_s / 0.05) as u64 {
        ex.tick(&mut observer).unwrap_or_else(|e| panic!("{e}"));
        if manager.is_finished() {
            let end = *ended_at.get_or_insert(tick);
            if (tick - end) as f64 * 0.05 >= after_s {
                break;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    ex.stop(&mut observer);
    stop.store(true, Ordering::Relaxed);
    let served = manager
        .join()
        .expect("the manager ran")
        .unwrap_or_else(|e| panic!("{e}"));
    let world = slot.lock().expect("slot").take().expect("the world");
    (world, served)
}

/// The fleet manager as `forkflow fleet` runs it, and one forklift that talks to it only over
/// zenoh: the forklift does its mission, and the manager says it is done.
#[test]
fn a_forklift_does_its_mission_under_the_fleet_manager_over_zenoh() {
    let (world, served) = over_zenoh(900.0, 900.0, 1.0);
    let r = world.report(0.0);
    assert!(served.done, "{served:?}");
    assert_eq!(served.missions_done, vec![1]);
    assert_eq!((r.pickups, r.deliveries), (1, 1), "{}", r.reason);
    assert_eq!(
        (r.collisions, r.corridor_violations),
        (0, 0),
        "{}",
        r.reason
    );
}

/// The manager gives up 50 s into the mission (of the forklift's time; its timetable is 195 s):
/// the forklift goes on only as far as it was granted, then stands still, its bin not delivered.
#[test]
fn a_forklift_that_loses_the_fleet_manager_over_zenoh_stops_within_its_grant() {
    let (world, served) = over_zenoh(50.0, 900.0, 60.0);
    let r = world.report(0.0);
    assert!(!served.done, "{served:?}");
    assert_eq!(r.deliveries, 0, "{}", r.reason);
    assert_eq!(r.collisions, 0, "{}", r.reason);
    let granted = served.granted_m[0];
    eprintln!("lost: {:.1} m driven, {granted:.1} m granted", r.distance_m);
    // Its odometer counts the path it drove, the way back out of a station included, as the
    // arc length along its grant does.
    assert!(
        r.distance_m <= granted + 0.5,
        "{} m driven, {granted} m granted",
        r.distance_m
    );
    let last = world.trace().samples.last().expect("trace");
    assert!(last.v_mps.abs() < 0.01, "still moving: {last:?}");
}
