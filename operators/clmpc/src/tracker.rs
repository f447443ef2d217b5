//! The tracker's decisions around the controller, one per cycle: which mode the FSM's state asks
//! for, which corridor each mode tracks in, the loaded footprint when the mission carries a bin,
//! and the margin-free retry when the safety margin alone makes the horizon infeasible.
//!
//! - Rotate: turn in place at the FSM's yaw rate;
//! - Move: track the corridor centre line, cut at the goal, within half the corridor's width;
//! - Avoid: track the planner's path within the dynamic corridor (Figure 9): the free space
//!   across the straight body on the path's tangent, walked through the cost grid to the first
//!   lethal cell;
//! - Recover: the same on the planner's back-out path, the other way round (forks first for a
//!   mission driven forwards), at most [`NodeParams::backout_mps`];
//! - Stop, Forks, Idle, Arrived: zero. A predictive safety stop (eq. 5 infeasible over the
//!   horizon) is zero too, with status `safety_stop` so that the FSM goes to Stop.
//!
//! Pure: the caller keeps the latest inputs and hands them over as a [`Situation`].

use forklift::Footprint;
use msgs::{
    CostGrid, Direction as MsgDirection, DriveStatus, FsmState, Mission, NavState, Odometry,
    PlanStatus, Point2, cost, polyline,
};
use serde::Deserialize;

use crate::{
    Clmpc, ClmpcError, ClmpcInput, ClmpcOutput, ClmpcParams, Corridor, Direction, FreeSpace, Pose,
    ReferencePath, Status, StopReason,
};

/// The tracker's tunables a graph may set as the node's parameters (the rest keep
/// [`ClmpcParams`]' defaults; the cruise speed comes from the mission).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NodeParams {
    /// Spatial horizon, m.
    pub horizon_m: f64,
    /// Step along the path, m.
    pub step_m: f64,
    /// Weight on the lateral error.
    pub k_p: f64,
    /// Weight on the heading error.
    pub k_d: f64,
    /// Weight on the control (u − c).
    pub lambda: f64,
    /// Kept free between a corner and the corridor's edge, m (covers the drive's lag).
    pub margin_m: f64,
    /// Acceleration limit of the speed ramp, m/s².
    pub max_accel_mps2: f64,
    /// Lateral acceleration limit of the speed law, m/s².
    pub max_lat_accel_mps2: f64,
    /// Yaw-rate limit, rad/s.
    pub max_yaw_rate_radps: f64,
    /// Footprint, unloaded: front, rear (forks) and width from the control point, m.
    pub front_m: f64,
    /// See `front_m`.
    pub rear_m: f64,
    /// See `front_m`.
    pub width_m: f64,
    /// Footprint with a load on the forks: rear and width, m.
    pub loaded_rear_m: f64,
    /// See `loaded_rear_m`.
    pub loaded_width_m: f64,
    /// Cruise speed when backing out (Recover), m/s (the mission's, if lower).
    pub backout_mps: f64,
}

/// [`NodeParams::backout_mps`]'s default, m/s: a creep, forks first.
pub const BACKOUT_MPS: f64 = 0.3;

impl Default for NodeParams {
    fn default() -> Self {
        let d = ClmpcParams::default();
        Self {
            horizon_m: d.horizon_m,
            step_m: d.step_m,
            k_p: d.k_p,
            k_d: d.k_d,
            lambda: d.lambda,
            margin_m: 0.05,
            max_accel_mps2: d.max_accel_mps2,
            max_lat_accel_mps2: d.max_lat_accel_mps2,
            max_yaw_rate_radps: d.max_yaw_rate_radps,
            front_m: d.front_m,
            rear_m: d.rear_m,
            width_m: d.width_m,
            loaded_rear_m: Footprint::LOADED.rear_m,
            loaded_width_m: Footprint::LOADED.width_m,
            backout_mps: BACKOUT_MPS,
        }
    }
}

