//! The planner: A* on a [`SearchSpace`], sub-target choice, smoothing.

use msgs::{CostGrid, PlanStatus, Point2, cost};

use crate::params::{ParamsError, PlannerParams, Traversability};
use crate::smooth::{RELAX_ROUNDS, SmoothBuffers, relax, segment_clear, smooth_into};
use crate::space::{CellIndex, SearchSpace};

/// What to plan: from where, to where, in which direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanRequest {
    /// The robot's control point, in the grid's frame (m). Must be inside the grid.
    pub start: Point2,
    /// The waypoint (from the global path / the FSM), in the grid's frame (m). May be outside the
    /// grid: it is then clipped to the grid's edge along the segment from the start.
    pub goal: Point2,
    /// Direction of the corridor / of travel (any length; normalised here). Exploration stays
    /// forward of the start along it, and only the diagonals that point along it are used. A zero
    /// vector means "start → goal".
    pub direction: Point2,
    /// Where the robot is when `start` is a point a little ahead of it along a straight lead-in
    /// the caller has checked free (the search starts at `start` either way). The path then
    /// begins at (the blur of) this point, and the lead-in, with half a blur window of it
    /// extended behind the robot, is part of what the box blur averages: the turn from the
    /// lead-in into the A* cells is spread over the whole window, instead of the first cells'
    /// staircase being kept where the window shrinks at a pinned end. `None`: the path begins
    /// at `start`.
    pub lead_in_from: Option<Point2>,
}

/// Why a plan could not even be attempted: bad input, not a search outcome (those are
/// [`PlanResult::status`]).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The planner's parameters are out of range.
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// The grid's header does not describe its cells.
    #[error("invalid cost grid: {0}")]
    InvalidGrid(&'static str),
    /// A coordinate of the start, goal or direction is NaN or infinite.
    #[error("start, goal and direction must be finite")]
    NonFinite,
    /// The start is not inside the grid (Nav2: StartOutsideMapBounds).
    #[error("start ({x:.3}, {y:.3}) is outside the cost grid")]
    StartOutsideGrid {
        /// Start x, m.
        x: f64,
        /// Start y, m.
        y: f64,
    },
}

impl PlanError {
    /// The status to publish for a request that failed this way: always
    /// [`PlanStatus::NoPath`], so that the FSM stops.
    pub fn status(&self) -> PlanStatus {
        PlanStatus::NoPath
    }
}

/// The outcome of one plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanResult {
    /// How the search ended:
    /// - [`PlanStatus::Found`]: the path ends at the goal (the request's goal lies in the grid
    ///   and its region was reached);
    /// - [`PlanStatus::SubTarget`]: the goal was not reachable, or was outside the grid and
    ///   clipped; the path ends at a sub-target (see [`Planner::plan`]);
    /// - [`PlanStatus::NoPath`]: nothing at least `min_progress_m` ahead is reachable;
    /// - [`PlanStatus::StartBlocked`]: the start cell is above the threshold.
    pub status: PlanStatus,
    /// The smoothed path in world coordinates (m), from the start point (or the request's
    /// `lead_in_from`) to [`PlanResult::target`];
    /// empty for `NoPath` and `StartBlocked`. Every grid cell it passes through is allowed by
    /// [`PlanResult::rule`].
    pub path: Vec<Point2>,
    /// The raw A* cells `(ix, iy)` from the start cell to the last cell, each a move of the
    /// [`SearchSpace`] from the previous one.
    pub cells: Vec<(u32, u32)>,
    /// Where the path ends: the goal, the sub-target's cell centre, or the start if there is no
    /// path.
    pub target: Point2,
    /// Nodes expanded (successors generated), over the whole call.
    pub expansions: u32,
    /// Cost of the raw cell path, in the [`SearchSpace`]'s cost units.
    pub cost: u32,
    /// The cell rule the path was checked against.
    pub rule: Traversability,
    /// The path starts with a turn in place to this heading, rad (only a search over poses
    /// from a standing forklift turns: [`crate::pose::PoseRequest::turn_in_place`]).
    pub turn_first: Option<f64>,
}

impl Default for PlanResult {
    fn default() -> Self {
        Self {
            status: PlanStatus::Idle,
            path: Vec::new(),
            cells: Vec::new(),
            target: Point2::default(),
            expansions: 0,
            cost: 0,
            // Nothing planned yet: no cell allowed.
            rule: Traversability {
                threshold: cost::FREE,
                allow_unknown: false,
            },
            turn_first: None,
        }
    }
}

