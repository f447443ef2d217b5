//! The planner as a dataflow operator. One `path` per FSM `state`: in Avoid (and in Stop, to
//! see when a way opens) it plans from the robot to the mission's goal on the latest grid; in
//! every other state it sends an empty path with status `idle`, so the tracker downstream always
//! gets exactly one path per state and never acts on a stale one.
//!
//! A path is kept while it stays good — the robot within [`HOLD_DEVIATION_M`] of it, every cell
//! ahead still below the threshold, at least [`REPLAN_REMAINING_M`] of it left (or it ends at the
//! goal) — and re-sent with the new stamp: the tracker then follows one steady path over its
//! horizon instead of one that starts anew under the robot every cycle (the paper's point about
//! paths that fluctuate over the CLMPC horizon, section 4.2.2). A new plan starts with a short
//! lead-in along the robot's heading ([`LEAD_IN_M`]), so it leaves the robot tangent to where it
//! is going.

use flow::{NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use msgs::{
    CostGrid, Frame, Header, Mission, MsgKind, MsgRef, NavState, Odometry, Path, PlanStatus,
    Point2, boxed_copy, zeroed_box,
};

use crate::{DEFAULT_PATH_SPACING_M, PlanRequest, Planner, PlannerParams, fill_path};

/// Ports of the `planner` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "planner",
    summary: "A* on the costmap (eq. 2, section 2.3) toward the goal, in Avoid and Stop; one path per state",
    inputs: &[
        Port::required("grid", MsgKind::Grid),
        Port::required("pose", MsgKind::Odometry),
        Port::required("mission", MsgKind::Mission),
        Port::required("state", MsgKind::FsmState),
    ],
    outputs: &[Port::required("path", MsgKind::Path)],
};

/// A held path is dropped once the robot is farther than this from it, m.
pub const HOLD_DEVIATION_M: f64 = 0.25;
/// A held path that does not end at the goal is extended once less than this is left, m.
pub const REPLAN_REMAINING_M: f64 = 3.0;
/// A new plan starts this far ahead of the robot along its heading (when that is free), m.
pub const LEAD_IN_M: f64 = 0.5;
/// The waypoint of a plan: this far ahead along the corridor centre (or the goal, if nearer), m.
/// It stays inside the default 10 m window, so "not reached" means blocked, never clipped.
pub const WAYPOINT_AHEAD_M: f64 = 4.0;
/// A path to a sub-target (the waypoint is blocked) ends this much short of it, m: the forklift
/// waits far enough back to swing round the obstacle once it goes (Figure 15).
pub const STANDOFF_M: f64 = 1.0;
/// A sub-target path shorter than this (after the standoff) means the way ahead is blocked here:
/// reported as `no_path`, so the FSM stops and waits.
pub const MIN_PROGRESS_M: f64 = 0.3;

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let params: PlannerParams = ctx.params()?;
    let planner =
        Planner::new(params).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(PlannerOp {
        planner,
        grid: None,
        pose: None,
        mission: None,
        held: None,
        seq: 0,
        failures: 0,
    }))
}

struct PlannerOp {
    planner: Planner,
    grid: Option<Box<CostGrid>>,
    pose: Option<Odometry>,
    mission: Option<Mission>,
    /// The last good plan, kept while it stays good.
    held: Option<Box<Path>>,
    seq: u64,
    /// Plans that ended in an error (bad grid, start outside it): sent as `no_path`.
    failures: u64,
}

impl PlannerOp {
    /// Whether the held path can be followed on: the robot near it, the rest of it free and long
    /// enough.
    fn hold_ok(&self, held: &Path) -> bool {
        let (Some(grid), Some(pose)) = (&self.grid, &self.pose) else {
            return false;
        };
        let here = pose.pose.position();
        let Some(proj) = msgs::polyline::project(&held.points, here) else {
            return false;
        };
        if proj.lateral_m.abs() > HOLD_DEVIATION_M {
            return false;
        }
        let rule = self.planner.params().traversability(&grid.inflation);
        let mut s = 0.0;
        let mut left = 0.0;
        for w in held.points.windows(2) {
            let len = w[0].dist(w[1]);
            s += len;
            if s < proj.s_m {
                continue;
            }
            left += len;
            match grid.cost_at(w[1]) {
                Some(c) if rule.allows(c) => {}
                Some(_) => return false,
                None => break, // beyond the window: nothing known against it
            }
        }
        let at_goal = self
            .mission
            .is_some_and(|m| held.target.dist(m.goal) < 0.01);
        at_goal || left >= REPLAN_REMAINING_M
    }

