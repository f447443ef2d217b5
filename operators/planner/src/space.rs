//! The graph the planner searches: cells, moves, step costs and the heuristic.

use msgs::cost::Inflation;
use msgs::{CostGrid, Point2, cost};

use crate::params::{Heuristic, PlannerParams, Traversability};
use crate::{PlanError, PlanRequest};

/// Cost of a straight (4-neighbour) step over a cell of traversal cost 1, in cost units.
pub const STRAIGHT_STEP: u32 = 10;
/// Cost of a diagonal step over a cell of traversal cost 1 (≈ 10·√2), in cost units.
pub const DIAGONAL_STEP: u32 = 14;

/// Longest side of a grid the planner accepts, cells (coordinates are packed in 16 bits).
pub const MAX_SIDE: u32 = u16::MAX as u32;

/// Traversal cost marking a cell that may not be entered.
const BLOCKED: u32 = u32::MAX;

/// A cell of the grid, as its row-major index `iy · width + ix`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CellIndex(pub u32);

/// The graph the planner searches on one grid for one request, exposed so that other search
/// algorithms (the benchmarks run the `pathfinding` crate on it, the tests run Dijkstra) work on
/// exactly the same graph and cost model.
///
/// **Cells.** A cell may be entered iff its costmap cost `c` passes the [`Traversability`] rule
/// (`c ≤` threshold, unknown cells only if allowed) and its centre is not behind the start along
/// the direction `d` by more than one cell: `(centre − start) · d ≥ −resolution` (forward-only
/// exploration of section 2.3).
///
/// **Moves.** The four neighbours, plus the diagonals whose projection on `d` is positive (for a
/// corridor along +x: the two forward diagonals). A diagonal may not cut a corner: both cells it
/// passes between must pass the cost rule too, so the straight line between cell centres never
/// crosses a blocked cell.
///
/// **Step cost.** Entering a cell of costmap cost `c` costs `len × κ(c)` with `len` = 10 for a
/// straight step, 14 for a diagonal one, and `κ(c) = neutral_cost + c` (an unknown cell, when
/// allowed, counts as `c = threshold`). All costs are integers (`u32`), so that every algorithm
/// agrees on them exactly.
///
/// **Heuristic.** [`Heuristic::Paper`] is eq. (2) in the same units:
/// `h(n) = 10 × (|n.x − e.x| + |n.y − e.y|) × (κ(n) + κ(e)) / 2` with the Manhattan distance in
/// cells, `n` the node and `e` the goal cell (a goal cell above the threshold counts at the
/// threshold). [`Heuristic::Dijkstra`] is `h = 0`.
///
/// **Goal.** The goal region is the goal's cell plus every cell whose centre is within
/// `goal_tolerance_m` of the goal. A goal outside the grid is first clipped to the grid along the
/// segment from the start ([`SearchSpace::goal`] gives the point searched for).
#[derive(Debug, Clone)]
pub struct SearchSpace<'g> {
    cells: &'g [u8],
    width: u32,
    height: u32,
    origin: Point2,
    resolution_m: f64,
    /// Eq. (1) as the grid was inflated.
    inflation: Inflation,
    /// κ per costmap cost, or [`BLOCKED`].
    kappa: [u32; 256],
    rule: Traversability,
    heuristic: Heuristic,
    /// Whether each straight move (+x, −x, +y, −y) goes backwards along the direction.
    backward: [bool; 4],
    /// Whether each diagonal (+x+y, +x−y, −x+y, −x−y) points along the direction.
    diagonal: [bool; 4],
    /// Unit direction.
    dir: Point2,
    /// The start point, in cell units (x / resolution from the origin).
    start_cells: Point2,
    start: Point2,
    start_idx: u32,
    /// The goal point searched for (clipped into the grid), world and cell units.
    goal: Point2,
    goal_cells: Point2,
    goal_clipped: bool,
    goal_ix: u32,
    goal_iy: u32,
    goal_idx: u32,
    /// κ of the goal cell, for eq. (2).
    goal_kappa: u32,
    /// κ of a cell at the threshold.
    kappa_max: u32,
    /// Goal tolerance², cells².
    tol2_cells: f64,
    /// Bounding box of the goal region, cells (inclusive).
    region: [u32; 4],
}

