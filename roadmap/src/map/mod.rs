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

use config::{Diagnostics, Source};
use msgs::{Point2, Pose2};

mod check;

use check::{Checker, RawMap};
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
