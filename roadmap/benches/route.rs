//! Route queries on generated factory graphs (`generate::factory_grid`: a grid of aisles 8 m
//! apart, two-lane main aisles both ways, single-lane cross aisles, some one-way, some closed) of
//! 100, 1 000, 10 000 and 90 000 nodes — the sizes of Nav2's route-server figures (0.0031 ms at
//! 100 nodes, 0.232 ms at 10k, 3.75 ms at 90k) — each query between two random nodes.
//!
//! Beside ours (`Router::route`: A* with the straight-line heuristic, buffers kept between
//! queries; `ours_alt8`: the same with 8 ALT landmarks, computed before timing), the peer: the `pathfinding` crate's `dijkstra` and `astar` on the same graph and the
//! same edge costs (integer microseconds, as it needs `Ord` costs), in the same run.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use roadmap::generate::{SplitMix, factory_grid};
use roadmap::{RoadMap, Router};

fn queries(m: &RoadMap, n: usize, seed: u64) -> Vec<(usize, usize)> {
    let mut rng = SplitMix(seed);
    let mut r = Router::new();
    let mut out = Vec::new();
    // Only pairs with a route, so every query does the whole search.
    while out.len() < n {
        let (a, b) = (rng.below(m.nodes.len()), rng.below(m.nodes.len()));
        if a != b && r.route(m, a, b, |_| false).is_ok() {
            out.push((a, b));
        }
    }
    out
}

fn micros(m: &RoadMap, e: usize) -> u64 {
    (m.edges[e].cost_s() * 1e6).round() as u64
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("route");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for nodes in [100usize, 1_000, 10_000, 90_000] {
        let m = factory_grid(nodes, 42);
        let qs = queries(&m, 64, 7);
        let mut router = Router::new();
        let mut i = 0;
        g.bench_with_input(BenchmarkId::new("ours_astar", nodes), &m, |b, m| {
            b.iter(|| {
                let (a, z) = qs[i % qs.len()];
                i += 1;
                black_box(router.route(m, a, z, |_| false).map(|r| r.cost_s).ok())
            })
        });
        let mut alt = Router::with_landmarks(&m, 8);
        let mut l = 0;
        g.bench_with_input(BenchmarkId::new("ours_alt8", nodes), &m, |b, m| {
            b.iter(|| {
                let (a, z) = qs[l % qs.len()];
                l += 1;
                black_box(alt.route(m, a, z, |_| false).map(|r| r.cost_s).ok())
            })
        });
        let inv_v = 1.0 / m.max_speed_mps();
        let mut j = 0;
        g.bench_with_input(BenchmarkId::new("pathfinding_astar", nodes), &m, |b, m| {
            b.iter(|| {
                let (a, z) = qs[j % qs.len()];
                j += 1;
                let goal = m.nodes[z].position;
                black_box(pathfinding::prelude::astar(
                    &a,
                    |&n| {
                        m.out_edges(n)
                            .iter()
                            .map(move |&e| (m.edges[e].to, micros(m, e)))
                    },
                    |&n| (m.nodes[n].position.dist(goal) * inv_v * 1e6).floor() as u64,
                    |&n| n == z,
                ))
                .map(|(_, c)| c)
            })
        });
        let mut k = 0;
        g.bench_with_input(
            BenchmarkId::new("pathfinding_dijkstra", nodes),
            &m,
            |b, m| {
                b.iter(|| {
                    let (a, z) = qs[k % qs.len()];
                    k += 1;
                    black_box(pathfinding::prelude::dijkstra(
                        &a,
                        |&n| {
                            m.out_edges(n)
                                .iter()
                                .map(move |&e| (m.edges[e].to, micros(m, e)))
                        },
                        |&n| n == z,
                    ))
                    .map(|(_, c)| c)
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
