//! A tiny road map for the unit tests, laid out by hand so every corridor point, goal and id
//! can be worked out on paper (metres, map frame):
//!
//! ```text
//!              drop (10,20), docks at (10,21) facing +y
//!               |
//!   z (0,10) -- y (10,10)
//!   |           |
//!   |           |
//! park(-5,0) - home (0,0) -- x (10,0) -- pick (20,0), docks at (21,0) facing +x
//!
//!   island (50,50): no corridor
//! ```
//!
//! Every corridor is two-way and straight; `home`–`x`–`pick` and `x`–`y`–`drop` run straight
//! on, every other junction is a right angle (a turn in place). The `z` way is slow (0.4 m/s),
//! so `home` → `y` goes by `x` (20 s against 50 s). The spur to `park` is 1.6 m wide: no room
//! to turn there.

use msgs::{Point2, Pose2};
use roadmap::{Edge, EdgeIx, Node, NodeIx, RoadMap, Station, StationKind};

fn node(id: u64, name: &str, x: f64, y: f64) -> Node {
    Node {
        id,
        name: Some(name.into()),
        position: Point2::new(x, y),
        station: None,
        holding: false,
        charger: false,
    }
}

fn station(mut n: Node, kind: StationKind, pose: Pose2) -> Node {
    n.station = Some(Station { kind, pose });
    n
}

/// The test map (see the module's picture).
pub(crate) fn map() -> RoadMap {
    let nodes = vec![
        node(0, "home", 0.0, 0.0),
        node(1, "x", 10.0, 0.0),
        node(2, "y", 10.0, 10.0),
        node(3, "z", 0.0, 10.0),
        station(
            node(4, "pick", 20.0, 0.0),
            StationKind::Pick,
            Pose2::new(21.0, 0.0, 0.0),
        ),
        station(
            node(5, "drop", 10.0, 20.0),
            StationKind::Drop,
            Pose2::new(10.0, 21.0, std::f64::consts::FRAC_PI_2),
        ),
        node(6, "island", 50.0, 50.0),
        node(7, "park", -5.0, 0.0),
    ];
    // (id, from, to, width m, speed m/s), each both ways.
    let corridors = [
        (100, 0, 1, 3.0, 1.0),
        (101, 1, 4, 2.5, 0.8),
        (102, 1, 2, 3.0, 1.0),
        (103, 0, 3, 3.0, 0.4),
        (104, 3, 2, 3.0, 0.4),
        (105, 2, 5, 2.5, 1.0),
        (106, 7, 0, 1.6, 1.0),
    ];
    let mut edges = Vec::new();
    for (id, from, to, width_m, speed_mps) in corridors {
        let line = vec![nodes[from].position, nodes[to].position];
        let forward = Edge {
            id,
            reversed: false,
            from,
            to,
            length_m: line[0].dist(line[1]),
            line,
            width_m,
            speed_mps,
            lanes: 1,
            door: None,
            penalty_s: 0.0,
            twin: None,
        };
        roadmap::map::push_corridor(&mut edges, forward, true);
    }
    RoadMap::from_parts(nodes, edges)
}

/// The node called `name`.
pub(crate) fn n(map: &RoadMap, name: &str) -> NodeIx {
    map.find(name).unwrap_or_else(|e| panic!("{e}"))
}

/// The edge from the node called `a` to the one called `b`.
pub(crate) fn e(map: &RoadMap, a: &str, b: &str) -> EdgeIx {
    let (a, b) = (n(map, a), n(map, b));
    (0..map.edges.len())
        .find(|&i| map.edges[i].from == a && map.edges[i].to == b)
        .unwrap_or_else(|| panic!("no edge {a} → {b}"))
}

/// Whether two points are the same within 1e-9 m.
pub(crate) fn near(a: Point2, b: Point2) -> bool {
    a.dist(b) < 1e-9
}

/// Asserts that a corridor's centre line is `want` (within 1e-9 m at each point).
pub(crate) fn assert_line(got: &[Point2], want: &[(f64, f64)]) {
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, &(x, y)) in got.iter().zip(want) {
        assert!(near(*g, Point2::new(x, y)), "{got:?} vs {want:?}");
    }
}
