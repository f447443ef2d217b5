//! Property tests on random grids: whatever the grid, the path never touches a forbidden cell,
//! never goes behind the start, and the status and cost agree with an independent search on an
//! independently written graph (its neighbours, corner rule, forward rule and eq. 2 step costs).

mod common;

use common::inflated;
use msgs::cost::Inflation;
use msgs::{CostGrid, PlanStatus, Point2, cost};
use planner::{
    CellIndex, Heuristic, PlanRequest, Planner, PlannerParams, SearchSpace, Traversability,
};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

const RES: f64 = 0.1;

struct Case {
    grid: Box<CostGrid>,
    request: PlanRequest,
    params: PlannerParams,
}

fn random_case(seed: u64) -> Case {
    let mut rng = Pcg64::seed_from_u64(seed);
    let params = PlannerParams {
        goal_tolerance_m: rng.random_range(0.0..0.3),
        heuristic: if rng.random_bool(0.5) {
            Heuristic::Paper
        } else {
            Heuristic::Dijkstra
        },
        neutral_cost: rng.random_range(1..200),
        allow_unknown: rng.random_bool(0.3),
        smoothing_window_m: rng.random_range(0.0..2.5),
        subtarget_margin_m: rng.random_range(0.0..1.0),
        min_progress_m: rng.random_range(0.0..0.5),
        ..PlannerParams::default()
    };
    let params = PlannerParams {
        safe_margin_m: rng.random_range(-0.1..0.3_f64).max(0.0),
        ..params
    };
    let law = Inflation::paper(rng.random_range(0.05..0.4));
    let (w, h) = (rng.random_range(4..50u32), rng.random_range(4..40u32));
    let density = rng.random_range(0.0..0.06);
    let mut lethal: Vec<bool> = (0..w * h).map(|_| rng.random_bool(density)).collect();
    for _ in 0..rng.random_range(0..3) {
        let (x0, y0) = (rng.random_range(0..w), rng.random_range(0..h));
        let (x1, y1) = (
            (x0 + rng.random_range(0..8)).min(w - 1),
            (y0 + rng.random_range(0..8)).min(h - 1),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                lethal[(y * w + x) as usize] = true;
            }
        }
    }
    let origin = Point2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
    let mut grid = inflated(w, h, RES, origin, &law, |p| {
        let (x, y) = (
            ((p.x - origin.x) / RES) as u32,
            ((p.y - origin.y) / RES) as u32,
        );
        lethal[(y * w + x) as usize]
    });
    for c in grid.cells.iter_mut() {
        if rng.random_bool(0.05) {
            *c = cost::UNKNOWN;
        }
    }
    let (wm, hm) = (f64::from(w) * RES, f64::from(h) * RES);
    // Mostly from an allowed cell (else the case ends at StartBlocked), sometimes anywhere.
    let rule = params.traversability(&grid.inflation);
    let allowed: Vec<u32> = (0..w * h)
        .filter(|&i| rule.allows(grid.cells[i as usize]))
        .collect();
    let start = if allowed.is_empty() || rng.random_bool(0.1) {
        Point2::new(
            origin.x + rng.random_range(0.0..wm),
            origin.y + rng.random_range(0.0..hm),
        )
    } else {
        let i = allowed[rng.random_range(0..allowed.len())];
        let c = grid.cell_centre(i % w, i / w);
        Point2::new(
            c.x + rng.random_range(-0.45..0.45) * RES,
            c.y + rng.random_range(-0.45..0.45) * RES,
        )
    };
    // Sometimes outside the grid, to exercise clipping.
    let goal = Point2::new(
        origin.x + rng.random_range(-0.3..1.3) * wm,
        origin.y + rng.random_range(-0.3..1.3) * hm,
    );
    let direction = if rng.random_bool(0.2) {
        Point2::new(0.0, 0.0) // "start → goal"
    } else {
        let a: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        Point2::new(a.cos() * 3.0, a.sin() * 3.0)
    };
    Case {
        grid,
        request: PlanRequest {
            start,
            goal,
            direction,
            lead_in_from: None,
        },
        params,
    }
}

