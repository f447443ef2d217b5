//! Behaviour tests of the planner on hand-made and paper-like grids.

mod common;

use common::*;
use msgs::{CostGrid, PlanStatus, Point2, cost};
use planner::{
    CellIndex, Heuristic, PlanRequest, PlanResult, Planner, PlannerParams, SearchSpace, fill_path,
    plan,
};

fn req(start: Point2, goal: Point2) -> PlanRequest {
    PlanRequest {
        start,
        goal,
        direction: DIR,
        lead_in_from: None,
    }
}

fn run(grid: &CostGrid, start: Point2, goal: Point2, params: PlannerParams) -> PlanResult {
    plan(grid, start, goal, DIR, params).unwrap()
}

/// The checks every returned path must pass.
fn assert_valid(
    grid: &CostGrid,
    params: &PlannerParams,
    start: Point2,
    goal: Point2,
    r: &PlanResult,
) {
    let t = params.threshold(&grid.inflation);
    assert!(
        max_cell_cost(grid, r) <= t,
        "a raw cell is above the threshold"
    );
    let worst = max_cost_along(grid, &r.path, grid.resolution_m / 20.0);
    assert!(
        worst <= t,
        "the smoothed path crosses a cell of cost {worst} > {t}"
    );
    let space = SearchSpace::new(grid, &req(start, goal), params).unwrap();
    assert!(
        cells_are_moves(&space, r),
        "the cells are not a chain of moves adding up to the cost"
    );
    assert_eq!(r.path.first(), Some(&start));
    assert_eq!(r.path.last(), Some(&r.target));
    for p in &r.path {
        assert!(
            p.x >= start.x - grid.resolution_m - 1e-9,
            "path point {p:?} behind the start"
        );
    }
}

#[test]
fn hand_checked_tiny_grid() {
    // 5 × 3 cells of 1 m. Row 0 costs 100, rows 1 and 2 are free, (2, 1) is lethal.
    //   row 2:  0   0   0   0   0
    //   row 1:  S   0   X   0   G
    //   row 0: 100 100 100 100 100
    // From (0,1) to (4,1) any path needs 4 moves in x. x = 2 must be at row 0 or 2; the diagonals
    // (1,1)→(2,2) and (2,2)→(3,1) would cut the lethal corner and are not moves. So the best is
    // (0,1) ↗ (1,2) → (2,2) → (3,2) ↘ (4,1): 14·50 + 10·50 + 10·50 + 14·50 = 2400 (row 0 costs
    // 150 per cell, every 5-move path at least 5·500 = 2500).
    let mut g = msgs::zeroed_box::<CostGrid>();
    g.inflation = LAW;
    g.resolution_m = 1.0;
    g.width = 5;
    g.height = 3;
    g.cells.resize(15, 0).unwrap();
    for x in 0..5 {
        g.cells[x] = 100;
    }
    g.cells[5 + 2] = cost::LETHAL;
    let start = Point2::new(0.5, 1.5);
    let goal = Point2::new(4.5, 1.5);
    for heuristic in [Heuristic::Dijkstra, Heuristic::Paper] {
        let params = PlannerParams {
            heuristic,
            goal_tolerance_m: 0.0,
            smoothing_window_m: 0.0,
            ..PlannerParams::default()
        };
        let r = run(&g, start, goal, params);
        assert_eq!(r.status, PlanStatus::Found, "{heuristic:?}");
        assert_eq!(
            r.cells,
            vec![(0, 1), (1, 2), (2, 2), (3, 2), (4, 1)],
            "{heuristic:?}"
        );
        assert_eq!(r.cost, 2400, "{heuristic:?}");
        let p = Point2::new;
        assert_eq!(
            r.path,
            vec![start, p(1.5, 2.5), p(2.5, 2.5), p(3.5, 2.5), goal]
        );
        assert_eq!(r.target, goal);
    }
    // Eq. (2) at the start: Manhattan 4 cells × 10 × (50 + 50) / 2 = 2000.
    let params = PlannerParams::default();
    let space = SearchSpace::new(&g, &req(start, goal), &params).unwrap();
    assert_eq!(space.heuristic(space.start()), 2000);
    // At (1, 0), cost 100: Manhattan 4 × 10 × (150 + 50) / 2 = 4000.
    assert_eq!(space.heuristic(CellIndex(1)), 4000);
    // From the start: 4-neighbours (0,0), (1,1), (0,2) and the forward diagonals (1,0), (1,2);
    // (−1, ·) is outside the grid.
    let mut buf = [(CellIndex(0), 0); 8];
    let k = space.successors(space.start(), &mut buf);
    let mut got: Vec<_> = buf[..k]
        .iter()
        .map(|&(n, c)| (space.coords(n), c))
        .collect();
    got.sort();
    assert_eq!(
        got,
        vec![
            ((0, 0), 1500),
            ((0, 2), 500),
            ((1, 0), 2100),
            ((1, 1), 500),
            ((1, 2), 700)
        ]
    );
}

