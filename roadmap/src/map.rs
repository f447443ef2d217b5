//! The road-network map (the paper's global level, section 1.1 and Figure 2): a directed graph
//! whose nodes are corridor intersections, stations and holding points and whose edges are the
//! corridors between them, read from GeoJSON.
//!
//! # The file
//!
//! A GeoJSON `FeatureCollection` laid out like a Nav2 route-server graph, so a team with a Nav2
//! route graph can bring it and any GeoJSON viewer draws it. Coordinates are metres in the map
//! frame (`[x, y]`; a third coordinate is ignored). Members this reader does not know (`crs`,
//! `frame`, `operations`, other metadata) are left alone.
//!
//! - **Nodes** are `Point` features whose `properties` hold an integer `id` (unique among nodes)
//!   and optional `metadata`:
//!   - `name`: a unique name to route by (`--from store_a`);
//!   - `station`: `{ "kind": "pick" | "drop", "pose": [x, y, yaw] }`: where the forklift docks to
//!     pick a bin up or set it down (the pose is required; the loaded forklift there, with
//!     [`SIDE_CLEARANCE_M`] all round, must lie inside the station node's corridors);
//!   - `holding`: `true` for a holding point (a forklift may wait there for a corridor);
//!   - `charger`: `true` for a charger.
//! - **Edges** are `LineString` or `MultiLineString` features whose `properties` hold an integer
//!   `id` (unique among edges), `startid` and `endid` (the nodes it joins, in the direction of
//!   travel), Nav2's optional `cost` (extra seconds to traverse) and `metadata`:
//!   - `width` (required): the corridor's width between its walls, m; at least
//!     [`min_corridor_width_m`] — the loaded forklift plus a margin on each side;
//!   - `speed_limit`: m/s (Nav2's key), default [`DEFAULT_SPEED_MPS`];
//!   - `two_way`: `true` when the corridor is also driven from `endid` to `startid` (one
//!     feature for both directions; Nav2 writes one feature per direction, which works too);
//!   - `lanes`: `1` (single lane: two forklifts must never meet in it head-on) or `2`; default
//!     2 when the corridor is wide enough for two loaded forklifts side by side, else 1;
//!   - `door`: the name of a door on the corridor (costs [`DOOR_PENALTY_S`] more to pass).
//!
//!   Where corridors meet at an angle the forklift turns in place, so at such a node the widest
//!   corridor must be at least twice [`turn_radius_m`] wide (2.38 m).
//!
//!   The line runs from the start node to the end node; its ends must lie within
//!   [`SNAP_TOLERANCE_M`] of them (they are snapped onto them). Without `coordinates` (Nav2
//!   allows that) the edge is the straight line between its nodes.
//!
//! Everything wrong is reported at once, each as `file:line:column: what`, and nothing is loaded.

use std::collections::HashMap;
use std::path::Path;

use config::{Diagnostic, Diagnostics, Location, Source, Spanned};
use msgs::{Point2, Pose2};
use serde::Deserialize;

/// The most points an edge's line may have: one fewer than a mission's corridor holds, so that
/// the way out of a station (its pose, then the edge driven backwards) fits in one mission.
pub const MAX_EDGE_POINTS: usize = msgs::MAX_CORRIDOR_POINTS - 1;

/// Default speed limit of an edge without one, m/s.
pub const DEFAULT_SPEED_MPS: f64 = 1.0;
/// Highest speed limit accepted, m/s (an indoor forklift).
pub const MAX_SPEED_MPS: f64 = 3.0;
/// Extra time charged for passing a door, s (it must open).
pub const DOOR_PENALTY_S: f64 = 8.0;
/// How far an edge's line may end from its node, m.
pub const SNAP_TOLERANCE_M: f64 = 0.5;
/// Kept free on each side of the loaded forklift in a corridor, m.
pub const SIDE_CLEARANCE_M: f64 = 0.20;

/// Whether `p` is inside the corridor of centre line `line` and width `width_m`: within half the
/// width of a segment, the ends of the corridor half the width past its end points (as the
/// simulator builds its walls).
fn in_corridor(line: &[Point2], width_m: f64, p: Point2) -> bool {
    let h = width_m / 2.0 + 1e-9;
    line.windows(2).any(|w| {
        let (a, b) = (w[0], w[1]);
        let len = a.dist(b);
        if len <= 0.0 {
            return false;
        }
        let (ux, uy) = ((b.x - a.x) / len, (b.y - a.y) / len);
        let (dx, dy) = (p.x - a.x, p.y - a.y);
        let along = dx * ux + dy * uy;
        let lateral = (dy * ux - dx * uy).abs();
        lateral <= h && along >= -h && along <= len + h
    })
}