impl NodeParams {
    /// The controller's parameters for a mission, loaded or not, at `cruise_mps`.
    pub fn params(&self, loaded: bool, cruise_mps: f64) -> ClmpcParams {
        ClmpcParams {
            horizon_m: self.horizon_m,
            step_m: self.step_m,
            k_p: self.k_p,
            k_d: self.k_d,
            lambda: self.lambda,
            margin_m: self.margin_m,
            max_accel_mps2: self.max_accel_mps2,
            max_lat_accel_mps2: self.max_lat_accel_mps2,
            max_yaw_rate_radps: self.max_yaw_rate_radps,
            front_m: self.front_m,
            rear_m: if loaded {
                self.loaded_rear_m
            } else {
                self.rear_m
            },
            width_m: if loaded {
                self.loaded_width_m
            } else {
                self.width_m
            },
            cruise_mps,
            ..ClmpcParams::default()
        }
    }
}

/// Why a tracker could not be made.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackerError {
    /// The tunables (with the unloaded footprint) are invalid.
    Params(ClmpcError),
    /// The loaded footprint is invalid.
    Loaded(ClmpcError),
}

impl std::fmt::Display for TrackerError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrackerError::Params(e) => write!(f, "{e}"),
            TrackerError::Loaded(e) => write!(f, "the loaded footprint: {e}"),
        }
    }
}

impl std::error::Error for TrackerError {}

/// What the stack knows when a path arrives: the latest of each input (`None` until it came).
#[derive(Debug, Clone, Copy, Default)]
pub struct Situation<'a> {
    /// The FSM's state.
    pub state: Option<FsmState>,
    /// The pose and twist.
    pub pose: Option<Odometry>,
    /// The mission.
    pub mission: Option<&'a Mission>,
    /// The mission's corridor centre cut at its goal ([`centre_to_goal`]), tracked in Move.
    pub centre: Option<&'a ReferencePath>,
    /// The cost grid, whose free space bounds Avoid.
    pub grid: Option<&'a CostGrid>,
}

/// One cycle's command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackCommand {
    /// Forward speed, m/s.
    pub v_mps: f64,
    /// Yaw rate, rad/s.
    pub omega_rps: f64,
    /// What the tracker is doing.
    pub status: DriveStatus,
}

impl TrackCommand {
    /// Standing still, saying why.
    pub fn zero(status: DriveStatus) -> Self {
        TrackCommand {
            v_mps: 0.0,
            omega_rps: 0.0,
            status,
        }
    }
}

/// The controller and its margin-free twin, set up for the mission in force.
pub struct Tracker {
    node: NodeParams,
    clmpc: Clmpc,
    /// The same controller without the safety margin: used only when the margin is what makes
    /// the horizon infeasible (the footprint already inside it), so that a forklift that drifted
    /// into its buffer steers out of it instead of standing still for good. The physical free
    /// space is still never given up.
    fallback: Clmpc,
    /// (loaded, cruise) the controllers are set up for.
    applied: (bool, f64),
    last_stamp_ns: Option<u64>,
    /// The last safety stop, in words.
    last_stop: Option<String>,
    /// Cycles that ended in a predictive safety stop.
    safety_stops: u64,
}

/// Free space along a ray through a cost grid: exact traversal to the first lethal cell (an
/// obstacle or a virtual wall), [`forklift::free_distance`]; leaving the grid ends the walk.
pub struct GridFreeSpace<'a>(forklift::Probes<'a>);

impl<'a> GridFreeSpace<'a> {
    /// The free space of `grid`.
    pub fn new(grid: &'a CostGrid) -> Self {
        Self(forklift::Probes::new(grid))
    }
}

