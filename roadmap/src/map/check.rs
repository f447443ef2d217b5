//! A road-map file (GeoJSON, Nav2 route-graph layout) as parsed, every value located, and its
//! whole-file check: every refusal at its value, all at once.

use std::collections::HashMap;

use config::{Diagnostic, Diagnostics, Location, Source, Spanned};
use msgs::{Point2, Pose2};
use serde::Deserialize;

use super::{
    DEFAULT_SPEED_MPS, DOOR_PENALTY_S, Edge, MAX_EDGE_POINTS, MAX_SPEED_MPS, Node, NodeIx, RoadMap,
    SIDE_CLEARANCE_M, SNAP_TOLERANCE_M, Station, StationKind, in_corridor, min_corridor_width_m,
    push_corridor, turn_radius_m,
};

// ---------------------------------------------------------------------------------------------
// The file, as parsed (every value located).

#[derive(Debug, Deserialize)]
pub(super) struct RawMap {
    #[serde(rename = "type")]
    kind: Spanned<String>,
    features: Option<Spanned<Vec<RawFeature>>>,
}

#[derive(Debug, Deserialize)]
struct RawFeature {
    #[serde(rename = "type")]
    kind: Option<Spanned<String>>,
    geometry: Option<Spanned<RawGeometry>>,
    properties: Option<Spanned<RawProps>>,
}

#[derive(Debug, Deserialize)]
struct RawGeometry {
    #[serde(rename = "type")]
    kind: Spanned<String>,
    coordinates: Option<Spanned<Coordinates>>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum Coordinates {
    Point(Vec<f64>),
    Line(Vec<Vec<f64>>),
    Lines(Vec<Vec<Vec<f64>>>),
}

#[derive(Debug, Deserialize)]
struct RawProps {
    id: Option<Spanned<u64>>,
    startid: Option<Spanned<u64>>,
    endid: Option<Spanned<u64>>,
    cost: Option<Spanned<f64>>,
    metadata: Option<Spanned<RawMeta>>,
}

#[derive(Debug, Deserialize)]
struct RawMeta {
    name: Option<Spanned<String>>,
    width: Option<Spanned<f64>>,
    speed_limit: Option<Spanned<f64>>,
    two_way: Option<Spanned<bool>>,
    lanes: Option<Spanned<u64>>,
    door: Option<Spanned<String>>,
    station: Option<Spanned<RawStation>>,
    holding: Option<Spanned<bool>>,
    charger: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
struct RawStation {
    kind: Option<Spanned<String>>,
    pose: Option<Spanned<Vec<f64>>>,
}

pub(super) struct Checker<'a> {
    pub(super) src: &'a Source,
    pub(super) errors: Vec<Diagnostic>,
}

/// An edge feature after the first pass (its nodes not yet looked up).
struct PendingEdge {
    id: u64,
    at: Location,
    start: Spanned<u64>,
    end: Spanned<u64>,
    line: Option<(Location, Vec<Point2>)>,
    width_m: f64,
    speed_mps: f64,
    two_way: bool,
    lanes: Option<u8>,
    door: Option<String>,
    cost_s: f64,
}

fn point_of(c: &[f64]) -> Option<Point2> {
    match c {
        [x, y] | [x, y, _] if x.is_finite() && y.is_finite() => Some(Point2::new(*x, *y)),
        _ => None,
    }
}

impl Checker<'_> {
    fn err(&mut self, at: Location, msg: impl Into<String>) {
        self.errors.push(self.src.error_at(at, msg));
    }