/// Per-cell search state, valid only when `stamp` is the current search's.
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    stamp: u32,
    /// Best cost from the start found so far.
    g: u32,
    parent: u32,
    /// Position in the heap, or [`NOT_QUEUED`].
    pos: u32,
}

/// A heap entry: the key, the node and its coordinates (`ix | iy << 16`: grids are at most
/// 400 × 400), which fill what would be padding and spare a division per pop.
#[derive(Debug, Clone, Copy)]
struct Entry {
    key: u64,
    node: u32,
    xy: u32,
}

/// [`Node::pos`] of a node that is not in the heap.
const NOT_QUEUED: u32 = u32::MAX;

/// How one search ended.
enum Search {
    Reached(u32),
    Exhausted,
    Capped,
}

/// The local planner of section 2.3, keeping its buffers between calls: after the first call on a
/// grid of a given size, planning allocates nothing.
#[derive(Debug, Clone)]
pub struct Planner {
    params: PlannerParams,
    nodes: Vec<Node>,
    stamp: u32,
    heap: Vec<Entry>,
    touched: Vec<u32>,
    raw: Vec<Point2>,
    smooth: SmoothBuffers,
    result: PlanResult,
}

impl Planner {
    /// A planner with `params`, refused if they are out of range.
    pub fn new(params: PlannerParams) -> Result<Self, ParamsError> {
        params.validate()?;
        Ok(Self {
            params,
            nodes: Vec::new(),
            stamp: 0,
            heap: Vec::new(),
            touched: Vec::new(),
            raw: Vec::new(),
            smooth: SmoothBuffers::default(),
            result: PlanResult::default(),
        })
    }

    /// The parameters in force.
    pub fn params(&self) -> &PlannerParams {
        &self.params
    }

    /// Replaces the parameters (checked first; on error nothing changes).
    pub fn set_params(&mut self, params: PlannerParams) -> Result<(), ParamsError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// The result of the last successful call.
    pub fn result(&self) -> &PlanResult {
        &self.result
    }

