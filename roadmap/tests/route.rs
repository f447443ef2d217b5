//! Routes against brute force: on small random graphs, every simple path is enumerated and the
//! cheapest (avoiding the blocked edges) must cost what the router's route costs.

use msgs::Point2;
use roadmap::generate::SplitMix;
use roadmap::{Edge, Node, RoadMap, RouteError, Router};

fn random_graph(rng: &mut SplitMix, n: usize, p_edge: f64) -> RoadMap {
    let nodes: Vec<Node> = (0..n)
        .map(|i| Node {
            id: i as u64,
            name: None,
            position: Point2::new(rng.unit() * 50.0, rng.unit() * 50.0),
            station: None,
            holding: false,
            charger: false,
        })
        .collect();
    let mut edges = Vec::new();
    for a in 0..n {
        for b in 0..n {
            if a == b || rng.unit() >= p_edge {
                continue;
            }
            let (pa, pb) = (nodes[a].position, nodes[b].position);
            // Some lines bend (longer than the straight line), so length is not distance.
            let bend = Point2::new(
                0.5 * (pa.x + pb.x) + (rng.unit() - 0.5) * 10.0,
                0.5 * (pa.y + pb.y) + (rng.unit() - 0.5) * 10.0,
            );
            let line = vec![pa, bend, pb];
            let length_m = pa.dist(bend) + bend.dist(pb);
            edges.push(Edge {
                id: edges.len() as u64,
                reversed: false,
                from: a,
                to: b,
                line,
                length_m,
                width_m: 2.0,
                speed_mps: [0.5, 1.0, 1.5][rng.below(3)],
                lanes: 1,
                door: None,
                penalty_s: if rng.unit() < 0.2 { 8.0 } else { 0.0 },
                twin: None,
            });
        }
    }
    RoadMap::from_parts(nodes, edges)
}

/// The cheapest cost over every simple path from `a` to `b`, by depth-first enumeration.
fn brute(m: &RoadMap, a: usize, b: usize, blocked: &[bool]) -> Option<f64> {
    fn go(
        m: &RoadMap,
        at: usize,
        b: usize,
        blocked: &[bool],
        on: &mut Vec<bool>,
        cost: f64,
        best: &mut Option<f64>,
    ) {
        if at == b {
            *best = Some(best.map_or(cost, |x: f64| x.min(cost)));
            return;
        }
        for &e in m.out_edges(at) {
            let to = m.edges[e].to;
            if blocked[e] || on[to] {
                continue;
            }
            on[to] = true;
            go(m, to, b, blocked, on, cost + m.edges[e].cost_s(), best);
            on[to] = false;
        }
    }
    let mut on = vec![false; m.nodes.len()];
    on[a] = true;
    let mut best = None;
    go(m, a, b, blocked, &mut on, 0.0, &mut best);
    best
}

#[test]
fn routes_cost_what_the_cheapest_simple_path_costs() {
    let mut rng = SplitMix(7);
    let mut router = Router::new();
    let (mut found, mut none) = (0, 0);
    for trial in 0..400 {
        let n = 2 + rng.below(7);
        let m = random_graph(&mut rng, n, 0.35);
        let blocked: Vec<bool> = (0..m.edges.len()).map(|_| rng.unit() < 0.15).collect();
        let (a, b) = (rng.below(n), rng.below(n));
        if a == b {
            assert_eq!(router.route(&m, a, b, |_| false), Err(RouteError::SameNode));
            continue;
        }
        let got = router.route(&m, a, b, |e| blocked[e]);
        // With landmarks (on the unblocked map, as the bounds must hold whatever is closed):
        // the same cost.
        let mut alt = Router::with_landmarks(&m, 1 + rng.below(3));
        match (&got, alt.route(&m, a, b, |e| blocked[e])) {
            (Ok(x), Ok(y)) => assert!((x.cost_s - y.cost_s).abs() < 1e-9, "trial {trial}: ALT"),
            (Err(x), Err(y)) => assert_eq!(*x, y),
            (x, y) => panic!("trial {trial}: {x:?} vs ALT {y:?}"),
        }
        match (brute(&m, a, b, &blocked), got) {
            (None, Err(RouteError::Unreachable)) => none += 1,
            (Some(want), Ok(r)) => {
                found += 1;
                assert!(
                    (r.cost_s - want).abs() < 1e-9,
                    "trial {trial}: {} vs {want}",
                    r.cost_s
                );
                // The route is a chain of unblocked edges from a to b whose costs add up.
                assert_eq!(r.nodes.first(), Some(&a));
                assert_eq!(r.nodes.last(), Some(&b));
                let mut sum = 0.0;
                for (i, &e) in r.edges.iter().enumerate() {
                    assert!(!blocked[e], "trial {trial}: used a blocked edge");
                    assert_eq!(
                        (m.edges[e].from, m.edges[e].to),
                        (r.nodes[i], r.nodes[i + 1])
                    );
                    sum += m.edges[e].cost_s();
                }
                assert!((sum - r.cost_s).abs() < 1e-9);
            }
            (want, got) => panic!("trial {trial}: brute force {want:?}, router {got:?}"),
        }
    }
    // Both outcomes were exercised.
    assert!(found > 100 && none > 20, "found {found}, none {none}");
}

#[test]
fn generated_factories_are_grids_with_holding_points_and_one_way_aisles() {
    let m = roadmap::generate::factory_grid(100, 1);
    assert_eq!(m.nodes.len(), 100);
    assert!(m.edges.iter().any(|e| e.twin.is_none()), "no one-way aisle");
    assert!(m.nodes.iter().filter(|n| n.holding).count() == 20);
    // The same seed, the same map.
    assert_eq!(m, roadmap::generate::factory_grid(100, 1));
    // Main aisles join every column: corner to corner is reachable.
    let mut r = Router::new();
    assert!(r.route(&m, 0, 99, |_| false).is_ok());
}

#[test]
fn landmarks_find_the_same_routes_expanding_fewer_nodes() {
    let m = roadmap::generate::factory_grid(10_000, 3);
    let mut plain = Router::new();
    let mut alt = Router::with_landmarks(&m, 8);
    let mut rng = SplitMix(11);
    let (mut e_plain, mut e_alt, mut n) = (0usize, 0usize, 0);
    while n < 50 {
        let (a, b) = (rng.below(m.nodes.len()), rng.below(m.nodes.len()));
        let (x, y) = (
            plain.route(&m, a, b, |_| false),
            alt.route(&m, a, b, |_| false),
        );
        match (x, y) {
            (Ok(x), Ok(y)) => {
                assert!(
                    (x.cost_s - y.cost_s).abs() < 1e-6,
                    "{a} → {b}: {} vs {}",
                    x.cost_s,
                    y.cost_s
                );
                e_plain += plain.expanded();
                e_alt += alt.expanded();
                n += 1;
            }
            (Err(x), Err(y)) => assert_eq!(x, y),
            (x, y) => panic!("{a} → {b}: {x:?} vs {y:?}"),
        }
    }
    assert!(
        e_alt * 3 < e_plain,
        "ALT expanded {e_alt}, plain A* {e_plain}"
    );
}
