//! Test and benchmark grids: lethal cells, brute-force nearest-lethal distance, eq. (1).
#![allow(dead_code)]

use msgs::cost::Inflation;
use msgs::{CostGrid, Point2, cost};
use planner::{PlanResult, SearchSpace};

/// Resolution of every scenario grid, m.
pub const RES: f64 = 0.05;
/// Corridor width (paper, section 4.2.2), m.
pub const CORRIDOR_W: f64 = 3.0;
/// Corridor length, m.
pub const CORRIDOR_L: f64 = 20.0;

/// An axis-aligned box, world coordinates, m.
#[derive(Debug, Clone, Copy)]
pub struct Rect {
    /// Lowest x.
    pub x0: f64,
    /// Highest x.
    pub x1: f64,
    /// Lowest y.
    pub y0: f64,
    /// Highest y.
    pub y1: f64,
}

pub const fn rect(x0: f64, x1: f64, y0: f64, y1: f64) -> Rect {
    Rect { x0, x1, y0, y1 }
}

/// The paper's three obstacle layouts (section 4.2.2) in a corridor along +x from x = 0 to 20 m,
/// walls at y = ±1.5 m; "right" is y < 0 when driving towards +x. Obstacles are 1 m long and
/// reach 1.1 m from the right (or left) wall, leaving a 1.9 m gap.
/// The eight neighbours of a cell: the four straight ones, then the diagonals.
pub const EIGHT_NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

