//! The tracker as a dataflow operator: one drive command per planner `path` message (the last
//! message of each cycle). It keeps the latest pose, mission, state and grid and hands them to
//! the [`Tracker`], which decides (see [`crate::tracker`]).

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{CostGrid, DriveCmd, DriveStatus, FsmState, Header, Mission, MsgKind, MsgRef, Odometry};

use crate::ReferencePath;
pub use crate::tracker::{GridFreeSpace, NodeParams};
use crate::tracker::{Situation, Tracker, TrackerError, centre_to_goal};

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

const POSE: In = SPEC.input_id("pose");
const MISSION: In = SPEC.input_id("mission");
const STATE: In = SPEC.input_id("state");
const PATH: In = SPEC.input_id("path");
const GRID: In = SPEC.input_id("grid");
const CMD: Out = SPEC.output_id("cmd");

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let node: NodeParams = ctx.params()?;
    let tracker = Tracker::new(node).map_err(|e| {
        ctx.error(match e {
            TrackerError::Params(e) => format!("node `{}`: {e}", ctx.id()),
            TrackerError::Loaded(e) => format!("node `{}` (loaded footprint): {e}", ctx.id()),
        })
    })?;
    Ok(Box::new(ClmpcOp {
        tracker,
        pose: None,
        mission: None,
        centre: None,
        state: None,
        grid: None,
        seq: 0,
    }))
}

struct ClmpcOp {
    tracker: Tracker,
    pose: Option<Odometry>,
    mission: Option<Mission>,
    /// The corridor centre cut at the goal, for Move; rebuilt when the mission changes.
    centre: Option<ReferencePath>,
    state: Option<FsmState>,
    grid: Option<Box<CostGrid>>,
    seq: u64,
}

impl Operator for ClmpcOp {
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            stops: self.tracker.safety_stops(),
            ..flow::Counters::default()
        }
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (POSE, MsgRef::Odometry(o)) => self.pose = Some(*o),
            (MISSION, MsgRef::Mission(m)) => {
                let changed = self.mission.is_none_or(|old| {
                    old.id != m.id || old.goal != m.goal || old.corridor != m.corridor
                });
                self.mission = Some(*m);
                if changed {
                    self.centre = centre_to_goal(m);
                }
            }
            (STATE, MsgRef::FsmState(s)) => self.state = Some(*s),
            (GRID, MsgRef::Grid(g)) => msgs::keep_latest(&mut self.grid, g),
            (PATH, MsgRef::Path(p)) => {
                let now = Situation {
                    state: self.state,
                    pose: self.pose,
                    mission: self.mission.as_ref(),
                    centre: self.centre.as_ref(),
                    grid: self.grid.as_deref(),
                };
                let c = self.tracker.command(&now, p);
                let stamp = self
                    .pose
                    .map(|o| o.header.stamp_ns)
                    .unwrap_or(p.header.stamp_ns);
                let cmd = DriveCmd {
                    header: Header::new(stamp, self.seq, msgs::Frame::Base),
                    v_mps: c.v_mps,
                    omega_rps: c.omega_rps,
                    status: c.status,
                };
                self.seq += 1;
                out.send(CMD, cmd);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }

    fn on_stop(&mut self, out: &mut Outputs) {
        let stamp = self.pose.map(|o| o.header.stamp_ns).unwrap_or(0);
        out.send(
            CMD,
            DriveCmd {
                header: Header::new(stamp, self.seq, msgs::Frame::Base),
                v_mps: 0.0,
                omega_rps: 0.0,
                status: DriveStatus::Stopped,
            },
        );
    }
}
