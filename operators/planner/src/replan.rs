//! The planner's replan policy around A*: when the path it sent last is kept, where a new plan
//! starts, what it aims at, and how a path to a sub-target ends.
//!
//! A path is kept while it stays good — the robot within [`ReplanPolicy::hold_deviation_m`] of
//! it, every cell ahead still below the threshold, at least [`ReplanPolicy::replan_remaining_m`]
//! of it left (or it ends at the goal) — so that the tracker follows one steady path over its
//! horizon instead of one that starts anew under the robot every cycle (the fluctuating paths
//! of section 4.2.2). A new plan starts with a short lead-in along the robot's heading
//! ([`ReplanPolicy::lead_in_m`]), so that it leaves the robot tangent to where it is going, and
//! aims at a waypoint on the corridor centre ([`ReplanPolicy::waypoint_ahead_m`]).
//!
//! Pure: the caller keeps the latest grid, pose and mission and hands them over as [`Known`].

use msgs::cost;
use msgs::{
    CostGrid, Mission, NavState, Odometry, Path, PlanStatus, Point2, boxed_copy, zeroed_box,
};

use forklift::Footprint;

use crate::pose::{FootprintCheck, PoseRequest, PoseSearch};
use crate::space::unit_direction;
use crate::{DEFAULT_PATH_SPACING_M, PlanRequest, PlanResult, Planner, Traversability, fill_path};

/// Path points either side of a point whose chord gives the heading the footprint is checked at
/// (0.10 m either side at the 0.05 m cells).
const MISFIT_HALF: usize = 2;
/// Most poses the search over poses expands in one plan (about 35 ms on one core of the
/// reference machine when it finds nothing).
pub const POSE_EXPANSIONS: u32 = 15_000;
/// After a search over poses that found nothing, this many plans go by before the next one
/// from the same place.
pub const POSE_RETRY_PLANS: u32 = 10;
/// "The same place" of [`POSE_RETRY_PLANS`]: within this distance, m.
pub const POSE_RETRY_MOVED_M: f64 = 0.05;

/// [`ReplanPolicy::hold_deviation_m`]'s default, m.
pub const HOLD_DEVIATION_M: f64 = 0.25;
/// [`ReplanPolicy::replan_remaining_m`]'s default, m.
pub const REPLAN_REMAINING_M: f64 = 3.0;
/// [`ReplanPolicy::lead_in_m`]'s default, m.
pub const LEAD_IN_M: f64 = 0.5;
/// [`ReplanPolicy::waypoint_ahead_m`]'s default, m.
pub const WAYPOINT_AHEAD_M: f64 = 4.0;
/// [`ReplanPolicy::standoff_m`]'s default, m.
pub const STANDOFF_M: f64 = 1.0;
/// [`ReplanPolicy::min_progress_m`]'s default, m.
pub const MIN_PROGRESS_M: f64 = 0.3;
/// [`ReplanPolicy::backout_m`]'s default, m: a footprint's length and a little, so that the
/// forklift comes back to where its whole body stood a moment before.
pub const BACKOUT_M: f64 = 1.5;
/// A back-out path's first leg is at least this long, m.
const BACKOUT_LEAVE_M: f64 = 0.2;
/// Spacing of the driven path the planner keeps for backing out, m.
pub const TRAIL_SPACING_M: f64 = 0.05;
/// Half the box-blur window the back-out path is smoothed with, in trail points (0.5 m a side).
///
/// The trail is the pose every 5 cm with the pose's noise in it, a centimetre or two: tracked as
/// it is, its chords turn by tenths of a radian within 5 cm, curvatures of several rad/m, more
/// than the truck can steer, and the tracker's first input sits at its curvature limit on
/// whichever side the last kink pointed — a back-out that turns off its trail and into a wall.
const BACKOUT_BLUR_HALF: usize = 10;
/// Every how many trail points the smoothed back-out path keeps one (0.2 m apart).
const BACKOUT_KEEP_EVERY: usize = 4;
/// Points of the driven path kept (10 m at [`TRAIL_SPACING_M`]).
pub const TRAIL_POINTS: usize = 200;