/// The narrowest corridor the loaded forklift may be sent through, m: its width plus
/// [`SIDE_CLEARANCE_M`] on each side (0.90 + 2 × 0.20 = 1.30 m).
pub fn min_corridor_width_m() -> f64 {
    forklift::Footprint::LOADED.width_m + 2.0 * SIDE_CLEARANCE_M
}

/// The radius the loaded forklift sweeps turning in place about its control point, m: its
/// farthest corner (the load's rear corners, √(1.10² + 0.45²) ≈ 1.19 m).
pub fn turn_radius_m() -> f64 {
    let f = forklift::Footprint::LOADED;
    f.rear_m.max(f.front_m).hypot(f.width_m / 2.0)
}

/// Index of a node in [`RoadMap::nodes`].
pub type NodeIx = usize;
/// Index of an edge in [`RoadMap::edges`].
pub type EdgeIx = usize;

/// What a station is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StationKind {
    /// Bins are picked up here.
    Pick,
    /// Bins are set down here.
    Drop,
}

/// A station: where to dock, and what for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    /// Pick or drop.
    pub kind: StationKind,
    /// The pose of the control point when docked, map frame.
    pub pose: Pose2,
}

/// A node of the road network.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The id in the file.
    pub id: u64,
    /// Its name, if it has one.
    pub name: Option<String>,
    /// Where it is, map frame, m.
    pub position: Point2,
    /// The station there, if any.
    pub station: Option<Station>,
    /// A forklift may wait here for a corridor.
    pub holding: bool,
    /// A charger.
    pub charger: bool,
}

impl Node {
    /// The name, or the id when it has none.
    pub fn label(&self) -> String {
        self.name.clone().unwrap_or_else(|| self.id.to_string())
    }
}

/// A directed edge: a corridor driven from `from` to `to`.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// The id of the feature in the file (a two-way feature gives two edges with this id).
    pub id: u64,
    /// Whether this is the reverse direction of a `two_way` feature.
    pub reversed: bool,
    /// Start node.
    pub from: NodeIx,
    /// End node.
    pub to: NodeIx,
    /// The centre line from `from` to `to`, its ends on the nodes.
    pub line: Vec<Point2>,
    /// Its length, m.
    pub length_m: f64,
    /// Corridor width, m.
    pub width_m: f64,
    /// Speed limit, m/s.
    pub speed_mps: f64,
    /// Lanes: 1 (no meeting head-on) or 2.
    pub lanes: u8,
    /// The door on it, if any.
    pub door: Option<String>,
    /// Extra time to traverse, s (Nav2's `cost`, plus [`DOOR_PENALTY_S`] for a door).
    pub penalty_s: f64,
    /// The edge of the same corridor in the other direction, if it is driven both ways.
    pub twin: Option<EdgeIx>,
}

/// Appends the corridor `forward` to `edges` and, when it is `two_way`, its reverse right after
/// it (same id, `reversed`, line backwards), the two each other's `twin`.
pub fn push_corridor(edges: &mut Vec<Edge>, forward: Edge, two_way: bool) {
    if !two_way {
        edges.push(forward);
        return;
    }
    let i = edges.len();
    let mut back = forward.clone();
    back.reversed = true;
    back.from = forward.to;
    back.to = forward.from;
    back.line.reverse();
    back.twin = Some(i);
    edges.push(Edge {
        twin: Some(i + 1),
        ..forward
    });
    edges.push(back);
}

impl Edge {
    /// Time to drive it at its speed limit, plus its penalty, s: the routing cost.
    pub fn cost_s(&self) -> f64 {
        self.length_m / self.speed_mps + self.penalty_s
    }

    /// The edge's label as the user knows it: its id, with `'` for the reverse direction.
    pub fn label(&self) -> String {
        if self.reversed {
            format!("{}'", self.id)
        } else {
            self.id.to_string()
        }
    }
}

/// The road network: nodes, directed edges and the edges leaving each node.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadMap {
    /// The nodes, in file order.
    pub nodes: Vec<Node>,
    /// The directed edges, in file order (a two-way feature's reverse edge right after it).
    pub edges: Vec<Edge>,
    /// The edges leaving node `n`: `arcs[first[n]..first[n + 1]]` (compressed rows, so a
    /// search walks contiguous memory).
    first: Vec<u32>,
    arcs: Vec<Arc>,
    out: Vec<EdgeIx>,
    positions: Vec<Point2>,
    by_id: HashMap<u64, NodeIx>,
    by_name: HashMap<String, NodeIx>,
    max_speed_mps: f64,
}

/// An edge as the search sees it: where it leads and what it costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    /// The end node.
    pub to: u32,
    /// The edge.
    pub edge: u32,
    /// [`Edge::cost_s`].
    pub cost_s: f64,
}

/// A node asked for by id or name that the map does not have.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no node `{0}` in the map (give a node's id or its name)")]
pub struct UnknownNode(pub String);