impl FreeSpace for GridFreeSpace<'_> {
    fn free_distance(&self, from: (f64, f64), dir: (f64, f64), max_m: f64) -> f64 {
        forklift::free_distance(
            self.0.grid(),
            Point2::new(from.0, from.1),
            Point2::new(dir.0, dir.1),
            max_m,
        )
    }

    fn free_distance_within(
        &self,
        from: (f64, f64),
        dir: (f64, f64),
        max_m: f64,
        stop_m: f64,
    ) -> f64 {
        self.0.within(
            Point2::new(from.0, from.1),
            Point2::new(dir.0, dir.1),
            max_m,
            stop_m,
        )
    }

    fn free_distance_pair(
        &self,
        from: (f64, f64),
        dirs: [(f64, f64); 2],
        max_m: f64,
        stops: [f64; 2],
    ) -> [f64; 2] {
        let [a, b] = dirs.map(|(x, y)| Point2::new(x, y));
        self.0
            .within_pair(Point2::new(from.0, from.1), [a, b], max_m, stops)
    }
}

/// One cycle: the controller, and its margin-free twin when the margin alone is what fails.
fn solve(primary: &mut Clmpc, fallback: &mut Clmpc, input: &ClmpcInput<'_>) -> ClmpcOutput {
    let out = primary.step(input);
    match out.status {
        Status::SafetyStop(StopReason::Infeasible | StopReason::TooNarrow { .. }) => {
            let second = fallback.step(input);
            if second.status == Status::Solved {
                second
            } else {
                out
            }
        }
        _ => {
            // Keep the twin's speed ramp in step with what was commanded.
            out
        }
    }
}

/// The corridor centre line from its start to the goal's projection on it.
pub fn centre_to_goal(m: &Mission) -> Option<ReferencePath> {
    let c = &m.corridor.centre;
    let s_goal = polyline::project(c, m.goal)?.s_m;
    let mut pts: Vec<(f64, f64)> = vec![(c[0].x, c[0].y)];
    let mut s = 0.0;
    for w in c.windows(2) {
        s += w[0].dist(w[1]);
        if s >= s_goal {
            break;
        }
        pts.push((w[1].x, w[1].y));
    }
    let end = polyline::point_at(c, s_goal)?;
    pts.push((end.x, end.y));
    ReferencePath::new(&pts).ok()
}

/// The highest cost on the path's points within `ahead_m` of its start.
fn cost_ahead(grid: Option<&CostGrid>, points: &[(f64, f64)], from: Point2, ahead_m: f64) -> u8 {
    let Some(g) = grid else { return 0 };
    points
        .iter()
        .map(|&(x, y)| Point2::new(x, y))
        .filter(|p| p.dist(from) <= ahead_m)
        .filter_map(|p| g.cost_at(p))
        .filter(|&c| c != cost::UNKNOWN)
        .max()
        .unwrap_or(0)
}

impl Tracker {
    /// A tracker with `node`'s tunables, its footprints (unloaded and loaded) checked.
    pub fn new(node: NodeParams) -> Result<Self, TrackerError> {
        let params = node.params(false, ClmpcParams::default().cruise_mps);
        let clmpc = Clmpc::new(params).map_err(TrackerError::Params)?;
        let fallback = Clmpc::new(ClmpcParams {
            margin_m: 0.0,
            ..params
        })
        .map_err(TrackerError::Params)?;
        // The loaded footprint must be valid too, before anything runs.
        node.params(true, params.cruise_mps)
            .validate()
            .map_err(TrackerError::Loaded)?;
        Ok(Tracker {
            node,
            clmpc,
            fallback,
            applied: (false, params.cruise_mps),
            last_stamp_ns: None,
            last_stop: None,
            safety_stops: 0,
        })
    }

    /// Cycles that ended in a predictive safety stop so far.
    pub fn safety_stops(&self) -> u64 {
        self.safety_stops
    }

    /// The last predictive safety stop, in words (for logs and tests).
    pub fn last_stop(&self) -> Option<&str> {
        self.last_stop.as_deref()
    }