/// When to plan again, and where a plan starts and ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplanPolicy {
    /// A held path is dropped once the robot is farther than this from it, m.
    pub hold_deviation_m: f64,
    /// A held path that does not end at the goal is replanned once less than this is left, m
    /// (the default 3.0 is longer than the tracker's default 2.0 m horizon, so that the horizon
    /// does not run off the path's end).
    pub replan_remaining_m: f64,
    /// A new plan starts this far ahead of the robot along its heading, when that is free, m.
    pub lead_in_m: f64,
    /// The waypoint of a plan: this far ahead along the corridor centre (or the goal, if
    /// nearer), m. It stays inside the default 10 m grid window, so "not reached" means blocked,
    /// never clipped.
    pub waypoint_ahead_m: f64,
    /// A path to a sub-target (the waypoint is blocked) ends this much short of it, m: the
    /// forklift waits far enough back to swing round the obstacle once it goes (Figure 15).
    pub standoff_m: f64,
    /// A sub-target path shorter than this after the standoff means the way ahead is blocked
    /// here: reported as `no_path`, so that the FSM stops and waits, m.
    pub min_progress_m: f64,
    /// How far a back-out (Recover) goes back along the driven path, m.
    pub backout_m: f64,
}

impl Default for ReplanPolicy {
    fn default() -> Self {
        ReplanPolicy {
            hold_deviation_m: HOLD_DEVIATION_M,
            replan_remaining_m: REPLAN_REMAINING_M,
            lead_in_m: LEAD_IN_M,
            waypoint_ahead_m: WAYPOINT_AHEAD_M,
            standoff_m: STANDOFF_M,
            min_progress_m: MIN_PROGRESS_M,
            backout_m: BACKOUT_M,
        }
    }
}

/// What the planner knows when the FSM's state arrives: the latest of each input.
#[derive(Debug, Clone, Copy, Default)]
pub struct Known<'a> {
    /// The cost grid.
    pub grid: Option<&'a CostGrid>,
    /// The pose.
    pub pose: Option<&'a Odometry>,
    /// The mission.
    pub mission: Option<&'a Mission>,
}

/// A* with its replan policy: one path per FSM state.
pub struct LocalPlanner {
    planner: Planner,
    policy: ReplanPolicy,
    /// The last good plan, kept while it stays good.
    held: Option<Box<Path>>,
    /// Plans that ended in an error (bad grid, start outside it): sent as `no_path`.
    failures: u64,
    /// The search over poses, for where the cell path does not fit the footprint.
    poses: PoseSearch,
    /// Its last path.
    posed: PlanResult,
    /// Plans whose path came from the search over poses.
    pose_paths: u64,
    /// Plans to go before the next search over poses ([`POSE_RETRY_PLANS`]), and where the
    /// last one that found nothing started.
    pose_wait: u32,
    pose_failed_at: Option<Point2>,
    /// The driven path, oldest first ([`LocalPlanner::record`]).
    trail: Vec<Point2>,
    /// The back-out path of the current Recover.
    backout: Option<Box<Path>>,
    /// The cell rule of the last plan's path (a path over poses may pass closer to obstacles
    /// than the cell search's threshold: its footprint was checked instead).
    last_rule: Option<Traversability>,
    /// The FSM's state at the last call.
    last_state: Option<NavState>,
}

impl LocalPlanner {
    /// `planner` under `policy`.
    pub fn new(planner: Planner, policy: ReplanPolicy) -> Self {
        LocalPlanner {
            planner,
            policy,
            held: None,
            failures: 0,
            poses: PoseSearch::default(),
            posed: PlanResult::default(),
            pose_paths: 0,
            pose_wait: 0,
            pose_failed_at: None,
            trail: Vec::with_capacity(TRAIL_POINTS),
            backout: None,
            last_rule: None,
            last_state: None,
        }
    }

    /// Plans whose path came from the search over poses (the cell path did not fit the
    /// footprint) so far.
    pub fn pose_paths(&self) -> u64 {
        self.pose_paths
    }

    /// Plans that ended in an error so far.
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// Whether a path is held now.
    pub fn holds(&self) -> bool {
        self.held.is_some()
    }
}

