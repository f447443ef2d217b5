//! Generated factory road networks, for benchmarks and tests: a grid of aisles.

use msgs::Point2;

use crate::map::{Edge, Node, RoadMap};

/// SplitMix64: a small, seeded, dependency-free generator (the graphs only need variety).
#[derive(Debug, Clone)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize % n.max(1)
    }
}

/// A factory floor of about `nodes` intersections: a grid of `cols × rows` nodes 8 m apart.
/// Rows are main aisles (two lanes, 3.0 m wide, 1.5 m/s, both ways); columns are cross aisles
/// (one lane, 1.6 m wide, 1.0 m/s), one in six one-way, one in twenty closed (missing). Every
/// node on the outer rows is a holding point; one node in ten is a station (pick or drop,
/// alternately). The same `seed` gives the same map.
pub fn factory_grid(nodes: usize, seed: u64) -> RoadMap {
    let cols = ((nodes as f64).sqrt().round() as usize).max(2);
    let rows = nodes.div_ceil(cols).max(2);
    let spacing = 8.0;
    let mut rng = SplitMix(seed);
    let mut ns = Vec::with_capacity(cols * rows);
    for r in 0..rows {
        for c in 0..cols {
            let i = r * cols + c;
            let position = Point2::new(c as f64 * spacing, r as f64 * spacing);
            let station = (i % 10 == 5).then_some(crate::map::Station {
                kind: if (i / 10).is_multiple_of(2) {
                    crate::map::StationKind::Pick
                } else {
                    crate::map::StationKind::Drop
                },
                pose: msgs::Pose2 {
                    x: position.x,
                    y: position.y,
                    yaw: 0.0,
                },
            });
            ns.push(Node {
                id: i as u64,
                name: None,
                position,
                station,
                holding: r == 0 || r == rows - 1,
                charger: i == 0,
            });
        }
    }
    let mut edges: Vec<Edge> = Vec::new();
    let mut next_id = (cols * rows) as u64;
    let mut add = |edges: &mut Vec<Edge>,
                   a: usize,
                   b: usize,
                   width: f64,
                   speed: f64,
                   lanes: u8,
                   both: bool| {
        let (pa, pb) = (ns[a].position, ns[b].position);
        let e = Edge {
            id: next_id,
            reversed: false,
            from: a,
            to: b,
            line: vec![pa, pb],
            length_m: pa.dist(pb),
            width_m: width,
            speed_mps: speed,
            lanes,
            door: None,
            penalty_s: 0.0,
            twin: None,
        };
        next_id += 1;
        crate::map::push_corridor(edges, e, both);
    };
    for r in 0..rows {
        for c in 0..cols {
            let i = r * cols + c;
            if c + 1 < cols {
                add(&mut edges, i, i + 1, 3.0, 1.5, 2, true);
            }
            if r + 1 < rows {
                let roll = rng.unit();
                if roll < 0.05 {
                    continue; // closed
                }
                let one_way = roll < 0.05 + 1.0 / 6.0;
                let up = rng.unit() < 0.5;
                let (a, b) = if up { (i, i + cols) } else { (i + cols, i) };
                add(&mut edges, a, b, 1.6, 1.0, 1, !one_way);
            }
        }
    }
    RoadMap::from_parts(ns, edges)
}
