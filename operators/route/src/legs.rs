//! The missions the route is driven in: a route's legs with their corridors extended at both
//! ends, the slow straight missions onto a station and back out of it, and the reverse mission
//! out of a corridor found closed.
//!
//! Each leg's corridor is the edge's centre line, extended [`EXTEND_BACK_M`] behind its start
//! node and [`EXTEND_AHEAD_M`] past its end node along its end segments: at a node the forklift
//! stands with its forks in the corridor it came from, and the corridor layer of the costmap must
//! not call its own footprint a wall. The goal is the end node.

use msgs::{Corridor, Direction, FixedVec, Header, MAX_CORRIDOR_POINTS, Mission, Point2};
use roadmap::{EdgeIx, NodeIx, RoadMap, RouteError, Router};

/// A leg's corridor starts this far behind its start node, m (the loaded forks reach 1.10 m).
pub const EXTEND_BACK_M: f64 = 1.5;
/// … and ends this far past its end node, m (the front reaches 0.45 m).
pub const EXTEND_AHEAD_M: f64 = 0.6;
/// Backing out of a closed corridor goes no faster than this, m/s (the lidar looks ahead).
pub const REVERSE_MPS: f64 = 0.5;
/// Docking and undocking go no faster than this, m/s.
pub const DOCK_MPS: f64 = 0.3;
/// Docking and undocking arrive within this of their goal, m (the FSM's default is 0.20 m).
pub const DOCK_TOLERANCE_M: f64 = 0.04;

/// One leg of a route: the mission that drives it and the edges it runs along, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    /// The mission (unstamped).
    pub mission: Mission,
    /// The edges of the road map the leg runs along; never empty.
    pub edges: Vec<EdgeIx>,
}

/// The legs of the route from node `a` to node `b` avoiding the `blocked` edges, as missions
/// (ids from `first_id`) with the corridors extended at both ends. Consecutive edges that run on
/// without a turn in place (at most [`ROTATE_ABOVE_RAD`](roadmap::ROTATE_ABOVE_RAD)) are one
/// leg, so the forklift does not stop at every node along a straight aisle: the leg's corridor is
/// their lines joined, its width the narrowest and its speed the lowest of theirs.
pub fn plan(
    map: &RoadMap,
    a: NodeIx,
    b: NodeIx,
    blocked: &[bool],
    first_id: u32,
    loaded: bool,
) -> Result<Vec<Leg>, RouteError> {
    let route = Router::new().route(map, a, b, |e| blocked[e])?;
    Ok(group(map, &route.legs(map), first_id, loaded))
}

/// The legs of a chain of edges (each with whether the forklift turns in place at its start) as
/// missions: edges that run straight on are one leg (see [`plan`]), as long as their joined line
/// fits a corridor message.
pub fn group(map: &RoadMap, legs: &[roadmap::Leg], first_id: u32, loaded: bool) -> Vec<Leg> {
    let mut groups: Vec<Vec<EdgeIx>> = Vec::new();
    let mut points = 0;
    for leg in legs {
        let n = map.edges[leg.edge].line.len();
        match groups.last_mut() {
            Some(g) if !leg.rotate && points + n < MAX_CORRIDOR_POINTS => {
                g.push(leg.edge);
                points += n - 1;
            }
            _ => {
                groups.push(vec![leg.edge]);
                points = n;
            }
        }
    }
    groups
        .into_iter()
        .enumerate()
        .map(|(i, edges)| {
            let mut centre = FixedVec::new();
            // The count was kept within the message's capacity above.
            let _ = centre.extend_from_slice(&roadmap::joined_line(map, &edges));
            extend(&mut centre);
            let width_m = edges
                .iter()
                .map(|&e| map.edges[e].width_m)
                .fold(f64::INFINITY, f64::min);
            let cruise_mps = edges
                .iter()
                .map(|&e| map.edges[e].speed_mps)
                .fold(f64::INFINITY, f64::min);
            let last = edges[edges.len() - 1];
            let mission = Mission {
                header: Header::default(),
                id: first_id.wrapping_add(i as u32),
                corridor: Corridor { centre, width_m },
                goal: map.nodes[map.edges[last].to].position,
                cruise_mps,
                direction: Direction::Forward,
                loaded,
                goal_tolerance_m: 0.0,
            };
            Leg { mission, edges }
        })
        .collect()
}

