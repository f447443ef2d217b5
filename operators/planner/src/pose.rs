//! Planning with the forklift's real footprint: the oriented rectangle checked along a path, and
//! a search over poses (position and heading) for where the cell path does not fit.
//!
//! The A* of section 2.3 plans for the control point on a grid inflated by the half width: the
//! threshold keeps the control point clear, and the rectangle's sides beside it, but not its
//! ends. The forklift is 1.37 m long with the forks 0.92 m behind the control point, so a cell
//! path that squeezes past a box and turns back towards the centre line at once swings the tail
//! into the wall, and one that reaches a gap at an angle puts a front corner into the box. The
//! tracker's corner constraints (eq. 4–5) catch both — as a safety stop in front of the gap.
//!
//! [`FootprintCheck`] tests a path the way the tracker will hold the body to it (the straight,
//! enlarged body on the path's tangent at every point, [`forklift::side_clearance`]), and tests
//! a single pose quickly with discs that cover the rectangle; [`PoseSearch`] looks for a path
//! whose every pose passes the disc test: A* over `(x, y, heading)` with arcs as moves — a
//! hybrid A* (Dolgov et al., 2008) — kept forward-only like the cell search, from the forklift's
//! own heading, and from a standing forklift beginning, where no arc fits, with a turn in place
//! ([`PoseRequest::turn_in_place`]: the FSM's Rotate turns it before the path is followed).
//! The local planner ([`crate::LocalPlanner`]) keeps the cell path wherever the
//! forklift can follow it, so that the paper's path (and its metrics) stay what they were where
//! there is room, and searches poses only where it cannot: the body does not fit beside the
//! path, the path leaves at too sharp an angle to the heading, the cell search did not reach
//! a waypoint that is free (a gap narrower than its threshold allows) or could not start (the
//! control point in an obstacle's inflation), or the forklift stands in Stop (the cell path is
//! what the tracker stopped on).

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::f64::consts::{PI, TAU};

use forklift::Footprint;
use msgs::cost::{self, Inflation};
use msgs::{CostGrid, PlanStatus, Point2, Pose2, wrap_angle};

use crate::params::Traversability;
use crate::planner::PlanResult;

/// Discs along the body axis that cover the rectangle ([`FootprintCheck`]).
pub const DISCS: usize = 6;

/// Clearance kept between the covering discs and the nearest obstacle cell's centre, m: half a
/// cell's diagonal for where in its cell the obstacle lies, and as much again for where in its
/// cell a disc's centre lies, at the default 0.05 m cells.
pub const CLEARANCE_M: f64 = 0.05;

/// Free space a path must leave beside the enlarged body beyond its half width, m
/// ([`FootprintCheck::body_fits`]): room for the tracker to be off the path by a little.
pub const BODY_SLACK_M: f64 = 0.02;

/// The forklift's rectangle as the planner tests it, enlarged by [`forklift::CORNER_ENLARGE`]
/// like the tracker's.
///
/// A path: [`FootprintCheck::body_fits`] at its points, the tracker's own test.
///
/// A pose (many thousands per search): covered by [`DISCS`] equal discs centred on its long
/// axis, it passes when every disc's centre lies on a cell that eq. (1) puts at least the disc's
/// radius (plus [`CLEARANCE_M`]) from every obstacle.
///
/// Each disc covers a slice `L / DISCS` long of the enlarged rectangle (`L` its length, `W` its
/// width), so its radius is `√((W/2)² + (L / 2·DISCS)²)`: 0.433 m for the unloaded forklift
/// (0.017 m beyond its enlarged half width), 0.486 m loaded. The inflated grid answers "is this
/// point at least `d` from every obstacle?" with one lookup for any `d` beyond its radius `r`:
/// eq. (1) decreases with distance, so a cell costs at most eq. (1) at `d` exactly when it is at
/// least `d` from the nearest obstacle cell ([`Inflation::threshold_beyond_radius`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootprintCheck {
    /// The discs' centres along the body axis from the control point (forward positive), m.
    pub offsets_m: [f64; DISCS],
    /// The discs' radius, m.
    pub radius_m: f64,
    /// Highest cost a disc's centre may lie on.
    pub max_cost: u8,
    /// The enlarged footprint: front and rear of the control point, half width, m.
    pub lead_m: f64,
    /// See `lead_m`.
    pub trail_m: f64,
    /// See `lead_m`.
    pub half_width_m: f64,
}

