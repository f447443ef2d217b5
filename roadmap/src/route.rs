//! Shortest routes on the road network, and the legs the forklift drives them in.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use msgs::{Corridor, Direction, FixedVec, Header, Mission, Point2, wrap_angle};

use crate::landmarks::Landmarks;
use crate::map::{EdgeIx, NodeIx, RoadMap};

/// A leg starts with a turn in place when the heading changes by more than this at its node,
/// rad: the FSM's default `rotate_above_rad`, so the FSM's Rotate and the route agree.
pub const ROTATE_ABOVE_RAD: f64 = 0.20;

/// A route: the nodes passed and the edges driven, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// From the start node to the goal node.
    pub nodes: Vec<NodeIx>,
    /// `edges[i]` goes from `nodes[i]` to `nodes[i + 1]`.
    pub edges: Vec<EdgeIx>,
    /// Length, m.
    pub length_m: f64,
    /// Driving time at the speed limits, s.
    pub drive_s: f64,
    /// The routing cost: driving time plus penalties, s.
    pub cost_s: f64,
}

/// One edge of a route, as the forklift drives it.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    /// The edge.
    pub edge: EdgeIx,
    /// Heading change at the leg's start node from the end of the previous leg, rad,
    /// counter-clockwise positive (0 for the first leg).
    pub turn_rad: f64,
    /// The leg starts with a turn in place (|turn| > [`ROTATE_ABOVE_RAD`]).
    pub rotate: bool,
}

/// Why there is no route.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RouteError {
    /// Start and goal are one node.
    #[error("start and goal are the same node")]
    SameNode,
    /// No chain of (unblocked) edges leads from the start to the goal.
    #[error("no route: no chain of open corridors leads there")]
    Unreachable,
}

/// A heap entry: 16 bytes. A node may be pushed more than once; the first pop settles it (the
/// cheapest entry, the heuristic being consistent) and later ones are skipped.
#[derive(Debug, Clone, Copy)]
struct Open {
    f: f64,
    node: u32,
}

impl PartialEq for Open {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Open {
    // A min-heap on f, then on the node.
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.total_cmp(&self.f).then(o.node.cmp(&self.node))
    }
}

/// A* over the road network with buffers kept between queries (no allocation per query once
/// warm). The cost of an edge is its time at the speed limit plus its penalties
/// ([`crate::Edge::cost_s`]); the heuristic is the straight-line distance at the map's highest
/// speed limit, which never overestimates, so the routes are shortest.
#[derive(Debug, Default, Clone)]
pub struct Router {
    landmarks: Option<Landmarks>,
    state: Vec<NodeState>,
    stamp: u32,
    heap: BinaryHeap<Open>,
    expanded: usize,
}

/// What a search knows of a node; one array of these keeps a node's state on one cache line.
#[derive(Debug, Default, Clone, Copy)]
struct NodeState {
    g: f64,
    via: u32,
    /// The search that reached it (`g`, `via` valid).
    seen: u32,
    /// The search that settled it.
    done: u32,
}

impl Router {
    /// A router; its buffers grow to the map on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// A router for `map` that first computes `k` ALT landmarks on it ([`Landmarks`]): worth
    /// it for large maps queried many times (a fleet). Queries on a map of another size ignore
    /// them.
    pub fn with_landmarks(map: &RoadMap, k: usize) -> Self {
        Self {
            landmarks: Some(Landmarks::new(map, k)),
            ..Self::default()
        }
    }

    /// Nodes expanded by the last query.
    pub fn expanded(&self) -> usize {
        self.expanded
    }

