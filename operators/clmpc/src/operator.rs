//! The tracker as a dataflow operator: one drive command per planner `path` message (the last
//! message of each cycle), following what the FSM's `state` says.
//!
//! - Rotate: turn in place at the FSM's yaw rate;
//! - Move: track the corridor centre line, cut at the goal, within half the corridor's width;
//! - Avoid: track the planner's path within the dynamic corridor (Figure 9): the free space
//!   along the path normal, walked through the costmap to the first lethal cell;
//! - Stop, Idle, Arrived: zero. A predictive safety stop (eq. 5 infeasible over the horizon) is
//!   zero too, sent with status `safety_stop` so the FSM goes to Stop.

use flow::{NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use forklift::Footprint;
use msgs::{
    CostGrid, Direction as MsgDirection, DriveCmd, DriveStatus, FsmState, Header, Mission, MsgKind,
    MsgRef, NavState, Odometry, PlanStatus, Point2, cost, polyline,
};
use serde::Deserialize;

use crate::{
    Clmpc, ClmpcInput, ClmpcParams, Corridor, Direction, FreeSpace, Pose, ReferencePath, Status,
};

/// Ports of the `clmpc` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "clmpc",
    summary: "constrained linear MPC (eq. 3-5, Clarabel): footprint corners inside the corridor; one command per path",
    inputs: &[
        Port::required("pose", MsgKind::Odometry),
        Port::required("mission", MsgKind::Mission),
        Port::required("state", MsgKind::FsmState),
        Port::required("path", MsgKind::Path),
        Port::optional("grid", MsgKind::Grid),
    ],
    outputs: &[Port::required("cmd", MsgKind::DriveCmd)],
};

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

/// The node's parameters: the tracker's tunables a graph may set (the rest keep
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
}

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
        }
    }
}

impl NodeParams {
    fn params(&self, loaded: bool, cruise_mps: f64) -> ClmpcParams {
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

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let node: NodeParams = ctx.params()?;
    let params = node.params(false, ClmpcParams::default().cruise_mps);
    let clmpc = Clmpc::new(params).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    let fallback = Clmpc::new(ClmpcParams {
        margin_m: 0.0,
        ..params
    })
    .map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    // The loaded footprint must be valid too, before anything runs.
    node.params(true, params.cruise_mps)
        .validate()
        .map_err(|e| ctx.error(format!("node `{}` (loaded footprint): {e}", ctx.id())))?;
    Ok(Box::new(ClmpcOp {
        node,
        clmpc,
        fallback,
        applied: (false, params.cruise_mps),
        pose: None,
        mission: None,
        centre: None,
        state: None,
        grid: None,
        last_stamp_ns: None,
        seq: 0,
        last_stop: None,
    }))
}

/// Free space along a ray through a cost grid: exact traversal to the first lethal cell (an
/// obstacle or a virtual wall), [`forklift::free_distance`]; leaving the grid ends the walk.
pub struct GridFreeSpace<'a>(pub &'a CostGrid);

impl FreeSpace for GridFreeSpace<'_> {
    fn free_distance(&self, from: (f64, f64), dir: (f64, f64), max_m: f64) -> f64 {
        forklift::free_distance(
            self.0,
            Point2::new(from.0, from.1),
            Point2::new(dir.0, dir.1),
            max_m,
        )
    }
}

struct ClmpcOp {
    node: NodeParams,
    clmpc: Clmpc,
    /// The same controller without the safety margin: used only when the margin is what makes
    /// the horizon infeasible (the footprint already inside it), so that a forklift that drifted
    /// into its buffer steers out of it instead of standing still for good. The physical free
    /// space is still never given up.
    fallback: Clmpc,
    /// (loaded, cruise) the controller is set up for.
    applied: (bool, f64),
    pose: Option<Odometry>,
    mission: Option<Mission>,
    /// The corridor centre cut at the goal, for Move; rebuilt when the mission changes.
    centre: Option<ReferencePath>,
    state: Option<FsmState>,
    grid: Option<Box<CostGrid>>,
    last_stamp_ns: Option<u64>,
    seq: u64,
    /// The last safety stop, in words (for logs and tests).
    last_stop: Option<String>,
}