impl FootprintCheck {
    /// The check of `footprint` on a grid inflated by `law`.
    pub fn new(footprint: &Footprint, law: &Inflation) -> Self {
        let k = 1.0 + forklift::CORNER_ENLARGE;
        let (front, rear) = (k * footprint.front_m, k * footprint.rear_m);
        let slice = (front + rear) / DISCS as f64;
        let offsets_m = std::array::from_fn(|i| -rear + slice * (i as f64 + 0.5));
        let radius_m = (k * footprint.half_width_m()).hypot(0.5 * slice);
        let max_cost = law
            .threshold_beyond_radius(radius_m + CLEARANCE_M - law.radius_m)
            .min(cost::INSCRIBED - 1);
        Self {
            offsets_m,
            radius_m,
            max_cost,
            lead_m: front,
            trail_m: rear,
            half_width_m: k * footprint.half_width_m(),
        }
    }

    /// Whether the forklift at `(x, y)` heading `yaw` is clear of every obstacle the grid knows
    /// of. A disc on an unknown cell passes (the control point's own rule decides whether unknown
    /// space may be driven into); a disc off the grid does not.
    pub fn fits(&self, grid: &CostGrid, x: f64, y: f64, yaw: f64) -> bool {
        self.fits_below(grid, x, y, Heading::new(yaw), &[self.max_cost; DISCS])
    }

    /// Whether every disc's centre costs at most its entry of `limits`.
    fn fits_below(
        &self,
        grid: &CostGrid,
        x: f64,
        y: f64,
        heading: Heading,
        limits: &[u8; DISCS],
    ) -> bool {
        let (s, c) = (heading.sin, heading.cos);
        self.offsets_m.iter().zip(limits).all(|(&a, &limit)| {
            match grid.cost_at(Point2::new(x + a * c, y + a * s)) {
                Some(v) => v <= limit || v == cost::UNKNOWN,
                None => false,
            }
        })
    }

    /// What each disc must not exceed near a start pose: [`FootprintCheck::max_cost`], or the
    /// cost the disc stands on at the start if that is higher (the forklift may be closer to
    /// something than the clearance — it was driven there, or the world moved — and must be
    /// able to leave, but no closer than it is).
    fn limits_near(&self, grid: &CostGrid, start: Pose2) -> [u8; DISCS] {
        let (s, c) = start.yaw.sin_cos();
        std::array::from_fn(|i| {
            let a = self.offsets_m[i];
            match grid.cost_at(Point2::new(start.x + a * c, start.y + a * s)) {
                Some(v) if v != cost::UNKNOWN => v.clamp(self.max_cost, cost::INSCRIBED - 1),
                _ => self.max_cost,
            }
        })
    }

    /// Why the forklift, heading `yaw` at the path's start, could not follow `path` as it is:
    /// the path leaves at more than [`START_HEADING_RAD`] from the heading (the chord over its
    /// first `2·half` points), or the body does not fit beside it somewhere
    /// ([`FootprintCheck::first_misfit`]). `None`: it can.
    pub fn misfit(
        &self,
        grid: &CostGrid,
        path: &[Point2],
        yaw: f64,
        half: usize,
    ) -> Option<Misfit> {
        let n = path.len();
        if n < 2 {
            return None;
        }
        let chord = |a: Point2, b: Point2| (b.y - a.y).atan2(b.x - a.x);
        let lead = path[(2 * half).min(n - 1)];
        if path[0].dist(lead) > 1e-6 {
            let off = wrap_angle(chord(path[0], lead) - yaw);
            if off.abs() > START_HEADING_RAD {
                return Some(Misfit::StartHeading(off));
            }
        }
        self.first_misfit(grid, path, half).map(Misfit::Footprint)
    }

    /// Whether the forklift's straight body at `at`, its axis along the unit `tangent`, keeps
    /// its enlarged half width plus [`BODY_SLACK_M`] free either side over both its parts: the
    /// test the tracker's corner rows (eq. 4–5) put a state on the path to
    /// ([`forklift::side_clearance`] through the grid's lethal cells), for the forklift exactly
    /// on the path.
    pub fn body_fits(&self, grid: &CostGrid, at: Point2, tangent: Point2) -> bool {
        let need = self.half_width_m + BODY_SLACK_M;
        if self.clear_by_costs(grid, at, tangent, need + grid.resolution_m) {
            return true;
        }
        let probes = forklift::Probes::new(grid);
        forklift::side_clearance_paired(
            |from, dirs, max_m, stops| probes.within_pair(from, dirs, max_m, stops),
            at,
            tangent,
            self.lead_m,
            self.trail_m,
            grid.resolution_m,
            need + grid.resolution_m,
        )
        .holds(need)
    }