fn allowed_along(grid: &CostGrid, rule: Traversability, path: &[Point2]) -> bool {
    let sample = |p: Point2| grid.cost_at(p).is_some_and(|c| rule.allows(c));
    path.iter().all(|&p| sample(p))
        && path.windows(2).all(|s| {
            let n = (s[0].dist(s[1]) / (RES / 40.0)).ceil().max(1.0) as usize;
            (0..=n).all(|i| {
                let t = i as f64 / n as f64;
                sample(Point2::new(
                    s[0].x + t * (s[1].x - s[0].x),
                    s[0].y + t * (s[1].y - s[0].y),
                ))
            })
        })
}

/// The search graph written again from its documentation (section 2.3 and `SearchSpace`'s
/// docs), sharing none of the planner's code but the cost rule's threshold: so that a wrong
/// neighbour, a corner cut, a step behind the start or a wrong step cost (eq. 2's units) in the
/// planner shows as a disagreement with this peer.
struct Peer<'a> {
    grid: &'a CostGrid,
    threshold: u8,
    allow_unknown: bool,
    neutral: u32,
    start: Point2,
    dir: Point2,
}

impl<'a> Peer<'a> {
    fn new(grid: &'a CostGrid, request: &PlanRequest, params: &PlannerParams) -> Self {
        // The direction: the request's, else start → goal, else +x.
        let unit = |v: Point2| {
            let n = (v.x * v.x + v.y * v.y).sqrt();
            (n > 1e-9).then(|| Point2::new(v.x / n, v.y / n))
        };
        let dir = unit(request.direction)
            .or_else(|| {
                unit(Point2::new(
                    request.goal.x - request.start.x,
                    request.goal.y - request.start.y,
                ))
            })
            .unwrap_or(Point2::new(1.0, 0.0));
        Self {
            grid,
            threshold: params.traversability(&grid.inflation).threshold,
            allow_unknown: params.allow_unknown,
            neutral: params.neutral_cost,
            start: request.start,
            dir,
        }
    }

    fn cost(&self, x: i64, y: i64) -> Option<u8> {
        let (w, h) = (i64::from(self.grid.width), i64::from(self.grid.height));
        (x >= 0 && y >= 0 && x < w && y < h).then(|| self.grid.cells[(y * w + x) as usize])
    }

    /// The cost rule alone: at most the threshold, unknown only if allowed.
    fn passes(&self, x: i64, y: i64) -> bool {
        self.cost(x, y)
            .is_some_and(|c| c <= self.threshold || (c == cost::UNKNOWN && self.allow_unknown))
    }

    /// Enterable: the cost rule, and the centre no more than a cell behind the start.
    fn enterable(&self, x: i64, y: i64) -> bool {
        let res = self.grid.resolution_m;
        let cx = self.grid.origin.x + (x as f64 + 0.5) * res;
        let cy = self.grid.origin.y + (y as f64 + 0.5) * res;
        self.passes(x, y)
            && (cx - self.start.x) * self.dir.x + (cy - self.start.y) * self.dir.y >= -res - 1e-9
    }

    /// κ = neutral cost + the cell's cost (an unknown cell at the threshold).
    fn kappa(&self, x: i64, y: i64) -> u32 {
        let c = self.cost(x, y).unwrap_or(0);
        let c = if c == cost::UNKNOWN {
            self.threshold
        } else {
            c
        };
        self.neutral + u32::from(c)
    }

