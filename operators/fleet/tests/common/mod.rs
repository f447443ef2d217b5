//! Hand-built road maps for the tests.
#![allow(dead_code)]

use msgs::Point2;
use roadmap::{Edge, Node, RoadMap};

/// A map under construction.
#[derive(Default)]
pub struct Builder {
    pub nodes: Vec<Node>,
    pub edges: Vec<Edge>,
}

impl Builder {
    /// Adds a node; returns its index.
    pub fn node(&mut self, x: f64, y: f64, holding: bool) -> usize {
        let i = self.nodes.len();
        self.nodes.push(Node {
            id: i as u64,
            name: Some(format!("n{i}")),
            position: Point2::new(x, y),
            station: None,
            holding,
            charger: false,
        });
        i
    }

    /// Adds a straight corridor a → b (and b → a when `both`), at `speed` m/s.
    pub fn corridor(&mut self, a: usize, b: usize, lanes: u8, speed: f64, both: bool) {
        let (pa, pb) = (self.nodes[a].position, self.nodes[b].position);
        let id = 1000 + self.edges.len() as u64;
        let fwd = Edge {
            id,
            reversed: false,
            from: a,
            to: b,
            line: vec![pa, pb],
            length_m: pa.dist(pb),
            width_m: if lanes == 1 { 1.6 } else { 3.0 },
            speed_mps: speed,
            lanes,
            door: None,
            penalty_s: 0.0,
            twin: None,
        };
        roadmap::map::push_corridor(&mut self.edges, fwd, both);
    }

    /// The map.
    pub fn build(self) -> RoadMap {
        RoadMap::from_parts(self.nodes, self.edges)
    }
}

/// The edge from `a` to `b`.
pub fn edge(map: &RoadMap, a: usize, b: usize) -> usize {
    map.out_edges(a)
        .iter()
        .copied()
        .find(|&e| map.edges[e].to == b)
        .expect("test map has this edge")
}

/// The grant's passes as the checker's drives.
pub fn drives(g: &fleet::Grant) -> Vec<fleet::Drive> {
    g.passes
        .iter()
        .map(|p| fleet::Drive {
            edge: p.edge,
            enter_s: p.enter_s,
            exit_s: p.exit_s,
        })
        .collect()
}