    pub(super) fn check(mut self, raw: RawMap) -> Result<RoadMap, Diagnostics> {
        if raw.kind.value != "FeatureCollection" {
            self.err(
                raw.kind.referenced,
                format!(
                    "a road map is a GeoJSON `FeatureCollection`, not a `{}`",
                    raw.kind.value
                ),
            );
            return Err(Diagnostics(self.errors));
        }
        let Some(features) = raw.features else {
            return Err(self
                .src
                .error("a road map needs `features`: its nodes and edges")
                .into());
        };
        let mut nodes: Vec<Node> = Vec::new();
        let mut node_at: HashMap<u64, Location> = HashMap::new();
        let mut names: HashMap<String, Location> = HashMap::new();
        let mut pending: Vec<PendingEdge> = Vec::new();
        let mut edge_at: HashMap<u64, Location> = HashMap::new();
        for f in features.value {
            let Some(geometry) = f.geometry else {
                let at = f
                    .kind
                    .as_ref()
                    .map(|k| k.referenced)
                    .unwrap_or(features.referenced);
                self.err(at, "a feature needs a `geometry`: a Point (node) or a LineString / MultiLineString (edge)");
                continue;
            };
            if let Some(k) = &f.kind
                && k.value != "Feature"
            {
                self.err(
                    k.referenced,
                    format!("expected a `Feature`, found a `{}`", k.value),
                );
                continue;
            }
            let Some(props) = f.properties else {
                self.err(
                    geometry.referenced,
                    "a feature needs `properties` (at least its `id`)",
                );
                continue;
            };
            let g = geometry.value;
            match g.kind.value.as_str() {
                "Point" => {
                    if let Some(n) = self.node(&g, props, &mut node_at, &mut names) {
                        nodes.push(n);
                    }
                }
                "LineString" | "MultiLineString" => {
                    if let Some(e) = self.edge(&g, props, &mut edge_at) {
                        pending.push(e);
                    }
                }
                other => self.err(
                    g.kind.referenced,
                    format!("a `{other}` is neither a node (Point) nor an edge (LineString, MultiLineString)"),
                ),
            }
        }
        let by_id: HashMap<u64, NodeIx> =
            nodes.iter().enumerate().map(|(i, n)| (n.id, i)).collect();
        let mut edges: Vec<Edge> = Vec::new();
        let min_width = min_corridor_width_m();
        for p in pending {
            let from = by_id.get(&p.start.value).copied();
            let to = by_id.get(&p.end.value).copied();
            if from.is_none() {
                self.err(
                    p.start.referenced,
                    format!("edge {}: `startid` {} names no node", p.id, p.start.value),
                );
            }
            if to.is_none() {
                self.err(
                    p.end.referenced,
                    format!("edge {}: `endid` {} names no node", p.id, p.end.value),
                );
            }
            let (Some(from), Some(to)) = (from, to) else {
                continue;
            };
            if from == to {
                self.err(
                    p.end.referenced,
                    format!("edge {} starts and ends at node {}", p.id, p.start.value),
                );
                continue;
            }
            let (a, b) = (nodes[from].position, nodes[to].position);
            let line = match p.line {
                None => vec![a, b],
                Some((at, pts)) => {
                    let (first, last) = (pts[0], pts[pts.len() - 1]);
                    let (d0, d1) = (first.dist(a), last.dist(b));
                    if d0 > SNAP_TOLERANCE_M || d1 > SNAP_TOLERANCE_M {
                        self.err(
                            at,
                            format!(
                                "edge {}: its line must run from node {} to node {} (it starts {d0:.2} m from the one and ends {d1:.2} m from the other; at most {SNAP_TOLERANCE_M} m)",
                                p.id, p.start.value, p.end.value
                            ),
                        );
                        continue;
                    }
                    let mut line = Vec::with_capacity(pts.len());
                    line.push(a);
                    line.extend(pts[1..pts.len() - 1].iter().copied());
                    line.push(b);
                    line.dedup_by(|x, y| x.dist(*y) < 1e-9);
                    if line.len() < 2 {
                        line = vec![a, b];
                    }
                    line
                }
            };
            if line.len() > MAX_EDGE_POINTS {
                self.err(
                    p.at,
                    format!(
                        "edge {}: at most {} points in a corridor's line, it has {}",
                        p.id,
                        MAX_EDGE_POINTS,
                        line.len()
                    ),
                );
                continue;
            }
            let length_m: f64 = line.windows(2).map(|w| w[0].dist(w[1])).sum();
            let lanes = p
                .lanes
                .unwrap_or(if p.width_m >= 2.0 * min_width { 2 } else { 1 });
            let penalty_s = p.cost_s
                + if p.door.is_some() {
                    DOOR_PENALTY_S
                } else {
                    0.0
                };
            let forward = Edge {
                id: p.id,
                reversed: false,
                from,
                to,
                line,
                length_m,
                width_m: p.width_m,
                speed_mps: p.speed_mps,
                lanes,
                door: p.door,
                penalty_s,
                twin: None,
            };
            push_corridor(&mut edges, forward, p.two_way);
        }
        // Nav2 style: the two directions as two features over the same nodes are twins too.
        let n = edges.len();
        for i in 0..n {
            if edges[i].twin.is_some() {
                continue;
            }
            let (f, t) = (edges[i].from, edges[i].to);
            if let Some(j) = (0..n).find(|&j| {
                j != i && edges[j].twin.is_none() && edges[j].from == t && edges[j].to == f
            }) {
                edges[i].twin = Some(j);
                edges[j].twin = Some(i);
            }
        }
        // Where a route turns at a node the forklift turns in place: the widest corridor there
        // must hold the circle it sweeps.
        let radius = turn_radius_m();
        for (n, node) in nodes.iter().enumerate() {
            let widest = edges
                .iter()
                .filter(|e| e.from == n || e.to == n)
                .map(|e| e.width_m)
                .fold(0.0, f64::max);
            if widest / 2.0 >= radius {
                continue;
            }
            let heading = |a: Point2, b: Point2| (b.y - a.y).atan2(b.x - a.x);
            let turns = edges
                .iter()
                .enumerate()
                .filter(|(_, e)| e.to == n)
                .any(|(i, ein)| {
                    let l = &ein.line;
                    let arrive = heading(l[l.len() - 2], l[l.len() - 1]);
                    edges.iter().enumerate().any(|(j, eout)| {
                        eout.from == n
                            && ein.twin != Some(j)
                            && j != i
                            && msgs::wrap_angle(heading(eout.line[0], eout.line[1]) - arrive).abs()
                                > crate::route::ROTATE_ABOVE_RAD
                    })
                });
            if turns && let Some(&at) = node_at.get(&node.id) {
                self.err(
                    at,
                    format!(
                        "node {}: corridors turn here, and the loaded forklift turning in place needs a corridor {:.2} m wide through the node (it sweeps {radius:.2} m); the widest here is {widest:.2} m",
                        node.id,
                        2.0 * radius
                    ),
                );
            }
        }
        // A station's pose must hold the loaded forklift inside its corridors, with the side
        // clearance all round (the corridor ends half its width past its end node).
        let f = forklift::Footprint::LOADED;
        let c = SIDE_CLEARANCE_M;
        for (n, node) in nodes.iter().enumerate() {
            let Some(st) = node.station else {
                continue;
            };
            if !edges.iter().any(|e| e.from == n || e.to == n) {
                // No corridor reaches it (an edge that names it was refused): nothing to check.
                continue;
            }
            let (sin, cos) = st.pose.yaw.sin_cos();
            let hw = f.width_m / 2.0 + c;
            let corners = [
                (f.front_m + c, hw),
                (f.front_m + c, -hw),
                (-(f.rear_m + c), hw),
                (-(f.rear_m + c), -hw),
            ]
            .map(|(x, y)| {
                Point2::new(st.pose.x + x * cos - y * sin, st.pose.y + x * sin + y * cos)
            });
            let inside = |p: Point2| {
                edges
                    .iter()
                    .filter(|e| e.from == n || e.to == n)
                    .any(|e| in_corridor(&e.line, e.width_m, p))
            };
            if let Some(p) = corners.iter().find(|&&p| !inside(p))
                && let Some(&at) = node_at.get(&node.id)
            {
                self.err(
                    at,
                    format!(
                        "node {}: at the station's pose the loaded forklift, with {c:.2} m all round, leaves its corridors (at ({:.2}, {:.2})): move the pose into the corridor",
                        node.id, p.x, p.y
                    ),
                );
            }
        }
        if !self.errors.is_empty() {
            return Err(Diagnostics(self.errors));
        }
        if nodes.is_empty() {
            return Err(self
                .src
                .error("the map has no nodes (Point features)")
                .into());
        }
        Ok(RoadMap::from_parts(nodes, edges))
    }

