//! (5) A robot that loses the fleet manager stops at the end of its granted segment, never
//! beyond it: grants are cut into segments that end at waiting points (holding points, stops),
//! and a robot drives only the segments it has received.

mod common;

use common::Builder;
use fleet::{FleetManager, Place, Safety, Stop};
use roadmap::generate::factory_grid;

#[test]
fn robot_without_new_segments_stops_at_its_last_granted_node() {
    // S ─ W1 ─ A ─ W2 ─ G in a row, W1 and W2 holding points, 4 m apart at 1 m/s.
    let mut b = Builder::default();
    let s = b.node(0.0, 0.0, false);
    let w1 = b.node(4.0, 0.0, true);
    let a = b.node(8.0, 0.0, false);
    let w2 = b.node(12.0, 0.0, true);
    let g = b.node(16.0, 0.0, false);
    for (x, y) in [(s, w1), (w1, a), (a, w2), (w2, g)] {
        b.corridor(x, y, 1, 1.0, true);
    }
    let map = b.build();
    let mut fm = FleetManager::new(&map, Safety::default(), &[s]).expect("start");
    let grant = fm
        .request(
            0,
            0.0,
            &[Stop {
                node: g,
                dwell_s: 0.0,
            }],
        )
        .expect("granted");
    let ends: Vec<usize> = grant.segments.iter().map(|sg| sg.end_node).collect();
    assert_eq!(ends, vec![w1, w2, g]);
    for released in 0..=3 {
        let stop = match released {
            0 => s,
            n => ends[n - 1],
        };
        // Edges the robot may ever be on with this many segments.
        let allowed: Vec<usize> = grant.segments[..released]
            .iter()
            .flat_map(|sg| {
                grant.passes[sg.first_pass..sg.end_pass]
                    .iter()
                    .map(|p| p.edge)
            })
            .collect();
        let mut t = 0.0;
        while t < 60.0 {
            match grant.position_at(&map, t, released) {
                Place::OnEdge { edge, along_m } => {
                    assert!(allowed.contains(&edge), "released {released}, t {t}");
                    assert!((0.0..=map.edges[edge].length_m).contains(&along_m));
                }
                Place::AtNode(n) => {
                    // Standing: either before the departure of a pass, or at the end.
                    let x = map.nodes[n].position.x;
                    assert!(x <= map.nodes[stop].position.x + 1e-9, "beyond the grant");
                }
            }
            t += 0.05;
        }
        // Long after: standing at the end of its last segment.
        assert_eq!(grant.position_at(&map, 1e6, released), Place::AtNode(stop));
    }
    // Where it stops, waiting is allowed: a holding point (or the goal).
    assert!(map.nodes[w1].holding && map.nodes[w2].holding);
}

#[test]
fn segments_end_at_waiting_points_and_never_wait_inside() {
    let map = factory_grid(400, 5);
    let stations: Vec<usize> = (0..map.nodes.len())
        .filter(|&i| map.nodes[i].station.is_some())
        .collect();
    let holding: Vec<usize> = (0..map.nodes.len())
        .filter(|&i| map.nodes[i].holding && map.nodes[i].station.is_none())
        .collect();
    let starts: Vec<usize> = holding.iter().copied().take(6).collect();
    let mut fm = FleetManager::new(&map, Safety::default(), &starts).expect("starts");
    let mut granted = 0;
    for (k, &st) in stations.iter().enumerate().take(24) {
        let r = k % starts.len();
        let now = fm.free_at(r).unwrap_or(0.0).max(k as f64);
        let Ok(g) = fm.request(
            r,
            now,
            &[Stop {
                node: st,
                dwell_s: 20.0,
            }],
        ) else {
            continue;
        };
        granted += 1;
        for (i, sg) in g.segments.iter().enumerate() {
            let n = sg.end_node;
            let last = i + 1 == g.segments.len();
            assert!(
                map.nodes[n].holding || (last && n == st),
                "segment ends at node {n}, not a waiting point"
            );
            // Inside a segment: no stop between passes.
            for w in g.passes[sg.first_pass..sg.end_pass].windows(2) {
                assert!((w[1].enter_s - w[0].exit_s).abs() < 1e-9);
            }
        }
    }
    assert!(granted > 0);
}
