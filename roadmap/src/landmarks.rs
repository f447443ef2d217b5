//! ALT landmarks (A*, Landmarks, Triangle inequality; Goldberg and Harrelson, 2005): exact
//! travel costs from and to a few nodes on the map's edge, computed once, give a lower bound on
//! the cost between any two nodes much tighter than the straight line at the top speed. With
//! them A* expands a fraction of the nodes and still finds the cheapest route.
//!
//! For a landmark `L`, by the triangle inequality `d(v, t) ≥ d(L, t) − d(L, v)` and
//! `d(v, t) ≥ d(v, L) − d(t, L)`; the heuristic is the largest of these bounds over the
//! landmarks (and the straight-line bound). Each bound is a consistent potential, and so is their
//! maximum, so the first time A* settles a node it has its cheapest cost. Closing edges only makes
//! routes dearer, so the bounds stay valid with edges blocked.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::map::{NodeIx, RoadMap};

/// Precomputed costs from and to each landmark, node-major (`2k` values per node: from
/// landmark 0..k, then to landmark 0..k), `f64::INFINITY` where there is no way.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    k: usize,
    nodes: usize,
    table: Vec<f64>,
    picked: Vec<NodeIx>,
}

#[derive(Clone, Copy)]
struct Item(f64, u32);
impl PartialEq for Item {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Dijkstra from `src` over `adj` (`first`/`arcs` compressed rows of `(to, cost)`).
fn dijkstra(first: &[u32], arcs: &[(u32, f64)], src: usize, dist: &mut [f64]) {
    dist.fill(f64::INFINITY);
    dist[src] = 0.0;
    let mut heap = BinaryHeap::new();
    heap.push(Item(0.0, src as u32));
    while let Some(Item(d, v)) = heap.pop() {
        let v = v as usize;
        if d > dist[v] {
            continue;
        }
        for &(w, c) in &arcs[first[v] as usize..first[v + 1] as usize] {
            let dw = d + c;
            if dw < dist[w as usize] {
                dist[w as usize] = dw;
                heap.push(Item(dw, w));
            }
        }
    }
}

fn rows(
    n: usize,
    pairs: impl Iterator<Item = (usize, usize, f64)> + Clone,
) -> (Vec<u32>, Vec<(u32, f64)>) {
    let mut first = vec![0u32; n + 1];
    for (a, _, _) in pairs.clone() {
        first[a + 1] += 1;
    }
    for i in 0..n {
        first[i + 1] += first[i];
    }
    let mut fill = first.clone();
    let mut arcs = vec![(0u32, 0.0f64); first[n] as usize];
    for (a, b, c) in pairs {
        arcs[fill[a] as usize] = (b as u32, c);
        fill[a] += 1;
    }
    (first, arcs)
}

impl Landmarks {
    /// `k` landmarks (at most the map's node count), chosen far apart: the node farthest from
    /// the map's centre, then each time the node farthest (straight line) from those already
    /// chosen. Costs `2k` Dijkstra runs over the whole map.
    pub fn new(map: &RoadMap, k: usize) -> Landmarks {
        let n = map.nodes.len();
        let k = k.min(n);
        let pos = map.positions();
        let mut picked: Vec<NodeIx> = Vec::with_capacity(k);
        if n > 0 && k > 0 {
            let (sx, sy) = pos.iter().fold((0.0, 0.0), |(x, y), p| (x + p.x, y + p.y));
            let centre = msgs::Point2::new(sx / n as f64, sy / n as f64);
            let far = |from: &dyn Fn(usize) -> f64| {
                (0..n)
                    .max_by(|&a, &b| from(a).total_cmp(&from(b)))
                    .unwrap_or(0)
            };
            picked.push(far(&|v| pos[v].dist(centre)));
            while picked.len() < k {
                let next = far(&|v| {
                    picked
                        .iter()
                        .map(|&l| pos[v].dist(pos[l]))
                        .fold(f64::INFINITY, f64::min)
                });
                if picked.contains(&next) {
                    break;
                }
                picked.push(next);
            }
        }
        let k = picked.len();
        let fwd = rows(n, map.edges.iter().map(|e| (e.from, e.to, e.cost_s())));
        let bwd = rows(n, map.edges.iter().map(|e| (e.to, e.from, e.cost_s())));
        let mut table = vec![f64::INFINITY; n * 2 * k];
        let mut dist = vec![0.0; n];
        for (j, &l) in picked.iter().enumerate() {
            dijkstra(&fwd.0, &fwd.1, l, &mut dist);
            for v in 0..n {
                table[v * 2 * k + j] = dist[v];
            }
            dijkstra(&bwd.0, &bwd.1, l, &mut dist);
            for v in 0..n {
                table[v * 2 * k + k + j] = dist[v];
            }
        }
        Landmarks {
            k,
            nodes: n,
            table,
            picked,
        }
    }

    /// The landmarks chosen.
    pub fn picked(&self) -> &[NodeIx] {
        &self.picked
    }

    /// Whether these landmarks were computed for a map of `nodes` nodes.
    pub fn fits(&self, nodes: usize) -> bool {
        self.nodes == nodes
    }

    /// The row of goal `t`, to pass to [`Landmarks::bound`].
    pub fn row(&self, t: NodeIx) -> &[f64] {
        &self.table[t * 2 * self.k..(t + 1) * 2 * self.k]
    }

    /// A lower bound on the cost from `v` to the goal whose row is `goal`, s.
    #[inline]
    pub fn bound(&self, v: NodeIx, goal: &[f64]) -> f64 {
        let k = self.k;
        let r = &self.table[v * 2 * k..(v + 1) * 2 * k];
        let mut h = 0.0f64;
        for j in 0..k {
            // From the landmark: d(L, t) − d(L, v); to it: d(v, L) − d(t, L).
            let a = goal[j] - r[j];
            let b = r[k + j] - goal[k + j];
            if a.is_finite() {
                h = h.max(a);
            }
            if b.is_finite() {
                h = h.max(b);
            }
        }
        h
    }
}