    fn node(
        &mut self,
        g: &RawGeometry,
        props: Spanned<RawProps>,
        node_at: &mut HashMap<u64, Location>,
        names: &mut HashMap<String, Location>,
    ) -> Option<Node> {
        let p = props.value;
        let Some(id) = p.id else {
            self.err(
                props.referenced,
                "a node needs an integer `id` in its properties",
            );
            return None;
        };
        let position = match &g.coordinates {
            Some(c) => {
                match &c.value {
                    Coordinates::Point(v) => {
                        match point_of(v) {
                            Some(pt) => pt,
                            None => {
                                self.err(c.referenced, format!("node {}: a Point's coordinates are [x, y] in metres, finite", id.value));
                                return None;
                            }
                        }
                    }
                    _ => {
                        self.err(
                            c.referenced,
                            format!("node {}: a Point's coordinates are one [x, y]", id.value),
                        );
                        return None;
                    }
                }
            }
            None => {
                self.err(
                    g.kind.referenced,
                    format!("node {}: a Point needs `coordinates`", id.value),
                );
                return None;
            }
        };
        if let Some(prev) = node_at.insert(id.value, id.referenced) {
            self.err(
                id.referenced,
                format!(
                    "node id {} is used twice (first at line {})",
                    id.value,
                    prev.line()
                ),
            );
            return None;
        }
        let mut node = Node {
            id: id.value,
            name: None,
            position,
            station: None,
            holding: false,
            charger: false,
        };
        let Some(meta) = p.metadata else {
            return Some(node);
        };
        let m = meta.value;
        for (key, v) in [
            ("width", m.width.is_some()),
            ("speed_limit", m.speed_limit.is_some()),
            ("two_way", m.two_way.is_some()),
            ("lanes", m.lanes.is_some()),
            ("door", m.door.is_some()),
        ] {
            if v {
                self.err(
                    meta.referenced,
                    format!(
                        "node {}: `{key}` belongs to an edge's metadata, not a node's",
                        id.value
                    ),
                );
            }
        }
        if let Some(name) = m.name {
            if let Some(prev) = names.insert(name.value.clone(), name.referenced) {
                self.err(
                    name.referenced,
                    format!(
                        "node name `{}` is used twice (first at line {})",
                        name.value,
                        prev.line()
                    ),
                );
            }
            node.name = Some(name.value);
        }
        node.holding = m.holding.is_some_and(|h| h.value);
        node.charger = m.charger.is_some_and(|c| c.value);
        if let Some(st) = m.station {
            let kind = match st.value.kind.as_ref().map(|k| k.value.as_str()) {
                Some("pick") => Some(StationKind::Pick),
                Some("drop") => Some(StationKind::Drop),
                Some(other) => {
                    let at = st
                        .value
                        .kind
                        .as_ref()
                        .map_or(st.referenced, |k| k.referenced);
                    self.err(
                        at,
                        format!(
                            "node {}: a station's `kind` is `pick` or `drop`, not `{other}`",
                            id.value
                        ),
                    );
                    None
                }
                None => {
                    self.err(
                        st.referenced,
                        format!(
                            "node {}: a station needs a `kind`: `pick` or `drop`",
                            id.value
                        ),
                    );
                    None
                }
            };
            let pose = match &st.value.pose {
                None => {
                    self.err(
                        st.referenced,
                        format!(
                            "node {}: a station needs the `pose` to dock at: [x, y, yaw]",
                            id.value
                        ),
                    );
                    None
                }
                Some(p) => {
                    match p.value[..] {
                        [x, y, yaw] if x.is_finite() && y.is_finite() && yaw.is_finite() => {
                            Some(Pose2 { x, y, yaw })
                        }
                        _ => {
                            self.err(p.referenced, format!("node {}: a station's `pose` is [x, y, yaw] (m, m, rad), finite", id.value));
                            None
                        }
                    }
                }
            };
            if let (Some(kind), Some(pose)) = (kind, pose) {
                node.station = Some(Station { kind, pose });
            }
        }
        Some(node)
    }