/// Extends a polyline straight back [`EXTEND_BACK_M`] at its start and ahead
/// [`EXTEND_AHEAD_M`] at its end, along its end segments (keeping within the corridor message's
/// capacity: the end points move outward, the point count stays). A line of fewer than two
/// points is left alone.
pub fn extend(c: &mut FixedVec<Point2, MAX_CORRIDOR_POINTS>) {
    let n = c.len();
    if n < 2 {
        return;
    }
    let along = |a: Point2, b: Point2, s: f64| {
        let d = a.dist(b);
        if d <= 0.0 {
            return b;
        }
        Point2::new(b.x + (b.x - a.x) / d * s, b.y + (b.y - a.y) / d * s)
    };
    let back = along(c[1], c[0], EXTEND_BACK_M);
    let ahead = along(c[n - 2], c[n - 1], EXTEND_AHEAD_M);
    c[0] = back;
    c[n - 1] = ahead;
}

/// A slow mission along `line` (a station's approach, or the way back out of it; at least one
/// point), `direction`, at [`DOCK_MPS`], arriving within [`DOCK_TOLERANCE_M`] of the line's
/// last point. Its corridor is extended only back: a station's pose is the end of the way, and
/// the wall behind it must not be "ahead" on the line.
pub fn straight(
    line: &[Point2],
    width_m: f64,
    direction: Direction,
    id: u32,
    loaded: bool,
) -> Mission {
    let mut centre = FixedVec::new();
    let _ = centre.extend_from_slice(line);
    let ahead = centre[centre.len() - 1];
    extend(&mut centre);
    let n = centre.len();
    centre[n - 1] = ahead;
    Mission {
        header: Header::default(),
        id,
        corridor: Corridor { centre, width_m },
        goal: line[line.len() - 1],
        cruise_mps: DOCK_MPS,
        direction,
        loaded,
        goal_tolerance_m: DOCK_TOLERANCE_M,
    }
}

/// The mission onto `station`'s pose: forward from the station node, in the corridor of the edge
/// `via` the forklift came by (the narrowest a loaded forklift may take without one). `None`
/// when the node is no station.
pub fn dock(
    map: &RoadMap,
    station: NodeIx,
    via: Option<EdgeIx>,
    id: u32,
    loaded: bool,
) -> Option<Mission> {
    let st = map.nodes[station].station?;
    let node = map.nodes[station].position;
    let width = via.map_or(roadmap::min_corridor_width_m(), |e| map.edges[e].width_m);
    Some(straight(
        &[node, st.pose.position()],
        width,
        Direction::Forward,
        id,
        loaded,
    ))
}

/// The mission back out of `station`, in reverse, from its pose along edge `via` (the one the
/// forklift came in by) driven backwards to the edge's start node.
pub fn undock(map: &RoadMap, station: NodeIx, via: EdgeIx, id: u32, loaded: bool) -> Mission {
    let e = &map.edges[via];
    let mut line = vec![
        map.nodes[station]
            .station
            .map_or(map.nodes[station].position, |s| s.pose.position()),
    ];
    line.extend(e.line.iter().rev().copied());
    line.dedup_by(|a, b| a.dist(*b) < 1e-6);
    straight(&line, e.width_m, Direction::Reverse, id, loaded)
}