#[test]
fn paper_heuristic_expands_far_fewer_nodes_than_dijkstra() {
    let base = PlannerParams::default();
    for (name, obstacles) in layouts() {
        let g = corridor(&obstacles);
        let paper = run(&g, START, GOAL, base);
        let dijkstra = run(
            &g,
            START,
            GOAL,
            PlannerParams {
                heuristic: Heuristic::Dijkstra,
                ..base
            },
        );
        for r in [&paper, &dijkstra] {
            assert_eq!(r.status, PlanStatus::Found, "{name}");
            assert_valid(&g, &base, START, GOAL, r);
            assert_eq!(r.target, GOAL);
        }
        // Dijkstra is optimal for the cost model; eq. (2) may overestimate, so its path may cost
        // more, but not much more here.
        assert!(paper.cost >= dijkstra.cost, "{name}");
        assert!(
            f64::from(paper.cost) <= 1.05 * f64::from(dijkstra.cost),
            "{name}: {} vs {}",
            paper.cost,
            dijkstra.cost
        );
        // Measured: 2978 vs 13220 (right), 5742 vs 12414 (chicane), 4519 vs 12414 (2x right).
        let factor = if name == "right" { 4 } else { 2 };
        assert!(
            paper.expansions * factor < dijkstra.expansions,
            "{name}: paper {} vs dijkstra {} expansions",
            paper.expansions,
            dijkstra.expansions
        );
        println!(
            "{name}: expansions paper {} dijkstra {}",
            paper.expansions, dijkstra.expansions
        );
    }
}

#[test]
fn dijkstra_mode_matches_pathfinding_dijkstra_exactly() {
    let params = PlannerParams {
        heuristic: Heuristic::Dijkstra,
        ..PlannerParams::default()
    };
    for (name, obstacles) in layouts() {
        let g = corridor(&obstacles);
        let ours = run(&g, START, GOAL, params);
        let space = SearchSpace::new(&g, &req(START, GOAL), &params).unwrap();
        let (_, cost) = pathfinding::prelude::dijkstra(
            &space.start(),
            |&n| {
                let mut buf = [(CellIndex(0), 0u32); 8];
                let k = space.successors(n, &mut buf);
                buf.into_iter().take(k)
            },
            |&n| space.is_goal(n),
        )
        .unwrap();
        assert_eq!(ours.cost, cost, "{name}");
    }
}

#[test]
fn the_path_keeps_to_the_corridor_centre_and_clears_the_obstacle() {
    let params = PlannerParams::default();
    let g = corridor(&layouts()[0].1);
    let r = run(&g, START, GOAL, params);
    // Beside the right obstacle (x 8–9 m, up to y = −0.4 m) the path must be at least the safe
    // distance above it: y ≥ −0.4 + 0.55.
    for p in r.path.iter().filter(|p| (8.0..=9.0).contains(&p.x)) {
        assert!(p.y >= 0.15 - 1e-9, "{p:?}");
    }
    // Far from it, back near the centre line.
    for p in r
        .path
        .iter()
        .filter(|p| (2.0..=4.0).contains(&p.x) || (14.0..=18.0).contains(&p.x))
    {
        assert!(p.y.abs() <= 0.1, "{p:?}");
    }
}

#[test]
fn unreachable_waypoint_gives_a_reachable_low_cost_subtarget() {
    let params = PlannerParams::default();
    // The waypoint lies on an obstacle against the right wall; the corridor stays passable on
    // its left (1.9 m gap).
    let g = corridor(&[rect(11.5, 12.5, -1.5, -0.4)]);
    let goal = Point2::new(12.0, -1.0);
    let r = run(&g, START, goal, params);
    assert_eq!(r.status, PlanStatus::SubTarget);
    assert_valid(&g, &params, START, goal, &r);
    // As close as possible to the goal along the corridor: the column of x = 12 m, beside the
    // obstacle, in a low-cost cell.
    assert!((r.target.x - 12.0).abs() <= 0.05 + 1e-9, "{:?}", r.target);
    assert!(r.target.y > 0.0, "{:?}", r.target);
    let c = g.cost_at(r.target).unwrap();
    assert!(
        c <= params.low_cost_bound(&g.inflation),
        "sub-target cost {c}"
    );
}