/// One cycle: the controller, and its margin-free twin when the margin alone is what fails.
fn solve(primary: &mut Clmpc, fallback: &mut Clmpc, input: &ClmpcInput<'_>) -> crate::ClmpcOutput {
    let out = primary.step(input);
    match out.status {
        Status::SafetyStop(crate::StopReason::Infeasible | crate::StopReason::TooNarrow { .. }) => {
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
fn centre_to_goal(m: &Mission) -> Option<ReferencePath> {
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

impl ClmpcOp {
    fn command(&mut self, path: &msgs::Path) -> (f64, f64, DriveStatus) {
        let (Some(state), Some(pose), Some(mission)) = (self.state, self.pose, self.mission) else {
            return (0.0, 0.0, DriveStatus::Idle);
        };
        let dt_s = self
            .last_stamp_ns
            .map(|t| pose.header.stamp_ns.saturating_sub(t) as f64 * 1e-9)
            .unwrap_or(0.0);
        self.last_stamp_ns = Some(pose.header.stamp_ns);
        let tracking = matches!(state.state, NavState::Move | NavState::Avoid);
        if !tracking {
            self.clmpc.reset();
            self.fallback.reset();
        }
        match state.state {
            NavState::Idle | NavState::Arrived => return (0.0, 0.0, DriveStatus::Idle),
            NavState::Stop | NavState::Forks => return (0.0, 0.0, DriveStatus::Stopped),
            NavState::Rotate => return (0.0, state.rotate_rps, DriveStatus::Rotating),
            NavState::Move | NavState::Avoid => {}
        }
        let want = (mission.loaded, mission.cruise_mps);
        if want != self.applied {
            let p = self.node.params(want.0, want.1);
            if self.clmpc.set_params(p).is_err()
                || self
                    .fallback
                    .set_params(ClmpcParams { margin_m: 0.0, ..p })
                    .is_err()
            {
                return (0.0, 0.0, DriveStatus::Stopped);
            }
            self.applied = want;
        }
        let direction = match mission.direction {
            MsgDirection::Forward => Direction::Forward,
            MsgDirection::Reverse => Direction::Reverse,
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
                NavState::Avoid => {
                    let usable = matches!(path.status, PlanStatus::Found | PlanStatus::SubTarget)
                        && path.points.len() >= 2;
                    let pts: Vec<(f64, f64)> = path.points.iter().map(|q| (q.x, q.y)).collect();
                    avoid_path = if usable {
                        ReferencePath::new(&pts).ok()
                    } else {
                        None
                    };
                    let Some(grid) = self.grid.as_deref() else {
                        return (0.0, 0.0, DriveStatus::Stopped);
                    };
                    let free: &dyn FreeSpace = &GridFreeSpace(grid);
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
                        self.centre.as_ref(),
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
                cost_ahead: cost_ahead(self.grid.as_deref(), &pts, here, self.node.horizon_m),
            },
        );
        self.finish(out)
    }

    fn finish(&mut self, out: crate::ClmpcOutput) -> (f64, f64, DriveStatus) {
        match out.status {
            Status::Solved => (
                out.command.v_mps,
                out.command.omega_radps,
                DriveStatus::Tracking,
            ),
            Status::SafetyStop(why) => {
                self.last_stop = Some(format!("{why:?}"));
                (0.0, 0.0, DriveStatus::SafetyStop)
            }
            Status::EndOfPath => (0.0, 0.0, DriveStatus::Idle),
            Status::NoPath => (0.0, 0.0, DriveStatus::Stopped),
        }
    }
}

impl Operator for ClmpcOp {
    fn on_input(&mut self, input: &str, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            ("pose", MsgRef::Odometry(o)) => self.pose = Some(*o),
            ("mission", MsgRef::Mission(m)) => {
                let changed = self.mission.is_none_or(|old| {
                    old.id != m.id || old.goal != m.goal || old.corridor != m.corridor
                });
                self.mission = Some(*m);
                if changed {
                    self.centre = centre_to_goal(m);
                }
            }
            ("state", MsgRef::FsmState(s)) => self.state = Some(*s),
            ("grid", MsgRef::Grid(g)) => msgs::keep_latest(&mut self.grid, g),
            ("path", MsgRef::Path(p)) => {
                let (v, w, status) = self.command(p);
                let stamp = self
                    .pose
                    .map(|o| o.header.stamp_ns)
                    .unwrap_or(p.header.stamp_ns);
                let cmd = DriveCmd {
                    header: Header::new(stamp, self.seq, msgs::Frame::Base),
                    v_mps: v,
                    omega_rps: w,
                    status,
                };
                self.seq += 1;
                out.send("cmd", cmd);
            }
            (_, m) => return Err(OpError::unexpected(input, m)),
        }
        Ok(())
    }

    fn on_stop(&mut self, out: &mut Outputs) {
        let stamp = self.pose.map(|o| o.header.stamp_ns).unwrap_or(0);
        out.send(
            "cmd",
            DriveCmd {
                header: Header::new(stamp, self.seq, msgs::Frame::Base),
                v_mps: 0.0,
                omega_rps: 0.0,
                status: DriveStatus::Stopped,
            },
        );
    }
}