    /// Plans on `grid` for `request`.
    ///
    /// 1. The start cell must pass the threshold, else `StartBlocked`.
    /// 2. A* (see [`SearchSpace`] for the graph, costs and heuristic) runs from the start cell
    ///    until it pops a cell of the goal region (`Found`, or `SubTarget` if the goal was clipped
    ///    into the grid), runs out of cells, or reaches `max_expansions`. A node whose cost improves
    ///    is pushed again, so with the (inconsistent) eq. (2) the search still ends with the best
    ///    cost it can find for each popped node.
    /// 3. Otherwise a sub-target is chosen among the cells the search reached (so it is
    ///    accessible), other than the start's own cell: cells at least `min_progress_m` ahead of
    ///    the start along the direction; of those, low-cost cells (cost ≤
    ///    [`PlannerParams::low_cost_bound`]) first, then the closest to the goal along the
    ///    direction (by whole cells), then the lowest cost, then the nearest to the goal. No such
    ///    cell: `NoPath`. A fully blocked corridor thus gives a `SubTarget` in front of the block
    ///    when there is room, and `NoPath` when the robot is already at it.
    /// 4. The cell path is turned into a polyline (the start point, the cell centres, and the goal
    ///    point itself when `Found`, the last segment is clear and the point is not behind the
    ///    start), box-blurred with the window reduced wherever the blur would touch a cell above
    ///    the threshold. Blurred points are averages of polyline points, so they stay on the
    ///    forward side of the start too.
    pub fn plan(
        &mut self,
        grid: &CostGrid,
        request: &PlanRequest,
    ) -> Result<&PlanResult, PlanError> {
        let space = SearchSpace::new(grid, request, &self.params)?;
        let params = self.params;
        let r = &mut self.result;
        r.path.clear();
        r.cells.clear();
        r.expansions = 0;
        r.cost = 0;
        r.rule = space.traversability();
        r.target = request.start;
        if !space.start_enterable() {
            r.status = PlanStatus::StartBlocked;
            return Ok(&self.result);
        }

        let (outcome, expansions) = self.search(&space, params.max_expansions);
        let end = match outcome {
            Search::Reached(end) => {
                self.result.status = if space.goal_clipped() {
                    PlanStatus::SubTarget
                } else {
                    PlanStatus::Found
                };
                Some(end)
            }
            Search::Exhausted | Search::Capped => {
                self.result.status = PlanStatus::SubTarget;
                self.choose_subtarget(&space, &params)
            }
        };
        self.result.expansions = expansions;
        let Some(end) = end else {
            self.result.status = PlanStatus::NoPath;
            return Ok(&self.result);
        };

        // Cells, start first.
        let r = &mut self.result;
        let mut n = end;
        loop {
            r.cells.push(space.coords(CellIndex(n)));
            let p = self.nodes[n as usize].parent;
            if p == n {
                break;
            }
            n = p;
        }
        r.cells.reverse();
        r.cost = self.nodes[end as usize].g;

        // Polyline: with a lead-in, half a blur window of context behind the robot along it and
        // the lead-in itself (both sampled at the grid's resolution, so the windows see them);
        // the start point, then cell centres.
        let half = (params.smoothing_window_m / (2.0 * grid.resolution_m)).round() as usize;
        self.raw.clear();
        let mut context = 0;
        if let Some(from) = request.lead_in_from {
            let res = grid.resolution_m;
            let d = from.dist(request.start);
            let n = (d / res).ceil().max(1.0) as usize;
            let (ux, uy) = if d > 0.0 {
                (
                    (request.start.x - from.x) / d,
                    (request.start.y - from.y) / d,
                )
            } else {
                (0.0, 0.0)
            };
            context = if d > 0.0 { half } else { 0 };
            self.raw.extend((1..=context).rev().map(|j| {
                let back = j as f64 * res;
                Point2::new(from.x - back * ux, from.y - back * uy)
            }));
            self.raw.extend((0..n).map(|i| {
                let f = i as f64 / n as f64;
                Point2::new(
                    from.x + f * (request.start.x - from.x),
                    from.y + f * (request.start.y - from.y),
                )
            }));
        }
        self.raw.push(request.start);
        self.raw.extend(
            r.cells
                .iter()
                .skip(1)
                .map(|&(ix, iy)| grid.cell_centre(ix, iy)),
        );
        let mut target = *self.raw.last().unwrap_or(&request.start);
        let rule = r.rule;
        let clear = |a: Point2, b: Point2| segment_clear(grid, rule, a, b);
        let goal = space.goal();
        let goal_forward = space.progress_of(goal) >= -grid.resolution_m;
        if r.status == PlanStatus::Found && target != goal && goal_forward && clear(target, goal) {
            target = goal;
            self.raw.push(target);
        }
        r.target = target;
        smooth_into(
            &self.raw,
            context,
            half,
            clear,
            &mut self.smooth,
            &mut r.path,
        );
        if half > 0 {
            relax(&mut r.path, RELAX_ROUNDS, clear, &mut self.smooth.relaxed);
        }
        Ok(&self.result)
    }

