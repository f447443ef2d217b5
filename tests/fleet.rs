//! Several forklifts, each its own whole stack, in one simulated world on the factory's road map,
//! sharing its corridors under the fleet manager: ground truth from the simulator.

use forkflow_tests::{graph, root};
use sim_bridge::{FleetSim, run_fleet};

#[test]
fn three_forklifts_share_the_factory_and_deliver_their_bins_without_touching() {
    let cfg = FleetSim {
        map: root().join("maps/factory.geojson"),
        forklifts: 3,
        missions: 1,
        seed: 7,
        time_limit_s: 900.0,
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
    if std::env::var("FLEET_DEBUG").is_ok() {
        for f in &run.forklifts {
            let Some(w) = &f.world else { continue };
            for s in w.trace().samples.iter().filter(|s| s.clearance_m <= 0.05) {
                let others: Vec<String> = run
                    .forklifts
                    .iter()
                    .filter(|o| o.robot != f.robot)
                    .filter_map(|o| o.world.as_ref())
                    .filter_map(|w| {
                        w.trace()
                            .samples
                            .iter()
                            .find(|x| (x.t_s - s.t_s).abs() < 0.01)
                    })
                    .map(|x| {
                        format!(
                            "({:.2},{:.2},{:.2} {:?})",
                            x.pose.x, x.pose.y, x.pose.yaw, x.state
                        )
                    })
                    .collect();
                eprintln!(
                    "{} t {:.2} at ({:.2},{:.2},{:.2}) {:?} clr {:.2} others {}",
                    f.robot,
                    s.t_s,
                    s.pose.x,
                    s.pose.y,
                    s.pose.yaw,
                    s.state,
                    s.clearance_m,
                    others.join(" ")
                );
            }
        }
    }
    if std::env::var("FLEET_DEBUG").is_ok() {
        for f in &run.forklifts {
            let Some(w) = &f.world else { continue };
            let last = w.trace().samples.last().map(|x| (x.t_s, x.pose, x.state));
            let st: Vec<String> = f
                .report
                .states
                .iter()
                .rev()
                .take(8)
                .map(|s| format!("{:.1}:{}", s.t, s.state))
                .collect();
            eprintln!("{} last {:?} states {:?}", f.robot, last, st);
        }
    }
    assert_eq!(run.error, None, "sim time {:.1} s", run.sim_time_s);
    for f in &run.forklifts {
        let r = &f.report;
        assert_eq!(r.collisions, 0, "{}: {}", f.robot, r.reason);
        assert_eq!(r.corridor_violations, 0, "{}: {}", f.robot, r.reason);
        assert_eq!(f.missions_done, 1, "{}: {}", f.robot, r.reason);
        assert_eq!((r.pickups, r.deliveries), (1, 1), "{}", f.robot);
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