    /// Whether the costs alone show what [`FootprintCheck::body_fits`]'s probes would find: no
    /// lethal cell within `reach_m` of the body's axis, which then fits. The probes cross the
    /// rectangle of the axis (from `trail_m` behind to `lead_m` ahead) widened by `reach_m` each
    /// side; [`DISCS`] discs along the axis cover it, and a lethal cell on a probe would have its
    /// centre within a disc's radius plus a cell's diagonal of the centre of the cell under that
    /// disc's centre — which that cell's cost rules out when eq. (1) read backwards
    /// ([`Inflation::distance_above`]) puts every lethal centre farther. The rectangle must lie a
    /// cell inside the grid (a probe leaving the grid stops at its edge). For a grid whose costs
    /// are eq. (1) of the distance to its lethal cells under the law it carries (the costmap's);
    /// an unknown cell, or a law that is not valid, tells nothing, and the probes decide.
    fn clear_by_costs(&self, grid: &CostGrid, at: Point2, tangent: Point2, reach_m: f64) -> bool {
        let res = grid.resolution_m;
        let law = grid.inflation;
        let cells = grid.width as usize * grid.height as usize;
        if law.validate().is_err() || !(res > 0.0 && res.is_finite()) || grid.cells.len() < cells {
            return false;
        }
        let normal = Point2::new(-tangent.y, tangent.x);
        let point = |along: f64, across: f64| {
            Point2::new(
                at.x + along * tangent.x + across * normal.x,
                at.y + along * tangent.y + across * normal.y,
            )
        };
        let (w, h) = (f64::from(grid.width) * res, f64::from(grid.height) * res);
        let inside = |p: Point2| {
            let (x, y) = (p.x - grid.origin.x, p.y - grid.origin.y);
            x >= res && y >= res && x <= w - res && y <= h - res
        };
        let corners = [
            (self.lead_m, reach_m),
            (self.lead_m, -reach_m),
            (-self.trail_m, reach_m),
            (-self.trail_m, -reach_m),
        ];
        if !corners.iter().all(|&(a, b)| inside(point(a, b))) {
            return false;
        }
        let slice = (self.lead_m + self.trail_m) / DISCS as f64;
        let radius = (0.5 * slice).hypot(reach_m);
        // A nanometre more for the walks' rounding at the rectangle's edge.
        let need = radius + res * std::f64::consts::SQRT_2 + 1e-9;
        (0..DISCS).all(|k| {
            let centre = point(-self.trail_m + slice * (k as f64 + 0.5), 0.0);
            grid.cost_at(centre)
                .and_then(|c| law.distance_above(c))
                .is_some_and(|d| d >= need)
        })
    }

    /// The first index of `path` at which the forklift, its axis along the path's local
    /// direction, does not pass [`FootprintCheck::body_fits`]; `None` when it fits all along.
    /// The direction at a point is that of the chord from the point `half` places before it to
    /// the one `half` places after (clipped at the ends), so that a path of grid-spaced points
    /// reads as the heading it follows, not as its last cell's staircase.
    pub fn first_misfit(&self, grid: &CostGrid, path: &[Point2], half: usize) -> Option<usize> {
        let n = path.len();
        if n < 2 {
            return None;
        }
        (0..n).find(|&i| {
            let (a, b) = (path[i.saturating_sub(half)], path[(i + half).min(n - 1)]);
            let len = a.dist(b);
            len > 1e-9
                && !self.body_fits(
                    grid,
                    path[i],
                    Point2::new((b.x - a.x) / len, (b.y - a.y) / len),
                )
        })
    }
}

/// Why a path cannot be followed as it is ([`FootprintCheck::misfit`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Misfit {
    /// The forklift's body does not fit beside this point of the path.
    Footprint(usize),
    /// The path leaves in a direction this far from the forklift's heading, rad.
    StartHeading(f64),
}

/// A path may leave at most this far from the forklift's heading, rad: the tracker's linear
/// corners are conservative up to its default `theta_max_rad` of 0.30.
pub const START_HEADING_RAD: f64 = 0.30;

