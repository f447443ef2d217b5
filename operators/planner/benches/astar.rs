//! A* on the paper's corridor layouts: our planner against the `pathfinding` crate's `astar` and
//! `dijkstra`, on the same graph and cost model ([`SearchSpace`]: same cells, moves, step costs,
//! threshold and goal region; pathfinding's `astar` gets the same eq. (2) heuristic).
//!
//! Grids (0.05 m cells; obstacle coordinates in `tests/common/mod.rs`, `layouts()`):
//! - `corridor`: 20 m × 3 m, 400 × 60 cells, start (0.5, 0), goal (19.5, 0);
//! - `window`: the 10 m × 10 m local window (200 × 200 cells) from (3, −5), start (3.5, 0), the
//!   same goal (outside: clipped to x = 12.975 m).
//!
//! Layouts: `right` one obstacle x 8–9 m against the right wall (to y = −0.4 m); `chicane` right
//! x 6–7 m and left x 11–12 m (from y = +0.4 m); `2x_right` right x 6–7 m and x 10–11 m.
//!
//! `ours` is the whole `Planner::plan` (search, path, smoothing); the pathfinding runs are the
//! search and its path only. Expansions (successor generations) are printed before timing.

#[path = "../tests/common/mod.rs"]
mod common;

use std::cell::Cell;
use std::hint::black_box;

use common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use msgs::{CostGrid, Point2};
use planner::{CellIndex, Heuristic, PlanRequest, Planner, PlannerParams, SearchSpace};

fn successors(
    space: &SearchSpace<'_>,
    n: CellIndex,
    count: &Cell<u32>,
) -> impl Iterator<Item = (CellIndex, u32)> {
    count.set(count.get() + 1);
    let mut buf = [(CellIndex(0), 0u32); 8];
    let k = space.successors(n, &mut buf);
    buf.into_iter().take(k)
}

fn pf_astar(space: &SearchSpace<'_>, count: &Cell<u32>) -> Option<(Vec<CellIndex>, u32)> {
    pathfinding::prelude::astar(
        &space.start(),
        |&n| successors(space, n, count),
        |&n| space.heuristic(n),
        |&n| space.is_goal(n),
    )
}

fn pf_dijkstra(space: &SearchSpace<'_>, count: &Cell<u32>) -> Option<(Vec<CellIndex>, u32)> {
    pathfinding::prelude::dijkstra(
        &space.start(),
        |&n| successors(space, n, count),
        |&n| space.is_goal(n),
    )
}

fn scenarios() -> Vec<(String, Box<CostGrid>, Point2)> {
    let mut out = Vec::new();
    for (name, obstacles) in layouts() {
        out.push((format!("corridor/{name}"), corridor(&obstacles), START));
        out.push((format!("window/{name}"), window(&obstacles), WINDOW_START));
    }
    out
}

fn bench(c: &mut Criterion) {
    let paper = PlannerParams::default();
    let dijkstra = PlannerParams {
        heuristic: Heuristic::Dijkstra,
        ..paper
    };
    let mut ours = Planner::new(paper).unwrap();
    let mut ours_dijkstra = Planner::new(dijkstra).unwrap();
    println!(
        "{:<20} {:>12} {:>12} {:>12} {:>12} {:>10} {:>10}",
        "scenario", "ours", "ours_dijk", "pf_astar", "pf_dijk", "cost_ours", "cost_pf_a"
    );
    for (name, grid, start) in scenarios() {
        let request = PlanRequest {
            start,
            goal: GOAL,
            direction: DIR,
            lead_in_from: None,
        };
        let space = SearchSpace::new(&grid, &request, &paper).unwrap();
        let (a, d) = (Cell::new(0), Cell::new(0));
        let pa = pf_astar(&space, &a).unwrap();
        let pd = pf_dijkstra(&space, &d).unwrap();
        let r = ours.plan(&grid, &request).unwrap().clone();
        let rd = ours_dijkstra.plan(&grid, &request).unwrap().clone();
        assert_eq!(
            rd.cost, pd.1,
            "{name}: our Dijkstra and pathfinding's disagree on the optimum"
        );
        println!(
            "{name:<20} {:>12} {:>12} {:>12} {:>12} {:>10} {:>10}",
            r.expansions,
            rd.expansions,
            a.get(),
            d.get(),
            r.cost,
            pa.1
        );

        let mut group = c.benchmark_group(name.as_str());
        group.bench_function("ours_astar", |b| {
            b.iter(|| black_box(ours.plan(black_box(&grid), &request).map(|r| r.expansions)))
        });
        group.bench_function("ours_dijkstra", |b| {
            b.iter(|| {
                black_box(
                    ours_dijkstra
                        .plan(black_box(&grid), &request)
                        .map(|r| r.expansions),
                )
            })
        });
        group.bench_function("pathfinding_astar", |b| {
            b.iter(|| {
                let space = SearchSpace::new(black_box(&grid), &request, &paper).unwrap();
                black_box(pf_astar(&space, &Cell::new(0)).map(|p| p.1))
            })
        });
        group.bench_function("pathfinding_dijkstra", |b| {
            b.iter(|| {
                let space = SearchSpace::new(black_box(&grid), &request, &dijkstra).unwrap();
                black_box(pf_dijkstra(&space, &Cell::new(0)).map(|p| p.1))
            })
        });
        group.finish();
    }
}

/// The search over poses beside the cell search, on the window of `tests/footprint.rs`: a 3 m
/// corridor with a box leaving a 1.25 m gap, from (3.5, 0) heading +x to (7.5, 0).
fn bench_pose(c: &mut Criterion) {
    use msgs::cost::{INSCRIBED, Inflation};
    use planner::pose::{FootprintCheck, PoseRequest, PoseSearch};
    use planner::{PlanResult, Traversability};
    let law = Inflation::paper(0.40);
    let grid = inflated(200, 68, RES, Point2::new(0.0, -1.7), &law, |p| {
        p.y.abs() > 1.5 || ((5.0..=5.8).contains(&p.x) && p.y <= 0.25)
    });
    let paper = PlannerParams::default();
    let mut cells = Planner::new(paper).unwrap();
    let request = PlanRequest {
        start: Point2::new(3.5, 0.0),
        goal: Point2::new(7.5, 0.0),
        direction: DIR,
        lead_in_from: None,
    };
    let check = FootprintCheck::new(&forklift::Footprint::UNLOADED, &law);
    let pose_request = PoseRequest {
        start: msgs::Pose2::new(3.5, 0.0, 0.0),
        goal: Point2::new(7.5, 0.0),
        direction: DIR,
        goal_tolerance_m: paper.goal_tolerance_m,
        rule: Traversability {
            threshold: INSCRIBED - 1,
            allow_unknown: false,
        },
        neutral_cost: paper.neutral_cost,
        max_expansions: planner::replan::POSE_EXPANSIONS,
        turn_in_place: false,
    };
    let mut poses = PoseSearch::default();
    let mut out = PlanResult::default();
    assert!(poses.search(&grid, &check, &pose_request, &mut out));
    println!("gap_1.25: pose search expanded {} poses", out.expansions);
    let mut group = c.benchmark_group("gap_1.25");
    group.bench_function("ours_astar", |b| {
        b.iter(|| black_box(cells.plan(black_box(&grid), &request).map(|r| r.expansions)))
    });
    group.bench_function("pose_search", |b| {
        b.iter(|| black_box(poses.search(black_box(&grid), &check, &pose_request, &mut out)))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench, bench_pose
}
criterion_main!(benches);
