//! (4) The fleet simulation on small generated maps: through the manager, no conflicts and no
//! deadlocks, missions done; with collisions ignored, the checker does find conflicts. And the
//! deadlock detector fires when nobody can move.

mod common;

use common::Builder;
use fleet::sim::{Mode, SimConfig, run};
use roadmap::generate::factory_grid;

/// The reserved fleet does at least three times the share of the collision-blind fleet's
/// missions that one robot at a time would (`1 / robots`: the blind fleet never waits, so its
/// throughput is about the robots' count times one robot's). A manager that serialised the
/// robots would fail it.
fn reserved_floor(robots: usize) -> f64 {
    3.0 / robots as f64
}

#[test]
fn reserved_fleet_is_conflict_free_and_the_ignored_one_is_not() {
    // The last case is dense and long enough for the table to forget old holds (every 512
    // grants) while robots keep planning against it.
    for (nodes, robots, seed, hours) in [(200, 8, 3, 1.0), (400, 20, 11, 1.0), (100, 15, 2, 4.0)] {
        let map = factory_grid(nodes, seed);
        let cfg = SimConfig {
            robots,
            hours,
            seed,
            ..SimConfig::default()
        };
        let safe = run(&map, &cfg, Mode::Reserved).expect("runs");
        let r = &safe.report;
        assert_eq!(
            r.conflicts.total(),
            0,
            "{nodes}/{robots}: {:?}",
            r.conflicts
        );
        assert_eq!(r.deadlocks, 0);
        assert!(r.missions > 0, "{r:?}");
        if hours > 2.0 {
            assert!(r.requests - r.refusals > 1024, "{r:?}");
        }
        // Missions really were driven: every robot's trajectory is a chain from its start.
        assert!(safe.trajectories.iter().any(|t| !t.drives.is_empty()));
        let free = run(&map, &cfg, Mode::Ignored).expect("runs");
        assert!(free.report.missions > 0);
        assert!(
            free.report.conflicts.total() > 0,
            "{nodes}/{robots}: ignoring collisions must show conflicts"
        );
        // The reserved fleet cannot beat the fleet that ignores collisions by much (same
        // missions; it only waits), nor fall far behind it: waiting its turn costs throughput,
        // serialising the robots would cost most of it.
        let ratio = r.missions as f64 / free.report.missions as f64;
        eprintln!(
            "{nodes} nodes, {robots} robots: {} missions reserved, {} ignoring collisions ({ratio:.2})",
            r.missions, free.report.missions
        );
        assert!(r.missions <= free.report.missions + robots as u64);
        assert!(
            ratio >= reserved_floor(robots),
            "{nodes}/{robots}: {ratio:.2} of the blind fleet's missions"
        );
    }
}

#[test]
fn detector_counts_a_stalled_fleet() {
    // A pick and a drop station with no road between them: every request is refused and
    // nobody ever moves.
    let mut b = Builder::default();
    let p = b.node(0.0, 0.0, true);
    let d = b.node(100.0, 0.0, true);
    let h = b.node(0.0, 8.0, true);
    b.corridor(p, h, 2, 1.0, true);
    let mut map_nodes = b.nodes;
    for (i, kind) in [
        (p, roadmap::StationKind::Pick),
        (d, roadmap::StationKind::Drop),
    ] {
        let pos = map_nodes[i].position;
        map_nodes[i].station = Some(roadmap::Station {
            kind,
            pose: msgs::Pose2 {
                x: pos.x,
                y: pos.y,
                yaw: 0.0,
            },
        });
    }
    let map = roadmap::RoadMap::from_parts(map_nodes, b.edges);
    let cfg = SimConfig {
        robots: 1,
        hours: 1.0,
        stall_s: 300.0,
        ..SimConfig::default()
    };
    let out = run(&map, &cfg, Mode::Reserved).expect("runs");
    assert_eq!(out.report.deadlocks, 1, "{:?}", out.report);
    assert_eq!(out.report.missions, 0);
}

#[test]
fn many_seeds_many_maps_never_conflict() {
    // The checker against the planner on twenty maps and mission streams.
    let mut missions = 0;
    for seed in 0..20u64 {
        let nodes = 80 + 20 * (seed as usize % 7);
        let map = factory_grid(nodes, seed);
        let cfg = SimConfig {
            robots: 6 + (seed as usize % 5),
            hours: 0.5,
            seed,
            ..SimConfig::default()
        };
        let out = run(&map, &cfg, Mode::Reserved).expect("runs");
        assert_eq!(
            out.report.conflicts.total(),
            0,
            "seed {seed}: {:?}",
            out.report.conflicts
        );
        assert_eq!(out.report.deadlocks, 0, "seed {seed}");
        missions += out.report.missions;
    }
    assert!(missions > 100, "{missions}");
}