#[test]
fn start_above_threshold_is_start_blocked() {
    let params = PlannerParams::default();
    let g = corridor(&[]);
    // 0.2 m from the right wall cell: inside the inflation radius.
    let start = Point2::new(5.0, -1.3);
    assert!(g.cost_at(start).unwrap() > params.threshold(&g.inflation));
    let r = run(&g, start, GOAL, params);
    assert_eq!(r.status, PlanStatus::StartBlocked);
    assert!(r.path.is_empty() && r.cells.is_empty());
    assert_eq!(r.expansions, 0);
    assert_eq!(r.target, start);
}

#[test]
fn blocked_corridor_gives_a_subtarget_before_the_block_when_there_is_room() {
    let params = PlannerParams::default();
    // A wall across the whole corridor at x = 10 m.
    let g = corridor(&[rect(10.0, 10.5, -1.5, 1.5)]);
    let r = run(&g, START, GOAL, params);
    assert_eq!(r.status, PlanStatus::SubTarget);
    assert_valid(&g, &params, START, GOAL, &r);
    // The last low-cost cells (≥ 0.8 m clear) end at x ≈ 10 − 0.8 − half a cell.
    assert!((9.0..=9.2).contains(&r.target.x), "{:?}", r.target);
    assert!(r.target.y.abs() <= 0.1, "{:?}", r.target);
    assert!(g.cost_at(r.target).unwrap() <= params.low_cost_bound(&g.inflation));
    assert!(
        r.path
            .iter()
            .all(|p| p.x < 10.0 - (g.inflation.radius_m + params.safe_margin_m))
    );
}

#[test]
fn blocked_corridor_right_ahead_is_no_path() {
    let params = PlannerParams::default();
    let g = corridor(&[rect(1.0, 1.5, -1.5, 1.5)]);
    // 0.7 m from the block: the start cell is allowed, nothing 0.25 m further is.
    let start = Point2::new(0.31, 0.0);
    assert!(g.cost_at(start).unwrap() <= params.threshold(&g.inflation));
    let r = run(&g, start, GOAL, params);
    assert_eq!(r.status, PlanStatus::NoPath);
    assert!(r.path.is_empty());
    assert!(r.expansions > 0);
}

#[test]
fn forward_only_refuses_a_way_out_behind_the_start() {
    // Open 10 m × 10 m floor; the robot stands in a cup open towards −x, the goal beyond the
    // cup's bottom. The only way out is back past the start.
    let params = PlannerParams::default();
    let cup = [
        rect(6.0, 6.2, 2.8, 7.2),
        rect(3.0, 6.2, 7.0, 7.2),
        rect(3.0, 6.2, 2.8, 3.0),
    ];
    let g = inflated(200, 200, RES, Point2::new(0.0, 0.0), &LAW, |p| {
        cup.iter()
            .any(|r| p.x >= r.x0 && p.x <= r.x1 && p.y >= r.y0 && p.y <= r.y1)
    });
    let (start, goal) = (Point2::new(5.0, 5.0), Point2::new(9.0, 5.0));
    // Without the forward rule the goal is reachable (8-connected flood of allowed cells).
    assert!(flood_reaches(
        &g,
        params.threshold(&g.inflation),
        start,
        goal
    ));
    let r = run(&g, start, goal, params);
    assert_ne!(r.status, PlanStatus::Found);
    for &(ix, iy) in &r.cells {
        assert!(g.cell_centre(ix, iy).x >= start.x - RES - 1e-9);
    }
    // The same request towards −x (the cup's opening) is found.
    let back = plan(
        &g,
        start,
        Point2::new(1.0, 5.0),
        Point2::new(-1.0, 0.0),
        params,
    )
    .unwrap();
    assert_eq!(back.status, PlanStatus::Found);
    assert!(back.path.iter().all(|p| p.x <= start.x + RES + 1e-9));
}

fn flood_reaches(g: &CostGrid, threshold: u8, from: Point2, to: Point2) -> bool {
    let (Some(s), Some(t)) = (g.cell_of(from), g.cell_of(to)) else {
        return false;
    };
    let mut seen = vec![false; g.cells.len()];
    let mut stack = vec![s];
    while let Some((x, y)) = stack.pop() {
        if (x, y) == t {
            return true;
        }
        for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (x.wrapping_add_signed(dx), y.wrapping_add_signed(dy));
            let Some(c) = g.cost(nx, ny) else { continue };
            let i = (ny * g.width + nx) as usize;
            if c <= threshold && !seen[i] {
                seen[i] = true;
                stack.push((nx, ny));
            }
        }
    }
    false
}