/// Arc length of one move of the pose search, m.
pub const STEP_M: f64 = 0.25;
/// The curvatures of the moves, 1/m: straight, and two arcs each way. 1/m is half the
/// tracker's limit, so that it keeps room to correct.
pub const CURVATURES: [f64; 5] = [0.0, 0.5, -0.5, 1.0, -1.0];
/// Side of a cell of the search's closed set, m.
const KEY_M: f64 = 0.1;
/// Heading bins of the closed set (7.5° each).
const HEADINGS: usize = 48;
/// Extra cost per metre per 1/m of curvature: a straight path is preferred to a wavy one.
const TURN_WEIGHT: f64 = 0.3;
/// Extra cost of changing curvature between moves, per 1/m.
const CHANGE_WEIGHT: f64 = 0.1;
/// Weight of the heuristic (straight-line distance): above 1 the search is greedier.
const HEURISTIC_WEIGHT: f64 = 1.3;
/// The path may end at a heading this far from the corridor's direction, rad.
const END_HEADING_RAD: f64 = PI / 4.0;
/// Within this much travel from the start, a pose may be as close to obstacles as the start
/// pose is (disc by disc), m.
const NEAR_START_M: f64 = 0.75;
/// How far behind the start along the corridor's direction a pose may lie, m.
const BEHIND_M: f64 = 0.3;
/// A turn in place at the start ([`PoseRequest::turn_in_place`]) goes in steps of one heading
/// bin of the closed set (7.5°), at most this many each way (90°).
const TURN_STEPS: usize = 12;
/// The body is tested every this much of a turn in place, rad: a disc 0.9 m from the control
/// point moves 2 cm between two tests.
const TURN_CHECK_RAD: f64 = 0.02;
/// Cost of a turn in place, m per rad: more than the 0.3 m an arc of 1/m adds per rad
/// ([`TURN_WEIGHT`]), so that the search arcs where an arc fits and turns where none does.
const TURN_COST_M_PER_RAD: f64 = 1.0;
/// Cost of starting with a turn at all, m (the stop, and the turn's time).
const TURN_START_COST_M: f64 = 0.5;

/// What the pose search is asked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseRequest {
    /// Where the forklift is.
    pub start: Pose2,
    /// Where to go (inside the grid).
    pub goal: Point2,
    /// Unit direction of the corridor: poses stay forward of the start along it, and the path
    /// ends heading along it (within 45°).
    pub direction: Point2,
    /// How close to `goal` the path must end, m.
    pub goal_tolerance_m: f64,
    /// The control point's cell rule (the cell search's).
    pub rule: Traversability,
    /// Cost of a free cell per cell crossed (the cell search's `neutral_cost`): a metre over a
    /// cell of cost `c` costs `(neutral + c) / neutral` m.
    pub neutral_cost: u32,
    /// Most poses expanded before the search gives up.
    pub max_expansions: u32,
    /// The forklift stands: the path may start with a turn in place ([`PlanResult::turn_first`]),
    /// tested every [`TURN_CHECK_RAD`] of the way round.
    pub turn_in_place: bool,
}

/// A heading, rad, with its sine and cosine: each pose's computed once, for its moves and its
/// footprint test.
#[derive(Debug, Clone, Copy, Default)]
struct Heading {
    yaw: f64,
    sin: f64,
    cos: f64,
}