impl LocalPlanner {
    /// The path for the FSM's state `state` into `path` (its header left to the caller): in
    /// Avoid and Stop the held path while it stays good (none on entering Stop), else a new
    /// plan (kept if it reaches the waypoint); in Recover the back-out path, made once when Recover begins
    /// ([`ReplanPolicy::backout_m`] of the driven path); in any other state an empty `idle`
    /// path, and nothing held. The driven path is recorded from every state's pose.
    pub fn on_state(&mut self, state: NavState, known: &Known<'_>, path: &mut Path) {
        self.record(state, known);
        // A stop is planned from afresh: the path held till then could not be followed (the
        // tracker stopped on it), and from standing the search may turn in place.
        if state == NavState::Stop && self.last_state != Some(NavState::Stop) {
            self.held = None;
        }
        self.last_state = Some(state);
        if state == NavState::Recover {
            self.held = None;
            if self.backout.is_none() {
                self.backout = Some(self.back_out_path(known));
            }
            if let Some(b) = &self.backout {
                let header = path.header;
                msgs::copy_into(path, b);
                path.header = header;
            }
            return;
        }
        self.backout = None;
        if matches!(state, NavState::Avoid | NavState::Stop) {
            match self.held.take().filter(|h| self.hold_ok(known, h)) {
                Some(h) => {
                    let header = path.header;
                    msgs::copy_into(path, &h);
                    path.header = header;
                    self.held = Some(h);
                }
                None => {
                    self.plan(known, state == NavState::Stop, path);
                    // Only a path to the waypoint is kept: behind a blockage, look again every
                    // cycle.
                    if path.status == PlanStatus::Found {
                        self.held = Some(boxed_copy(path));
                    }
                }
            }
        } else if state == NavState::Rotate
            && let Some(h) = &mut self.held
        {
            // Turning in place towards the held path (it asked for the turn): it is followed
            // once the forklift faces it, without asking again.
            h.turn_first = false;
            h.turn_yaw_rad = 0.0;
        } else {
            self.held = None;
        }
    }

    /// Keeps the driven path: the forklift's positions [`TRAIL_SPACING_M`] apart, the last
    /// [`TRAIL_POINTS`] of them. Backing out (Recover) takes back the points it passes, so the
    /// trail ends where the forklift is.
    fn record(&mut self, state: NavState, known: &Known<'_>) {
        let Some(pose) = known.pose else {
            return;
        };
        let here = pose.pose.position();
        if state == NavState::Recover {
            while self.trail.len() >= 2 {
                let n = self.trail.len();
                if here.dist(self.trail[n - 2]) < here.dist(self.trail[n - 1]) {
                    self.trail.pop();
                } else {
                    break;
                }
            }
            return;
        }
        if self
            .trail
            .last()
            .is_none_or(|last| last.dist(here) >= TRAIL_SPACING_M)
        {
            if self.trail.len() == TRAIL_POINTS {
                self.trail.remove(0);
            }
            self.trail.push(here);
        }
    }

    /// The back-out path: from the forklift back along the driven path, up to
    /// [`ReplanPolicy::backout_m`]; status `found`, or `no_path` when less than
    /// [`ReplanPolicy::min_progress_m`] of driven path is known.
    fn back_out_path(&self, known: &Known<'_>) -> Box<Path> {
        let mut out: Box<Path> = zeroed_box();
        out.status = PlanStatus::NoPath;
        let Some(pose) = known.pose else {
            return out;
        };
        let here = pose.pose.position();
        let mut last = here;
        let mut length = 0.0;
        let _ = out.points.push(here);
        for &p in self.trail.iter().rev() {
            let step = last.dist(p);
            // The last few points of the trail may scatter around a forklift that crept or
            // stood (its position's noise): the path leaves along where it came from.
            if step < 1e-6 || (length == 0.0 && step < BACKOUT_LEAVE_M) {
                continue;
            }
            if length + step >= self.policy.backout_m {
                let t = (self.policy.backout_m - length) / step;
                let end = Point2::new(last.x + t * (p.x - last.x), last.y + t * (p.y - last.y));
                if out.points.push(end).is_ok() {
                    length = self.policy.backout_m;
                }
                break;
            }
            if out.points.push(p).is_err() {
                break;
            }
            length += step;
            last = p;
        }
        if length >= self.policy.min_progress_m {
            smooth_backout(&mut out, known.grid);
            out.status = PlanStatus::Found;
            out.target = *out.points.last().unwrap_or(&here);
        } else {
            out.points.clear();
        }
        out
    }