#[test]
fn smoothing_never_cuts_into_a_blocked_cell() {
    let base = PlannerParams::default();
    // The paper's chicane, and a tight slalom whose diagonal passage a plain blur would cut.
    let tight = [rect(6.0, 7.0, -1.5, -0.2), rect(8.5, 9.5, 0.2, 1.5)];
    let mut naive_collided = false;
    for obstacles in [&layouts()[1].1[..], &tight[..]] {
        let g = corridor(obstacles);
        for window in [0.5, 1.0, 2.0, 4.0] {
            let params = PlannerParams {
                smoothing_window_m: window,
                ..base
            };
            let r = run(&g, START, GOAL, params);
            assert_eq!(r.status, PlanStatus::Found);
            assert_valid(&g, &params, START, GOAL, &r);
            // The smoothing did something: the smoothed path leaves the cell centres.
            let raw: Vec<Point2> = r.cells.iter().map(|&(x, y)| g.cell_centre(x, y)).collect();
            let moved = r.path[1..r.path.len() - 1]
                .iter()
                .zip(&raw[1..])
                .map(|(a, b)| a.dist(*b))
                .fold(0.0, f64::max);
            assert!(
                moved > 0.02,
                "window {window}: smoothing moved the path by {moved} m only"
            );
            let k = (window / 2.0 / RES).round() as usize;
            let mut poly = vec![START];
            poly.extend_from_slice(&raw[1..]);
            poly.push(GOAL);
            naive_collided |= max_cost_along(&g, &naive_blur(&poly, k), RES / 20.0)
                > params.threshold(&g.inflation);
        }
    }
    // Otherwise this test would not show that the blur is ever reduced.
    assert!(
        naive_collided,
        "a plain box blur never collided: the scenarios are too easy"
    );
}

fn naive_blur(raw: &[Point2], k: usize) -> Vec<Point2> {
    let n = raw.len();
    (0..n)
        .map(|i| {
            let k = k.min(i).min(n - 1 - i);
            let s = &raw[i - k..=i + k];
            let m = s.len() as f64;
            Point2::new(
                s.iter().map(|p| p.x).sum::<f64>() / m,
                s.iter().map(|p| p.y).sum::<f64>() / m,
            )
        })
        .collect()
}

#[test]
fn goal_outside_the_window_is_clipped_to_its_edge() {
    let params = PlannerParams::default();
    let g = window(&layouts()[0].1);
    let r = run(&g, WINDOW_START, GOAL, params);
    assert_eq!(r.status, PlanStatus::SubTarget);
    assert_valid(&g, &params, WINDOW_START, GOAL, &r);
    let space = SearchSpace::new(&g, &req(WINDOW_START, GOAL), &params).unwrap();
    assert!(space.goal_clipped());
    // The line y = 0 leaves the window at x = 13 m; clipped half a cell inside.
    assert!(
        (space.goal().x - 12.975).abs() < 1e-9 && space.goal().y.abs() < 1e-9,
        "{:?}",
        space.goal()
    );
    assert!(
        r.target.dist(space.goal()) <= params.goal_tolerance_m + 1e-9,
        "{:?}",
        r.target
    );
}

#[test]
fn a_reused_planner_gives_the_same_answers() {
    let params = PlannerParams::default();
    let [(_, a), (_, b), _] = layouts();
    let (ga, gb) = (corridor(&a), window(&b));
    let mut planner = Planner::new(params).unwrap();
    let first = planner.plan(&ga, &req(START, GOAL)).unwrap().clone();
    let other = planner.plan(&gb, &req(WINDOW_START, GOAL)).unwrap().clone();
    let again = planner.plan(&ga, &req(START, GOAL)).unwrap().clone();
    assert_eq!(first, again);
    assert_eq!(other, run(&gb, WINDOW_START, GOAL, params));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let params = PlannerParams::default();
    let g = corridor(&[]);
    let nan = Point2::new(f64::NAN, 0.0);
    assert!(plan(&g, nan, GOAL, DIR, params).is_err());
    assert!(plan(&g, START, GOAL, nan, params).is_err());
    assert!(matches!(
        plan(&g, Point2::new(-1.0, 0.0), GOAL, DIR, params),
        Err(planner::PlanError::StartOutsideGrid { .. })
    ));
    let mut bad = g.clone();
    bad.width = 401;
    assert!(matches!(
        plan(&bad, START, GOAL, DIR, params),
        Err(planner::PlanError::InvalidGrid(_))
    ));
    bad.width = 400;
    bad.resolution_m = 0.0;
    assert!(matches!(
        plan(&bad, START, GOAL, DIR, params),
        Err(planner::PlanError::InvalidGrid(_))
    ));
}