    /// The cheapest route from `from` to `to` that uses no edge for which `blocked` is true.
    pub fn route(
        &mut self,
        map: &RoadMap,
        from: NodeIx,
        to: NodeIx,
        blocked: impl Fn(EdgeIx) -> bool,
    ) -> Result<Route, RouteError> {
        if from == to {
            return Err(RouteError::SameNode);
        }
        let n = map.nodes.len();
        if self.state.len() < n {
            self.state.resize(n, NodeState::default());
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.state.fill(NodeState::default());
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let pos = map.positions();
        let goal = pos[to];
        let inv_v = 1.0 / map.max_speed_mps();
        let lm = self.landmarks.as_ref().filter(|l| l.fits(n));
        let goal_row = lm.map(|l| l.row(to));
        let h = |v: usize, p: Point2| {
            let line = p.dist(goal) * inv_v;
            match (lm, goal_row) {
                (Some(l), Some(row)) => line.max(l.bound(v, row)),
                _ => line,
            }
        };
        let state = &mut self.state[..n];
        self.heap.clear();
        self.expanded = 0;
        state[from] = NodeState {
            g: 0.0,
            via: u32::MAX,
            seen: stamp,
            done: 0,
        };
        self.heap.push(Open {
            f: h(from, pos[from]),
            node: from as u32,
        });
        while let Some(Open { node, .. }) = self.heap.pop() {
            let node = node as usize;
            let s = &mut state[node];
            if s.done == stamp {
                continue;
            }
            s.done = stamp;
            let g = s.g;
            if node == to {
                return Ok(self.unwind(map, from, to));
            }
            self.expanded += 1;
            for a in map.arcs(node) {
                if blocked(a.edge as usize) {
                    continue;
                }
                let m = a.to as usize;
                let sm = &mut state[m];
                if sm.done == stamp {
                    continue;
                }
                let gm = g + a.cost_s;
                if sm.seen != stamp || gm < sm.g {
                    *sm = NodeState {
                        g: gm,
                        via: a.edge,
                        seen: stamp,
                        done: 0,
                    };
                    self.heap.push(Open {
                        f: gm + h(m, pos[m]),
                        node: m as u32,
                    });
                }
            }
        }
        Err(RouteError::Unreachable)
    }

    fn unwind(&self, map: &RoadMap, from: NodeIx, to: NodeIx) -> Route {
        let mut edges = Vec::new();
        let mut n = to;
        while n != from {
            let e = self.state[n].via as usize;
            edges.push(e);
            n = map.edges[e].from;
        }
        edges.reverse();
        let mut nodes = Vec::with_capacity(edges.len() + 1);
        nodes.push(from);
        nodes.extend(edges.iter().map(|&e| map.edges[e].to));
        let length_m = edges.iter().map(|&e| map.edges[e].length_m).sum();
        let drive_s = edges
            .iter()
            .map(|&e| map.edges[e].length_m / map.edges[e].speed_mps)
            .sum();
        Route {
            nodes,
            edges,
            length_m,
            drive_s,
            cost_s: self.state[to].g,
        }
    }
}

/// The lines of `edges` joined into one (each edge starts where the one before ends, so the
/// shared node is kept once).
pub fn joined_line(map: &RoadMap, edges: &[EdgeIx]) -> Vec<Point2> {
    let mut line: Vec<Point2> = Vec::new();
    for &e in edges {
        let skip = usize::from(!line.is_empty());
        line.extend(map.edges[e].line.iter().skip(skip).copied());
    }
    line
}

fn heading(a: Point2, b: Point2) -> f64 {
    (b.y - a.y).atan2(b.x - a.x)
}

impl Route {
    /// The legs, with the turn at each node.
    pub fn legs(&self, map: &RoadMap) -> Vec<Leg> {
        let mut arrive: Option<f64> = None;
        self.edges
            .iter()
            .map(|&e| {
                let line = &map.edges[e].line;
                let depart = heading(line[0], line[1]);
                let turn_rad = arrive.map_or(0.0, |a| wrap_angle(depart - a));
                arrive = Some(heading(line[line.len() - 2], line[line.len() - 1]));
                Leg {
                    edge: e,
                    turn_rad,
                    rotate: turn_rad.abs() > ROTATE_ABOVE_RAD,
                }
            })
            .collect()
    }

    /// Each leg as the mission the FSM, costmap, planner and tracker already take: the edge's
    /// centre line and width as the corridor, its end node as the goal, its speed limit as the
    /// cruise speed. Ids count up from `first_id`.
    pub fn missions(
        &self,
        map: &RoadMap,
        header: Header,
        first_id: u32,
        loaded: bool,
    ) -> Vec<Mission> {
        self.edges
            .iter()
            .enumerate()
            .map(|(i, &e)| {
                let edge = &map.edges[e];
                let mut centre = FixedVec::new();
                // The map refuses lines longer than a corridor message holds.
                let _ = centre.extend_from_slice(&edge.line);
                Mission {
                    header,
                    id: first_id.wrapping_add(i as u32),
                    corridor: Corridor {
                        centre,
                        width_m: edge.width_m,
                    },
                    goal: map.nodes[edge.to].position,
                    cruise_mps: edge.speed_mps,
                    direction: Direction::Forward,
                    loaded,
                    goal_tolerance_m: 0.0,
                }
            })
            .collect()
    }

    /// The route as GeoJSON: one `LineString` of the whole way, with the nodes' labels, the
    /// edges' labels, length and time in its properties, then a `Point` per node passed.
    pub fn to_geojson(&self, map: &RoadMap) -> geojson::FeatureCollection {
        let coords: Vec<Vec<f64>> = joined_line(map, &self.edges)
            .iter()
            .map(|p| vec![p.x, p.y])
            .collect();
        let mut props = geojson::JsonObject::new();
        let labels = |v: Vec<String>| serde_json::Value::from(v);
        props.insert(
            "nodes".into(),
            labels(self.nodes.iter().map(|&n| map.nodes[n].label()).collect()),
        );
        props.insert(
            "edges".into(),
            labels(self.edges.iter().map(|&e| map.edges[e].label()).collect()),
        );
        props.insert("length_m".into(), self.length_m.into());
        props.insert("drive_s".into(), self.drive_s.into());
        props.insert("cost_s".into(), self.cost_s.into());
        let mut features = vec![geojson::Feature {
            geometry: Some(geojson::Geometry::new(geojson::Value::LineString(coords))),
            properties: Some(props),
            ..Default::default()
        }];
        for &n in &self.nodes {
            let node = &map.nodes[n];
            let mut p = geojson::JsonObject::new();
            p.insert("id".into(), node.id.into());
            p.insert("name".into(), node.label().into());
            features.push(geojson::Feature {
                geometry: Some(geojson::Geometry::new(geojson::Value::Point(vec![
                    node.position.x,
                    node.position.y,
                ]))),
                properties: Some(p),
                ..Default::default()
            });
        }
        geojson::FeatureCollection {
            features,
            ..Default::default()
        }
    }
}

/// The whole route's centre line (every edge's line, joined at the nodes) and its narrowest
/// corridor width; the error says what is wrong, in words.
pub fn route_line(map: &RoadMap, from: &str, to: &str) -> Result<(Vec<Point2>, f64), String> {
    let a = map.find(from).map_err(|e| e.to_string())?;
    let b = map.find(to).map_err(|e| e.to_string())?;
    let route = Router::new()
        .route(map, a, b, |_| false)
        .map_err(|e| format!("{from} → {to}: {e}"))?;
    let width = route
        .edges
        .iter()
        .map(|&e| map.edges[e].width_m)
        .fold(f64::INFINITY, f64::min);
    Ok((joined_line(map, &route.edges), width))
}