impl<'g> SearchSpace<'g> {
    /// The graph of `grid` for `request` under `params` (which are assumed valid: see
    /// [`PlannerParams::validate`]).
    ///
    /// Fails if the grid is malformed, a point is not finite, or the start is outside the grid.
    /// The start cell itself may be blocked: check [`SearchSpace::start_enterable`].
    pub fn new(
        grid: &'g CostGrid,
        request: &PlanRequest,
        params: &PlannerParams,
    ) -> Result<Self, PlanError> {
        let (width, height) = (grid.width, grid.height);
        let res = grid.resolution_m;
        if !(res.is_finite() && res > 0.0) {
            return Err(PlanError::InvalidGrid(
                "resolution_m must be finite and > 0",
            ));
        }
        if width == 0
            || height == 0
            || u64::from(width) * u64::from(height) != grid.cells.len() as u64
        {
            return Err(PlanError::InvalidGrid(
                "cells must hold width × height > 0 costs",
            ));
        }
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(PlanError::InvalidGrid(
                "width and height must be at most 65535 cells",
            ));
        }
        if !(grid.origin.x.is_finite() && grid.origin.y.is_finite()) {
            return Err(PlanError::InvalidGrid("origin must be finite"));
        }
        if grid.inflation.validate().is_err() {
            return Err(PlanError::InvalidGrid(
                "its eq. (1) parameters must be r >= 0, factor > 0 and cost_max >= 2",
            ));
        }
        let PlanRequest {
            start,
            goal,
            direction,
            ..
        } = *request;
        let finite = |p: Point2| p.x.is_finite() && p.y.is_finite();
        if !(finite(start)
            && finite(goal)
            && finite(direction)
            && request.lead_in_from.is_none_or(finite))
        {
            return Err(PlanError::NonFinite);
        }
        let Some((sx, sy)) = grid.cell_of(start) else {
            return Err(PlanError::StartOutsideGrid {
                x: start.x,
                y: start.y,
            });
        };

        let rule = params.traversability(&grid.inflation);
        let mut kappa = [BLOCKED; 256];
        for (c, k) in kappa.iter_mut().enumerate() {
            let c = c as u8;
            if rule.allows(c) {
                let c_eff = if c == cost::UNKNOWN {
                    rule.threshold
                } else {
                    c
                };
                *k = params.neutral_cost + u32::from(c_eff);
            }
        }

        let dir = unit_direction(direction, start, goal);
        let proj = |dx: f64, dy: f64| dx * dir.x + dy * dir.y;
        let backward = [
            proj(1.0, 0.0) < 0.0,
            proj(-1.0, 0.0) < 0.0,
            proj(0.0, 1.0) < 0.0,
            proj(0.0, -1.0) < 0.0,
        ];
        let diagonal = [
            proj(1.0, 1.0) > 1e-9,
            proj(1.0, -1.0) > 1e-9,
            proj(-1.0, 1.0) > 1e-9,
            proj(-1.0, -1.0) > 1e-9,
        ];
        let to_cells =
            |p: Point2| Point2::new((p.x - grid.origin.x) / res, (p.y - grid.origin.y) / res);
        let (goal_searched, goal_clipped) = clip_to_grid(grid, start, goal);
        let goal_cells = to_cells(goal_searched);
        let clamp = |v: f64, n: u32| (v.floor().max(0.0) as u32).min(n - 1);
        let (goal_ix, goal_iy) = (clamp(goal_cells.x, width), clamp(goal_cells.y, height));
        let goal_idx = goal_iy * width + goal_ix;
        let goal_cost = grid.cells[goal_idx as usize];
        let goal_cost_eff = if rule.allows(goal_cost) && goal_cost != cost::UNKNOWN {
            goal_cost
        } else {
            rule.threshold
        };
        let tol_cells = params.goal_tolerance_m / res;
        let lo = |v: f64| (v - tol_cells - 0.5).ceil().max(0.0) as u32;
        let hi = |v: f64, n: u32| ((v + tol_cells - 0.5).floor().max(0.0) as u32).min(n - 1);
        let region = [
            lo(goal_cells.x),
            hi(goal_cells.x, width),
            lo(goal_cells.y),
            hi(goal_cells.y, height),
        ];