pub fn layouts() -> [(&'static str, Vec<Rect>); 3] {
    [
        ("right", vec![rect(8.0, 9.0, -1.5, -0.4)]),
        (
            "chicane",
            vec![rect(6.0, 7.0, -1.5, -0.4), rect(11.0, 12.0, 0.4, 1.5)],
        ),
        (
            "2x_right",
            vec![rect(6.0, 7.0, -1.5, -0.4), rect(10.0, 11.0, -1.5, -0.4)],
        ),
    ]
}

/// Start and goal of the corridor scenarios, and the direction of travel.
pub const START: Point2 = Point2::new(0.5, 0.0);
/// Eq. (1) of the test grids: the loaded forklift's radius (0.45 m), the paper's factor and top.
pub const LAW: Inflation = Inflation::paper(0.45);

pub const GOAL: Point2 = Point2::new(19.5, 0.0);
pub const DIR: Point2 = Point2::new(1.0, 0.0);

/// A grid of `w × h` cells at `res` with `origin`, costs from eq. (1) around the cells
/// `lethal(centre)` says are obstacles (distance from each cell centre to the nearest lethal cell
/// centre, by brute force over the lethal cells that border a non-lethal one).
pub fn inflated(
    w: u32,
    h: u32,
    res: f64,
    origin: Point2,
    law: &Inflation,
    lethal: impl Fn(Point2) -> bool,
) -> Box<CostGrid> {
    let mut g = msgs::zeroed_box::<CostGrid>();
    g.inflation = *law;
    g.origin = origin;
    g.resolution_m = res;
    g.width = w;
    g.height = h;
    g.cells.resize((w * h) as usize, cost::FREE).unwrap();
    let mut is_lethal = vec![false; (w * h) as usize];
    for iy in 0..h {
        for ix in 0..w {
            is_lethal[(iy * w + ix) as usize] = lethal(g.cell_centre(ix, iy));
        }
    }
    let mut border = Vec::new();
    for iy in 0..h {
        for ix in 0..w {
            if !is_lethal[(iy * w + ix) as usize] {
                continue;
            }
            let free_next = EIGHT_NEIGHBOURS.iter().any(|&(dx, dy)| {
                let (nx, ny) = (i64::from(ix) + dx, i64::from(iy) + dy);
                nx >= 0
                    && ny >= 0
                    && nx < i64::from(w)
                    && ny < i64::from(h)
                    && !is_lethal[(ny * i64::from(w) + nx) as usize]
            });
            if free_next {
                border.push((f64::from(ix), f64::from(iy)));
            }
        }
    }
    for iy in 0..h {
        for ix in 0..w {
            let i = (iy * w + ix) as usize;
            g.cells[i] = if is_lethal[i] {
                cost::LETHAL
            } else {
                let (x, y) = (f64::from(ix), f64::from(iy));
                let d2 = border
                    .iter()
                    .map(|&(bx, by)| (bx - x).powi(2) + (by - y).powi(2))
                    .fold(f64::INFINITY, f64::min);
                law.cost_at(d2.sqrt() * res)
            };
        }
    }
    g
}

fn in_any(p: Point2, rects: &[Rect]) -> bool {
    rects
        .iter()
        .any(|r| p.x >= r.x0 && p.x <= r.x1 && p.y >= r.y0 && p.y <= r.y1)
}

/// The 20 m × 3 m corridor at 0.05 m (400 × 60 cells, origin (0, −1.5)): the first and last
/// rows are the lethal walls, plus `obstacles`.
pub fn corridor(obstacles: &[Rect]) -> Box<CostGrid> {
    let (w, h) = (
        (CORRIDOR_L / RES).round() as u32,
        (CORRIDOR_W / RES).round() as u32,
    );
    let half = CORRIDOR_W / 2.0;
    inflated(w, h, RES, Point2::new(0.0, -half), &LAW, |p| {
        p.y < -half + RES || p.y > half - RES || in_any(p, obstacles)
    })
}

/// Origin of the 10 m × 10 m local window (200 × 200 cells) on the corridor, robot at (3.5, 0).
pub const WINDOW_ORIGIN: Point2 = Point2::new(3.0, -5.0);
pub const WINDOW_START: Point2 = Point2::new(3.5, 0.0);

/// The 10 m × 10 m local window at 0.05 m: everything outside the corridor (|y| ≥ 1.45 m, the
/// wall cells and beyond) is lethal, plus `obstacles`.
pub fn window(obstacles: &[Rect]) -> Box<CostGrid> {
    let half = CORRIDOR_W / 2.0;
    inflated(200, 200, RES, WINDOW_ORIGIN, &LAW, |p| {
        p.y.abs() > half - RES || in_any(p, obstacles)
    })
}

/// Samples the polyline every `step` m (and at every vertex) and returns the highest cost seen
/// (255 if a sample is outside the grid).
pub fn max_cost_along(grid: &CostGrid, path: &[Point2], step: f64) -> u8 {
    let mut worst = 0u8;
    for s in path.windows(2) {
        let n = (s[0].dist(s[1]) / step).ceil().max(1.0) as usize;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let p = Point2::new(
                s[0].x + t * (s[1].x - s[0].x),
                s[0].y + t * (s[1].y - s[0].y),
            );
            worst = worst.max(grid.cost_at(p).unwrap_or(cost::UNKNOWN));
        }
    }
    if let Some(&p) = path.first() {
        worst = worst.max(grid.cost_at(p).unwrap_or(cost::UNKNOWN));
    }
    worst
}

/// Highest cost of the raw cells.
pub fn max_cell_cost(grid: &CostGrid, r: &PlanResult) -> u8 {
    r.cells
        .iter()
        .map(|&(x, y)| grid.cost(x, y).unwrap())
        .max()
        .unwrap_or(0)
}

/// Whether each raw cell is a move of the search space from the previous one, with the step
/// costs adding up to `r.cost`.
pub fn cells_are_moves(space: &SearchSpace<'_>, r: &PlanResult) -> bool {
    let w = space.width();
    let mut total = 0u32;
    for pair in r.cells.windows(2) {
        let from = planner::CellIndex(pair[0].1 * w + pair[0].0);
        let to = planner::CellIndex(pair[1].1 * w + pair[1].0);
        let mut buf = [(planner::CellIndex(0), 0); 8];
        let k = space.successors(from, &mut buf);
        match buf[..k].iter().find(|(n, _)| *n == to) {
            Some(&(_, c)) => total += c,
            None => return false,
        }
    }
    total == r.cost
}