    fn plan(&mut self, out: &mut Path) {
        let (Some(grid), Some(pose), Some(mission)) = (&self.grid, &self.pose, &self.mission)
        else {
            out.status = PlanStatus::NoPath;
            return;
        };
        let here = pose.pose.position();
        let direction = msgs::polyline::project(&mission.corridor.centre, here)
            .map(|p| Point2::new(p.heading_rad.cos(), p.heading_rad.sin()))
            .unwrap_or_default();
        // Lead in along the heading when the cell there is free, so the path leaves the robot
        // tangent to its heading.
        let rule = self.planner.params().traversability(&grid.inflation);
        let ahead = pose.pose.transform(Point2::new(LEAD_IN_M, 0.0));
        let lead_in = grid.cost_at(ahead).is_some_and(|c| rule.allows(c))
            && forklift::free_distance_until(
                grid,
                here,
                Point2::new(ahead.x - here.x, ahead.y - here.y),
                LEAD_IN_M,
                |c| !rule.allows(c),
            ) >= LEAD_IN_M - grid.resolution_m;
        let start = if lead_in { ahead } else { here };
        let centre = &mission.corridor.centre;
        let waypoint = match (
            msgs::polyline::project(centre, here),
            msgs::polyline::project(centre, mission.goal),
        ) {
            (Some(h), Some(g)) if h.s_m + WAYPOINT_AHEAD_M < g.s_m => {
                msgs::polyline::point_at(centre, h.s_m + WAYPOINT_AHEAD_M).unwrap_or(mission.goal)
            }
            _ => mission.goal,
        };
        let request = PlanRequest {
            start,
            goal: waypoint,
            direction,
            lead_in_from: lead_in.then_some(here),
        };
        match self.planner.plan(grid, &request) {
            Ok(result) => {
                out.status = result.status;
                out.expansions = result.expansions;
                out.target = result.target;
                let mut tail: Box<Path> = zeroed_box();
                if fill_path(&mut tail, result, grid, DEFAULT_PATH_SPACING_M).is_err()
                    || out.points.extend_from_slice(&tail.points).is_err()
                {
                    out.points.clear();
                    out.status = PlanStatus::NoPath;
                }
                if out.status == PlanStatus::SubTarget {
                    let keep = msgs::polyline::length(&out.points) - STANDOFF_M;
                    match msgs::polyline::point_at(&out.points, keep) {
                        Some(end) if keep >= MIN_PROGRESS_M => {
                            truncate(&mut out.points, keep, end);
                            out.target = end;
                        }
                        _ => {
                            out.points.clear();
                            out.status = PlanStatus::NoPath;
                        }
                    }
                }
            }
            Err(e) => {
                self.failures += 1;
                out.status = e.status();
            }
        }
    }
}

/// Cuts `points` at arc length `s_m`, ending at `end` (the point there).
fn truncate(points: &mut msgs::FixedVec<Point2, { msgs::MAX_PATH_POINTS }>, s_m: f64, end: Point2) {
    let mut s = 0.0;
    let mut n = 1;
    for w in points.windows(2) {
        s += w[0].dist(w[1]);
        if s >= s_m {
            break;
        }
        n += 1;
    }
    let n = n.min(points.len());
    let _ = points.resize(n, end);
    let _ = points.push(end);
}

impl Operator for PlannerOp {
    fn on_input(&mut self, input: &str, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            ("grid", MsgRef::Grid(g)) => msgs::keep_latest(&mut self.grid, g),
            ("pose", MsgRef::Odometry(o)) => self.pose = Some(*o),
            ("mission", MsgRef::Mission(m)) => self.mission = Some(*m),
            ("state", MsgRef::FsmState(s)) => {
                let mut path: Box<Path> = zeroed_box();
                path.header = Header::new(s.header.stamp_ns, self.seq, Frame::Map);
                self.seq += 1;
                if matches!(s.state, NavState::Avoid | NavState::Stop) {
                    match self.held.take().filter(|h| self.hold_ok(h)) {
                        Some(h) => {
                            let header = path.header;
                            msgs::copy_into(&mut *path, &h);
                            path.header = header;
                            self.held = Some(h);
                        }
                        None => {
                            self.plan(&mut path);
                            // Only a path to the waypoint is kept: behind a blockage, look again every cycle.
                            if path.status == PlanStatus::Found {
                                self.held = Some(boxed_copy(&*path));
                            }
                        }
                    }
                } else {
                    self.held = None;
                }
                out.send("path", path);
            }
            (_, m) => return Err(OpError::unexpected(input, m)),
        }
        Ok(())
    }
}