impl RoadMap {
    /// Reads and checks a map file.
    pub fn load(path: impl AsRef<Path>) -> Result<RoadMap, Diagnostics> {
        let src = Source::read(path.as_ref())?;
        Self::from_source(&src)
    }

    /// Checks a map held in memory.
    pub fn from_source(src: &Source) -> Result<RoadMap, Diagnostics> {
        let raw: RawMap = src.parse()?;
        Checker {
            src,
            errors: Vec::new(),
        }
        .check(raw)
    }

    /// Builds a map from checked parts (generated graphs, tests). `edges` must name existing
    /// nodes; their `twin` fields are kept as given.
    pub fn from_parts(nodes: Vec<Node>, edges: Vec<Edge>) -> RoadMap {
        let mut order: Vec<EdgeIx> = (0..edges.len()).collect();
        order.sort_by_key(|&e| edges[e].from);
        let mut first = vec![0u32; nodes.len() + 1];
        for e in &edges {
            first[e.from + 1] += 1;
        }
        for i in 0..nodes.len() {
            first[i + 1] += first[i];
        }
        let arcs = order
            .iter()
            .map(|&e| Arc {
                to: edges[e].to as u32,
                edge: e as u32,
                cost_s: edges[e].cost_s(),
            })
            .collect();
        let positions = nodes.iter().map(|n| n.position).collect();
        let by_id = nodes.iter().enumerate().map(|(i, n)| (n.id, i)).collect();
        let by_name = nodes
            .iter()
            .enumerate()
            .filter_map(|(i, n)| n.name.clone().map(|s| (s, i)))
            .collect();
        let max_speed_mps = edges
            .iter()
            .map(|e| e.speed_mps)
            .fold(DEFAULT_SPEED_MPS, f64::max);
        RoadMap {
            nodes,
            edges,
            first,
            arcs,
            out: order,
            positions,
            by_id,
            by_name,
            max_speed_mps,
        }
    }

    /// The edges leaving `n`.
    pub fn out_edges(&self, n: NodeIx) -> &[EdgeIx] {
        &self.out[self.first[n] as usize..self.first[n + 1] as usize]
    }

    /// The edges leaving `n`, as the search walks them.
    pub fn arcs(&self, n: NodeIx) -> &[Arc] {
        &self.arcs[self.first[n] as usize..self.first[n + 1] as usize]
    }

    /// Every node's position, by index.
    pub fn positions(&self) -> &[Point2] {
        &self.positions
    }

    /// The highest speed limit of the map, m/s (for the A* heuristic).
    pub fn max_speed_mps(&self) -> f64 {
        self.max_speed_mps
    }

    /// The parking places: dead ends (a single neighbour) that are holding points or chargers
    /// and no station, in the map's order.
    pub fn parking_places(&self) -> Vec<NodeIx> {
        (0..self.nodes.len())
            .filter(|&n| {
                let node = &self.nodes[n];
                let mut neighbours: Vec<NodeIx> = self
                    .edges
                    .iter()
                    .filter(|e| e.from == n || e.to == n)
                    .map(|e| if e.from == n { e.to } else { e.from })
                    .collect();
                neighbours.sort_unstable();
                neighbours.dedup();
                neighbours.len() == 1 && node.station.is_none() && (node.holding || node.charger)
            })
            .collect()
    }

    /// The stations of `kind`, in the map's order.
    pub fn stations(&self, kind: StationKind) -> Vec<NodeIx> {
        (0..self.nodes.len())
            .filter(|&n| self.nodes[n].station.is_some_and(|s| s.kind == kind))
            .collect()
    }

    /// The node with this name, or this id.
    pub fn find(&self, key: &str) -> Result<NodeIx, UnknownNode> {
        if let Some(&i) = self.by_name.get(key) {
            return Ok(i);
        }
        key.parse::<u64>()
            .ok()
            .and_then(|id| self.by_id.get(&id).copied())
            .ok_or_else(|| UnknownNode(key.to_string()))
    }

    /// The node with this id.
    pub fn node_by_id(&self, id: u64) -> Option<NodeIx> {
        self.by_id.get(&id).copied()
    }

    /// The edges with this feature id (one, or two for a two-way feature).
    pub fn edges_by_id(&self, id: u64) -> impl Iterator<Item = EdgeIx> + '_ {
        self.edges
            .iter()
            .enumerate()
            .filter(move |(_, e)| e.id == id)
            .map(|(i, _)| i)
    }
}

// ---------------------------------------------------------------------------------------------
// The file, as parsed (every value located).

#[derive(Debug, Deserialize)]
struct RawMap {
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

struct Checker<'a> {
    src: &'a Source,
    errors: Vec<Diagnostic>,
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

    fn check(mut self, raw: RawMap) -> Result<RoadMap, Diagnostics> {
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