        Ok(Self {
            cells: &grid.cells,
            width,
            height,
            origin: grid.origin,
            resolution_m: res,
            kappa,
            rule,
            inflation: grid.inflation,
            heuristic: params.heuristic,
            backward,
            diagonal,
            dir,
            start_cells: to_cells(start),
            start,
            start_idx: sy * width + sx,
            goal: goal_searched,
            goal_cells,
            goal_clipped,
            goal_ix,
            goal_iy,
            goal_idx,
            goal_kappa: params.neutral_cost + u32::from(goal_cost_eff),
            kappa_max: params.neutral_cost + u32::from(rule.threshold),
            tol2_cells: tol_cells * tol_cells,
            region,
        })
    }

    /// The start's cell.
    pub fn start(&self) -> CellIndex {
        CellIndex(self.start_idx)
    }

    /// Whether the start's cell passes the cost rule (if not, the plan is `StartBlocked`).
    pub fn start_enterable(&self) -> bool {
        self.kappa[usize::from(self.cells[self.start_idx as usize])] != BLOCKED
    }

    /// The goal point searched for: the request's goal, or its clipped image if it was outside.
    pub fn goal(&self) -> Point2 {
        self.goal
    }

    /// Whether the request's goal was outside the grid and had to be clipped.
    pub fn goal_clipped(&self) -> bool {
        self.goal_clipped
    }

    /// The goal's cell (the heuristic's `e`).
    pub fn goal_cell(&self) -> CellIndex {
        CellIndex(self.goal_idx)
    }

    /// The unit direction that forward-only exploration and diagonals follow: the request's
    /// direction, or start → goal if the request's is zero, or +x if both are.
    pub fn direction(&self) -> Point2 {
        self.dir
    }

    /// Eq. (1) as the grid was inflated (validated).
    pub fn inflation(&self) -> &Inflation {
        &self.inflation
    }

    /// The cell-entering rule in force.
    pub fn traversability(&self) -> Traversability {
        self.rule
    }

    /// Grid width, cells.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Cells in the grid (`width × height`).
    pub fn cell_count(&self) -> usize {
        self.cells.len()
    }

    /// Side of a cell, m.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// `(ix, iy)` of a cell.
    #[inline]
    pub fn coords(&self, n: CellIndex) -> (u32, u32) {
        (n.0 % self.width, n.0 / self.width)
    }

    /// The world position of a cell's centre.
    pub fn centre(&self, n: CellIndex) -> Point2 {
        let (ix, iy) = self.coords(n);
        Point2::new(
            self.origin.x + (f64::from(ix) + 0.5) * self.resolution_m,
            self.origin.y + (f64::from(iy) + 0.5) * self.resolution_m,
        )
    }

    /// The costmap cost of a cell.
    #[inline]
    pub fn cost(&self, n: CellIndex) -> u8 {
        self.cells[n.0 as usize]
    }

    /// Projection of a cell's centre on the direction, relative to the start, m.
    pub fn progress_m(&self, n: CellIndex) -> f64 {
        let (ix, iy) = self.coords(n);
        self.proj_cells(ix, iy) * self.resolution_m
    }

    /// Projection of a world point on the direction, relative to the start, m.
    pub fn progress_of(&self, p: Point2) -> f64 {
        (p.x - self.start.x) * self.dir.x + (p.y - self.start.y) * self.dir.y
    }

    #[inline]
    fn proj_cells(&self, ix: u32, iy: u32) -> f64 {
        (f64::from(ix) + 0.5 - self.start_cells.x) * self.dir.x
            + (f64::from(iy) + 0.5 - self.start_cells.y) * self.dir.y
    }

    /// Whether `n` is in the goal region.
    pub fn is_goal(&self, n: CellIndex) -> bool {
        let (ix, iy) = self.coords(n);
        self.is_goal_xy(n.0, ix, iy)
    }

    #[inline]
    pub(crate) fn is_goal_xy(&self, idx: u32, ix: u32, iy: u32) -> bool {
        if idx == self.goal_idx {
            return true;
        }
        let [x0, x1, y0, y1] = self.region;
        if ix < x0 || ix > x1 || iy < y0 || iy > y1 {
            return false;
        }
        let ex = f64::from(ix) + 0.5 - self.goal_cells.x;
        let ey = f64::from(iy) + 0.5 - self.goal_cells.y;
        ex * ex + ey * ey <= self.tol2_cells
    }

    /// The heuristic at `n` (see the type's documentation).
    pub fn heuristic(&self, n: CellIndex) -> u32 {
        let k = self.kappa[usize::from(self.cost(n))];
        let (ix, iy) = self.coords(n);
        // A blocked node is never on the open list; count it at the threshold if asked.
        let k = if k == BLOCKED { self.kappa_max } else { k };
        self.h_xy(ix, iy, k)
    }

    /// Eq. (2) at `(ix, iy)` whose traversal cost is `kappa`.
    #[inline]
    pub(crate) fn h_xy(&self, ix: u32, iy: u32, kappa: u32) -> u32 {
        match self.heuristic {
            Heuristic::Dijkstra => 0,
            Heuristic::Paper => {
                let manhattan = ix.abs_diff(self.goal_ix) + iy.abs_diff(self.goal_iy);
                // 10 · M · (κn + κe) / 2, exact in integers.
                (STRAIGHT_STEP / 2)
                    .saturating_mul(manhattan)
                    .saturating_mul(kappa + self.goal_kappa)
            }
        }
    }

    /// κ of cell `n`, or [`BLOCKED`].
    #[inline(always)]
    fn kappa_at(&self, n: u32) -> u32 {
        self.kappa[usize::from(self.cells[n as usize])]
    }

    /// Calls `f(neighbour, nx, ny, step_cost, κ(neighbour))` for every move allowed from
    /// `(ix, iy)`: the straight moves (+x, −x, +y, −y), then the allowed diagonals
    /// (+x+y, +x−y, −x+y, −x−y). The straight neighbours' costs are read once and reused for the
    /// diagonals' corner check.
    #[inline(always)]
    pub(crate) fn for_each_successor_xy(
        &self,
        idx: u32,
        ix: u32,
        iy: u32,
        mut f: impl FnMut(u32, u32, u32, u32, u32),
    ) {
        let w = self.width;
        // κ of the four straight neighbours (BLOCKED outside the grid), in the order of `STRAIGHT`.
        let k = [
            if ix + 1 < w {
                self.kappa_at(idx + 1)
            } else {
                BLOCKED
            },
            if ix > 0 {
                self.kappa_at(idx - 1)
            } else {
                BLOCKED
            },
            if iy + 1 < self.height {
                self.kappa_at(idx + w)
            } else {
                BLOCKED
            },
            if iy > 0 {
                self.kappa_at(idx - w)
            } else {
                BLOCKED
            },
        ];
        let n = [
            idx.wrapping_add(1),
            idx.wrapping_sub(1),
            idx.wrapping_add(w),
            idx.wrapping_sub(w),
        ];
        let xy = [
            (ix.wrapping_add(1), iy),
            (ix.wrapping_sub(1), iy),
            (ix, iy.wrapping_add(1)),
            (ix, iy.wrapping_sub(1)),
        ];
        for i in 0..4 {
            if k[i] == BLOCKED {
                continue;
            }
            let (nx, ny) = xy[i];
            // Only a move that goes backwards along the direction can leave the allowed half-plane.
            if self.backward[i] && self.proj_cells(nx, ny) < -1.0 {
                continue;
            }
            f(n[i], nx, ny, STRAIGHT_STEP * k[i], k[i]);
        }
        // Diagonals: (x side, y side) as indices into `k`.
        const SIDES: [(usize, usize); 4] = [(0, 2), (0, 3), (1, 2), (1, 3)];
        for (d, &(sx, sy)) in SIDES.iter().enumerate() {
            if !self.diagonal[d] || k[sx] == BLOCKED || k[sy] == BLOCKED {
                continue;
            }
            // Both sides are in the grid, so the diagonal is too.
            let m = n[sx].wrapping_add(n[sy]).wrapping_sub(idx);
            let km = self.kappa_at(m);
            if km == BLOCKED {
                continue;
            }
            f(m, xy[sx].0, xy[sy].1, DIAGONAL_STEP * km, km);
        }
    }

    /// Writes the moves allowed from `n` as `(neighbour, step cost)` into `out`; returns how many.
    pub fn successors(&self, n: CellIndex, out: &mut [(CellIndex, u32); 8]) -> usize {
        let (ix, iy) = self.coords(n);
        let mut count = 0;
        self.for_each_successor_xy(n.0, ix, iy, |m, _, _, c, _| {
            out[count] = (CellIndex(m), c);
            count += 1;
        });
        count
    }
}