impl Heading {
    fn new(yaw: f64) -> Self {
        let (sin, cos) = yaw.sin_cos();
        Self { yaw, sin, cos }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Node {
    closed: bool,
    g: f64,
    x: f64,
    y: f64,
    heading: Heading,
    curvature: f64,
    travelled: f64,
    parent: u32,
    /// Reached from the start by a turn in place, not a move.
    turned: bool,
}

/// A* over poses with the footprint checked at every move (see the module's documentation),
/// keeping its buffers between calls.
#[derive(Debug, Clone, Default)]
pub struct PoseSearch {
    /// The poses reached, in the order they were first reached.
    nodes: Vec<Node>,
    /// Closed-set key → (the search's stamp, index in `nodes`): valid only with the current
    /// stamp, so a search clears nothing (1.9 MB for the default 10 m window).
    slots: Vec<(u32, u32)>,
    stamp: u32,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
    chain: Vec<u32>,
}

/// The closed-set key of a pose, or `None` off the grid.
fn key(grid: &CostGrid, x: f64, y: f64, yaw: f64, kw: u32, kh: u32) -> Option<u32> {
    let fx = (x - grid.origin.x) / KEY_M;
    let fy = (y - grid.origin.y) / KEY_M;
    if !(fx >= 0.0 && fy >= 0.0 && fx < f64::from(kw) && fy < f64::from(kh)) {
        return None;
    }
    let h = ((yaw.rem_euclid(TAU) / TAU * HEADINGS as f64).round() as usize) % HEADINGS;
    Some(((fy as u32 * kw + fx as u32) * HEADINGS as u32) + h as u32)
}

/// The heap's order of an A* estimate `f` (micrometres: a total order on the floats).
fn order(f: f64) -> u64 {
    (f.max(0.0) * 1e6) as u64
}

/// The pose after driving `len` along an arc of `curvature` from `(x, y)` heading `h`.
fn arc(x: f64, y: f64, h: Heading, curvature: f64, len: f64) -> (f64, f64, Heading) {
    if curvature.abs() < 1e-9 {
        return (x + len * h.cos, y + len * h.sin, h);
    }
    let h2 = Heading::new(h.yaw + curvature * len);
    (
        x + (h2.sin - h.sin) / curvature,
        y - (h2.cos - h.cos) / curvature,
        h2,
    )
}

impl PoseSearch {
    /// Searches a path for `request` on `grid` whose every pose passes `check`, into `out`
    /// (status [`PlanStatus::Found`] with the path from the start, points [`STEP_M`] / 5
    /// apart along the arcs, and the expansions); `false`, with `out` untouched, when there is
    /// none within the expansion cap.
    pub fn search(
        &mut self,
        grid: &CostGrid,
        check: &FootprintCheck,
        request: &PoseRequest,
        out: &mut PlanResult,
    ) -> bool {
        let res = grid.resolution_m;
        let kw = ((f64::from(grid.width) * res) / KEY_M).ceil() as u32;
        let kh = ((f64::from(grid.height) * res) / KEY_M).ceil() as u32;
        self.nodes.clear();
        let keys = kw as usize * kh as usize * HEADINGS;
        if self.slots.len() < keys {
            self.slots.resize(keys, (0, 0));
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.slots.fill((0, 0));
            self.stamp = 1;
        }
        let stamp = self.stamp;
        self.heap.clear();
        let PoseRequest {
            start,
            goal,
            direction: d,
            ..
        } = *request;
        let Some(k0) = key(grid, start.x, start.y, start.yaw, kw, kh) else {
            return false;
        };
        let neutral = f64::from(request.neutral_cost.max(1));
        let h = |x: f64, y: f64| HEURISTIC_WEIGHT * (goal.x - x).hypot(goal.y - y);
        self.nodes.push(Node {
            closed: false,
            g: 0.0,
            x: start.x,
            y: start.y,
            heading: Heading::new(start.yaw),
            curvature: 0.0,
            travelled: 0.0,
            parent: 0,
            turned: false,
        });
        self.slots[k0 as usize] = (stamp, 0);
        self.heap.push(Reverse((order(h(start.x, start.y)), 0)));
        let behind = |x: f64, y: f64| (x - start.x) * d.x + (y - start.y) * d.y < -BEHIND_M;
        let dir_yaw = d.y.atan2(d.x);
        let cell_ok = |x: f64, y: f64| {
            grid.cost_at(Point2::new(x, y))
                .is_some_and(|c| request.rule.allows(c))
        };
        let near = check.limits_near(grid, start);
        let far = [check.max_cost; DISCS];
        if request.turn_in_place {
            self.push_turns(grid, check, &near, start, h(start.x, start.y), (kw, kh));
        }
        let mut expansions = 0u32;
        let mut reached = None;
        while let Some(Reverse((_, k))) = self.heap.pop() {
            let n = self.nodes[k as usize];
            if n.closed {
                continue;
            }
            self.nodes[k as usize].closed = true;
            if (n.x - goal.x).hypot(n.y - goal.y) <= request.goal_tolerance_m
                && wrap_angle(n.heading.yaw - dir_yaw).abs() <= END_HEADING_RAD
            {
                reached = Some(k);
                break;
            }
            if expansions >= request.max_expansions {
                break;
            }
            expansions += 1;
            for &c in &CURVATURES {
                let (x, y, heading) = arc(n.x, n.y, n.heading, c, STEP_M);
                if behind(x, y) || !cell_ok(x, y) {
                    continue;
                }
                let (mx, my, mid) = arc(n.x, n.y, n.heading, c, 0.5 * STEP_M);
                let travelled = n.travelled + STEP_M;
                let limit = if travelled <= NEAR_START_M {
                    &near
                } else {
                    &far
                };
                if !cell_ok(mx, my)
                    || !check.fits_below(grid, mx, my, mid, limit)
                    || !check.fits_below(grid, x, y, heading, limit)
                {
                    continue;
                }
                let Some(m) = key(grid, x, y, heading.yaw, kw, kh) else {
                    continue;
                };
                let cell = grid.cost_at(Point2::new(x, y)).unwrap_or(cost::FREE);
                let cell = if cell == cost::UNKNOWN {
                    request.rule.threshold
                } else {
                    cell
                };
                let g = n.g
                    + STEP_M * (neutral + f64::from(cell)) / neutral
                    + TURN_WEIGHT * c.abs() * STEP_M
                    + CHANGE_WEIGHT * (c - n.curvature).abs();
                let node = Node {
                    closed: false,
                    g,
                    x,
                    y,
                    heading,
                    curvature: c,
                    travelled,
                    parent: k,
                    turned: false,
                };
                let slot = &mut self.slots[m as usize];
                let i = if slot.0 == stamp {
                    let i = slot.1;
                    let old = &mut self.nodes[i as usize];
                    if old.closed || old.g <= g {
                        continue;
                    }
                    *old = node;
                    i
                } else {
                    let i = self.nodes.len() as u32;
                    *slot = (stamp, i);
                    self.nodes.push(node);
                    i
                };
                self.heap.push(Reverse((order(g + h(x, y)), i)));
            }
        }
        let Some(end) = reached else {
            return false;
        };
        self.chain.clear();
        let mut k = end;
        while k != 0 {
            self.chain.push(k);
            k = self.nodes[k as usize].parent;
        }
        out.path.clear();
        out.cells.clear();
        out.path.push(start.position());
        out.turn_first = None;
        // Each move again in five points along its arc, from its parent's pose; a turn in place
        // adds no point, only the heading the next move leaves on.
        let mut from = (start.x, start.y, Heading::new(start.yaw));
        for &k in self.chain.iter().rev() {
            let n = self.nodes[k as usize];
            if n.turned {
                out.turn_first = Some(wrap_angle(n.heading.yaw));
                from = (n.x, n.y, n.heading);
                continue;
            }
            for j in 1..=5 {
                let (x, y, _) = arc(from.0, from.1, from.2, n.curvature, STEP_M * j as f64 / 5.0);
                out.path.push(Point2::new(x, y));
            }
            from = (n.x, n.y, n.heading);
        }
        let last = self.nodes[end as usize];
        out.status = PlanStatus::Found;
        out.target = Point2::new(last.x, last.y);
        out.expansions = expansions;
        out.cost = (last.g * 1000.0) as u32;
        out.rule = request.rule;
        true
    }

    /// The start's turns in place: one heading bin at a time each way, as far as the body stays
    /// clear (by the start's own limits) at every [`TURN_CHECK_RAD`] of the way, each a node whose
    /// moves the search then tries like the start's.
    fn push_turns(
        &mut self,
        grid: &CostGrid,
        check: &FootprintCheck,
        limits: &[u8; DISCS],
        start: Pose2,
        h0: f64,
        (kw, kh): (u32, u32),
    ) {
        let bin = TAU / HEADINGS as f64;
        let checks = (bin / TURN_CHECK_RAD).ceil() as usize;
        for sign in [1.0, -1.0] {
            for step in 1..=TURN_STEPS {
                let swept = (1..=checks).all(|j| {
                    let a = (step as f64 - 1.0 + j as f64 / checks as f64) * bin;
                    let h = Heading::new(start.yaw + sign * a);
                    check.fits_below(grid, start.x, start.y, h, limits)
                });
                if !swept {
                    break;
                }
                let turn = step as f64 * bin;
                let yaw = start.yaw + sign * turn;
                let Some(m) = key(grid, start.x, start.y, yaw, kw, kh) else {
                    break;
                };
                if self.slots[m as usize].0 == self.stamp {
                    continue; // the start's own bin
                }
                let g = TURN_START_COST_M + TURN_COST_M_PER_RAD * turn;
                let i = self.nodes.len() as u32;
                self.slots[m as usize] = (self.stamp, i);
                self.nodes.push(Node {
                    closed: false,
                    g,
                    x: start.x,
                    y: start.y,
                    heading: Heading::new(yaw),
                    curvature: 0.0,
                    travelled: 0.0,
                    parent: 0,
                    turned: true,
                });
                self.heap.push(Reverse((order(g + h0), i)));
            }
        }
    }
}