    fn edge(
        &mut self,
        g: &RawGeometry,
        props: Spanned<RawProps>,
        edge_at: &mut HashMap<u64, Location>,
    ) -> Option<PendingEdge> {
        let p = props.value;
        let Some(id) = p.id else {
            self.err(
                props.referenced,
                "an edge needs an integer `id` in its properties",
            );
            return None;
        };
        let (Some(start), Some(end)) = (p.startid, p.endid) else {
            self.err(
                props.referenced,
                format!(
                    "edge {}: an edge needs `startid` and `endid`, the nodes it joins",
                    id.value
                ),
            );
            return None;
        };
        if let Some(prev) = edge_at.insert(id.value, id.referenced) {
            self.err(
                id.referenced,
                format!(
                    "edge id {} is used twice (first at line {})",
                    id.value,
                    prev.line()
                ),
            );
            return None;
        }
        let line = match &g.coordinates {
            None => None,
            Some(c) => {
                let pts: Option<Vec<Point2>> = match (&c.value, g.kind.value.as_str()) {
                    (Coordinates::Line(l), "LineString") => l.iter().map(|v| point_of(v)).collect(),
                    (Coordinates::Lines(ls), "MultiLineString") => {
                        ls.iter().flatten().map(|v| point_of(v)).collect()
                    }
                    (Coordinates::Point(v), _) if v.is_empty() => Some(Vec::new()),
                    _ => None,
                };
                match pts {
                    Some(pts) if pts.len() >= 2 => Some((c.referenced, pts)),
                    Some(pts) if pts.is_empty() => None,
                    _ => {
                        self.err(c.referenced, format!("edge {}: a {}'s coordinates are [[x, y], …] with at least two finite points", id.value, g.kind.value));
                        return None;
                    }
                }
            }
        };
        let Some(meta) = p.metadata else {
            self.err(
                props.referenced,
                format!(
                    "edge {}: needs `metadata` with the corridor's `width` (m)",
                    id.value
                ),
            );
            return None;
        };
        let m = meta.value;
        let min_width = min_corridor_width_m();
        let width_m = match m.width {
            None => {
                self.err(
                    meta.referenced,
                    format!("edge {}: the corridor's `width` (m) is missing", id.value),
                );
                return None;
            }
            Some(w) if !(w.value.is_finite() && w.value > 0.0) => {
                self.err(
                    w.referenced,
                    format!(
                        "edge {}: `width` must be a positive number of metres",
                        id.value
                    ),
                );
                return None;
            }
            Some(w) if w.value < min_width - 1e-9 => {
                self.err(
                    w.referenced,
                    format!(
                        "edge {}: a corridor {:.2} m wide is narrower than the loaded forklift needs ({min_width:.2} m: {:.2} m wide and {SIDE_CLEARANCE_M:.2} m each side)",
                        id.value, w.value, forklift::Footprint::LOADED.width_m
                    ),
                );
                return None;
            }
            Some(w) => w.value,
        };
        let speed_mps = match m.speed_limit {
            None => DEFAULT_SPEED_MPS,
            Some(s) if s.value.is_finite() && s.value > 0.0 && s.value <= MAX_SPEED_MPS => s.value,
            Some(s) => {
                self.err(
                    s.referenced,
                    format!(
                        "edge {}: `speed_limit` must be in (0, {MAX_SPEED_MPS}] m/s",
                        id.value
                    ),
                );
                return None;
            }
        };
        let lanes = match m.lanes {
            None => None,
            Some(l) if l.value == 1 || l.value == 2 => Some(l.value as u8),
            Some(l) => {
                self.err(
                    l.referenced,
                    format!("edge {}: `lanes` is 1 or 2", id.value),
                );
                return None;
            }
        };
        if lanes == Some(2) && width_m < 2.0 * min_width - 1e-9 {
            self.err(
                meta.referenced,
                format!(
                    "edge {}: two lanes need {:.2} m, the corridor is {width_m:.2} m wide",
                    id.value,
                    2.0 * min_width
                ),
            );
            return None;
        }
        let cost_s = match p.cost {
            None => 0.0,
            Some(c) if c.value.is_finite() && c.value >= 0.0 => c.value,
            Some(c) => {
                self.err(
                    c.referenced,
                    format!("edge {}: `cost` (extra seconds) must be ≥ 0", id.value),
                );
                return None;
            }
        };
        for (key, v) in [
            ("station", m.station.is_some()),
            ("holding", m.holding.is_some()),
            ("charger", m.charger.is_some()),
        ] {
            if v {
                self.err(
                    meta.referenced,
                    format!(
                        "edge {}: `{key}` belongs to a node's metadata, not an edge's",
                        id.value
                    ),
                );
            }
        }
        Some(PendingEdge {
            id: id.value,
            at: id.referenced,
            start,
            end,
            line,
            width_m,
            speed_mps,
            two_way: m.two_way.is_some_and(|t| t.value),
            lanes,
            door: m.door.map(|d| d.value),
            cost_s,
        })
    }
}