    /// Whether the held path can be followed on: the robot near it, the rest of it free and long
    /// enough.
    fn hold_ok(&self, known: &Known<'_>, held: &Path) -> bool {
        let (Some(grid), Some(pose)) = (known.grid, known.pose) else {
            return false;
        };
        let here = pose.pose.position();
        let Some(proj) = msgs::polyline::project(&held.points, here) else {
            return false;
        };
        if proj.lateral_m.abs() > self.policy.hold_deviation_m {
            return false;
        }
        let rule = self
            .last_rule
            .unwrap_or_else(|| self.planner.params().traversability(&grid.inflation));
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
        let at_goal = known
            .mission
            .is_some_and(|m| held.target.dist(m.goal) < 0.01);
        at_goal || left >= self.policy.replan_remaining_m
    }

    /// A new plan into `out`. `stopped`: the FSM is in Stop; if the forklift also stands, the
    /// search over poses goes first (turning in place where it must), since the cell path is
    /// what the tracker stopped on, or what a back-out came back from.
    fn plan(&mut self, known: &Known<'_>, stopped: bool, out: &mut Path) {
        let (Some(grid), Some(pose), Some(mission)) = (known.grid, known.pose, known.mission)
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
        let lead_in_m = self.policy.lead_in_m;
        let ahead = pose.pose.transform(Point2::new(lead_in_m, 0.0));
        let lead_in = grid.cost_at(ahead).is_some_and(|c| rule.allows(c))
            && forklift::free_distance_until(
                grid,
                here,
                Point2::new(ahead.x - here.x, ahead.y - here.y),
                lead_in_m,
                |c| !rule.allows(c),
            ) >= lead_in_m - grid.resolution_m;
        let start = if lead_in { ahead } else { here };
        let centre = &mission.corridor.centre;
        let waypoint = match (
            msgs::polyline::project(centre, here),
            msgs::polyline::project(centre, mission.goal),
        ) {
            (Some(h), Some(g)) if h.s_m + self.policy.waypoint_ahead_m < g.s_m => {
                msgs::polyline::point_at(centre, h.s_m + self.policy.waypoint_ahead_m)
                    .unwrap_or(mission.goal)
            }
            _ => mission.goal,
        };
        // Where the centre line turns between the robot and its waypoint (a bend, an L's
        // corner), "forward" is between the two legs' directions: the search may head down the
        // next leg, and a sub-target's progress counts along it too.
        let direction = msgs::polyline::project(centre, waypoint)
            .map(|p| Point2::new(p.heading_rad.cos(), p.heading_rad.sin()))
            .map_or(direction, |there| {
                Point2::new(direction.x + there.x, direction.y + there.y)
            });
        let request = PlanRequest {
            start,
            goal: waypoint,
            direction,
            lead_in_from: lead_in.then_some(here),
        };
        let neutral_cost = self.planner.params().neutral_cost;
        let goal_tolerance_m = self.planner.params().goal_tolerance_m;
        match self.planner.plan(grid, &request) {
            Ok(cells) => {
                // The cell path where the forklift can follow it as it is; else, and where the
                // cell search could not reach the waypoint, a path over poses from the robot to
                // the waypoint (or where the cell path ends), if there is one.
                let check =
                    FootprintCheck::new(&Footprint::for_load(mission.loaded), &grid.inflation);
                let mut result = cells;
                let standing = pose.twist.v.abs() < forklift::STANDING_MPS;
                let followable = matches!(cells.status, PlanStatus::Found | PlanStatus::SubTarget);
                let blocked = cells.status == PlanStatus::SubTarget;
                // A followable cell path is replaced by one over poses where the forklift could
                // not follow it, or where it stands stopped (it is what the tracker stopped on).
                let replace = followable
                    && (stopped && standing
                        || check
                            .misfit(grid, &cells.path, pose.pose.yaw, MISFIT_HALF)
                            .is_some());
                if blocked
                    || replace
                    || matches!(cells.status, PlanStatus::NoPath | PlanStatus::StartBlocked)
                {
                    // Forward as the cell search takes it.
                    let along = unit_direction(direction, here, waypoint);
                    let mut pose_request = PoseRequest {
                        start: pose.pose,
                        goal: waypoint,
                        direction: along,
                        goal_tolerance_m,
                        rule: Traversability {
                            threshold: cost::INSCRIBED - 1,
                            allow_unknown: cells.rule.allow_unknown,
                        },
                        neutral_cost,
                        max_expansions: POSE_EXPANSIONS,
                        turn_in_place: standing,
                    };
                    // Only a waypoint on a cell the cell search may enter is worth a search
                    // over poses: one in an obstacle's inflation is what sub-targets are for.
                    let reachable = grid.cost_at(waypoint).is_some_and(|c| cells.rule.allows(c));
                    // A search that found nothing is tried again from the same place only some
                    // plans later (it costs its whole expansion cap each time); from anywhere
                    // else at once.
                    let here = pose.pose.position();
                    let moved = self
                        .pose_failed_at
                        .is_none_or(|at| at.dist(here) > POSE_RETRY_MOVED_M);
                    let try_now = self.pose_wait == 0 || moved;
                    self.pose_wait = self.pose_wait.saturating_sub(1);
                    let found = try_now
                        && ((reachable
                            && self
                                .poses
                                .search(grid, &check, &pose_request, &mut self.posed))
                            || (replace && {
                                pose_request.goal = cells.target;
                                self.poses
                                    .search(grid, &check, &pose_request, &mut self.posed)
                            }));
                    if try_now && !found {
                        self.pose_wait = POSE_RETRY_PLANS;
                        self.pose_failed_at = Some(here);
                    }
                    if found {
                        if self.posed.target.dist(waypoint) <= goal_tolerance_m {
                            self.posed.status = PlanStatus::Found;
                        } else {
                            self.posed.status = cells.status;
                        }
                        self.pose_paths += 1;
                        result = &self.posed;
                    }
                }
                self.last_rule = Some(result.rule);
                out.status = result.status;
                out.expansions = result.expansions;
                out.target = result.target;
                out.turn_first = result.turn_first.is_some();
                out.turn_yaw_rad = result.turn_first.unwrap_or(0.0);
                let mut tail: Box<Path> = zeroed_box();
                if fill_path(&mut tail, result, grid, DEFAULT_PATH_SPACING_M).is_err()
                    || out.points.extend_from_slice(&tail.points).is_err()
                {
                    out.points.clear();
                    out.status = PlanStatus::NoPath;
                    out.turn_first = false;
                }
                if out.status == PlanStatus::SubTarget {
                    let keep = msgs::polyline::length(&out.points) - self.policy.standoff_m;
                    match msgs::polyline::point_at(&out.points, keep) {
                        Some(end) if keep >= self.policy.min_progress_m => {
                            truncate(&mut out.points, keep, end);
                            out.target = end;
                        }
                        _ => {
                            out.points.clear();
                            out.status = PlanStatus::NoPath;
                            out.turn_first = false;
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

/// The back-out path `out` blurred ([`BACKOUT_BLUR_HALF`], its ends kept, the blur narrowed
/// wherever a segment would cross a lethal cell of `grid`) and thinned to every
/// [`BACKOUT_KEEP_EVERY`]th point (the last one kept). Without a grid it stays as it is.
fn smooth_backout(out: &mut Path, grid: Option<&CostGrid>) {
    let Some(grid) = grid else { return };
    let raw: Vec<Point2> = out.points.iter().copied().collect();
    let not_lethal = Traversability {
        threshold: cost::LETHAL - 1,
        allow_unknown: true,
    };
    let mut blurred = Vec::with_capacity(raw.len());
    crate::smooth::smooth_into(
        &raw,
        0,
        BACKOUT_BLUR_HALF,
        |a, b| crate::segment_clear(grid, not_lethal, a, b),
        &mut crate::smooth::SmoothBuffers::default(),
        &mut blurred,
    );
    let n = blurred.len();
    out.points.clear();
    for (i, &q) in blurred.iter().enumerate() {
        if (i % BACKOUT_KEEP_EVERY == 0 || i + 1 == n) && out.points.push(q).is_err() {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlannerParams;
    use msgs::cost::{self, Inflation};
    use msgs::{Corridor, FixedVec, Frame, Header, Pose2, Twist2};

    const RES: f64 = 0.05;

    /// A free 10 m × 6 m window from (0, −3), every cell whose centre `lethal` names an obstacle.
    fn grid(lethal: impl Fn(Point2) -> bool) -> Box<CostGrid> {
        let mut g: Box<CostGrid> = zeroed_box();
        g.inflation = Inflation::paper(0.40);
        g.origin = Point2::new(0.0, -3.0);
        g.resolution_m = RES;
        g.width = 200;
        g.height = 120;
        g.cells.resize(200 * 120, cost::FREE).unwrap();
        for iy in 0..120 {
            for ix in 0..200 {
                if lethal(g.cell_centre(ix, iy)) {
                    g.cells[(iy * 200 + ix) as usize] = cost::LETHAL;
                }
            }
        }
        g
    }

    /// A straight corridor along +x from 0 to 30 m, goal at `goal_x`.
    fn mission(goal_x: f64) -> Mission {
        let mut m: Box<Mission> = zeroed_box();
        m.id = 1;
        m.corridor = Corridor {
            centre: FixedVec::from_slice(&[Point2::new(0.0, 0.0), Point2::new(30.0, 0.0)]).unwrap(),
            width_m: 3.0,
        };
        m.goal = Point2::new(goal_x, 0.0);
        m.cruise_mps = 1.0;
        *m
    }

    fn pose(x: f64, y: f64) -> Odometry {
        Odometry {
            header: Header::new(0, 0, Frame::Map),
            pose: Pose2::new(x, y, 0.0),
            twist: Twist2::default(),
        }
    }

    fn planner() -> LocalPlanner {
        LocalPlanner::new(
            Planner::new(PlannerParams::default()).unwrap(),
            ReplanPolicy::default(),
        )
    }

    fn path_in(
        p: &mut LocalPlanner,
        state: NavState,
        g: &CostGrid,
        at: &Odometry,
        m: &Mission,
    ) -> Box<Path> {
        let mut out: Box<Path> = zeroed_box();
        let known = Known {
            grid: Some(g),
            pose: Some(at),
            mission: Some(m),
        };
        p.on_state(state, &known, &mut out);
        out
    }

    #[test]
    fn outside_avoid_and_stop_the_path_is_empty_and_nothing_is_held() {
        let (g, m) = (grid(|_| false), mission(25.0));
        let mut p = planner();
        let first = path_in(&mut p, NavState::Avoid, &g, &pose(1.0, 0.0), &m);
        assert_eq!(first.status, PlanStatus::Found);
        assert!(p.holds());
        for s in [NavState::Move, NavState::Rotate, NavState::Idle] {
            let out = path_in(&mut p, s, &g, &pose(1.0, 0.0), &m);
            assert_eq!(out.status, PlanStatus::default(), "{s:?}");
            assert!(out.points.is_empty());
            assert!(!p.holds());
        }
        // Without a grid (or pose, or mission) there is no plan.
        let mut out: Box<Path> = zeroed_box();
        p.on_state(NavState::Avoid, &Known::default(), &mut out);
        assert_eq!(out.status, PlanStatus::NoPath);
    }

    /// Free ahead: the plan starts at the robot and aims at the waypoint 4 m ahead on the centre
    /// line, or at the goal when that is nearer.
    #[test]
    fn a_new_plan_starts_at_the_robot_and_aims_four_metres_ahead() {
        let (g, m) = (grid(|_| false), mission(25.0));
        let mut p = planner();
        let out = path_in(&mut p, NavState::Avoid, &g, &pose(1.0, 0.2), &m);
        assert_eq!(out.status, PlanStatus::Found);
        assert!(
            out.points[0].dist(Point2::new(1.0, 0.2)) < 1e-9,
            "{:?}",
            out.points[0]
        );
        // The waypoint: the projection of (1, 0.2) on the centre line is x = 1, plus 4 m.
        assert!(
            out.target.dist(Point2::new(5.0, 0.0)) < 0.15,
            "{:?}",
            out.target
        );
        // The goal is nearer than 4 m ahead: the plan aims at the goal itself.
        let near = mission(3.0);
        let out = path_in(&mut planner(), NavState::Avoid, &g, &pose(1.0, 0.0), &near);
        assert!(out.target.dist(near.goal) < 0.15, "{:?}", out.target);
    }

    #[test]
    fn a_good_path_is_held_and_dropped_when_the_robot_strays_or_the_way_closes() {
        let m = mission(25.0);
        let free = grid(|_| false);
        let mut p = planner();
        let first = path_in(&mut p, NavState::Avoid, &free, &pose(1.0, 0.0), &m);
        // A little along it and 0.2 m off it (under 0.25 m): the same path again.
        let again = path_in(&mut p, NavState::Avoid, &free, &pose(1.3, 0.2), &m);
        assert_eq!(again.points, first.points);

        // 0.3 m off it: planned again, from where the robot is.
        let strayed = path_in(&mut p, NavState::Avoid, &free, &pose(1.3, 0.3), &m);
        assert_ne!(strayed.points, first.points);
        assert!(strayed.points[0].dist(Point2::new(1.3, 0.3)) < 1e-9);
        // An obstacle on the held path ahead: planned again, around it.
        let held = strayed.points;
        let on_path = held[held.len() / 2];
        let blocked = grid(|c| c.dist(on_path) < 0.3);
        let around = path_in(&mut p, NavState::Avoid, &blocked, &pose(1.3, 0.3), &m);
        assert_ne!(around.points, held);
        assert!(around.points.iter().all(|q| q.dist(on_path) >= 0.3));
        // Stopped on it: planned afresh from where the robot stands, then held in Stop.
        let stopped = path_in(&mut p, NavState::Stop, &blocked, &pose(1.4, 0.3), &m);
        assert_ne!(stopped.points, around.points);
        assert!(stopped.points[0].dist(Point2::new(1.4, 0.3)) < 1e-9);
        let still = path_in(&mut p, NavState::Stop, &blocked, &pose(1.4, 0.3), &m);
        assert_eq!(still.points, stopped.points);
    }

    /// Less than 3 m of a held path left, and it does not end at the goal: planned again, on
    /// towards a waypoint 4 m ahead of the robot.
    #[test]
    fn a_held_path_is_extended_before_its_end() {
        let (g, m) = (grid(|_| false), mission(25.0));
        let mut p = planner();
        let first = path_in(&mut p, NavState::Avoid, &g, &pose(1.0, 0.0), &m);
        let end_x = first.target.x;
        let kept = path_in(&mut p, NavState::Avoid, &g, &pose(end_x - 3.2, 0.0), &m);
        assert_eq!(kept.points, first.points);
        let next = path_in(&mut p, NavState::Avoid, &g, &pose(end_x - 2.8, 0.0), &m);
        assert!(next.target.x > end_x + 0.5, "{:?} vs {end_x}", next.target);
    }

    /// A wall across the corridor: the plan to the blocked waypoint becomes a path to a
    /// sub-target that ends 1 m short of it; right in front of the wall there is no progress to
    /// make and the path is `no_path`. Neither is held.
    #[test]
    fn behind_a_blockage_the_path_stops_short_and_is_never_held() {
        let m = mission(25.0);
        let wall = grid(|c| (4.0..4.3).contains(&c.x));
        let mut p = planner();
        let out = path_in(&mut p, NavState::Avoid, &wall, &pose(0.5, 0.0), &m);
        assert_eq!(out.status, PlanStatus::SubTarget);
        let len = msgs::polyline::length(&out.points);
        assert!(out.target.x < 4.0 - 1.0 + 0.05, "{:?}", out.target);
        assert!(len >= MIN_PROGRESS_M, "{len}");
        assert!(!p.holds());
        let out = path_in(&mut p, NavState::Avoid, &wall, &pose(3.2, 0.0), &m);
        assert_eq!(out.status, PlanStatus::NoPath);
        assert!(out.points.is_empty());
        assert!(!p.holds());
    }

    /// The back-out path is the driven path, from the forklift back along it, 1.5 m of it
    /// (smoothed: within a centimetre of it); it is held for the whole Recover; less than 0.3 m
    /// driven is no path to back along.
    #[test]
    fn a_noisy_trail_gives_a_back_out_path_the_truck_can_steer() {
        // Straight along x, the pose scattered ±2 cm across (a fixed pseudo-random sequence),
        // one pose every 5 cm: its raw chords turn by several rad/m.
        let (g, m) = (grid(|_| false), mission(25.0));
        let mut p = planner();
        let mut seed = 7u64;
        let mut noise = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as f64 / f64::from(1u32 << 31) - 0.5) * 0.04
        };
        let mut raw = Vec::new();
        for i in 0..=60 {
            let at = pose(1.0 + 0.05 * f64::from(i), noise());
            raw.push(at.pose.position());
            path_in(&mut p, NavState::Move, &g, &at, &m);
        }
        let turn_per_m = |pts: &[Point2]| {
            pts.windows(3)
                .map(|w| {
                    let a = (w[1].y - w[0].y).atan2(w[1].x - w[0].x);
                    let b = (w[2].y - w[1].y).atan2(w[2].x - w[1].x);
                    msgs::wrap_angle(b - a).abs() / w[1].dist(w[0]).max(w[2].dist(w[1]))
                })
                .fold(0.0, f64::max)
        };
        assert!(
            turn_per_m(&raw) > 5.0,
            "the trail is not noisy: {}",
            turn_per_m(&raw)
        );
        let out = path_in(&mut p, NavState::Recover, &g, &pose(4.0, 0.0), &m);
        assert_eq!(out.status, PlanStatus::Found);
        // The back-out path turns by at most 0.5 rad/m (the truck steers 2 rad/m) and stays
        // within the trail's scatter.
        let turn = turn_per_m(&out.points[..]);
        assert!(turn < 0.5, "{turn} rad/m: {:?}", &out.points[..]);
        assert!(
            out.points.iter().all(|q| q.y.abs() <= 0.02),
            "{:?}",
            &out.points[..]
        );
    }

    #[test]
    fn recover_backs_out_along_the_driven_path() {
        let (g, m) = (grid(|_| false), mission(25.0));
        let mut p = planner();
        // Hardly driven yet: nothing to back along.
        path_in(&mut p, NavState::Move, &g, &pose(1.0, 0.0), &m);
        let out = path_in(&mut p, NavState::Recover, &g, &pose(1.1, 0.0), &m);
        assert_eq!(out.status, PlanStatus::NoPath);
        assert!(out.points.is_empty());
        // Drive from x = 1 to 4 along a slight S (every 1 cm), in Move and Avoid.
        let mut p = planner();
        let y = |x: f64| 0.2 * (x - 1.0).sin();
        for i in 0..=300 {
            let x = 1.0 + 0.01 * f64::from(i);
            let s = if i < 150 {
                NavState::Move
            } else {
                NavState::Avoid
            };
            path_in(&mut p, s, &g, &pose(x, y(x)), &m);
        }
        let at = pose(4.0, y(4.0));
        let out = path_in(&mut p, NavState::Recover, &g, &at, &m);
        assert_eq!(out.status, PlanStatus::Found);
        assert_eq!(out.points[0], at.pose.position());
        let len = msgs::polyline::length(&out.points);
        assert!((len - BACKOUT_M).abs() < 0.01 * BACKOUT_M, "{len}");
        // Every point on the driven S (the blur over ±0.5 m moves it by y''·0.5²/6 at most,
        // 0.9 cm on this S), x going back.
        for w in out.points.windows(2) {
            assert!(w[1].x < w[0].x);
            assert!((w[1].y - y(w[1].x)).abs() < 0.01, "{:?}", w[1]);
        }
        // Thinned: a few points, none far apart (the first leg leaves at least 0.2 m).
        assert!(out.points.len() < 12, "{}", out.points.len());
        for w in out.points.windows(2) {
            assert!(w[0].dist(w[1]) > 0.0 && w[0].dist(w[1]) < 0.4, "{w:?}");
        }
        assert!(out.target.x < 4.0 - 1.4 && out.target.x > 4.0 - 1.5);
        // Held while backing: the same path from wherever the forklift is along it.
        let later = path_in(&mut p, NavState::Recover, &g, &pose(3.5, y(3.5)), &m);
        assert_eq!(later.points[..], out.points[..]);
        // Done: the trail now ends where the forklift is (3.5), not where it backed out from.
        path_in(&mut p, NavState::Stop, &g, &pose(3.5, y(3.5)), &m);
        let again = path_in(&mut p, NavState::Recover, &g, &pose(3.5, y(3.5)), &m);
        assert!(
            again.points.iter().all(|q| q.x <= 3.5 + 1e-9),
            "{:?}",
            again.points[1]
        );
    }
}