/// The unit vector of `direction`, or of `goal − start` if `direction` is (nearly) zero, or +x.
pub(crate) fn unit_direction(direction: Point2, start: Point2, goal: Point2) -> Point2 {
    for v in [direction, Point2::new(goal.x - start.x, goal.y - start.y)] {
        let n = v.x.hypot(v.y);
        if n > 1e-9 {
            return Point2::new(v.x / n, v.y / n);
        }
    }
    Point2::new(1.0, 0.0)
}

/// `goal` if it is in the grid, else the last point of the segment start → goal that is (inset
/// by half a cell, so the point lies on the centres of the border cells). `start` is in the grid.
fn clip_to_grid(grid: &CostGrid, start: Point2, goal: Point2) -> (Point2, bool) {
    if grid.cell_of(goal).is_some() {
        return (goal, false);
    }
    let res = grid.resolution_m;
    let (x0, y0) = (grid.origin.x, grid.origin.y);
    let (x1, y1) = (
        x0 + f64::from(grid.width) * res,
        y0 + f64::from(grid.height) * res,
    );
    let (dx, dy) = (goal.x - start.x, goal.y - start.y);
    // Largest t in [0, 1] with start + t·(goal − start) inside the box shrunk by `inset`; the
    // start may itself lie in the outer half of a border cell, so fall back to a tiny inset.
    for inset in [0.5 * res, 1e-9 * res] {
        let mut t_max = 1.0_f64;
        let mut inside = true;
        for (p, d, lo, hi) in [
            (start.x, dx, x0 + inset, x1 - inset),
            (start.y, dy, y0 + inset, y1 - inset),
        ] {
            if p < lo || p > hi {
                inside = false;
                break;
            }
            if d > 0.0 {
                t_max = t_max.min((hi - p) / d);
            } else if d < 0.0 {
                t_max = t_max.min((lo - p) / d);
            }
        }
        if inside {
            let t = t_max.max(0.0);
            return (Point2::new(start.x + t * dx, start.y + t * dy), true);
        }
    }
    (start, true)
}