    /// One cycle: the command for what the stack knows now and the planner's latest `path`.
    pub fn command(&mut self, now: &Situation<'_>, path: &msgs::Path) -> TrackCommand {
        let (Some(state), Some(pose), Some(mission)) = (now.state, now.pose, now.mission) else {
            return TrackCommand::zero(DriveStatus::Idle);
        };
        let dt_s = self
            .last_stamp_ns
            .map(|t| pose.header.stamp_ns.saturating_sub(t) as f64 * 1e-9)
            .unwrap_or(0.0);
        self.last_stamp_ns = Some(pose.header.stamp_ns);
        let tracking = matches!(
            state.state,
            NavState::Move | NavState::Avoid | NavState::Recover
        );
        if !tracking {
            self.clmpc.reset();
            self.fallback.reset();
        }
        match state.state {
            NavState::Idle | NavState::Arrived => return TrackCommand::zero(DriveStatus::Idle),
            NavState::Stop | NavState::Forks => return TrackCommand::zero(DriveStatus::Stopped),
            NavState::Rotate => {
                return TrackCommand {
                    v_mps: 0.0,
                    omega_rps: state.rotate_rps,
                    status: DriveStatus::Rotating,
                };
            }
            NavState::Move | NavState::Avoid | NavState::Recover => {}
        }
        let backing = state.state == NavState::Recover;
        let cruise_mps = if backing {
            mission.cruise_mps.min(self.node.backout_mps)
        } else {
            mission.cruise_mps
        };
        let want = (mission.loaded, cruise_mps);
        if want != self.applied {
            let p = self.node.params(want.0, want.1);
            if self.clmpc.set_params(p).is_err()
                || self
                    .fallback
                    .set_params(ClmpcParams { margin_m: 0.0, ..p })
                    .is_err()
            {
                return TrackCommand::zero(DriveStatus::Stopped);
            }
            self.applied = want;
        }
        // Backing out drives the mission's direction the other way round.
        let direction = match (mission.direction, backing) {
            (MsgDirection::Forward, false) | (MsgDirection::Reverse, true) => Direction::Forward,
            (MsgDirection::Reverse, false) | (MsgDirection::Forward, true) => Direction::Reverse,
        };
        let p = pose.pose;
        let input_pose = Pose {
            x_m: p.x,
            y_m: p.y,
            yaw_rad: p.yaw,
        };
        let here = p.position();
        let avoid_path;
        let (reference, corridor, pts): (Option<&ReferencePath>, Corridor<'_>, Vec<(f64, f64)>) =
            match state.state {
                NavState::Avoid | NavState::Recover => {
                    // A back-out drives only the path planned for it: until the planner has
                    // answered this Recover (its paths carry the stamp of the state they answer),
                    // the forward plan it still holds is not driven backwards.
                    if backing && path.header.stamp_ns < state.header.stamp_ns {
                        return TrackCommand::zero(DriveStatus::Stopped);
                    }
                    let usable = matches!(path.status, PlanStatus::Found | PlanStatus::SubTarget)
                        && path.points.len() >= 2;
                    let pts: Vec<(f64, f64)> = path.points.iter().map(|q| (q.x, q.y)).collect();
                    avoid_path = if usable {
                        ReferencePath::new(&pts).ok()
                    } else {
                        None
                    };
                    let Some(grid) = now.grid else {
                        return TrackCommand::zero(DriveStatus::Stopped);
                    };
                    let free: &dyn FreeSpace = &GridFreeSpace::new(grid);
                    // The borrow of `grid` lives in `free` for this call only.
                    let out = solve(
                        &mut self.clmpc,
                        &mut self.fallback,
                        &ClmpcInput {
                            pose: input_pose,
                            speed_mps: pose.twist.v,
                            path: avoid_path.as_ref(),
                            direction,
                            dt_s,
                            corridor: Corridor::FreeSpace(free),
                            cost_ahead: cost_ahead(Some(grid), &pts, here, self.node.horizon_m),
                        },
                    );
                    return self.finish(out);
                }
                _ => {
                    let half = 0.5 * mission.corridor.width_m;
                    let pts: Vec<(f64, f64)> =
                        mission.corridor.centre.iter().map(|q| (q.x, q.y)).collect();
                    (
                        now.centre,
                        Corridor::Constant {
                            left_m: half,
                            right_m: half,
                        },
                        pts,
                    )
                }
            };
        let out = solve(
            &mut self.clmpc,
            &mut self.fallback,
            &ClmpcInput {
                pose: input_pose,
                speed_mps: pose.twist.v,
                path: reference,
                direction,
                dt_s,
                corridor,
                cost_ahead: cost_ahead(now.grid, &pts, here, self.node.horizon_m),
            },
        );
        self.finish(out)
    }

    fn finish(&mut self, out: ClmpcOutput) -> TrackCommand {
        match out.status {
            Status::Solved => TrackCommand {
                v_mps: out.command.v_mps,
                omega_rps: out.command.omega_radps,
                status: DriveStatus::Tracking,
            },
            Status::SafetyStop(why) => {
                self.last_stop = Some(format!("{why:?}"));
                self.safety_stops += 1;
                TrackCommand::zero(DriveStatus::SafetyStop)
            }
            Status::EndOfPath => TrackCommand::zero(DriveStatus::Idle),
            Status::NoPath => TrackCommand::zero(DriveStatus::Stopped),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Corridor as MsgCorridor, FixedVec, Frame, Header, Pose2, Twist2};

    /// A straight corridor along +x, 20 m, `width_m` wide, goal at 19 m.
    fn mission(width_m: f64, loaded: bool, direction: MsgDirection) -> Mission {
        let mut m: Box<Mission> = msgs::zeroed_box();
        m.id = 1;
        m.corridor = MsgCorridor {
            centre: FixedVec::from_slice(&[Point2::new(0.0, 0.0), Point2::new(20.0, 0.0)]).unwrap(),
            width_m,
        };
        m.goal = Point2::new(19.0, 0.0);
        m.cruise_mps = 1.0;
        m.loaded = loaded;
        m.direction = direction;
        *m
    }

    fn state(s: NavState) -> FsmState {
        let mut f: FsmState = *msgs::zeroed_box::<FsmState>();
        f.state = s;
        f.rotate_rps = 0.3;
        f
    }

    /// At (x, y), moving along +x at `v`: facing +x forward, facing −x (forks first) in reverse.
    fn pose(x: f64, y: f64, v: f64, direction: MsgDirection) -> Odometry {
        let (yaw, v) = match direction {
            MsgDirection::Forward => (0.0, v),
            MsgDirection::Reverse => (std::f64::consts::PI, -v),
        };
        Odometry {
            header: Header::new(1_000_000_000, 0, Frame::Map),
            pose: Pose2::new(x, y, yaw),
            twist: Twist2 { v, omega: 0.0 },
        }
    }

    fn tracker() -> Tracker {
        Tracker::new(NodeParams::default()).unwrap()
    }

    /// One command in `s` for `m`, the pose at (2, y) at 0.5 m/s along the corridor.
    fn once(t: &mut Tracker, s: NavState, m: &Mission, y: f64) -> TrackCommand {
        let centre = centre_to_goal(m);
        let now = Situation {
            state: Some(state(s)),
            pose: Some(pose(2.0, y, 0.5, m.direction)),
            mission: Some(m),
            centre: centre.as_ref(),
            grid: None,
        };
        t.command(&now, &msgs::zeroed_box::<msgs::Path>())
    }

    #[test]
    fn nothing_known_yet_is_idle() {
        let mut t = tracker();
        let c = t.command(&Situation::default(), &msgs::zeroed_box::<msgs::Path>());
        assert_eq!(c, TrackCommand::zero(DriveStatus::Idle));
    }

    #[test]
    fn each_state_asks_for_its_own_mode() {
        let m = mission(3.0, false, MsgDirection::Forward);
        let mut t = tracker();
        for (s, want) in [
            (NavState::Idle, DriveStatus::Idle),
            (NavState::Arrived, DriveStatus::Idle),
            (NavState::Stop, DriveStatus::Stopped),
            (NavState::Forks, DriveStatus::Stopped),
        ] {
            assert_eq!(once(&mut t, s, &m, 0.0), TrackCommand::zero(want), "{s:?}");
        }
        // Rotate turns in place at the FSM's yaw rate.
        assert_eq!(
            once(&mut t, NavState::Rotate, &m, 0.0),
            TrackCommand {
                v_mps: 0.0,
                omega_rps: 0.3,
                status: DriveStatus::Rotating
            }
        );
        // Avoid without a grid has no free space to stay inside: it stands still.
        assert_eq!(
            once(&mut t, NavState::Avoid, &m, 0.0),
            TrackCommand::zero(DriveStatus::Stopped)
        );
    }

    #[test]
    fn move_tracks_the_centre_line_forward_and_in_reverse() {
        let mut t = tracker();
        // 0.5 m left of the centre line, heading along it: forward, it turns right (ω < 0).
        let c = once(
            &mut t,
            NavState::Move,
            &mission(3.0, false, MsgDirection::Forward),
            0.5,
        );
        assert_eq!(c.status, DriveStatus::Tracking);
        assert!(c.v_mps > 0.0 && c.omega_rps < 0.0, "{c:?}");
        // In reverse (facing back, forks first) the speed is negative.
        let mut t = tracker();
        let c = once(
            &mut t,
            NavState::Move,
            &mission(3.0, false, MsgDirection::Reverse),
            0.0,
        );
        assert_eq!(c.status, DriveStatus::Tracking);
        assert!(c.v_mps < 0.0, "{c:?}");
    }

    /// A 0.84 m corridor: the unloaded truck (0.80 m) fits only without the 0.05 m margin on
    /// each side (0.40 + 0.05 > 0.42), so the margin-free twin drives it; loaded (0.90 m) it
    /// fits neither way, and the tracker makes a predictive safety stop.
    #[test]
    fn the_margin_free_twin_drives_where_only_the_margin_fails_and_a_load_widens_the_truck() {
        let mut t = tracker();
        let narrow = mission(0.84, false, MsgDirection::Forward);
        let c = once(&mut t, NavState::Move, &narrow, 0.0);
        assert_eq!(c.status, DriveStatus::Tracking, "{:?}", t.last_stop());
        assert!(c.v_mps > 0.0);
        // The primary alone refuses it (what the twin is for).
        let mut primary = Clmpc::new(NodeParams::default().params(false, 1.0)).unwrap();
        let centre = centre_to_goal(&narrow).unwrap();
        let alone = primary.step(&ClmpcInput {
            pose: Pose {
                x_m: 2.0,
                y_m: 0.0,
                yaw_rad: 0.0,
            },
            speed_mps: 0.5,
            path: Some(&centre),
            direction: Direction::Forward,
            dt_s: 0.0,
            corridor: Corridor::Constant {
                left_m: 0.42,
                right_m: 0.42,
            },
            cost_ahead: 0,
        });
        assert!(matches!(alone.status, Status::SafetyStop(_)), "{alone:?}");

        let loaded = mission(0.84, true, MsgDirection::Forward);
        assert_eq!(t.safety_stops(), 0);
        let c = once(&mut t, NavState::Move, &loaded, 0.0);
        assert_eq!(c, TrackCommand::zero(DriveStatus::SafetyStop));
        assert!(t.last_stop().is_some());
        assert_eq!(t.safety_stops(), 1);
        // Set down again, the unloaded footprint is back.
        let c = once(&mut t, NavState::Move, &narrow, 0.0);
        assert_eq!(c.status, DriveStatus::Tracking);
    }

    #[test]
    fn an_invalid_loaded_footprint_is_refused_before_anything_runs() {
        let node = NodeParams {
            loaded_width_m: -1.0,
            ..NodeParams::default()
        };
        assert!(matches!(Tracker::new(node), Err(TrackerError::Loaded(_))));
        let node = NodeParams {
            horizon_m: -1.0,
            ..NodeParams::default()
        };
        assert!(matches!(Tracker::new(node), Err(TrackerError::Params(_))));
    }
}