    /// A* from the start; returns how it ended and the expansions.
    fn search(&mut self, space: &SearchSpace<'_>, cap: u32) -> (Search, u32) {
        let len = space.cell_count();
        if self.nodes.len() < len {
            self.nodes.resize(len, Node::default());
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            // Stamps wrapped: forget every old one.
            self.nodes.fill(Node::default());
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let nodes = &mut self.nodes[..len];
        let heap = &mut self.heap;
        let touched = &mut self.touched;
        heap.clear();
        touched.clear();

        let s = space.start().0;
        nodes[s as usize] = Node {
            stamp,
            g: 0,
            parent: s,
            pos: NOT_QUEUED,
        };
        touched.push(s);
        let h0 = space.heuristic(space.start());
        let (sx, sy) = space.coords(space.start());
        heap_update(
            heap,
            nodes,
            Entry {
                key: key(h0, h0),
                node: s,
                xy: sx | sy << 16,
            },
        );
        let mut expansions = 0u32;
        while let Some(Entry { node: idx, xy, .. }) = heap_pop(heap, nodes) {
            let g = nodes[idx as usize].g;
            let (ix, iy) = (xy & 0xffff, xy >> 16);
            if space.is_goal_xy(idx, ix, iy) {
                return (Search::Reached(idx), expansions);
            }
            if expansions >= cap {
                return (Search::Capped, expansions);
            }
            expansions += 1;
            space.for_each_successor_xy(idx, ix, iy, |n, nx, ny, step, kappa| {
                let ng = g.saturating_add(step);
                let node = &mut nodes[n as usize];
                if node.stamp != stamp {
                    *node = Node {
                        stamp,
                        g: u32::MAX,
                        parent: idx,
                        pos: NOT_QUEUED,
                    };
                    touched.push(n);
                }
                if ng < node.g {
                    node.g = ng;
                    node.parent = idx;
                    let h = space.h_xy(nx, ny, kappa);
                    heap_update(
                        heap,
                        nodes,
                        Entry {
                            key: key(ng.saturating_add(h), h),
                            node: n,
                            xy: nx | ny << 16,
                        },
                    );
                }
            });
        }
        (Search::Exhausted, expansions)
    }

    /// The sub-target among the reached cells (see [`Planner::plan`], step 3).
    fn choose_subtarget(&self, space: &SearchSpace<'_>, params: &PlannerParams) -> Option<u32> {
        let low = params.low_cost_bound(space.inflation());
        let res = space.resolution_m();
        let goal = space.goal();
        let goal_progress = space.progress_of(goal);
        let mut best: Option<((bool, u64, u8, u64), u32)> = None;
        let start = space.start();
        for &n in &self.touched {
            let cell = CellIndex(n);
            if cell == start {
                continue; // a path to its own cell is no progress
            }
            let progress = space.progress_m(cell);
            if progress < params.min_progress_m {
                continue;
            }
            let c = space.cost(cell);
            let along = ((goal_progress - progress).abs() / res).round() as u64;
            let dist = space.centre(cell).dist(goal);
            let key = (c > low, along, c, dist.to_bits());
            if best.is_none_or(|(b, _)| key < b) {
                best = Some((key, n));
            }
        }
        best.map(|(_, n)| n)
    }
}

/// The heap key: f in the high half, h in the low half, so that ties on f go to the deeper node
/// (lower h, higher g), and g = f − h is recovered from the key.
#[inline(always)]
fn key(f: u32, h: u32) -> u64 {
    (u64::from(f) << 32) | u64::from(h)
}

/// Inserts `e.node` into the binary min-heap, or lowers its key if it is there (keys only
/// decrease: g improved, h fixed). Every node is in the heap at most once, its position kept in
/// [`Node::pos`] (a decrease-key heap: no stale entries to pop).
#[inline(always)]
fn heap_update(heap: &mut Vec<Entry>, nodes: &mut [Node], e: Entry) {
    let mut i = match nodes[e.node as usize].pos {
        NOT_QUEUED => {
            heap.push(e);
            heap.len() - 1
        }
        p => p as usize,
    };
    while i > 0 {
        let p = (i - 1) / 2;
        let parent = heap[p];
        if parent.key <= e.key {
            break;
        }
        heap[i] = parent;
        nodes[parent.node as usize].pos = i as u32;
        i = p;
    }
    heap[i] = e;
    nodes[e.node as usize].pos = i as u32;
}

/// Removes the entry with the smallest key.
#[inline(always)]
fn heap_pop(heap: &mut Vec<Entry>, nodes: &mut [Node]) -> Option<Entry> {
    let top = *heap.first()?;
    nodes[top.node as usize].pos = NOT_QUEUED;
    let last = heap.pop()?;
    let len = heap.len();
    if len == 0 {
        return Some(top);
    }
    let mut i = 0;
    loop {
        let l = 2 * i + 1;
        if l >= len {
            break;
        }
        let r = l + 1;
        let c = if r < len && heap[r].key < heap[l].key {
            r
        } else {
            l
        };
        let child = heap[c];
        if child.key >= last.key {
            break;
        }
        heap[i] = child;
        nodes[child.node as usize].pos = i as u32;
        i = c;
    }
    heap[i] = last;
    nodes[last.node as usize].pos = i as u32;
    Some(top)
}

/// Plans once with a fresh [`Planner`] (convenient; a long-lived [`Planner`] reuses its buffers).
pub fn plan(
    grid: &CostGrid,
    start: Point2,
    goal: Point2,
    direction_hint: Point2,
    params: PlannerParams,
) -> Result<PlanResult, PlanError> {
    let mut planner = Planner::new(params)?;
    planner.plan(
        grid,
        &PlanRequest {
            start,
            goal,
            direction: direction_hint,
            lead_in_from: None,
        },
    )?;
    Ok(planner.result)
}