#[test]
fn path_message_is_resampled_collision_free_and_bounded() {
    let params = PlannerParams::default();
    let g = corridor(&layouts()[1].1);
    let r = run(&g, START, GOAL, params);
    let mut msg = msgs::zeroed_box::<msgs::Path>();
    let spacing = fill_path(&mut msg, &r, &g, 0.05).unwrap();
    assert_eq!(spacing, 0.05);
    assert_eq!(
        (msg.status, msg.expansions, msg.target),
        (r.status, r.expansions, r.target)
    );
    assert_eq!(msg.points.first(), Some(&START));
    assert_eq!(msg.points.last(), Some(&r.target));
    let length: f64 = r.path.windows(2).map(|s| s[0].dist(s[1])).sum();
    assert!(
        msg.points.len() as f64 >= (length / 0.05).floor(),
        "{} points for {length} m",
        msg.points.len()
    );
    for s in msg.points.windows(2) {
        assert!(s[0].dist(s[1]) <= 0.05 + 1e-9);
    }
    assert!(max_cost_along(&g, &msg.points, RES / 20.0) <= params.threshold(&g.inflation));

    // A spacing too fine for the message is widened to fit.
    let spacing = fill_path(&mut msg, &r, &g, 1e-4).unwrap();
    assert!(spacing > 1e-4);
    assert!(msg.points.len() <= msgs::MAX_PATH_POINTS);
    assert_eq!(msg.points.last(), Some(&r.target));
    assert!(fill_path(&mut msg, &r, &g, 0.0).is_err());

    // No path: no points, status carried over.
    let blocked = run(&g, Point2::new(5.0, -1.3), GOAL, params);
    fill_path(&mut msg, &blocked, &g, 0.05).unwrap();
    assert!(msg.points.is_empty());
    assert_eq!(msg.status, PlanStatus::StartBlocked);
}

/// The largest heading change from one segment of `path` to the next, rad.
fn sharpest_turn(path: &[Point2]) -> f64 {
    let heading: Vec<f64> = path
        .windows(2)
        .filter(|w| w[0].dist(w[1]) > 1e-9)
        .map(|w| (w[1].y - w[0].y).atan2(w[1].x - w[0].x))
        .collect();
    heading
        .windows(2)
        .map(|h| msgs::wrap_angle(h[1] - h[0]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_lead_in_is_blurred_into_the_path_so_it_turns_smoothly_where_the_cells_begin() {
    // The robot 0.61 m right of the centre, heading along it; the search starts 0.5 m ahead
    // (the lead-in) and heads for a goal on the centre line. Joined as two pieces, the lead-in
    // meets the first cells' staircase with a sharp turn; blurred as one, it does not.
    let params = PlannerParams {
        smoothing_window_m: 2.0,
        ..PlannerParams::default()
    };
    let grid = corridor(&[]);
    let here = Point2::new(0.5, -0.61);
    let start = Point2::new(1.0, -0.61);
    let goal = Point2::new(6.0, 0.0);
    let mut planner = Planner::new(params).unwrap();
    let joined = {
        let r = planner.plan(&grid, &req(start, goal)).unwrap();
        assert_eq!(r.status, PlanStatus::Found);
        let mut p = vec![here];
        p.extend_from_slice(&r.path);
        p
    };
    let blurred = planner
        .plan(
            &grid,
            &PlanRequest {
                lead_in_from: Some(here),
                ..req(start, goal)
            },
        )
        .unwrap()
        .clone();
    assert_eq!(blurred.status, PlanStatus::Found);
    let first = blurred.path[0];
    assert!(
        first.dist(here) < 0.1,
        "the path begins at {first:?}, the robot is at {here:?}"
    );
    assert_eq!(blurred.path.last(), Some(&goal));
    let (a, b) = (sharpest_turn(&joined), sharpest_turn(&blurred.path));
    eprintln!("joined {a} blurred {b}");
    assert!(b < 0.5 * a, "sharpest turn {b} rad blurred, {a} rad joined");
    assert!(b < 0.15, "sharpest turn {b} rad");
}
