//! Several forklifts, each its own whole stack, in one simulated world on the factory's road map,
//! sharing its corridors under the fleet manager: ground truth from the simulator.

use forkflow_tests::{graph, root};
use sim_bridge::{FleetSim, run_fleet};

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
    let run =
        run_fleet(&graph("route"), &forkflow::registry(), &cfg).unwrap_or_else(|e| panic!("{e}"));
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
    let run =
        run_fleet(&graph("route"), &forkflow::registry(), &cfg).unwrap_or_else(|e| panic!("{e}"));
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