/// The mission out of the closed corridor of `edge`, in reverse, back to its start node: its
/// line driven backwards and extended at both ends, no faster than [`REVERSE_MPS`].
pub fn back_out(map: &RoadMap, edge: EdgeIx, id: u32, loaded: bool) -> Mission {
    let e = &map.edges[edge];
    let mut centre = FixedVec::new();
    let back: Vec<Point2> = e.line.iter().rev().copied().collect();
    let _ = centre.extend_from_slice(&back);
    extend(&mut centre);
    Mission {
        header: Header::default(),
        id,
        corridor: Corridor {
            centre,
            width_m: e.width_m,
        },
        goal: map.nodes[e.from].position,
        cruise_mps: e.speed_mps.min(REVERSE_MPS),
        direction: Direction::Reverse,
        loaded,
        goal_tolerance_m: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testmap::{assert_line, e, map, n, near};

    #[test]
    fn edges_that_run_straight_on_are_one_leg_and_a_turn_starts_the_next() {
        let m = map();
        // home → x → pick runs straight on: one leg, the narrowest width and the lowest speed
        // of its two edges (3.0 m at 1.0 m/s, then 2.5 m at 0.8 m/s).
        let legs = plan(&m, n(&m, "home"), n(&m, "pick"), &[false; 14], 7, true).expect("a way");
        assert_eq!(legs.len(), 1);
        assert_eq!(legs[0].edges, [e(&m, "home", "x"), e(&m, "x", "pick")]);
        let l = &legs[0].mission;
        assert_eq!((l.id, l.corridor.width_m, l.cruise_mps), (7, 2.5, 0.8));
        assert_eq!(
            (l.direction, l.loaded, l.goal_tolerance_m),
            (Direction::Forward, true, 0.0)
        );
        assert!(near(l.goal, Point2::new(20.0, 0.0)));
        // 1.5 m back behind home, 0.6 m on past pick; the middle node stays.
        assert_line(&l.corridor.centre, &[(-1.5, 0.0), (10.0, 0.0), (20.6, 0.0)]);

        // home → x → y turns left at x: two legs, ids counted on.
        let legs = plan(&m, n(&m, "home"), n(&m, "y"), &[false; 14], 7, false).expect("a way");
        assert_eq!(legs.len(), 2);
        let (a, b) = (&legs[0].mission, &legs[1].mission);
        assert_eq!((a.id, b.id), (7, 8));
        assert_eq!(legs[1].edges, [e(&m, "x", "y")]);
        assert!(near(a.goal, Point2::new(10.0, 0.0)) && near(b.goal, Point2::new(10.0, 10.0)));
        assert_line(&a.corridor.centre, &[(-1.5, 0.0), (10.6, 0.0)]);
        assert_line(&b.corridor.centre, &[(10.0, -1.5), (10.0, 10.6)]);
        assert!(!b.loaded);
    }

    #[test]
    fn a_route_avoids_the_blocked_edges_or_there_is_none() {
        let m = map();
        let mut blocked = vec![false; m.edges.len()];
        blocked[e(&m, "x", "y")] = true;
        // Round by home and z: three legs (a turn at home and at z), all at the z way's 0.4 m/s
        // but the first.
        let legs = plan(&m, n(&m, "x"), n(&m, "y"), &blocked, 1, false).expect("a way");
        let ends: Vec<NodeIx> = legs.iter().map(|l| m.edges[l.edges[0]].to).collect();
        assert_eq!(ends, [n(&m, "home"), n(&m, "z"), n(&m, "y")]);
        let speeds: Vec<f64> = legs.iter().map(|l| l.mission.cruise_mps).collect();
        assert_eq!(speeds, [1.0, 0.4, 0.4]);
        assert_eq!(
            plan(&m, n(&m, "home"), n(&m, "island"), &blocked, 1, false),
            Err(RouteError::Unreachable)
        );
        assert_eq!(
            plan(&m, n(&m, "home"), n(&m, "home"), &blocked, 1, false),
            Err(RouteError::SameNode)
        );
    }

    #[test]
    fn a_straight_run_too_long_for_one_corridor_message_is_split() {
        // Three edges straight on, 30 points each: 30 + 29 = 59 points fit one message, 88 do
        // not.
        let m = {
            let nodes: Vec<roadmap::Node> = (0..4)
                .map(|i| roadmap::Node {
                    id: i,
                    name: None,
                    position: Point2::new(29.0 * i as f64, 0.0),
                    station: None,
                    holding: false,
                    charger: false,
                })
                .collect();
            let edges = (0..3)
                .map(|i| roadmap::Edge {
                    id: i as u64,
                    reversed: false,
                    from: i,
                    to: i + 1,
                    line: (0..30)
                        .map(|k| Point2::new(29.0 * i as f64 + k as f64, 0.0))
                        .collect(),
                    length_m: 29.0,
                    width_m: 2.0,
                    speed_mps: 1.0,
                    lanes: 1,
                    door: None,
                    penalty_s: 0.0,
                    twin: None,
                })
                .collect();
            RoadMap::from_parts(nodes, edges)
        };
        let legs = plan(&m, 0, 3, &[false; 3], 1, false).expect("a way");
        let edges: Vec<&[EdgeIx]> = legs.iter().map(|l| l.edges.as_slice()).collect();
        assert_eq!(edges, [&[0, 1][..], &[2]]);
        assert_eq!(legs[0].mission.corridor.centre.len(), 59);
        assert_eq!(legs[1].mission.corridor.centre.len(), 30);
    }

    #[test]
    fn extending_moves_the_end_points_along_the_end_segments() {
        let mut c = FixedVec::new();
        let _ = c.extend_from_slice(&[
            Point2::new(0.0, 0.0),
            Point2::new(3.0, 4.0),
            Point2::new(3.0, 10.0),
        ]);
        extend(&mut c);
        // Back along (3, 4) → (0, 0): 1.5 m of a 3-4-5 direction; ahead along +y.
        assert_line(&c, &[(-0.9, -1.2), (3.0, 4.0), (3.0, 10.6)]);
        // A zero-length end segment moves nothing; one point is no line.
        let mut c = FixedVec::new();
        let _ = c.extend_from_slice(&[Point2::new(1.0, 1.0), Point2::new(1.0, 1.0)]);
        extend(&mut c);
        assert_line(&c, &[(1.0, 1.0), (1.0, 1.0)]);
        let mut c = FixedVec::new();
        let _ = c.push(Point2::new(1.0, 1.0));
        extend(&mut c);
        assert_line(&c, &[(1.0, 1.0)]);
    }

    #[test]
    fn docking_drives_forward_onto_the_station_pose_slowly_extended_only_back() {
        let m = map();
        let d = dock(&m, n(&m, "pick"), Some(e(&m, "x", "pick")), 4, false).expect("a station");
        assert_line(&d.corridor.centre, &[(18.5, 0.0), (21.0, 0.0)]);
        assert!(near(d.goal, Point2::new(21.0, 0.0)));
        assert_eq!(
            (d.id, d.corridor.width_m, d.cruise_mps, d.direction),
            (4, 2.5, DOCK_MPS, Direction::Forward)
        );
        assert_eq!((d.goal_tolerance_m, d.loaded), (DOCK_TOLERANCE_M, false));
        // Not come by an edge: the narrowest corridor a loaded forklift may take.
        let d = dock(&m, n(&m, "pick"), None, 4, false).expect("a station");
        assert_eq!(d.corridor.width_m, roadmap::min_corridor_width_m());
        // No station there: no docking.
        assert_eq!(dock(&m, n(&m, "x"), None, 4, false), None);
    }

    #[test]
    fn undocking_backs_out_from_the_station_pose_to_the_node_before() {
        let m = map();
        let u = undock(&m, n(&m, "drop"), e(&m, "y", "drop"), 9, true);
        // From the pose (10, 21) down the corridor to y; extended 1.5 m behind the pose only.
        assert_line(
            &u.corridor.centre,
            &[(10.0, 22.5), (10.0, 20.0), (10.0, 10.0)],
        );
        assert!(near(u.goal, Point2::new(10.0, 10.0)));
        assert_eq!(
            (u.id, u.corridor.width_m, u.cruise_mps, u.direction),
            (9, 2.5, DOCK_MPS, Direction::Reverse)
        );
        assert_eq!((u.goal_tolerance_m, u.loaded), (DOCK_TOLERANCE_M, true));
    }

    #[test]
    fn backing_out_of_a_closed_corridor_reverses_its_line_at_most_at_reverse_mps() {
        let m = map();
        let b = back_out(&m, e(&m, "x", "y"), 3, false);
        assert_line(&b.corridor.centre, &[(10.0, 11.5), (10.0, -0.6)]);
        assert!(near(b.goal, Point2::new(10.0, 0.0)));
        assert_eq!(
            (b.id, b.corridor.width_m, b.cruise_mps, b.direction),
            (3, 3.0, REVERSE_MPS, Direction::Reverse)
        );
        assert_eq!((b.goal_tolerance_m, b.loaded), (0.0, false));
        // A corridor slower than REVERSE_MPS keeps its own limit.
        assert_eq!(back_out(&m, e(&m, "z", "y"), 3, false).cruise_mps, 0.4);
    }
}