    fn successors(&self, n: CellIndex) -> Vec<(CellIndex, u32)> {
        let w = i64::from(self.grid.width);
        let (x, y) = (i64::from(n.0) % w, i64::from(n.0) / w);
        let mut out = Vec::new();
        for (dx, dy) in common::EIGHT_NEIGHBOURS {
            let (nx, ny) = (x + dx, y + dy);
            if !self.enterable(nx, ny) {
                continue;
            }
            let diagonal = dx != 0 && dy != 0;
            if diagonal {
                // Only the diagonals that point along the direction, and no corner cut: both
                // cells the move passes between pass the cost rule.
                let along = dx as f64 * self.dir.x + dy as f64 * self.dir.y;
                if along <= 1e-9 || !self.passes(x + dx, y) || !self.passes(x, y + dy) {
                    continue;
                }
            }
            let len = if diagonal { 14 } else { 10 };
            out.push((CellIndex((ny * w + nx) as u32), len * self.kappa(nx, ny)));
        }
        out
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, ..ProptestConfig::default() })]

    #[test]
    fn random_grids(seed in any::<u64>()) {
        let Case { grid, request, params } = random_case(seed);
        let mut planner = Planner::new(params).unwrap();
        let r = planner.plan(&grid, &request).unwrap().clone();
        let space = SearchSpace::new(&grid, &request, &params).unwrap();
        let rule = params.traversability(&grid.inflation);
        let start_cost = grid.cost_at(request.start).unwrap();
        prop_assert_eq!(r.status == PlanStatus::StartBlocked, !rule.allows(start_cost));
        if r.status == PlanStatus::StartBlocked {
            return Ok(());
        }

        // What an independent search says on an independently written graph: the best cost to
        // the goal region (pathfinding's Dijkstra), and every reachable cell (its BFS).
        let peer = Peer::new(&grid, &request, &params);
        let optimum = pathfinding::prelude::dijkstra(&space.start(), |&n| peer.successors(n), |&n| space.is_goal(n));
        let reachable = pathfinding::prelude::bfs_reach(space.start(), |&n| peer.successors(n).into_iter().map(|(m, _)| m));
        let best_progress = reachable
            .filter(|&n| n != space.start())
            .map(|n| space.progress_m(n))
            .fold(f64::NEG_INFINITY, f64::max);

        match r.status {
            PlanStatus::Found => {
                prop_assert!(!space.goal_clipped());
                let (_, best) = optimum.clone().unwrap();
                prop_assert!(r.cost >= best);
                if params.heuristic == Heuristic::Dijkstra {
                    prop_assert_eq!(r.cost, best);
                }
                let end = r.cells.last().copied().unwrap();
                prop_assert!(grid.cell_centre(end.0, end.1).dist(request.goal) <= params.goal_tolerance_m + 1e-9
                    || grid.cell_of(request.goal) == Some(end));
            }
            PlanStatus::SubTarget => {
                // Reaching the (unclipped) goal region was possible only if the search was capped.
                prop_assert!(space.goal_clipped() || optimum.is_none());
                prop_assert!(space.goal_clipped() || space.progress_of(r.target) >= params.min_progress_m - 1e-9);
            }
            PlanStatus::NoPath => {
                prop_assert!(optimum.is_none());
                prop_assert!(best_progress < params.min_progress_m);
            }
            other => prop_assert!(false, "unexpected status {:?}", other),
        }
        if r.status == PlanStatus::NoPath {
            prop_assert!(r.path.is_empty());
            return Ok(());
        }

        prop_assert_eq!(r.path.first(), Some(&request.start));
        prop_assert_eq!(r.path.last(), Some(&r.target));
        // Never a forbidden cell: the raw cells, and the smoothed polyline sampled every 2.5 mm.
        for &(x, y) in &r.cells {
            prop_assert!(rule.allows(grid.cost(x, y).unwrap()));
        }
        prop_assert!(allowed_along(&grid, rule, &r.path), "smoothed path touches a forbidden cell");
        prop_assert!(common::cells_are_moves(&space, &r));
        // Forward only: nothing more than one cell behind the start along the direction.
        for &(x, y) in &r.cells {
            prop_assert!(space.progress_of(grid.cell_centre(x, y)) >= -RES - 1e-9);
        }
        for &p in &r.path {
            prop_assert!(space.progress_of(p) >= -RES - 1e-9, "{:?} behind the start", p);
        }
        // The message: resampled, still allowed everywhere.
        let mut msg = msgs::zeroed_box::<msgs::Path>();
        planner::fill_path(&mut msg, &r, &grid, 0.05).unwrap();
        prop_assert_eq!(msg.points.last(), Some(&r.target));
        prop_assert!(allowed_along(&grid, rule, &msg.points), "resampled path touches a forbidden cell");
    }
}
